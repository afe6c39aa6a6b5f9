//! Algorithm 2's transitions driven by scripted states and a scripted planner (no solver), and
//! Algorithm 1's leg selection rule.

use caster_controller::{
    Choice, ControlInput, Controller, ControllerConfig, GripperCommand, LegCosts, Mode, ObjectGeometry, Planner, select,
};
use caster_model::{Create2, Twist, Vec2};
use caster_solver::{Plan, Presolve, Stats, Status};

fn robot() -> Create2 {
    Create2 {
        max_speed: 0.5,
        max_radius: 2.0,
        wheel_base: 0.235,
        body_radius: 0.17,
        gripper_offset: 0.25,
        axial_force_max: 20.0,
        lateral_force_max: 3.0,
    }
}

fn chair() -> ObjectGeometry {
    ObjectGeometry {
        legs: vec![
            Vec2::new(-0.22, 0.22),
            Vec2::new(0.22, 0.22),
            Vec2::new(-0.22, -0.22),
            Vec2::new(0.22, -0.22),
        ],
        graspable: vec![true; 4],
        leg_radius: vec![0.019; 4],
        com: Vec2::zeros(),
        radius: 0.25 * 2f64.sqrt(),
        footprint: vec![
            Vec2::new(-0.25, -0.25),
            Vec2::new(0.25, -0.25),
            Vec2::new(0.25, 0.25),
            Vec2::new(-0.25, 0.25),
        ],
        lateral_force_max: 3.0,
    }
}

#[test]
fn a_geometry_too_large_without_a_graspable_leg_or_a_grip_is_refused_by_field() {
    assert_eq!(chair().validate(), Ok(()));
    let mut huge = chair();
    for v in &mut huge.footprint {
        *v *= 1e12;
    }
    assert!(huge.validate().unwrap_err().contains("object.footprint[0]"));
    let none = ObjectGeometry {
        graspable: vec![false; 4],
        ..chair()
    };
    assert!(none.validate().unwrap_err().contains("object.graspable"));
    let slips = ObjectGeometry {
        lateral_force_max: -1.0,
        ..chair()
    };
    assert!(slips.validate().unwrap_err().contains("object.lateral_force_max"));
}

fn plan(states: Vec<Vec<f64>>) -> Plan {
    Plan {
        status: Status::Optimal,
        objective: 1.0,
        inputs: vec![[0.0, 0.0]; states.len().saturating_sub(1)],
        states,
        binaries: Vec::new(),
        stats: Stats::default(),
        presolve: Presolve::default(),
        clearance_slack: 0.0,
    }
}

fn costs(leg: usize, total: f64) -> LegCosts {
    LegCosts {
        leg,
        manipulation: total,
        motion: 0.0,
        reposition: 0.0,
        grasp: 0.0,
        status: Some(Status::Optimal),
    }
}

/// A planner that always picks `leg` (or nothing), plans the object one
/// centimetre towards +x, and drives straight.
struct Scripted {
    leg: Option<usize>,
    opt_calls: usize,
    /// A wall along x = wall.
    wall: f64,
    /// The leg chosen when `leg` is excluded (none: no other leg will do).
    other: Option<usize>,
    /// Every `exclude` Algorithm 1 was given.
    excludes: Vec<Option<usize>>,
    /// How often the machine said a manipulation step follows a pause.
    interruptions: usize,
    /// Where the robot's path heads, turning as it drives (none: straight
    /// on).
    towards: Option<[f64; 2]>,
    /// An obstacle filling y < floor (none: no such obstacle).
    floor: Option<f64>,
    /// A fixed command for the path to give, over `towards`.
    drive: Option<Twist>,
    /// Whether it has stopped for good (the LQR baseline's safety stop).
    gave_up: bool,
}

impl Planner for Scripted {
    fn opt(
        &mut self,
        input: &ControlInput,
        _goal: [f64; 3],
        _current: Option<usize>,
        exclude: Option<usize>,
    ) -> Option<Choice> {
        self.opt_calls += 1;
        self.excludes.push(exclude);
        let leg = match self.leg? {
            l if exclude == Some(l) => self.other?,
            l => l,
        };
        let p = input.object_pose;
        Some(Choice {
            leg,
            plan: plan(vec![
                vec![p[0], p[1], p[2], 0.0, 0.0, 0.0],
                vec![p[0] + 0.01, p[1], p[2], 0.1, 0.0, 0.0],
            ]),
            relative_heading: chair().approach(leg),
            costs: vec![costs(leg, 1.0)],
        })
    }
    fn manipulate(&mut self, input: &ControlInput, _goal: [f64; 3], _choice: &Choice) -> Option<Plan> {
        let p = input.object_pose;
        Some(plan(vec![
            vec![p[0], p[1], p[2], 0.0, 0.0, 0.0],
            vec![p[0] + 0.01, p[1], p[2], 0.1, 0.0, 0.0],
        ]))
    }
    fn motion(&mut self, input: &ControlInput, _target: [f64; 3]) -> Twist {
        if let Some(t) = self.drive {
            return t;
        }
        let Some([x, y]) = self.towards else {
            return Twist { v: 0.3, omega: 0.0 };
        };
        let p = input.robot_pose;
        let error = caster_model::wrap_angle((y - p[1]).atan2(x - p[0]) - p[2]);
        Twist {
            v: if error.abs() < 0.5 { 0.3 } else { 0.0 },
            omega: (2.0 * error).clamp(-1.0, 1.0),
        }
    }
    fn interrupted(&mut self) {
        self.interruptions += 1;
    }
    fn can_stand(&self, _pose: [f64; 3]) -> bool {
        true
    }
    fn gave_up(&self) -> bool {
        self.gave_up
    }
    fn room_clearance(&self, point: [f64; 2]) -> f64 {
        let wall = (self.wall - point[0]).abs();
        self.floor.map_or(wall, |y| wall.min(point[1] - y))
    }
}

fn scripted(leg: Option<usize>) -> Scripted {
    Scripted {
        leg,
        opt_calls: 0,
        wall: f64::INFINITY,
        other: None,
        excludes: Vec::new(),
        interruptions: 0,
        towards: None,
        floor: None,
        drive: None,
        gave_up: false,
    }
}

fn controller(leg: Option<usize>) -> Controller<Scripted> {
    Controller::new(
        scripted(leg),
        // Repositioning is off by default; these tests drive every mode.
        ControllerConfig {
            reposition: true,
            ..ControllerConfig::default()
        },
        robot(),
        chair(),
        [3.0, 0.0, 0.0],
    )
    .expect("valid")
}

