//! Planar dynamics of legged, wheeled objects and the robot that moves them.
//!
//! The paper's three object models (point mass on a wheel, two wheels,
//! friction only) are written once, generic over the scalar type, so the same
//! equations give plain `f64` simulation, exact MPC Jacobians and learner
//! gradients through forward-mode dual numbers. See `docs/model.md`.

pub mod dynamics;
pub mod error;
pub mod linearize;
pub mod math;
pub mod object;
pub mod params;
pub mod robot;

pub use dynamics::{Dynamics, FrictionOnly, ModelKind, PointMassWheel, StepConfig, TwoWheel};
pub use error::ModelError;
pub use linearize::{Jacobians, LinearStep, jacobians, linearize, param_jacobian};
pub use math::{Scalar, Vec2, wrap_angle};
pub use object::*;
pub use params::{Domain, FrictionOnlyParams, ParamSet, PointMassWheelParams, TwoWheelParams};
pub use robot::{Create2, GripperForce, Twist};
