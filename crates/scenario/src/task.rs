//! The tasks file (`scenarios/tasks.toml`): start and goal poses, with per-object overrides.
//!
//! Poses are `[x, y, θ]` in the world frame: metres, and radians as plain
//! numbers (π/2 is written `1.5707963267948966`). For the object, (x, y) is the
//! object frame's origin (the footprint centre) and θ the world angle of the
//! object's x axis; for the robot, the axle centre and the heading.
//!
//! ```toml
//! [[tasks]]
//! id = 1
//! name = "deliver to the bedside"
//! object_start = [3.8, 0.8, 0.0]
//! object_goal = [1.2, 1.1, 1.5707963267948966]
//! robot_start = [4.5, 2.0, 3.141592653589793]
//!
//! [[tasks.overrides]]          # only where one object would collide or be out of reach
//! object = "rack"
//! object_goal = [1.3, 1.1, 1.5707963267948966]
//! reason = "the rack's 0.9 m length reaches the bed"
//! ```

use serde::Deserialize;

use crate::error::{ScenarioError, decode};

/// One manipulation task: move the object from its start to its goal, the robot starting elsewhere.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Task {
    /// Task number, unique in the file (the paper's tasks 1–4).
    pub id: u32,
    /// Short description.
    pub name: String,
    /// Object pose at the start `[x, y, θ]` [m, m, rad].
    #[serde(deserialize_with = "caster_model::exact::array")]
    pub object_start: [f64; 3],
    /// Object pose to reach `[x, y, θ]` [m, m, rad].
    #[serde(deserialize_with = "caster_model::exact::array")]
    pub object_goal: [f64; 3],
    /// Robot pose at the start `[x, y, θ]` [m, m, rad].
    #[serde(deserialize_with = "caster_model::exact::array")]
    pub robot_start: [f64; 3],
    /// Per-object replacements of the poses above.
    #[serde(default)]
    pub overrides: Vec<Override>,
    /// The file the task came from (set by [`parse_tasks`], for messages).
    #[serde(skip)]
    pub origin: String,
    /// The task's position in the file's `tasks` array (set by [`parse_tasks`]).
    #[serde(skip)]
    pub index: usize,
}

/// Poses that replace a task's own for one object, because with that object's
/// size the task's poses would collide, or the robot could not reach any of
/// its graspable legs there.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Override {
    /// The object's `name`.
    pub object: String,
    /// Replacement object start pose.
    #[serde(default, deserialize_with = "caster_model::exact::option_array")]
    pub object_start: Option<[f64; 3]>,
    /// Replacement object goal pose.
    #[serde(default, deserialize_with = "caster_model::exact::option_array")]
    pub object_goal: Option<[f64; 3]>,
    /// Replacement robot start pose.
    #[serde(default, deserialize_with = "caster_model::exact::option_array")]
    pub robot_start: Option<[f64; 3]>,
    /// Why the task's own pose does not work for this object.
    pub reason: String,
}

impl Override {
    /// Largest distance an override may move a pose's position [m], so that
    /// every object still performs essentially the same task.
    pub const MAX_SHIFT: f64 = 0.3;
}

/// The three poses of a task as they apply to one object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskPoses {
    /// Object start `[x, y, θ]`.
    pub object_start: [f64; 3],
    /// Object goal `[x, y, θ]`.
    pub object_goal: [f64; 3],
    /// Robot start `[x, y, θ]`.
    pub robot_start: [f64; 3],
}

impl Task {
    /// The override for `object`, with its index in `overrides`, if any.
    pub fn override_for(&self, object: &str) -> Option<(usize, &Override)> {
        self.overrides.iter().enumerate().find(|(_, o)| o.object == object)
    }

    /// The task's poses for `object`, overrides applied.
    pub fn poses_for(&self, object: &str) -> TaskPoses {
        let o = self.override_for(object).map(|(_, o)| o);
        TaskPoses {
            object_start: o.and_then(|o| o.object_start).unwrap_or(self.object_start),
            object_goal: o.and_then(|o| o.object_goal).unwrap_or(self.object_goal),
            robot_start: o.and_then(|o| o.robot_start).unwrap_or(self.robot_start),
        }
    }

