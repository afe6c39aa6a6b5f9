//! NUTS through the sum-and-split pair transform recovers two truncated-normal priors' analytic means and spreads: the transform's Jacobian composes with the sampler into the right distribution.

use caster_learner::{DensityError, LogDensity, ParamTransform, SamplerConfig, sample};
use caster_model::Prior;
use statrs::distribution::{Continuous, ContinuousCDF, Normal};

/// The priors alone, with the first two parameters paired, as the two-wheel
/// model pairs its axle frictions.
struct PriorOnly {
    priors: [Prior; 3],
    transform: ParamTransform<3>,
}

impl LogDensity for PriorOnly {
    fn dim(&self) -> usize {
        3
    }
    fn names(&self) -> Vec<String> {
        vec!["a".into(), "b".into(), "c".into()]
    }
    fn log_density(&self, z: &[f64], grad: &mut [f64]) -> Result<f64, DensityError> {
        let phi = self.transform.forward(z);
        let mut lp = 0.0;
        let mut dphi = [0.0; 3];
        for k in 0..3 {
            let p = &self.priors[k];
            let d = phi[k] - p.mean;
            lp -= 0.5 * d * d / (p.sd * p.sd);
            dphi[k] = -d / (p.sd * p.sd);
        }
        Ok(lp + self.transform.chain(z, &dphi, grad))
    }
    fn constrain(&self, z: &[f64]) -> Vec<f64> {
        self.transform.forward(z).to_vec()
    }
    fn initial_point(&self) -> Vec<f64> {
        self.transform.start(&self.priors)
    }
}

/// Mean and sd of N(μ, σ) truncated to (l, u).
fn truncated_moments(p: &Prior) -> (f64, f64) {
    let n = Normal::standard();
    let (a, b) = ((p.lower - p.mean) / p.sd, (p.upper - p.mean) / p.sd);
    let z = n.cdf(b) - n.cdf(a);
    let (pa, pb) = (n.pdf(a), n.pdf(b));
    let mean = p.mean + p.sd * (pa - pb) / z;
    let var = p.sd * p.sd * (1.0 + (a * pa - b * pb) / z - ((pa - pb) / z).powi(2));
    (mean, var.sqrt())
}

#[test]
fn sampling_through_the_pair_transform_recovers_truncated_normal_priors() {
    // The gray chair's axle-friction priors, N(8, 8) on (0, 200), one of
    // them shifted so the pair is not symmetric, and a plain parameter.
    let priors = [
        Prior {
            mean: 8.0,
            sd: 8.0,
            lower: 0.0,
            upper: 200.0,
        },
        Prior {
            mean: 3.0,
            sd: 6.0,
            lower: 0.0,
            upper: 200.0,
        },
        Prior {
            mean: 0.2,
            sd: 0.05,
            lower: 0.02,
            upper: 0.25,
        },
    ];
    let density = PriorOnly {
        priors,
        transform: ParamTransform::new(&priors, &[(0, 1)]),
    };
    let cfg = SamplerConfig {
        chains: 2,
        tune: 500,
        draws: 4000,
        seed: 7,
        ..SamplerConfig::default()
    };
    let samples = sample(&density, &cfg).unwrap();
    assert_eq!(samples.divergences(), 0);
    let n = samples.total_draws() as f64;
    for (k, p) in priors.iter().enumerate() {
        let draws: Vec<f64> = samples.column(k).concat();
        let mean = draws.iter().sum::<f64>() / n;
        let sd = (draws.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let (m, s) = truncated_moments(p);
        // Monte Carlo error of the mean is about s/√ESS, ESS a few thousand.
        assert!(
            (mean - m).abs() < 0.06 * s,
            "parameter {k}: mean {mean} vs {m} (sd {s})"
        );
        assert!((sd - s).abs() < 0.06 * s, "parameter {k}: sd {sd} vs {s}");
    }
}

/// `ParamTransform::new` drops a pair that is out of range or reuses an
/// index; every pair a model declares must survive that, or its sampler
/// would silently walk the ridge again.
#[test]
fn every_models_declared_pairs_are_used() {
    use caster_model::{Dynamics, FrictionOnly, PointMassWheel, TwoWheel};
    fn kept<M: Dynamics<NX, NP>, const NX: usize, const NP: usize>() -> bool {
        let priors = [Prior {
            mean: 1.0,
            sd: 1.0,
            lower: 0.0,
            upper: 2.0,
        }; NP];
        ParamTransform::new(&priors, M::SUMMED_PAIRS).pairs() == M::SUMMED_PAIRS
    }
    assert!(kept::<PointMassWheel, 6, 7>());
    assert!(kept::<TwoWheel, 6, 11>());
    assert!(kept::<FrictionOnly, 3, 6>());
    assert_eq!(<TwoWheel as Dynamics<6, 11>>::SUMMED_PAIRS.len(), 1);
}
