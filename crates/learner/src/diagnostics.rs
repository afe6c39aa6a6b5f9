//! ArviZ-equivalent posterior summaries: rank-normalized split R̂ (with its folded version), bulk and tail ESS by
//! Geyer's initial monotone sequence, MCSE of the mean, the 94% HDI, and E-BFMI (Vehtari et al. 2021).
//!
//! Every function takes one quantity's draws as chains × draws, all chains the same length.

use crate::error::LearnError;
use statrs::distribution::{ContinuousCDF, Normal};

/// The summary of one quantity, as `arviz.summary` reports it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// Mean over all draws.
    pub mean: f64,
    /// Standard deviation over all draws (ddof 1).
    pub sd: f64,
    /// Lower end of the 94% highest-density interval.
    pub hdi_3: f64,
    /// Upper end of the 94% highest-density interval.
    pub hdi_97: f64,
    /// Monte Carlo standard error of the mean.
    pub mcse_mean: f64,
    /// Bulk effective sample size.
    pub ess_bulk: f64,
    /// Tail effective sample size.
    pub ess_tail: f64,
    /// The larger of rank-normalized split R̂ and its folded version.
    pub r_hat: f64,
}

fn check(chains: &[Vec<f64>]) -> Result<usize, LearnError> {
    let n = chains.first().map_or(0, Vec::len);
    if chains.is_empty() || n < 4 {
        return Err(LearnError::Diagnostics(format!(
            "need at least one chain of 4 draws, got {} chains of {n}",
            chains.len()
        )));
    }
    if chains.iter().any(|c| c.len() != n) {
        return Err(LearnError::Diagnostics("chains differ in length".into()));
    }
    if chains.iter().flatten().any(|v| !v.is_finite()) {
        return Err(LearnError::Diagnostics("a draw is not finite".into()));
    }
    Ok(n)
}

/// Each chain cut into its first and last halves (the middle draw of an odd chain is dropped), as ArviZ does.
pub fn split_chains(chains: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let mut out = Vec::with_capacity(2 * chains.len());
    for c in chains {
        let half = c.len() / 2;
        out.push(c[..half].to_vec());
        out.push(c[c.len() - half..].to_vec());
    }
    out
}

/// Ranks of all draws pooled (ties get their average rank), mapped through the normal quantile
/// Φ⁻¹((r − 3/8)/(S + 1/4)).
pub fn rank_normalize(chains: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let flat: Vec<f64> = chains.iter().flatten().copied().collect();
    let s = flat.len();
    let mut order: Vec<usize> = (0..s).collect();
    order.sort_by(|&a, &b| flat[a].total_cmp(&flat[b]));
    let mut ranks = vec![0.0; s];
    let mut i = 0;
    while i < s {
        let mut j = i;
        while j + 1 < s && flat[order[j + 1]] == flat[order[i]] {
            j += 1;
        }
        let avg = (i + j) as f64 / 2.0 + 1.0;
        for k in i..=j {
            ranks[order[k]] = avg;
        }
        i = j + 1;
    }
    let normal = Normal::standard();
    let mut it = ranks
        .into_iter()
        .map(|r| normal.inverse_cdf((r - 0.375) / (s as f64 + 0.25)));
    chains
        .iter()
        .map(|c| c.iter().map(|_| it.next().unwrap_or(0.0)).collect())
        .collect()
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn var(x: &[f64]) -> f64 {
    let m = mean(x);
    x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() as f64 - 1.0)
}

/// The classic potential scale reduction of (already split or transformed) chains.
///
/// NaN, as ArviZ gives, for no chains or chains of fewer than two draws,
/// whose variances do not exist (the checked entry point is [`rhat`]).
pub fn rhat_basic(chains: &[Vec<f64>]) -> f64 {
    if chains.is_empty() || chains.iter().any(|c| c.len() < 2) {
        return f64::NAN;
    }
    let n = chains[0].len() as f64;
    let means: Vec<f64> = chains.iter().map(|c| mean(c)).collect();
    let within = chains.iter().map(|c| var(c)).sum::<f64>() / chains.len() as f64;
    let between = n * var(&means);
    if within == 0.0 {
        // Constant chains: nothing to compare, so no convergence to report (NaN, as
        // ArviZ), where 1.0 read as converged.
        return if between == 0.0 { f64::NAN } else { f64::INFINITY };
    }
    ((between / within + n - 1.0) / n).sqrt()
}

/// R̂: the larger of the rank-normalized split R̂ of the draws and of their
/// distances from the median (the folded version, sensitive to unequal spreads).
pub fn rhat(chains: &[Vec<f64>]) -> Result<f64, LearnError> {
    check(chains)?;
    let mut flat: Vec<f64> = chains.iter().flatten().copied().collect();
    let med = quantile_sorted(
        {
            flat.sort_by(f64::total_cmp);
            &flat
        },
        0.5,
    );
    let folded: Vec<Vec<f64>> = chains
        .iter()
        .map(|c| c.iter().map(|v| (v - med).abs()).collect())
        .collect();
    let bulk = rhat_basic(&rank_normalize(&split_chains(chains)));
    let tail = rhat_basic(&rank_normalize(&split_chains(&folded)));
    Ok(bulk.max(tail))
}

