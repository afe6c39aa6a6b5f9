//! Mixed-integer convex MPC for moving a legged object (or the robot) among polygon obstacles.
//!
//! The paper's problems (`opt_manipulate`, `opt_motion`, `nominal_traj`) are
//! built as MIQPs: Big-M "outside at least one side" rows for every parry2d
//! polygon, inflated by the planned body's clearance, with M from the
//! variable bounds and a presolve that drops unreachable sides. They are
//! solved by our own branch and bound over QP relaxations ([`ActiveSetNode`],
//! a dual active-set method on the relaxation condensed along the dynamics,
//! or [`ClarabelNode`]), which reports its outcome as an explicit [`Status`]. Any problem can be written
//! as free MPS for Gurobi or SCIP to check. See `docs/solver.md`.

pub mod active_set;
pub mod bnb;
pub mod error;
pub mod miqp;
pub mod mpc;
pub mod mps;
pub mod node;
pub mod obstacles;
pub mod route;

pub use active_set::{ActiveSetCounts, ActiveSetNode};
pub use bnb::{BnbSettings, Branching, Solution, Stats, Status, solve};
pub use error::SolverError;
pub use miqp::{Miqp, Row, Sense};
pub use mpc::{
    Built, Footprint, ForceLimits, Horizon, ManipulationProblem, MotionProblem, Plan, Scene, SoftClearance, WarmStart,
    Weights, nominal_states, nominal_traj, nominal_traj_stepped, opt_manipulate, opt_motion,
};
pub use node::{ClarabelNode, NodeSolution, NodeSolver, NodeStatus};
pub use obstacles::{Bounds, HalfSpaces, Obstacle, Presolve, SideKey, inflate};
