//! Criterion bench `model_step`: one discrete step, with ∂f/∂x and ∂f/∂u (the MPC's need), and with all
//! Jacobians including ∂f/∂Φ (the learner's), per model.

use caster_model::{
    Dynamics, FrictionOnly, FrictionOnlyParams, PointMassWheel, PointMassWheelParams, StepConfig, TwoWheel,
    TwoWheelParams, Vec2, jacobians, param_jacobian,
};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::SVector;
use std::hint::black_box;

fn bench_model<M: Dynamics<NX, NP>, const NX: usize, const NP: usize>(
    c: &mut Criterion,
    name: &str,
    x: SVector<f64, NX>,
    p: M::Params<f64>,
) {
    let cfg = StepConfig::PAPER;
    let u = Vec2::new(4.0, -2.0);
    let leg = Vec2::new(0.25, -0.2);
    c.bench_function(&format!("{name}/step"), |b| {
        b.iter(|| M::step(black_box(&x), black_box(&u), &leg, black_box(&p), &cfg))
    });
    c.bench_function(&format!("{name}/step_with_state_input_jacobians"), |b| {
        b.iter(|| jacobians::<M, NX, NP>(black_box(&x), black_box(&u), &leg, black_box(&p), &cfg))
    });
    c.bench_function(&format!("{name}/step_with_all_jacobians"), |b| {
        b.iter(|| {
            let j = jacobians::<M, NX, NP>(black_box(&x), black_box(&u), &leg, black_box(&p), &cfg);
            let dp = param_jacobian::<M, NX, NP>(black_box(&x), black_box(&u), &leg, black_box(&p), &cfg);
            (j, dp)
        })
    });
}

fn benches(c: &mut Criterion) {
    let x6 = SVector::<f64, 6>::new(1.0, 2.0, 0.3, 0.2, -0.1, 0.4);
    let x3 = SVector::<f64, 3>::new(1.0, 2.0, 0.3);
    bench_model::<PointMassWheel, 6, 7>(
        c,
        "point_mass_wheel",
        x6,
        PointMassWheelParams {
            m: 2.5,
            inertia: 0.2,
            x_c: 0.02,
            y_c: 0.05,
            mu_x: 40.0,
            mu_y: 4.0,
            theta_mu: 0.1,
        },
    );
    bench_model::<TwoWheel, 6, 11>(
        c,
        "two_wheel",
        x6,
        TwoWheelParams {
            m: 2.5,
            inertia: 0.2,
            x_c: 0.02,
            y_c: 0.05,
            mu_x_r: 30.0,
            mu_y_r: 3.0,
            mu_x_l: 25.0,
            mu_y_l: 2.5,
            x_s: 0.0,
            y_s: 0.2,
            b: 0.25,
        },
    );
    bench_model::<FrictionOnly, 3, 6>(
        c,
        "friction_only",
        x3,
        FrictionOnlyParams {
            x_c: 0.02,
            y_c: 0.05,
            mu_x: 40.0,
            mu_y: 4.0,
            mu_theta: 2.0,
            theta_mu: 0.1,
        },
    );
}

criterion_group!(model_step, benches);
criterion_main!(model_step);
