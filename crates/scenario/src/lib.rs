//! Parsing and validation of the scenario files: objects, the room, the tasks and the robot.
//!
//! Every function takes the file's text and its `origin` (the file name used
//! in messages) and does no IO itself; callers read the files. Parsing checks
//! each file on its own; [`validate_task`] checks a task against the room, the
//! robot and one object together. The file formats are described in
//! `docs/scenarios.md`.

mod check;
mod error;
mod geometry;
mod object;
mod robot;
mod room;
mod task;

pub use check::validate_task;
pub use error::ScenarioError;
pub use object::parse_object;
pub use robot::parse_robot;
pub use room::{Obstacle, Rect, Room, parse_room};
pub use task::{Override, Task, TaskPoses, parse_tasks, validate_overrides};
