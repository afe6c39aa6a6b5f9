//! The robot: an iRobot Create2 differential drive carrying a revolute gripper ahead of its axle.

use crate::error::ModelError;
use crate::math::{Scalar, Vec2, c};
use crate::polygon::MAX_COORDINATE;
use serde::Deserialize;

/// A body-frame velocity command: forward speed `v` [m/s] and turn rate `omega` [rad/s].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Twist {
    /// Forward speed along the robot heading [m/s].
    pub v: f64,
    /// Angular velocity about +z [rad/s].
    pub omega: f64,
}

/// A force at the gripper split along the gripper axis (the robot heading) and across it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GripperForce {
    /// Component along the gripper axis: positive pushes, negative pulls [N].
    pub axial: f64,
    /// Component across the gripper axis, positive to the robot's left [N].
    pub lateral: f64,
}

/// The Create2 with the gripper, as read from `scenarios/robot.toml`.
///
/// The Create2's drive command takes a speed and a turning radius, which is
/// where the paper's curvature constraint comes from: either it drives
/// straight (ω = 0) or it turns with radius |v/ω| ≤ `max_radius`. Gentle
/// curves wider than `max_radius` are not available.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Create2 {
    /// Largest speed of either wheel, and so of the body, forward or back [m/s].
    pub max_speed: f64,
    /// Largest turning radius other than straight driving [m].
    pub max_radius: f64,
    /// Distance between the two drive wheels [m].
    pub wheel_base: f64,
    /// Radius of the round body, for collision checks [m].
    pub body_radius: f64,
    /// Distance of the gripper point ahead of the axle centre [m].
    pub gripper_offset: f64,
    /// Largest push or pull along the gripper axis [N].
    pub axial_force_max: f64,
    /// Largest force across the gripper axis before the grasp slips [N].
    pub lateral_force_max: f64,
}

impl Create2 {
    /// Largest wheel speed accepted [m/s]: twenty times the Create2's.
    pub const MAX_SPEED: f64 = 10.0;
    /// Largest wheel base, body radius and gripper offset accepted [m].
    pub const MAX_LENGTH: f64 = 10.0;
    /// Largest gripper force limit accepted [N].
    pub const MAX_FORCE: f64 = 1e5;

    /// Checks every field is finite, positive and geometrically consistent.
    pub fn validate(&self) -> Result<(), ModelError> {
        // Caps past which the inputs are not a mobile manipulator any more
        // but a unit slip or a typo; beyond them the planner's bounds
        // (2·max_speed/wheel_base, positions from gripper_offset) can
        // overflow or swamp the problem's other scales.
        let fields = [
            ("max_speed", self.max_speed, Self::MAX_SPEED, "m/s"),
            ("max_radius", self.max_radius, MAX_COORDINATE, "m"),
            ("wheel_base", self.wheel_base, Self::MAX_LENGTH, "m"),
            ("body_radius", self.body_radius, Self::MAX_LENGTH, "m"),
            ("gripper_offset", self.gripper_offset, Self::MAX_LENGTH, "m"),
            ("axial_force_max", self.axial_force_max, Self::MAX_FORCE, "N"),
            ("lateral_force_max", self.lateral_force_max, Self::MAX_FORCE, "N"),
        ];
        for (field, value, cap, unit) in fields {
            if !(value.is_finite() && value > 0.0) {
                return Err(ModelError::InvalidRobot {
                    field,
                    value,
                    reason: "must be finite and positive",
                });
            }
            if value > cap {
                return Err(ModelError::RobotTooLarge {
                    field,
                    value,
                    cap,
                    unit,
                });
            }
        }
        if self.gripper_offset < self.body_radius {
            return Err(ModelError::InvalidRobot {
                field: "gripper_offset",
                value: self.gripper_offset,
                reason: "the gripper must reach beyond the body radius",
            });
        }
        // Both wheels sit under the round body; a wider axle would let the
        // kinematics turn faster than any body of that radius can.
        if self.wheel_base > 2.0 * self.body_radius {
            return Err(ModelError::InvalidRobot {
                field: "wheel_base",
                value: self.wheel_base,
                reason: "the wheels must fit under the body: at most twice body_radius",
            });
        }
        if self.lateral_force_max > self.axial_force_max {
            return Err(ModelError::InvalidRobot {
                field: "lateral_force_max",
                value: self.lateral_force_max,
                reason: "the lateral limit cannot exceed the axial limit",
            });
        }
        Ok(())
    }

    /// The largest turn rate, reached turning in place with both wheels at full speed.
    pub fn max_omega(&self) -> f64 {
        2.0 * self.max_speed / self.wheel_base
    }

