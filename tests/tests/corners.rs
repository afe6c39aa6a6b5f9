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

/// Algorithm 1's plan for the blue chair at `pose` in `task`, with the
/// attempts after the nominal headings' at `fallback` of the force limits.
fn chair_choice(task: u32, pose: [f64; 3], fallback: f64) -> (caster_trials::Cell, caster_controller::Choice) {
    let cell = common::cell("blue_chair", task, None);
    let config = caster_controller::ControllerConfig {
        fallback_force_fraction: fallback,
        ..cell.config.clone()
    };
    let mut planner = common::controller_with(&cell, &config).planner.planner;
    let x = nalgebra::SVector::<f64, 6>::new(pose[0], pose[1], pose[2], 0.0, 0.0, 0.0);
    let choice = planner
        .opt(&x, cell.poses.object_goal, cell.poses.robot_start, None, None)
        .expect("a leg with a plan");
    (cell, choice)
}

/// In the corner, where the nominal headings have no plan, the fallback
/// attempts plan with the larger force box, and their plans change with it;
/// on open floor (task 1's start), where the nominal plan is found, the
/// fallback changes nothing.
#[test]
fn the_fallback_force_fraction_is_used_only_where_the_nominal_headings_have_no_plan() {
    let everyday = common::config("blue_chair").force_fraction;
    let open = common::cell("blue_chair", 1, None).poses.object_start;
    let (_, low) = chair_choice(1, open, everyday);
    let (_, high) = chair_choice(1, open, 0.9);
    assert_eq!(
        low.plan.inputs, high.plan.inputs,
        "open floor plans by the nominal headings"
    );
    let corner = common::cell("blue_chair", 3, None).poses.object_start;
    for turn in [0.0, 0.05, 0.1] {
        let pose = [corner[0], corner[1], corner[2] + turn];
        let (_, low) = chair_choice(3, pose, everyday);
        let (_, high) = chair_choice(3, pose, 0.9);
        assert_ne!(low.plan.inputs, high.plan.inputs, "turned {turn} rad in the corner");
        assert!(
            high.plan.objective <= low.plan.objective * 1.02,
            "{turn}: {} {}",
            high.plan.objective,
            low.plan.objective
        );
    }
}
