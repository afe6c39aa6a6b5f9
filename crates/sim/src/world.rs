//! The simulation: object, robot, grasp, body contact, room collisions and sensors, stepped at the control rate.

use crate::body::{BodyState, PlantObject, cross, perp, rot, rot_by};
use crate::collision::{Body, RoomShapes, disk_contact, polygon};
use crate::config::SimConfig;
use crate::error::SimError;
use crate::plant::{LearnedParams, Plant, ProcessNoise};
use crate::robot::{self, RobotState};
use caster_model::{Create2, Dynamics, FrictionOnly, ObjectSpec, PointMassWheel, Twist, TwoWheel, Vec2};
use caster_scenario::Room;
use nalgebra::SVector;
use parry2d_f64::shape::ConvexPolygon;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, StandardNormal};
use std::collections::{HashSet, VecDeque};

/// Time constant [s] with which an unheld object's velocity decays in the
/// `model` plant (`Sim::step`).
pub const MODEL_REST_TIME: f64 = 0.2;

/// What the gripper is told to do this control period.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gripper {
    /// Open, releasing any leg.
    Open,
    /// Closed: keep holding, or grasp the nearest graspable leg within the
    /// capture distance of the gripper point.
    Close,
}

/// Something that happened, and when.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// Simulation time [s].
    pub t: f64,
    /// What happened.
    pub kind: EventKind,
}

/// The kinds of event a simulation reports.
#[derive(Clone, Debug, PartialEq)]
pub enum EventKind {
    /// Two bodies started touching.
    Contact {
        /// The moving body (object, robot).
        a: Body,
        /// What it touched.
        b: Body,
    },
    /// The gripper closed on a leg.
    Grasped {
        /// Leg index.
        leg: usize,
    },
    /// The gripper was opened.
    Released {
        /// Leg index.
        leg: usize,
    },
    /// The lateral force exceeded the gripper's limit and the leg slipped out.
    GraspLost {
        /// Leg index.
        leg: usize,
        /// The filtered lateral force at the moment of loss [N].
        lateral_force: f64,
    },
}

/// One measurement, as the controller or the data logger sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    /// Time of the measurement [s].
    pub t: f64,
    /// Object pose by motion capture (noisy, possibly late).
    pub object_pose: [f64; 3],
    /// Robot pose by motion capture (noisy, possibly late).
    pub robot_pose: [f64; 3],
    /// Force sensor: force on the leg along the gripper axis, push positive [N].
    pub axial_force: f64,
    /// Force on the leg across the gripper axis, positive to the robot's left
    /// [N], if the sensor measures it (`ForceSensor::lateral`).
    pub lateral_force: Option<f64>,
    /// The leg held, if any.
    pub grasped: Option<usize>,
}

/// The true state, for evaluation and tests.
#[derive(Clone, Debug, PartialEq)]
pub struct Truth {
    /// Object origin pose.
    pub object_pose: [f64; 3],
    /// Object origin velocity (ẋ, ẏ, θ̇).
    pub object_velocity: [f64; 3],
    /// Robot pose.
    pub robot_pose: [f64; 3],
    /// Robot axle-centre velocity and turn rate.
    pub robot_velocity: [f64; 3],
    /// World-frame force the gripper applies to the held leg [N].
    pub grasp_force: Vec2<f64>,
    /// Net world-frame force the object's legs put on the robot body [N].
    pub body_force: Vec2<f64>,
    /// The command the robot executed last, after clipping.
    pub command: Twist,
}

/// The object's origin pose and velocity at one instant, with its heading's (sine, cosine).
struct ObjectFrame {
    pose: [f64; 3],
    velocity: [f64; 3],
    sc: (f64, f64),
}

/// The object's dynamic state under either plant.
enum ObjectState {
    Hifi(BodyState),
    /// Origin pose and velocity; the friction-only model keeps its last
    /// velocity here for the grasp damper.
    Model(SVector<f64, 6>),
}

/// A running simulation.
pub struct Sim {
    object: PlantObject,
    robot: Create2,
    config: SimConfig,
    room: RoomShapes,
    footprint: ConvexPolygon,
    plant: Plant,
    lateral_limit: f64,
    h: f64,
    substeps: u32,
    t: f64,
    obj: ObjectState,
    bot: RobotState,
    grasped: Option<usize>,
    slip_filter: f64,
    grasp_force: Vec2<f64>,
    body_force: Vec2<f64>,
    command: Twist,
    touching: HashSet<(Body, Body)>,
    leg_overlap: f64,
    events: Vec<Event>,
    history: VecDeque<(f64, [f64; 3], [f64; 3])>,
    rng: ChaCha8Rng,
}

