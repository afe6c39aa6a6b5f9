//! What the workspace-level tests share: reading the committed scenarios and building a trial cell.

use std::fs;
use std::path::{Path, PathBuf};

use caster_controller::{Controller, ControllerConfig, MpcControl};
use caster_model::PointMassWheel;
use caster_scenario::{parse_object, parse_robot, parse_room, parse_tasks};
use caster_trials::{Cell, Draw, mpc_controller};

/// The committed `scenarios/` folder.
pub fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

/// A file under `scenarios/`, by its path there.
pub fn read(name: &str) -> String {
    let path = dir().join(name);
    fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// The controller configuration of `object` in scenarios/controller.toml:
/// its `[controller]` table with the object's `[objects.<name>]` keys over
/// it, as `cargo xtask simulate` merges them.
pub fn config(object: &str) -> ControllerConfig {
    let file: toml::Table =
        toml::from_str(&read("controller.toml")).unwrap_or_else(|e| panic!("scenarios/controller.toml: {e}"));
    let table = |key: &str| file.get(key).and_then(|v| v.as_table()).cloned().unwrap_or_default();
    let mut merged = table("controller");
    if let Some(over) = table("objects").get(object).and_then(|v| v.as_table()) {
        merged.extend(over.clone());
    }
    merged
        .try_into()
        .unwrap_or_else(|e| panic!("scenarios/controller.toml, for `{object}`: {e}"))
}

// Each test file compiles this module on its own, and not all of them build a cell.
#[allow(dead_code)]
/// The cell of `object` in task `id`, planning with the mean of `draws` (the
/// prior means when `None`).
pub fn cell(object: &str, id: u32, draws: Option<Vec<Draw>>) -> Cell {
    let robot = parse_robot(&read("robot.toml"), "robot.toml").unwrap_or_else(|e| panic!("{e}"));
    let room = parse_room(&read("room.toml"), "room.toml").unwrap_or_else(|e| panic!("{e}"));
    let tasks = parse_tasks(&read("tasks.toml"), "tasks.toml").unwrap_or_else(|e| panic!("{e}"));
    let file = format!("objects/{object}.toml");
    let spec = parse_object(&read(&file), &file).unwrap_or_else(|e| panic!("{e}"));
    let task = tasks.iter().find(|t| t.id == id).expect("the task");
    Cell::new(&spec, &robot, &room, task, config(object), draws).unwrap_or_else(|e| panic!("{e}"))
}

/// The MPC controller of `cell`, planning towards its goal.
// Each test file compiles this module on its own, and not all of them build a controller.
#[allow(dead_code)]
pub fn controller(cell: &Cell) -> Controller<MpcControl<PointMassWheel, 7>> {
    controller_with(cell, &cell.config)
}

/// The MPC controller of `cell` with another configuration.
#[allow(dead_code)]
pub fn controller_with(cell: &Cell, config: &ControllerConfig) -> Controller<MpcControl<PointMassWheel, 7>> {
    mpc_controller(
        &cell.robot,
        &cell.spec,
        &cell.geometry,
        cell.params,
        config,
        &cell.scene,
        cell.poses.object_goal,
    )
    .unwrap_or_else(|e| panic!("{e}"))
}
