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
//!
//! One MPC step for your own object and room: a nominal path round a table,
//! the dynamics linearized along it, and the manipulation MIQP solved.
//!
//! ```
//! use caster_model::{PointMassWheel, PointMassWheelParams, StepConfig, Vec2, linearize};
//! use caster_solver::{
//!     ActiveSetNode, BnbSettings, Bounds, ForceLimits, Horizon, ManipulationProblem, Obstacle, Scene,
//!     Weights, nominal_states, nominal_traj, opt_manipulate,
//! };
//! use nalgebra::SVector;
//!
//! // A 5 m × 4 m room with a table in it (any convex polygon, its vertices counter-clockwise).
//! let table = Obstacle::from_points("table", &[[2.2, 1.5], [2.8, 1.5], [2.8, 2.5], [2.2, 2.5]])?;
//! let scene = Scene { walls: Bounds { x_lo: 0.0, x_hi: 5.0, y_lo: 0.0, y_hi: 4.0 }, obstacles: vec![table] };
//! let (start, goal) = ([1.7, 2.0, 0.0], [4.0, 2.0, 0.0]);
//! let horizon = Horizon { steps: 15, dt: 0.1, rate: [0.3, 0.3, 0.5], terminal: None };
//! let weights = Weights {
//!     path_position: 1.0,
//!     path_heading: 0.05,
//!     terminal_position: 10.0,
//!     terminal_heading: 1.0,
//!     effort: 1e-4,
//! };
//! let clearance = 0.3; // kept between the object's origin and the room [m]
//! let settings = BnbSettings::new().with_gap(0.02, 1e-6)?;
//!
//! let nominal = nominal_traj(start, goal, &horizon, &weights, &scene, clearance)?
//!     .solve(&mut ActiveSetNode::default(), &settings, None)?;
//! // A solve that finds nothing is not an error: its status says why, and its plan is empty.
//! assert!(nominal.status.has_plan(), "no nominal path: {:?}", nominal.status);
//! let p = PointMassWheelParams { m: 2.5, inertia: 0.15, x_c: 0.0, y_c: 0.0, mu_x: 50.0, mu_y: 15.0, theta_mu: 0.0 };
//! let leg = Vec2::new(-0.25, 0.2); // the grasped leg in the object frame [m]
//! let states = nominal_states::<6>(&nominal.poses(), horizon.dt);
//! let inputs = vec![Vec2::zeros(); horizon.steps];
//! let linear = linearize::<PointMassWheel, 6, 7>(&states, &inputs, &leg, &p, &StepConfig::PAPER)?;
//!
//! let plan = opt_manipulate(&ManipulationProblem {
//!     start: SVector::<f64, 6>::new(start[0], start[1], start[2], 0.0, 0.0, 0.0),
//!     goal,
//!     linear: &linear,
//!     horizon,
//!     weights,
//!     force: ForceLimits { headings: vec![std::f64::consts::FRAC_PI_2], axial: 20.0, lateral: 10.0 },
//!     scene: &scene,
//!     clearance,
//!     step_clearance: None,
//!     force_rate: 0.0,
//!     previous_force: None,
//!     soft_clearance: None,
//!     footprint: None,
//! })?
//! .solve(&mut ActiveSetNode::default(), &settings, None)?;
//! assert!(plan.status.has_plan(), "{:?}", plan.status);
//! // Every planned position keeps the clearance: the table's Big-M rows hold.
//! assert!(plan.states.iter().all(|x| scene.clearance([x[0], x[1]]) >= clearance - 1e-6));
//! // It leaves the straight line to the goal, to pass the table on one side.
//! assert!((plan.states.last().unwrap()[1] - 2.0).abs() > 0.3);
//! println!("apply {:?} N at the leg; {} nodes", plan.inputs[0], plan.stats.nodes);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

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
    Built, Footprint, ForceLimits, Horizon, MAX_HORIZON_STEPS, ManipulationProblem, MotionProblem, Plan, Scene,
    SoftClearance, WarmStart, Weights, nominal_states, nominal_traj, nominal_traj_stepped, opt_manipulate, opt_motion,
};
pub use node::{ClarabelNode, NodeSolution, NodeSolver, NodeStatus};
pub use obstacles::{Bounds, HalfSpaces, Obstacle, Presolve, SideKey, inflate};
