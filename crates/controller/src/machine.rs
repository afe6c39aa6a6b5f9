//! Algorithm 2: the high-level controller's modes (robot motion, grasping, manipulation,
//! repositioning), over any [`Planner`], so the transitions can be tested without a solver.

use crate::config::ControllerConfig;
use crate::error::ControllerError;
use crate::geometry::{ObjectGeometry, grasp_target, steer_gripper, to_world};
use crate::planner::{Choice, LegCosts};
use caster_model::{Create2, Twist, Vec2, wrap_angle};
use caster_solver::Plan;
use std::time::Instant;

/// What the controller sees each period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlInput {
    /// Object pose (x, y, θ).
    pub object_pose: [f64; 3],
    /// Object velocity (ẋ, ẏ, θ̇), e.g. by differencing measured poses.
    pub object_velocity: [f64; 3],
    /// Robot pose.
    pub robot_pose: [f64; 3],
    /// The leg held, if any.
    pub grasped: Option<usize>,
}

/// The gripper command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GripperCommand {
    /// Open (release).
    Open,
    /// Closed (grasp or hold).
    Close,
}

/// The modes of Algorithm 2, plus the two ways a run stops moving.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Driving to the chosen leg's pre-grasp pose.
    RobotMotion,
    /// The grasp primitive: creep forward onto the leg and close.
    Grasping,
    /// Holding the leg and replanning the manipulation every step.
    Manipulation,
    /// Releasing, moving to a better grasp of the same leg, re-grasping.
    Repositioning,
    /// No feasible plan: stay put.
    StayPut,
    /// The object is in its goal region.
    Done,
}

/// One period's output.
#[derive(Clone, Debug, PartialEq)]
pub struct Decision {
    /// Robot command, within the Create2's limits.
    pub twist: Twist,
    /// Gripper command.
    pub gripper: GripperCommand,
    /// The mode this period.
    pub mode: Mode,
    /// The chosen leg.
    pub leg: Option<usize>,
    /// Every leg's costs when Algorithm 1 ran this period (else empty).
    pub costs: Vec<LegCosts>,
    /// Whether Algorithm 1 ran this period.
    pub replanned: bool,
    /// Wall time of Algorithm 1 this period [ms], when it ran: the figure the
    /// planning-time target is about, apart from the robot-path and
    /// manipulation solves that may share the period.
    pub opt_ms: Option<f64>,
}

/// What Algorithm 2 needs from the planning layer.
pub trait Planner {
    /// Algorithm 1 ("opt"): the least-cost leg and its plan, or `None`,
    /// leaving out the leg `exclude` (one the robot was stuck on).
    fn opt(
        &mut self,
        input: &ControlInput,
        goal: [f64; 3],
        current: Option<usize>,
        exclude: Option<usize>,
    ) -> Option<Choice>;
    /// Every leg's costs from the last `opt`, for the diagnostics of a period
    /// where it found no leg (a chosen leg's `Choice` carries its own).
    fn last_costs(&self) -> Vec<LegCosts> {
        Vec::new()
    }
    /// How far a point is from the walls and obstacles, in the planner's
    /// (square-cornered, never over-estimating) sense [m].
    fn room_clearance(&self, _point: [f64; 2]) -> f64 {
        f64::INFINITY
    }
    /// The Euclidean distance from `point` to the room (walls and
    /// obstacles); by default the planner's [`Planner::room_clearance`],
    /// which is never more.
    fn room_distance(&self, point: [f64; 2]) -> f64 {
        self.room_clearance(point)
    }
    /// The manipulation plan for the held leg from the current state.
    fn manipulate(&mut self, input: &ControlInput, goal: [f64; 3], choice: &Choice) -> Option<Plan>;
    /// The last period was not a manipulation step (the robot stayed put,
    /// drove or grasped): what a planner carries from one manipulation step
    /// to the next (its last plan, a disturbance estimate) is stale.
    fn interrupted(&mut self) {}
    /// A command moving the robot towards `target`.
    fn motion(&mut self, input: &ControlInput, target: [f64; 3]) -> Twist;
    /// Whether the robot's body can stand at `pose`, clear of the room.
    fn can_stand(&self, pose: [f64; 3]) -> bool;
    /// Whether the planner has stopped for good (the LQR baseline's safety
    /// stop): the robot then stops, lets go and stays put.
    fn gave_up(&self) -> bool {
        false
    }
}

const STOP: Twist = Twist { v: 0.0, omega: 0.0 };

/// Whether two poses are within 1 cm and 0.02 rad: the same for deciding
/// whether to rerun Algorithm 1 after it found no leg.
fn near(a: [f64; 3], b: [f64; 3]) -> bool {
    (a[0] - b[0]).hypot(a[1] - b[1]) < 0.01 && wrap_angle(a[2] - b[2]).abs() < 0.02
}

/// The grasp primitive closes the gripper within this distance of the leg's
/// centre [m]. The grasp pins the leg to the gripper point with 2000 N/m, so
/// closing at 2 cm (the first choice) snapped the leg in with 40 N and, on a
/// chair's 3 N lateral limit, opened the grasp before the first plan ran.
const GRASP_GAP: f64 = 0.005;

/// How close to the room [m] the manipulation guard lets the robot's body
/// come (`Controller::guard`).
const BODY_MARGIN: f64 = 0.02;

/// The guard's margin for the robot's own motion [m]: only contact within
/// the next two periods is stopped, since the path planner already keeps
/// 4 cm and the approach into a corner needs the room it leaves (2 cm
/// stopped the gray chair's robot short of its grasp in task 3).
const MOTION_MARGIN: f64 = 0.005;

/// How close to a leg the robot's body may drive [m] (`Controller::around_legs`).
const LEG_MARGIN: f64 = 0.01;

/// How near the room [m] an object's footprint must be for the robot,
/// driving, to keep its body off the legs as with `avoid_legs`. On the
/// contact plant the body's bumps moved standing chairs, let go 2–13 cm
/// from the bed, into it (docs/controller.md, twenty-seventh pass); at
/// 15 cm, keeping off the legs cost more trials than it saved.
const LEGS_NEAR_ROOM: f64 = 0.08;

/// The longest escape from between the legs [s]: time for a quarter turn
/// (the robot backs where that is nearer) and 10 cm. Escapes that follow
/// one another within this share one clock, so that a path leading the
/// robot back between the same legs cannot restart it.
const ESCAPE_TIME: f64 = 3.0;

/// How long [s] a wedged robot drives as its path says, bumping the legs if
/// it must (never with `avoid_legs`). Wedged by an escape that did not get
/// it clear, it stops sooner once `RETREAT_CLEARANCE` clear; wedged by
/// `FILTERED_TIME`, whose rocking can be that clear, it drives the whole
/// time, unless it stops driving first (a grasp).
const WEDGED_TIME: f64 = 5.0;