impl Sim {
    /// A simulation of `spec` in `room`, both at rest at the given poses,
    /// with the physics substep of [`physics_substeps`].
    pub fn new(
        spec: &ObjectSpec,
        robot: &Create2,
        room: &Room,
        plant: Plant,
        config: SimConfig,
        object_pose: [f64; 3],
        robot_pose: [f64; 3],
        seed: u64,
    ) -> Result<Self, SimError> {
        config.validate()?;
        robot.validate()?;
        plant.validate()?;
        room.validate().map_err(|reason| SimError::Room {
            room: room.name.clone(),
            reason,
        })?;
        for (what, value) in [("object pose", object_pose), ("robot pose", robot_pose)] {
            if !value.iter().all(|v| v.abs() <= caster_model::MAX_COORDINATE) {
                return Err(SimError::Initial { what, value });
            }
        }
        let object = PlantObject::from_spec(spec, config.gravity)?;
        let bad_geometry = |reason: &str| SimError::Object {
            object: spec.name.clone(),
            reason: reason.into(),
        };
        let footprint = polygon(&object.footprint).ok_or_else(|| bad_geometry("its footprint is degenerate"))?;
        let room_shapes = RoomShapes::new(room).ok_or_else(|| bad_geometry("the room has a degenerate obstacle"))?;
        let substeps = physics_substeps(&object, robot, &plant, &config);
        if substeps > MAX_PHYSICS_SUBSTEPS {
            // The count saturates at u32::MAX, which would print as if it
            // were the count itself.
            let substeps = if substeps == u32::MAX {
                format!("more than {}", u32::MAX)
            } else {
                substeps.to_string()
            };
            return Err(bad_geometry(&format!(
                "its mass {} kg, inertia {} kg m², floor contacts and the grasp and body-contact springs give \
                 a stiffest rate of {:.3e}/s, which needs {substeps} physics substeps per {} s control period, \
                 more than {MAX_PHYSICS_SUBSTEPS}: check `mass`, `inertia`, the legs' contact values and the \
                 simulator's grasp and body_contact stiffness",
                spec.mass,
                spec.inertia,
                stiffest_rate(&object, robot, &plant, &config),
                config.control_dt,
            )));
        }
        let h = config.control_dt / f64::from(substeps);
        let obj = match plant {
            Plant::Hifi => ObjectState::Hifi(object.at_rest(object_pose)),
            Plant::Model { .. } => ObjectState::Model(SVector::<f64, 6>::new(
                object_pose[0],
                object_pose[1],
                object_pose[2],
                0.0,
                0.0,
                0.0,
            )),
        };
        let mut sim = Sim {
            lateral_limit: spec
                .lateral_force_max
                .unwrap_or(robot.lateral_force_max)
                .min(robot.axial_force_max),
            object,
            robot: robot.clone(),
            config,
            room: room_shapes,
            footprint,
            plant,
            h,
            substeps,
            t: 0.0,
            obj,
            bot: RobotState::at_rest(robot_pose),
            grasped: None,
            slip_filter: 0.0,
            grasp_force: Vec2::zeros(),
            body_force: Vec2::zeros(),
            command: Twist { v: 0.0, omega: 0.0 },
            touching: HashSet::new(),
            leg_overlap: 0.0,
            events: Vec::new(),
            history: VecDeque::new(),
            rng: ChaCha8Rng::seed_from_u64(seed),
        };
        sim.check_collisions();
        sim.record();
        Ok(sim)
    }

    /// The physics substep in use [s].
    pub fn physics_dt(&self) -> f64 {
        self.h
    }

    /// Simulation time [s].
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The deepest the robot body has been inside a leg it does not hold,
    /// so far [m]. In the `model` plant nothing stops the body there (the
    /// learned models take no force but the grasp's), so this says how far
    /// a trial relied on driving through the object.
    pub fn leg_overlap(&self) -> f64 {
        self.leg_overlap
    }

    /// Everything that has happened so far.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// The plant's view of the object (legs, loads, footprint).
    pub fn object(&self) -> &PlantObject {
        &self.object
    }