fn input(object: [f64; 3], robot: [f64; 3], grasped: Option<usize>) -> ControlInput {
    ControlInput {
        object_pose: object,
        object_velocity: [0.0; 3],
        robot_pose: robot,
        grasped,
    }
}

/// The pre-grasp pose at `leg` (on its approach heading) and the pose
/// holding it.
fn grasp_poses(object: [f64; 3], leg: usize) -> ([f64; 3], [f64; 3]) {
    let heading = chair().approach(leg);
    let pre_grasp = ControllerConfig::default().pre_grasp_distance;
    (
        chair().grasp_pose(object, leg, heading, &robot(), pre_grasp),
        chair().grasp_pose(object, leg, heading, &robot(), 0.0),
    )
}

#[test]
fn motion_then_grasping_then_manipulation_then_repositioning_and_back() {
    let mut c = controller(Some(2));
    let object = [0.0, 0.0, 0.0];
    // Far away: robot motion, gripper open.
    let d = c.step(&input(object, [-2.0, -2.0, 0.0], None));
    assert_eq!(
        (d.mode, d.gripper, d.leg),
        (Mode::RobotMotion, GripperCommand::Open, Some(2))
    );
    assert!(d.replanned);
    // At the pre-grasp pose: the grasp primitive creeps forward, then closes.
    let (pre, on_leg) = grasp_poses(object, 2);
    let d = c.step(&input(object, pre, None));
    assert_eq!((d.mode, d.gripper), (Mode::Grasping, GripperCommand::Open));
    assert!(d.twist.v > 0.0, "creeps forward: {:?}", d.twist);
    let d = c.step(&input(object, on_leg, None));
    assert_eq!((d.mode, d.gripper), (Mode::Grasping, GripperCommand::Close));
    // Grasped: manipulation, gripper stays closed.
    let d = c.step(&input(object, on_leg, Some(2)));
    assert_eq!((d.mode, d.gripper), (Mode::Manipulation, GripperCommand::Close));
    // The robot swung onto the rear edge, between two legs: repositioning releases the leg.
    let swung = chair().grasp_pose(object, 2, std::f64::consts::PI, &robot(), 0.0);
    let d = c.step(&input(object, swung, Some(2)));
    assert_eq!((d.mode, d.gripper), (Mode::Repositioning, GripperCommand::Open));
    // Released, far from the new goal: still repositioning, moving.
    let d = c.step(&input(object, [-1.0, -1.0, 0.0], None));
    assert_eq!((d.mode, d.gripper), (Mode::Repositioning, GripperCommand::Open));
    // At the new pre-grasp pose: grasping again, then manipulation.
    let d = c.step(&input(object, pre, None));
    assert_eq!(d.mode, Mode::Grasping);
    let d = c.step(&input(object, on_leg, None));
    assert_eq!((d.mode, d.gripper), (Mode::Grasping, GripperCommand::Close));
    let d = c.step(&input(object, on_leg, Some(2)));
    assert_eq!(d.mode, Mode::Manipulation);
}

#[test]
fn the_grasp_does_not_close_on_an_object_touching_close_to_the_room() {
    // At leg 2 of the chair, its footprint's far side (x = 0.25) 8 mm from a
    // wall: the gripper stays open; 15 mm from it, it closes.
    let object = [0.0, 0.0, 0.0];
    let (pre, on_leg) = grasp_poses(object, 2);
    let close_at = |gap: f64| {
        let mut c = controller(Some(2));
        c.planner.wall = 0.25 + gap;
        let d = c.step(&input(object, pre, None));
        assert_eq!(d.mode, Mode::Grasping);
        c.step(&input(object, on_leg, None))
    };
    let near = close_at(0.008);
    assert_eq!(
        (near.mode, near.gripper, near.twist),
        (Mode::Grasping, GripperCommand::Open, Twist { v: 0.0, omega: 0.0 })
    );
    let clear = close_at(0.015);
    assert_eq!((clear.mode, clear.gripper), (Mode::Grasping, GripperCommand::Close));
}

#[test]
fn no_plan_means_stay_put_and_the_goal_means_done() {
    let mut c = controller(None);
    let d = c.step(&input([0.0, 0.0, 0.0], [-2.0, -2.0, 0.0], None));
    assert_eq!((d.mode, d.twist), (Mode::StayPut, Twist { v: 0.0, omega: 0.0 }));
    let d = c.step(&input([0.0, 0.0, 0.0], [-2.0, -2.0, 0.0], Some(1)));
    assert_eq!(
        (d.mode, d.gripper),
        (Mode::StayPut, GripperCommand::Close),
        "holds what it holds"
    );
    let d = c.step(&input([2.95, 0.02, 0.1], [-2.0, -2.0, 0.0], Some(1)));
    assert_eq!((d.mode, d.gripper), (Mode::Done, GripperCommand::Open));
}

/// With no leg to take, Algorithm 1 reruns every `replan_every` periods
/// while nothing moves, and at once when the object or the robot has moved.
#[test]
fn without_a_plan_algorithm_1_reruns_when_something_moved_or_every_replan_period() {
    let mut c = controller(None);
    let every = ControllerConfig::default().replan_every;
    let still = input([1.0, 0.0, 0.0], [-2.0, -2.0, 0.0], None);
    let runs: Vec<bool> = (0..2 * every + 1).map(|_| c.step(&still).replanned).collect();
    let expected: Vec<bool> = (0..2 * every + 1).map(|k| k % every == 0).collect();
    assert_eq!(runs, expected);
    assert_eq!(c.planner.opt_calls, 3);
    // Sensor noise of a few millimetres is not a change; 2 cm is.
    assert!(!c.step(&input([1.004, 0.003, 0.01], [-2.0, -2.0, 0.0], None)).replanned);
    assert!(c.step(&input([1.02, 0.0, 0.0], [-2.0, -2.0, 0.0], None)).replanned);
    // The robot turning by 0.1 rad is one too.
    assert!(c.step(&input([1.02, 0.0, 0.0], [-2.0, -2.0, 0.1], None)).replanned);
    assert!(!c.step(&input([1.02, 0.0, 0.0], [-2.0, -2.0, 0.1], None)).replanned);
    assert_eq!(c.mode(), Mode::StayPut);
}

