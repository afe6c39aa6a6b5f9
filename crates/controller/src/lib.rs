//! Leg selection (the paper's Algorithm 1) and the mode state machine (Algorithm 2), with repositioning.
//!
//! [`MpcPlanner::opt`] plans the manipulation for every graspable leg with the
//! solver's `opt_manipulate`, costs each leg by manipulation, robot motion,
//! repositioning (found by simulating the plan) and re-grasping, and picks the
//! cheapest. [`Controller`] runs the modes over any [`Planner`], which keeps
//! the transitions testable without a solver. See `docs/controller.md`.

pub mod baseline;
pub mod config;
pub mod error;
pub mod geometry;
pub mod lqr;
pub mod machine;
pub mod mpc;
pub mod planner;

pub use baseline::LqrControl;
pub use config::{ControllerConfig, MAX_HORIZON, MAX_WEIGHT, NodeSolverChoice, Schedule};
pub use error::ControllerError;
pub use geometry::{ObjectGeometry, go_to, grasp_target, segment_distance, steer_gripper};
pub use lqr::{Tracker, tv_lqr};
pub use machine::{ControlInput, Controller, Decision, GripperCommand, Mode, Planner};
pub use mpc::MpcControl;
pub use planner::{Choice, LegCosts, MpcPlanner, OptCache, SolveLog, can_grasp, select};
