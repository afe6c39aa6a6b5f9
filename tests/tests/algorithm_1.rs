//! Algorithm 1's reuse of work: while the object stands still (the robot driving to its grasp)
//! a rerun solves nothing anew and changes only the motion costs, to the same costs a fresh
//! planner computes; a moved object is planned afresh.

mod common;

use caster_controller::MpcPlanner;
use caster_model::PointMassWheel;
use caster_trials::Cell;
use nalgebra::SVector;

fn planner(cell: &Cell) -> MpcPlanner<PointMassWheel, 7> {
    common::controller(cell).planner.planner
}

fn still(pose: [f64; 3]) -> SVector<f64, 6> {
    SVector::<f64, 6>::new(pose[0], pose[1], pose[2], 0.0, 0.0, 0.0)
}

#[test]
fn a_rerun_on_a_still_object_only_updates_the_motion_costs() {
    // Task 2 starts beside the armchair, where a leg's plans take the longest.
    let cell = common::cell("walker", 2, None);
    let (object, goal) = (cell.poses.object_start, cell.poses.object_goal);
    let mut planner = planner(&cell);
    let first = planner
        .opt(&still(object), goal, cell.poses.robot_start, None, None)
        .expect("a plan");
    let solves = planner.log.solves;
    assert!(solves > 1, "{solves}");
    // The robot has driven 1 m; the estimate of the object moved by noise alone.
    let robot = [
        cell.poses.robot_start[0] + 1.0,
        cell.poses.robot_start[1],
        cell.poses.robot_start[2],
    ];
    let noisy = still([object[0] + 0.003, object[1] - 0.002, object[2] + 0.005]);
    let again = planner.opt(&noisy, goal, robot, None, None).expect("a plan");
    assert_eq!(planner.log.solves, solves, "a still object was planned again");
    let reference = self::planner(&cell)
        .opt(&still(object), goal, robot, None, None)
        .expect("a plan");
    assert_eq!(again.leg, reference.leg);
    for ((a, b), f) in again.costs.iter().zip(&first.costs).zip(&reference.costs) {
        assert_eq!(
            (a.manipulation, a.reposition, a.grasp),
            (b.manipulation, b.reposition, b.grasp)
        );
        assert_eq!((a.manipulation, a.motion), (f.manipulation, f.motion), "leg {}", a.leg);
    }
    let moved = still([object[0] + 0.05, object[1], object[2]]);
    planner.opt(&moved, goal, robot, None, None).expect("a plan");
    assert!(planner.log.solves > solves, "a moved object was not planned again");
}
