//! Planar dynamics of legged, wheeled objects and the robot that moves them.
//!
//! The paper's three object models (point mass on a wheel, two wheels,
//! friction only) are written once, generic over the scalar type, so the same
//! equations give plain `f64` simulation, exact MPC Jacobians and learner
//! gradients through forward-mode dual numbers. See `docs/model.md`.
//!
//! ```
//! use caster_model::{Dynamics, PointMassWheel, PointMassWheelParams, StepConfig, Vec2, jacobians};
//! use nalgebra::SVector;
//!
//! let p = PointMassWheelParams { m: 2.5, inertia: 0.2, x_c: 0.0, y_c: 0.05, mu_x: 40.0, mu_y: 4.0, theta_mu: 0.0 };
//! let x = SVector::<f64, 6>::new(1.0, 1.0, 0.0, 0.0, 0.0, 0.0); // pose and velocity of the object frame
//! let force = Vec2::new(0.0, 5.0); // world-frame force at the grasped leg [N]
//! let leg = Vec2::new(0.25, -0.2); // that leg in the object frame [m]
//! let next = PointMassWheel::step(&x, &force, &leg, &p, &StepConfig::PAPER);
//! let j = jacobians::<PointMassWheel, 6, 7>(&x, &force, &leg, &p, &StepConfig::PAPER);
//! assert_eq!(j.f, next); // the dual pass computes the same step, plus exact A = ∂f/∂x, B = ∂f/∂u
//! assert!(next[4] > 0.0); // pushed along +y, it starts rolling along +y
//! ```

pub mod dual;
pub mod dynamics;
pub mod error;
pub mod exact;
pub mod linearize;
pub mod math;
pub mod object;
pub mod params;
pub mod polygon;
pub mod robot;

pub use dual::GradDual;
pub use dynamics::{DataState, Dynamics, FrictionOnly, ModelKind, PointMassWheel, StepConfig, TwoWheel};
pub use error::ModelError;
pub use linearize::{Jacobians, LinearStep, jacobians, linearize, param_jacobian};
pub use math::{Scalar, Vec2, wrap_angle};
pub use object::*;
pub use params::{Domain, FrictionOnlyParams, MAX_ANGLE, ParamSet, PointMassWheelParams, TwoWheelParams, check_params};
pub use polygon::{MAX_COORDINATE, PolygonError, check_convex_ccw, inside_convex_ccw};
pub use robot::{Create2, GripperForce, Twist};
