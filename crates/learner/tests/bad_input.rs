//! Inputs a library user can build in code that a file would never hold: each is an
//! error naming what is wrong, not a panic, a hang or a NaN answer.

use caster_learner::{
    ForceErrorPosterior, Integrator, LearnError, MAX_CHAINS, Posterior, SamplerConfig, Smoother, Trajectory,
    diagnostics, force_samples, parse_trajectory, predict, sample, transitions,
};
use caster_model::{ModelKind, ObjectSpec, PointMassWheel, Prior, StepConfig, Vec2};

fn walker() -> ObjectSpec {
    caster_scenario::parse_object(include_str!("../../../scenarios/objects/walker.toml"), "walker.toml").unwrap()
}

fn walker_data() -> Trajectory {
    parse_trajectory(include_str!("../../../datasets/walker/train/000.csv"), "000.csv", 4).unwrap()
}

fn legs(spec: &ObjectSpec) -> Vec<Vec2<f64>> {
    spec.legs
        .iter()
        .map(|l| Vec2::new(l.position[0], l.position[1]))
        .collect()
}

/// The error of a result that must be one (the posteriors are not `Debug`).
fn refused<T>(r: Result<T, LearnError>) -> LearnError {
    match r {
        Ok(_) => panic!("accepted"),
        Err(e) => e,
    }
}

fn priors(spec: &ObjectSpec) -> [Prior; 7] {
    spec.priors.point_mass_wheel().unwrap()
}

#[test]
fn priors_built_in_code_are_checked_by_both_posteriors() {
    let spec = walker();
    let data = [walker_data()];
    let ts = transitions::<6>(&data, &legs(&spec), 2).unwrap();
    let fs = force_samples::<6>(&data, &legs(&spec), Smoother::DEFAULT).unwrap();
    type Break = fn(&mut Prior);
    let breaks: [(&str, Break); 6] = [
        ("priors.m.lower", |p| std::mem::swap(&mut p.lower, &mut p.upper)),
        ("priors.m.sd", |p| p.sd = 0.0),
        ("priors.m.mean", |p| p.mean = f64::NAN),
        // m is positive: a prior reaching zero would propose a massless walker.
        ("priors.m.lower", |p| p.lower = 0.0),
        // So narrow the chains would start at a non-finite density.
        ("priors.m.sd", |p| p.sd = 1e-300),
        ("priors.m.upper", |p| p.upper = p.lower + 4.0 * f64::EPSILON * p.lower),
    ];
    for (field, break_it) in breaks {
        let mut bad = priors(&spec);
        break_it(&mut bad[0]);
        let err = refused(Posterior::<PointMassWheel, 6, 7>::new(ts.clone(), bad));
        assert!(
            matches!(err, LearnError::Prior(_)) && err.to_string().contains(field),
            "{err}"
        );
        let err = refused(ForceErrorPosterior::<PointMassWheel, 6, 7>::new(fs.clone(), bad));
        assert!(err.to_string().contains(field), "{err}");
    }
    assert!(Posterior::<PointMassWheel, 6, 7>::new(ts, priors(&spec)).is_ok());
}

#[test]
fn a_trajectory_built_in_code_with_ragged_or_non_finite_samples_is_refused() {
    let spec = walker();
    let good = walker_data();
    let mut short_leg = good.clone();
    short_leg.leg.pop();
    let mut nan_pose = good.clone();
    nan_pose.pose[5][1] = f64::NAN;
    let mut nan_force = good.clone();
    nan_force.force[3][0] = f64::NAN;
    let mut backwards = good.clone();
    backwards.t[4] = backwards.t[2];
    for (bad, said) in [
        (short_leg, "`leg` has"),
        (nan_pose, "sample 5"),
        (nan_force, "sample 3"),
        (backwards, "must increase"),
    ] {
        let data = [bad];
        let p = priors(&spec).map(|p| p.mean);
        for err in [
            predict(ModelKind::PointMassWheel, &p, &legs(&spec), &data[0], 2.0, 2).err(),
            transitions::<6>(&data, &legs(&spec), 2).err(),
            force_samples::<6>(&data, &legs(&spec), Smoother::DEFAULT).err(),
        ] {
            let err = err.expect("refused").to_string();
            assert!(err.contains("000.csv") && err.contains(said), "{said}: {err}");
        }
    }
}

