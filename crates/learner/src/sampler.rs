//! NUTS sampling of a [`LogDensity`] with nuts-rs: seeded, jittered starts, chains in parallel, per-draw sampler statistics.

use crate::density::{DensityError, LogDensity};
use crate::error::LearnError;
use nuts_rs::rand::SeedableRng;
use nuts_rs::rand::rngs::ChaCha8Rng;
use nuts_rs::{
    Chain, CpuLogpFunc, CpuMath, CpuMathError, DiagNutsSettings, HasDims, LogpError, LowRankNutsSettings, Math,
    Settings,
};
use std::collections::HashMap;

/// The fewest warm-up iterations [`sample`] accepts. With none, nuts-rs never adapts the
/// step size, and on the walker every draw of a chain was its start.
pub const MIN_TUNE: usize = 10;

/// The most warm-up iterations a chain may take, and the most steps
/// [`find_start`] may: a thousand times the paper's 1000 warm-up draws, and
/// five thousand times the start search's default. Neither is kept in
/// memory, so only a cap stops a mistyped count from running for days.
pub const MAX_ITERATIONS: usize = 1_000_000;

/// The most chains [`sample`] runs: a chain per core of the largest machines,
/// and far more than R̂ needs (four).
pub const MAX_CHAINS: usize = 1024;

/// The most memory the kept draws may take, chains × draws ×
/// [`draw_bytes`]: 8 GiB, about 53 million draws of 14 values (Φ2 with the
/// force likelihood's noise scales), some 2700 times the paper's 20 000.
/// A mistyped `--draws 1000000000000` asked for hundreds of terabytes and
/// aborted on the allocation.
pub const MAX_DRAW_BYTES: u64 = 8 << 30;

/// The memory one kept draw of `dim` values takes in [`ChainDraws`]: its
/// values, its own vector's header and the four statistics beside it (the
/// vectors are allocated at their final length, so nothing more for growth).
pub const fn draw_bytes(dim: usize) -> u64 {
    let values = dim as u64 * size_of::<f64>() as u64;
    let header = size_of::<Vec<f64>>() as u64;
    let stats = (size_of::<f64>() + 2 * size_of::<u64>() + size_of::<bool>()) as u64;
    values + header + stats
}

/// How to sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SamplerConfig {
    /// Number of chains.
    pub chains: usize,
    /// Warm-up (tuning) iterations per chain, discarded.
    pub tune: usize,
    /// Kept draws per chain.
    pub draws: usize,
    /// Seed of everything random; chain `c` uses a stream derived from it.
    pub seed: u64,
    /// Largest NUTS tree depth (at most 2^depth − 1 leapfrog steps).
    pub max_depth: u64,
    /// Threads to run chains on (at least 1); the draws do not depend on it.
    pub threads: usize,
    /// The mass matrix adapted in warm-up.
    pub mass_matrix: MassMatrix,
    /// The mean acceptance statistic the step size is adapted to (dual averaging).
    pub target_accept: f64,
    /// Iterations of the start search ([`find_start`]); 0 starts every chain
    /// from the density's initial point.
    pub start_iterations: usize,
}

/// The mass matrix NUTS adapts in warm-up (nuts-rs's two Euclidean adaptations).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MassMatrix {
    /// Diagonal, from the draws' and gradients' variances (nuts-rs `DiagNutsSettings`).
    #[default]
    Diagonal,
    /// Diagonal plus a low-rank correction from the draws' and gradients'
    /// covariance (nuts-rs `LowRankNutsSettings`, nutpie's `low_rank_modified_mass_matrix`).
    LowRank,
}

impl Default for SamplerConfig {
    /// The defaults: 4 chains, 1000 warm-up and 5000 draws each.
    fn default() -> Self {
        SamplerConfig {
            chains: 4,
            tune: 1000,
            draws: 5000,
            seed: 2026,
            max_depth: 10,
            threads: 2,
            mass_matrix: MassMatrix::Diagonal,
            target_accept: 0.8,
            start_iterations: 200,
        }
    }
}

/// The draws and sampler statistics of one chain.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainDraws {
    /// Natural-space draws, `draws[i][j]` the j-th quantity of draw i.
    pub draws: Vec<Vec<f64>>,
    /// Hamiltonian energy per draw, for E-BFMI.
    pub energy: Vec<f64>,
    /// Tree depth per draw.
    pub depth: Vec<u64>,
    /// Whether the draw's trajectory diverged.
    pub diverging: Vec<bool>,
    /// Leapfrog steps per draw.
    pub steps: Vec<u64>,
    /// The adapted step size at the end.
    pub step_size: f64,
    /// Divergences during warm-up (not counted in `diverging`).
    pub tune_divergences: usize,
    /// Leapfrog steps during warm-up (not counted in `steps`).
    pub tune_steps: u64,
}

