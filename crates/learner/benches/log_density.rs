//! Criterion bench `log_density`: one posterior log density with its exact gradient over the walker's 50 training
//! trajectories (~5000 transitions), per model family, near the sampler's starting point: `log_density/<model>` is
//! what sampling runs (`GradDual` lanes), `log_density_reference/<model>` the original num-dual `DualSVec64` path.

use caster_learner::{
    DEFAULT_LEVELS, DEFAULT_SUBSTEPS, ForceHold, LogDensity, Posterior, Trajectory, Velocity, parse_trajectory,
    transitions,
};
use caster_model::{Dynamics, FrictionOnly, ObjectSpec, PointMassWheel, Prior, TwoWheel, Vec2};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;

fn walker() -> ObjectSpec {
    caster_scenario::parse_object(include_str!("../../../scenarios/objects/walker.toml"), "walker.toml")
        .expect("the shipped walker file parses")
}

/// Every `datasets/walker/train/*.csv`, in name order (as `cargo xtask learn` reads them).
fn training_data(legs: usize) -> Vec<Trajectory> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets/walker/train");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("the walker's training folder is readable")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|f| {
            let text = std::fs::read_to_string(f).expect("a training file is readable");
            parse_trajectory(&text, &f.display().to_string(), legs).expect("a committed training file parses")
        })
        .collect()
}

fn bench_model<M: Dynamics<NX, NP>, const NX: usize, const NP: usize>(
    c: &mut Criterion,
    name: &str,
    data: &[Trajectory],
    legs: &[Vec2<f64>],
    priors: [Prior; NP],
) {
    let tr = transitions::<NX>(data, legs, DEFAULT_SUBSTEPS).expect("the walker's transitions build");
    let d = Posterior::<M, NX, NP>::new(tr, priors)
        .and_then(|p| p.with_levels(DEFAULT_LEVELS))
        .expect("the walker's posterior builds")
        .with_force(ForceHold::default())
        .with_velocity(Velocity::default());
    // A point off the prior means, as during sampling.
    let mut z = d.initial_point();
    for (k, v) in z.iter_mut().enumerate() {
        *v += 0.1 * ((k as f64) * 1.7).sin();
    }
    let mut grad = vec![0.0; d.dim()];
    c.bench_function(&format!("log_density/{name}"), |b| {
        b.iter(|| d.log_density(black_box(&z), &mut grad))
    });
    c.bench_function(&format!("log_density_reference/{name}"), |b| {
        b.iter(|| d.log_density_reference(black_box(&z), &mut grad))
    });
}

fn benches(c: &mut Criterion) {
    let spec = walker();
    let data = training_data(spec.legs.len());
    let legs: Vec<Vec2<f64>> = spec
        .legs
        .iter()
        .map(|l| Vec2::new(l.position[0], l.position[1]))
        .collect();
    let priors = &spec.priors;
    bench_model::<PointMassWheel, 6, 7>(
        c,
        "point-mass",
        &data,
        &legs,
        priors.point_mass_wheel().expect("walker point-mass priors"),
    );
    bench_model::<TwoWheel, 6, 11>(
        c,
        "two-wheel",
        &data,
        &legs,
        priors.two_wheel().expect("walker two-wheel priors"),
    );
    bench_model::<FrictionOnly, 3, 6>(
        c,
        "friction-only",
        &data,
        &legs,
        priors.friction_only().expect("walker friction-only priors"),
    );
}

criterion_group! {
    name = group;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_main!(group);
