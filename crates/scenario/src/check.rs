//! Whether a task can be posed at all: the object and the robot start and end clear of everything.
//!
//! Touching counts as a collision throughout (a separation of at most
//! [`CONTACT_TOL`]), for the walls as for obstacles: a pose that only just
//! touches leaves the planner no room.

use caster_model::{Create2, ObjectSpec};
use parry2d_f64::math::Pose;
use parry2d_f64::query;
use parry2d_f64::shape::{Ball, ConvexPolygon, Shape};

use crate::error::ScenarioError;
use crate::geometry::{convex_shape, parry_pose, transform};
use crate::room::Room;
use crate::task::Task;

/// Separations at or below this count as contact [m].
const CONTACT_TOL: f64 = 1e-9;

/// Checks `task` for `object` (its overrides applied) in `room`: the object's
/// footprint at its start and at its goal lies inside the walls and clear of
/// every obstacle, and the robot body (a disk of `body_radius`) at its start
/// is clear of the walls, the obstacles and the object at its start.
///
/// The inputs are expected to have passed `parse_room`, `parse_robot`,
/// `parse_object` and `parse_tasks`; errors name the tasks file, the field
/// that gave the pose (an override's if it did), the task, the object and
/// what is hit.
pub fn validate_task(room: &Room, robot: &Create2, object: &ObjectSpec, task: &Task) -> Result<(), ScenarioError> {
    let poses = task.poses_for(&object.name);
    let fail = |key: &str, what: String| {
        ScenarioError::invalid(
            &task.origin,
            task.pose_field(&object.name, key),
            format!("task {} ({}) with object `{}`: {what}", task.id, task.name, object.name),
        )
    };
    let footprint = convex_shape(&object.footprint)
        .ok_or_else(|| fail("object_start", "the object's footprint is not a usable polygon".into()))?;
    let obstacles = room
        .obstacles
        .iter()
        .map(|o| convex_shape(&o.polygon).map(|s| (o.name.as_str(), s)))
        .collect::<Option<Vec<(&str, ConvexPolygon)>>>()
        .ok_or_else(|| fail("object_start", "an obstacle is not a usable polygon".into()))?;

    for (key, label) in [("object_start", "start"), ("object_goal", "goal")] {
        let pose = if key == "object_start" {
            poses.object_start
        } else {
            poses.object_goal
        };
        let at = format!("the footprint at {label} {}", show(pose));
        let walls = room.walls;
        for p in transform(&object.footprint, pose) {
            let inside = p[0] > walls.x_min + CONTACT_TOL
                && p[0] < walls.x_max - CONTACT_TOL
                && p[1] > walls.y_min + CONTACT_TOL
                && p[1] < walls.y_max - CONTACT_TOL;
            if !inside {
                return Err(fail(
                    key,
                    format!("{at} reaches ({:.3}, {:.3}), on or beyond the walls", p[0], p[1]),
                ));
            }
        }
        for (name, shape) in &obstacles {
            if touches(&parry_pose(pose), &footprint, shape).map_err(|r| fail(key, r))? {
                return Err(fail(key, format!("{at} intersects obstacle `{name}`")));
            }
        }
    }

    let r = robot.body_radius;
    let [x, y, _] = poses.robot_start;
    let at = format!("the robot body (radius {r} m) at {}", show(poses.robot_start));
    let walls = room.walls;
    let clearance = (x - walls.x_min)
        .min(walls.x_max - x)
        .min(y - walls.y_min)
        .min(walls.y_max - y);
    if clearance <= r + CONTACT_TOL {
        return Err(fail(
            "robot_start",
            format!("{at} reaches the walls (centre {clearance:.3} m from the nearest)"),
        ));
    }
    let body = Ball::new(r);
    let robot_pose = parry_pose(poses.robot_start);
    for (name, shape) in &obstacles {
        if touches(&robot_pose, &body, shape).map_err(|reason| fail("robot_start", reason))? {
            return Err(fail("robot_start", format!("{at} intersects obstacle `{name}`")));
        }
    }
    let object_pose = parry_pose(poses.object_start);
    let hit_object = query::distance(&robot_pose, &body, &object_pose, &footprint)
        .map(|d| d.distance <= CONTACT_TOL)
        .map_err(|e| fail("robot_start", format!("collision query failed: {e}")))?;
    if hit_object {
        return Err(fail(
            "robot_start",
            format!(
                "{at} intersects the object's footprint at its start {}",
                show(poses.object_start)
            ),
        ));
    }
    Ok(())
}

/// Whether `shape` at `pose` touches or overlaps `obstacle` (given in world coordinates).
fn touches(pose: &Pose, shape: &dyn Shape, obstacle: &ConvexPolygon) -> Result<bool, String> {
    query::distance(pose, shape, &Pose::IDENTITY, obstacle)
        .map(|d| d.distance <= CONTACT_TOL)
        .map_err(|e| format!("collision query failed: {e}"))
}

fn show(pose: [f64; 3]) -> String {
    format!("({:.3}, {:.3}, {:.3})", pose[0], pose[1], pose[2])
}