#[test]
fn holding_the_wrong_leg_releases_it_and_replanning_waits_for_a_change() {
    let mut c = controller(Some(1));
    let d = c.step(&input([0.0, 0.0, 0.0], [-0.5, -0.5, 0.0], Some(3)));
    assert_eq!((d.mode, d.gripper), (Mode::RobotMotion, GripperCommand::Open));
    // No change: Algorithm 1 does not run again for replan_every steps.
    for _ in 0..5 {
        let d = c.step(&input([0.0, 0.0, 0.0], [-2.0, -2.0, 0.0], None));
        assert!(!d.replanned);
    }
    assert_eq!(c.planner.opt_calls, 1);
}

#[test]
fn selection_takes_the_least_total_and_changes_leg_only_for_a_saving_above_the_regrasp_cost() {
    let with = |leg: usize, manipulation: f64, grasp: f64| LegCosts {
        grasp,
        ..costs(leg, manipulation)
    };
    // Leg 0 is held (no re-grasp cost); leg 1 saves 3 but re-grasping costs 5.
    assert_eq!(select(&[with(0, 10.0, 0.0), with(1, 7.0, 5.0)]), Some(0));
    // A saving of 6 beats the re-grasp cost of 5.
    assert_eq!(select(&[with(0, 10.0, 0.0), with(1, 4.0, 5.0)]), Some(1));
    // Infinite costs never win; all infinite is StayPut.
    assert_eq!(select(&[with(0, f64::INFINITY, 0.0), with(1, 4.0, 5.0)]), Some(1));
    assert_eq!(select(&[with(0, f64::INFINITY, 0.0)]), None);
}

#[test]
fn manipulation_stops_rather_than_drive_the_body_into_the_room() {
    // Holding leg 1 from outside, the robot follows the plan's 1 cm a period
    // towards +x; a wall 2.5 cm past its body is reached within two periods.
    let object = [0.0, 0.0, 0.0];
    let g = chair();
    let pose = g.grasp_pose(object, 1, object[2] + g.approach(1), &robot(), 0.0);
    let step = |wall: f64| {
        let mut c = controller(Some(1));
        c.planner.wall = wall;
        c.step(&input(object, pose, Some(1)))
    };
    let free = step(f64::INFINITY);
    assert_eq!(free.mode, Mode::Manipulation);
    assert!(free.twist.v.abs() > 0.01, "{:?}", free.twist);
    let walled = step(pose[0] + robot().body_radius + 0.025);
    assert_eq!(walled.mode, Mode::Manipulation);
    assert_eq!(walled.twist, Twist { v: 0.0, omega: 0.0 });
    // Already that close, it may still move away.
    let behind = step(pose[0] - robot().body_radius - 0.01);
    assert!(behind.twist.v.abs() > 0.01, "{:?}", behind.twist);
}

/// Driving to a grasp, the robot does not touch the room: the guard puts
/// the nearest move it lets through in place of the wanted one, or STOP
/// when there is none, and held back so for ten periods the robot lets
/// Algorithm 1 choose without that leg.
#[test]
fn robot_motion_stops_short_of_the_room_and_then_chooses_another_leg() {
    // The scripted motion drives at 0.3 m/s along the heading: 6 cm in the
    // guard's two periods.
    let r = robot().body_radius;
    let ahead = |pose: [f64; 3], t: Twist| robot().step(pose, t.v, t.omega, 0.2);
    let object = [0.0, 0.0, 0.0];
    // Head on at a wall 4 cm beyond the body: only a slower move is let
    // through, one that ends at least the guard's 5 mm from the wall.
    let robot_pose = [-2.0, -2.0, 0.0];
    let mut c = controller(Some(1));
    c.planner.other = Some(2);
    c.planner.wall = robot_pose[0] + r + 0.04;
    let decisions: Vec<_> = (0..12).map(|_| c.step(&input(object, robot_pose, None))).collect();
    for d in &decisions[..10] {
        assert_eq!(d.mode, Mode::RobotMotion);
        assert!(d.twist.v < 0.3, "{:?}", d.twist);
        let end = ahead(robot_pose, d.twist);
        assert!(
            c.planner.wall - end[0] >= r + 0.005 - 1e-9,
            "{:?} ends at {end:?}",
            d.twist
        );
    }
    assert!(decisions[0].twist.v > 0.0, "{:?}", decisions[0].twist);
    assert_eq!(c.planner.excludes.iter().filter(|e| **e == Some(1)).count(), 1);
    assert_eq!(decisions.last().expect("decisions").leg, Some(2));
    // Already 4 mm from the wall, the only moves let through go away from
    // it, and the nearest to where the wanted one would go is still one.
    let mut c = controller(Some(1));
    c.planner.wall = robot_pose[0] + r + 0.004;
    let d = c.step(&input(object, robot_pose, None));
    assert!(ahead(robot_pose, d.twist)[0] <= robot_pose[0] + 1e-9, "{:?}", d.twist);
    // Heading 45° into the wall, 4 cm beyond the body, it goes on, slower,
    // gaining along the wall, where it used to stop.
    let slanted = [-2.0, -2.0, std::f64::consts::FRAC_PI_4];
    let mut c = controller(Some(1));
    c.planner.wall = slanted[0] + r + 0.04;
    let d = c.step(&input(object, slanted, None));
    let end = ahead(slanted, d.twist);
    assert!(d.twist.v > 0.0 && d.twist.v < 0.3, "{:?}", d.twist);
    assert!(end[1] > slanted[1] + 0.01, "{end:?}");
    assert!(c.planner.wall - end[0] >= r + 0.005 - 1e-9, "{end:?}");
    // With the wall 10 cm beyond the body it drives as wanted.
    let mut c = controller(Some(1));
    c.planner.wall = robot_pose[0] + r + 0.10;
    assert_eq!(c.step(&input(object, robot_pose, None)).twist.v, 0.3);
}