/// All chains' draws of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct Samples {
    /// Names of the quantities in each draw.
    pub names: Vec<String>,
    /// Per chain that succeeded.
    pub chains: Vec<ChainDraws>,
    /// Why each failed chain failed (its draws are not in `chains`).
    pub failed: Vec<String>,
}

impl Samples {
    /// The draws of quantity `j` as chains × draws.
    pub fn column(&self, j: usize) -> Vec<Vec<f64>> {
        self.chains
            .iter()
            .map(|c| c.draws.iter().map(|d| d[j]).collect())
            .collect()
    }

    /// Post-warm-up divergences over all chains.
    pub fn divergences(&self) -> usize {
        self.chains
            .iter()
            .map(|c| c.diverging.iter().filter(|&&d| d).count())
            .sum()
    }

    /// Kept draws over all chains.
    pub fn total_draws(&self) -> usize {
        self.chains.iter().map(|c| c.draws.len()).sum()
    }

    /// The mean of every quantity over all draws.
    pub fn means(&self) -> Vec<f64> {
        let n = self.total_draws().max(1) as f64;
        let mut m = vec![0.0; self.names.len()];
        for c in &self.chains {
            for d in &c.draws {
                for (a, b) in m.iter_mut().zip(d) {
                    *a += b / n;
                }
            }
        }
        m
    }
}

#[derive(Debug, thiserror::Error)]
#[error(transparent)]
struct SamplerLogpError(#[from] DensityError);

impl LogpError for SamplerLogpError {
    fn is_recoverable(&self) -> bool {
        // A non-finite density is a region to avoid (a divergence), not a crash.
        matches!(self.0, DensityError::NonFinite)
    }
}

struct Func<'a> {
    density: &'a dyn LogDensity,
}

impl HasDims for Func<'_> {
    fn dim_sizes(&self) -> HashMap<String, u64> {
        HashMap::from([
            ("unconstrained_parameter".to_string(), self.density.dim() as u64),
            ("dim".to_string(), self.density.dim() as u64),
        ])
    }
}

impl CpuLogpFunc for Func<'_> {
    type LogpError = SamplerLogpError;
    type FlowParameters = ();
    type ExpandedVector = Vec<f64>;

    fn dim(&self) -> usize {
        self.density.dim()
    }

    fn logp(&mut self, position: &[f64], gradient: &mut [f64]) -> Result<f64, Self::LogpError> {
        Ok(self.density.log_density(position, gradient)?)
    }

    fn expand_vector<R>(&mut self, _rng: &mut R, array: &[f64]) -> Result<Vec<f64>, CpuMathError>
    where
        R: nuts_rs::rand::Rng + ?Sized,
    {
        Ok(array.to_vec())
    }
}

