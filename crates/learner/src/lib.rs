//! Bayesian regression of object dynamics parameters by MCMC (NUTS).
//!
//! Empty until the learner issue lands: this crate exports nothing yet.