    /// The leg held now, if any.
    pub fn grasped(&self) -> Option<usize> {
        self.grasped
    }

    /// Caster swivel angles per leg in the object frame (`hifi` only; zeros otherwise) [rad].
    pub fn swivel_angles(&self) -> Vec<f64> {
        match &self.obj {
            ObjectState::Hifi(s) => s.swivel.clone(),
            ObjectState::Model(_) => vec![0.0; self.object.legs.len()],
        }
    }

    /// The true state.
    pub fn truth(&self) -> Truth {
        let (pose, vel) = self.object_kinematics();
        Truth {
            object_pose: pose,
            object_velocity: vel,
            robot_pose: self.bot.pose(),
            robot_velocity: [self.bot.velocity.x, self.bot.velocity.y, self.bot.omega],
            grasp_force: self.grasp_force,
            body_force: self.body_force,
            command: self.command,
        }
    }

    /// Origin pose and velocity of the object.
    fn object_kinematics(&self) -> ([f64; 3], [f64; 3]) {
        let f = self.object_frame();
        (f.pose, f.velocity)
    }

    /// The object's pose, velocity and heading's (sine, cosine): what every
    /// leg's kinematics needs, computed once for all of them (the sines and
    /// cosines of one heading were a twentieth of a contact-plant trial).
    fn object_frame(&self) -> ObjectFrame {
        match &self.obj {
            ObjectState::Hifi(s) => {
                let sc = s.theta.sin_cos();
                ObjectFrame {
                    pose: self.object.pose_by(s, sc),
                    velocity: self.object.velocity_by(s, sc),
                    sc,
                }
            }
            ObjectState::Model(x) => ObjectFrame {
                pose: [x[0], x[1], x[2]],
                velocity: [x[3], x[4], x[5]],
                sc: x[2].sin_cos(),
            },
        }
    }

    /// World position and velocity of leg `i`.
    fn leg_kinematics(&self, i: usize) -> (Vec2<f64>, Vec2<f64>) {
        self.leg_in(&self.object_frame(), i)
    }

    /// World position and velocity of leg `i` in the object frame `f`.
    fn leg_in(&self, f: &ObjectFrame, i: usize) -> (Vec2<f64>, Vec2<f64>) {
        let (pose, vel) = (f.pose, f.velocity);
        let arm = rot_by(f.sc, self.object.legs[i].position);
        (
            Vec2::new(pose[0], pose[1]) + arm,
            Vec2::new(vel[0], vel[1]) + perp(arm) * vel[2],
        )
    }

    fn gripper_kinematics(&self) -> (Vec2<f64>, Vec2<f64>) {
        let g = self.robot.gripper_point(self.bot.pose());
        (g, self.bot.point_velocity(g))
    }

    /// Advances one control period with the robot command `cmd` (clipped to
    /// the robot's limits before it reaches the wheels) and gripper command.
    pub fn step(&mut self, cmd: Twist, gripper: Gripper) -> Result<Observation, SimError> {
        if !(cmd.v.is_finite() && cmd.omega.is_finite()) {
            return Err(SimError::Command {
                v: cmd.v,
                omega: cmd.omega,
            });
        }
        self.command = self.robot.clip(cmd);
        let sd = self.config.robot.wheel_noise_sd;
        let noise = [self.gaussian(sd), self.gaussian(sd)];
        robot::set_targets(&mut self.bot, &self.robot, self.command, noise);
        self.apply_gripper(gripper);
        for _ in 0..self.substeps {
            self.substep();
        }
        // Process noise stands for what the model leaves out of being moved;
        // an object nobody holds stays where it is.
        if let (Plant::Model { noise, .. }, Some(leg)) = (self.plant, self.grasped) {
            self.add_process_noise(noise, leg);
        }
        // A released object comes to rest. The models were learned with a leg
        // held, and Φ1's single wheel at the origin puts no friction on a spin
        // about it: a chair let go while turning would spin on for minutes,
        // where its other casters stop a real one within a fraction of a second.
        if let (ObjectState::Model(x), None) = (&mut self.obj, self.grasped) {
            let keep = (-(self.substeps as f64) * self.h / MODEL_REST_TIME).exp();
            for k in 3..6 {
                x[k] *= keep;
            }
        }
        // A NaN would otherwise come back as a pose, and as a contact at
        // once (nothing is clear of a NaN): an answer, where there is none.
        let (object, velocity) = self.object_kinematics();
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !(finite(&object) && finite(&velocity) && finite(&self.bot.pose())) {
            return Err(SimError::Diverged { t: self.t });
        }
        Ok(self.observe())
    }

