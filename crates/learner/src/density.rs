//! The posterior log density of a model's parameters and noise scales, with its exact gradient, in the unconstrained sampling space.

use crate::data::Trajectory;
use crate::dual::GradDual;
use crate::error::LearnError;
use caster_model::{
    Dynamics, FrictionOnly, ModelKind, ObjectSpec, ParamSet, PointMassWheel, Prior, Scalar, StepConfig, TwoWheel, Vec2,
    wrap_angle,
};
use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::DualSVec64;
use std::marker::PhantomData;

/// The substeps per 0.1 s sample step the learner integrates with, unless
/// told otherwise (`docs/learner.md` gives the bias/speed measurements).
pub const DEFAULT_SUBSTEPS: u32 = 8;

/// A differentiable log density over an unconstrained vector, as a sampler sees it.
pub trait LogDensity: Sync {
    /// Dimension of the unconstrained vector.
    fn dim(&self) -> usize;
    /// Names of the natural-space quantities, in the order of [`LogDensity::constrain`].
    fn names(&self) -> Vec<String>;
    /// The log density (up to a constant) at `z`, writing its gradient into `grad`.
    fn log_density(&self, z: &[f64], grad: &mut [f64]) -> Result<f64, DensityError>;
    /// Maps an unconstrained vector to the natural parameters.
    fn constrain(&self, z: &[f64]) -> Vec<f64>;
    /// A central starting point in the unconstrained space.
    fn initial_point(&self) -> Vec<f64>;
}

/// Why a log density could not be evaluated at a point.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DensityError {
    /// The value or its gradient is not finite there (the sampler treats it as a divergence).
    #[error("the log density is not finite at this point")]
    NonFinite,
    /// The point has the wrong dimension.
    #[error("point has dimension {got}, expected {expected}")]
    Dimension {
        /// Given.
        got: usize,
        /// Expected.
        expected: usize,
    },
}

/// A forward-mode dual number with `NP` derivative lanes that the posterior
/// seeds with Φ and reads ∂f/∂Φ from: [`GradDual`] for sampling, num-dual's
/// `DualSVec64` as the reference it is tested against.
pub trait ParamDual<const NP: usize>: Scalar {
    /// Φ_j at `value`, seeded in lane `lane`.
    fn seed(value: f64, lane: usize) -> Self;
    /// The real part.
    fn value(&self) -> f64;
    /// All `NP` derivative lanes.
    fn lanes(&self) -> [f64; NP];
}

impl<const NP: usize> ParamDual<NP> for GradDual<NP> {
    #[inline]
    fn seed(value: f64, lane: usize) -> Self {
        GradDual::variable(value, lane)
    }
    #[inline]
    fn value(&self) -> f64 {
        self.re
    }
    #[inline]
    fn lanes(&self) -> [f64; NP] {
        self.eps
    }
}

impl<const NP: usize> ParamDual<NP> for DualSVec64<NP> {
    fn seed(value: f64, lane: usize) -> Self {
        DualSVec64::<NP>::from_re(value).derivative(lane)
    }
    fn value(&self) -> f64 {
        self.re
    }
    fn lanes(&self) -> [f64; NP] {
        let eps = self.eps.unwrap_generic(Const::<NP>, U1);
        std::array::from_fn(|j| eps[j])
    }
}

/// f and ∂f/∂Φ at (x, u) on the dual type `D`: what `caster_model::param_jacobian`
/// computes on `DualSVec64`, and the same step of the model crate's equations.
pub fn param_jacobian_with<D, M, const NX: usize, const NP: usize>(
    x: &SVector<f64, NX>,
    u: &Vec2<f64>,
    leg: &Vec2<f64>,
    p: &M::Params<f64>,
    cfg: &StepConfig,
) -> (SVector<f64, NX>, SMatrix<f64, NX, NP>)
where
    D: ParamDual<NP>,
    M: Dynamics<NX, NP>,
{
    let flat = p.to_array();
    let seeded = M::Params::<D>::from_array(std::array::from_fn(|j| D::seed(flat[j], j)));
    let out = M::step(&x.map(D::from), &u.map(D::from), leg, &seeded, cfg);
    let lanes = out.map(|d| d.lanes());
    (out.map(|d| d.value()), SMatrix::from_fn(|r, j| lanes[r][j]))
}

/// The interval transform θ = l + (u − l) σ(z) of a bounded parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower bound.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
}

fn softplus(x: f64) -> f64 {
    if x > 0.0 {
        x + (-x).exp().ln_1p()
    } else {
        x.exp().ln_1p()
    }
}

