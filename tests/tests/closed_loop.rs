//! Closed-loop trials on the `model` plant: the walker's task 1 with MPC succeeds in at least 9 of
//! 10 seeded trials, LQR on the same seeds does no better, and neither depends on the thread count.

use std::fs;
use std::path::{Path, PathBuf};

use caster_controller::ControllerConfig;
use caster_scenario::{parse_object, parse_robot, parse_room, parse_tasks};
use caster_trials::{Cell, Method, Outcome, PlantKind, TrialSpec, run_trial};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

fn read(name: &str) -> String {
    let path = dir().join(name);
    fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// The `[controller]` table of scenarios/controller.toml.
fn config() -> ControllerConfig {
    #[derive(serde::Deserialize)]
    struct File {
        controller: ControllerConfig,
    }
    toml::from_str::<File>(&read("controller.toml"))
        .unwrap_or_else(|e| panic!("scenarios/controller.toml: {e}"))
        .controller
}

/// The walker in task 1, planning with its prior means (the learned
/// posterior is the reproduction's job; `cargo xtask reproduce`).
fn walker_task_1() -> Cell {
    let robot = parse_robot(&read("robot.toml"), "robot.toml").unwrap_or_else(|e| panic!("{e}"));
    let room = parse_room(&read("room.toml"), "room.toml").unwrap_or_else(|e| panic!("{e}"));
    let tasks = parse_tasks(&read("tasks.toml"), "tasks.toml").unwrap_or_else(|e| panic!("{e}"));
    let walker = parse_object(&read("objects/walker.toml"), "objects/walker.toml").unwrap_or_else(|e| panic!("{e}"));
    let task = tasks.iter().find(|t| t.id == 1).expect("task 1");
    Cell::new(&walker, &robot, &room, task, config(), None).unwrap_or_else(|e| panic!("{e}"))
}

fn spec(method: Method, seed: u64) -> TrialSpec {
    TrialSpec {
        method,
        plant: PlantKind::Model,
        seed,
        time_limit: 180.0,
        latency: 0.0,
        region: [0.1, 0.2],
    }
}

/// Runs the seeds on `threads` threads, in seed order.
fn run(cell: &Cell, method: Method, seeds: &[u64], threads: usize) -> Vec<Outcome> {
    let chunks: Vec<&[u64]> = seeds.chunks(seeds.len().div_ceil(threads)).collect();
    std::thread::scope(|s| {
        let handles: Vec<_> = chunks
            .iter()
            .map(|chunk| {
                s.spawn(move || {
                    chunk
                        .iter()
                        .map(|&seed| run_trial(cell, &spec(method, seed), None).unwrap_or_else(|e| panic!("{e}")))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a trial thread panicked"))
            .collect()
    })
}

#[test]
fn walker_task_1_mpc_succeeds_in_nine_of_ten_and_lqr_does_no_better() {
    let cell = walker_task_1();
    let seeds: Vec<u64> = (1..=10).collect();
    let mpc = run(&cell, Method::Mpc, &seeds, 2);
    let lqr = run(&cell, Method::Lqr, &seeds, 2);
    let wins = |v: &[Outcome]| v.iter().filter(|o| o.success).count();
    let report = |v: &[Outcome]| {
        v.iter()
            .map(|o| {
                format!(
                    "{:.3} m / {:.3} rad / {:.0} s {:?}",
                    o.pos_err, o.ori_err, o.time_s, o.collision
                )
            })
            .collect::<Vec<_>>()
            .join("; ")
    };
    assert!(wins(&mpc) >= 9, "MPC {} of 10: {}", wins(&mpc), report(&mpc));
    assert!(
        mpc.iter().all(|o| o.collision.is_none()),
        "MPC collided: {}",
        report(&mpc)
    );
    assert!(
        wins(&lqr) <= wins(&mpc),
        "LQR {} > MPC {}: {}",
        wins(&lqr),
        wins(&mpc),
        report(&lqr)
    );
    // A success is in the region the trial was judged by.
    for o in mpc.iter().chain(&lqr).filter(|o| o.success) {
        assert!(o.pos_err < 0.1 && o.ori_err < 0.2 && o.time_s <= 180.0);
    }
}

#[test]
fn a_trial_is_the_same_on_one_thread_or_two() {
    let cell = walker_task_1();
    let seeds = [3, 4];
    let one = run(&cell, Method::Mpc, &seeds, 1);
    let two = run(&cell, Method::Mpc, &seeds, 2);
    for (a, b) in one.iter().zip(&two) {
        assert_eq!(
            (a.success, a.pos_err, a.ori_err, a.time_s, a.repositions),
            (b.success, b.pos_err, b.ori_err, b.time_s, b.repositions)
        );
    }
}