    fn gaussian(&mut self, sd: f64) -> f64 {
        let z: f64 = StandardNormal.sample(&mut self.rng);
        z * sd
    }

    fn apply_gripper(&mut self, gripper: Gripper) {
        match (gripper, self.grasped) {
            (Gripper::Open, Some(leg)) => {
                self.grasped = None;
                self.events.push(Event {
                    t: self.t,
                    kind: EventKind::Released { leg },
                });
            }
            (Gripper::Close, None) => {
                let (g, _) = self.gripper_kinematics();
                let nearest = (0..self.object.legs.len())
                    .filter(|&i| self.object.legs[i].graspable)
                    .map(|i| (i, (self.leg_kinematics(i).0 - g).norm()))
                    .filter(|&(_, d)| d <= self.config.grasp.capture_distance)
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                if let Some((leg, _)) = nearest {
                    self.grasped = Some(leg);
                    self.slip_filter = 0.0;
                    self.events.push(Event {
                        t: self.t,
                        kind: EventKind::Grasped { leg },
                    });
                }
            }
            _ => {}
        }
    }

    fn substep(&mut self) {
        let h = self.h;
        let (g, g_vel) = self.gripper_kinematics();
        // The grasp: a spring-damper pinning the leg's centre to the gripper
        // point, a revolute joint (force only).
        let frame = self.object_frame();
        let grasp = self.grasped.map(|leg| {
            let (p, v) = self.leg_in(&frame, leg);
            let f = (g - p) * self.config.grasp.stiffness + (g_vel - v) * self.config.grasp.damping;
            (leg, f)
        });
        self.grasp_force = grasp.map_or(Vec2::zeros(), |(_, f)| f);
        // The robot body pressing on the other legs.
        let mut leg_forces: Vec<(usize, Vec2<f64>, Vec2<f64>)> = Vec::new();
        // Not in the model plant: its models take the one grasp force, so a
        // leg could push the robot but not be pushed back, a force without a
        // reaction that pumps energy into the held object (docs/sim.md).
        let model_plant = matches!(self.obj, ObjectState::Model(_));
        for i in 0..self.object.legs.len() {
            if Some(i) == self.grasped || model_plant {
                continue;
            }
            let (p, v) = self.leg_in(&frame, i);
            if let Some((n, depth)) =
                disk_contact(self.bot.position, self.robot.body_radius, p, self.object.legs[i].radius)
            {
                let at = p - n * self.object.legs[i].radius;
                let closing = (v - self.bot.point_velocity(at)).dot(&n);
                let fn_ =
                    self.config.body_contact.stiffness * depth + self.config.body_contact.damping * (-closing).max(0.0);
                leg_forces.push((i, n * fn_, at));
            }
        }
        self.body_force = -leg_forces.iter().map(|(_, f, _)| *f).sum::<Vec2<f64>>();

        // Object.
        match &mut self.obj {
            ObjectState::Hifi(s) => {
                let mut external: Vec<(Vec2<f64>, Vec2<f64>)> = leg_forces.iter().map(|&(_, f, at)| (f, at)).collect();
                if let Some((leg, f)) = grasp {
                    external.push((f, self.object.leg_world(s, leg)));
                }
                self.object.substep(s, &external, h);
            }
            ObjectState::Model(x) => {
                let Plant::Model { params, .. } = self.plant else {
                    unreachable_plant()
                };
                let (leg, f) = grasp.map_or((Vec2::zeros(), Vec2::zeros()), |(leg, f)| {
                    (self.object.legs[leg].position, f)
                });
                *x = match params {
                    LearnedParams::PointMassWheel(p) => PointMassWheel::substep(x, &f, &leg, &p, h),
                    LearnedParams::TwoWheel(p) => TwoWheel::substep(x, &f, &leg, &p, h),
                    LearnedParams::FrictionOnly(p) => {
                        let pose = SVector::<f64, 3>::new(x[0], x[1], x[2]);
                        let next = FrictionOnly::substep(&pose, &f, &leg, &p, h);
                        let vel = (next - pose) / h;
                        SVector::<f64, 6>::new(next[0], next[1], next[2], vel[0], vel[1], vel[2])
                    }
                };
            }
        }

        // Robot: the reactions of the grasp and of the legs it presses on.
        let mut force = Vec2::zeros();
        let mut torque = 0.0;
        if let Some((_, f)) = grasp {
            force -= f;
            torque -= cross(g - self.bot.position, f);
        }
        for &(_, f, at) in &leg_forces {
            force -= f;
            torque -= cross(at - self.bot.position, f);
        }
        robot::substep(
            &mut self.bot,
            &self.robot,
            &self.config.robot,
            self.config.gravity,
            force,
            torque,
            h,
        );

        // Grasp slip: filtered lateral force against the gripper's limit.
        if let Some((leg, f)) = grasp {
            let lateral = self.robot.gripper_force(self.bot.theta, f).lateral;
            let a = (h / self.config.grasp.slip_filter_tau).min(1.0);
            self.slip_filter += a * (lateral - self.slip_filter);
            if self.slip_filter.abs() > self.lateral_limit {
                self.grasped = None;
                self.events.push(Event {
                    t: self.t + h,
                    kind: EventKind::GraspLost {
                        leg,
                        lateral_force: self.slip_filter,
                    },
                });
            }
        }
        self.t += h;
        self.check_collisions();
        self.record();
    }