/// The biased autocovariance of one chain at lag `t`: (1/n) Σ (x_i − x̄)(x_{i+t} − x̄).
fn autocov(x: &[f64], m: f64, t: usize) -> f64 {
    let n = x.len();
    let mut s = 0.0;
    for i in 0..n - t {
        s += (x[i] - m) * (x[i + t] - m);
    }
    s / n as f64
}

/// The effective sample size of chains as they are (no splitting or
/// normalization): Geyer's initial positive then initial monotone sequence
/// over the multi-chain autocorrelation, exactly ArviZ's `_ess`.
///
/// NaN for no chains, chains of fewer than two draws or of unequal lengths
/// (the checked entry points are [`ess_bulk`] and [`ess_tail`]).
pub fn ess_raw(chains: &[Vec<f64>]) -> f64 {
    if chains.is_empty() || chains.iter().any(|c| c.len() < 2 || c.len() != chains[0].len()) {
        return f64::NAN;
    }
    let m = chains.len();
    let n = chains[0].len();
    let means: Vec<f64> = chains.iter().map(|c| mean(c)).collect();
    // Autocovariances are computed lag by lag as the sequence needs them.
    let acov_mean =
        |t: usize| -> f64 { chains.iter().zip(&means).map(|(c, &mu)| autocov(c, mu, t)).sum::<f64>() / m as f64 };
    let nf = n as f64;
    let mean_var = acov_mean(0) * nf / (nf - 1.0);
    let mut var_plus = mean_var * (nf - 1.0) / nf;
    if m > 1 {
        var_plus += var(&means);
    }
    if var_plus <= 0.0 || !var_plus.is_finite() {
        // A constant quantity: every draw is the same, nothing to estimate.
        return f64::NAN;
    }
    let rho = |t: usize| 1.0 - (mean_var - acov_mean(t)) / var_plus;
    let mut rho_hat = vec![0.0; n];
    rho_hat[0] = 1.0;
    let mut rho_even = 1.0;
    let mut rho_odd = rho(1);
    rho_hat[1] = rho_odd;
    let mut t = 1;
    while t + 3 < n && rho_even + rho_odd > 0.0 {
        rho_even = rho(t + 1);
        rho_odd = rho(t + 2);
        if rho_even + rho_odd >= 0.0 {
            rho_hat[t + 1] = rho_even;
            rho_hat[t + 2] = rho_odd;
        }
        t += 2;
    }
    let max_t = t.saturating_sub(2);
    if rho_even > 0.0 && max_t + 1 < n {
        rho_hat[max_t + 1] = rho_even;
    }
    // Initial monotone sequence: pair sums must not increase.
    let mut t = 1;
    while t + 2 <= max_t {
        if rho_hat[t + 1] + rho_hat[t + 2] > rho_hat[t - 1] + rho_hat[t] {
            rho_hat[t + 1] = (rho_hat[t - 1] + rho_hat[t]) / 2.0;
            rho_hat[t + 2] = rho_hat[t + 1];
        }
        t += 2;
    }
    let total = (m * n) as f64;
    let mut tau = -1.0 + 2.0 * rho_hat[..=max_t].iter().sum::<f64>();
    if max_t + 1 < n {
        tau += rho_hat[max_t + 1];
    }
    tau = tau.max(1.0 / total.log10());
    total / tau
}

/// Bulk ESS: of the rank-normalized split chains.
pub fn ess_bulk(chains: &[Vec<f64>]) -> Result<f64, LearnError> {
    check(chains)?;
    Ok(ess_raw(&rank_normalize(&split_chains(chains))))
}

/// Tail ESS: the smaller of the split-chain ESS of the indicators of the
/// draws being below the 5% and below the 95% quantile.
pub fn ess_tail(chains: &[Vec<f64>]) -> Result<f64, LearnError> {
    check(chains)?;
    let mut flat: Vec<f64> = chains.iter().flatten().copied().collect();
    flat.sort_by(f64::total_cmp);
    let (q05, q95) = (quantile_sorted(&flat, 0.05), quantile_sorted(&flat, 0.95));
    let indicator = |q: f64| -> Vec<Vec<f64>> {
        chains
            .iter()
            .map(|c| c.iter().map(|&v| f64::from(u8::from(v <= q))).collect())
            .collect()
    };
    let lo = ess_raw(&split_chains(&indicator(q05)));
    let hi = ess_raw(&split_chains(&indicator(q95)));
    Ok(lo.min(hi))
}

