//! The data-collection protocol: seeded push and pull trials that record force and motion at 10 Hz, as the paper's
//! learning data was recorded. No files here; `cargo xtask datasets` writes them.

use crate::collision::{Body, disk_contact};
use crate::config::SimConfig;
use crate::error::SimError;
use crate::filter::Butterworth;
use crate::plant::Plant;
use crate::world::{EventKind, Gripper, Observation, Sim};
use caster_model::{Create2, ObjectSpec, Twist, Vec2, wrap_angle};
use caster_scenario::{Rect, Room};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How trials are recorded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Protocol {
    /// Trials per object.
    pub trials: usize,
    /// How many of them form the training split (the rest are the test split).
    pub train: usize,
    /// Shortest kept trial [s].
    pub min_duration: f64,
    /// Longest trial [s].
    pub max_duration: f64,
    /// Force filter order (the paper: 6th-order Butterworth).
    pub filter_order: usize,
    /// Force filter cutoff [Hz].
    pub filter_cutoff_hz: f64,
    /// Draws allowed per trial before the protocol gives up on an object.
    pub max_attempts: usize,
}

impl Protocol {
    /// The paper's protocol: 70 trials (50 train, 20 test) of 5–15 s, force
    /// filtered by a 6th-order Butterworth; our cutoff is 2 Hz.
    pub const PAPER: Protocol = Protocol {
        trials: 70,
        train: 50,
        min_duration: 5.0,
        max_duration: 15.0,
        filter_order: 6,
        filter_cutoff_hz: 2.0,
        max_attempts: 40,
    };

    /// The most trials a protocol records per object: each is kept in memory
    /// until written, and the paper's 70 are a small fraction of it.
    pub const MAX_TRIALS: usize = 100_000;

    /// Checks the protocol: 1 to [`Self::MAX_TRIALS`] trials with `train` of
    /// them at most, durations finite with 0 < min ≤ max, and at least one
    /// attempt per trial. (The filter's order and cutoff are the filter's to check.)
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |field, value: f64, reason| Err(SimError::Config { field, value, reason });
        if !(1..=Self::MAX_TRIALS).contains(&self.trials) {
            return bad("protocol.trials", self.trials as f64, "must be from 1 to 100000");
        }
        if self.train > self.trials {
            return bad("protocol.train", self.train as f64, "must be at most `trials`");
        }
        if !(self.min_duration.is_finite() && self.min_duration > 0.0) {
            return bad(
                "protocol.min_duration",
                self.min_duration,
                "must be finite and positive",
            );
        }
        if !(self.max_duration.is_finite() && self.max_duration >= self.min_duration) {
            return bad(
                "protocol.max_duration",
                self.max_duration,
                "must be finite and at least `min_duration`",
            );
        }
        if self.max_attempts == 0 {
            return bad("protocol.max_attempts", 0.0, "must be at least 1");
        }
        Ok(())
    }
}

/// One row of a recording, in the units of the CSV header
/// `t,leg,fx,fy,x,y,theta,robot_x,robot_y,robot_theta`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    /// Time since the grasp [s].
    pub t: f64,
    /// Index of the grasped leg in the object file.
    pub leg: usize,
    /// Filtered gripper force on the leg, world frame [N].
    pub force: Vec2<f64>,
    /// Object pose by motion capture (x, y, θ) [m, m, rad].
    pub object: [f64; 3],
    /// Robot pose by motion capture [m, m, rad].
    pub robot: [f64; 3],
}

/// One recorded trial.
#[derive(Clone, Debug, PartialEq)]
pub struct Trial {
    /// The grasped leg.
    pub leg: usize,
    /// The seed its randomness came from.
    pub seed: u64,
    /// Push (true) or pull.
    pub push: bool,
    /// Approach direction relative to the leg's outward radial direction [rad].
    pub approach: f64,
    /// The rows, at the control rate.
    pub rows: Vec<Row>,
}