/// Held still by the guard for a second (the robot against the room), the
/// controller runs Algorithm 1 again without the held leg and turns to the
/// leg it gives; when no other leg will do, it keeps the one it holds.
#[test]
fn stuck_against_the_room_it_chooses_again_without_the_held_leg() {
    let object = [0.0, 0.0, 0.0];
    let g = chair();
    let pose = g.grasp_pose(object, 1, object[2] + g.approach(1), &robot(), 0.0);
    for other in [Some(2), None] {
        let mut c = controller(Some(1));
        c.planner.wall = pose[0] + robot().body_radius + 0.025;
        c.planner.other = other;
        let mut decisions = Vec::new();
        for _ in 0..12 {
            decisions.push(c.step(&input(object, pose, Some(1))));
        }
        // Ten periods stopped, then Algorithm 1 without leg 1.
        assert!(
            decisions[..10]
                .iter()
                .all(|d| d.mode == Mode::Manipulation && d.twist.v == 0.0)
        );
        assert_eq!(
            c.planner.excludes.iter().filter(|e| **e == Some(1)).count(),
            1,
            "{:?}",
            c.planner.excludes
        );
        let last = decisions.last().expect("decisions");
        match other {
            Some(l) => {
                assert_eq!(last.leg, Some(l));
                assert_ne!(last.mode, Mode::Manipulation);
            }
            None => {
                assert_eq!(last.leg, Some(1));
                assert_eq!(last.mode, Mode::Manipulation);
            }
        }
    }
}

/// Manipulation resumed after a pause (here a StayPut while holding the leg)
/// tells the planner its last plan and disturbance estimate are stale;
/// consecutive manipulation steps do not.
#[test]
fn manipulation_after_a_pause_tells_the_planner_its_last_plan_is_stale() {
    let mut c = controller(Some(2));
    let object = [0.0, 0.0, 0.0];
    let on_leg = chair().grasp_pose(object, 2, chair().approach(2), &robot(), 0.0);
    for _ in 0..3 {
        assert_eq!(c.step(&input(object, on_leg, Some(2))).mode, Mode::Manipulation);
    }
    assert_eq!(c.planner.interruptions, 1, "only the first step after the grasp");
    // No plan for a while: the robot holds still with the leg.
    c.planner.leg = None;
    let moved = [0.5, 0.0, 0.0];
    let d = c.step(&input(moved, on_leg, Some(2)));
    assert_eq!(d.mode, Mode::StayPut);
    c.step(&input(moved, on_leg, Some(2)));
    // A leg again once the object has moved on (Algorithm 1 reruns on a move).
    c.planner.leg = Some(2);
    let moved = [0.52, 0.0, 0.0];
    assert_eq!(c.step(&input(moved, on_leg, Some(2))).mode, Mode::Manipulation);
    assert_eq!(c.planner.interruptions, 2);
    assert_eq!(c.step(&input(moved, on_leg, Some(2))).mode, Mode::Manipulation);
    assert_eq!(c.planner.interruptions, 2);
}

/// With `avoid_legs`, a robot driven at a leg keeps its body clear of it:
/// the scripted motion drives straight along +x through the chair's leg at
/// (−0.22, 0.22); without it the body goes in.
#[test]
fn with_avoid_legs_robot_motion_keeps_the_body_out_of_the_legs() {
    let drive = |avoid_legs: bool| {
        let mut c = Controller::new(
            scripted(Some(3)),
            ControllerConfig {
                avoid_legs,
                ..ControllerConfig::default()
            },
            robot(),
            chair(),
            [3.0, 0.0, 0.0],
        )
        .expect("valid");
        let object = [0.0, 0.0, 0.0];
        let mut pose = [-0.8, 0.24, 0.0];
        let mut least = f64::INFINITY;
        for _ in 0..40 {
            let d = c.step(&input(object, pose, None));
            assert_eq!(d.mode, Mode::RobotMotion);
            pose = robot().step(pose, d.twist.v, d.twist.omega, 0.1);
            let gap = chair().leg_gap(object, Vec2::new(pose[0], pose[1]), robot().body_radius, None);
            least = least.min(gap);
        }
        (least, pose)
    };
    assert!(drive(false).0 < -0.1, "the scripted drive goes through the leg");
    let (least, end) = drive(true);
    assert!(least >= 0.01 - 1e-9, "the body came within {least} m of a leg");
    // Getting past is the path's job: a drive that keeps aiming at the leg
    // whatever the heading, as this one does, is held at it.
    assert!(end[0] < -0.22 - 0.17, "it ended at {end:?}");
}

/// Manipulating a leg for `stall_time` without bringing the object nearer
/// its goal, Algorithm 1 chooses again without that leg, once per
/// `stall_time`; an object that moves towards its goal never trips it.
#[test]
fn a_stalled_manipulation_chooses_again_without_the_held_leg() {
    let g = chair();
    let config = ControllerConfig::default();
    let n = (config.stall_time / config.dt).round() as usize;
    for moving in [false, true] {
        let mut c = controller(Some(1));
        c.planner.other = Some(2);
        let first_exclude = (0..(2 * n + 5)).find(|&k| {
            // Moving: 5 mm a period towards the goal at x = 3.
            let x = if moving { 0.005 * k as f64 } else { 0.0 };
            let object = [x, 0.0, 0.0];
            let pose = g.grasp_pose(object, 1, object[2] + g.approach(1), &robot(), 0.0);
            c.step(&input(object, pose, Some(1)));
            c.planner.excludes.contains(&Some(1))
        });
        if moving {
            assert_eq!(first_exclude, None, "{:?}", c.planner.excludes);
        } else {
            // The clock starts at the first manipulation period and fires
            // `stall_time` later; Algorithm 1 runs the period after.
            let k = first_exclude.expect("the stall test fired");
            assert!(
                (n..=n + 2).contains(&k),
                "fired at period {k}, stall_time is {n} periods"
            );
        }
    }
}

/// A robot held in one place on its way to a leg (here it never moves)
/// chooses again without that leg after `stall_time`, and Algorithm 1
/// leaves the leg out of every run for the next `stall_time`.
#[test]
fn a_stalled_approach_leaves_the_leg_out_for_stall_time() {
    let config = ControllerConfig::default();
    let n = (config.stall_time / config.dt).round() as usize;
    let mut c = controller(Some(1));
    c.planner.other = Some(2);
    let object = [0.0, 0.0, 0.0];
    let robot_pose = [-2.0, -2.0, 0.0];
    let mut fired = None;
    for k in 0..(3 * n) {
        c.step(&input(object, robot_pose, None));
        if fired.is_none() && c.planner.excludes.contains(&Some(1)) {
            fired = Some((k, c.planner.excludes.len()));
        }
    }
    let (k, runs_before) = fired.expect("the approach stall test fired");
    assert!(
        (n..=n + 2).contains(&k),
        "fired at period {k}, stall_time is {n} periods"
    );
    // Every run in the `stall_time` after it leaves leg 1 out; the replans
    // come every `replan_every` periods.
    let during = n / config.replan_every;
    let excludes = &c.planner.excludes[runs_before - 1..];
    assert!(excludes.len() > during, "{excludes:?}");
    assert!(excludes[..during].iter().all(|e| *e == Some(1)), "{excludes:?}");
}