/// The seed of chain `chain`'s stream: SplitMix64 of the run seed and the chain index, so chains are independent and a
/// chain's draws do not depend on how many other chains run or on which thread.
fn chain_seed(seed: u64, chain: usize) -> u64 {
    let mut z = seed ^ (chain as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A point near the posterior mode to start the chains from: Adam ascent of
/// the log density (step 0.05 in the unconstrained space, β = 0.9, 0.999)
/// from the density's initial point, keeping the best point seen, stopping
/// early at a non-finite density. Deterministic, and computed once for all
/// chains. Without it a chain can spend its warm-up crossing to a secondary
/// mode: on the walker, one of four chains settled at θ_μ ≈ π/2 with μ_x and
/// μ_y swapped, the wheel frame turned a quarter turn, 5 prior sd from θ_μ's
/// prior mean (`docs/learner.md`).
pub fn find_start(density: &dyn LogDensity, iterations: usize) -> Vec<f64> {
    let mut z = density.initial_point();
    let n = z.len();
    let mut g = vec![0.0; n];
    let Ok(mut best_lp) = density.log_density(&z, &mut g) else {
        return z;
    };
    let mut best = z.clone();
    let (step, b1, b2): (f64, f64, f64) = (0.05, 0.9, 0.999);
    let (mut m, mut v) = (vec![0.0; n], vec![0.0; n]);
    for t in 1..=iterations {
        let (c1, c2) = (1.0 - b1.powi(t as i32), 1.0 - b2.powi(t as i32));
        for j in 0..n {
            m[j] = b1 * m[j] + (1.0 - b1) * g[j];
            v[j] = b2 * v[j] + (1.0 - b2) * g[j] * g[j];
            z[j] += step * (m[j] / c1) / ((v[j] / c2).sqrt() + 1e-12);
        }
        match density.log_density(&z, &mut g) {
            Ok(lp) if lp.is_finite() => {
                if lp > best_lp {
                    best_lp = lp;
                    best.clone_from(&z);
                }
            }
            _ => break,
        }
    }
    best
}

fn run_chain(
    density: &dyn LogDensity,
    cfg: &SamplerConfig,
    chain: usize,
    centre: &[f64],
) -> Result<ChainDraws, LearnError> {
    let mut rng = ChaCha8Rng::seed_from_u64(chain_seed(cfg.seed, chain));

    // Jitter the start uniformly by ±0.5 in the unconstrained space, as
    // PyMC's jitter+adapt_diag does by ±1 (ours is narrower because the
    // interval transform stretches the tails of tight priors).
    let mut start = centre.to_vec();
    for z in start.iter_mut() {
        let u: f64 = nuts_rs::rand::RngExt::random_range(&mut rng, -0.5..0.5);
        *z += u;
    }
    let mut grad = vec![0.0; start.len()];
    match density.log_density(&start, &mut grad) {
        Ok(v) if v.is_finite() => {}
        Ok(v) => return Err(LearnError::NonFiniteInit { chain, value: v }),
        Err(_) => return Err(LearnError::NonFiniteInit { chain, value: f64::NAN }),
    }

    let math = CpuMath::new(Func { density });
    match cfg.mass_matrix {
        MassMatrix::Diagonal => {
            let mut settings = DiagNutsSettings {
                num_tune: cfg.tune as u64,
                num_draws: cfg.draws as u64,
                maxdepth: cfg.max_depth,
                num_chains: cfg.chains,
                seed: cfg.seed,
                ..DiagNutsSettings::default()
            };
            settings.store_divergences = false;
            settings.adapt_options.step_size_settings.target_accept = cfg.target_accept;
            let sampler = settings
                .new_chain(chain as u64, math, &mut rng)
                .map_err(|e| LearnError::Settings(e.to_string()))?;
            draw_chain(density, cfg, chain, sampler, &start, |s| (s.point.energy, s.depth))
        }
        MassMatrix::LowRank => {
            let mut settings = LowRankNutsSettings {
                num_tune: cfg.tune as u64,
                num_draws: cfg.draws as u64,
                maxdepth: cfg.max_depth,
                num_chains: cfg.chains,
                seed: cfg.seed,
                ..LowRankNutsSettings::default()
            };
            settings.store_divergences = false;
            settings.adapt_options.step_size_settings.target_accept = cfg.target_accept;
            let sampler = settings
                .new_chain(chain as u64, math, &mut rng)
                .map_err(|e| LearnError::Settings(e.to_string()))?;
            draw_chain(density, cfg, chain, sampler, &start, |s| (s.point.energy, s.depth))
        }
    }
}

/// Runs one chain from `start` through warm-up and draws; `read` takes the
/// Hamiltonian energy and the tree depth from the chain type's statistics.
fn draw_chain<M: Math, C: Chain<M>>(
    density: &dyn LogDensity,
    cfg: &SamplerConfig,
    chain: usize,
    mut sampler: C,
    start: &[f64],
    read: impl Fn(&C::Stats) -> (f64, u64),
) -> Result<ChainDraws, LearnError> {
    sampler
        .set_position(start)
        .map_err(|_| LearnError::NonFiniteInit { chain, value: f64::NAN })?;

    let mut out = ChainDraws {
        draws: Vec::with_capacity(cfg.draws),
        energy: Vec::with_capacity(cfg.draws),
        depth: Vec::with_capacity(cfg.draws),
        diverging: Vec::with_capacity(cfg.draws),
        steps: Vec::with_capacity(cfg.draws),
        step_size: f64::NAN,
        tune_divergences: 0,
        tune_steps: 0,
    };
    for _ in 0..cfg.tune + cfg.draws {
        let (position, _, stats, progress) = sampler.expanded_draw().map_err(|e| LearnError::AllChainsFailed {
            chains: 1,
            reason: format!("chain {chain}: {e}"),
        })?;
        if progress.tuning {
            out.tune_divergences += usize::from(progress.diverging);
            out.tune_steps += progress.num_steps;
            continue;
        }
        out.draws.push(density.constrain(&position));
        let (energy, depth) = read(&stats);
        out.energy.push(energy);
        out.depth.push(depth);
        out.diverging.push(progress.diverging);
        out.steps.push(progress.num_steps);
        out.step_size = progress.step_size;
    }
    Ok(out)
}

/// Runs `cfg.chains` NUTS chains (mass matrix and step size adapted in
/// warm-up) on `cfg.threads` threads, each started from the point
/// [`find_start`] finds, jittered by its own stream.
///
/// Same seed, same draws, whatever the thread count. A chain that fails is
/// dropped; if every chain fails the first failure is returned.
pub fn sample(density: &dyn LogDensity, cfg: &SamplerConfig) -> Result<Samples, LearnError> {
    if !(1..=MAX_CHAINS).contains(&cfg.chains) || cfg.draws < 4 {
        return Err(LearnError::Settings(format!(
            "need 1 to {MAX_CHAINS} chains and at least 4 draws, got {} chains of {} draws",
            cfg.chains, cfg.draws
        )));
    }
    // Every draw is kept in memory: refuse a table larger than
    // `MAX_DRAW_BYTES` (or than a usize holds) before allocating it, rather
    // than abort on the allocation.
    if (cfg.chains as u64)
        .checked_mul(cfg.draws as u64)
        .and_then(|n| n.checked_mul(draw_bytes(density.dim())))
        .is_none_or(|bytes| bytes > MAX_DRAW_BYTES)
    {
        return Err(LearnError::Settings(format!(
            "{} chains of {} draws of {} values would take more than the {} GiB the draws may (MAX_DRAW_BYTES)",
            cfg.chains,
            cfg.draws,
            density.dim(),
            MAX_DRAW_BYTES >> 30
        )));
    }
    if !(cfg.target_accept > 0.0 && cfg.target_accept < 1.0) {
        return Err(LearnError::Settings(format!(
            "target_accept must lie strictly between 0 and 1, got {}",
            cfg.target_accept
        )));
    }
    if cfg.max_depth == 0 {
        return Err(LearnError::Settings("max_depth must be at least 1".into()));
    }
    for (name, n) in [("tune", cfg.tune), ("start_iterations", cfg.start_iterations)] {
        if n > MAX_ITERATIONS {
            return Err(LearnError::Settings(format!(
                "{name} = {n} is more than {MAX_ITERATIONS} (MAX_ITERATIONS)"
            )));
        }
    }
    if cfg.tune < MIN_TUNE {
        return Err(LearnError::Settings(format!(
            "tune must be at least {MIN_TUNE}, got {}: the step size is adapted in warm-up, and \
             without it every chain stood still at its start",
            cfg.tune
        )));
    }
    if cfg.threads == 0 {
        return Err(LearnError::Settings("threads must be at least 1".into()));
    }
    let threads = cfg.threads.clamp(1, cfg.chains);
    let centre = find_start(density, cfg.start_iterations);
    let mut results: Vec<Option<Result<ChainDraws, LearnError>>> = (0..cfg.chains).map(|_| None).collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots = std::sync::Mutex::new(&mut results);
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                loop {
                    let c = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if c >= cfg.chains {
                        break;
                    }
                    let r = run_chain(density, cfg, c, &centre);
                    if let Ok(mut s) = slots.lock() {
                        s[c] = Some(r);
                    }
                }
            });
        }
    });
    let mut chains = Vec::new();
    let mut first_error = None;
    let mut failed = Vec::new();
    for (c, r) in results.into_iter().enumerate() {
        match r {
            Some(Ok(draws)) => chains.push(draws),
            Some(Err(e)) => {
                failed.push(format!("chain {c}: {e}"));
                first_error.get_or_insert(e);
            }
            None => failed.push(format!("chain {c}: did not run")),
        }
    }
    if chains.is_empty() {
        return Err(match first_error {
            Some(e @ LearnError::NonFiniteInit { .. }) => e,
            Some(e) => LearnError::AllChainsFailed {
                chains: cfg.chains,
                reason: e.to_string(),
            },
            None => LearnError::AllChainsFailed {
                chains: cfg.chains,
                reason: "no chain ran".into(),
            },
        });
    }
    Ok(Samples {
        names: density.names(),
        chains,
        failed,
    })
}
