//! The crate's error type and the TOML decoding step shared by every parser.

use serde::de::DeserializeOwned;

/// Why a scenario file is rejected.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ScenarioError {
    /// The text is not valid TOML or does not match the schema (missing,
    /// unknown or mistyped fields).
    #[error("{origin}:{line}:{column}: {message}")]
    Parse {
        /// The file the text came from.
        origin: String,
        /// 1-based line of the offending text (0 if TOML gave no location).
        line: usize,
        /// 1-based column, in characters (0 if TOML gave no location).
        column: usize,
        /// What TOML or the schema objects to.
        message: String,
    },
    /// The file parses but a value is unusable.
    #[error("{origin}: field `{field}`: {reason}")]
    Invalid {
        /// The file the value came from.
        origin: String,
        /// Path of the field, e.g. `legs[2].diameter` or `tasks[1].object_goal`.
        field: String,
        /// What is wrong, with the values involved.
        reason: String,
    },
}

impl ScenarioError {
    pub(crate) fn invalid(origin: &str, field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            origin: origin.to_string(),
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Decodes `text` as `T`, turning TOML's byte span into a line and column.
pub(crate) fn decode<T: DeserializeOwned>(text: &str, origin: &str) -> Result<T, ScenarioError> {
    toml::from_str(text).map_err(|e| {
        let (line, column) = e.span().map_or((0, 0), |span| line_column(text, span.start));
        ScenarioError::Parse {
            origin: origin.to_string(),
            line,
            column,
            message: e.message().trim().to_string(),
        }
    })
}

/// 1-based line and character column of byte `offset` in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    // A span always starts on a character boundary, but do not trust it blindly.
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_column_counts_from_one() {
        let text = "a = 1\nbé = 2\n";
        assert_eq!(line_column(text, 0), (1, 1));
        assert_eq!(line_column(text, 4), (1, 5));
        assert_eq!(line_column(text, 6), (2, 1));
        // "bé = " is 6 bytes but 5 characters.
        assert_eq!(line_column(text, 12), (2, 6));
        assert_eq!(line_column(text, 1000), (3, 1));
    }
}
