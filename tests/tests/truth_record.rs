//! A `model`-plant trial records the posterior draw it ran on, the one its seed picks, so that a
//! failure analysis can condition on the truth; a contact-plant trial records none.

mod common;

use caster_model::{ParamSet, PointMassWheelParams};
use caster_trials::{Draw, Method, PlantKind, TrialSpec, run_trial};

fn spec(plant: PlantKind, seed: u64) -> TrialSpec {
    TrialSpec {
        method: Method::Mpc,
        plant,
        seed,
        // The draw is fixed before the first step; a second of simulated time is enough.
        time_limit: 1.0,
        latency: 0.0,
        region: [0.1, 0.2],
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
        let o = run_trial(&cell, &spec(PlantKind::Model, seed), None).unwrap_or_else(|e| panic!("{e}"));
        let truth = o.truth.unwrap_or_else(|| panic!("seed {seed}: no truth recorded"));
        assert!(
            draws.iter().any(|d| d.params == truth),
            "seed {seed}: {truth:?} is none of the draws"
        );
        // The same seed runs on the same draw.
        let again = run_trial(&cell, &spec(PlantKind::Model, seed), None).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(again.truth, Some(truth), "seed {seed}");
        seen.push(truth.m);
    }
    seen.sort_by(f64::total_cmp);
    seen.dedup();
    assert!(seen.len() > 1, "eight seeds all picked m = {seen:?}");
    let hifi = run_trial(&cell, &spec(PlantKind::Hifi, 0), None).unwrap_or_else(|e| panic!("{e}"));
    assert!(hifi.truth.is_none(), "{:?}", hifi.truth);
}