/// The approach's clock counts one drive: a drive to the same leg after a
/// long manipulation of it starts its clock afresh.
#[test]
fn the_approach_clock_restarts_after_a_grasp() {
    let config = ControllerConfig::default();
    let n = (config.stall_time / config.dt).round() as usize;
    let g = chair();
    let mut c = controller(Some(1));
    c.planner.other = Some(2);
    let far = [-2.0, -2.0, 0.0];
    for _ in 0..n / 2 {
        c.step(&input([0.0, 0.0, 0.0], far, None));
    }
    // Manipulating with progress, longer than stall_time.
    let mut object = [0.0, 0.0, 0.0];
    for k in 0..(2 * n) {
        object = [0.005 * k as f64, 0.0, 0.0];
        let pose = g.grasp_pose(object, 1, object[2] + g.approach(1), &robot(), 0.0);
        c.step(&input(object, pose, Some(1)));
    }
    // The grasp lost: driving back, not yet stalled.
    for _ in 0..n / 2 {
        c.step(&input(object, far, None));
    }
    assert!(!c.planner.excludes.contains(&Some(1)), "{:?}", c.planner.excludes);
}

#[test]
fn a_lost_grasp_backs_straight_off_the_leg_for_at_most_the_creep_distance() {
    let object = [0.0, 0.0, 0.0];
    let heading = chair().approach(2);
    let on_leg = chair().grasp_pose(object, 2, heading, &robot(), 0.0);
    let config = ControllerConfig::default();
    let backing = Twist { v: -0.1, omega: 0.0 };
    let holding = |c: &mut Controller<Scripted>| {
        let d = c.step(&input(object, on_leg, Some(2)));
        assert_eq!((d.mode, d.gripper), (Mode::Manipulation, GripperCommand::Close));
    };
    // The leg slips out: the robot backs off, gripper open, while its
    // gripper point is within 3 cm of the leg.
    let mut c = controller(Some(2));
    holding(&mut c);
    let d = c.step(&input(object, on_leg, None));
    assert_eq!(
        (d.mode, d.gripper, d.twist),
        (Mode::RobotMotion, GripperCommand::Open, backing)
    );
    // 5 cm back (the gripper 3.1 cm from the leg's surface, the body
    // further) it is clear and goes on as usual.
    let back = |d: f64| {
        [
            on_leg[0] - d * on_leg[2].cos(),
            on_leg[1] - d * on_leg[2].sin(),
            on_leg[2],
        ]
    };
    let d = c.step(&input(object, back(0.05), None));
    assert_ne!(d.twist, backing, "clear of the legs, it stops backing off");
    // And that retreat is over: near the leg again (a new approach), the
    // robot does not back off.
    let d = c.step(&input(object, back(0.01), None));
    assert_ne!(d.twist, backing, "a finished retreat does not come back");
    // Never clear (the object follows it): it backs off for the creep's
    // distance at the creep's speed, 0.12 m at 0.1 m/s, and then stops.
    let mut c = controller(Some(2));
    holding(&mut c);
    let periods = (config.pre_grasp_distance / (0.1 * config.dt)).ceil() as usize;
    for k in 0..periods {
        let d = c.step(&input(object, on_leg, None));
        assert_eq!(d.twist, backing, "period {k}");
    }
    let d = c.step(&input(object, on_leg, None));
    assert_ne!(d.twist, backing, "the retreat is bounded");
    // A release the controller asked for is not a lost grasp.
    let mut c = controller(Some(2));
    holding(&mut c);
    let swung = chair().grasp_pose(object, 2, std::f64::consts::PI, &robot(), 0.0);
    let d = c.step(&input(object, swung, Some(2)));
    assert_eq!(d.gripper, GripperCommand::Open);
    let d = c.step(&input(object, swung, None));
    assert_ne!(d.twist, backing);
}

#[test]
fn manipulation_stops_when_the_object_is_about_to_reach_the_room() {
    // Holding leg 1 (at +x, +y), the robot is far from a wall at x = −0.30;
    // the chair's footprint is 5 cm from it. Moving at 0.1 m/s towards the
    // wall, in three periods it would be 2 cm from it: the robot stops.
    let object = [0.0, 0.0, 0.0];
    let g = chair();
    let pose = g.grasp_pose(object, 1, object[2] + g.approach(1), &robot(), 0.0);
    let step = |vx: f64| {
        let mut c = controller(Some(1));
        c.planner.wall = -0.30;
        let mut i = input(object, pose, Some(1));
        i.object_velocity = [vx, 0.0, 0.0];
        c.step(&i)
    };
    let stop = Twist { v: 0.0, omega: 0.0 };
    let nearing = step(-0.1);
    assert_eq!((nearing.mode, nearing.twist), (Mode::Manipulation, stop));
    // Moving away, or too slowly to come within 3 cm, it goes on.
    assert_ne!(step(0.1).twist, stop);
    assert_ne!(step(-0.05).twist, stop);
}

#[test]
fn with_no_plan_a_held_object_about_to_touch_the_room_is_let_go() {
    // Holding leg 1 with no plan (Algorithm 1 finds no leg), the chair's
    // footprint 5 cm from a wall at x = −0.30. At 0.16 m/s towards it, in
    // three periods it would be 2 mm from it: the robot lets go. At 0.1 m/s
    // (2 cm), or moving away, it holds on.
    let object = [0.0, 0.0, 0.0];
    let g = chair();
    let pose = g.grasp_pose(object, 1, object[2] + g.approach(1), &robot(), 0.0);
    let step = |vx: f64| {
        let mut c = controller(None);
        c.planner.wall = -0.30;
        let mut i = input(object, pose, Some(1));
        i.object_velocity = [vx, 0.0, 0.0];
        c.step(&i)
    };
    let stop = Twist { v: 0.0, omega: 0.0 };
    let closing = step(-0.16);
    assert_eq!(
        (closing.mode, closing.twist, closing.gripper),
        (Mode::StayPut, stop, GripperCommand::Open)
    );
    for vx in [-0.1, 0.16] {
        let d = step(vx);
        assert_eq!((d.mode, d.gripper), (Mode::StayPut, GripperCommand::Close), "vx = {vx}");
    }
}

