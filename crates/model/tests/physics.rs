//! Physical properties of the dynamics checked against analytic facts: dissipation,
//! exponential decay, torque-free pushes, frame invariance, quasi-static linearity.

mod common;

use caster_model::dynamics::kinetic_energy;
use caster_model::{
    DataState, Dynamics, FrictionOnly, FrictionOnlyParams, PointMassWheel, PointMassWheelParams, StepConfig, TwoWheel,
    TwoWheelParams, Vec2,
};
use common::*;
use nalgebra::SVector;

#[test]
fn kinetic_energy_never_increases_without_force() {
    let cfg = StepConfig::PAPER;
    let zero = Vec2::zeros();
    let mut r = rng(10);
    for _ in 0..100 {
        let p1 = point_mass(&mut r);
        let p2 = two_wheel(&mut r);
        let (mut x1, mut x2) = (state6(&mut r), state6(&mut r));
        let leg = leg(&mut r);
        let com1 = Vec2::new(p1.x_c, p1.y_c);
        let com2 = Vec2::new(p2.x_c, p2.y_c);
        for _ in 0..50 {
            let (e1, e2) = (
                kinetic_energy(&x1, p1.m, p1.inertia, com1),
                kinetic_energy(&x2, p2.m, p2.inertia, com2),
            );
            x1 = PointMassWheel::step(&x1, &zero, &leg, &p1, &cfg);
            x2 = TwoWheel::step(&x2, &zero, &leg, &p2, &cfg);
            assert!(kinetic_energy(&x1, p1.m, p1.inertia, com1) <= e1 * (1.0 + 1e-12) + 1e-15);
            assert!(kinetic_energy(&x2, p2.m, p2.inertia, com2) <= e2 * (1.0 + 1e-12) + 1e-15);
        }
    }
}

/// Implicit Euler's decay factor per substep is 1/(1 + hk) against exp(−hk),
/// so after time t its log error is at most t k² h / 2. The test asserts that
/// bound and that halving h halves the error (first order).
fn assert_decay(simulated: impl Fn(u32) -> f64, v0: f64, k: f64, t: f64) {
    let analytic = v0 * (-k * t).exp();
    let mut prev_err = f64::INFINITY;
    for substeps in [5u32, 10, 20, 40] {
        let h = 0.1 / f64::from(substeps);
        let v = simulated(substeps);
        let log_err = (v / analytic).ln().abs();
        assert!(
            log_err <= t * k * k * h / 2.0 * 1.0001,
            "substeps {substeps}: log error {log_err}"
        );
        assert!(v > analytic, "implicit Euler decays slower than the exact solution");
        assert!(
            log_err < prev_err * 0.55,
            "error must halve with h: {prev_err} then {log_err}"
        );
        prev_err = log_err;
    }
}

#[test]
fn rolling_translation_decays_exponentially_point_mass() {
    // Wheel turned by θ_μ in an object at heading θ: the rolling axis (wheel y)
    // points at world angle θ + θ_μ + π/2. The centre of mass lies on that
    // axis through the wheel, so rolling friction exerts no torque about it.
    let (theta_mu, arm) = (0.3_f64, 0.05);
    let p = PointMassWheelParams {
        m: 2.5,
        inertia: 0.3,
        x_c: -arm * theta_mu.sin(),
        y_c: arm * theta_mu.cos(),
        mu_x: 60.0,
        mu_y: 4.0,
        theta_mu,
    };
    let theta = 0.7_f64;
    let dir = theta + p.theta_mu + std::f64::consts::FRAC_PI_2;
    let v0 = 0.4;
    let x0 = SVector::<f64, 6>::new(1.0, 1.0, theta, v0 * dir.cos(), v0 * dir.sin(), 0.0);
    assert_decay(
        |substeps| {
            let cfg = StepConfig::new(0.1, substeps).expect("valid");
            let mut x = x0;
            for _ in 0..30 {
                x = PointMassWheel::step(&x, &Vec2::zeros(), &Vec2::zeros(), &p, &cfg);
            }
            // The motion stays on the rolling axis with no rotation.
            assert!(x[5].abs() < 1e-14);
            assert!((x[4].atan2(x[3]) - dir).abs() < 1e-9);
            x[3].hypot(x[4])
        },
        v0,
        p.mu_y / p.m,
        3.0,
    );
}

