//! The sampling gradient (`GradDual` lanes) equals the num-dual reference to 1e-9 relative: per transition against
//! `caster_model::param_jacobian`, and for the whole log density against `Posterior::log_density_reference`, at random
//! parameters for every model.

use caster_learner::{
    DEFAULT_LEVELS, ForceHold, GradDual, LogDensity, Posterior, Trajectory, Velocity, param_jacobian_with,
    parse_trajectory, transitions,
};
use caster_model::{
    Dynamics, FrictionOnly, ObjectSpec, ParamSet, PointMassWheel, Prior, TwoWheel, Vec2, param_jacobian,
};
use num_dual::{DualNum, DualSVec64};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The agreement asked of the fast gradient: relative 1e-9 per entry, with an
/// absolute floor of 1e-9 of the largest entry for entries that are zero in
/// exact arithmetic and only rounding noise in both.
fn assert_close(what: &str, fast: &[f64], reference: &[f64]) {
    assert_eq!(fast.len(), reference.len());
    let scale = reference.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    for (k, (a, b)) in fast.iter().zip(reference).enumerate() {
        let tol = 1e-9 * b.abs().max(scale * 1e-3).max(f64::MIN_POSITIVE);
        assert!(
            (a - b).abs() <= tol,
            "{what}[{k}]: fast {a} vs reference {b} (difference {})",
            (a - b).abs()
        );
    }
}

fn walker() -> ObjectSpec {
    caster_scenario::parse_object(include_str!("../../../scenarios/objects/walker.toml"), "walker.toml").unwrap()
}

fn data() -> Vec<Trajectory> {
    [
        include_str!("../../../datasets/walker/train/000.csv"),
        include_str!("../../../datasets/walker/train/017.csv"),
        include_str!("../../../datasets/walker/train/042.csv"),
    ]
    .iter()
    .enumerate()
    .map(|(i, t)| parse_trajectory(t, &format!("{i}.csv"), 4).unwrap())
    .collect()
}

fn legs(spec: &ObjectSpec) -> Vec<Vec2<f64>> {
    spec.legs
        .iter()
        .map(|l| Vec2::new(l.position[0], l.position[1]))
        .collect()
}

/// Φ drawn uniformly inside the priors' bounds (away from them by 1% of the width).
fn random_params<const NP: usize>(priors: &[Prior; NP], rng: &mut ChaCha8Rng) -> [f64; NP] {
    priors.map(|p| {
        let w = p.upper - p.lower;
        rng.random_range(p.lower + 0.01 * w..p.upper - 0.01 * w)
    })
}

fn check_model<M: Dynamics<NX, NP>, const NX: usize, const NP: usize>(name: &str, priors: [Prior; NP], substeps: u32) {
    let spec = walker();
    let tr = transitions::<NX>(&data(), &legs(&spec), substeps).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(20261213);
    for draw in 0..20 {
        let p = M::Params::<f64>::from_array(random_params(&priors, &mut rng));
        for _ in 0..25 {
            let t = &tr[rng.random_range(0..tr.len())];
            let (f_ref, j_ref) = param_jacobian::<M, NX, NP>(&t.x, &t.force, &t.leg, &p, &t.cfg);
            let (f, j) = param_jacobian_with::<GradDual<NP>, M, NX, NP>(&t.x, &t.force, &t.leg, &p, &t.cfg);
            assert_close(&format!("{name} draw {draw} f"), f.as_slice(), f_ref.as_slice());
            for r in 0..NX {
                let row: Vec<f64> = (0..NP).map(|c| j[(r, c)]).collect();
                let row_ref: Vec<f64> = (0..NP).map(|c| j_ref[(r, c)]).collect();
                assert_close(&format!("{name} draw {draw} ∂f{r}/∂Φ"), &row, &row_ref);
            }
        }
    }

    // The whole log density and gradient, at random points of the sampling
    // space: the plain one-step likelihood (measured state, force held at the
    // mean, one run) and the default one (innovation gains, cubic force,
    // Richardson runs), which carries two more lanes.
    let plain = Posterior::<M, NX, NP>::new(tr, priors).unwrap();
    let default = plain
        .clone()
        .with_levels(DEFAULT_LEVELS)
        .unwrap()
        .with_force(ForceHold::default())
        .with_velocity(Velocity::default());
    check_density(name, &plain, &mut rng);
    check_density(&format!("{name} (default likelihood)"), &default, &mut rng);
}

fn check_density<M: Dynamics<NX, NP>, const NX: usize, const NP: usize>(
    name: &str,
    post: &Posterior<M, NX, NP>,
    rng: &mut ChaCha8Rng,
) {
    let z0 = post.initial_point();
    for draw in 0..20 {
        let z: Vec<f64> = z0.iter().map(|v| v + rng.random_range(-1.5..1.5)).collect();
        let mut g = vec![0.0; post.dim()];
        let mut g_ref = vec![0.0; post.dim()];
        let lp = post.log_density(&z, &mut g);
        let lp_ref = post.log_density_reference(&z, &mut g_ref);
        match (lp, lp_ref) {
            (Ok(a), Ok(b)) => {
                assert_close(&format!("{name} draw {draw} log density"), &[a], &[b]);
                assert_close(&format!("{name} draw {draw} gradient"), &g, &g_ref);
            }
            (a, b) => assert_eq!(a, b, "{name} draw {draw}: both paths must fail alike"),
        }
    }
}