#[test]
fn a_planner_that_gave_up_leaves_the_robot_stopped_letting_go_once_the_object_is_still_or_turning_towards_the_room() {
    // Holding leg 1, the chair's footprint 5 cm from a wall at x = −0.30.
    let object = [0.0, 0.0, 0.0];
    let g = chair();
    let pose = g.grasp_pose(object, 1, object[2] + g.approach(1), &robot(), 0.0);
    let stop = Twist { v: 0.0, omega: 0.0 };
    let mut c = controller(Some(1));
    c.planner.wall = -0.30;
    c.planner.gave_up = true;
    let mut i = input(object, pose, Some(1));
    // Still moving, away from the wall: held, stopped, until it is still
    // (or `settle_time` has passed).
    i.object_velocity = [0.05, 0.0, 0.0];
    let moving = c.step(&i);
    assert_eq!(
        (moving.mode, moving.twist, moving.gripper),
        (Mode::StayPut, stop, GripperCommand::Close)
    );
    i.object_velocity = [0.0; 3];
    let still = c.step(&i);
    assert_eq!(
        (still.mode, still.twist, still.gripper),
        (Mode::StayPut, stop, GripperCommand::Open)
    );
    // Let go, it neither drives to a leg nor asks Algorithm 1 for one.
    let far = input(object, [1.5, 0.0, std::f64::consts::PI], None);
    for _ in 0..30 {
        let d = c.step(&far);
        assert_eq!(
            (d.mode, d.twist, d.gripper),
            (Mode::StayPut, stop, GripperCommand::Open)
        );
    }
    assert_eq!(c.planner.opt_calls, 0);
    // About to touch the wall (2 mm from it in three periods), it lets go
    // at once, moving as it is.
    let mut c = controller(Some(1));
    c.planner.wall = -0.30;
    c.planner.gave_up = true;
    i.object_velocity = [-0.16, 0.0, 0.0];
    assert_eq!(c.step(&i).gripper, GripperCommand::Open);
    // Turning clockwise about the held leg, at (0.22, 0.22), at 0.15 rad/s:
    // in three periods the corner at (−0.25, −0.25) comes to
    // 0.22 − 0.47 (cos 0.045 + sin 0.045) = −0.271, 2.9 cm from the wall and
    // nearer than its 5 cm now. Held on until still, the turn would go on
    // into the wall: let go at once. At 0.05 rad/s it comes to 4.3 cm: held.
    let turning = |w: f64| {
        let mut c = controller(Some(1));
        c.planner.wall = -0.30;
        c.planner.gave_up = true;
        let mut i = input(object, pose, Some(1));
        i.object_velocity = [0.22 * w, -0.22 * w, w];
        c.step(&i)
    };
    let fast = turning(-0.15);
    assert_eq!(
        (fast.mode, fast.twist, fast.gripper),
        (Mode::StayPut, stop, GripperCommand::Open)
    );
    let slow = turning(-0.05);
    assert_eq!(
        (slow.mode, slow.twist, slow.gripper),
        (Mode::StayPut, stop, GripperCommand::Close)
    );
}

#[test]
fn with_a_plan_a_held_object_turning_into_the_room_is_let_go_and_one_sliding_into_it_is_held() {
    // Manipulating leg 1, at (0.22, 0.22) in the chair's frame, with a plan;
    // the chair's footprint 5 cm from a wall at x = −0.30.
    let object = [0.0, 0.0, 0.0];
    let g = chair();
    let pose = g.grasp_pose(object, 1, object[2] + g.approach(1), &robot(), 0.0);
    let step = |velocity: [f64; 3]| {
        let mut c = controller(Some(1));
        c.planner.wall = -0.30;
        let mut i = input(object, pose, Some(1));
        i.object_velocity = velocity;
        c.step(&i)
    };
    let stop = Twist { v: 0.0, omega: 0.0 };
    // Turning clockwise about the leg at 0.35 rad/s (its centre moving at
    // 0.35 · 0.22 m/s along (−1, 1)): in three periods the corner at
    // (−0.25, −0.25), 0.47 √2 m from the leg, comes to
    // 0.22 − 0.47 (cos 0.105 + sin 0.105) = −0.297, 3 mm from the wall,
    // and no nearer than 2.7 cm slid on without the turn. Let go.
    let w = -0.35;
    let turning = step([0.22 * w, -0.22 * w, w]);
    assert_eq!(
        (turning.mode, turning.twist, turning.gripper),
        (Mode::Manipulation, stop, GripperCommand::Open)
    );
    // Sliding at 0.16 m/s towards the wall, 2 mm from it in three periods,
    // without a turn: held, and stopped.
    let sliding = step([-0.16, 0.0, 0.0]);
    assert_eq!(
        (sliding.mode, sliding.twist, sliding.gripper),
        (Mode::Manipulation, stop, GripperCommand::Close)
    );
    // Turning so and sliding 0.08 m/s more towards the wall: slid on
    // without the turn, the footprint too comes within 3 mm of the wall
    // (−0.25 − 0.157 · 0.3 = −0.297), so letting go would not end what
    // takes it there: held, and stopped.
    let both = step([0.22 * w - 0.08, -0.22 * w, w]);
    assert_eq!(
        (both.mode, both.twist, both.gripper),
        (Mode::Manipulation, stop, GripperCommand::Close)
    );
}

#[test]
fn a_robot_shoving_the_object_into_the_room_takes_its_body_off_the_legs() {
    // Driving to a grasp, the robot's body stands 5 mm from leg 1 (at +x,
    // +y), facing −x, and its path says drive on; the chair's footprint is
    // 10 cm from a wall at x = −0.35, beyond the distance at which the body
    // keeps off the legs of an object near the room.
    let object = [0.0, 0.0, 0.0];
    let g = chair();
    let r = robot();
    let now = 0.005;
    let pose = [0.22 + g.leg_radius[1] + r.body_radius + now, 0.22, std::f64::consts::PI];
    let step = |vx: f64| {
        let mut c = controller(Some(1));
        c.planner.wall = -0.35;
        let mut i = input(object, pose, None);
        i.object_velocity = [vx, 0.0, 0.0];
        c.step(&i)
    };
    let wanted = Twist { v: 0.3, omega: 0.0 };
    // The chair still: the robot drives on as its path says.
    let still = step(0.0);
    assert_eq!((still.mode, still.twist), (Mode::RobotMotion, wanted));
    // The chair moving at 0.33 m/s towards the wall, 1 mm from it in three
    // periods: the robot's move takes its body further from the legs.
    let shoving = step(-0.33);
    assert_eq!(shoving.mode, Mode::RobotMotion);
    let t = shoving.twist;
    let ahead = r.step(pose, t.v, t.omega, 0.2);
    let gap = g.leg_gap(object, Vec2::new(ahead[0], ahead[1]), r.body_radius, None);
    assert!(gap > now, "gap {gap} after {t:?}");
}

