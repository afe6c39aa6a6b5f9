//! Algorithm 1 from starts close to furniture: the blue chair parked behind the bedside table
//! (task 3) and the rack beside the armchair (task 2) get a plan, where a clearance floor above
//! the start's own and nominal headings that turn the chair before it leaves the corner once made
//! every leg infeasible.

mod common;

use caster_controller::{ControlInput, Mode};

fn first_step(object: &str, task: u32) -> (Mode, Vec<caster_controller::LegCosts>) {
    let cell = common::cell(object, task, None);
    let mut controller = common::controller(&cell);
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

/// The rack's task-2 start is 0.30 m from the armchair in the planner's
/// square-cornered sense, less than half its 0.9 m length: a clearance
/// floor at half the length made even the nominal path infeasible, and
/// the robot stayed put for the whole trial.
#[test]
fn the_rack_beside_the_armchair_in_task_2_gets_a_plan() {
    let (mode, costs) = first_step("rack", 2);
    assert_eq!(mode, Mode::RobotMotion, "{costs:?}");
    assert!(costs.iter().any(|c| c.total().is_finite()), "{costs:?}");
}

/// In the corner some legs' grasps put the robot's body in the bedside
/// table: Algorithm 1 costs them infinite without solving their plans (most
/// of its time near furniture went there), and solves every other leg.
#[test]
fn legs_the_robot_cannot_stand_at_are_not_solved() {
    let (_, costs) = first_step("blue_chair", 3);
    assert!(costs.iter().any(|c| c.status.is_none()), "{costs:?}");
    for c in &costs {
        assert_eq!(c.status.is_none(), c.motion.is_infinite(), "{c:?}");
        if c.status.is_none() {
            assert!(c.manipulation.is_infinite(), "{c:?}");
        }
    }
}
