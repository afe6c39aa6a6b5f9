//! Leg selection (the paper's Algorithm 1) and the mode state machine (Algorithm 2).
//!
//! Empty until the controller issue lands: this crate exports nothing yet.
