//! Typed errors of the simulator.

/// What can stop a simulation from being built or stepped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A configuration value is unusable.
    #[error("simulator setting `{field}` is {value}: {reason}")]
    Config {
        /// The dotted field name.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// The room cannot be simulated (walls or obstacles built in code that
    /// the room file's parser would refuse).
    #[error("room `{room}`: {reason}")]
    Room {
        /// The room's name.
        room: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The object description cannot be simulated.
    #[error("object `{object}`: {reason}")]
    Object {
        /// The object's name.
        object: String,
        /// Why it cannot be simulated.
        reason: String,
    },
    /// A learned-model plant was given unusable parameters.
    #[error("model plant: {0}")]
    Model(#[from] caster_model::ModelError),
    /// An initial state is non-finite or beyond the coordinate cap.
    #[error("initial {what} {value:?} is not finite within ±{} m", caster_model::MAX_COORDINATE)]
    Initial {
        /// Which pose.
        what: &'static str,
        /// Its value.
        value: [f64; 3],
    },
    /// The simulated state became NaN or infinite: a parameter or setting far
    /// outside any physical range that the checks let through.
    #[error(
        "the simulation diverged at t = {t:.2} s (the object's or the robot's state is not finite): \
         check the object's or the model's parameters"
    )]
    Diverged {
        /// Simulated time [s].
        t: f64,
    },
    /// A command is non-finite; the plant refuses it rather than guessing.
    #[error("command v = {v}, ω = {omega} is not finite")]
    Command {
        /// Forward speed.
        v: f64,
        /// Turn rate.
        omega: f64,
    },
}