/// A standing object within 8 cm of the room: the robot, driving, keeps
/// its body off the legs, since a bump can push the object into the room
/// (the contact plant's gray chair, docs/controller.md, twenty-seventh
/// pass). The same drive beside an object far from the room goes on.
#[test]
fn beside_an_object_near_the_room_robot_motion_keeps_the_body_off_the_legs() {
    let g = chair();
    let r = robot();
    let object = [0.0, 0.0, 0.0];
    // The body 5 mm from leg 1 (at +x, +y), facing −x, its path driving on.
    let start = [
        0.22 + g.leg_radius[1] + r.body_radius + 0.005,
        0.22,
        std::f64::consts::PI,
    ];
    let drive = |wall: f64| {
        let mut c = controller(Some(1));
        c.planner.wall = wall;
        let mut pose = start;
        let mut least = f64::INFINITY;
        for _ in 0..5 {
            let d = c.step(&input(object, pose, None));
            assert_eq!(d.mode, Mode::RobotMotion);
            pose = r.step(pose, d.twist.v, d.twist.omega, 0.1);
            least = least.min(g.leg_gap(object, Vec2::new(pose[0], pose[1]), r.body_radius, None));
        }
        (least, pose)
    };
    // The footprint 5 cm from a wall at x = −0.30: the robot moves, but
    // not into the leg.
    let (near, end) = drive(-0.30);
    assert!(near >= 0.005 - 1e-9, "the body came within {near} m of a leg");
    assert!(
        (end[0] - start[0]).hypot(end[1] - start[1]) > 0.01,
        "it stood still at {end:?}"
    );
    // 20 cm from it: the body goes into the leg, as the path says.
    let (far, _) = drive(-0.45);
    assert!(far < -0.05, "the drive stayed {far} m clear");
}

/// Where the robot may touch the legs, with the object's footprint 15 cm
/// from a wall (beyond the 8 cm at which it keeps off them), a robot
/// backing at its path's 0.3 m/s slows to 0.1 m/s once a leg is near
/// behind it, bumping it no faster. Driving forwards into the leg, or
/// backing with the object 25 cm from the wall, it is not slowed.
#[test]
fn a_robot_backing_into_a_leg_of_an_object_near_the_room_slows_to_a_creep_before_it() {
    let g = chair();
    let r = robot();
    let object = [0.0, 0.0, 0.0];
    let contact = 0.22 + g.leg_radius[1] + r.body_radius;
    let drive = |wall: f64, backwards: bool, omega: f64| {
        // 30 cm from leg 1 (at +x, +y), its path driving at the leg.
        let heading = if backwards { 0.0 } else { std::f64::consts::PI };
        let mut pose = [contact + 0.3, 0.22, heading];
        let mut c = controller(Some(1));
        c.planner.wall = wall;
        c.planner.drive = Some(Twist {
            v: if backwards { -0.3 } else { 0.3 },
            omega,
        });
        let mut speeds = Vec::new();
        for _ in 0..20 {
            let d = c.step(&input(object, pose, None));
            assert_eq!(d.mode, Mode::RobotMotion);
            let gap = g.leg_gap(object, Vec2::new(pose[0], pose[1]), r.body_radius, None);
            speeds.push((gap, d.twist));
            pose = r.step(pose, d.twist.v, d.twist.omega, 0.1);
        }
        let end = g.leg_gap(object, Vec2::new(pose[0], pose[1]), r.body_radius, None);
        (speeds, end)
    };
    // Straight back, and on an arc whose curvature the slowing keeps.
    for omega in [0.0, 0.2] {
        let (speeds, end) = drive(-0.40, true, omega);
        assert!(
            speeds.iter().any(|&(gap, t)| gap > 0.1 && (t.v + 0.3).abs() < 1e-12),
            "it never backed at full speed: {speeds:?}"
        );
        for &(gap, t) in &speeds {
            if gap < 0.03 {
                assert!(t.v.abs() <= 0.1 + 1e-12, "{t:?} with the body {gap} m from the leg");
            }
            if t.v != 0.0 {
                assert!(
                    (t.omega / t.v + omega / 0.3).abs() < 1e-9,
                    "{t:?} is off the path's arc"
                );
            }
        }
        assert!(
            end < 0.0,
            "the path's drive goes on into the leg, slowly; it stopped {end} m short"
        );
    }
    for (wall, backwards, case) in [(-0.40, false, "forwards"), (-0.50, true, "25 cm from the room")] {
        let (speeds, _) = drive(wall, backwards, 0.0);
        assert!(
            speeds.iter().all(|&(_, t)| (t.v.abs() - 0.3).abs() < 1e-12),
            "slowed, {case}: {speeds:?}"
        );
    }
}

/// The chair at the origin with its legs `half` a side from its centre,
/// its footprint 5 cm from a wall at x = −0.30, and a controller for leg 1
/// whose path heads `towards` (none: straight on).
#[test]
fn a_robot_driving_out_from_under_the_object_does_not_bump_a_leg_towards_the_room() {
    // The same chair, 5 cm from the wall at x = −0.30, but the path heads
    // out through leg 2, at (−0.20, −0.20): once taken for wedged, the
    // path's drive would push that leg, and the chair, towards the wall.
    // It keeps off the leg for the whole 10 s instead.
    let (g, mut c) = narrow_chair_by_a_wall(0.20, Some([-1.5, -1.5]));
    let r = robot();
    let object = [0.0, 0.0, 0.0];
    let gap = |pose: [f64; 3]| g.leg_gap(object, Vec2::new(pose[0], pose[1]), r.body_radius, None);
    let mut pose = [0.0, 0.0, -0.75 * std::f64::consts::PI];
    let mut least = f64::INFINITY;
    for _ in 0..100 {
        let d = c.step(&input(object, pose, None));
        assert_eq!(d.mode, Mode::RobotMotion);
        pose = r.step(pose, d.twist.v, d.twist.omega, 0.1);
        least = least.min(gap(pose));
    }
    assert!(least >= 0.0, "the body went {} m into a leg", -least);
}

