//! The diagnostics against known cases: iid normal, AR(1) with known ρ, constant and shifted chains; HDI, E-BFMI, and the bound test
//! on draws of analytic distributions.

use caster_learner::{Bound, at_bound, ebfmi, ess_bulk, ess_tail, hdi, mcse_mean, rhat};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use statrs::distribution::{ContinuousCDF, Exp, Normal};

fn normal_chains(chains: usize, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..chains)
        .map(|_| (0..n).map(|_| StandardNormal.sample(&mut rng)).collect())
        .collect()
}

fn ar1_chains(chains: usize, n: usize, rho: f64, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sd = (1.0 - rho * rho).sqrt();
    (0..chains)
        .map(|_| {
            let mut x: f64 = StandardNormal.sample(&mut rng);
            (0..n)
                .map(|_| {
                    let e: f64 = StandardNormal.sample(&mut rng);
                    x = rho * x + sd * e;
                    x
                })
                .collect()
        })
        .collect()
}

#[test]
fn iid_normal_draws_have_rhat_one_and_ess_near_n() {
    let c = normal_chains(4, 2000, 1);
    let n = 8000.0;
    let r = rhat(&c).unwrap();
    assert!((r - 1.0).abs() < 0.01, "r_hat {r}");
    let bulk = ess_bulk(&c).unwrap();
    let tail = ess_tail(&c).unwrap();
    assert!((bulk / n - 1.0).abs() < 0.1, "ess_bulk {bulk}");
    assert!((tail / n - 1.0).abs() < 0.1, "ess_tail {tail}");
    // The MCSE of the mean of iid unit normals is 1/√N.
    let mcse = mcse_mean(&c).unwrap();
    assert!((mcse * n.sqrt() - 1.0).abs() < 0.1, "mcse {mcse}");
}

#[test]
fn ar1_chain_ess_matches_theory() {
    for rho in [0.5, 0.9] {
        let c = ar1_chains(4, 5000, rho, 2);
        let expected = 20000.0 * (1.0 - rho) / (1.0 + rho);
        let bulk = ess_bulk(&c).unwrap();
        assert!(
            (bulk / expected - 1.0).abs() < 0.15,
            "rho {rho}: ess_bulk {bulk}, theory {expected}"
        );
        assert!(rhat(&c).unwrap() < 1.01);
    }
}

#[test]
fn constant_chains_report_no_convergence_and_no_sample_size() {
    // Chains that never moved: ArviZ gives NaN for both, where R̂ = 1 would read as converged.
    let c = vec![vec![2.5; 100]; 4];
    assert!(rhat(&c).unwrap().is_nan());
    assert!(ess_bulk(&c).unwrap().is_nan());
}

#[test]
fn shifted_chains_have_large_rhat() {
    let mut c = normal_chains(4, 1000, 3);
    for v in c[0].iter_mut() {
        *v += 1.0;
    }
    let r = rhat(&c).unwrap();
    assert!(r > 1.1, "r_hat {r}");
}

#[test]
fn chains_with_unequal_spread_are_caught_by_the_folded_rhat() {
    let mut c = normal_chains(4, 2000, 4);
    for v in c[0].iter_mut() {
        *v *= 3.0;
    }
    assert!(rhat(&c).unwrap() > 1.01);
}

#[test]
fn hdi_of_a_normal_is_its_central_interval() {
    let c = normal_chains(4, 25000, 5);
    let (lo, hi) = hdi(&c, 0.94).unwrap();
    // Φ⁻¹(0.97) = 1.8808; the narrowest 94% interval is ±1.8808. Its ends
    // wander with sampling noise (the width is flat near the optimum), its
    // width much less.
    assert!(((hi - lo) / (2.0 * 1.8808) - 1.0).abs() < 0.01, "({lo}, {hi})");
    assert!((lo + hi).abs() < 0.15, "({lo}, {hi})");
}

#[test]
fn ebfmi_is_about_two_for_independent_energies_and_small_for_a_sticky_chain() {
    let iid = &normal_chains(1, 5000, 6)[0];
    let e = ebfmi(iid);
    assert!((e - 2.0).abs() < 0.1, "{e}");
    let sticky = &ar1_chains(1, 5000, 0.95, 7)[0];
    assert!(ebfmi(sticky) < 0.2);
}

#[test]
fn too_few_or_non_finite_draws_are_errors() {
    assert!(rhat(&[vec![1.0, 2.0]]).is_err());
    assert!(ess_bulk(&[vec![1.0, f64::NAN, 2.0, 3.0, 4.0]]).is_err());
    assert!(hdi(&[vec![1.0, 2.0, 3.0, 4.0], vec![1.0]], 0.9).is_err());
}

/// Four chains of draws at evenly spaced quantiles of `inverse_cdf`: an
/// exact, seed-free stand-in for a posterior sample.
fn quantile_chains(inverse_cdf: impl Fn(f64) -> f64) -> Vec<Vec<f64>> {
    let n = 4000;
    (0..4)
        .map(|c| {
            (0..n)
                .map(|i| inverse_cdf(((i * 4 + c) as f64 + 0.5) / (4 * n) as f64))
                .collect()
        })
        .collect()
}

#[test]
fn a_posterior_piled_against_a_finite_bound_is_found_and_one_inside_is_not() {
    let exp = Exp::new(1.0).unwrap();
    let normal = Normal::new(0.0, 1.0).unwrap();
    let hdi94 = |c: &[Vec<f64>]| hdi(c, 0.94).unwrap();
    // An exponential's density is highest at 0: its HDI starts there.
    let e = hdi94(&quantile_chains(|q| exp.inverse_cdf(q)));
    assert!(e.0 < 1e-3 && (e.1 + 0.06f64.ln()).abs() < 0.01, "{e:?}");
    assert_eq!(at_bound(e, (0.0, f64::INFINITY)), Some(Bound::Lower));
    assert_eq!(at_bound((-e.1, -e.0), (f64::NEG_INFINITY, 0.0)), Some(Bound::Upper));
    // The same draws with no finite end to be piled against.
    assert_eq!(at_bound(e, (f64::NEG_INFINITY, f64::INFINITY)), None);
    // A half-normal, the shape of a noise scale the data cannot tell from 0.
    let half = hdi94(&quantile_chains(|q| normal.inverse_cdf(0.5 + q / 2.0)));
    assert_eq!(at_bound(half, (0.0, 5.0)), Some(Bound::Lower));
    // A normal 4 sd inside its truncation: its HDI keeps about 2 sd off.
    let inside = hdi94(&quantile_chains(|q| 4.0 + normal.inverse_cdf(q)));
    assert!((inside.0 - (4.0 - 1.881)).abs() < 0.01, "{inside:?}");
    assert_eq!(at_bound(inside, (0.0, 8.0)), None);
    // Nearer than 1 % of the HDI's width, and just farther.
    assert_eq!(at_bound((0.009, 1.009), (0.0, 2.0)), Some(Bound::Lower));
    assert_eq!(at_bound((0.011, 1.011), (0.0, 2.0)), None);
    // An HDI filling its support names the nearer end.
    assert_eq!(at_bound((0.002, 0.999), (0.0, 1.0)), Some(Bound::Upper));
}
