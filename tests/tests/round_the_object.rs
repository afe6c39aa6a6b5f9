//! With `avoid_legs`, the robot drives round the object to a grasp on its far side and keeps its
//! body out of the legs: the controller's motion on exact kinematics, the object standing still.

mod common;

use caster_controller::{ControlInput, ControllerConfig, Mode};
use caster_model::Vec2;
use caster_scenario::{Task, parse_object, parse_robot, parse_room};
use caster_trials::Cell;

/// The gray chair in the open room with only `graspable` legs graspable,
/// and the robot at `robot_start`.
fn cell(graspable: usize, robot_start: [f64; 3]) -> Cell {
    let robot = parse_robot(&common::read("robot.toml"), "robot.toml").unwrap_or_else(|e| panic!("{e}"));
    let room = parse_room(&common::read("room.toml"), "room.toml").unwrap_or_else(|e| panic!("{e}"));
    let mut chair = parse_object(&common::read("objects/gray_chair.toml"), "objects/gray_chair.toml")
        .unwrap_or_else(|e| panic!("{e}"));
    for (i, leg) in chair.legs.iter_mut().enumerate() {
        leg.graspable = i == graspable;
    }
    let task = Task {
        id: 1,
        name: "fetch the chair from the open room".into(),
        object_start: [3.0, 1.8, 0.0],
        object_goal: [3.0, 2.3, 0.0],
        robot_start,
        overrides: Vec::new(),
        origin: "tests/round_the_object.rs".into(),
        index: 0,
    };
    let config = ControllerConfig {
        avoid_legs: true,
        ..common::config("gray_chair")
    };
    Cell::new(&chair, &robot, &room, &task, config, None).unwrap_or_else(|e| panic!("{e}"))
}

/// Drives the robot on its own kinematics until the controller starts its
/// grasp, or `limit` seconds. Returns the time taken (None: never) and the
/// least clearance the body kept from any leg.
fn drive(cell: &Cell, limit: f64) -> (Option<f64>, f64) {
    let mut controller = common::controller(cell);
    let object = cell.poses.object_start;
    let mut pose = cell.poses.robot_start;
    let dt = cell.config.dt;
    let mut least = f64::INFINITY;
    for k in 0..(limit / dt) as usize {
        let d = controller.step(&ControlInput {
            object_pose: object,
            object_velocity: [0.0; 3],
            robot_pose: pose,
            grasped: None,
        });
        if d.mode == Mode::Grasping {
            return (Some(k as f64 * dt), least);
        }
        pose = cell.robot.step(pose, d.twist.v, d.twist.omega, dt);
        let gap = cell
            .geometry
            .leg_gap(object, Vec2::new(pose[0], pose[1]), cell.robot.body_radius, None);
        least = least.min(gap);
    }
    (None, least)
}

#[test]
fn the_robot_goes_round_the_chair_to_a_leg_on_its_far_side() {
    // Leg 0 (front left) faces north-west; the robot starts south of the
    // chair and south-east of it, so its way to the leg's approach leads
    // round one side of the chair.
    for start in [[3.0, 1.0, 0.0], [3.6, 1.2, std::f64::consts::PI]] {
        let (reached, least) = drive(&cell(0, start), 60.0);
        let t =
            reached.unwrap_or_else(|| panic!("from {start:?}: never reached the grasp; least leg gap {least:.3} m"));
        assert!(least > 0.0, "from {start:?}: the body came {least:.3} m into a leg");
        assert!(t < 40.0, "from {start:?}: {t:.1} s");
    }
}
