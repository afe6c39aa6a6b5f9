//! Object files (`scenarios/objects/*.toml`) into validated [`ObjectSpec`]s.

use caster_model::ObjectSpec;

use crate::error::{ScenarioError, decode};

/// Parses an object description and checks it with [`ObjectSpec::validate`].
pub fn parse_object(text: &str, origin: &str) -> Result<ObjectSpec, ScenarioError> {
    let spec: ObjectSpec = decode(text, origin)?;
    spec.validate()
        .map_err(|e| ScenarioError::invalid(origin, e.field, e.reason))?;
    Ok(spec)
}
