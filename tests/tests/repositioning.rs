//! Repositioning in the closed loop: a walker turned half round by its one graspable leg gets the
//! robot's body stuck against the next leg without repositioning, and finishes with it.

mod common;

use caster_controller::ControllerConfig;
use caster_scenario::{Task, parse_object, parse_robot, parse_room};
use caster_trials::{Cell, Method, Outcome, PlantKind, TrialSpec, run_trial};

/// The walker at (3.0, 1.8) in the open room, to be turned by π where it
/// stands, with only its front-left leg graspable, so that a stuck grasp
/// cannot be escaped by changing leg. The robot keeps its body out of the
/// legs (`avoid_legs`), as a real one must: on the `model` plant nothing
/// else stops it, and without that it drives through the next leg instead
/// of getting stuck (docs/controller.md, tenth pass). Planning and truth are
/// the prior means.
fn cell(reposition: bool) -> Cell {
    let robot = parse_robot(&common::read("robot.toml"), "robot.toml").unwrap_or_else(|e| panic!("{e}"));
    let room = parse_room(&common::read("room.toml"), "room.toml").unwrap_or_else(|e| panic!("{e}"));
    let mut walker =
        parse_object(&common::read("objects/walker.toml"), "objects/walker.toml").unwrap_or_else(|e| panic!("{e}"));
    for leg in walker.legs.iter_mut().skip(1) {
        leg.graspable = false;
    }
    let task = Task {
        id: 1,
        name: "turn the walker half round in the open room".into(),
        object_start: [3.0, 1.8, 0.0],
        object_goal: [3.0, 1.8, std::f64::consts::PI],
        robot_start: [4.0, 0.8, std::f64::consts::FRAC_PI_2],
        overrides: Vec::new(),
        origin: "tests/repositioning.rs".into(),
        index: 0,
    };
    let config = ControllerConfig {
        avoid_legs: true,
        reposition_at_legs: reposition,
        ..common::config("walker")
    };
    Cell::new(&walker, &robot, &room, &task, config, None).unwrap_or_else(|e| panic!("{e}"))
}

fn trial(cell: &Cell, seed: u64) -> Outcome {
    let spec = TrialSpec {
        method: Method::Mpc,
        plant: PlantKind::Model,
        seed,
        time_limit: 180.0,
        latency: 0.0,
        region: [0.1, 0.2],
    };
    run_trial(cell, &spec, None).unwrap_or_else(|e| panic!("{e}"))
}

/// How far the object got in the trial's last `span` seconds: position [m]
/// and heading [rad].
fn moved_in_last(o: &Outcome, span: f64) -> (f64, f64) {
    let end = o.history.last().expect("a trial has steps");
    let start = o
        .history
        .iter()
        .find(|s| s.0 >= end.0 - span)
        .expect("a step in the span");
    let (a, b) = (start.1, end.1);
    ((a[0] - b[0]).hypot(a[1] - b[1]), (a[2] - b[2]).abs())
}

/// Seed 1002 (found by running seeds 1000–1002 of this task both ways with
/// `cargo xtask simulate`): without repositioning the robot stops with its
/// body at the walker's next leg and holds the grasp there to the time
/// limit; with it, it lets go, comes round to the same leg and finishes in
/// 43 s. (Before the robot's route round the object, docs/controller.md,
/// eleventh pass, the stuck seed was 1000.)
#[test]
fn a_walker_turn_that_gets_stuck_without_repositioning_finishes_with_it() {
    let stuck = trial(&cell(false), 1002);
    assert!(
        !stuck.success,
        "succeeded without repositioning in {:.0} s",
        stuck.time_s
    );
    assert_eq!(stuck.repositions, 0);
    assert_eq!(stuck.last_mode, "Manipulation", "it is still holding the leg");
    assert!(stuck.time_s >= 180.0 - 1e-6, "it ended early: {:.1} s", stuck.time_s);
    let (dp, dtheta) = moved_in_last(&stuck, 60.0);
    assert!(
        dp < 0.2 && dtheta < 0.5,
        "the object was not stuck: {dp:.2} m, {dtheta:.2} rad in the last minute"
    );
    assert!(stuck.collision.is_none());

    let freed = trial(&cell(true), 1002);
    assert!(
        freed.success,
        "failed with repositioning: {:.3} m / {:.3} rad after {:.0} s in {}",
        freed.pos_err, freed.ori_err, freed.time_s, freed.last_mode
    );
    assert!(freed.repositions >= 1, "it finished without repositioning");
    assert!(freed.collision.is_none());
    // It came round the object, not through it.
    let overlap = freed.leg_overlap.expect("the model plant measures it");
    assert!(overlap < 0.02, "the body went {overlap:.3} m into a leg");
}
