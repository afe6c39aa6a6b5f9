//! Typed errors of the learner: bad data (naming file and line), bad priors, sampler failures.

use caster_model::{ModelError, SpecError};

/// Everything that can go wrong between a dataset's text and a posterior.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LearnError {
    /// A dataset file is malformed; `line` is 1-based (the header is line 1).
    #[error("{origin}:{line}: {reason}")]
    Data {
        /// The file name given to the parser.
        origin: String,
        /// The offending line.
        line: usize,
        /// What is wrong there.
        reason: String,
    },
    /// A trajectory is too short for its use: a velocity and a transition
    /// to parse (3 samples), or one predicted step to score (4).
    #[error("{origin}: {samples} samples; {purpose} needs at least {needs}")]
    TooShort {
        /// The file name given to the parser.
        origin: String,
        /// How many samples it has.
        samples: usize,
        /// The fewest it may have.
        needs: usize,
        /// What it was to be used for.
        purpose: &'static str,
    },
    /// The dataset gives no transition to learn from.
    #[error(
        "the dataset has nothing to learn from: {trajectories} trajectories of at most {longest} samples, too \
         few for the velocities and accelerations the likelihood fits over neighbouring samples; record longer ones"
    )]
    NoData {
        /// How many trajectories were given.
        trajectories: usize,
        /// The most samples any of them has.
        longest: usize,
    },
    /// The object's priors for the chosen model are missing or inconsistent.
    #[error("priors: {0}")]
    Prior(#[from] SpecError),
    /// The object's description (legs, footprint, mass) is unusable.
    #[error("object: {0}")]
    Object(SpecError),
    /// A model-crate call was refused (step configuration, parameters).
    #[error("model: {0}")]
    Model(#[from] ModelError),
    /// The sampler settings are unusable.
    #[error("sampler settings: {0}")]
    Settings(String),
    /// The log density is not finite where a chain starts.
    #[error(
        "chain {chain}: the log density at the initial point is not finite ({value}); check the priors and the data"
    )]
    NonFiniteInit {
        /// The chain.
        chain: usize,
        /// The value found.
        value: f64,
    },
    /// Every chain failed; the first failure is reported.
    #[error("all {chains} chains failed; chain 0: {reason}")]
    AllChainsFailed {
        /// How many chains ran.
        chains: usize,
        /// Why the first one failed.
        reason: String,
    },
    /// A diagnostic needs draws it was not given.
    #[error("diagnostics: {0}")]
    Diagnostics(String),
}
