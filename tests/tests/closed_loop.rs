//! Closed-loop trials on the `model` plant: the walker's task 1 with MPC succeeds in at least 9 of
//! 10 seeded trials, with each trial's truth drawn from a posterior learned from the committed data
//! and the plan made with its mean (the protocol); LQR on the same seeds does no better
//! there and succeeds in fewer on task 3, and its safety stop keeps it out of the room on both; a
//! trial whose object is in its region when the time runs out succeeds; a trial does not depend
//! on the thread count; a trial records the posterior draw it ran on (none on
//! the contact plant); and a controller period the simulator does not run at is refused.

mod common;

use std::fs;
use std::path::{Path, PathBuf};

use caster_learner::{SamplerConfig, Smoother, force_error_posterior, parse_trajectory, sample};
use caster_model::{ModelKind, ParamSet, PointMassWheelParams};
use caster_scenario::parse_object;
use caster_trials::{Cell, Draw, Method, Outcome, PlantKind, TrialSpec, run_trial};

/// The walker in task 1, planning with its prior means.
fn walker_task_1() -> Cell {
    walker_task_with(1, None)
}

/// The walker's Φ1 posterior from its committed training data, under the
/// learner's default likelihood: 2 chains × (300 + 300), seeded.
fn learned_draws() -> Vec<Draw> {
    let walker =
        parse_object(&common::read("objects/walker.toml"), "objects/walker.toml").unwrap_or_else(|e| panic!("{e}"));
    let train = Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/walker/train");
    let mut files: Vec<PathBuf> = fs::read_dir(&train)
        .unwrap_or_else(|e| panic!("{}: {e}", train.display()))
        .map(|e| e.expect("a directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .collect();
    files.sort();
    let data: Vec<_> = files
        .iter()
        .map(|f| {
            let text = fs::read_to_string(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            parse_trajectory(&text, &f.display().to_string(), walker.legs.len()).unwrap_or_else(|e| panic!("{e}"))
        })
        .collect();
    let density = force_error_posterior(ModelKind::PointMassWheel, &walker, &data, Smoother::DEFAULT)
        .unwrap_or_else(|e| panic!("{e}"));
    let cfg = SamplerConfig {
        chains: 2,
        tune: 300,
        draws: 300,
        seed: 5,
        ..SamplerConfig::default()
    };
    let samples = sample(density.as_ref(), &cfg).unwrap_or_else(|e| panic!("{e}"));
    let names = <PointMassWheelParams as ParamSet<f64, 7>>::NAMES;
    let cols: Vec<usize> = names
        .iter()
        .map(|n| samples.names.iter().position(|s| s == n).expect("a Φ1 column"))
        .collect();
    samples
        .chains
        .iter()
        .flat_map(|c| c.draws.iter())
        .map(|d| Draw {
            params: PointMassWheelParams::from_array(std::array::from_fn(|j| d[cols[j]])),
            sigma: None,
        })
        .collect()
}

fn walker_task_with(id: u32, draws: Option<Vec<Draw>>) -> Cell {
    common::cell("walker", id, draws)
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

/// The protocol: each trial's truth a posterior draw, planning with
/// the posterior mean. On task 1, the open room, LQR tracking the first plan
/// now does about as well as MPC (49 of 50 against 50 of 50 in the 50-trial
/// run of docs/controller.md), so the test asks "no better" there and
/// "fewer" on task 3, the corner, where the plan must change as it goes
/// (27 of 50 against 47 of 50).
#[test]
fn walker_mpc_succeeds_in_nine_of_ten_on_task_1_and_lqr_in_fewer_on_task_3() {
    let draws = learned_draws();
    let seeds: Vec<u64> = (1..=10).collect();
    let task_1 = walker_task_with(1, Some(draws.clone()));
    let mpc = run(&task_1, Method::Mpc, &seeds, 2);
    let lqr = run(&task_1, Method::Lqr, &seeds, 2);
    assert!(wins(&mpc) >= 9, "MPC {} of 10: {}", wins(&mpc), report(&mpc));
    assert!(
        mpc.iter().all(|o| o.collision.is_none()),
        "MPC collided: {}",
        report(&mpc)
    );
    assert!(
        wins(&lqr) <= wins(&mpc),
        "LQR {} beats MPC {} on task 1: {}",
        wins(&lqr),
        wins(&mpc),
        report(&lqr)
    );
    let task_3 = walker_task_with(3, Some(draws));
    let mpc_3 = run(&task_3, Method::Mpc, &seeds, 2);
    let lqr_3 = run(&task_3, Method::Lqr, &seeds, 2);
    assert!(
        wins(&lqr_3) < wins(&mpc_3),
        "task 3: LQR {} is not below MPC {}: {} against {}",
        wins(&lqr_3),
        wins(&mpc_3),
        report(&lqr_3),
        report(&mpc_3)
    );
    // The baseline's safety stop keeps it out of the room: before it, LQR
    // met the bed in 32 of task 3's 50 trials (results/full51).
    assert!(
        lqr_3.iter().chain(&lqr).all(|o| o.collision.is_none()),
        "LQR collided: {} and {}",
        report(&lqr),
        report(&lqr_3)
    );
    // A success is in the region the trial was judged by.
    for o in mpc.iter().chain(&lqr).chain(&mpc_3).chain(&lqr_3).filter(|o| o.success) {
        assert!(o.pos_err < 0.1 && o.ori_err < 0.2 && o.time_s <= 180.0);
    }
}

fn wins(v: &[Outcome]) -> usize {
    v.iter().filter(|o| o.success).count()
}

fn report(v: &[Outcome]) -> String {
    v.iter()
        .map(|o| {
            format!(
                "{:.3} m / {:.3} rad / {:.0} s {:?}",
                o.pos_err, o.ori_err, o.time_s, o.collision
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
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

/// A one-second trial: the draw is fixed before the first step.
fn short_spec(plant: PlantKind, seed: u64) -> TrialSpec {
    TrialSpec {
        plant,
        time_limit: 1.0,
        ..spec(Method::Mpc, seed)
    }
}

#[test]
fn a_model_plant_trial_records_the_draw_its_seed_picked_and_a_contact_plant_trial_none() {
    let base = common::cell("walker", 1, None).params.to_array();
    // Draws told apart by their mass alone.
    let masses = [2.0, 2.5, 3.0, 3.5, 4.0];
    let draws: Vec<Draw> = masses
        .iter()
        .map(|&m| {
            let mut p = base;
            p[0] = m;
            Draw {
                params: PointMassWheelParams::from_array(p),
                sigma: None,
            }
        })
        .collect();
    let cell = common::cell("walker", 1, Some(draws.clone()));
    let mut seen = Vec::new();
    for seed in 0..8 {
        let o = run_trial(&cell, &short_spec(PlantKind::Model, seed), None).unwrap_or_else(|e| panic!("{e}"));
        let truth = o.truth.unwrap_or_else(|| panic!("seed {seed}: no truth recorded"));
        assert!(
            draws.iter().any(|d| d.params == truth),
            "seed {seed}: {truth:?} is none of the draws"
        );
        // The same seed runs on the same draw.
        let again = run_trial(&cell, &short_spec(PlantKind::Model, seed), None).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(again.truth, Some(truth), "seed {seed}");
        seen.push(truth.m);
    }
    seen.sort_by(f64::total_cmp);
    seen.dedup();
    assert!(seen.len() > 1, "eight seeds all picked m = {seen:?}");
    let hifi = run_trial(&cell, &short_spec(PlantKind::Hifi, 0), None).unwrap_or_else(|e| panic!("{e}"));
    assert!(hifi.truth.is_none(), "{:?}", hifi.truth);
}

#[test]
fn a_controller_period_other_than_the_simulators_is_refused_by_name() {
    let ok = walker_task_1();
    let config = caster_controller::ControllerConfig {
        dt: 0.5,
        ..ok.config.clone()
    };
    let tasks = caster_scenario::parse_tasks(&common::read("tasks.toml"), "tasks.toml").expect("shipped");
    let err = Cell::new(&ok.spec, &ok.robot, &ok.room, &tasks[0], config, None)
        .err()
        .expect("refused");
    let text = err.to_string();
    assert!(
        text.contains("controller.dt") && text.contains("0.5 s") && text.contains("0.1 s"),
        "{text}"
    );
}

/// Success is the object in its region when the time is up, as the paper
/// has it. A goal 9 cm from the walker's start is inside the 10 cm region
/// and outside the controller's 8 cm tolerance, so the controller does not
/// stop at once; in under a second the robot, metres away, cannot reach the
/// walker, which stays where it is. The simulator's clock is a sum of
/// substeps, a rounding error off the limit: compared exactly, such a run
/// failed, or ran a period past the limit.
#[test]
fn an_object_in_its_region_when_the_time_runs_out_is_a_success() {
    let ok = walker_task_1();
    let tasks = caster_scenario::parse_tasks(&common::read("tasks.toml"), "tasks.toml").expect("shipped");
    let mut task = tasks[0].clone();
    let start = ok.poses.object_start;
    task.object_start = start;
    task.object_goal = [start[0] + 0.09, start[1], start[2]];
    task.overrides.clear();
    let cell =
        Cell::new(&ok.spec, &ok.robot, &ok.room, &task, ok.config.clone(), None).unwrap_or_else(|e| panic!("{e}"));
    for limit in [0.3, 0.7, 0.9] {
        let s = TrialSpec {
            time_limit: limit,
            ..spec(Method::Mpc, 1)
        };
        let o = run_trial(&cell, &s, None).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            (o.pos_err - 0.09).abs() < 1e-3,
            "the walker moved: {}",
            report(std::slice::from_ref(&o))
        );
        assert!((o.time_s - limit).abs() < 1e-6, "{limit} s: ran {} s", o.time_s);
        assert!(o.success, "{limit} s: {}", report(std::slice::from_ref(&o)));
    }
}

#[test]
fn a_goal_tolerance_outside_the_success_region_is_refused_by_name() {
    let ok = walker_task_1();
    let tasks = caster_scenario::parse_tasks(&common::read("tasks.toml"), "tasks.toml").expect("shipped");
    for tolerance in [[5.0, 3.0], [0.1, 0.16], [0.08, 0.2]] {
        let config = caster_controller::ControllerConfig {
            goal_tolerance: tolerance,
            ..ok.config.clone()
        };
        let err = Cell::new(&ok.spec, &ok.robot, &ok.room, &tasks[0], config, None)
            .err()
            .expect("refused");
        let text = err.to_string();
        assert!(
            text.contains("controller.goal_tolerance") && text.contains("0.1 m"),
            "{text}"
        );
    }
    let config = caster_controller::ControllerConfig {
        goal_tolerance: [0.099, 0.199],
        ..ok.config.clone()
    };
    assert!(Cell::new(&ok.spec, &ok.robot, &ok.room, &tasks[0], config, None).is_ok());
}

#[test]
fn a_trial_with_a_nan_time_limit_a_long_latency_or_an_empty_region_is_refused_by_name() {
    let cell = walker_task_1();
    let ok = short_spec(PlantKind::Hifi, 0);
    let cases = [
        (
            TrialSpec {
                time_limit: f64::NAN,
                ..ok
            },
            "time_limit",
        ),
        (TrialSpec { time_limit: -1.0, ..ok }, "time_limit"),
        (
            TrialSpec {
                latency: caster_trials::MAX_LATENCY + 0.5,
                ..ok
            },
            "latency",
        ),
        (TrialSpec { latency: -0.1, ..ok }, "latency"),
        (
            TrialSpec {
                region: [0.1, 0.0],
                ..ok
            },
            "region",
        ),
        (
            TrialSpec {
                region: [f64::INFINITY, 0.2],
                ..ok
            },
            "region",
        ),
    ];
    let more = [
        (
            TrialSpec {
                region: [0.1, std::f64::consts::PI],
                ..ok
            },
            "region",
        ),
        (
            TrialSpec {
                region: [100.0, 0.2],
                ..ok
            },
            "region",
        ),
        (
            TrialSpec {
                time_limit: caster_trials::MAX_TIME_LIMIT * 2.0,
                ..ok
            },
            "time_limit",
        ),
    ];
    for (bad, field) in cases.into_iter().chain(more) {
        let err = run_trial(&cell, &bad, None)
            .err()
            .unwrap_or_else(|| panic!("{bad:?} ran"));
        assert!(err.to_string().starts_with(field), "{bad:?}: {err}");
    }
    // The bound itself is a latency the trial takes.
    let at_bound = TrialSpec {
        latency: caster_trials::MAX_LATENCY,
        ..ok
    };
    run_trial(&cell, &at_bound, None).unwrap_or_else(|e| panic!("{e}"));
    // The draws are a public field: emptied after `Cell::new`, a model
    // plant has nothing to draw its truth from.
    let mut emptied = walker_task_1();
    emptied.draws.clear();
    let model = TrialSpec {
        plant: PlantKind::Model,
        ..ok
    };
    let err = run_trial(&emptied, &model, None).expect_err("refused");
    assert!(err.to_string().contains("no posterior draws"), "{err}");
}

#[test]
fn draws_outside_the_priors_support_or_with_bad_noise_are_refused_by_index() {
    let ok = walker_task_1();
    let tasks = caster_scenario::parse_tasks(&common::read("tasks.toml"), "tasks.toml").expect("shipped");
    let good = Draw {
        params: ok.params,
        sigma: None,
    };
    let with = |bad: Draw| {
        Cell::new(
            &ok.spec,
            &ok.robot,
            &ok.room,
            &tasks[0],
            ok.config.clone(),
            Some(vec![good, bad]),
        )
        .err()
        .map(|e| e.to_string())
    };
    for (params, said) in [
        (
            PointMassWheelParams {
                m: f64::NAN,
                ..ok.params
            },
            "m = NaN",
        ),
        (PointMassWheelParams { m: 0.0, ..ok.params }, "m = 0"),
        (
            PointMassWheelParams {
                mu_x: 1e308,
                ..ok.params
            },
            "mu_x",
        ),
    ] {
        let err = with(Draw { params, sigma: None }).expect("refused");
        assert!(
            err.contains("draw 1") && err.contains(said) && err.contains("support"),
            "{err}"
        );
    }
    for sigma in [[-0.01, 0.01], [1e6, 0.01], [0.01, 1.5]] {
        let err = with(Draw {
            params: ok.params,
            sigma: Some(sigma),
        })
        .expect("refused");
        assert!(err.contains("draw 1") && err.contains("noise"), "{sigma:?}: {err}");
    }
    let at_most = with(Draw {
        params: ok.params,
        sigma: Some(caster_trials::MAX_POSE_NOISE),
    });
    assert_eq!(at_most, None, "the bound itself is taken");
    assert_eq!(with(good), None);
}
