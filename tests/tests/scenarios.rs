//! Every file in `scenarios/` parses and validates, every task works with every object (its poses
//! clear, a route from start to goal), and a goal walled in is refused.

mod common;

use std::fs;
use std::path::{Path, PathBuf};

use caster_controller::can_grasp;

use caster_model::{Create2, ObjectSpec};
use caster_scenario::{
    Room, Task, parse_object, parse_robot, parse_room, parse_tasks, validate_overrides, validate_task,
};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

fn read(path: &Path) -> String {
    fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

fn origin(path: &Path) -> String {
    path.strip_prefix(dir()).unwrap_or(path).display().to_string()
}

fn load<T, E: std::fmt::Display>(name: &str, parse: impl Fn(&str, &str) -> Result<T, E>) -> T {
    let path = dir().join(name);
    parse(&read(&path), &origin(&path)).unwrap_or_else(|e| panic!("{e}"))
}

fn objects() -> Vec<ObjectSpec> {
    let objects_dir = dir().join("objects");
    let mut paths: Vec<PathBuf> = fs::read_dir(&objects_dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", objects_dir.display()))
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    paths.sort();
    paths
        .iter()
        .map(|path| {
            let spec = parse_object(&read(path), &origin(path)).unwrap_or_else(|e| panic!("{e}"));
            let stem = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            assert_eq!(
                spec.name,
                stem,
                "{}: the object's name must match its file name",
                origin(path)
            );
            spec
        })
        .collect()
}

#[test]
fn the_four_objects_parse_and_validate() {
    let names: Vec<String> = objects().into_iter().map(|o| o.name).collect();
    assert_eq!(names, ["blue_chair", "gray_chair", "rack", "walker"]);
}

#[test]
fn objects_are_in_the_papers_ranges() {
    for o in objects() {
        assert!((2.0..=5.0).contains(&o.mass), "{}: mass {} kg", o.name, o.mass);
        for axis in 0..2 {
            let lo = o.footprint.iter().map(|p| p[axis]).fold(f64::INFINITY, f64::min);
            let hi = o.footprint.iter().map(|p| p[axis]).fold(f64::NEG_INFINITY, f64::max);
            assert!(
                (0.3..=0.9).contains(&(hi - lo)),
                "{}: footprint size {} m",
                o.name,
                hi - lo
            );
        }
        for p in [
            o.priors.point_mass_wheel().map(|_| ()),
            o.priors.two_wheel().map(|_| ()),
            o.priors.friction_only().map(|_| ()),
        ] {
            assert_eq!(p, Ok(()), "{}", o.name);
        }
    }
}

#[test]
fn room_and_robot_parse_and_validate() {
    let room: Room = load("room.toml", parse_room);
    assert_eq!(room.obstacles.len(), 4);
    let robot: Create2 = load("robot.toml", parse_robot);
    assert_eq!(robot.body_radius, 0.17);
}

#[test]
fn every_task_is_valid_for_every_object() {
    let room: Room = load("room.toml", parse_room);
    let robot: Create2 = load("robot.toml", parse_robot);
    let tasks: Vec<Task> = load("tasks.toml", parse_tasks);
    let objects = objects();
    let names: Vec<&str> = objects.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(validate_overrides(&tasks, &names), Ok(()));
    assert_eq!(tasks.iter().map(|t| t.id).collect::<Vec<_>>(), [1, 2, 3, 4]);
    let mut failures = Vec::new();
    for task in &tasks {
        for object in &objects {
            if let Err(e) = validate_task(&room, &robot, object, task) {
                failures.push(e.to_string());
            }
            if let Err(e) = caster_trials::check_route(&room, object, task) {
                failures.push(e.to_string());
            }
        }
    }
    assert!(
        failures.is_empty(),
        "invalid task x object pairs:\n{}",
        failures.join("\n")
    );
}

#[test]
fn a_goal_walled_in_by_furniture_is_refused_and_one_open_on_a_side_is_not() {
    let robot: Create2 = load("robot.toml", parse_robot);
    let tasks: Vec<Task> = load("tasks.toml", parse_tasks);
    let walker = objects().into_iter().find(|o| o.name == "walker").expect("the walker");
    let task = &tasks[0];
    let goal = task.object_goal;
    // Boards round the goal, 1 cm apart at the corners: its poses clear, no way in.
    let ring = |east: bool| {
        let (x, y, h) = (goal[0], goal[1], 0.45);
        let board = |name: &str, r: [f64; 4]| {
            format!(
                "[[obstacles]]\nname = \"{name}\"\nrect = {{ x_min = {}, x_max = {}, y_min = {}, y_max = {} }}\n",
                r[0], r[1], r[2], r[3]
            )
        };
        let mut room = "name = \"ring\"\nwalls = { x_min = 0.0, x_max = 5.0, y_min = 0.0, y_max = 4.0 }\n".to_string();
        room += &board("s", [x - h, x + h, y - h - 0.05, y - h]);
        room += &board("n", [x - h, x + h, y + h, y + h + 0.05]);
        room += &board("w", [x - h - 0.05, x - h, y - h + 0.01, y + h - 0.01]);
        if east {
            room += &board("e", [x + h, x + h + 0.05, y - h + 0.01, y + h - 0.01]);
        }
        parse_room(&room, "ring.toml").unwrap_or_else(|e| panic!("{e}"))
    };
    let closed = ring(true);
    validate_task(&closed, &robot, &walker, task).unwrap_or_else(|e| panic!("the poses are clear: {e}"));
    let err = caster_trials::check_route(&closed, &walker, task).expect_err("walled in");
    assert!(
        err.to_string().contains("task 1") && err.to_string().contains("`walker`"),
        "{err}"
    );
    // Without the east board, the side facing the start is open.
    let open = ring(false);
    validate_task(&open, &robot, &walker, task).unwrap_or_else(|e| panic!("{e}"));
    assert!(caster_trials::check_route(&open, &walker, task).is_ok());
}

/// Whether the robot can take some graspable leg of `object` at `pose`, by
/// Algorithm 1's own test (`caster_controller::can_grasp`: the body, grown by
/// the stand margin, clear of the room at the grasp and pre-grasp poses).
fn some_leg_reachable(room: &Room, robot: &Create2, object: &ObjectSpec, pose: [f64; 3]) -> bool {
    let scene = caster_trials::scene(room).unwrap_or_else(|e| panic!("{e}"));
    let geometry = caster_trials::geometry(object, robot);
    let config = common::config(&object.name);
    (0..object.legs.len()).any(|k| object.legs[k].graspable && can_grasp(&geometry, robot, &scene, &config, pose, k))
}

#[test]
fn every_override_is_needed() {
    // An override must fix a real problem: without it, its object would
    // collide at a pose of the task, or no graspable leg could be reached.
    let room: Room = load("room.toml", parse_room);
    let robot: Create2 = load("robot.toml", parse_robot);
    let tasks: Vec<Task> = load("tasks.toml", parse_tasks);
    let objects = objects();
    for task in &tasks {
        for o in &task.overrides {
            let object = objects
                .iter()
                .find(|x| x.name == o.object)
                .unwrap_or_else(|| panic!("no object {}", o.object));
            let mut bare = task.clone();
            bare.overrides.clear();
            let start = bare.poses_for(&object.name).object_start;
            assert!(
                validate_task(&room, &robot, object, &bare).is_err()
                    || !some_leg_reachable(&room, &robot, object, start),
                "task {}: the override for `{}` is not needed",
                task.id,
                o.object
            );
        }
    }
}

/// The README's walkthrough object (docs/examples/tea_cart.toml) parses,
/// validates and suits every task as it stands, with a leg the robot can
/// take at every start: the walkthrough copies it into a scenario folder
/// and runs the tasks with it.
#[test]
fn the_walkthrough_object_suits_every_task() {
    let path = dir().join("../docs/examples/tea_cart.toml");
    let cart = parse_object(&read(&path), "docs/examples/tea_cart.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(cart.name, "tea_cart");
    let room: Room = load("room.toml", parse_room);
    let robot: Create2 = load("robot.toml", parse_robot);
    let tasks: Vec<Task> = load("tasks.toml", parse_tasks);
    for task in &tasks {
        assert!(
            task.overrides.iter().all(|o| o.object != cart.name),
            "task {} overrides the example",
            task.id
        );
        validate_task(&room, &robot, &cart, task).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            some_leg_reachable(&room, &robot, &cart, task.object_start),
            "task {}: no leg of the tea cart can be grasped at its start",
            task.id
        );
    }
}
