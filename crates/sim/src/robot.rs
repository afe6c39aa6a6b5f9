//! The robot plant: a Create2 body on two traction-limited drive wheels with first-order, noisy wheel speeds.

use crate::body::{cross, perp, rot};
use crate::config::RobotPlant;
use caster_model::{Create2, Twist, Vec2};

/// The robot's true state.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotState {
    /// Axle centre in the world [m].
    pub position: Vec2<f64>,
    /// Heading [rad].
    pub theta: f64,
    /// Velocity of the axle centre [m/s].
    pub velocity: Vec2<f64>,
    /// Turn rate [rad/s].
    pub omega: f64,
    /// Hub speeds of the left and right wheels [m/s].
    pub wheels: [f64; 2],
    /// The wheel speeds the motor controllers track this control period [m/s].
    pub wheel_targets: [f64; 2],
}

impl RobotState {
    /// A robot at rest at pose (x, y, θ).
    pub fn at_rest(pose: [f64; 3]) -> Self {
        RobotState {
            position: Vec2::new(pose[0], pose[1]),
            theta: pose[2],
            velocity: Vec2::zeros(),
            omega: 0.0,
            wheels: [0.0; 2],
            wheel_targets: [0.0; 2],
        }
    }

    /// The pose (x, y, θ).
    pub fn pose(&self) -> [f64; 3] {
        [self.position.x, self.position.y, self.theta]
    }

    /// World velocity of the body-fixed point at world position `p`.
    pub fn point_velocity(&self, p: Vec2<f64>) -> Vec2<f64> {
        self.velocity + perp(p - self.position) * self.omega
    }
}

/// Sets the wheel targets from an already clipped command plus noise, never
/// beyond the wheels' speed limit.
pub fn set_targets(state: &mut RobotState, robot: &Create2, cmd: Twist, noise: [f64; 2]) {
    let (l, r) = robot.wheel_speeds(cmd);
    let m = robot.max_speed;
    state.wheel_targets = [(l + noise[0]).clamp(-m, m), (r + noise[1]).clamp(-m, m)];
}

/// Advances the robot by `h` under external force `f_ext` applied at world
/// point `p_ext` summed into a force and a torque about the axle centre.
pub fn substep(
    state: &mut RobotState,
    robot: &Create2,
    plant: &RobotPlant,
    gravity: f64,
    force: Vec2<f64>,
    torque: f64,
    h: f64,
) {
    let alpha = (h / plant.wheel_tau).min(1.0);
    for j in 0..2 {
        state.wheels[j] += alpha * (state.wheel_targets[j] - state.wheels[j]);
    }
    let heading = rot(state.theta, Vec2::new(1.0, 0.0));
    let side = perp(heading);
    let limit = plant.traction_mu * plant.mass * gravity / 2.0;
    // Tire forces saturate smoothly at the traction limit: F = F_max tanh(k s / F_max).
    let tire = |slip: f64| limit * (plant.traction_gain * slip / limit).tanh();
    let mut f = force;
    let mut tau = torque;
    for (j, offset) in [0.5 * robot.wheel_base, -0.5 * robot.wheel_base]
        .into_iter()
        .enumerate()
    {
        let arm = side * offset;
        let v = state.velocity + perp(arm) * state.omega;
        let wf = heading * tire(state.wheels[j] - v.dot(&heading)) + side * tire(-v.dot(&side));
        f += wf;
        tau += cross(arm, wf);
    }
    state.velocity += f * (h / plant.mass);
    state.omega += tau * (h / plant.inertia);
    state.position += state.velocity * h;
    state.theta += state.omega * h;
}