fn sigmoid(z: f64) -> f64 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

impl Interval {
    /// θ(z).
    pub fn forward(&self, z: f64) -> f64 {
        self.lower + (self.upper - self.lower) * sigmoid(z)
    }

    /// z(θ), for θ strictly inside the interval.
    pub fn inverse(&self, theta: f64) -> f64 {
        let u = (theta - self.lower) / (self.upper - self.lower);
        (u / (1.0 - u)).ln()
    }

    /// (dθ/dz, log |dθ/dz|, d log|dθ/dz| / dz) at z.
    pub fn jacobian(&self, z: f64) -> (f64, f64, f64) {
        let s = sigmoid(z);
        let w = self.upper - self.lower;
        (w * s * (1.0 - s), w.ln() - softplus(-z) - softplus(z), 1.0 - 2.0 * s)
    }
}

/// One measured transition x_i → x_{i+1} under force u_i at a leg.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition<const NX: usize> {
    /// The measured state x_i.
    pub x: SVector<f64, NX>,
    /// The measured next state x_{i+1}.
    pub next: SVector<f64, NX>,
    /// The force over the step, world frame [N] ([`interval_force`]).
    pub force: Vec2<f64>,
    /// The grasped leg in the object frame [m].
    pub leg: Vec2<f64>,
    /// The step δt_i = t_{i+1} − t_i with the learner's substeps.
    pub cfg: StepConfig,
}

/// The force held over the step from sample `i` to `i + 1`: the mean of the
/// two samples' forces (the trapezoid rule for the impulse). The sample at `i`
/// alone lags the interval by half a step and biased m and I upward by a
/// further 7–10% in the recovery test (`docs/learner.md`).
pub fn interval_force(traj: &Trajectory, i: usize) -> Vec2<f64> {
    let (a, b) = (traj.force[i], traj.force[i + 1]);
    Vec2::new(0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]))
}

/// The transitions of trajectories for a state of dimension `NX` (3: pose;
/// 6: pose and central-difference velocity, so the end samples drop out).
pub fn transitions<const NX: usize>(
    trajectories: &[Trajectory],
    legs: &[Vec2<f64>],
    substeps: u32,
) -> Result<Vec<Transition<NX>>, LearnError> {
    let mut out = Vec::new();
    for traj in trajectories {
        let range = traj.state_range::<NX>();
        for i in range.start..range.end.saturating_sub(1) {
            let leg = *legs.get(traj.leg[i]).ok_or_else(|| LearnError::Data {
                origin: traj.origin.clone(),
                line: i + 2,
                reason: format!("leg {} is not a leg of this object", traj.leg[i]),
            })?;
            out.push(Transition {
                x: traj.state::<NX>(i),
                next: traj.state::<NX>(i + 1),
                force: interval_force(traj, i),
                leg,
                cfg: StepConfig::new(traj.t[i + 1] - traj.t[i], substeps)?,
            });
        }
    }
    Ok(out)
}

/// The observation noise: which σ each state component has, and their half-normal prior scales.
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseModel {
    /// Names of the noise scales.
    pub names: Vec<&'static str>,
    /// Half-normal prior scale of each.
    pub scales: Vec<f64>,
    /// For each state component, the index of its σ.
    pub group: Vec<usize>,
}

impl NoiseModel {
    /// Four scales for the inertial 6-state (σ_pos for x and y, σ_θ, σ_vel
    /// for ẋ and ẏ, σ_ω); two for the pose-only 3-state (σ_pos, σ_θ).
    pub fn for_state(nx: usize) -> Self {
        if nx == 6 {
            NoiseModel {
                names: vec!["sigma_pos", "sigma_theta", "sigma_vel", "sigma_omega"],
                scales: vec![0.05, 0.1, 0.5, 1.0],
                group: vec![0, 0, 1, 2, 2, 3],
            }
        } else {
            NoiseModel {
                names: vec!["sigma_pos", "sigma_theta"],
                scales: vec![0.05, 0.1],
                group: vec![0, 0, 1],
            }
        }
    }
}

/// The posterior of model `M`'s parameters Φ and the noise scales given transitions.
///
/// Unconstrained vector: NP interval-transformed parameters, then the logs of the noise scales.
#[derive(Clone, Debug)]
pub struct Posterior<M, const NX: usize, const NP: usize> {
    transitions: Vec<Transition<NX>>,
    priors: [Prior; NP],
    bounds: [Interval; NP],
    noise: NoiseModel,
    initial_sigma: Vec<f64>,
    _model: PhantomData<M>,
}

