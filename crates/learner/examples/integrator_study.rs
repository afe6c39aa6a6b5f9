//! Study: how far the model crate's step at S substeps (and Richardson extrapolations of it) is from a 256-substep reference, over the walker's training transitions.

use caster_learner::{Trajectory, parse_trajectory, transitions};
use caster_model::{Dynamics, PointMassWheel, PointMassWheelParams, StepConfig, Vec2};
use nalgebra::SVector;
use std::path::Path;

fn training_data(legs: usize) -> Vec<Trajectory> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets/walker/train");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("readable")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|f| parse_trajectory(&std::fs::read_to_string(f).expect("file"), "x", legs).expect("parses"))
        .collect()
}

/// One way to make a step: (x, u, leg, δt) ↦ x⁺.
type Variant<'a> = Box<dyn Fn(&SVector<f64, 6>, &Vec2<f64>, &Vec2<f64>, f64) -> SVector<f64, 6> + 'a>;

#[allow(clippy::print_stdout)]
fn main() {
    let spec = caster_scenario::parse_object(include_str!("../../../scenarios/objects/walker.toml"), "walker.toml")
        .expect("walker");
    let legs: Vec<Vec2<f64>> = spec
        .legs
        .iter()
        .map(|l| Vec2::new(l.position[0], l.position[1]))
        .collect();
    let data = training_data(legs.len());
    let tr = transitions::<6>(&data, &legs, 1).expect("transitions");
    let sets = [
        (
            "recovery truth",
            PointMassWheelParams {
                m: 2.5,
                inertia: 0.15,
                x_c: 0.02,
                y_c: -0.03,
                mu_x: 40.0,
                mu_y: 5.0,
                theta_mu: 0.05,
            },
        ),
        (
            "walker posterior",
            PointMassWheelParams {
                m: 15.0,
                inertia: 3.0,
                x_c: 0.033,
                y_c: 0.04,
                mu_x: 47.6,
                mu_y: 35.6,
                theta_mu: 0.0,
            },
        ),
        (
            "prior means",
            PointMassWheelParams {
                m: 2.5,
                inertia: 0.15,
                x_c: 0.0,
                y_c: 0.0,
                mu_x: 50.0,
                mu_y: 15.0,
                theta_mu: 0.0,
            },
        ),
    ];
    for (name, p) in sets {
        let step = |x: &SVector<f64, 6>, u: &Vec2<f64>, leg: &Vec2<f64>, dt: f64, s: u32| {
            PointMassWheel::step(x, u, leg, &p, &StepConfig::new(dt, s).expect("cfg"))
        };
        println!("{name}: RMS error against 256 substeps (pos mm, theta mrad, vel mm/s, omega mrad/s)");
        let variants: Vec<(String, Variant)> = vec![
            ("S=1".into(), Box::new(|x, u, l, dt| step(x, u, l, dt, 1))),
            ("S=2".into(), Box::new(|x, u, l, dt| step(x, u, l, dt, 2))),
            ("S=4".into(), Box::new(|x, u, l, dt| step(x, u, l, dt, 4))),
            ("S=8".into(), Box::new(|x, u, l, dt| step(x, u, l, dt, 8))),
            ("S=16".into(), Box::new(|x, u, l, dt| step(x, u, l, dt, 16))),
            (
                "R(1,2)".into(),
                Box::new(|x, u, l, dt| 2.0 * step(x, u, l, dt, 2) - step(x, u, l, dt, 1)),
            ),
            (
                "R(2,4)".into(),
                Box::new(|x, u, l, dt| 2.0 * step(x, u, l, dt, 4) - step(x, u, l, dt, 2)),
            ),
            (
                "R(1,2,4)".into(),
                Box::new(|x, u, l, dt| {
                    (8.0 * step(x, u, l, dt, 4) - 6.0 * step(x, u, l, dt, 2) + step(x, u, l, dt, 1)) / 3.0
                }),
            ),
            (
                "H(1,2,3)".into(),
                Box::new(|x, u, l, dt| {
                    0.5 * step(x, u, l, dt, 1) - 4.0 * step(x, u, l, dt, 2) + 4.5 * step(x, u, l, dt, 3)
                }),
            ),
            (
                "H(2,3)".into(),
                Box::new(|x, u, l, dt| -2.0 * step(x, u, l, dt, 2) + 3.0 * step(x, u, l, dt, 3)),
            ),
            (
                "H(2,3,4)".into(),
                Box::new(|x, u, l, dt| {
                    2.0 * step(x, u, l, dt, 2) - 9.0 * step(x, u, l, dt, 3) + 8.0 * step(x, u, l, dt, 4)
                }),
            ),
            (
                "H(1,2,3,4)".into(),
                Box::new(|x, u, l, dt| {
                    -step(x, u, l, dt, 1) / 6.0 + 4.0 * step(x, u, l, dt, 2) - 13.5 * step(x, u, l, dt, 3)
                        + 32.0 / 3.0 * step(x, u, l, dt, 4)
                }),
            ),
            (
                "R(4,8)".into(),
                Box::new(|x, u, l, dt| 2.0 * step(x, u, l, dt, 8) - step(x, u, l, dt, 4)),
            ),
        ];
        for (vname, f) in &variants {
            let mut ss = [0.0; 6];
            for t in &tr {
                let r = step(&t.x, &t.force, &t.leg, t.cfg.dt(), 256);
                let y = f(&t.x, &t.force, &t.leg, t.cfg.dt());
                for k in 0..6 {
                    ss[k] += (y[k] - r[k]).powi(2);
                }
            }
            let rms: Vec<f64> = ss.iter().map(|s| 1000.0 * (s / tr.len() as f64).sqrt()).collect();
            println!(
                "  {vname:9} pos {:.3} {:.3}  th {:.3}  vel {:.3} {:.3}  om {:.3}",
                rms[0], rms[1], rms[2], rms[3], rms[4], rms[5]
            );
        }
    }
}
