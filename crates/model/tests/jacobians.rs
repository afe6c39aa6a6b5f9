//! Dual-number Jacobians ∂f/∂x, ∂f/∂u, ∂f/∂Φ against central finite differences, and `jacobians` against num-dual's own duals, for all three models.

mod common;

use caster_model::{
    Dynamics, FrictionOnly, ParamSet, PointMassWheel, PointMassWheelParams, StepConfig, TwoWheel, Vec2, jacobians,
    linearize, param_jacobian,
};
use common::*;
use nalgebra::{Const, DMatrix, SMatrix, SVector, U1};
use num_dual::DualSVec64;

/// Largest entrywise error relative to the matrix's own scale (floored at 1
/// so that exactly-zero blocks are compared absolutely).
fn rel_err(exact: &DMatrix<f64>, fd: &DMatrix<f64>) -> f64 {
    let scale = exact.amax().max(1.0);
    (exact - fd).amax() / scale
}

/// Central differences of `f` at `z`, with step `eps · max(|z_i|, 1)`.
fn central_diff(f: impl Fn(&[f64]) -> Vec<f64>, z: &[f64], eps: f64) -> DMatrix<f64> {
    let n_out = f(z).len();
    let mut jac = DMatrix::zeros(n_out, z.len());
    for j in 0..z.len() {
        let h = eps * z[j].abs().max(1.0);
        let (mut zp, mut zm) = (z.to_vec(), z.to_vec());
        zp[j] += h;
        zm[j] -= h;
        let (fp, fm) = (f(&zp), f(&zm));
        for i in 0..n_out {
            jac[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    jac
}

fn check_model<M: Dynamics<NX, NP>, const NX: usize, const NP: usize>(
    draw: impl Fn(&mut rand::rngs::StdRng) -> (SVector<f64, NX>, M::Params<f64>),
    seed: u64,
) {
    let cfg = StepConfig::PAPER;
    let mut r = rng(seed);
    let mut worst = [0.0f64; 3];
    for _ in 0..50 {
        let (x, p) = draw(&mut r);
        let u = force(&mut r);
        let leg = leg(&mut r);
        let j = jacobians::<M, NX, NP>(&x, &u, &leg, &p, &cfg);
        let (f_p, dp) = param_jacobian::<M, NX, NP>(&x, &u, &leg, &p, &cfg);
        let plain = M::step(&x, &u, &leg, &p, &cfg);
        assert_eq!(j.f, plain, "dual real part must equal the f64 step");
        assert_eq!(f_p, plain);

        let fx = |z: &[f64]| {
            M::step(&SVector::from_column_slice(z), &u, &leg, &p, &cfg)
                .as_slice()
                .to_vec()
        };
        let fu = |z: &[f64]| M::step(&x, &Vec2::new(z[0], z[1]), &leg, &p, &cfg).as_slice().to_vec();
        let fp = |z: &[f64]| {
            let params = M::Params::<f64>::from_array(std::array::from_fn(|i| z[i]));
            M::step(&x, &u, &leg, &params, &cfg).as_slice().to_vec()
        };
        let eps = 1e-6;
        let exact_a = DMatrix::from_column_slice(NX, NX, j.a.as_slice());
        let exact_b = DMatrix::from_column_slice(NX, 2, j.b.as_slice());
        let exact_p = DMatrix::from_column_slice(NX, NP, dp.as_slice());
        let errs = [
            rel_err(&exact_a, &central_diff(fx, x.as_slice(), eps)),
            rel_err(&exact_b, &central_diff(fu, u.as_slice(), eps)),
            rel_err(&exact_p, &central_diff(fp, &p.to_array(), eps)),
        ];
        for k in 0..3 {
            worst[k] = worst[k].max(errs[k]);
        }
    }
    for (name, e) in ["df/dx", "df/du", "df/dphi"].iter().zip(worst) {
        assert!(e <= 1e-6, "{:?} {name}: relative error {e:e} > 1e-6", M::KIND);
    }
}

#[test]
fn point_mass_wheel_jacobians_match_finite_differences() {
    check_model::<PointMassWheel, 6, 7>(|r| (state6(r), point_mass(r)), 1);
}

#[test]
fn two_wheel_jacobians_match_finite_differences() {
    check_model::<TwoWheel, 6, 11>(|r| (state6(r), two_wheel(r)), 2);
}

#[test]
fn friction_only_jacobians_match_finite_differences() {
    check_model::<FrictionOnly, 3, 6>(|r| (state3(r), friction_only(r)), 3);
}

/// ∂f/∂x and ∂f/∂u on num-dual's `DualSVec64`, the same two passes
/// `jacobians` makes on `GradDual`: an independent implementation of the
/// dual arithmetic.
fn jacobians_on_num_dual<M: Dynamics<NX, NP>, const NX: usize, const NP: usize>(
    x: &SVector<f64, NX>,
    u: &Vec2<f64>,
    leg: &Vec2<f64>,
    p: &M::Params<f64>,
    cfg: &StepConfig,
) -> (SMatrix<f64, NX, NX>, SMatrix<f64, NX, 2>) {
    let seeded_x: SVector<DualSVec64<NX>, NX> = SVector::from_fn(|i, _| DualSVec64::from_re(x[i]).derivative(i));
    let out_x = M::step(
        &seeded_x,
        &u.map(DualSVec64::from_re),
        leg,
        &M::Params::from_array(p.to_array().map(DualSVec64::from_re)),
        cfg,
    );
    let seeded_u: Vec2<DualSVec64<2>> = Vec2::from_fn(|i, _| DualSVec64::from_re(u[i]).derivative(i));
    let out_u = M::step(
        &x.map(DualSVec64::from_re),
        &seeded_u,
        leg,
        &M::Params::from_array(p.to_array().map(DualSVec64::from_re)),
        cfg,
    );
    (
        SMatrix::from_fn(|r, c| out_x[r].eps.unwrap_generic(Const::<NX>, U1)[c]),
        SMatrix::from_fn(|r, c| out_u[r].eps.unwrap_generic(Const::<2>, U1)[c]),
    )
}

fn check_against_num_dual<M: Dynamics<NX, NP>, const NX: usize, const NP: usize>(
    draw: impl Fn(&mut rand::rngs::StdRng) -> (SVector<f64, NX>, M::Params<f64>),
    seed: u64,
) {
    let cfg = StepConfig::PAPER;
    let mut r = rng(seed);
    for k in 0..200 {
        let (mut x, p) = draw(&mut r);
        // Every fourth velocity near rest: friction's smoothing near zero speed
        // is where two dual implementations would part first.
        if NX == 6 && k % 4 == 0 {
            for v in x.iter_mut().skip(NX / 2) {
                *v *= 1e-4;
            }
        }
        let (u, leg) = (force(&mut r), leg(&mut r));
        let j = jacobians::<M, NX, NP>(&x, &u, &leg, &p, &cfg);
        let (a, b) = jacobians_on_num_dual::<M, NX, NP>(&x, &u, &leg, &p, &cfg);
        let scale = a.amax().max(b.amax()).max(1.0);
        let err = (j.a - a).amax().max((j.b - b).amax());
        assert!(
            err <= 1e-12 * scale,
            "{:?} draw {k}: {err:e} against scale {scale}",
            M::KIND
        );
    }
}

#[test]
fn jacobians_equal_num_duals_for_every_model() {
    check_against_num_dual::<PointMassWheel, 6, 7>(|r| (state6(r), point_mass(r)), 11);
    check_against_num_dual::<TwoWheel, 6, 11>(|r| (state6(r), two_wheel(r)), 12);
    check_against_num_dual::<FrictionOnly, 3, 6>(|r| (state3(r), friction_only(r)), 13);
}

#[test]
fn linearization_is_exact_at_the_nominal_point_and_first_order_nearby() {
    let cfg = StepConfig::PAPER;
    let mut r = rng(4);
    let p = point_mass(&mut r);
    let leg = leg(&mut r);
    let mut states = vec![state6(&mut r)];
    let inputs: Vec<_> = (0..15).map(|_| force(&mut r)).collect();
    for u in &inputs {
        let next = PointMassWheel::step(states.last().expect("nonempty"), u, &leg, &p, &cfg);
        states.push(next);
    }
    let lin = linearize::<PointMassWheel, 6, 7>(&states, &inputs, &leg, &p, &cfg).expect("lengths match");
    assert_eq!(lin.len(), inputs.len());
    for (h, step) in lin.iter().enumerate() {
        let at_nominal = step.a * states[h] + step.b * inputs[h] + step.c;
        assert!((at_nominal - states[h + 1]).amax() < 1e-12);
        // A perturbation δ gives a model error of O(|δ|²): shrinking δ tenfold
        // must shrink the error about a hundredfold.
        let dir = SVector::<f64, 6>::new(0.3, -0.2, 0.5, 0.1, 0.2, -0.4);
        let err = |scale: f64| {
            let x = states[h] + dir * scale;
            let truth = PointMassWheel::step(&x, &inputs[h], &leg, &p, &cfg);
            (step.a * x + step.b * inputs[h] + step.c - truth).amax()
        };
        let (e1, e2) = (err(1e-2), err(1e-3));
        assert!(
            e2 < e1 / 30.0 || e1 < 1e-12,
            "step {h}: {e1:e} then {e2:e} is not second order"
        );
    }
}

#[test]
fn linearize_rejects_mismatched_lengths() {
    let mut r = rng(5);
    let p = point_mass(&mut r);
    let states = vec![state6(&mut r); 3];
    let inputs = vec![force(&mut r); 3];
    let err = linearize::<PointMassWheel, 6, 7>(&states, &inputs, &Vec2::zeros(), &p, &StepConfig::PAPER)
        .expect_err("3 states and 3 inputs is one state short");
    assert!(err.to_string().contains("3 states and 3 inputs"), "{err}");
}

#[test]
fn linearize_refuses_a_model_outside_its_domain_and_non_finite_points() {
    let mut r = rng(6);
    let p = point_mass(&mut r);
    let states = vec![state6(&mut r); 4];
    let inputs = vec![force(&mut r); 3];
    let cfg = StepConfig::PAPER;
    let lin = |states: &[SVector<f64, 6>], inputs: &[Vec2<f64>], p: &PointMassWheelParams, leg: Vec2<f64>| {
        linearize::<PointMassWheel, 6, 7>(states, inputs, &leg, p, &cfg)
            .err()
            .map(|e| e.to_string())
    };
    let leg = Vec2::new(0.2, 0.1);
    assert_eq!(lin(&states, &inputs, &p, leg), None);
    // A massless walker gave finite but meaningless rows, a NaN one NaN rows.
    for (field, bad) in [
        ("`m`", PointMassWheelParams { m: 0.0, ..p }),
        ("`inertia`", PointMassWheelParams { inertia: -1.0, ..p }),
        ("`mu_x`", PointMassWheelParams { mu_x: f64::NAN, ..p }),
    ] {
        let err = lin(&states, &inputs, &bad, leg).expect("refused");
        assert!(err.contains(field), "{err}");
    }
    let mut nan_state = states.clone();
    nan_state[2][4] = f64::NAN;
    assert!(
        lin(&nan_state, &inputs, &p, leg)
            .expect("refused")
            .contains("state at step 2")
    );
    let mut nan_input = inputs.clone();
    nan_input[1][0] = f64::INFINITY;
    assert!(
        lin(&states, &nan_input, &p, leg)
            .expect("refused")
            .contains("input at step 1")
    );
    assert!(
        lin(&states, &inputs, &p, Vec2::new(f64::NAN, 0.0))
            .expect("refused")
            .contains("leg")
    );
}
