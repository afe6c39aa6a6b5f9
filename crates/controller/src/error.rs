//! Typed errors of the controller: what it refuses to be built with.

/// Why a [`Controller`](crate::Controller) cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// A configuration value is out of range ([`ControllerConfig::validate`](crate::ControllerConfig::validate)).
    #[error("{0}")]
    Config(String),
    /// The robot description is unusable.
    #[error("robot: {0}")]
    Robot(#[from] caster_model::ModelError),
    /// The goal pose has a NaN or infinite coordinate: no plan could reach it,
    /// and every period would end with none.
    #[error("the goal {0:?} is not finite")]
    Goal([f64; 3]),
}