/// The open lab floor the recordings are made on: 12 m square, no furniture.
pub fn lab() -> Room {
    Room {
        name: "lab".into(),
        walls: Rect {
            x_min: -6.0,
            x_max: 6.0,
            y_min: -6.0,
            y_max: 6.0,
        },
        obstacles: Vec::new(),
    }
}

/// Records all trials of one object on `plant` (the datasets use
/// `Plant::Hifi`; a `Plant::Model` makes data whose true parameters are
/// known, for recovery tests). Trial `i` uses leg `i mod n` of the
/// `n` graspable legs and the seed `seed + 1000 i + attempt`; an attempt is
/// redrawn when the grasp slips (or anything hits a wall) before
/// `min_duration`.
pub fn collect(
    spec: &ObjectSpec,
    robot: &Create2,
    config: &SimConfig,
    plant: Plant,
    protocol: &Protocol,
    seed: u64,
) -> Result<Vec<Trial>, SimError> {
    protocol.validate()?;
    config.validate()?;
    spec.validate().map_err(|e| SimError::Object {
        object: spec.name.clone(),
        reason: e.to_string(),
    })?;
    let graspable: Vec<usize> = (0..spec.legs.len()).filter(|&i| spec.legs[i].graspable).collect();
    let filter = Butterworth::low_pass(
        protocol.filter_order,
        protocol.filter_cutoff_hz,
        1.0 / config.control_dt,
    )
    .map_err(|e| SimError::Object {
        object: spec.name.clone(),
        reason: format!("force filter: {e}"),
    })?;
    let room = lab();
    let mut trials = Vec::with_capacity(protocol.trials);
    for i in 0..protocol.trials {
        let leg = graspable[i % graspable.len()];
        let mut kept = None;
        for attempt in 0..protocol.max_attempts {
            let trial_seed = seed.wrapping_add(1000 * i as u64 + attempt as u64);
            if let Some(trial) = record_trial(spec, robot, config, plant, protocol, &filter, &room, leg, trial_seed)? {
                kept = Some(trial);
                break;
            }
        }
        let trial = kept.ok_or_else(|| SimError::Object {
            object: spec.name.clone(),
            reason: format!(
                "trial {i} on leg `{}`: no attempt in {} lasted {} s before the grasp slipped",
                spec.legs[leg].name, protocol.max_attempts, protocol.min_duration
            ),
        })?;
        trials.push(trial);
    }
    Ok(trials)
}

/// A smooth 0 → 1 → 0 envelope over `duration` with 1 s ramps.
fn envelope(t: f64, duration: f64) -> f64 {
    let ramp = |u: f64| {
        let u = u.clamp(0.0, 1.0);
        u * u * (3.0 - 2.0 * u)
    };
    ramp(t) * ramp(duration - t)
}

