//! The noisy plant: a contact-rich rigid-body simulator of legged objects and the robot.
//!
//! Empty until the simulator issue lands: this crate exports nothing yet.
