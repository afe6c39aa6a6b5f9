//! Algorithm 1 from starts in a tight corner: the blue chair parked behind the bedside table
//! (task 3) gets a plan, where a clearance floor above the start's own and nominal headings that
//! turn the chair before it leaves the corner once made every leg infeasible.

use std::fs;
use std::path::{Path, PathBuf};

use caster_controller::{ControlInput, ControllerConfig, Mode};
use caster_scenario::{parse_object, parse_robot, parse_room, parse_tasks};
use caster_trials::{Cell, mpc_controller};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

fn read(name: &str) -> String {
    let path = dir().join(name);
    fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

fn config() -> ControllerConfig {
    #[derive(serde::Deserialize)]
    struct File {
        controller: ControllerConfig,
    }
    toml::from_str::<File>(&read("controller.toml"))
        .unwrap_or_else(|e| panic!("scenarios/controller.toml: {e}"))
        .controller
}

fn first_step(object: &str, task: u32) -> (Mode, Vec<caster_controller::LegCosts>) {
    let robot = parse_robot(&read("robot.toml"), "robot.toml").unwrap_or_else(|e| panic!("{e}"));
    let room = parse_room(&read("room.toml"), "room.toml").unwrap_or_else(|e| panic!("{e}"));
    let tasks = parse_tasks(&read("tasks.toml"), "tasks.toml").unwrap_or_else(|e| panic!("{e}"));
    let file = format!("objects/{object}.toml");
    let spec = parse_object(&read(&file), &file).unwrap_or_else(|e| panic!("{e}"));
    let task = tasks.iter().find(|t| t.id == task).expect("the task");
    let cell = Cell::new(&spec, &robot, &room, task, config(), None).unwrap_or_else(|e| panic!("{e}"));
    let mut controller = mpc_controller(
        &cell.robot,
        &cell.spec,
        &cell.geometry,
        cell.params,
        &cell.config,
        &cell.scene,
        cell.poses.object_goal,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let d = controller.step(&ControlInput {
        object_pose: cell.poses.object_start,
        object_velocity: [0.0; 3],
        robot_pose: cell.poses.robot_start,
        grasped: None,
    });
    (d.mode, d.costs)
}

#[test]
fn the_blue_chair_in_task_3s_corner_gets_a_plan() {
    let (mode, costs) = first_step("blue_chair", 3);
    assert_eq!(mode, Mode::RobotMotion, "{costs:?}");
    assert!(costs.iter().any(|c| c.total().is_finite()), "{costs:?}");
}