impl<M: Dynamics<NX, NP>, const NX: usize, const NP: usize> Posterior<M, NX, NP> {
    /// Builds the posterior from transitions and the truncated-normal priors
    /// (in the order of the model's parameter names).
    pub fn new(transitions: Vec<Transition<NX>>, priors: [Prior; NP]) -> Result<Self, LearnError> {
        if transitions.is_empty() {
            return Err(LearnError::NoData { trajectories: 0 });
        }
        let bounds = priors.map(|p| Interval {
            lower: p.lower,
            upper: p.upper,
        });
        let noise = NoiseModel::for_state(NX);
        let mut post = Posterior {
            transitions,
            priors,
            bounds,
            initial_sigma: noise.scales.clone(),
            noise,
            _model: PhantomData,
        };
        // Start the noise scales at the residual RMS of the prior means, so
        // the first trajectories are not spent shrinking σ by orders of magnitude.
        let means = M::Params::<f64>::from_array(priors.map(|p| p.mean));
        let ss = post.sum_squares(&means);
        let counts = post.group_counts();
        post.initial_sigma = ss
            .iter()
            .zip(&counts)
            .zip(&post.noise.scales)
            .map(|((s, n), scale)| {
                let rms = (s / *n as f64).sqrt();
                if rms.is_finite() && rms > 0.0 {
                    rms.min(*scale)
                } else {
                    *scale * 0.1
                }
            })
            .collect();
        Ok(post)
    }

    /// The transitions it was built from.
    pub fn transitions(&self) -> &[Transition<NX>] {
        &self.transitions
    }

    /// How many state components each noise scale covers, over all transitions.
    fn group_counts(&self) -> Vec<usize> {
        let mut counts = vec![0; self.noise.names.len()];
        for &g in &self.noise.group {
            counts[g] += self.transitions.len();
        }
        counts
    }

    /// Σ r² per noise group at parameters `p` (plain f64 steps).
    pub fn sum_squares(&self, p: &M::Params<f64>) -> Vec<f64> {
        let mut ss = vec![0.0; self.noise.names.len()];
        for tr in &self.transitions {
            let f = M::step(&tr.x, &tr.force, &tr.leg, p, &tr.cfg);
            for k in 0..NX {
                let r = residual(k, tr.next[k], f[k]);
                ss[self.noise.group[k]] += r * r;
            }
        }
        ss
    }

    fn split(&self, z: &[f64]) -> ([f64; NP], Vec<f64>) {
        let phi = std::array::from_fn(|j| self.bounds[j].forward(z[j]));
        let sigma = z[NP..].iter().map(|w| w.exp()).collect();
        (phi, sigma)
    }

    /// [`LogDensity::log_density`] with ∂f/∂Φ from num-dual's `DualSVec64`:
    /// the original implementation, kept as the reference the faster
    /// [`GradDual`] path is tested and benchmarked against.
    pub fn log_density_reference(&self, z: &[f64], grad: &mut [f64]) -> Result<f64, DensityError> {
        self.log_density_with::<DualSVec64<NP>>(z, grad)
    }

