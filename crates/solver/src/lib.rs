//! Mixed-integer convex MPC with Big-M polygon obstacles, solved by branch and bound.
//!
//! Empty until the solver issue lands: this crate exports nothing yet.