    /// Path of the field that gives pose `key` (`object_start`, `object_goal`
    /// or `robot_start`) for `object`: the override's if it has one.
    pub(crate) fn pose_field(&self, object: &str, key: &str) -> String {
        let overridden = self.override_for(object).filter(|(_, o)| match key {
            "object_start" => o.object_start.is_some(),
            "object_goal" => o.object_goal.is_some(),
            _ => o.robot_start.is_some(),
        });
        match overridden {
            Some((j, _)) => format!("tasks[{}].overrides[{j}].{key}", self.index),
            None => format!("tasks[{}].{key}", self.index),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TasksFile {
    tasks: Vec<Task>,
}

/// Parses the tasks and checks them on their own: at least one task, unique
/// ids, finite poses with angles within ±2π (larger ones are likely degrees),
/// and overrides that name an object once per task, give a reason, replace at
/// least one pose and move it by at most [`Override::MAX_SHIFT`].
pub fn parse_tasks(text: &str, origin: &str) -> Result<Vec<Task>, ScenarioError> {
    let mut tasks = decode::<TasksFile>(text, origin)?.tasks;
    if tasks.is_empty() {
        return Err(ScenarioError::invalid(origin, "tasks", "the file defines no task"));
    }
    for (i, task) in tasks.iter_mut().enumerate() {
        task.origin = origin.to_string();
        task.index = i;
    }
    for task in &tasks {
        check_task(task, &tasks[..task.index])?;
    }
    Ok(tasks)
}

fn check_task(task: &Task, earlier: &[Task]) -> Result<(), ScenarioError> {
    let i = task.index;
    let invalid = |field: String, reason: String| ScenarioError::invalid(&task.origin, field, reason);
    if let Some(other) = earlier.iter().find(|t| t.id == task.id) {
        return Err(invalid(
            format!("tasks[{i}].id"),
            format!("id {} is already used by tasks[{}]", task.id, other.index),
        ));
    }
    if let Some(problem) = caster_model::name_problem(&task.name) {
        return Err(invalid(format!("tasks[{i}].name"), problem.into()));
    }
    for (key, pose) in [
        ("object_start", task.object_start),
        ("object_goal", task.object_goal),
        ("robot_start", task.robot_start),
    ] {
        check_pose(pose).map_err(|r| invalid(format!("tasks[{i}].{key}"), format!("task {}: {r}", task.id)))?;
    }
    for (j, o) in task.overrides.iter().enumerate() {
        let at = |key: &str| format!("tasks[{i}].overrides[{j}].{key}");
        if let Some(problem) = caster_model::name_problem(&o.object) {
            return Err(invalid(at("object"), problem.into()));
        }
        if let Some(k) = task.overrides[..j].iter().position(|p| p.object == o.object) {
            return Err(invalid(
                at("object"),
                format!(
                    "task {}: `{}` already has an override, overrides[{k}]",
                    task.id, o.object
                ),
            ));
        }
        if o.reason.trim().is_empty() {
            return Err(invalid(
                at("reason"),
                format!("task {}: the override for `{}` must say why", task.id, o.object),
            ));
        }
        let replaced = [
            ("object_start", o.object_start, task.object_start),
            ("object_goal", o.object_goal, task.object_goal),
            ("robot_start", o.robot_start, task.robot_start),
        ];
        if replaced.iter().all(|(_, new, _)| new.is_none()) {
            return Err(invalid(
                format!("tasks[{i}].overrides[{j}]"),
                format!("task {}: the override for `{}` replaces no pose", task.id, o.object),
            ));
        }
        for (key, new, old) in replaced {
            let Some(new) = new else { continue };
            check_pose(new).map_err(|r| invalid(at(key), format!("task {}, object `{}`: {r}", task.id, o.object)))?;
            let shift = (new[0] - old[0]).hypot(new[1] - old[1]);
            if shift > Override::MAX_SHIFT + 1e-9 {
                return Err(invalid(
                    at(key),
                    format!(
                        "task {}, object `{}`: moves the pose {shift:.3} m, more than the {} m an override may",
                        task.id,
                        o.object,
                        Override::MAX_SHIFT
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn check_pose(pose: [f64; 3]) -> Result<(), String> {
    if !pose.iter().all(|v| v.is_finite()) {
        return Err(format!("{pose:?} is not finite"));
    }
    if pose[2].abs() > std::f64::consts::TAU {
        return Err(format!(
            "angle {} is beyond ±2π; angles are in radians, not degrees",
            pose[2]
        ));
    }
    Ok(())
}

/// Checks that every override names one of `objects` (the objects' `name`s),
/// so that a misspelt override does not silently stay unused.
pub fn validate_overrides(tasks: &[Task], objects: &[&str]) -> Result<(), ScenarioError> {
    for task in tasks {
        for (j, o) in task.overrides.iter().enumerate() {
            if !objects.contains(&o.object.as_str()) {
                return Err(ScenarioError::invalid(
                    &task.origin,
                    format!("tasks[{}].overrides[{j}].object", task.index),
                    format!(
                        "task {}: no object is named `{}`; the objects are {}",
                        task.id,
                        o.object,
                        objects.join(", ")
                    ),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const TASK: &str = "[[tasks]]\nid = 1\nname = \"t\"\nobject_start = [3.8, 0.8, 0.0]\n\
                        object_goal = [1.2, 1.1, 1.5707963267948966]\nrobot_start = [4.5, 2.0, 3.141592653589793]\n";

    fn invalid_field(r: Result<Vec<Task>, ScenarioError>) -> String {
        match r {
            Err(ScenarioError::Invalid { field, .. }) => field,
            other => panic!("expected an Invalid error, got {other:?}"),
        }
    }

    #[test]
    fn overrides_apply_per_object() {
        let text = format!(
            "{TASK}[[tasks.overrides]]\nobject = \"rack\"\nobject_goal = [1.3, 1.1, 1.5707963267948966]\nreason = \"bed\"\n"
        );
        let tasks = parse_tasks(&text, "tasks.toml").expect("valid");
        assert_eq!(tasks[0].origin, "tasks.toml");
        assert_eq!(
            tasks[0].poses_for("rack").object_goal,
            [1.3, 1.1, std::f64::consts::FRAC_PI_2]
        );
        assert_eq!(tasks[0].poses_for("rack").object_start, [3.8, 0.8, 0.0]);
        assert_eq!(
            tasks[0].poses_for("walker").object_goal,
            [1.2, 1.1, std::f64::consts::FRAC_PI_2]
        );
        assert_eq!(
            tasks[0].pose_field("rack", "object_goal"),
            "tasks[0].overrides[0].object_goal"
        );
        assert_eq!(tasks[0].pose_field("rack", "object_start"), "tasks[0].object_start");
        assert!(validate_overrides(&tasks, &["walker", "rack"]).is_ok());
        let e = validate_overrides(&tasks, &["walker"]);
        assert!(matches!(e, Err(ScenarioError::Invalid { field, .. }) if field == "tasks[0].overrides[0].object"));
    }

    #[test]
    fn no_tasks_rejected() {
        assert_eq!(invalid_field(parse_tasks("tasks = []\n", "tasks.toml")), "tasks");
    }

    #[test]
    fn duplicate_ids_rejected() {
        assert_eq!(
            invalid_field(parse_tasks(&format!("{TASK}{TASK}"), "tasks.toml")),
            "tasks[1].id"
        );
    }

    #[test]
    fn degrees_rejected() {
        let text = TASK.replace("1.5707963267948966", "90.0");
        assert_eq!(invalid_field(parse_tasks(&text, "tasks.toml")), "tasks[0].object_goal");
    }

    #[test]
    fn override_too_far_rejected() {
        let text =
            format!("{TASK}[[tasks.overrides]]\nobject = \"rack\"\nobject_start = [3.4, 0.8, 0.0]\nreason = \"x\"\n");
        assert_eq!(
            invalid_field(parse_tasks(&text, "tasks.toml")),
            "tasks[0].overrides[0].object_start"
        );
    }

    #[test]
    fn override_needs_reason_and_a_pose() {
        let text =
            format!("{TASK}[[tasks.overrides]]\nobject = \"rack\"\nobject_start = [3.7, 0.8, 0.0]\nreason = \"\"\n");
        assert_eq!(
            invalid_field(parse_tasks(&text, "tasks.toml")),
            "tasks[0].overrides[0].reason"
        );
        let text = format!("{TASK}[[tasks.overrides]]\nobject = \"rack\"\nreason = \"x\"\n");
        assert_eq!(invalid_field(parse_tasks(&text, "tasks.toml")), "tasks[0].overrides[0]");
    }

    #[test]
    fn duplicate_override_rejected() {
        let o = "[[tasks.overrides]]\nobject = \"rack\"\nobject_start = [3.7, 0.8, 0.0]\nreason = \"x\"\n";
        assert_eq!(
            invalid_field(parse_tasks(&format!("{TASK}{o}{o}"), "tasks.toml")),
            "tasks[0].overrides[1].object"
        );
    }
}