#[test]
fn rolling_translation_decays_exponentially_two_wheel() {
    // COM on the shaft centre and equal rolling friction: no torque, so a push
    // along +y decays with rate (μ_{y,r} + μ_{y,l}) / m.
    let p = TwoWheelParams {
        m: 3.5,
        inertia: 0.4,
        x_c: 0.0,
        y_c: 0.1,
        mu_x_r: 50.0,
        mu_y_r: 3.0,
        mu_x_l: 40.0,
        mu_y_l: 3.0,
        x_s: 0.0,
        y_s: 0.1,
        b: 0.25,
    };
    let v0 = 0.3;
    let x0 = SVector::<f64, 6>::new(0.0, 0.0, 0.0, 0.0, v0, 0.0);
    assert_decay(
        |substeps| {
            let cfg = StepConfig::new(0.1, substeps).expect("valid");
            let mut x = x0;
            for _ in 0..30 {
                x = TwoWheel::step(&x, &Vec2::zeros(), &Vec2::zeros(), &p, &cfg);
            }
            assert!(x[5].abs() < 1e-14 && x[3].abs() < 1e-14);
            x[4]
        },
        v0,
        (p.mu_y_r + p.mu_y_l) / p.m,
        3.0,
    );
}

#[test]
fn force_through_the_centre_of_mass_causes_no_rotation() {
    let cfg = StepConfig::PAPER;
    let mut r = rng(11);
    for _ in 0..50 {
        let f = force(&mut r);
        let theta = r_angle(&mut r);
        // Model 1 with the centre of mass on the wheel: a force there has no
        // arm, and neither has the wheel's friction.
        let p1 = PointMassWheelParams {
            x_c: 0.0,
            y_c: 0.0,
            ..point_mass(&mut r)
        };
        let com1 = Vec2::new(p1.x_c, p1.y_c);
        let mut x = SVector::<f64, 6>::new(0.0, 0.0, theta, 0.0, 0.0, 0.0);
        for _ in 0..20 {
            x = PointMassWheel::step(&x, &f, &com1, &p1, &cfg);
        }
        assert!(
            x[5].abs() < 1e-12 && (x[2] - theta).abs() < 1e-12,
            "model 1 rotated: {x}"
        );
        // Model 2 with symmetric rolling friction and the COM on the shaft centre.
        let mut p2 = two_wheel(&mut r);
        p2.mu_y_l = p2.mu_y_r;
        p2.mu_x_l = p2.mu_x_r;
        p2.x_c = p2.x_s;
        p2.y_c = p2.y_s;
        let com2 = Vec2::new(p2.x_c, p2.y_c);
        let mut x = SVector::<f64, 6>::new(0.0, 0.0, theta, 0.0, 0.0, 0.0);
        for _ in 0..20 {
            x = TwoWheel::step(&x, &f, &com2, &p2, &cfg);
        }
        assert!(
            x[5].abs() < 1e-12 && (x[2] - theta).abs() < 1e-12,
            "model 2 rotated: {x}"
        );
        // Model 3: the force through the centre of resistance.
        let p3 = friction_only(&mut r);
        let com3 = Vec2::new(p3.x_c, p3.y_c);
        let mut x = SVector::<f64, 3>::new(0.0, 0.0, theta);
        for _ in 0..20 {
            x = FrictionOnly::step(&x, &f, &com3, &p3, &cfg);
        }
        assert!((x[2] - theta).abs() < 1e-12, "model 3 rotated: {x}");
    }
}

fn r_angle(r: &mut rand::rngs::StdRng) -> f64 {
    use rand::Rng;
    r.random_range(-3.1..3.1)
}

fn rotate_state6(x: &SVector<f64, 6>, alpha: f64) -> SVector<f64, 6> {
    let (s, c) = alpha.sin_cos();
    SVector::<f64, 6>::new(
        c * x[0] - s * x[1],
        s * x[0] + c * x[1],
        x[2] + alpha,
        c * x[3] - s * x[4],
        s * x[3] + c * x[4],
        x[5],
    )
}