fn narrow_chair_by_a_wall(half: f64, towards: Option<[f64; 2]>) -> (ObjectGeometry, Controller<Scripted>) {
    let mut g = chair();
    for leg in &mut g.legs {
        *leg *= half / 0.22;
    }
    let mut planner = scripted(Some(1));
    planner.wall = -0.30;
    planner.towards = towards;
    let c = Controller::new(
        planner,
        ControllerConfig::default(),
        robot(),
        g.clone(),
        [3.0, 0.0, 0.0],
    )
    .expect("valid");
    (g, c)
}

/// Wedged between two legs of an object near the room, its path driving
/// it into one of them, the robot turns and backs or creeps out along the
/// way that widens the gap, rather than rocking in place.
#[test]
fn a_robot_wedged_between_the_legs_escapes_without_touching_them() {
    // A chair with its legs 0.42 m apart: the 0.34 m body centred between
    // two of them keeps 2.1 cm from each, less than the 3 cm it backs off
    // to.
    let (g, mut c) = narrow_chair_by_a_wall(0.21, None);
    let r = robot();
    let object = [0.0, 0.0, 0.0];
    // Between legs 1 (+x, +y) and 3 (+x, −y), facing leg 1.
    let mut pose = [0.21, 0.0, std::f64::consts::FRAC_PI_2];
    let gap = |pose: [f64; 3]| g.leg_gap(object, Vec2::new(pose[0], pose[1]), r.body_radius, None);
    let start = gap(pose);
    assert!((start - 0.021).abs() < 1e-9, "{start}");
    let mut least = start;
    let mut clear_at = None;
    for k in 0..30 {
        let d = c.step(&input(object, pose, None));
        assert_eq!(d.mode, Mode::RobotMotion);
        pose = r.step(pose, d.twist.v, d.twist.omega, 0.1);
        least = least.min(gap(pose));
        if gap(pose) >= 0.03 {
            clear_at = Some(k);
            break;
        }
    }
    // It drives once within 0.2 rad of the way out, so its first
    // centimetres may take a couple of millimetres of the gap.
    assert!(least >= start - 3e-3, "the body came within {least} m of a leg");
    assert!(clear_at.is_some(), "still {} m from the legs at {pose:?}", gap(pose));
}

#[test]
fn a_controller_with_a_bad_config_robot_or_goal_is_refused_by_name() {
    let build = |config: ControllerConfig, robot: Create2, goal: [f64; 3]| {
        Controller::new(scripted(Some(3)), config, robot, chair(), goal)
            .err()
            .map(|e| e.to_string())
    };
    assert_eq!(build(ControllerConfig::default(), robot(), [3.0, 0.0, 0.0]), None);
    let bad_config = ControllerConfig {
        horizon: 0,
        ..ControllerConfig::default()
    };
    let err = build(bad_config, robot(), [3.0, 0.0, 0.0]).expect("refused");
    assert!(err.contains("controller.horizon = 0"), "{err}");
    let bad_config = ControllerConfig {
        replan_every: 0,
        ..ControllerConfig::default()
    };
    let err = build(bad_config, robot(), [3.0, 0.0, 0.0]).expect("refused");
    assert!(
        err.contains("controller.replan_every = 0") && !err.contains("horizon"),
        "{err}"
    );
    let mut bad_robot = robot();
    bad_robot.max_speed = f64::NAN;
    let err = build(ControllerConfig::default(), bad_robot, [3.0, 0.0, 0.0]).expect("refused");
    assert!(err.contains("max_speed"), "{err}");
    let err = build(ControllerConfig::default(), robot(), [3.0, f64::NAN, 0.0]).expect("refused");
    assert!(err.contains("goal"), "{err}");
    // A goal whose footprint, 0.5 m square about it, reaches 0.35 m into
    // an obstacle filling y < 0.1; one whose footprint just clears it is fine.
    let with_floor = |goal: [f64; 3]| {
        let mut planner = scripted(Some(3));
        planner.floor = Some(0.1);
        Controller::new(planner, ControllerConfig::default(), robot(), chair(), goal)
            .err()
            .map(|e| e.to_string())
    };
    let err = with_floor([3.0, 0.0, 0.0]).expect("refused");
    assert!(err.contains("goal") && err.contains("0.350 m inside"), "{err}");
    assert_eq!(with_floor([3.0, 0.36, 0.0]), None);
    // Touching it, as a goal against a wall does, is fine.
    assert_eq!(with_floor([3.0, 0.35, 0.0]), None);
    // An object whose footprint has an infinite vertex is refused by name,
    // not scanned for ever.
    let mut bad_object = chair();
    bad_object.footprint[2].x = f64::INFINITY;
    let err = Controller::new(
        scripted(Some(3)),
        ControllerConfig::default(),
        robot(),
        bad_object,
        [3.0, 0.0, 0.0],
    )
    .err()
    .map(|e| e.to_string())
    .expect("refused");
    assert!(err.contains("object.footprint[2]"), "{err}");
}

/// Under an object near the room, its path heading out between two legs
/// with too little room to keep clear of both, the robot does not rock
/// for good between the path's command and the nearest clear move: once
/// that filter has changed the path's command more often than not for
/// 5 s, it drives as its path says.
#[test]
fn a_robot_whose_path_the_leg_filter_keeps_changing_drives_on_as_its_path_says() {
    // Legs 0.40 m apart: the 0.34 m body between two of them keeps 1.1 cm
    // from each, and only on their middle line.
    let (g, mut c) = narrow_chair_by_a_wall(0.20, Some([1.5, 0.08]));
    let r = robot();
    let object = [0.0, 0.0, 0.0];
    let gap = |pose: [f64; 3]| g.leg_gap(object, Vec2::new(pose[0], pose[1]), r.body_radius, None);
    let mut pose = [0.0, 0.0, 0.8];
    let mut out_at = None;
    for k in 0..100 {
        let d = c.step(&input(object, pose, None));
        assert_eq!(d.mode, Mode::RobotMotion);
        pose = r.step(pose, d.twist.v, d.twist.omega, 0.1);
        // Before the 5 s are up it keeps off the legs (it rocks 2.6–4 cm
        // from leg 1 from 0.6 s on) and stays under the chair.
        if k < 50 {
            assert!(
                gap(pose) >= 0.01,
                "at {k} the body came within {} m of a leg",
                gap(pose)
            );
            assert!(pose[0] < 0.2, "out at {k}, before the filter had held it 5 s: {pose:?}");
        }
        if pose[0] > 0.6 {
            out_at = Some(k);
            break;
        }
    }
    assert!(out_at.is_some(), "still under the object at {pose:?}");
}