    /// Whether a command respects the wheel-speed and curvature limits, to `tol`.
    pub fn is_feasible(&self, cmd: Twist, tol: f64) -> bool {
        let (left, right) = self.wheel_speeds(cmd);
        let wheels_ok = left.abs() <= self.max_speed + tol && right.abs() <= self.max_speed + tol;
        let curvature_ok = cmd.omega == 0.0 || cmd.v.abs() <= self.max_radius * cmd.omega.abs() + tol;
        cmd.v.is_finite() && cmd.omega.is_finite() && wheels_ok && curvature_ok
    }

    /// Wheel speeds (left, right) that realise the command.
    pub fn wheel_speeds(&self, cmd: Twist) -> (f64, f64) {
        let half = 0.5 * self.wheel_base * cmd.omega;
        (cmd.v - half, cmd.v + half)
    }

    /// The body command that the wheel speeds (left, right) produce.
    pub fn twist_from_wheels(&self, left: f64, right: f64) -> Twist {
        Twist {
            v: 0.5 * (left + right),
            omega: (right - left) / self.wheel_base,
        }
    }

    /// Maps any command onto the feasible set; feasible commands come back unchanged.
    ///
    /// A gentle curve (|v/ω| > `max_radius`) becomes whichever is nearer of
    /// driving straight and turning at `max_radius`. Then, if a wheel would
    /// exceed `max_speed`, both v and ω are scaled down by the same factor,
    /// which keeps the turning radius, as the Create2 firmware does. A
    /// non-finite command is treated as a stop.
    pub fn clip(&self, cmd: Twist) -> Twist {
        if !(cmd.v.is_finite() && cmd.omega.is_finite()) {
            return Twist { v: 0.0, omega: 0.0 };
        }
        let mut out = cmd;
        if out.omega != 0.0 && out.v.abs() > self.max_radius * out.omega.abs() {
            let to_straight = out.omega.abs();
            let arc_omega = out.omega.signum() * out.v.abs() / self.max_radius;
            let to_arc = (arc_omega - out.omega).abs();
            out.omega = if to_straight <= to_arc { 0.0 } else { arc_omega };
        }
        let (left, right) = self.wheel_speeds(out);
        let peak = left.abs().max(right.abs());
        if peak > self.max_speed {
            // A hair under the exact ratio so rounding never leaves a wheel above the limit.
            let scale = self.max_speed / peak * (1.0 - 4.0 * f64::EPSILON);
            out.v *= scale;
            out.omega *= scale;
        }
        out
    }

    /// Pose after driving `cmd` for `dt` seconds from `pose` = (x, y, θ), exactly
    /// along the arc (or the straight line) the command describes.
    pub fn step<T: Scalar>(&self, pose: [T; 3], v: T, omega: T, dt: f64) -> [T; 3] {
        let [x, y, theta] = pose;
        let dtheta = omega * dt;
        // sin(x)/x and (1 - cos x)/x, written so they stay smooth through x = 0
        // (and so keep exact derivatives there).
        let (sinc, cosc) = if dtheta.re().abs() < 1e-4 {
            let d2 = dtheta * dtheta;
            (c::<T>(1.0) - d2 / 6.0, dtheta * 0.5 - d2 * dtheta / 24.0)
        } else {
            (dtheta.sin() / dtheta, (c::<T>(1.0) - dtheta.cos()) / dtheta)
        };
        let dist = v * dt;
        let (s, co) = theta.sin_cos();
        let forward = dist * sinc;
        let left = dist * cosc;
        [x + co * forward - s * left, y + s * forward + co * left, theta + dtheta]
    }

    /// World position of the gripper point for a robot at `pose` = (x, y, θ).
    pub fn gripper_point<T: Scalar>(&self, pose: [T; 3]) -> Vec2<T> {
        let (s, co) = pose[2].sin_cos();
        Vec2::new(pose[0] + co * self.gripper_offset, pose[1] + s * self.gripper_offset)
    }

    /// Splits a world-frame force at the gripper into gripper-axis components,
    /// for a robot heading `theta`.
    pub fn gripper_force(&self, theta: f64, force: Vec2<f64>) -> GripperForce {
        let (s, co) = theta.sin_cos();
        GripperForce {
            axial: co * force.x + s * force.y,
            lateral: -s * force.x + co * force.y,
        }
    }

    /// Whether the gripper can exert the world-frame `force` with the robot heading
    /// `theta`, given the lateral limit for the grasped object.
    pub fn force_feasible(&self, theta: f64, force: Vec2<f64>, lateral_force_max: f64) -> bool {
        let g = self.gripper_force(theta, force);
        g.axial.abs() <= self.axial_force_max && g.lateral.abs() <= lateral_force_max.min(self.axial_force_max)
    }
}