#[test]
fn a_trajectory_too_short_to_predict_one_step_is_refused_not_scored_zero() {
    let spec = walker();
    let p = priors(&spec).map(|p| p.mean);
    let cut = |n: usize| {
        let mut t = walker_data();
        t.t.truncate(n);
        t.leg.truncate(n);
        t.force.truncate(n);
        t.pose.truncate(n);
        t.robot_heading.truncate(n);
        t
    };
    // Three samples parse (a velocity and a transition) but leave sample 1
    // alone to predict, which would score an error of exactly 0.
    let err = predict(ModelKind::PointMassWheel, &p, &legs(&spec), &cut(3), 2.0, 2).unwrap_err();
    assert_eq!(
        err,
        LearnError::TooShort {
            origin: "000.csv".into(),
            samples: 3,
            needs: 4,
            purpose: "a prediction of one step",
        }
    );
    assert!(err.to_string().contains("000.csv: 3 samples"), "{err}");
    let four = predict(ModelKind::PointMassWheel, &p, &legs(&spec), &cut(4), 2.0, 2).unwrap();
    assert_eq!(four.open_loop.len(), 2, "samples 1 and 2: one predicted step");
}

#[test]
fn state_dimensions_no_model_has_and_non_finite_legs_or_rollouts_are_refused() {
    let spec = walker();
    let data = [walker_data()];
    let err = refused(force_samples::<4>(&data, &legs(&spec), Smoother::DEFAULT));
    assert!(err.to_string().contains("dimension 4"), "{err}");
    let err = refused(transitions::<4>(&data, &legs(&spec), 2));
    assert!(err.to_string().contains("dimension 4"), "{err}");
    let p = priors(&spec).map(|p| p.mean);
    let nan_legs = vec![Vec2::new(f64::NAN, 0.0); spec.legs.len()];
    let err = predict(ModelKind::PointMassWheel, &p, &nan_legs, &data[0], 2.0, 2).unwrap_err();
    assert!(err.to_string().contains("leg position"), "{err}");
    // Frictions inside their domain, beyond what the step resolves.
    let mut stiff = p;
    stiff[4] = 1e300;
    stiff[5] = 1e300;
    let err = predict(ModelKind::PointMassWheel, &stiff, &legs(&spec), &data[0], 2.0, 2).unwrap_err();
    assert!(err.to_string().contains("non-finite"), "{err}");
}

#[test]
fn the_ends_of_a_trajectory_have_one_sided_velocities_and_an_empty_one_no_states() {
    let t = walker_data();
    let n = t.len();
    let one_sided = |i: usize, j: usize| {
        let dt = t.t[j] - t.t[i];
        [0, 1, 2].map(|k| (t.pose[j][k] - t.pose[i][k]) / dt)
    };
    assert_eq!(t.velocity(0), one_sided(0, 1));
    assert_eq!(t.velocity(n - 1), one_sided(n - 2, n - 1));
    assert_eq!(t.velocity(5), one_sided(4, 6), "the central difference inside");
    let mut empty = t.clone();
    empty.t.clear();
    assert!(empty.state_range::<6>().is_empty());
    assert!(empty.state_range::<3>().is_empty());
}

#[test]
fn draws_too_large_to_summarize_are_refused_not_given_an_infinite_sd() {
    let err = diagnostics::summarize(&[vec![1e308, -1e308, 1e308, -1e308, 1e308, -1e308]]).unwrap_err();
    assert!(err.to_string().contains("overflows"), "{err}");
}

#[test]
fn warm_up_and_start_search_lengths_are_capped_before_any_work() {
    let spec = walker();
    let ts = transitions::<6>(&[walker_data()], &legs(&spec), 2).unwrap();
    let post = Posterior::<PointMassWheel, 6, 7>::new(ts, priors(&spec)).unwrap();
    for cfg in [
        SamplerConfig {
            tune: 1_000_000_000_000,
            ..SamplerConfig::default()
        },
        SamplerConfig {
            start_iterations: usize::MAX,
            ..SamplerConfig::default()
        },
    ] {
        let err = refused(sample(&post, &cfg));
        assert!(err.to_string().contains("MAX_ITERATIONS"), "{err}");
    }
}