    /// Pose noise acts as a turn about the held leg, not a jump of the
    /// whole body: the leg is pinned in the gripper, so what the model leaves
    /// out shows as the object swinging about it. A jump would move the leg
    /// against the 2000 N/m grasp and strike it with tens of newtons (a
    /// 0.013 rad jump 0.37 m from the leg is 10 N), a blow no real trajectory
    /// deals. So σ_p goes unused while a leg is held: a turn of σ_θ already
    /// moves the origin by σ_θ times its arm (4.8 mm at 0.37 m, more than
    /// the 2.5 mm default σ_p).
    fn add_process_noise(&mut self, noise: ProcessNoise, leg: usize) {
        let draws: [f64; 6] = std::array::from_fn(|_| StandardNormal.sample(&mut self.rng));
        let (pivot, _) = self.leg_kinematics(leg);
        if let ObjectState::Model(x) = &mut self.obj {
            let inertial = !matches!(
                self.plant,
                Plant::Model {
                    params: LearnedParams::FrictionOnly(_),
                    ..
                }
            );
            // Six draws a period whatever is used, so a seed's stream does
            // not depend on the plant's model family.
            let velocity_sds = [noise.velocity_sd, noise.velocity_sd, noise.angular_velocity_sd];
            let arm = Vec2::new(x[0], x[1]) - pivot;
            let turn = noise.angle_sd * draws[2];
            let moved = pivot + rot(turn, arm);
            x[0] = moved.x;
            x[1] = moved.y;
            x[2] += turn;
            if inertial {
                for k in 3..6 {
                    x[k] += velocity_sds[k - 3] * draws[k];
                }
            }
        }
    }

    /// Emits a contact event for every pair that starts touching.
    fn check_collisions(&mut self) {
        let (pose, _) = self.object_kinematics();
        let mut now: HashSet<(Body, Body)> = HashSet::new();
        for b in self.room.polygon_hits(&self.footprint, pose) {
            now.insert((Body::Object, b));
        }
        for b in self.room.disk_hits(self.bot.position, self.robot.body_radius) {
            now.insert((Body::Robot, b));
        }
        let frame = self.object_frame();
        for i in 0..self.object.legs.len() {
            let (p, _) = self.leg_in(&frame, i);
            if Some(i) == self.grasped {
                continue;
            }
            if let Some((_, depth)) =
                disk_contact(self.bot.position, self.robot.body_radius, p, self.object.legs[i].radius)
            {
                self.leg_overlap = self.leg_overlap.max(depth);
                now.insert((Body::Robot, Body::Leg(i)));
            }
        }
        let mut started: Vec<&(Body, Body)> = now.difference(&self.touching).collect();
        // HashSet order is not deterministic; events must be.
        started.sort_by_key(|(a, b)| (format!("{a:?}"), format!("{b:?}")));
        for (a, b) in started {
            self.events.push(Event {
                t: self.t,
                kind: EventKind::Contact {
                    a: a.clone(),
                    b: b.clone(),
                },
            });
        }
        self.touching = now;
    }