/// One trial, or `None` if it ended too early to keep.
fn record_trial(
    spec: &ObjectSpec,
    robot: &Create2,
    config: &SimConfig,
    plant: Plant,
    protocol: &Protocol,
    filter: &Butterworth,
    room: &Room,
    leg: usize,
    seed: u64,
) -> Result<Option<Trial>, SimError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let theta0 = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let push = rng.random_bool(0.5);
    let duration = rng.random_range(protocol.min_duration..=protocol.max_duration);
    let duration = (duration / config.control_dt).round() * config.control_dt;
    let speed = rng.random_range(0.08..0.3);
    let (omega_amp, omega_freq, omega_phase) = (
        rng.random_range(0.0..0.4),
        rng.random_range(0.05..0.2),
        rng.random_range(0.0..std::f64::consts::TAU),
    );
    let (ripple_freq, ripple_phase) = (rng.random_range(0.1..0.5), rng.random_range(0.0..std::f64::consts::TAU));

    // Approach from outside the object: the gripper on the leg, the robot
    // heading inwards along the leg's radial direction turned by up to 60°,
    // with its body clear of every other leg.
    let p = Vec2::new(spec.legs[leg].position[0], spec.legs[leg].position[1]);
    let outward = (p - Vec2::new(spec.com[0], spec.com[1])).y.atan2(p.x - spec.com[0]);
    let mut approach = None;
    for _ in 0..20 {
        let offset = rng.random_range(-1.05..1.05);
        let heading = outward + std::f64::consts::PI + offset;
        let centre = p - Vec2::new(heading.cos(), heading.sin()) * robot.gripper_offset;
        let clear = spec.legs.iter().enumerate().all(|(j, l)| {
            j == leg
                || disk_contact(
                    centre,
                    robot.body_radius + 0.01,
                    Vec2::new(l.position[0], l.position[1]),
                    l.diameter / 2.0,
                )
                .is_none()
        });
        if clear {
            approach = Some((offset, heading, centre));
            break;
        }
    }
    let Some((offset, heading, centre)) = approach else {
        return Ok(None);
    };
    let (s, c) = theta0.sin_cos();
    let robot_pose = [
        c * centre.x - s * centre.y,
        s * centre.x + c * centre.y,
        wrap_angle(theta0 + heading),
    ];

    let mut sim = Sim::new(spec, robot, room, plant, *config, [0.0, 0.0, theta0], robot_pose, seed)?;
    let first = sim.step(Twist { v: 0.0, omega: 0.0 }, Gripper::Close)?;
    if first.grasped != Some(leg) {
        return Ok(None);
    }
    let sign = if push { 1.0 } else { -1.0 };
    let steps = (duration / config.control_dt).round() as usize;
    let mut observations: Vec<Observation> = vec![first];
    for k in 0..steps {
        let t = k as f64 * config.control_dt;
        let env = envelope(t, duration);
        let v = sign * speed * env * (1.0 + 0.3 * (std::f64::consts::TAU * ripple_freq * t + ripple_phase).sin());
        let omega = env * omega_amp * (std::f64::consts::TAU * omega_freq * t + omega_phase).sin();
        let obs = sim.step(Twist { v, omega }, Gripper::Close)?;
        if obs.grasped != Some(leg) || touched(&sim) {
            break;
        }
        observations.push(obs);
    }
    let kept = (observations.len() - 1) as f64 * config.control_dt;
    if kept + 1e-9 < protocol.min_duration {
        return Ok(None);
    }
    let smooth = |series: Vec<f64>| {
        filter.filtfilt(&series).map_err(|e| SimError::Object {
            object: spec.name.clone(),
            reason: format!("force filter: {e}"),
        })
    };
    let axial = smooth(observations.iter().map(|o| o.axial_force).collect())?;
    let lateral = match config.force_sensor.lateral {
        true => smooth(observations.iter().map(|o| o.lateral_force.unwrap_or(0.0)).collect())?,
        false => vec![0.0; observations.len()],
    };
    let rows = observations
        .iter()
        .zip(axial.iter().zip(&lateral))
        .enumerate()
        .map(|(k, (o, (&f, &l)))| {
            let (s, c) = o.robot_pose[2].sin_cos();
            Row {
                t: k as f64 * config.control_dt,
                leg,
                force: Vec2::new(c * f - s * l, s * f + c * l),
                object: o.object_pose,
                robot: o.robot_pose,
            }
        })
        .collect();
    Ok(Some(Trial {
        leg,
        seed,
        push,
        approach: offset,
        rows,
    }))
}

/// Whether anything has touched a wall, or the robot body another leg: a
/// body push is a force the gripper's sensor never sees, so the recording
/// would tell the learner of motion without its cause.
fn touched(sim: &Sim) -> bool {
    sim.events().iter().any(|e| {
        matches!(
            &e.kind,
            EventKind::Contact { b: Body::Wall, .. }
                | EventKind::Contact {
                    a: Body::Robot,
                    b: Body::Leg(_)
                }
        )
    })
}
