//! Bayesian regression of object dynamics parameters by NUTS, with ArviZ-equivalent diagnostics and model evaluation.
//!
//! Data come in as dataset CSV text ([`parse_trajectory`]).
//! [`force_error_posterior`], the default, builds the log density of a model
//! family's parameters Φ and noise scales from the force the measured motion
//! needs against the force measured (the model crate's inverse dynamics, the
//! one-axis sensor's unseen lateral force integrated out); [`posterior`] is
//! the alternative, a Gaussian one-step prediction through
//! `caster_model::Dynamics::step`. Both take truncated-normal priors and
//! give gradients by forward-mode duals. [`sample`] runs
//! seeded NUTS chains (nuts-rs) in parallel; [`summarize`] gives mean, sd,
//! 94% HDI, MCSE, bulk and tail ESS and R̂; [`evaluate`] predicts held-out
//! trajectories with and without feedback. No IO here: `cargo xtask learn`
//! and `cargo xtask evaluate-models` read and write the files. See `docs/learner.md`.
//!
//! Your own object: its file (the schema of `docs/scenarios.md`, which sets
//! the legs and the priors) and its force and motion logs (the CSV columns of
//! `docs/datasets.md`), here the walker's first ten training trajectories,
//! sampled with short chains (`cargo xtask learn` runs 4 × (1000 + 5000)).
//! The file is read by `caster-scenario` (a dependency of yours beside this
//! crate and `caster-model`). An `ObjectSpec` built in code serves as well;
//! its priors need only cover the model families you learn
//! (`ObjectSpec::validate_geometry` checks the rest, as the posteriors do;
//! `validate` asks for all three families' priors, as the scenario files do):
//!
//! ```
//! use caster_learner::{
//!     Bound, SamplerConfig, Smoother, at_bound, force_error_posterior, parse_trajectory, sample, summarize,
//! };
//! use caster_model::ModelKind;
//!
//! let spec = caster_scenario::parse_object(include_str!("../../../scenarios/objects/walker.toml"), "walker.toml")?;
//! let logs = [
//!     include_str!("../../../datasets/walker/train/000.csv"),
//!     include_str!("../../../datasets/walker/train/001.csv"),
//!     include_str!("../../../datasets/walker/train/002.csv"),
//!     include_str!("../../../datasets/walker/train/003.csv"),
//!     include_str!("../../../datasets/walker/train/004.csv"),
//!     include_str!("../../../datasets/walker/train/005.csv"),
//!     include_str!("../../../datasets/walker/train/006.csv"),
//!     include_str!("../../../datasets/walker/train/007.csv"),
//!     include_str!("../../../datasets/walker/train/008.csv"),
//!     include_str!("../../../datasets/walker/train/009.csv"),
//! ];
//! let data = logs
//!     .iter()
//!     .enumerate()
//!     .map(|(i, text)| parse_trajectory(text, &format!("{i:03}.csv"), spec.legs.len()))
//!     .collect::<Result<Vec<_>, _>>()?;
//! let density = force_error_posterior(ModelKind::PointMassWheel, &spec, &data, Smoother::DEFAULT)?;
//! let config = SamplerConfig { chains: 2, tune: 300, draws: 300, ..SamplerConfig::default() };
//! let samples = sample(density.as_ref(), &config)?;
//! let support = density.support(); // each parameter's prior bounds
//! for (j, name) in samples.names.iter().enumerate() {
//!     let s = summarize(&samples.column(j))?;
//!     // An HDI piled against a prior bound: the data want a value the prior
//!     // forbids (widen the prior, or read it as model error; here Φ1's y_c).
//!     let piled = at_bound((s.hdi_3, s.hdi_97), support[j]).map_or("", |b| b.name());
//!     println!("{name}: mean {:.3}, 94% HDI [{:.3}, {:.3}], R-hat {:.3} {piled}", s.mean, s.hdi_3, s.hdi_97, s.r_hat);
//! }
//! let y_c = samples.names.iter().position(|n| n == "y_c").unwrap();
//! let s = summarize(&samples.column(y_c))?;
//! assert_eq!(at_bound((s.hdi_3, s.hdi_97), support[y_c]), Some(Bound::Upper), "{s:?}");
//! let m = summarize(&samples.column(samples.names.iter().position(|n| n == "m").unwrap()))?;
//! // The plant's walker is 2.5 kg; these ten logs and short chains give a mean of 3.1 kg, HDI [1.8, 4.4].
//! assert!(m.r_hat < 1.05 && m.hdi_3 > 1.0 && m.hdi_97 < 6.0, "{m:?}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod data;
pub mod density;
pub mod diagnostics;
pub mod error;
pub mod evaluate;
pub mod force_error;
pub mod sampler;
pub mod transform;

pub use caster_model::GradDual;
pub use data::{COLUMN_LIMITS, COLUMNS, Trajectory, parse_trajectory};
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
pub use sampler::{
    ChainDraws, MAX_CHAINS, MAX_DRAW_BYTES, MAX_ITERATIONS, MIN_TUNE, MassMatrix, SamplerConfig, Samples, draw_bytes,
    find_start, sample,
};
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