    fn record(&mut self) {
        let (pose, _) = self.object_kinematics();
        self.history.push_back((self.t, pose, self.bot.pose()));
        let keep = self.config.mocap.latency + 2.0 * self.config.control_dt;
        while self.history.front().is_some_and(|(t, _, _)| *t < self.t - keep) {
            self.history.pop_front();
        }
    }

    /// A measurement now: poses as of `latency` ago plus noise, and the force sensor.
    pub fn observe(&mut self) -> Observation {
        let target = self.t - self.config.mocap.latency;
        let (_, object_pose, robot_pose) = self
            .history
            .iter()
            .rev()
            .find(|(t, _, _)| *t <= target + 1e-9)
            .or(self.history.front())
            .copied()
            .unwrap_or((self.t, [0.0; 3], [0.0; 3]));
        let m = self.config.mocap;
        let position = Normal::new(0.0, m.position_sd).unwrap_or_else(|_| zero_normal());
        let angle = Normal::new(0.0, m.angle_sd).unwrap_or_else(|_| zero_normal());
        let noisy = |p: [f64; 3], rng: &mut ChaCha8Rng| {
            [
                p[0] + position.sample(rng),
                p[1] + position.sample(rng),
                p[2] + angle.sample(rng),
            ]
        };
        let object_pose = noisy(object_pose, &mut self.rng);
        let robot_pose = noisy(robot_pose, &mut self.rng);
        let split = self.robot.gripper_force(self.bot.theta, self.grasp_force);
        let sd = self.config.force_sensor.noise_sd;
        let axial_force = split.axial + self.gaussian(sd);
        let lateral_force = self
            .config
            .force_sensor
            .lateral
            .then(|| split.lateral + self.gaussian(sd));
        Observation {
            t: self.t,
            object_pose,
            robot_pose,
            axial_force,
            lateral_force,
            grasped: self.grasped,
        }
    }
}

/// Physics substeps per control period: the fewest that keep the substep at
/// most `max_physics_dt` and h·k ≤ 0.5 for the stiffest rate k: the floor
/// contacts' damping (`hifi` only), the grasp damper's, and the natural
/// frequencies of the grasp and body-contact springs, so the explicit
/// integration stays well inside its stability bound (h·ω < 2 for a spring).
pub fn physics_substeps(object: &PlantObject, robot: &Create2, plant: &Plant, config: &SimConfig) -> u32 {
    let h_max = config
        .max_physics_dt
        .min(0.5 / stiffest_rate(object, robot, plant, config).max(1e-9));
    (config.control_dt / h_max).ceil().max(1.0) as u32
}

/// The most physics substeps a control period may take. The shipped objects need
/// 100 (docs/sim.md); far beyond this the object's numbers are not a real object's
/// (a 10 mg walker, a 1e300 N s/m damper), and a trial would run for days.
pub const MAX_PHYSICS_SUBSTEPS: u32 = 10_000;

/// The stiffest rate [1/s] the explicit integration has to follow: the floor
/// contacts' damping (`hifi` only), the grasp damper's, or a spring's natural
/// frequency. The grasp and body-contact springs act at a leg, so each is
/// taken on the lighter body's mass, on the object's inertia at its farthest
/// leg and on the robot's at its gripper or rim.
fn stiffest_rate(object: &PlantObject, robot: &Create2, plant: &Plant, config: &SimConfig) -> f64 {
    let rate = match plant {
        Plant::Hifi => object.stiffness_rate(),
        Plant::Model { .. } => 0.0,
    };
    let grasp_rate = config.grasp.damping / object.mass.min(config.robot.mass);
    let object_reach2 = object.farthest_leg_squared();
    let robot_reach = robot.gripper_offset.max(robot.body_radius);
    let spring_rate = |k: f64| {
        let per_mass = (k / object.mass.min(config.robot.mass))
            .max(k * object_reach2 / object.inertia)
            .max(k * robot_reach * robot_reach / config.robot.inertia);
        per_mass.sqrt()
    };
    rate.max(grasp_rate)
        .max(spring_rate(config.grasp.stiffness))
        .max(spring_rate(config.body_contact.stiffness))
}

fn zero_normal() -> Normal<f64> {
    Normal::new(0.0, 0.0).unwrap_or_else(|_| unreachable_plant())
}

#[cold]
fn unreachable_plant() -> ! {
    unreachable!("the object state always matches the plant it was built for")
}