fn rotate_vec(v: &Vec2<f64>, alpha: f64) -> Vec2<f64> {
    let (s, c) = alpha.sin_cos();
    Vec2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

#[test]
fn rotating_the_world_rotates_the_trajectory() {
    let cfg = StepConfig::PAPER;
    let mut r = rng(12);
    for _ in 0..20 {
        let alpha = r_angle(&mut r);
        let leg = leg(&mut r);
        let forces: Vec<_> = (0..30).map(|_| force(&mut r)).collect();
        let p1 = point_mass(&mut r);
        let p2 = two_wheel(&mut r);
        let p3 = friction_only(&mut r);
        let (mut a1, mut a2) = (state6(&mut r), state6(&mut r));
        let (mut b1, mut b2) = (rotate_state6(&a1, alpha), rotate_state6(&a2, alpha));
        let mut a3 = state3(&mut r);
        let (s, c) = alpha.sin_cos();
        let rot3 = |x: &SVector<f64, 3>| SVector::<f64, 3>::new(c * x[0] - s * x[1], s * x[0] + c * x[1], x[2] + alpha);
        let mut b3 = rot3(&a3);
        for f in &forces {
            let g = rotate_vec(f, alpha);
            a1 = PointMassWheel::step(&a1, f, &leg, &p1, &cfg);
            b1 = PointMassWheel::step(&b1, &g, &leg, &p1, &cfg);
            a2 = TwoWheel::step(&a2, f, &leg, &p2, &cfg);
            b2 = TwoWheel::step(&b2, &g, &leg, &p2, &cfg);
            a3 = FrictionOnly::step(&a3, f, &leg, &p3, &cfg);
            b3 = FrictionOnly::step(&b3, &g, &leg, &p3, &cfg);
            assert!((rotate_state6(&a1, alpha) - b1).amax() < 1e-9);
            assert!((rotate_state6(&a2, alpha) - b2).amax() < 1e-9);
            assert!((rot3(&a3) - b3).amax() < 1e-9);
        }
    }
}

#[test]
fn friction_only_velocity_is_proportional_to_force() {
    let mut r = rng(13);
    for _ in 0..100 {
        let p = friction_only(&mut r);
        let x = state3(&mut r);
        let leg = leg(&mut r);
        let (f, g) = (force(&mut r), force(&mut r));
        let k = 3.7;
        let vel = |u: &Vec2<f64>| FrictionOnly::derivative(&x, u, &leg, &p);
        let scale = vel(&f).amax().max(1e-12);
        assert!((vel(&(f * k)) - vel(&f) * k).amax() < 1e-12 * scale * k, "homogeneous");
        assert!(
            (vel(&(f + g)) - vel(&f) - vel(&g)).amax() < 1e-12 * scale.max(vel(&g).amax()),
            "additive"
        );
        assert_eq!(vel(&Vec2::zeros()), SVector::<f64, 3>::zeros(), "no force, no motion");
    }
    // Along the wheel's axes the gain is exactly 1/μ.
    let p = FrictionOnlyParams {
        x_c: 0.0,
        y_c: 0.0,
        mu_x: 40.0,
        mu_y: 5.0,
        mu_theta: 2.0,
        theta_mu: 0.0,
    };
    let x = SVector::<f64, 3>::zeros();
    let v = FrictionOnly::derivative(&x, &Vec2::new(0.0, 10.0), &Vec2::zeros(), &p);
    assert!((v[1] - 10.0 / 5.0).abs() < 1e-14 && v[0].abs() < 1e-14 && v[2].abs() < 1e-14);
}

#[test]
fn discrete_step_converges_to_the_continuous_derivative() {
    // f(x, u, h) = x + h ẋ + O(h²) for every model: the step and the
    // derivative are the same equations.
    let mut r = rng(14);
    let (p1, p3) = (point_mass(&mut r), friction_only(&mut r));
    let (x6, x3, u, leg) = (state6(&mut r), state3(&mut r), force(&mut r), leg(&mut r));
    let d6 = PointMassWheel::derivative(&x6, &u, &leg, &p1);
    let d3 = FrictionOnly::derivative(&x3, &u, &leg, &p3);
    let err = |h: f64| {
        let cfg = StepConfig::new(h, 1).expect("valid");
        let e6 = ((PointMassWheel::step(&x6, &u, &leg, &p1, &cfg) - x6) / h - d6).amax();
        let e3 = ((FrictionOnly::step(&x3, &u, &leg, &p3, &cfg) - x3) / h - d3).amax();
        e6.max(e3)
    };
    let (e1, e2) = (err(1e-4), err(1e-5));
    assert!(e2 < e1 / 5.0 && e2 < 1e-2, "{e1:e} then {e2:e}");
}

#[test]
fn stiff_lateral_friction_stays_stable_at_the_control_step() {
    // μ/m = 400 1/s with one substep of 0.1 s: explicit Euler would blow up
    // (|1 − hμ/m| = 39); the implicit velocity update decays monotonically.
    let p = PointMassWheelParams {
        m: 2.0,
        inertia: 0.2,
        x_c: 0.0,
        y_c: 0.0,
        mu_x: 800.0,
        mu_y: 2.0,
        theta_mu: 0.0,
    };
    let cfg = StepConfig::new(0.1, 1).expect("valid");
    let mut x = SVector::<f64, 6>::new(0.0, 0.0, 0.0, 0.5, 0.0, 0.0);
    let mut prev = 0.5;
    for _ in 0..10 {
        x = PointMassWheel::step(&x, &Vec2::zeros(), &Vec2::zeros(), &p, &cfg);
        assert!(x[3] > 0.0 && x[3] < prev);
        prev = x[3];
    }
}

#[test]
fn parameters_round_trip_and_validate() {
    use caster_model::ParamSet;
    let mut r = rng(15);
    let p = two_wheel(&mut r);
    assert_eq!(TwoWheelParams::from_array(p.to_array()), p);
    assert_eq!(<TwoWheelParams as ParamSet<f64, 11>>::NAMES[10], "b");
    assert!(p.validate().is_ok());
    let bad = TwoWheelParams { m: -1.0, ..p };
    let err = bad.validate().expect_err("negative mass");
    assert!(err.to_string().contains("`m`"), "{err}");
    let nan = PointMassWheelParams {
        mu_y: f64::NAN,
        ..point_mass(&mut r)
    };
    assert!(nan.validate().expect_err("NaN").to_string().contains("mu_y"));
    // An angle in degrees is refused; one within a full turn either way is not.
    let base = point_mass(&mut r);
    let degrees = PointMassWheelParams { theta_mu: 90.0, ..base };
    assert!(
        degrees
            .validate()
            .expect_err("degrees")
            .to_string()
            .contains("theta_mu")
    );
    let turned = PointMassWheelParams {
        theta_mu: -caster_model::MAX_ANGLE,
        ..base
    };
    assert!(turned.validate().is_ok());
    assert!(
        StepConfig::new(0.0, 1).is_err() && StepConfig::new(0.1, 0).is_err() && StepConfig::new(f64::NAN, 1).is_err()
    );
    // A step whose substep underflows to zero, or one no model survives.
    assert!(StepConfig::new(5e-324, 10_000).is_err() && StepConfig::new(1e300, 1).is_err());
    assert!(StepConfig::new(StepConfig::MIN_DT, 1).is_ok() && StepConfig::new(StepConfig::MAX_DT, 1).is_ok());
}

/// The inverse dynamics undo the forward ones: the force residual of the
/// rate `derivative` gives is zero, a wrong acceleration leaves exactly its
/// inertial force, and the residual is affine in the force (what the
/// learner's lateral-force marginalization relies on).
#[test]
fn force_residual_inverts_the_derivative() {
    let mut r = rng(31);
    for _ in 0..200 {
        let (leg, x6, f) = (leg(&mut r), state6(&mut r), force(&mut r));
        let p1 = point_mass(&mut r);
        let p2 = two_wheel(&mut r);
        let p3 = friction_only(&mut r);
        let d1 = PointMassWheel::derivative(&x6, &f, &leg, &p1);
        let d2 = TwoWheel::derivative(&x6, &f, &leg, &p2);
        let x3 = SVector::<f64, 3>::new(x6[0], x6[1], x6[2]);
        let d3 = FrictionOnly::derivative(&x3, &f, &leg, &p3);
        for r0 in [
            PointMassWheel::force_residual(&DataState::new(x6), &d1, &f, &leg, &p1),
            TwoWheel::force_residual(&DataState::new(x6), &d2, &f, &leg, &p2),
            FrictionOnly::force_residual(&DataState::new(x3), &d3, &f, &leg, &p3),
        ] {
            for v in r0 {
                assert!(v.abs() < 1e-9, "residual {r0:?}");
            }
        }
        // An acceleration error of the origin alone leaves m times it in that
        // force row and nothing in the others.
        let mut wrong = d1;
        wrong[3] += 0.3;
        let r1 = PointMassWheel::force_residual(&DataState::new(x6), &wrong, &f, &leg, &p1);
        assert!((r1[0] - p1.m * 0.3).abs() < 1e-9 && r1[1].abs() < 1e-9 && r1[2].abs() < 1e-9);
        // Affine in the force: r(F + e) − r(F) = −Q_r(e), whatever F.
        let e = Vec2::new(0.0, 1.0);
        let g = Vec2::new(1.5, -2.0);
        let a = PointMassWheel::force_residual(&DataState::new(x6), &d1, &(f + e), &leg, &p1);
        let b = PointMassWheel::force_residual(&DataState::new(x6), &d1, &f, &leg, &p1);
        let c = PointMassWheel::force_residual(&DataState::new(x6), &d1, &(g + e), &leg, &p1);
        let d = PointMassWheel::force_residual(&DataState::new(x6), &d1, &g, &leg, &p1);
        for k in 0..3 {
            assert!(((a[k] - b[k]) - (c[k] - d[k])).abs() < 1e-9);
        }
        assert!((a[1] - b[1] + 1.0).abs() < 1e-12);
        // Q_r alone is that difference, for every model, and a force's
        // torque is the lever arm's cross product with it by hand.
        let pairs = [
            (
                PointMassWheel::force_residual(&DataState::new(x6), &d1, &(f + g), &leg, &p1),
                PointMassWheel::force_residual(&DataState::new(x6), &d1, &f, &leg, &p1),
                PointMassWheel::generalized_force(&DataState::new(x6), &g, &leg, &p1),
                (p1.x_c, p1.y_c),
            ),
            (
                TwoWheel::force_residual(&DataState::new(x6), &d2, &(f + g), &leg, &p2),
                TwoWheel::force_residual(&DataState::new(x6), &d2, &f, &leg, &p2),
                TwoWheel::generalized_force(&DataState::new(x6), &g, &leg, &p2),
                (p2.x_c, p2.y_c),
            ),
            (
                FrictionOnly::force_residual(&DataState::new(x3), &d3, &(f + g), &leg, &p3),
                FrictionOnly::force_residual(&DataState::new(x3), &d3, &f, &leg, &p3),
                FrictionOnly::generalized_force(&DataState::new(x3), &g, &leg, &p3),
                (p3.x_c, p3.y_c),
            ),
        ];
        let (s, c) = x6[2].sin_cos();
        for (shifted, base, q, (xc, yc)) in pairs {
            for k in 0..3 {
                assert!(
                    ((shifted[k] - base[k]) + q[k]).abs() < 1e-9,
                    "{k}: {shifted:?} {base:?} {q:?}"
                );
            }
            let (ax, ay) = (leg.x - xc, leg.y - yc);
            let arm = (c * ax - s * ay, s * ax + c * ay);
            assert!(q[0] == g.x && q[1] == g.y);
            assert!((q[2] - (arm.0 * g.y - arm.1 * g.x)).abs() < 1e-12);
        }
    }
}

/// `SUMMED_PAIRS` claims that moving friction from one wheel to the other
/// changes nothing; checked on the derivative, the step and the inverse
/// dynamics at random points. The other per-wheel pair (the rolling
/// frictions μ_y, which act at different lever arms) must change them, so
/// the claim is no wider than the equations.
#[test]
fn two_wheel_axle_frictions_enter_only_through_their_sum() {
    use caster_model::ParamSet;
    assert_eq!(<TwoWheel as Dynamics<6, 11>>::SUMMED_PAIRS, &[(4, 6)]);
    let names = <TwoWheelParams as ParamSet<f64, 11>>::NAMES;
    assert_eq!((names[4], names[6]), ("mu_x_r", "mu_x_l"));
    let cfg = StepConfig::PAPER;
    let moved = |p: &TwoWheelParams, i: usize, j: usize, delta: f64| {
        let mut a = p.to_array();
        a[i] += delta;
        a[j] -= delta;
        TwoWheelParams::from_array(a)
    };
    let mut r = rng(21);
    let mut rolling_changed = 0;
    for _ in 0..200 {
        let p = two_wheel(&mut r);
        let (x, rate, f, leg) = (state6(&mut r), state6(&mut r), force(&mut r), leg(&mut r));
        let q = moved(&p, 4, 6, 0.4 * p.mu_x_l);
        let scale = 1.0 + TwoWheel::derivative(&x, &f, &leg, &p).norm();
        assert!(
            (TwoWheel::derivative(&x, &f, &leg, &q) - TwoWheel::derivative(&x, &f, &leg, &p)).norm() <= 1e-12 * scale
        );
        assert!(
            (TwoWheel::step(&x, &f, &leg, &q, &cfg) - TwoWheel::step(&x, &f, &leg, &p, &cfg)).norm() <= 1e-12 * scale
        );
        let (a, b) = (
            TwoWheel::force_residual(&DataState::new(x), &rate, &f, &leg, &p),
            TwoWheel::force_residual(&DataState::new(x), &rate, &f, &leg, &q),
        );
        for k in 0..3 {
            assert!(
                (a[k] - b[k]).abs() <= 1e-12 * (1.0 + a[k].abs()),
                "residual {k}: {} vs {}",
                a[k],
                b[k]
            );
        }
        let s = moved(&p, 5, 7, 0.4 * p.mu_y_l);
        let c = TwoWheel::force_residual(&DataState::new(x), &rate, &f, &leg, &s);
        if (0..3).any(|k| (a[k] - c[k]).abs() > 1e-6 * (1.0 + a[k].abs())) {
            rolling_changed += 1;
        }
    }
    assert!(
        rolling_changed >= 190,
        "the rolling frictions changed the residual in only {rolling_changed} of 200 points"
    );
}
