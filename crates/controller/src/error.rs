//! Typed errors of the controller: what it refuses to be built with.

/// Why a [`Controller`](crate::Controller) cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// A configuration value is out of range ([`ControllerConfig::validate`](crate::ControllerConfig::validate)).
    #[error("{0}")]
    Config(String),
    /// The object's geometry is unusable ([`ObjectGeometry::validate`](crate::ObjectGeometry::validate)).
    #[error("{0}")]
    Object(String),
    /// The robot description is unusable.
    #[error("robot: {0}")]
    Robot(#[from] caster_model::ModelError),
    /// The goal pose has a NaN or infinite coordinate: no plan could reach it,
    /// and every period would end with none.
    #[error("the goal {0:?} is not finite")]
    Goal([f64; 3]),
    /// The object's footprint at the goal pose reaches into the walls or an
    /// obstacle, by the planner's distance to the room at points 2 cm apart
    /// along the footprint's edges (so an obstacle's corner poking in
    /// between two points by less than about 1 cm, or an obstacle wholly
    /// under the footprint, is not seen): it can never stand there, and
    /// every plan towards it would fail.
    #[error("the goal {goal:?}: the object's footprint there is {depth:.3} m inside the room's walls or an obstacle")]
    GoalBlocked {
        /// The goal pose (x, y, θ).
        goal: [f64; 3],
        /// How deep the footprint's deepest sampled point is [m].
        depth: f64,
    },
}
