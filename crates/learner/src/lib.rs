//! Bayesian regression of object dynamics parameters by NUTS, with ArviZ-equivalent diagnostics and model evaluation.
//!
//! Data come in as dataset CSV text ([`parse_trajectory`]); [`posterior`]
//! builds the log density of a model family's parameters Φ and noise scales
//! (Gaussian one-step prediction through `caster_model::Dynamics::step`,
//! truncated-normal priors, gradients by forward-mode duals); [`sample`] runs
//! seeded NUTS chains (nuts-rs) in parallel; [`summarize`] gives mean, sd,
//! 94% HDI, MCSE, bulk and tail ESS and R̂; [`evaluate`] predicts held-out
//! trajectories with and without feedback. No IO here: `cargo xtask learn`
//! and `cargo xtask evaluate-models` read and write the files. See `docs/learner.md`.

pub mod data;
pub mod density;
pub mod diagnostics;
pub mod error;
pub mod evaluate;
pub mod force_error;
pub mod sampler;
pub mod transform;

pub use caster_model::GradDual;
pub use data::{COLUMNS, Trajectory, parse_trajectory};
pub use density::{
    DEFAULT_LEVELS, DEFAULT_SUBSTEPS, DensityError, ForceHold, GAIN_NAMES, Integrator, Interval, LogDensity,
    NoiseModel, ParamDual, Posterior, Transition, Velocity, force_profile, param_jacobian_with, posterior,
    posterior_with, transitions,
};
pub use diagnostics::{
    BOUND_FRACTION, Bound, Summary, at_bound, ebfmi, ess_bulk, ess_tail, hdi, mcse_mean, rhat, summarize,
};
pub use error::LearnError;
pub use evaluate::{Prediction, Rollout, evaluate, predict};
pub use force_error::{
    FORCE_NOISE_NAMES, ForceErrorPosterior, ForceSample, Smoother, force_error_posterior, force_samples,
};
pub use sampler::{ChainDraws, MassMatrix, SamplerConfig, Samples, find_start, sample};
pub use transform::ParamTransform;

/// The command-line name of a model family: `point-mass`, `two-wheel`, `friction-only`.
pub fn model_cli_name(kind: caster_model::ModelKind) -> &'static str {
    match kind {
        caster_model::ModelKind::PointMassWheel => "point-mass",
        caster_model::ModelKind::TwoWheel => "two-wheel",
        caster_model::ModelKind::FrictionOnly => "friction-only",
    }
}

/// The model family a command-line name denotes (also accepts the snake_case file names).
pub fn parse_model(name: &str) -> Option<caster_model::ModelKind> {
    caster_model::ModelKind::ALL
        .into_iter()
        .find(|k| model_cli_name(*k) == name || k.name() == name)
}
