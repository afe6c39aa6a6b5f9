//! The noisy plant: a contact-rich rigid-body simulator of legged objects and the robot that moves them.
//!
//! `hifi` mode builds the object from its file's ground truth (fixed wheels,
//! swivel casters with trail, glides with Coulomb friction), richer than any
//! learned model; `model` mode moves it by one of the three learned model
//! families instead. Both share the robot (traction-limited drive wheels,
//! first-order noisy wheel speeds), the spring-damper grasp that slips past
//! the gripper's lateral limit, exact room collision checks, and the
//! motion-capture and force sensors. The robot body pushes on the object's
//! other legs in `hifi` mode only; `model` mode, whose learned families
//! have no such force, measures the overlap instead (`leg_overlap`).
//! Every random draw comes from one seeded ChaCha8 stream. See `docs/sim.md`.

pub mod body;
pub mod collision;
pub mod config;
pub mod contact;
pub mod dataset;
pub mod error;
pub mod filter;
pub mod plant;
pub mod robot;
pub mod world;

pub use body::{BodyState, PlantLeg, PlantObject};
pub use collision::Body;
pub use config::{BodyContact, ForceSensor, GraspConfig, Mocap, RobotPlant, SimConfig};
pub use error::SimError;
pub use filter::{Butterworth, FilterError};
pub use plant::{LearnedParams, Plant, ProcessNoise};
pub use world::{
    Event, EventKind, Gripper, MAX_PHYSICS_SUBSTEPS, MODEL_REST_TIME, Observation, Sim, Truth, physics_substeps,
};
