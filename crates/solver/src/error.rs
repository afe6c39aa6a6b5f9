//! Typed errors of the solver.

/// What makes a problem unsolvable before the search starts.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolverError {
    /// Settings out of range.
    #[error("solver settings: {0}")]
    Settings(String),
    /// The MIQP is malformed (non-finite data, lb > ub, ...).
    #[error("malformed problem: {0}")]
    Problem(String),
    /// An MPC problem description is unusable.
    #[error("MPC problem field `{field}`: {reason}")]
    Mpc {
        /// The field.
        field: &'static str,
        /// Why.
        reason: String,
    },
    /// An MPS file could not be read back.
    #[error("MPS line {line}: {reason}")]
    Mps {
        /// 1-based line number.
        line: usize,
        /// Why.
        reason: String,
    },
}