#[test]
fn fast_gradient_equals_num_dual_for_point_mass() {
    let priors = walker().priors.point_mass_wheel().unwrap();
    check_model::<PointMassWheel, 6, 7>("point-mass", priors, 8);
}

#[test]
fn fast_gradient_equals_num_dual_for_two_wheel() {
    let priors = walker().priors.two_wheel().unwrap();
    check_model::<TwoWheel, 6, 11>("two-wheel", priors, 8);
}

#[test]
fn fast_gradient_equals_num_dual_for_friction_only() {
    let priors = walker().priors.friction_only().unwrap();
    check_model::<FrictionOnly, 3, 6>("friction-only", priors, 8);
}

/// The elementary functions the model does not use today still carry the
/// same derivatives as num-dual's, so a future equation cannot silently
/// differentiate wrongly on the fast path.
#[test]
fn every_elementary_function_matches_num_dual() {
    type G = GradDual<2>;
    type R = DualSVec64<2>;
    type Case = (&'static str, fn(G) -> G, fn(R) -> R);
    let cases: Vec<Case> = vec![
        ("recip", |x| x.recip(), |x| x.recip()),
        ("powi", |x| x.powi(3), |x| x.powi(3)),
        ("powf", |x| x.powf(1.7), |x| x.powf(1.7)),
        ("sqrt", |x| x.sqrt(), |x| x.sqrt()),
        ("cbrt", |x| x.cbrt(), |x| x.cbrt()),
        ("exp", |x| x.exp(), |x| x.exp()),
        ("exp2", |x| x.exp2(), |x| x.exp2()),
        ("exp_m1", |x| x.exp_m1(), |x| x.exp_m1()),
        ("ln", |x| x.ln(), |x| x.ln()),
        ("log", |x| x.log(3.0), |x| x.log(3.0)),
        ("log2", |x| x.log2(), |x| x.log2()),
        ("log10", |x| x.log10(), |x| x.log10()),
        ("ln_1p", |x| x.ln_1p(), |x| x.ln_1p()),
        ("sin", |x| x.sin(), |x| x.sin()),
        ("cos", |x| x.cos(), |x| x.cos()),
        ("tan", |x| x.tan(), |x| x.tan()),
        (
            "sin_cos",
            |x| x.sin_cos().0 * 2.0 + x.sin_cos().1,
            |x| x.sin_cos().0 * 2.0 + x.sin_cos().1,
        ),
        ("asin", |x| (x * 0.3).asin(), |x| (x * 0.3).asin()),
        ("acos", |x| (x * 0.3).acos(), |x| (x * 0.3).acos()),
        ("atan", |x| x.atan(), |x| x.atan()),
        ("sinh", |x| x.sinh(), |x| x.sinh()),
        ("cosh", |x| x.cosh(), |x| x.cosh()),
        ("tanh", |x| x.tanh(), |x| x.tanh()),
        ("asinh", |x| x.asinh(), |x| x.asinh()),
        ("acosh", |x| (x + 2.0).acosh(), |x| (x + 2.0).acosh()),
        ("atanh", |x| (x * 0.3).atanh(), |x| (x * 0.3).atanh()),
        ("sph_j0", |x| x.sph_j0(), |x| x.sph_j0()),
        ("sph_j1", |x| x.sph_j1(), |x| x.sph_j1()),
        ("sph_j2", |x| x.sph_j2(), |x| x.sph_j2()),
        ("quotient", |x| (x * x + 1.0) / (x - 4.0), |x| (x * x + 1.0) / (x - 4.0)),
    ];
    for v in [0.4, 1.3, 2.2] {
        // x depends on both seeded variables, so each lane is exercised.
        let xg = GradDual::<2>::variable(v, 0) + GradDual::<2>::variable(0.5 * v, 1) * 0.5;
        let xr = R::from_re(v).derivative(0) + R::from_re(0.5 * v).derivative(1) * 0.5;
        for (name, fg, fr) in &cases {
            let (g, r) = (fg(xg), fr(xr));
            let eps = r.eps.unwrap_generic(nalgebra::Const::<2>, nalgebra::U1);
            assert_close(
                &format!("{name}({v})"),
                &[g.re, g.eps[0], g.eps[1]],
                &[r.re, eps[0], eps[1]],
            );
        }
        // atan2 in both arguments.
        let yg = GradDual::<2>::variable(0.7, 1) - xg * 0.2;
        let yr = R::from_re(0.7).derivative(1) - xr * 0.2;
        let (g, r) = (yg.atan2(xg), yr.atan2(xr));
        let eps = r.eps.unwrap_generic(nalgebra::Const::<2>, nalgebra::U1);
        assert_close(
            &format!("atan2({v})"),
            &[g.re, g.eps[0], g.eps[1]],
            &[r.re, eps[0], eps[1]],
        );
    }
}
