//! The log density's exact gradient against central differences, the transforms, and seeded, thread-independent sampling.

use caster_learner::{Interval, LearnError, SamplerConfig, Trajectory, parse_trajectory, posterior, sample};
use caster_model::{ModelKind, ObjectSpec};

fn walker() -> ObjectSpec {
    caster_scenario::parse_object(include_str!("../../../scenarios/objects/walker.toml"), "walker.toml").unwrap()
}

fn data() -> Vec<Trajectory> {
    [
        include_str!("../../../datasets/walker/train/000.csv"),
        include_str!("../../../datasets/walker/train/001.csv"),
    ]
    .iter()
    .enumerate()
    .map(|(i, t)| parse_trajectory(t, &format!("{i}.csv"), 4).unwrap())
    .collect()
}

#[test]
fn gradient_matches_central_differences_for_every_model() {
    let spec = walker();
    let data = data();
    for kind in ModelKind::ALL {
        let d = posterior(kind, &spec, &data, 2).unwrap();
        let mut z = d.initial_point();
        for (k, v) in z.iter_mut().enumerate() {
            *v += 0.1 * ((k as f64) * 1.7).sin();
        }
        let mut g = vec![0.0; d.dim()];
        let lp = d.log_density(&z, &mut g).unwrap();
        assert!(lp.is_finite());
        let mut scratch = vec![0.0; d.dim()];
        for k in 0..d.dim() {
            let h = 1e-6;
            let (mut a, mut b) = (z.clone(), z.clone());
            a[k] += h;
            b[k] -= h;
            let fd = (d.log_density(&a, &mut scratch).unwrap() - d.log_density(&b, &mut scratch).unwrap()) / (2.0 * h);
            let tol = 1e-5 * (1.0 + fd.abs().max(g[k].abs()));
            assert!(
                (fd - g[k]).abs() < tol.max(1e-3),
                "{kind:?} {}: exact {} vs fd {fd}",
                d.names()[k],
                g[k]
            );
        }
    }
}

#[test]
fn interval_transform_round_trips_and_its_jacobian_is_exact() {
    let b = Interval {
        lower: 0.5,
        upper: 15.0,
    };
    for z in [-30.0, -3.0, 0.0, 2.5, 30.0] {
        let theta = b.forward(z);
        assert!((b.lower..=b.upper).contains(&theta));
        if z.abs() < 10.0 {
            assert!((b.inverse(theta) - z).abs() < 1e-9);
        }
        let (d, log_d, dlog) = b.jacobian(z);
        let h = 1e-6;
        assert!((d - (b.forward(z + h) - b.forward(z - h)) / (2.0 * h)).abs() < 1e-6 * (1.0 + d));
        if z.abs() < 10.0 {
            assert!((log_d - d.ln()).abs() < 1e-9);
            let fd = (b.jacobian(z + h).1 - b.jacobian(z - h).1) / (2.0 * h);
            assert!((dlog - fd).abs() < 1e-6);
        }
    }
}

#[test]
fn same_seed_same_draws_on_any_number_of_threads() {
    let spec = walker();
    let data = data();
    let d = posterior(ModelKind::FrictionOnly, &spec, &data, 1).unwrap();
    let cfg = SamplerConfig {
        chains: 3,
        tune: 50,
        draws: 20,
        seed: 5,
        threads: 1,
        ..SamplerConfig::default()
    };
    let one = sample(d.as_ref(), &cfg).unwrap();
    let three = sample(d.as_ref(), &SamplerConfig { threads: 3, ..cfg }).unwrap();
    assert_eq!(one, three);
    let other = sample(d.as_ref(), &SamplerConfig { seed: 6, ..cfg }).unwrap();
    assert_ne!(one.chains[0].draws, other.chains[0].draws);
    assert_eq!(one.names.len(), 8);
    assert!(one.chains.iter().all(|c| c.draws.len() == 20 && c.energy.len() == 20));
}

#[test]
fn bad_settings_are_errors_not_panics() {
    let spec = walker();
    let d = posterior(ModelKind::FrictionOnly, &spec, &data(), 1).unwrap();
    let chains = SamplerConfig::default().chains as u64;
    let value_bytes = chains * d.dim() as u64 * 8;
    let under_values_alone = (caster_learner::MAX_DRAW_BYTES / value_bytes) as usize;
    assert!(under_values_alone as u64 * chains * caster_learner::draw_bytes(d.dim()) > caster_learner::MAX_DRAW_BYTES);
    assert_eq!(
        caster_learner::draw_bytes(d.dim() + 1) - caster_learner::draw_bytes(d.dim()),
        8
    );
    let bad = [
        SamplerConfig {
            chains: 0,
            ..SamplerConfig::default()
        },
        SamplerConfig {
            target_accept: 1.0,
            ..SamplerConfig::default()
        },
        SamplerConfig {
            target_accept: f64::NAN,
            ..SamplerConfig::default()
        },
        SamplerConfig {
            max_depth: 0,
            ..SamplerConfig::default()
        },
        SamplerConfig {
            tune: 0,
            ..SamplerConfig::default()
        },
        SamplerConfig {
            tune: caster_learner::MIN_TUNE - 1,
            ..SamplerConfig::default()
        },
        SamplerConfig {
            threads: 0,
            ..SamplerConfig::default()
        },
        // More draws than MAX_DRAW_BYTES holds, refused before allocating.
        SamplerConfig {
            draws: 1_000_000_000_000,
            ..SamplerConfig::default()
        },
        // Draws whose values alone fit, but not with each draw's vector
        // header and statistics: what the memory really holds.
        SamplerConfig {
            draws: under_values_alone,
            ..SamplerConfig::default()
        },
    ];
    for cfg in bad {
        assert!(
            matches!(sample(d.as_ref(), &cfg), Err(LearnError::Settings(_))),
            "{cfg:?} was accepted"
        );
    }
}

#[test]
fn every_quantity_has_its_support_in_names_order() {
    let spec = walker();
    for kind in ModelKind::ALL {
        let post = posterior(kind, &spec, &data(), 1).unwrap();
        let (names, support) = (post.names(), post.support());
        assert_eq!(names.len(), support.len(), "{kind:?}");
        let priors = spec.priors.of(kind).unwrap();
        for (k, p) in priors.iter().enumerate() {
            assert_eq!(support[k], (p.lower, p.upper), "{kind:?} {}", names[k]);
        }
        // The innovation gains on (0, 1), the noise scales on (0, ∞).
        for (name, s) in names.iter().zip(&support).skip(priors.len()) {
            let want = if name.starts_with("k_") {
                (0.0, 1.0)
            } else {
                (0.0, f64::INFINITY)
            };
            assert_eq!(*s, want, "{kind:?} {name}");
        }
    }
}
