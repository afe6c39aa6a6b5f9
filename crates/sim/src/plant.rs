//! Which dynamics move the object: the contact plant (`hifi`) or a learned model family with given parameters (`model`).

use crate::error::SimError;
use caster_model::{FrictionOnlyParams, PointMassWheelParams, TwoWheelParams};

/// Parameters of one of the three learned model families.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LearnedParams {
    /// Model 1, Φ1.
    PointMassWheel(PointMassWheelParams),
    /// Model 2, Φ2.
    TwoWheel(TwoWheelParams),
    /// Model 3, Φ3.
    FrictionOnly(FrictionOnlyParams),
}

impl LearnedParams {
    /// Checks the parameters are inside their physical domains.
    pub fn validate(&self) -> Result<(), SimError> {
        match self {
            LearnedParams::PointMassWheel(p) => p.validate()?,
            LearnedParams::TwoWheel(p) => p.validate()?,
            LearnedParams::FrictionOnly(p) => p.validate()?,
        }
        Ok(())
    }
}

/// Gaussian noise added to the object's state once per control period in
/// `model` mode, standing in for everything the model leaves out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProcessNoise {
    /// Position [m].
    pub position_sd: f64,
    /// Heading [rad].
    pub angle_sd: f64,
    /// Linear velocity [m/s] (inertial models only).
    pub velocity_sd: f64,
    /// Angular velocity [rad/s] (inertial models only).
    pub angular_velocity_sd: f64,
}

impl ProcessNoise {
    /// No process noise.
    pub const NONE: ProcessNoise = ProcessNoise {
        position_sd: 0.0,
        angle_sd: 0.0,
        velocity_sd: 0.0,
        angular_velocity_sd: 0.0,
    };

    fn validate(&self) -> Result<(), SimError> {
        for (field, value) in [
            ("process_noise.position_sd", self.position_sd),
            ("process_noise.angle_sd", self.angle_sd),
            ("process_noise.velocity_sd", self.velocity_sd),
            ("process_noise.angular_velocity_sd", self.angular_velocity_sd),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(SimError::Config {
                    field,
                    value,
                    reason: "must be finite and non-negative",
                });
            }
        }
        Ok(())
    }
}

/// The object's dynamics in a simulation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Plant {
    /// The contact plant built from the object file's ground truth: wheels,
    /// swivel casters and glides under a rigid body.
    Hifi,
    /// A learned model family with the given (e.g. posterior-drawn)
    /// parameters plus process noise, as the paper's simulation trials use.
    Model {
        /// The model and its parameters.
        params: LearnedParams,
        /// Noise added every control period.
        noise: ProcessNoise,
    },
}

impl Plant {
    /// Checks a `model` plant's parameters and noise.
    pub fn validate(&self) -> Result<(), SimError> {
        match self {
            Plant::Hifi => Ok(()),
            Plant::Model { params, noise } => {
                params.validate()?;
                noise.validate()
            }
        }
    }
}