    /// The log density and its gradient, with ∂f/∂Φ from the dual type `D`.
    fn log_density_with<D: ParamDual<NP>>(&self, z: &[f64], grad: &mut [f64]) -> Result<f64, DensityError> {
        let dim = LogDensity::dim(self);
        if z.len() != dim || grad.len() != dim {
            return Err(DensityError::Dimension {
                got: z.len().min(grad.len()),
                expected: dim,
            });
        }
        let (phi, sigma) = self.split(z);
        let ng = sigma.len();
        let inv_var: Vec<f64> = sigma.iter().map(|s| 1.0 / (s * s)).collect();

        // Likelihood: Σ_i Σ_k −r²/(2σ_k²) − log σ_k, with ∂/∂Φ from one
        // forward-mode pass over Φ per transition.
        let seeded = M::Params::<D>::from_array(std::array::from_fn(|j| D::seed(phi[j], j)));
        let mut ss = vec![0.0; ng];
        let mut g_phi = [0.0; NP];
        for tr in &self.transitions {
            let out = M::step(&tr.x.map(D::from), &tr.force.map(D::from), &tr.leg, &seeded, &tr.cfg);
            for k in 0..NX {
                let g = self.noise.group[k];
                let r = residual(k, tr.next[k], out[k].value());
                ss[g] += r * r;
                // ∂(−r²/2σ²)/∂Φ = (r/σ²) ∂f/∂Φ.
                let w = r * inv_var[g];
                let eps = out[k].lanes();
                for j in 0..NP {
                    g_phi[j] += w * eps[j];
                }
            }
        }
        let counts = self.group_counts();
        let mut lp = 0.0;
        for g in 0..ng {
            lp += -0.5 * ss[g] * inv_var[g] - counts[g] as f64 * z[NP + g];
        }

        // Truncated-normal priors (the truncation constant does not depend on
        // Φ) and the interval transforms' log-Jacobians.
        for j in 0..NP {
            let p = &self.priors[j];
            let d = phi[j] - p.mean;
            lp += -0.5 * d * d / (p.sd * p.sd);
            let (dtheta, log_j, dlog_j) = self.bounds[j].jacobian(z[j]);
            lp += log_j;
            grad[j] = (g_phi[j] - d / (p.sd * p.sd)) * dtheta + dlog_j;
        }
        // Noise: half-normal priors on σ = e^w, with log-Jacobian w.
        for g in 0..ng {
            let s2 = sigma[g] * sigma[g];
            let scale2 = self.noise.scales[g] * self.noise.scales[g];
            lp += -0.5 * s2 / scale2 + z[NP + g];
            grad[NP + g] = -(counts[g] as f64) + ss[g] * inv_var[g] - s2 / scale2 + 1.0;
        }
        if lp.is_finite() && grad.iter().all(|g| g.is_finite()) {
            Ok(lp)
        } else {
            Err(DensityError::NonFinite)
        }
    }
}

/// The residual of state component `k`; headings are compared modulo 2π.
fn residual(k: usize, measured: f64, predicted: f64) -> f64 {
    let r = measured - predicted;
    if k == 2 { wrap_angle(r) } else { r }
}

impl<M: Dynamics<NX, NP>, const NX: usize, const NP: usize> LogDensity for Posterior<M, NX, NP> {
    fn dim(&self) -> usize {
        NP + self.noise.names.len()
    }

    fn names(&self) -> Vec<String> {
        M::Params::<f64>::NAMES
            .iter()
            .chain(&self.noise.names)
            .map(|s| s.to_string())
            .collect()
    }

    fn log_density(&self, z: &[f64], grad: &mut [f64]) -> Result<f64, DensityError> {
        self.log_density_with::<GradDual<NP>>(z, grad)
    }

    fn constrain(&self, z: &[f64]) -> Vec<f64> {
        let (phi, sigma) = self.split(z);
        phi.into_iter().chain(sigma).collect()
    }

    fn initial_point(&self) -> Vec<f64> {
        let mut z: Vec<f64> = (0..NP)
            .map(|j| {
                let b = self.bounds[j];
                // Keep the start strictly inside: a prior mean on a bound
                // (μ = 0 at lower = 0) has no finite logit.
                let margin = 1e-3 * (b.upper - b.lower);
                b.inverse(self.priors[j].mean.clamp(b.lower + margin, b.upper - margin))
            })
            .collect();
        z.extend(self.initial_sigma.iter().map(|s| s.ln()));
        z
    }
}

/// A learner model family's posterior for an object, boxed over the model.
pub fn posterior(
    kind: ModelKind,
    spec: &ObjectSpec,
    trajectories: &[Trajectory],
    substeps: u32,
) -> Result<Box<dyn LogDensity>, LearnError> {
    let legs: Vec<Vec2<f64>> = spec
        .legs
        .iter()
        .map(|l| Vec2::new(l.position[0], l.position[1]))
        .collect();
    let none = |n: usize| LearnError::NoData {
        trajectories: trajectories.len().max(n),
    };
    Ok(match kind {
        ModelKind::PointMassWheel => {
            let tr = transitions::<6>(trajectories, &legs, substeps)?;
            if tr.is_empty() {
                return Err(none(0));
            }
            Box::new(Posterior::<PointMassWheel, 6, 7>::new(
                tr,
                spec.priors.point_mass_wheel()?,
            )?)
        }
        ModelKind::TwoWheel => {
            let tr = transitions::<6>(trajectories, &legs, substeps)?;
            if tr.is_empty() {
                return Err(none(0));
            }
            Box::new(Posterior::<TwoWheel, 6, 11>::new(tr, spec.priors.two_wheel()?)?)
        }
        ModelKind::FrictionOnly => {
            let tr = transitions::<3>(trajectories, &legs, substeps)?;
            if tr.is_empty() {
                return Err(none(0));
            }
            Box::new(Posterior::<FrictionOnly, 3, 6>::new(tr, spec.priors.friction_only()?)?)
        }
    })
}
