//! The robot file (`scenarios/robot.toml`) into a validated [`Create2`].

use caster_model::{Create2, ModelError};

use crate::error::{ScenarioError, decode};

/// Parses the robot description and checks it with [`Create2::validate`].
pub fn parse_robot(text: &str, origin: &str) -> Result<Create2, ScenarioError> {
    let robot: Create2 = decode(text, origin)?;
    robot.validate().map_err(|e| match e {
        ModelError::InvalidRobot { field, value, reason } => {
            ScenarioError::invalid(origin, field, format!("{value}: {reason}"))
        }
        other => ScenarioError::invalid(origin, "", other.to_string()),
    })?;
    Ok(robot)
}