#[test]
fn a_feedback_period_must_be_positive_and_substeps_bounded() {
    let spec = walker();
    let data = walker_data();
    let p = priors(&spec).map(|p| p.mean);
    for period in [0.0, -1.0, f64::NAN] {
        let err = predict(ModelKind::PointMassWheel, &p, &legs(&spec), &data, period, 2).unwrap_err();
        assert!(err.to_string().contains("feedback period"), "{period}: {err}");
    }
    // No feedback at all is an infinite period: the feedback rollout is the open loop.
    let open = predict(ModelKind::PointMassWheel, &p, &legs(&spec), &data, f64::INFINITY, 2).unwrap();
    assert_eq!(open.feedback, open.open_loop);
    let too_many = StepConfig::MAX_SUBSTEPS + 1;
    let err = predict(ModelKind::PointMassWheel, &p, &legs(&spec), &data, 2.0, too_many).unwrap_err();
    assert!(err.to_string().contains("substeps"), "{err}");
    assert!(Integrator::new(u32::MAX, 3).is_err());
    assert!(Integrator::new(StepConfig::MAX_SUBSTEPS / 3, 3).is_ok());
    assert!(StepConfig::new(0.1, too_many).is_err());
}

#[test]
fn more_chains_than_max_chains_are_refused_before_any_allocation() {
    let spec = walker();
    let ts = transitions::<6>(&[walker_data()], &legs(&spec), 2).unwrap();
    let post = Posterior::<PointMassWheel, 6, 7>::new(ts, priors(&spec)).unwrap();
    for chains in [MAX_CHAINS + 1, usize::MAX] {
        let cfg = SamplerConfig {
            chains,
            ..SamplerConfig::default()
        };
        let err = sample(&post, &cfg).unwrap_err();
        assert!(err.to_string().contains("chains"), "{err}");
    }
}

#[test]
fn the_unchecked_diagnostics_give_nan_for_nothing_to_measure() {
    assert!(diagnostics::rhat_basic(&[]).is_nan());
    assert!(diagnostics::rhat_basic(&[vec![1.0]]).is_nan());
    assert!(diagnostics::ess_raw(&[]).is_nan());
    assert!(diagnostics::ess_raw(&[vec![1.0, 2.0, 3.0], vec![1.0]]).is_nan());
    assert!(diagnostics::quantile_sorted(&[], 0.5).is_nan());
    assert!(diagnostics::quantile_sorted(&[1.0, 2.0], 1.5).is_nan());
    assert_eq!(diagnostics::quantile_sorted(&[1.0, 2.0], 0.5), 1.5);
}

#[test]
fn an_object_whose_legs_are_unusable_is_named_before_any_sampling() {
    // A NaN leg came out as "the log density at the initial point is not
    // finite", naming neither the leg nor the object.
    let mut spec = walker();
    spec.legs[2].position = [f64::NAN, 0.0];
    let data = [walker_data()];
    for err in [
        refused(caster_learner::force_error_posterior(
            ModelKind::PointMassWheel,
            &spec,
            &data,
            Smoother::DEFAULT,
        )),
        refused(caster_learner::posterior(ModelKind::PointMassWheel, &spec, &data, 2)),
    ] {
        assert!(
            matches!(err, LearnError::Object(_)) && err.to_string().contains("legs[2]"),
            "{err}"
        );
    }
    // Priors for the learned family alone are enough: the geometry is what
    // the posteriors check, not the other families' priors.
    let mut one_family = walker();
    one_family.priors.two_wheel.clear();
    one_family.priors.friction_only.clear();
    assert!(one_family.validate().is_err());
    assert!(one_family.validate_geometry().is_ok());
    assert!(
        caster_learner::force_error_posterior(ModelKind::PointMassWheel, &one_family, &data, Smoother::DEFAULT).is_ok()
    );
}

#[test]
fn a_trajectory_parsed_for_more_legs_than_the_object_has_is_refused_at_its_first_such_row() {
    // Parsed as if the object had 4 legs, used with one that has 3: the first
    // row holding leg 3 is named, not the first smoothing window's centre.
    // Trial 3 grasps leg 3 (trial i takes leg i mod 4, docs/datasets.md).
    let text = include_str!("../../../datasets/walker/train/003.csv");
    let row = text
        .lines()
        .skip(1)
        .position(|l| l.split(',').nth(1) == Some("3"))
        .expect("trial 3 holds leg 3");
    let mut spec = walker();
    spec.legs.truncate(3);
    let data = [parse_trajectory(text, "003.csv", 4).unwrap()];
    let err = refused(force_samples::<6>(&data, &legs(&spec), Smoother::DEFAULT));
    assert!(
        matches!(err, LearnError::Data { line, .. } if line == row + 2) && err.to_string().contains("legs 0 to 2"),
        "{err}"
    );
}