/// For how many seconds more than not keeping off the legs may change the
/// path's command, with the robot under the object, before it takes itself
/// for wedged (its path then says for `WEDGED_TIME`), though a move that
/// keeps clear remains: the path's command and the filter's nearest move
/// can take turns for good (the walker's robot in task 4, under the walker
/// by the wall, rocked for 150 s 3–5 cm from its legs; docs/controller.md,
/// twenty-eighth pass).
const FILTERED_TIME: f64 = 5.0;

/// The directions the escape from between the legs weighs: 15° apart,
/// finer than the 0.2 rad within which it drives.
const ESCAPE_DIRECTIONS: usize = 24;

/// Within this of its escape direction [rad], the robot drives along it.
/// Aligning closer first (0.05 rad) left one robot turning in the pocket
/// between the legs and the bedside table until its body met the table
/// (docs/controller.md, twenty-seventh pass).
const ESCAPE_ALIGNED: f64 = 0.2;

/// The speed [m/s] at which the robot backs off a leg it lost hold of: the
/// grasp primitive's creep, reversed.
const RETREAT_SPEED: f64 = 0.1;

/// How far [m] the robot's body and gripper point back off the legs after a
/// lost grasp.
const RETREAT_CLEARANCE: f64 = 0.03;

/// How far [m] the goal's footprint may reach into the room, for rounding.
const GOAL_TOUCH: f64 = 1e-9;

/// Within this of a leg [m], two periods on, a robot backing towards it
/// slows to `RETREAT_SPEED` (`Controller::slow_near_legs`)...
const SLOW_GAP: f64 = 0.03;

/// ...when the object's footprint is within this of the room [m]: a bump
/// at the top speed sent a standing blue chair 13 cm into the wall on the
/// contact plant. Slowed beside any object, forwards and backwards, the
/// contact plant's blue chair lost 10 of its 25 successes in task 1, to
/// the time limit (docs/controller.md, twenty-ninth pass).
const SLOW_NEAR_ROOM: f64 = 0.2;

/// How far `Controller::bumps_towards_room` moves the object along a push
/// to see where it heads [m].
const PUSH_PROBE: f64 = 0.03;

/// How near the room [m] the held object's footprint, carried three periods
/// on at its measured velocity, may come before the robot stops
/// (`Controller::object_nearing`); and, turned on about the held leg, before
/// a robot whose planner gave up lets go (`Controller::turning_towards_room`).
const OBJECT_MARGIN: f64 = 0.03;

/// How near the room [m] an object's footprint may be for the grasp
/// primitive to close on one of its legs. Held, an object takes the `model`
/// plant's process noise, a turn about the leg of 0.013 rad (σ) a period,
/// 6.5 mm at a corner 0.5 m from the leg: the walker of task 3, let go
/// 5.1 mm from the wall and grasped again, met it in the first period
/// (`results/full33`, docs/controller.md, twenty-first pass). An object
/// that near the room is left where it is.
const GRASP_MARGIN: f64 = 0.01;

/// How near the room [m] the held object, carried three periods on at its
/// measured velocity, may come before the robot lets go of it
/// (`Controller::about_to_touch`): with no plan, always; with a plan, when
/// its turn about the held leg is what takes it there
/// (`Controller::turning_into_room`).
const LET_GO_MARGIN: f64 = 0.005;

/// How many control periods on the object guards carry the object at its
/// measured velocity (`Controller::object_closing`, and the turn about the
/// held leg it is weighed against in `Controller::object_nearing`).
const AHEAD_PERIODS: f64 = 3.0;

/// Periods in a row the guard may stop the robot before Algorithm 1
/// chooses again without the leg it holds or drives to.
const BLOCKED_STEPS: usize = 10;

/// The whole control periods of `dt` in `seconds`.
fn periods(dt: f64, seconds: f64) -> u64 {
    ((seconds / dt).round() as u64).max(1)
}

/// Counts in `count` the periods in a row the guard turned a wanted move
/// into STOP; true, and the count restarted, once there are `BLOCKED_STEPS`.
fn held_back(count: &mut usize, wanted: Twist, twist: Twist) -> bool {
    let moving = wanted.v.abs() > 1e-6 || wanted.omega.abs() > 1e-6;
    *count = if twist == STOP && moving { *count + 1 } else { 0 };
    let stuck = *count >= BLOCKED_STEPS;
    if stuck {
        *count = 0;
    }
    stuck
}

/// The distance from pose `a` to pose `b`, a radian of heading counting as
/// `per_radian` metres.
fn distance(a: [f64; 3], b: [f64; 3], per_radian: f64) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1]) + wrap_angle(a[2] - b[2]).abs() * per_radian
}

/// The stall test on `clock`: whether working on `leg` has brought `error`
/// no lower, by `stall_progress`, for `stall_time`. The clock restarts on
/// such progress, on another leg, and after it has fired.
fn stalled(
    clock: &mut Option<(usize, f64, u64)>,
    config: &ControllerConfig,
    step: u64,
    leg: usize,
    error: f64,
) -> bool {
    if config.stall_time <= 0.0 {
        return false;
    }
    match *clock {
        Some((held, reference, since)) if held == leg && error > reference - config.stall_progress => {
            let stalled = (step - since) as f64 * config.dt >= config.stall_time;
            if stalled {
                *clock = None;
            }
            stalled
        }
        _ => {
            *clock = Some((leg, error, step));
            false
        }
    }
}

/// The high-level controller.
pub struct Controller<P: Planner> {
    /// The planning layer.
    pub planner: P,
    config: ControllerConfig,
    robot: Create2,
    object: ObjectGeometry,
    goal: [f64; 3],
    mode: Mode,
    choice: Option<Choice>,
    steps_since_opt: usize,
    predicted: Option<Vec2<f64>>,
    reposition_goal: Option<[f64; 3]>,
    grasp_steps: usize,
    settle_steps: usize,
    reposition_steps: usize,
    opt_ms: Option<f64>,
    /// Consecutive manipulation periods the guard stopped.
    blocked_steps: usize,
    /// Consecutive robot-motion periods the guard stopped.
    motion_blocked: usize,
    /// The leg the next Algorithm 1 run leaves out: the robot was stuck on it.
    exclude: Option<usize>,
    /// Control periods so far, and the last one that ran `manipulate`.
    steps: u64,
    manipulated_at: Option<u64>,
    /// The object's and robot's poses when Algorithm 1 last found no leg.
    no_plan_at: Option<([f64; 3], [f64; 3])>,
    /// The stall test's clocks, manipulating a leg and driving to one: the
    /// leg, the error (the object's to its goal, the robot's to the
    /// pre-grasp pose) when the clock last restarted, and that period.
    stall: Option<(usize, f64, u64)>,
    approach_stall: Option<(usize, f64, u64)>,
    /// The last period spent driving to a leg.
    driven_at: Option<u64>,
    /// A leg a stall test left out, and the period until which it stays
    /// out: left out for one run only, it was chosen again at the next.
    banned: Option<(usize, u64)>,
    /// Whether the last period ended holding a leg with the gripper closed.
    holding: bool,
    /// Periods left of backing off a leg that slipped out of the gripper.
    retreat: usize,
    /// The periods the current escape from between the legs began and last
    /// ran (`Controller::escape`).
    escaping: Option<(u64, u64)>,
    /// Until which period the robot, wedged, drives without keeping off
    /// the legs, and whether that ends once it is `RETREAT_CLEARANCE` clear
    /// of them.
    wedged_until: Option<(u64, bool)>,
    /// The periods that keeping off the legs changed the path's command,
    /// less those it did not, never below zero (`FILTERED_TIME`). It
    /// restarts whenever the robot's centre is not under the object, the
    /// filter is off, or a period passed without robot motion; escape
    /// periods leave it as it is.
    filtered: u64,
    /// The last period of robot motion (`Controller::guarded_motion`).
    guarded_at: Option<u64>,
}

