//! Study: evaluates the walker point-mass log density and gradient a fixed number of times (for `perf stat`).

use caster_learner::{DEFAULT_SUBSTEPS, Trajectory, parse_trajectory, posterior};
use caster_model::ModelKind;
use std::path::Path;

fn main() {
    let spec = caster_scenario::parse_object(include_str!("../../../scenarios/objects/walker.toml"), "walker.toml")
        .expect("walker");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets/walker/train");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("readable")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .collect();
    files.sort();
    let data: Vec<Trajectory> = files
        .iter()
        .map(|f| parse_trajectory(&std::fs::read_to_string(f).expect("file"), "x", spec.legs.len()).expect("parses"))
        .collect();
    let n: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(100);
    let d = posterior(ModelKind::PointMassWheel, &spec, &data, DEFAULT_SUBSTEPS).expect("posterior");
    let mut z = d.initial_point();
    for (k, v) in z.iter_mut().enumerate() {
        *v += 0.1 * ((k as f64) * 1.7).sin();
    }
    let mut g = vec![0.0; d.dim()];
    let mut acc = 0.0;
    for _ in 0..n {
        acc += d.log_density(&z, &mut g).expect("finite");
    }
    std::hint::black_box(acc);
}
