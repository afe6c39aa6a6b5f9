//! The force-error likelihood: its gradient against the num-dual reference and against central differences, the
//! local-cubic smoother against polynomials it must reproduce exactly, and its data checks.

use caster_learner::{
    ForceErrorPosterior, LogDensity, Smoother, Trajectory, force_error_posterior, force_samples, parse_trajectory,
};
use caster_model::{Dynamics, FrictionOnly, ModelKind, ObjectSpec, PointMassWheel, Prior, TwoWheel, Vec2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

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

fn check<M: Dynamics<NX, NP>, const NX: usize, const NP: usize>(name: &str, priors: [Prior; NP]) {
    let spec = walker();
    let samples = force_samples::<NX>(&data(), &legs(&spec), Smoother::DEFAULT).unwrap();
    let post = ForceErrorPosterior::<M, NX, NP>::new(samples, priors).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let z0 = post.initial_point();
    for draw in 0..10 {
        let z: Vec<f64> = z0.iter().map(|v| v + rng.random_range(-1.0..1.0)).collect();
        let (mut g, mut g_ref) = (vec![0.0; post.dim()], vec![0.0; post.dim()]);
        let lp = post.log_density(&z, &mut g).unwrap();
        let lp_ref = post.log_density_reference(&z, &mut g_ref).unwrap();
        assert!(
            (lp - lp_ref).abs() <= 1e-9 * lp.abs(),
            "{name} draw {draw}: {lp} vs {lp_ref}"
        );
        for k in 0..g.len() {
            assert!(
                (g[k] - g_ref[k]).abs() <= 1e-9 * g_ref[k].abs().max(1.0),
                "{name} draw {draw} ∂/∂z{k}: {} vs {}",
                g[k],
                g_ref[k]
            );
            // Central differences, an independent check of the whole chain
            // (residual, Sherman–Morrison, transforms, priors).
            let h = 1e-5;
            let (mut zp, mut zm) = (z.clone(), z.clone());
            zp[k] += h;
            zm[k] -= h;
            let mut scratch = vec![0.0; post.dim()];
            let fd = (post.log_density(&zp, &mut scratch).unwrap() - post.log_density(&zm, &mut scratch).unwrap())
                / (2.0 * h);
            assert!(
                (g[k] - fd).abs() <= 1e-5 * g[k].abs().max(1.0),
                "{name} draw {draw} ∂/∂z{k}: dual {} vs central difference {fd}",
                g[k]
            );
        }
    }
}

#[test]
fn gradient_matches_reference_and_central_differences_for_point_mass() {
    check::<PointMassWheel, 6, 7>("point-mass", walker().priors.point_mass_wheel().unwrap());
}

#[test]
fn gradient_matches_reference_and_central_differences_for_two_wheel() {
    check::<TwoWheel, 6, 11>("two-wheel", walker().priors.two_wheel().unwrap());
}

#[test]
fn gradient_matches_reference_and_central_differences_for_friction_only() {
    check::<FrictionOnly, 3, 6>("friction-only", walker().priors.friction_only().unwrap());
}

/// A local cubic reproduces a cubic exactly, at uneven sample times too:
/// the pose, velocity and acceleration the smoother gives are the polynomial's.
#[test]
fn smoother_is_exact_on_cubics() {
    let times: Vec<f64> = (0..30).map(|i| 0.1 * i as f64 + 0.013 * ((i * 7 % 5) as f64)).collect();
    let f = |t: f64| 0.3 + 0.5 * t - 0.2 * t * t + 0.04 * t * t * t;
    let df = |t: f64| 0.5 - 0.4 * t + 0.12 * t * t;
    let ddf = |t: f64| -0.4 + 0.24 * t;
    let mut csv = String::from("t,leg,fx,fy,x,y,theta,robot_x,robot_y,robot_theta\n");
    for &t in &times {
        csv.push_str(&format!("{t},1,{},0,{},{},{},0,0,0.5\n", f(t), f(t), -f(t), 0.5 * f(t)));
    }
    let traj = parse_trajectory(&csv, "cubic.csv", 4).unwrap();
    let legs = legs(&walker());
    let s = force_samples::<6>(&[traj], &legs, Smoother { window: 7, stride: 1 }).unwrap();
    assert_eq!(s.len(), times.len() - 6);
    for (k, sample) in s.iter().enumerate() {
        let t = times[k + 3];
        let expect = [f(t), -f(t), 0.5 * f(t), df(t), -df(t), 0.5 * df(t)];
        let rate = [df(t), -df(t), 0.5 * df(t), ddf(t), -ddf(t), 0.5 * ddf(t)];
        for r in 0..6 {
            assert!((sample.state.x()[r] - expect[r]).abs() < 1e-9, "x[{r}] at {t}");
            assert!((sample.rate[r] - rate[r]).abs() < 1e-8, "rate[{r}] at {t}");
        }
        assert!((sample.force.x - f(t)).abs() < 1e-9);
        assert!((sample.lateral - Vec2::new(-(0.5_f64).sin(), 0.5_f64.cos())).norm() < 1e-12);
        assert_eq!(sample.leg, legs[1]);
    }
}

#[test]
fn bad_smoother_and_short_data_are_errors() {
    let spec = walker();
    for bad in [
        Smoother { window: 4, stride: 1 },
        Smoother { window: 3, stride: 1 },
        Smoother { window: 9, stride: 0 },
    ] {
        let err = force_error_posterior(ModelKind::PointMassWheel, &spec, &data(), bad)
            .err()
            .unwrap();
        assert!(
            err.to_string().contains("window") || err.to_string().contains("stride"),
            "{err}"
        );
    }
    // Trajectories shorter than the window give no samples, which is a clear error.
    let short = "t,leg,fx,fy,x,y,theta,robot_x,robot_y,robot_theta\n0,0,0,0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0,0,0,0\n0.2,0,0,0,0,0,0,0,0,0\n";
    let traj = parse_trajectory(short, "short.csv", 4).unwrap();
    let err = force_error_posterior(ModelKind::PointMassWheel, &spec, &[traj], Smoother::DEFAULT)
        .err()
        .unwrap();
    let msg = err.to_string();
    assert!(
        msg.contains("nothing to learn from") && msg.contains("1 trajectories of at most 3 samples"),
        "{msg}"
    );
}

#[test]
fn every_quantity_has_its_support_in_names_order() {
    let spec = walker();
    for kind in ModelKind::ALL {
        let post = force_error_posterior(kind, &spec, &data(), Smoother::DEFAULT).unwrap();
        let (names, support) = (post.names(), post.support());
        assert_eq!(names.len(), support.len(), "{kind:?}");
        let priors = spec.priors.of(kind).unwrap();
        let np = priors.len();
        for (k, p) in priors.iter().enumerate() {
            assert_eq!(support[k], (p.lower, p.upper), "{kind:?} {}", names[k]);
        }
        // The noise scales live on (0, ∞).
        assert!(support[np..].iter().all(|&s| s == (0.0, f64::INFINITY)), "{kind:?}");
        assert_eq!(names.len() - np, 3);
    }
}
