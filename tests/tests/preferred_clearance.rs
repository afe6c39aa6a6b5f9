//! The preferred clearance: where it can, a manipulation plan keeps more than its hard margin
//! from the furniture it passes, and without the preference it comes nearer.

mod common;

use caster_controller::ControllerConfig;
use caster_trials::Cell;
use nalgebra::SVector;

/// The footprint's vertices, as the solver takes them.
fn vertices(cell: &Cell) -> Vec<[f64; 2]> {
    cell.geometry.footprint.iter().map(|v| [v.x, v.y]).collect()
}

/// The least footprint clearance (the solver's own measure, no heading band) over a plan's steps.
fn least_clearance(cell: &Cell, states: &[Vec<f64>]) -> f64 {
    let vertices = vertices(cell);
    states
        .iter()
        .skip(1)
        .map(|s| cell.scene.footprint_clearance([s[0], s[1], s[2]], &vertices, 0.0))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn a_plan_past_the_beds_foot_keeps_its_preferred_clearance() {
    // Task 2's blue chair halfway down the foot of the bed (x = 2.1), turned
    // nearly square to it, sliding down towards the goal under the bed.
    let cell = common::cell("blue_chair", 2, None);
    let pose = [2.58, 2.45, 2.3];
    let x = SVector::<f64, 6>::new(pose[0], pose[1], pose[2], 0.0, -0.25, 0.0);
    let has = cell.scene.footprint_clearance(pose, &vertices(&cell), 0.0);
    let goal = cell.poses.object_goal;
    let robot = [2.56, 2.33, -1.65];
    let mut least = Vec::new();
    for preferred in [0.0, 0.07] {
        let config = ControllerConfig {
            preferred_clearance: preferred,
            ..cell.config.clone()
        };
        let mut planner = common::controller_with(&cell, &config).planner.planner;
        let choice = planner.opt(&x, goal, robot, Some(0), None).expect("a plan");
        least.push(least_clearance(&cell, &choice.plan.states));
    }
    let (off, on) = (least[0], least[1]);
    // Without the preference the plan takes the shortest way, nearer the bed
    // than the start: 4.7 cm off it against the start's 5.6 cm. (Before the
    // plan check, docs/controller.md's thirty-first pass, it was 2-3 cm
    // off; that plan is passed over for a later attempt's.)
    assert!(off < has - 0.005, "without: {off:.3} m, the start has {has:.3} m");
    // With it the plan comes no nearer than the start, which is inside the preferred 10 cm.
    assert!(on > has - 0.005, "with: {on:.3} m, the start has {has:.3} m");
    assert!(on < 0.03 + 0.07, "{on}");
}
