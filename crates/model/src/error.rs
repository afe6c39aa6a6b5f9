//! Typed errors of the model crate.

use crate::params::Domain;

/// What can go wrong when building or evaluating a model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A parameter is non-finite or outside its physical domain.
    #[error("parameter `{name}` of {set} is {value}, which is not {domain:?}")]
    InvalidParameter {
        /// The parameter set's type name.
        set: &'static str,
        /// The field name.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// The domain it should lie in.
        domain: Domain,
    },
    /// A step configuration is unusable.
    #[error("invalid step configuration: {0}")]
    InvalidStep(String),
    /// A nominal trajectory has inconsistent lengths.
    #[error("nominal trajectory has {states} states and {inputs} inputs; it needs exactly one more state than inputs")]
    TrajectoryLength {
        /// Number of states given.
        states: usize,
        /// Number of inputs given.
        inputs: usize,
    },
    /// A value given to or computed by a linearization is NaN or infinite.
    #[error("the {what} at step {index} is not finite")]
    NonFinite {
        /// Which: `leg`, `state`, `input`, or the `linearization` computed from them.
        what: &'static str,
        /// The step.
        index: usize,
    },
    /// A robot description value is unusable.
    #[error("robot field `{field}` is {value}: {reason}")]
    InvalidRobot {
        /// The field name.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// A robot description value is past the largest accepted.
    #[error("robot field `{field}` is {value} {unit}: more than the largest accepted, {cap} {unit}")]
    RobotTooLarge {
        /// The field name.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// The largest value accepted.
        cap: f64,
        /// The field's unit.
        unit: &'static str,
    },
}
