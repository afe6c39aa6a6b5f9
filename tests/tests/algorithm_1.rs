//! Algorithm 1's reuse of work: while the object stands still (the robot driving to its grasp)
//! a rerun solves nothing anew and changes only the motion costs, to the same costs a fresh
//! planner computes; a moved object is planned afresh. And a leg it does not plan, its motion
//! and grasp alone costing more than another leg's total, is one that could not have won.

mod common;

use caster_controller::{MpcPlanner, Schedule};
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

#[test]
fn a_leg_left_unplanned_could_not_have_won() {
    // Task 2's walker four fifths of the way to its goal, leg 0 held, the
    // robot there: the other legs pay a re-grasp and the drive round the
    // walker, more than leg 0's whole plan costs.
    let cell = common::cell("walker", 2, None);
    let (start, goal) = (cell.poses.object_start, cell.poses.object_goal);
    let along = |k: usize, turn: f64| start[k] + 0.8 * turn;
    let object = [
        along(0, goal[0] - start[0]),
        along(1, goal[1] - start[1]),
        along(2, caster_model::wrap_angle(goal[2] - start[2])),
    ];
    let mut pruned = planner(&cell);
    let robot = pruned.object_grasp_pose(object, 0, pruned.object.approach(0));
    let choice = pruned.opt(&still(object), goal, robot, Some(0), None).expect("a plan");
    let skipped: Vec<usize> = choice
        .costs
        .iter()
        .filter(|c| c.status.is_none() && c.motion.is_finite())
        .map(|c| c.leg)
        .collect();
    assert!(!skipped.is_empty(), "no leg was left out: {:?}", choice.costs);
    // Brute force: with no motion or grasp cost nothing can be left out, and
    // the manipulation plans do not depend on those costs. Every leg's total
    // from its plan there and the first run's motion and grasp costs.
    let mut every = planner(&cell);
    every.config.motion_cost_per_metre = 0.0;
    every.config.regrasp_cost = Schedule { near: 0.0, far: 0.0 };
    let all = every.opt(&still(object), goal, robot, Some(0), None).expect("a plan");
    assert!(all.costs.iter().all(|c| c.status.is_some() || c.motion.is_infinite()));
    // What the skipping rests on: no manipulation objective is negative.
    assert!(all.costs.iter().all(|c| c.manipulation >= 0.0), "{:?}", all.costs);
    let totals: Vec<(usize, f64)> = choice
        .costs
        .iter()
        .zip(&all.costs)
        .map(|(c, a)| {
            assert_eq!(c.leg, a.leg);
            (c.leg, c.motion + c.grasp + a.manipulation + a.reposition)
        })
        .collect();
    let best = totals
        .iter()
        .filter(|t| t.1.is_finite())
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("a finite total");
    assert_eq!(choice.leg, best.0, "totals {totals:?}, skipped {skipped:?}");
    for (c, a) in choice.costs.iter().zip(&all.costs) {
        if c.status.is_some() {
            assert_eq!(
                (c.manipulation, c.reposition),
                (a.manipulation, a.reposition),
                "leg {}",
                c.leg
            );
        }
    }
}

#[test]
fn a_problem_that_cannot_be_built_is_counted_with_its_reason_not_taken_for_an_infeasible_one() {
    let cell = common::cell("walker", 1, None);
    let (object, goal) = (cell.poses.object_start, cell.poses.object_goal);
    let mut planner = planner(&cell);
    // A massless walker: linearize refuses it, and Algorithm 1 finds no leg.
    planner.params.m = 0.0;
    let choice = planner.opt(&still(object), goal, cell.poses.robot_start, None, None);
    assert!(choice.is_none(), "{choice:?}");
    assert!(planner.log.errors > 0, "{:?}", planner.log);
    let last = planner.log.last_error.clone().unwrap_or_default();
    assert!(last.contains("`m`"), "{last}");
    // A sound planner counts none.
    let mut sound = self::planner(&cell);
    sound
        .opt(&still(object), goal, cell.poses.robot_start, None, None)
        .expect("a plan");
    assert_eq!(sound.log.errors, 0, "{:?}", sound.log.last_error);
}