impl<P: Planner> Controller<P> {
    /// A controller moving `object` to `goal`, once the configuration, the robot
    /// and the goal check out; otherwise every period would end with no plan,
    /// indistinguishable from a task that cannot be done.
    pub fn new(
        planner: P,
        config: ControllerConfig,
        robot: Create2,
        object: ObjectGeometry,
        goal: [f64; 3],
    ) -> Result<Self, ControllerError> {
        config.validate().map_err(ControllerError::Config)?;
        robot.validate()?;
        object.validate().map_err(ControllerError::Object)?;
        if !goal.iter().all(|v| v.is_finite()) {
            return Err(ControllerError::Goal(goal));
        }
        let c = Controller {
            planner,
            config,
            robot,
            object,
            goal,
            mode: Mode::RobotMotion,
            choice: None,
            steps_since_opt: 0,
            predicted: None,
            reposition_goal: None,
            grasp_steps: 0,
            settle_steps: 0,
            reposition_steps: 0,
            blocked_steps: 0,
            motion_blocked: 0,
            exclude: None,
            opt_ms: None,
            steps: 0,
            manipulated_at: None,
            no_plan_at: None,
            stall: None,
            approach_stall: None,
            driven_at: None,
            banned: None,
            holding: false,
            retreat: 0,
            escaping: None,
            wedged_until: None,
            filtered: 0,
            guarded_at: None,
        };
        // A goal against a wall is fine; rounding can leave its touching
        // footprint a hair inside.
        let clearance = c.footprint_distance(goal);
        if clearance < -GOAL_TOUCH {
            return Err(ControllerError::GoalBlocked {
                goal,
                depth: -clearance,
            });
        }
        Ok(c)
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    fn at_goal(&self, p: [f64; 3]) -> bool {
        (p[0] - self.goal[0]).hypot(p[1] - self.goal[1]) < self.config.goal_tolerance[0]
            && wrap_angle(p[2] - self.goal[2]).abs() < self.config.goal_tolerance[1]
    }

    fn within(&self, a: [f64; 3], b: [f64; 3]) -> bool {
        (a[0] - b[0]).hypot(a[1] - b[1]) < self.config.grasp_zone[0]
            && wrap_angle(a[2] - b[2]).abs() < self.config.grasp_zone[1]
    }

    fn decision(&self, twist: Twist, gripper: GripperCommand, costs: Vec<LegCosts>, replanned: bool) -> Decision {
        Decision {
            twist,
            gripper,
            mode: self.mode,
            leg: self.choice.as_ref().map(|c| c.leg),
            costs,
            replanned,
            opt_ms: self.opt_ms,
        }
    }

    /// The gripper command of a robot that wants to let go: hold, stopped,
    /// until the object is still (or `settle_time` has passed), then open.
    fn release(&mut self, input: &ControlInput) -> GripperCommand {
        let [vx, vy, w] = input.object_velocity;
        let still = vx.hypot(vy) < self.config.settle_speed[0] && w.abs() < self.config.settle_speed[1];
        if input.grasped.is_none() || still || self.settle_steps as f64 * self.config.dt >= self.config.settle_time {
            self.settle_steps = 0;
            GripperCommand::Open
        } else {
            self.settle_steps += 1;
            GripperCommand::Close
        }
    }

    /// The pre-grasp pose for the chosen leg at the object's current pose.
    fn pre_grasp(&self, input: &ControlInput, c: &Choice) -> [f64; 3] {
        let heading = input.object_pose[2] + c.relative_heading;
        self.object.grasp_pose(
            input.object_pose,
            c.leg,
            heading,
            &self.robot,
            self.config.pre_grasp_distance,
        )
    }

    /// One control period.
    pub fn step(&mut self, input: &ControlInput) -> Decision {
        if self.holding && input.grasped.is_none() {
            // The leg slipped out. Turning or driving on from there put the
            // body into the legs and shoved the chair into the bed (9 of the
            // contact plant's 13 gray chair collisions in `results/full25`);
            // back off it first, the grasp's creep reversed
            // (docs/controller.md, eighteenth pass).
            self.retreat = (self.config.pre_grasp_distance / (RETREAT_SPEED * self.config.dt)).ceil() as usize;
        }
        let d = self.decide(input);
        self.holding = input.grasped.is_some() && d.gripper == GripperCommand::Close;
        d
    }

    fn decide(&mut self, input: &ControlInput) -> Decision {
        self.opt_ms = None;
        self.steps += 1;
        if self.at_goal(input.object_pose) {
            // Done once let go; until then the mode it arrived in, holding still.
            let gripper = self.release(input);
            if gripper == GripperCommand::Open {
                self.mode = Mode::Done;
            }
            return self.decision(STOP, gripper, Vec::new(), false);
        }
        if self.planner.gave_up() {
            // Let go at once when about to touch, or when the held leg's
            // turn is taking the object towards the room (held still, the
            // object turns on about the leg); else once it is still.
            self.mode = Mode::StayPut;
            let turning = input.grasped.is_some_and(|leg| self.turning_towards_room(input, leg));
            let gripper = if turning || self.about_to_touch(input) {
                GripperCommand::Open
            } else {
                self.release(input)
            };
            return self.decision(STOP, gripper, Vec::new(), false);
        }
        // "Change": no plan, the object left the predicted tube, or a fixed
        // number of steps has passed. Grasping and repositioning finish first.
        let off_tube = self.predicted.is_some_and(|p| {
            (p - Vec2::new(input.object_pose[0], input.object_pose[1])).norm() > self.config.replan_tube
        });
        let busy = matches!(self.mode, Mode::Grasping | Mode::Repositioning);
        // With no plan, Algorithm 1 reruns at once when anything moved, and
        // otherwise every `replan_every` periods: from the same poses it gives
        // the same answer, and rerunning it every period was a large part of
        // a failed trial's time (the blue chair: 10 ms a period for 130 s).
        let waiting = self.choice.is_none()
            && self
                .no_plan_at
                .is_some_and(|(object, robot)| near(object, input.object_pose) && near(robot, input.robot_pose));
        let change =
            (self.choice.is_none() && !waiting) || off_tube || self.steps_since_opt >= self.config.replan_every;
        let mut costs = Vec::new();
        let mut replanned = false;
        if change && !busy {
            let t = Instant::now();
            let banned = self.banned.filter(|&(_, until)| self.steps < until).map(|(leg, _)| leg);
            let exclude = self.exclude.take().or(banned);
            self.choice = self.planner.opt(input, self.goal, input.grasped, exclude);
            if self.choice.is_none() && exclude.is_some() {
                // No other leg will do: keep trying the one held.
                self.choice = self.planner.opt(input, self.goal, input.grasped, None);
            }
            self.opt_ms = Some(t.elapsed().as_secs_f64() * 1e3);
            self.no_plan_at = match self.choice {
                None => Some((input.object_pose, input.robot_pose)),
                Some(_) => None,
            };
            self.steps_since_opt = 0;
            self.predicted = None;
            replanned = true;
            costs = match &self.choice {
                Some(c) => c.costs.clone(),
                None => self.planner.last_costs(),
            };
        }
        self.steps_since_opt += 1;
        let Some(choice) = self.choice.clone() else {
            self.mode = Mode::StayPut;
            let hold = self.hold_without_plan(input);
            return self.decision(STOP, hold, costs, replanned);
        };

        if self.mode == Mode::Repositioning {
            if input.grasped.is_some() {
                let gripper = self.release(input);
                return self.decision(STOP, gripper, costs, replanned);
            }
            let target = self.reposition_goal.unwrap_or_else(|| self.pre_grasp(input, &choice));
            self.reposition_steps += 1;
            if self.reposition_steps as f64 * self.config.dt > self.config.reposition_time {
                // The new grasp is out of reach (furniture, the object itself):
                // let Algorithm 1 choose afresh from here.
                self.mode = Mode::RobotMotion;
                self.reposition_goal = None;
                self.choice = None;
                return self.decision(STOP, GripperCommand::Open, costs, replanned);
            }
            if self.within(input.robot_pose, target) {
                self.mode = Mode::Grasping;
                self.grasp_steps = 0;
            } else {
                let twist = self.guarded_motion(input, target, choice.leg);
                return self.decision(twist, GripperCommand::Open, costs, replanned);
            }
        }

        if input.grasped == Some(choice.leg) {
            if self.config.reposition
                && self.object.out_of_limits(
                    input.object_pose,
                    input.robot_pose,
                    choice.leg,
                    &self.robot,
                    self.config.stuck_margin,
                    self.config.max_grasp_angle,
                )
                // find_new_goal: the best approach to the same leg from where the
                // object is now, if the robot can stand there; else keep going.
                && self.planner.can_stand(self.pre_grasp(input, &choice))
            {
                self.mode = Mode::Repositioning;
                self.reposition_steps = 0;
                self.reposition_goal = Some(self.pre_grasp(input, &choice));
                let gripper = self.release(input);
                return self.decision(STOP, gripper, costs, replanned);
            }
            if self.mode != Mode::Manipulation {
                self.blocked_steps = 0;
            }
            self.mode = Mode::Manipulation;
            // After a pause the last plan predicts a pose from before it; as
            // a warm start and a disturbance measurement it is wrong by all
            // the object moved meanwhile (the blue chair turned 0.29 rad in
            // 8 s of StayPut, and the first command after it lost the grasp).
            if self.manipulated_at != Some(self.steps - 1) {
                self.planner.interrupted();
            }
            self.manipulated_at = Some(self.steps);
            let [pos_tol, ori_tol] = self.config.goal_tolerance;
            let error = distance(input.object_pose, self.goal, pos_tol / ori_tol);
            if stalled(&mut self.stall, &self.config, self.steps, choice.leg, error) {
                self.ban(choice.leg);
            }
            let Some(plan) = self.planner.manipulate(input, self.goal, &choice) else {
                self.mode = Mode::StayPut;
                return self.decision(STOP, self.hold_without_plan(input), costs, replanned);
            };
            let [first, next, ..] = plan.states.as_slice() else {
                self.mode = Mode::StayPut;
                return self.decision(STOP, self.hold_without_plan(input), costs, replanned);
            };
            let pose = |x: &[f64]| [x[0], x[1], x[2]];
            let at = self.object.legs[choice.leg];
            let target = grasp_target(
                self.robot.gripper_point(input.robot_pose),
                to_world(pose(first), at),
                to_world(pose(next), at),
                self.config.grasp_gain,
            );
            self.predicted = Some(Vec2::new(next[0], next[1]));
            let later = pose(plan.states.get(2).unwrap_or(next));
            if let Some(c) = self.choice.as_mut() {
                c.plan = plan;
            }
            let wanted = steer_gripper(&self.robot, input.robot_pose, target, self.config.dt);
            // About to get stuck between two legs: the body, two periods on,
            // touching a leg it does not hold, and nearer it than now. On
            // the model plant nothing stops it there (15 of 80 trials drove
            // it over 2 cm into a leg while manipulating); on the contact
            // plant the leg shoves it. Re-position: let go, come back to the
            // best approach to the same leg, grasp again.
            let into_leg = self.config.avoid_legs && {
                let gap = |pose: [f64; 3], object: [f64; 3]| {
                    let centre = Vec2::new(pose[0], pose[1]);
                    self.object
                        .leg_gap(object, centre, self.robot.body_radius, Some(choice.leg))
                };
                let dt = 2.0 * self.config.dt;
                let ahead = self.robot.step(input.robot_pose, wanted.v, wanted.omega, dt);
                let (now, then) = (gap(input.robot_pose, input.object_pose), gap(ahead, later));
                then < 0.0 && then < now
            };
            // Without `reposition_at_legs` the robot stops there instead, as
            // it does with nowhere to stand: held back, it changes leg below.
            if into_leg && self.config.reposition_at_legs {
                let pre = self.pre_grasp(input, &choice);
                if self.planner.can_stand(pre) {
                    self.mode = Mode::Repositioning;
                    self.reposition_steps = 0;
                    self.reposition_goal = Some(pre);
                    let gripper = self.release(input);
                    return self.decision(STOP, gripper, costs, replanned);
                }
            }
            // With nowhere to stand for it, stop; held back for a second,
            // another leg is chosen below.
            let twist = if into_leg || self.object_nearing(input, choice.leg) {
                STOP
            } else {
                self.guard(input.robot_pose, wanted)
            };
            // About to touch, and the turn about the held leg is what takes
            // it there: held still, the leg pinned, the object turns on
            // (Φ1 puts no friction on that turn), while slid on without it
            // the object would stay clear. Then let go, which ends the
            // turn as the object's own wheels brake it: the blue chair,
            // turning about the held leg in task 3's corner, met the
            // bedside table under plans that said it would not. An object
            // sliding into the room is held and stopped instead; let go, it
            // coasts on (the contact plant's blue chair in task 1;
            // docs/controller.md, thirty-first pass).
            if self.about_to_touch(input) && self.turning_into_room(input, choice.leg) {
                return self.decision(STOP, GripperCommand::Open, costs, replanned);
            }
            // Stopped by the guard for a second, the robot is stuck on this
            // leg against the room (the walker parked at the right wall in
            // task 4, turned 0.2–0.7 rad from its goal heading, held at the
            // leg nearest the wall): choose afresh without it.
            if held_back(&mut self.blocked_steps, wanted, twist) {
                self.choose_without(choice.leg);
            }
            return self.decision(twist, GripperCommand::Close, costs, replanned);
        }
        if input.grasped.is_some() {
            // Holding another leg: release it first.
            self.mode = Mode::RobotMotion;
            let gripper = self.release(input);
            return self.decision(STOP, gripper, costs, replanned);
        }
        if self.retreat > 0 && self.clear_of_legs(input, RETREAT_CLEARANCE) {
            // Clear: done, so that the next approach to a leg is not taken
            // for the same retreat.
            self.retreat = 0;
        }
        if self.retreat > 0 {
            self.retreat -= 1;
            self.mode = Mode::RobotMotion;
            let back = Twist {
                v: -RETREAT_SPEED,
                omega: 0.0,
            };
            let twist = self.motion_guard(input.robot_pose, back);
            if twist == back {
                return self.decision(twist, GripperCommand::Open, costs, replanned);
            }
            self.retreat = 0;
        }
        let pre = self.pre_grasp(input, &choice);
        if self.mode == Mode::Grasping || self.within(input.robot_pose, pre) {
            return self.grasp_primitive(input, &choice, costs, replanned);
        }
        self.mode = Mode::RobotMotion;
        // The robot can be held in one place too: pure pursuit and the
        // motion guard taking turns beside a leg (the gray chair's task 2:
        // 9 of 50 trials rocked there for the rest of the run). The clock
        // counts one drive: carried over from the drive before a grasp, it
        // fired at once after every long grasp of the same leg.
        if self.driven_at != Some(self.steps - 1) {
            self.approach_stall = None;
        }
        self.driven_at = Some(self.steps);
        let [pos_tol, ori_tol] = self.config.grasp_zone;
        let error = distance(input.robot_pose, pre, pos_tol / ori_tol);
        if stalled(&mut self.approach_stall, &self.config, self.steps, choice.leg, error) {
            self.ban(choice.leg);
        }
        let twist = self.guarded_motion(input, pre, choice.leg);
        self.decision(twist, GripperCommand::Open, costs, replanned)
    }

    /// The robot's path command, through the same guard as manipulation:
    /// after a lost grasp beside furniture the robot starts inside the
    /// margin its path planner keeps, and pure pursuit from there drove the
    /// blue chair's robot into the bed in 20 of 50 trials of task 1. Where
    /// the guard would stop it, the robot takes the nearest move the guard
    /// lets through, if any; held back so for a second, either way, it asks
    /// Algorithm 1 for another leg.
    fn guarded_motion(&mut self, input: &ControlInput, target: [f64; 3], leg: usize) -> Twist {
        let wanted = self.planner.motion(input, target);
        // A drive that follows a grasp or a pause is a new one: what the
        // last drive counted of the filter's changes, and a wedge it left
        // that does not end once clear, would carry over to other legs.
        if self.guarded_at != self.steps.checked_sub(1) {
            self.filtered = 0;
            if self.wedged_until.is_some_and(|(_, ends_clear)| !ends_clear) {
                self.wedged_until = None;
            }
        }
        self.guarded_at = Some(self.steps);
        // An escape that ran its course without getting clear, or a path
        // under the object that the filter kept changing, leaves the robot
        // wedged: it then drives as its path says for a while.
        if self.wedged_until.is_some_and(|(_, ends_clear)| ends_clear)
            && self.leg_gap_after(input, STOP) >= RETREAT_CLEARANCE
        {
            self.wedged_until = None;
        }
        let wedged = self.wedged_until.is_some_and(|(until, _)| self.steps < until);
        let keep_off_legs = !wedged && (self.config.avoid_legs || self.object_near_room(input, LEGS_NEAR_ROOM));
        let wanted = if keep_off_legs {
            let filtered = self.around_legs(input, wanted);
            if self.rocked_under(input, wanted, filtered) {
                wanted
            } else {
                filtered
            }
        } else {
            self.filtered = 0;
            wanted
        };
        let wanted = self.not_pushing_towards_room(input, wanted);
        let pose = input.robot_pose;
        let mut twist = self.motion_guard(pose, wanted);
        if twist == STOP && wanted != STOP {
            // Pure pursuit cuts the corners of the path, and near the room
            // the guard then stopped the robot for good: the blue chair's in
            // task 3 stood 96 s at the corner of the bed, the one leg it can
            // take behind it. Take the nearest move the guard lets through,
            // but count it as held back, so that a robot that cannot get on
            // still asks for another leg.
            let now = self.leg_gap_after(input, STOP);
            let clear =
                |t: Twist| self.motion_guard(pose, t) == t && (!keep_off_legs || self.legs_allow(input, now, t));
            if let Some(t) = self.nearest_twist(pose, wanted, clear) {
                twist = t;
            }
        }
        if self.shoving(input) {
            // The body is pushing the object into the room (on the contact
            // plant it shoves the legs it passes: 4 of the 8 MPC collisions
            // of `results/full28` there were the object meeting the bed in
            // RobotMotion). Stopping there leaves the body pressed into
            // the leg, and the chair crept on into the bed; take the move
            // nearest the wanted one that takes the body off the legs.
            let now = self.leg_gap_after(input, STOP);
            let away = |t: Twist| self.motion_guard(pose, t) == t && self.legs_allow(input, now, t);
            twist = self.nearest_twist(pose, wanted, away).unwrap_or(STOP);
        }
        // Before the slowing: a robot slowed near a leg is not held back.
        let held = if twist == wanted { twist } else { STOP };
        if held_back(&mut self.motion_blocked, wanted, held) {
            self.choose_without(leg);
        }
        self.slow_near_legs(input, twist)
    }

    /// `twist`, slowed along its own arc to `RETREAT_SPEED` when it backs
    /// the body towards a leg, within `SLOW_GAP` of it two periods on, with
    /// the object within `SLOW_NEAR_ROOM` of the room: in every drive,
    /// also while keeping off the legs (1–3 cm from one) and while wedged.
    /// A bump at the 0.3 m/s top speed kicks a standing chair on its free
    /// casters: the robot of the blue chair's task 4 on the contact plant,
    /// backing into a leg, sent the chair 13 cm into the wall. Only backing:
    /// slowed forwards too, the contact plant's chairs lost 13 of their 105
    /// successes in tasks 1 and 4 (docs/controller.md, twenty-ninth pass).
    /// The slowed command ends a third of the way along the arc the guards
    /// passed, at a point they did not check, so it is checked again.
    fn slow_near_legs(&self, input: &ControlInput, twist: Twist) -> Twist {
        if twist.v >= -RETREAT_SPEED || !self.object_near_room(input, SLOW_NEAR_ROOM) {
            return twist;
        }
        let then = self.leg_gap_after(input, twist);
        if then >= SLOW_GAP || then >= self.leg_gap_after(input, STOP) {
            return twist;
        }
        let scale = RETREAT_SPEED / twist.v.abs();
        let slowed = Twist {
            v: twist.v * scale,
            omega: twist.omega * scale,
        };
        if self.motion_guard(input.robot_pose, slowed) == slowed {
            slowed
        } else {
            STOP
        }
    }

    /// The command nearest `wanted` that keeps the robot's body `LEG_MARGIN`
    /// clear of the object's legs over the next two periods, or, already
    /// nearer, takes it further away. The path planner keeps the body clear
    /// of the footprint only at its knots, pure pursuit cuts the corners
    /// between them, and a robot that has just let go starts inside the
    /// planner's margin: on the model plant, where nothing stops the body,
    /// 22 of 80 trials drove it over 2 cm into a leg on the way to a grasp.
    /// "Nearest" is by where the body would be. If no move qualifies, the
    /// robot is between legs, and it escapes (`Controller::escape`) until
    /// `RETREAT_CLEARANCE` clear, whatever its path says meanwhile. An
    /// escape that is not clear in `ESCAPE_TIME` leaves the robot wedged:
    /// without `avoid_legs`, it then drives as its path says for
    /// `WEDGED_TIME`.
    fn around_legs(&mut self, input: &ControlInput, wanted: Twist) -> Twist {
        let periods = |s: f64| periods(self.config.dt, s);
        let now = self.leg_gap_after(input, STOP);
        let escaping = self
            .escaping
            .is_some_and(|(_, last)| last + 1 == self.steps && now < RETREAT_CLEARANCE);
        if !escaping {
            if self.leg_gap_after(input, wanted) >= LEG_MARGIN {
                return wanted;
            }
            if let Some(t) = self.nearest_twist(input.robot_pose, wanted, |t| self.legs_allow(input, now, t)) {
                return t;
            }
        }
        let from = match self.escaping {
            Some((from, last)) if self.steps - last <= periods(ESCAPE_TIME) => from,
            _ => self.steps,
        };
        if self.steps - from >= periods(ESCAPE_TIME) && !self.config.avoid_legs {
            self.escaping = None;
            self.wedged_until = Some((self.steps + periods(WEDGED_TIME), true));
            return wanted;
        }
        self.escaping = Some((from, self.steps));
        self.escape(input, now, wanted)
    }

    /// Counts a period in which keeping off the legs turned the path's
    /// `wanted` command into `filtered` (`Controller::filtered`), and
    /// whether that has now gone on under the object for `FILTERED_TIME`
    /// more periods than not: the robot is then wedged, driving as its path
    /// says for `WEDGED_TIME`. Never with `avoid_legs`.
    fn rocked_under(&mut self, input: &ControlInput, wanted: Twist, filtered: Twist) -> bool {
        // An escape has its own clock and its own wedge.
        let escaped = self.escaping.is_some_and(|(_, last)| last == self.steps);
        let robot = Vec2::new(input.robot_pose[0], input.robot_pose[1]);
        // Only under the object: beside it, the body's bumps moved the
        // walker near the bed out of the plan's reach (the contact plant's
        // task 3, two trials lost), and the rocking there ends.
        self.filtered = if !self.object.covers(input.object_pose, robot) {
            0
        } else if escaped {
            self.filtered
        } else if filtered == wanted {
            self.filtered.saturating_sub(1)
        } else {
            self.filtered + 1
        };
        let dt = self.config.dt;
        if escaped || self.config.avoid_legs || self.filtered < periods(dt, FILTERED_TIME) {
            return false;
        }
        self.filtered = 0;
        self.escaping = None;
        self.wedged_until = Some((self.steps + periods(dt, WEDGED_TIME), false));
        true
    }

    /// The move out from between the legs: turn in place to the direction,
    /// forwards or backwards, in which 3 cm most widens the body's gap to
    /// the legs without bringing it within `MOTION_MARGIN` of the room, then
    /// back or creep along it at `RETREAT_SPEED`. Turning in place towards
    /// whatever the path said, as before, rocked the robot between the
    /// path's command and this filter's (the walker's robot in task 3, let
    /// go between its legs in the corner: 150 s, docs/controller.md,
    /// twenty-seventh pass).
    fn escape(&self, input: &ControlInput, now: f64, wanted: Twist) -> Twist {
        let pose = input.robot_pose;
        let centre = Vec2::new(pose[0], pose[1]);
        let mut best: Option<(f64, f64)> = None;
        for k in 0..ESCAPE_DIRECTIONS {
            let a = k as f64 * std::f64::consts::TAU / ESCAPE_DIRECTIONS as f64;
            let p = centre + Vec2::new(a.cos(), a.sin()) * 0.03;
            if self.planner.room_distance([p.x, p.y]) - self.robot.body_radius < MOTION_MARGIN {
                continue;
            }
            let gap = self.object.leg_gap(input.object_pose, p, self.robot.body_radius, None);
            if gap > now + 1e-3 && best.is_none_or(|(g, _)| gap > g) {
                best = Some((gap, a));
            }
        }
        let Some((_, a)) = best else {
            // Hemmed in by the legs and the room: creep on as the path
            // says, since standing still there ends the trial; with
            // `avoid_legs`, which never drives into a leg, turn in place.
            if self.config.avoid_legs {
                return Twist {
                    v: 0.0,
                    omega: if wanted.omega == 0.0 { 1.0 } else { wanted.omega },
                };
            }
            return self.robot.clip(Twist {
                v: wanted.v.clamp(-RETREAT_SPEED, RETREAT_SPEED),
                omega: wanted.omega,
            });
        };
        let ahead = wrap_angle(a - pose[2]);
        let behind = wrap_angle(a + std::f64::consts::PI - pose[2]);
        let (error, v) = if ahead.abs() <= behind.abs() {
            (ahead, RETREAT_SPEED)
        } else {
            (behind, -RETREAT_SPEED)
        };
        self.robot.clip(if error.abs() > ESCAPE_ALIGNED {
            Twist {
                v: 0.0,
                omega: (3.0 * error).clamp(-1.0, 1.0),
            }
        } else {
            Twist { v, omega: 2.0 * error }
        })
    }

    /// Whether the object's footprint is within `distance` of the room:
    /// there a bump of the body against a leg can push it into the room.
    fn object_near_room(&self, input: &ControlInput, distance: f64) -> bool {
        let p = input.object_pose;
        if self.planner.room_distance([p[0], p[1]]) - self.object.radius > distance {
            return false;
        }
        self.footprint_distance(p) < distance
    }

    /// The object's footprint at `pose`: its least distance to the room,
    /// over points 2 cm apart along its edges.
    fn footprint_distance(&self, pose: [f64; 3]) -> f64 {
        let fp = &self.object.footprint;
        let mut least = f64::INFINITY;
        for (i, &a) in fp.iter().enumerate() {
            let b = fp[(i + 1) % fp.len()];
            let n = ((b - a).norm() / 0.02).ceil().max(1.0) as usize;
            for k in 0..n {
                let w = to_world(pose, a + (b - a) * (k as f64 / n as f64));
                least = least.min(self.planner.room_distance([w.x, w.y]));
            }
        }
        least
    }

    /// The object's footprint distance to the room, carried three periods
    /// on at its measured velocity, when that is within `margin` and nearer
    /// than the distance now (else `None`).
    fn object_closing(&self, input: &ControlInput, margin: f64) -> Option<f64> {
        let [vx, vy, w] = input.object_velocity;
        let t = AHEAD_PERIODS * self.config.dt;
        let p = input.object_pose;
        let ahead = [p[0] + vx * t, p[1] + vy * t, p[2] + w * t];
        // Every footprint point is within `radius` of the origin, and the
        // room's distance changes by at most as much as the point moves:
        // far from the room, the scan along the edges cannot come within
        // `margin` (it was 3 % of a trial's time, run every period).
        if self.planner.room_distance([ahead[0], ahead[1]]) - self.object.radius > margin + 1e-6 {
            return None;
        }
        let then = self.footprint_distance(ahead);
        (then < margin && then < self.footprint_distance(p)).then_some(then)
    }

    /// Whether the robot's body, beside a leg it does not hold, is pushing
    /// the object towards the room: the object moves, and would come within
    /// `OBJECT_MARGIN` of it in three periods.
    fn shoving(&self, input: &ControlInput) -> bool {
        let body = self.object.leg_gap(
            input.object_pose,
            Vec2::new(input.robot_pose[0], input.robot_pose[1]),
            self.robot.body_radius,
            None,
        );
        body < RETREAT_CLEARANCE && self.object_closing(input, OBJECT_MARGIN).is_some()
    }

    /// The gripper command of a robot with no plan for the leg it holds:
    /// hold on, unless the object is about to touch the room
    /// (`LET_GO_MARGIN`). Stopped dead, the held leg turns the object's
    /// momentum into a spin about it, which swings the far corner on into
    /// the furniture (the blue chair in task 3's corner: 14 of the `model`
    /// plant's 15 MPC collisions in `results/full28`); let go, it coasts
    /// and slows (docs/controller.md, nineteenth pass).
    fn hold_without_plan(&self, input: &ControlInput) -> GripperCommand {
        match input.grasped {
            Some(_) if !self.about_to_touch(input) => GripperCommand::Close,
            _ => GripperCommand::Open,
        }
    }

    /// Whether the held object, carried three periods on at its measured
    /// velocity, comes within `LET_GO_MARGIN` of the room, nearer than now.
    fn about_to_touch(&self, input: &ControlInput) -> bool {
        self.object_closing(input, LET_GO_MARGIN).is_some()
    }

    /// Whether stopping is the safer move: the held object, moving on as it
    /// moves now for three periods, would come within `OBJECT_MARGIN` of
    /// the room, nearer than it is, and nearer than if the robot stopped
    /// (the leg then held still, the object turning on about it at its
    /// rate: the point-mass model's object does, with no friction against
    /// that spin). The plan keeps its clearances for the planning model; on
    /// the contact plant the walker, pushed past the bed's corner, turned
    /// faster than any plan said (docs/controller.md, eighteenth pass).
    fn object_nearing(&self, input: &ControlInput, leg: usize) -> bool {
        let Some(then) = self.object_closing(input, OBJECT_MARGIN) else {
            return false;
        };
        self.stopped_distance(input, leg) > then
    }

    /// Whether the held object's turn is what takes it to the room: turned
    /// on about the held leg at its yaw rate for three periods (the robot
    /// stopped) it comes within `LET_GO_MARGIN` of it, and slid on at its
    /// velocity for as long without turning it does not.
    fn turning_into_room(&self, input: &ControlInput, leg: usize) -> bool {
        let [vx, vy, _] = input.object_velocity;
        let t = AHEAD_PERIODS * self.config.dt;
        let p = input.object_pose;
        self.stopped_distance(input, leg) < LET_GO_MARGIN
            && self.footprint_distance([p[0] + vx * t, p[1] + vy * t, p[2]]) >= LET_GO_MARGIN
    }

    /// Whether the held object, turned on about the held leg at its yaw
    /// rate for three periods (the robot stopped), comes within
    /// `OBJECT_MARGIN` of the room and nearer than it is now. A planner that
    /// gave up has no plan to lose by letting go then, and held until still
    /// the blue chair in task 3's corner turned on into the bedside table
    /// from 4–6 cm (2 of 200 baseline trials; docs/controller.md,
    /// thirty-third pass). With a plan, `turning_into_room` waits until
    /// `LET_GO_MARGIN`.
    fn turning_towards_room(&self, input: &ControlInput, leg: usize) -> bool {
        let then = self.stopped_distance(input, leg);
        then < OBJECT_MARGIN && then < self.footprint_distance(input.object_pose)
    }

    /// The held object's footprint distance to the room three periods on if
    /// the robot stopped: the leg held still, the object turning on about
    /// it at its measured yaw rate.
    fn stopped_distance(&self, input: &ControlInput, leg: usize) -> f64 {
        let [_, _, w] = input.object_velocity;
        let t = AHEAD_PERIODS * self.config.dt;
        let p = input.object_pose;
        let pivot = to_world(p, self.object.legs[leg]);
        let (sin, cos) = (w * t).sin_cos();
        let centre = pivot + caster_model::math::rotate(sin, cos, Vec2::new(p[0], p[1]) - pivot);
        self.footprint_distance([centre.x, centre.y, p[2] + w * t])
    }

    /// Whether the robot's body and its gripper point are both `margin`
    /// clear of every leg.
    fn clear_of_legs(&self, input: &ControlInput, margin: f64) -> bool {
        let pose = input.robot_pose;
        let body = self.object.leg_gap(
            input.object_pose,
            Vec2::new(pose[0], pose[1]),
            self.robot.body_radius,
            None,
        );
        let gripper = self
            .object
            .leg_gap(input.object_pose, self.robot.gripper_point(pose), 0.0, None);
        body >= margin && gripper >= margin
    }

    /// The body's clearance of the legs after `t` held for two periods.
    fn leg_gap_after(&self, input: &ControlInput, t: Twist) -> f64 {
        let p = self.robot.step(input.robot_pose, t.v, t.omega, 2.0 * self.config.dt);
        self.object
            .leg_gap(input.object_pose, Vec2::new(p[0], p[1]), self.robot.body_radius, None)
    }

    /// `wanted`, unless the robot drives out from under the object as its
    /// path says (the wedge that does not end once clear, without
    /// `avoid_legs`) and `wanted` takes the body deeper into a leg it would
    /// push towards the room: then the nearest move that does not touch a
    /// leg, or does not touch it more, else a stop. Kicked so by the body,
    /// the contact plant's blue chair by the bottom wall met the wall in 4
    /// of the baseline's 50 trials of task 2 (thirty-second pass).
    fn not_pushing_towards_room(&self, input: &ControlInput, wanted: Twist) -> Twist {
        let under_wedge = self
            .wedged_until
            .is_some_and(|(until, ends_clear)| !ends_clear && self.steps < until);
        if !under_wedge || self.config.avoid_legs {
            return wanted;
        }
        let now = self.leg_gap_after(input, STOP);
        let then = self.leg_gap_after(input, wanted);
        if then >= 0.0 || then >= now || !self.bumps_towards_room(input, wanted) {
            return wanted;
        }
        self.nearest_twist(input.robot_pose, wanted, |t| {
            let g = self.leg_gap_after(input, t);
            g >= 0.0 || g >= now
        })
        .unwrap_or(STOP)
    }

    /// Whether `t`, over two periods, brings the body into a leg that it
    /// would push towards the room: the object's footprint, moved
    /// `PUSH_PROBE` along the push (body centre to leg centre), more than
    /// half of that nearer the room (a push within 60° of straight at it).
    /// A body squeezing out between two legs pushes them apart, along the
    /// room, and may.
    fn bumps_towards_room(&self, input: &ControlInput, t: Twist) -> bool {
        let p = self.robot.step(input.robot_pose, t.v, t.omega, 2.0 * self.config.dt);
        let body = Vec2::new(p[0], p[1]);
        let o = input.object_pose;
        let now = self.footprint_distance(o);
        (0..self.object.legs.len()).any(|i| {
            let d = to_world(o, self.object.legs[i]) - body;
            let n = d.norm();
            if n < 1e-9 || n - self.object.leg_radius[i] - self.robot.body_radius >= 0.0 {
                return false;
            }
            let push = d * (PUSH_PROBE / n);
            self.footprint_distance([o[0] + push.x, o[1] + push.y, o[2]]) < now - 0.5 * PUSH_PROBE
        })
    }

    /// Whether `t` keeps the body `LEG_MARGIN` clear of the legs, or,
    /// already nearer (`now`, the gap standing still), gains at least 1 mm.
    fn legs_allow(&self, input: &ControlInput, now: f64, t: Twist) -> bool {
        let g = self.leg_gap_after(input, t);
        if now >= LEG_MARGIN {
            g >= LEG_MARGIN
        } else {
            g > now + 1e-3
        }
    }

    /// Of a fixed set of moves (forward and back at two speeds, five turn
    /// rates), the one `allow` admits that puts the body nearest where
    /// `wanted` would, two periods on.
    fn nearest_twist(&self, pose: [f64; 3], wanted: Twist, allow: impl Fn(Twist) -> bool) -> Option<Twist> {
        let ahead = |t: Twist| self.robot.step(pose, t.v, t.omega, 2.0 * self.config.dt);
        let aim = ahead(wanted);
        let off = |t: Twist| {
            let p = ahead(t);
            (p[0] - aim[0]).hypot(p[1] - aim[1])
        };
        let mut best: Option<Twist> = None;
        for v in [-0.3, -0.15, 0.15, 0.3] {
            for omega in [-1.0, -0.5, 0.0, 0.5, 1.0] {
                let t = self.robot.clip(Twist { v, omega });
                if allow(t) && best.is_none_or(|b| off(t) < off(b)) {
                    best = Some(t);
                }
            }
        }
        best
    }

    /// Algorithm 1 chooses again now and for `stall_time` leaves `leg` out
    /// (unless no other leg will do).
    fn ban(&mut self, leg: usize) {
        let periods = (self.config.stall_time / self.config.dt).ceil() as u64;
        self.banned = Some((leg, self.steps.saturating_add(periods)));
        self.choose_without(leg);
    }

    /// The next period reruns Algorithm 1, leaving `leg` out.
    fn choose_without(&mut self, leg: usize) {
        self.exclude = Some(leg);
        self.steps_since_opt = self.config.replan_every;
    }

    /// The manipulation problem plans the object alone, so its plan may
    /// drive the robot's body into the room (the walker's task 3, turning
    /// out of the corner, into the bedside table). Stop rather than move the
    /// body, within `BODY_MARGIN` of the room over the next two periods,
    /// closer to it than it is.
    fn guard(&self, pose: [f64; 3], twist: Twist) -> Twist {
        let room = |p: [f64; 3]| self.planner.room_clearance([p[0], p[1]]);
        self.stop_if_nearing(pose, twist, BODY_MARGIN, room)
    }

    /// The robot's own motion is guarded by the true distance to the room:
    /// the planner's clearance is smaller near an obstacle's corner, and
    /// with it the guard stopped the gray chair's robot on its way into the
    /// corner of task 3 in 5 of 5 trials.
    fn motion_guard(&self, pose: [f64; 3], twist: Twist) -> Twist {
        let room = |p: [f64; 3]| self.planner.room_distance([p[0], p[1]]);
        self.stop_if_nearing(pose, twist, MOTION_MARGIN, room)
    }

    /// STOP if `twist` held for two periods ends within `margin` of the room
    /// and nearer it than now; else `twist`.
    fn stop_if_nearing(&self, pose: [f64; 3], twist: Twist, margin: f64, room: impl Fn([f64; 3]) -> f64) -> Twist {
        let ahead = self.robot.step(pose, twist.v, twist.omega, 2.0 * self.config.dt);
        let (now, then) = (room(pose), room(ahead));
        if then < self.robot.body_radius + margin && then < now {
            STOP
        } else {
            twist
        }
    }

    /// The predefined grasp: creep straight onto the leg, close, confirm.
    fn grasp_primitive(
        &mut self,
        input: &ControlInput,
        choice: &Choice,
        costs: Vec<LegCosts>,
        replanned: bool,
    ) -> Decision {
        if self.mode != Mode::Grasping {
            self.grasp_steps = 0;
        }
        self.mode = Mode::Grasping;
        self.grasp_steps += 1;
        let leg = to_world(input.object_pose, self.object.legs[choice.leg]);
        let gripper = self.robot.gripper_point(input.robot_pose);
        let gap = (leg - gripper).norm();
        // A creep of pre_grasp_distance at 0.1 m/s takes ~1.2 s; give up after 4 s.
        if self.grasp_steps as f64 * self.config.dt > 4.0 {
            self.mode = Mode::RobotMotion;
            return self.decision(STOP, GripperCommand::Open, costs, replanned);
        }
        if gap > GRASP_GAP {
            // Home the gripper point onto the leg at 0.1 m/s.
            let step = (0.1 * self.config.dt).min(gap);
            let twist = steer_gripper(
                &self.robot,
                input.robot_pose,
                gripper + (leg - gripper) / gap * step,
                self.config.dt,
            );
            return self.decision(twist, GripperCommand::Open, costs, replanned);
        }
        if self.footprint_distance(input.object_pose) < GRASP_MARGIN {
            // Too near the room to take hold of: wait, gripper open, until the
            // grasp times out and Algorithm 1 chooses afresh.
            return self.decision(STOP, GripperCommand::Open, costs, replanned);
        }
        self.decision(STOP, GripperCommand::Close, costs, replanned)
    }
}
