//! Plant and sensor settings, built with validation so a simulator never runs on nonsense.

use crate::error::SimError;

/// The robot as a rigid body on two traction-limited drive wheels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotPlant {
    /// Mass of robot and gripper [kg] (a Create2 is about 3.6 kg).
    pub mass: f64,
    /// Rotational inertia about the axle centre [kg m²].
    pub inertia: f64,
    /// Time constant of the wheels' first-order velocity response [s].
    pub wheel_tau: f64,
    /// Standard deviation of the wheel-speed noise, redrawn every control period [m/s].
    pub wheel_noise_sd: f64,
    /// Tire stiffness: traction force per unit slip speed, per wheel [N s/m].
    pub traction_gain: f64,
    /// Tire-floor friction coefficient; traction saturates at μ times the wheel load.
    pub traction_mu: f64,
}

/// The gripper's grasp, modelled as a stiff spring-damper between gripper point and leg.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspConfig {
    /// Spring stiffness [N/m].
    pub stiffness: f64,
    /// Damping [N s/m].
    pub damping: f64,
    /// How far the gripper point may be from a leg's centre for a grasp to close [m].
    pub capture_distance: f64,
    /// Time constant of the low-pass applied to the lateral force before the
    /// slip check, so a single stiff-spring transient does not open the grasp [s].
    pub slip_filter_tau: f64,
}

/// Penalty contact between the robot body and the object's legs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyContact {
    /// Normal stiffness [N/m].
    pub stiffness: f64,
    /// Normal damping, on approach only [N s/m].
    pub damping: f64,
}

/// Motion capture: pose noise and latency.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mocap {
    /// Position noise standard deviation per axis [m].
    pub position_sd: f64,
    /// Heading noise standard deviation [rad].
    pub angle_sd: f64,
    /// Age of the pose a measurement reports [s].
    pub latency: f64,
}

/// The one-axis force sensor on the gripper.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceSensor {
    /// Noise standard deviation, per measured axis [N].
    pub noise_sd: f64,
    /// Whether it also measures across the gripper axis (a two-axis sensor).
    /// The paper's robot had a one-axis sensor, so this is `false` by default.
    pub lateral: bool,
}

/// Everything about the plant that is not the object or the room.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimConfig {
    /// Control (and sampling) period [s].
    pub control_dt: f64,
    /// Largest physics substep [s]; the step actually used also respects the
    /// stiffest contact (see `docs/sim.md`).
    pub max_physics_dt: f64,
    /// Gravitational acceleration, for contact loads [m/s²].
    pub gravity: f64,
    /// The robot plant.
    pub robot: RobotPlant,
    /// The grasp.
    pub grasp: GraspConfig,
    /// Robot body against legs.
    pub body_contact: BodyContact,
    /// Motion capture.
    pub mocap: Mocap,
    /// Force sensor.
    pub force_sensor: ForceSensor,
}

impl Default for SimConfig {
    /// The documented defaults of `docs/sim.md`: 10 Hz control, ≤ 1 ms physics,
    /// 1 mm / 0.005 rad motion capture without latency.
    fn default() -> Self {
        SimConfig {
            control_dt: 0.1,
            max_physics_dt: 1e-3,
            gravity: 9.81,
            robot: RobotPlant {
                mass: 3.6,
                inertia: 0.06,
                wheel_tau: 0.08,
                wheel_noise_sd: 0.005,
                traction_gain: 400.0,
                traction_mu: 0.8,
            },
            grasp: GraspConfig {
                stiffness: 2000.0,
                damping: 40.0,
                capture_distance: 0.03,
                slip_filter_tau: 0.05,
            },
            body_contact: BodyContact {
                stiffness: 5000.0,
                damping: 50.0,
            },
            mocap: Mocap {
                position_sd: 0.001,
                angle_sd: 0.005,
                latency: 0.0,
            },
            force_sensor: ForceSensor {
                noise_sd: 0.2,
                lateral: false,
            },
        }
    }
}

impl SimConfig {
    /// Checks every field: finite, positive where a zero would divide or stall,
    /// non-negative for noise and latency.
    pub fn validate(&self) -> Result<(), SimError> {
        let positive = [
            ("control_dt", self.control_dt),
            ("max_physics_dt", self.max_physics_dt),
            ("gravity", self.gravity),
            ("robot.mass", self.robot.mass),
            ("robot.inertia", self.robot.inertia),
            ("robot.wheel_tau", self.robot.wheel_tau),
            ("robot.traction_gain", self.robot.traction_gain),
            ("robot.traction_mu", self.robot.traction_mu),
            ("grasp.stiffness", self.grasp.stiffness),
            ("grasp.capture_distance", self.grasp.capture_distance),
            ("grasp.slip_filter_tau", self.grasp.slip_filter_tau),
            ("body_contact.stiffness", self.body_contact.stiffness),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(SimError::Config {
                    field,
                    value,
                    reason: "must be finite and positive",
                });
            }
        }
        let non_negative = [
            ("robot.wheel_noise_sd", self.robot.wheel_noise_sd),
            ("grasp.damping", self.grasp.damping),
            ("body_contact.damping", self.body_contact.damping),
            ("mocap.position_sd", self.mocap.position_sd),
            ("mocap.angle_sd", self.mocap.angle_sd),
            ("mocap.latency", self.mocap.latency),
            ("force_sensor.noise_sd", self.force_sensor.noise_sd),
        ];
        for (field, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(SimError::Config {
                    field,
                    value,
                    reason: "must be finite and non-negative",
                });
            }
        }
        if self.max_physics_dt > self.control_dt {
            return Err(SimError::Config {
                field: "max_physics_dt",
                value: self.max_physics_dt,
                reason: "must not exceed control_dt",
            });
        }
        Ok(())
    }
}
