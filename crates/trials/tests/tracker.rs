//! The closed loop's pose tracker against the α–β filter's analytic behaviour.

use caster_sim::Observation;
use caster_trials::PoseTracker;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn seen(pose: [f64; 3]) -> Observation {
    Observation {
        t: 0.0,
        object_pose: pose,
        robot_pose: [0.0; 3],
        axial_force: 0.0,
        lateral_force: None,
        grasped: None,
    }
}

#[test]
fn a_constant_velocity_is_tracked_without_lag_across_the_heading_wrap() {
    let dt = 0.1;
    let v = [0.3, -0.2, 0.8];
    let mut tracker = PoseTracker::new(dt).expect("valid");
    let mut last = [0.0; 3];
    for k in 0..100 {
        let t = k as f64 * dt;
        // The heading passes π at t ≈ 3.9 s and is reported wrapped.
        let theta = caster_model::wrap_angle(v[2] * t);
        last = tracker
            .update(&seen([v[0] * t, v[1] * t, theta]))
            .expect("finite")
            .object_velocity;
    }
    for k in 0..3 {
        assert!((last[k] - v[k]).abs() < 1e-9, "component {k}: {last:?}");
    }
}

#[test]
fn velocity_noise_matches_the_alpha_beta_steady_state() {
    // Kalata's steady state: σ_v² = 2β² / (α (4 − 2α − β)) σ² / dt².
    let (dt, sigma) = (0.1, 0.002);
    let (a, b) = (PoseTracker::ALPHA, PoseTracker::BETA);
    let expected = (2.0 * b * b / (a * (4.0 - 2.0 * a - b))).sqrt() * sigma / dt;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut tracker = PoseTracker::new(dt).expect("valid");
    let mut sum2 = 0.0;
    let n = 40_000;
    for k in 0..n + 200 {
        let z: f64 = StandardNormal.sample(&mut rng);
        let v = tracker
            .update(&seen([sigma * z, 0.0, 0.0]))
            .expect("finite")
            .object_velocity[0];
        if k >= 200 {
            sum2 += v * v;
        }
    }
    let sd = (sum2 / n as f64).sqrt();
    assert!((sd / expected - 1.0).abs() < 0.05, "sd {sd} vs {expected}");
    // Against the one-period difference it replaced, √2 σ / dt.
    assert!(sd < 0.1 * 2f64.sqrt() * sigma / dt);
}

#[test]
fn poses_a_latency_old_are_carried_to_the_present() {
    // Object and robot move at constant (different) velocities; the
    // measurement at time t is the pose at t − L. Once the velocities are
    // tracked, the controller's poses are the ones at t.
    let (dt, latency) = (0.1, 0.1);
    let vo = [0.2, -0.1, 0.3];
    let vr = [-0.15, 0.25, -0.6];
    let at = |v: [f64; 3], t: f64| [1.0 + v[0] * t, 2.0 + v[1] * t, caster_model::wrap_angle(3.0 + v[2] * t)];
    let mut tracker = PoseTracker::with_latency(dt, latency).expect("valid");
    let mut last = None;
    for k in 0..200 {
        let t = k as f64 * dt;
        let obs = Observation {
            robot_pose: at(vr, t - latency),
            ..seen(at(vo, t - latency))
        };
        last = Some((t, tracker.update(&obs).expect("finite")));
    }
    let (t, input) = last.expect("ran");
    for (name, got, want) in [
        ("object", input.object_pose, at(vo, t)),
        ("robot", input.robot_pose, at(vr, t)),
    ] {
        for k in 0..3 {
            let e = caster_model::wrap_angle(got[k] - want[k]);
            assert!(e.abs() < 1e-9, "{name} component {k}: {got:?} against {want:?}");
        }
    }
}

#[test]
fn without_latency_the_measured_poses_pass_unchanged() {
    let mut tracker = PoseTracker::new(0.1).expect("valid");
    for k in 0..20 {
        let z = [0.01 * k as f64, 0.5, 0.1 * k as f64];
        let obs = Observation {
            robot_pose: [2.0, -0.02 * k as f64, 1.0],
            ..seen(z)
        };
        let input = tracker.update(&obs).expect("finite");
        assert_eq!(input.object_pose, z);
        assert_eq!(input.robot_pose, obs.robot_pose);
    }
}

#[test]
fn a_bad_period_latency_or_measurement_is_refused_not_folded_in() {
    for dt in [0.0, -0.1, f64::NAN] {
        assert!(PoseTracker::new(dt).is_err(), "{dt}");
    }
    for latency in [-0.1, f64::NAN, caster_trials::MAX_LATENCY + 1.0] {
        assert!(PoseTracker::with_latency(0.1, latency).is_err(), "{latency}");
    }
    let mut tracker = PoseTracker::new(0.1).expect("valid");
    let err = tracker
        .update(&seen([f64::NAN, 0.0, 0.0]))
        .expect_err("refused")
        .to_string();
    assert!(err.contains("measurement"), "{err}");
    // The estimate is untouched: the next good measurement starts it at rest.
    let input = tracker.update(&seen([1.0, 2.0, 0.3])).expect("finite");
    assert_eq!(input.object_velocity, [0.0; 3]);
}