/// MCSE of the mean: sd / √ESS_mean, with ESS_mean of the split (not normalized) chains.
pub fn mcse_mean(chains: &[Vec<f64>]) -> Result<f64, LearnError> {
    check(chains)?;
    let flat: Vec<f64> = chains.iter().flatten().copied().collect();
    Ok(var(&flat).sqrt() / ess_raw(&split_chains(chains)).sqrt())
}

/// The linear-interpolation quantile (NumPy's default) of sorted values.
/// NaN for no values or a `q` outside [0, 1].
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() || !(0.0..=1.0).contains(&q) {
        return f64::NAN;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (pos - lo as f64) * (sorted[hi] - sorted[lo])
}

/// The narrowest interval holding a fraction `prob` of the pooled draws (ArviZ's unimodal HDI).
pub fn hdi(chains: &[Vec<f64>], prob: f64) -> Result<(f64, f64), LearnError> {
    check(chains)?;
    if !(prob > 0.0 && prob < 1.0) {
        return Err(LearnError::Diagnostics(format!(
            "HDI probability {prob} is not in (0, 1)"
        )));
    }
    let mut flat: Vec<f64> = chains.iter().flatten().copied().collect();
    flat.sort_by(f64::total_cmp);
    let n = flat.len();
    let inc = (prob * n as f64).floor() as usize;
    let intervals = n - inc;
    let mut best = 0;
    for i in 1..intervals {
        if flat[i + inc] - flat[i] < flat[best + inc] - flat[best] {
            best = i;
        }
    }
    Ok((flat[best], flat[best + inc.min(n - 1 - best)]))
}

/// E-BFMI of one chain's energies: Σ (E_i − E_{i−1})² / Σ (E_i − Ē)². Below about 0.3 the momentum resampling
/// explores the energy poorly.
pub fn ebfmi(energy: &[f64]) -> f64 {
    if energy.len() < 2 {
        return f64::NAN;
    }
    let m = mean(energy);
    let num: f64 = energy.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum();
    let den: f64 = energy.iter().map(|e| (e - m).powi(2)).sum();
    num / den
}

/// Every column of `arviz.summary` for one quantity.
pub fn summarize(chains: &[Vec<f64>]) -> Result<Summary, LearnError> {
    check(chains)?;
    let flat: Vec<f64> = chains.iter().flatten().copied().collect();
    let (hdi_3, hdi_97) = hdi(chains, 0.94)?;
    let (mean, sd) = (mean(&flat), var(&flat).sqrt());
    // Finite draws near ±f64::MAX overflow the sums (a spread of 1e308 has
    // an infinite variance, and its mean loses every digit).
    if !(mean.is_finite() && sd.is_finite()) {
        return Err(LearnError::Diagnostics(format!(
            "the draws' mean {mean} or sd {sd} overflows: draws this large are no posterior"
        )));
    }
    Ok(Summary {
        mean,
        sd,
        hdi_3,
        hdi_97,
        mcse_mean: mcse_mean(chains)?,
        ess_bulk: ess_bulk(chains)?,
        ess_tail: ess_tail(chains)?,
        r_hat: rhat(chains)?,
    })
}

/// The end of its support a marginal posterior is piled against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bound {
    /// The lower end.
    Lower,
    /// The upper end.
    Upper,
}

impl Bound {
    /// `lower` or `upper`, as summary.json writes it.
    pub fn name(self) -> &'static str {
        match self {
            Bound::Lower => "lower",
            Bound::Upper => "upper",
        }
    }
}

/// How near an end of the support, as a fraction of its own width, the
/// 94% HDI may come before [`at_bound`] calls the posterior piled against it.
pub const BOUND_FRACTION: f64 = 0.01;

/// Whether a marginal posterior is piled against a finite end of its
/// support `(lower, upper)`: its 94% HDI `(hdi_3, hdi_97)` comes nearer
/// that end than [`BOUND_FRACTION`] of the HDI's width.
///
/// A posterior whose density is highest at a bound has an HDI that starts at
/// the draw nearest the bound, a vanishing fraction of its width away; one
/// whose mass lies inside keeps a gap of the order of its width. The
/// test is relative to the HDI, not to the prior's range, so it works for
/// one-sided supports (a noise scale on (0, ∞)) and tells a parameter the
/// data pin to a truncation (the fit wants a value the prior forbids: widen
/// the prior, or read it as model error) from one that is merely near it.
/// Of two ends within reach, the nearer.
pub fn at_bound(hdi: (f64, f64), support: (f64, f64)) -> Option<Bound> {
    let (lo, hi) = hdi;
    let (lower, upper) = support;
    let reach = BOUND_FRACTION * (hi - lo);
    let gap_lower = lo - lower;
    let gap_upper = upper - hi;
    let near_lower = lower.is_finite() && gap_lower <= reach;
    let near_upper = upper.is_finite() && gap_upper <= reach;
    match (near_lower, near_upper) {
        (true, true) if gap_upper < gap_lower => Some(Bound::Upper),
        (true, _) => Some(Bound::Lower),
        (false, true) => Some(Bound::Upper),
        (false, false) => None,
    }
}
