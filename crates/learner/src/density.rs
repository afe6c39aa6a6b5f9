//! The posterior log density of a model's parameters and noise scales, with its exact gradient, in the unconstrained sampling space.

use crate::data::Trajectory;
use crate::error::LearnError;
use crate::transform::ParamTransform;
use caster_model::GradDual;
use caster_model::{
    Dynamics, FrictionOnly, ModelKind, ObjectSpec, ParamSet, PointMassWheel, Prior, Scalar, StepConfig, TwoWheel, Vec2,
    wrap_angle,
};
use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::DualSVec64;
use std::marker::PhantomData;

/// The substeps per 0.1 s sample step the learner integrates with, unless
/// told otherwise (`docs/learner.md` gives the bias/speed measurements).
pub const DEFAULT_SUBSTEPS: u32 = 1;

/// Richardson levels of the learner's integrator unless told otherwise
/// ([`Integrator`]; 1 is the plain step).
pub const DEFAULT_LEVELS: u32 = 3;

/// How the learner integrates one sample step with the model crate's
/// `Dynamics::step`: Richardson extrapolation over `levels` runs of the step
/// at `substeps`, 2·`substeps`, …, `levels`·`substeps` substeps (the harmonic
/// sequence), each from the same state. The step is first-order in the substep length h, so the
/// extrapolation cancels the h, h², … error terms in turn; `levels = 1` is
/// the plain step. No equation is written here: every run is the model
/// crate's own step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Integrator {
    /// Substeps of the coarsest run.
    pub substeps: u32,
    /// How many runs, the r-th (from 1) with r·`substeps` substeps (at least 1).
    pub levels: u32,
    /// How the force varies over a step between its two samples.
    pub force: ForceHold,
}

/// How the force varies over a step between the samples at its ends.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ForceHold {
    /// Held at the mean of the two samples (the trapezoid rule's impulse).
    Mean,
    /// The straight line between the two samples (first-order hold).
    Linear,
    /// The Catmull–Rom cubic through the two samples, with tangents from
    /// the samples either side (the line at a trajectory's ends).
    #[default]
    Cubic,
}

impl Integrator {
    /// The default integrator at `substeps` coarsest substeps.
    pub fn new(substeps: u32, levels: u32) -> Result<Self, LearnError> {
        // The finest run takes substeps × levels substeps, each a model step.
        if substeps == 0 || levels == 0 || levels > 6 || substeps.saturating_mul(levels) > StepConfig::MAX_SUBSTEPS {
            return Err(LearnError::Settings(format!(
                "integrator: need substeps ≥ 1, 1 ≤ levels ≤ 6 and substeps × levels ≤ {}, got {substeps} \
                 substeps, {levels} levels",
                StepConfig::MAX_SUBSTEPS
            )));
        }
        Ok(Integrator {
            substeps,
            levels,
            force: ForceHold::default(),
        })
    }

    /// The weights of the runs (coarsest first): run r has (r + 1)·S
    /// substeps, h_r = δt/((r + 1) S), and w_r is the Lagrange weight that
    /// extrapolates a polynomial in h through the runs to h = 0,
    /// w_r = Π_{q≠r} n_r/(n_r − n_q) with n = r + 1. They sum to 1 and cancel
    /// the h, …, h^(L−1) error terms of the first-order step.
    pub fn weights(&self) -> Vec<f64> {
        let n = self.levels as usize;
        (0..n)
            .map(|r| {
                let nr = (r + 1) as f64;
                (0..n).filter(|&q| q != r).map(|q| nr / (nr - (q + 1) as f64)).product()
            })
            .collect()
    }

    /// Model substep passes per step (the cost): S · L(L + 1)/2.
    pub fn cost(&self) -> u32 {
        self.substeps * self.levels * (self.levels + 1) / 2
    }

    /// x_{i+1} from x_i on any scalar type, given the run weights
    /// ([`Integrator::weights`]) and the coarsest run's step `cfg` (its
    /// substeps are the coarsest run's, not `self.substeps`, so transitions
    /// built with any substeps can be extrapolated).
    #[allow(clippy::too_many_arguments)]
    pub fn extrapolate<M, T, const NX: usize, const NP: usize>(
        weights: &[f64],
        x: &SVector<T, NX>,
        u: &Vec2<T>,
        profile: Option<&[Vec2<f64>; 4]>,
        leg: &Vec2<f64>,
        p: &M::Params<T>,
        cfg: &StepConfig,
    ) -> Result<SVector<T, NX>, caster_model::ModelError>
    where
        M: Dynamics<NX, NP>,
        T: Scalar,
    {
        // One run at `substeps` substeps: the model's own step under the
        // held force `u`, or its substeps in sequence, each under the force
        // profile c0 + c1 t + c2 t² + c3 t³ at the substep's midpoint t.
        let run = |substeps: u32| -> Result<SVector<T, NX>, caster_model::ModelError> {
            let run = StepConfig::new(cfg.dt(), substeps)?;
            Ok(match profile {
                None => M::step(x, u, leg, p, &run),
                Some(c) => {
                    let mut state = *x;
                    for k in 0..substeps {
                        let t = (f64::from(k) + 0.5) / f64::from(substeps);
                        let f = c[0] + (c[1] + (c[2] + c[3] * t) * t) * t;
                        state = M::substep(&state, &f.map(T::from), leg, p, run.h());
                    }
                    state
                }
            })
        };
        if weights.len() <= 1 {
            return run(cfg.substeps());
        }
        let mut out = SVector::<T, NX>::from_element(T::from(0.0));
        for (level, w) in weights.iter().enumerate() {
            let f = run(cfg.substeps() * (level as u32 + 1))?;
            let w = T::from(*w);
            for k in 0..NX {
                out[k] += f[k] * w;
            }
        }
        Ok(out)
    }
}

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
    /// The support `(lower, upper)` of each natural-space quantity, in the
    /// order of [`LogDensity::names`], infinite where unbounded; what
    /// [`crate::at_bound`] tests a posterior against. By default every
    /// quantity is unbounded, which no bound test can fire on.
    fn support(&self) -> Vec<(f64, f64)> {
        vec![(f64::NEG_INFINITY, f64::INFINITY); self.names().len()]
    }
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
    /// The force over the step as a line, c0 + c1 t for t ∈ [0, 1] from this
    /// sample to the next ([`ForceHold::Linear`]; c2 = c3 = 0) [N].
    pub linear: [Vec2<f64>; 4],
    /// The force over the step as the Catmull–Rom cubic c0 + c1 t + c2 t² + c3 t³ ([`ForceHold::Cubic`]) [N].
    pub cubic: [Vec2<f64>; 4],
    /// The grasped leg in the object frame [m].
    pub leg: Vec2<f64>,
    /// The step δt_i = t_{i+1} − t_i with the learner's substeps.
    pub cfg: StepConfig,
    /// Whether this is its trajectory's first transition (where a carried
    /// velocity, [`Velocity::Innovation`], starts from the measured one).
    pub first: bool,
}

/// The force held over the step from sample `i` to `i + 1`: the mean of the
/// two samples' forces (the trapezoid rule for the impulse). The sample at `i`
/// alone lags the interval by half a step and biased m and I upward by a
/// further 7–10% in the recovery test (`docs/learner.md`).
pub fn interval_force(traj: &Trajectory, i: usize) -> Vec2<f64> {
    let (a, b) = (traj.force[i], traj.force[i + 1]);
    Vec2::new(0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]))
}

/// The force over the step from sample `i` to `i + 1` as polynomial
/// coefficients in t ∈ [0, 1]: the line between the samples, or the
/// Catmull–Rom cubic whose tangents are the central differences of the
/// samples either side (one-sided at a trajectory's ends).
pub fn force_profile(traj: &Trajectory, i: usize, cubic: bool) -> [Vec2<f64>; 4] {
    let f = |j: usize| Vec2::new(traj.force[j][0], traj.force[j][1]);
    let (a, b) = (f(i), f(i + 1));
    if !cubic {
        return [a, b - a, Vec2::zeros(), Vec2::zeros()];
    }
    let m0 = if i > 0 { (b - f(i - 1)) * 0.5 } else { b - a };
    let m1 = if i + 2 < traj.len() {
        (f(i + 2) - a) * 0.5
    } else {
        b - a
    };
    [a, m0, (b - a) * 3.0 - m0 * 2.0 - m1, (a - b) * 2.0 + m0 + m1]
}

/// The transitions of trajectories for a state of dimension `NX` (3: pose;
/// 6: pose and central-difference velocity, so the end samples drop out).
pub fn transitions<const NX: usize>(
    trajectories: &[Trajectory],
    legs: &[Vec2<f64>],
    substeps: u32,
) -> Result<Vec<Transition<NX>>, LearnError> {
    crate::data::state_dimension::<NX>()?;
    let mut out = Vec::new();
    for traj in trajectories {
        traj.check()?;
        traj.check_legs(legs.len())?;
        let range = traj.state_range::<NX>();
        for i in range.start..range.end.saturating_sub(1) {
            let leg = legs[traj.leg[i]];
            out.push(Transition {
                x: traj.state::<NX>(i),
                next: traj.state::<NX>(i + 1),
                force: interval_force(traj, i),
                linear: force_profile(traj, i, false),
                cubic: force_profile(traj, i, true),
                leg,
                cfg: StepConfig::new(traj.t[i + 1] - traj.t[i], substeps)?,
                first: i == range.start,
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

/// Where each step of an inertial model starts its velocity from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Velocity {
    /// The central difference of the measured poses at every sample; all
    /// six state components enter the likelihood (the first design).
    Measured,
    /// The prediction-error (innovations) form: a trajectory's first step
    /// starts from the central-difference velocity, every later one from the
    /// previous step's predicted velocity corrected by learned gains times
    /// the pose innovation; only the pose enters the likelihood.
    #[default]
    Innovation,
}

impl NoiseModel {
    /// The pose components alone (σ_pos for x and y, σ_θ), for an inertial
    /// state whose velocity is carried by the model rather than measured.
    pub fn pose_only() -> Self {
        NoiseModel {
            names: vec!["sigma_pos", "sigma_theta"],
            scales: vec![0.05, 0.1],
            group: vec![0, 0, 1],
        }
    }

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
    transform: ParamTransform<NP>,
    noise: NoiseModel,
    initial_sigma: Vec<f64>,
    /// Richardson run weights, coarsest first ([`Integrator::weights`]); one run is the plain step.
    weights: Vec<f64>,
    /// How the force varies over each step ([`Integrator::force`]).
    force: ForceHold,
    /// Where each step's starting velocity comes from ([`Posterior::with_velocity`]).
    velocity: Velocity,
    _model: PhantomData<M>,
}

/// Checks priors built in code as an object file's are checked (finite, a
/// positive sd, the mean inside lower < upper, bounds inside each parameter's
/// domain), so that a bad one is an error naming it rather than a panic or a
/// NaN density once sampling starts.
pub(crate) fn check_priors<M: Dynamics<NX, NP>, const NX: usize, const NP: usize>(
    priors: &[Prior; NP],
) -> Result<(), LearnError> {
    let names = <M::Params<f64> as ParamSet<f64, NP>>::NAMES;
    let domains = <M::Params<f64> as ParamSet<f64, NP>>::DOMAINS;
    for ((prior, name), domain) in priors.iter().zip(names).zip(domains) {
        prior.check(&format!("priors.{name}"), domain)?;
    }
    Ok(())
}

impl<M: Dynamics<NX, NP>, const NX: usize, const NP: usize> Posterior<M, NX, NP> {
    /// Builds the posterior from transitions and the truncated-normal priors
    /// (in the order of the model's parameter names).
    pub fn new(transitions: Vec<Transition<NX>>, priors: [Prior; NP]) -> Result<Self, LearnError> {
        check_priors::<M, NX, NP>(&priors)?;
        if transitions.is_empty() {
            return Err(LearnError::NoData {
                trajectories: 0,
                longest: 0,
            });
        }
        let transform = ParamTransform::new(&priors, M::SUMMED_PAIRS);
        let noise = NoiseModel::for_state(NX);
        let mut post = Posterior {
            transitions,
            priors,
            transform,
            initial_sigma: noise.scales.clone(),
            noise,
            weights: vec![1.0],
            force: ForceHold::Mean,
            velocity: Velocity::Measured,
            _model: PhantomData,
        };
        post.reset_initial_sigma();
        Ok(post)
    }

    /// The same posterior with the transitions' steps extrapolated over
    /// `levels` Richardson runs ([`Integrator`]; the transitions' substeps
    /// are the coarsest run's).
    pub fn with_levels(mut self, levels: u32) -> Result<Self, LearnError> {
        let substeps = self.transitions.first().map_or(1, |t| t.cfg.substeps());
        self.weights = Integrator::new(substeps, levels)?.weights();
        self.reset_initial_sigma();
        Ok(self)
    }

    /// The same posterior with the force over each step taken as `force`.
    pub fn with_force(mut self, force: ForceHold) -> Self {
        self.force = force;
        self.reset_initial_sigma();
        self
    }

    /// The same posterior with each step's starting velocity taken from
    /// `velocity` ([`Velocity`]). Pose-only states have no velocity and keep
    /// the measured-state likelihood whatever is asked.
    pub fn with_velocity(mut self, velocity: Velocity) -> Self {
        self.velocity = if NX == 6 { velocity } else { Velocity::Measured };
        self.noise = match self.velocity {
            Velocity::Innovation => NoiseModel::pose_only(),
            Velocity::Measured => NoiseModel::for_state(NX),
        };
        self.reset_initial_sigma();
        self
    }

    /// The learned innovation gains (k_vel for ẋ and ẏ, k_ω for θ̇), or none.
    fn gains(&self) -> usize {
        match self.velocity {
            Velocity::Innovation => 2,
            Velocity::Measured => 0,
        }
    }

    /// The next state predicted for transition `tr` on scalar type `T`.
    #[inline]
    fn predict<T: Scalar>(
        &self,
        tr: &Transition<NX>,
        x: &SVector<T, NX>,
        u: &Vec2<T>,
        p: &M::Params<T>,
    ) -> Option<SVector<T, NX>> {
        let profile = match self.force {
            ForceHold::Mean => None,
            ForceHold::Linear => Some(&tr.linear),
            ForceHold::Cubic => Some(&tr.cubic),
        };
        Integrator::extrapolate::<M, T, NX, NP>(&self.weights, x, u, profile, &tr.leg, p, &tr.cfg).ok()
    }

    /// Steps through every transition in order on scalar type `T`, handing
    /// each prediction to `visit`. With [`Velocity::Innovation`] a
    /// trajectory's later steps start from the measured pose and the velocity
    /// v̂ = v_pred + K e/δt carried from the step before, e the pose
    /// innovation (measured − predicted, heading wrapped) and K = `gains`.
    fn walk<T: Scalar>(
        &self,
        p: &M::Params<T>,
        gains: &[T],
        mut visit: impl FnMut(&Transition<NX>, &SVector<T, NX>),
    ) -> Result<(), DensityError> {
        let innovation = self.velocity == Velocity::Innovation && NX == 6 && gains.len() == 2;
        let mut carried: Option<[T; 3]> = None;
        for tr in &self.transitions {
            let mut x = tr.x.map(T::from);
            if let (true, false, Some(v)) = (innovation, tr.first, &carried) {
                for c in 0..3 {
                    x[3 + c] = v[c];
                }
            }
            let out = self
                .predict::<T>(tr, &x, &tr.force.map(T::from), p)
                .ok_or(DensityError::NonFinite)?;
            visit(tr, &out);
            if innovation {
                let inv_dt = 1.0 / tr.cfg.dt();
                // e_k as a dual: value the (wrapped) residual, derivative −∂f_k.
                let e = |k: usize| T::from(residual(k, tr.next[k], out[k].re()) + out[k].re()) - out[k];
                carried = Some([
                    out[3] + gains[0] * e(0) * inv_dt,
                    out[4] + gains[0] * e(1) * inv_dt,
                    out[5] + gains[1] * e(2) * inv_dt,
                ]);
            }
        }
        Ok(())
    }

    fn reset_initial_sigma(&mut self) {
        let priors = self.priors;
        // Start the noise scales at the residual RMS of the prior means, so
        // the first trajectories are not spent shrinking σ by orders of magnitude.
        let means = M::Params::<f64>::from_array(priors.map(|p| p.mean));
        let ss = self.sum_squares(&means);
        let counts = self.group_counts();
        self.initial_sigma = ss
            .iter()
            .zip(&counts)
            .zip(&self.noise.scales)
            .map(|((s, n), scale)| {
                let rms = (s / *n as f64).sqrt();
                if rms.is_finite() && rms > 0.0 {
                    rms.min(*scale)
                } else {
                    *scale * 0.1
                }
            })
            .collect();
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

    /// Σ r² per noise group at parameters `p` (plain f64 steps; innovation
    /// gains, if any, at ½).
    pub fn sum_squares(&self, p: &M::Params<f64>) -> Vec<f64> {
        let mut ss = vec![0.0; self.noise.names.len()];
        let gains = vec![0.5; self.gains()];
        let group = &self.noise.group;
        let walked = self.walk::<f64>(p, &gains, |tr, f| {
            for k in 0..group.len() {
                let r = residual(k, tr.next[k], f[k]);
                ss[group[k]] += r * r;
            }
        });
        if walked.is_err() {
            return vec![f64::NAN; ss.len()];
        }
        ss
    }

    /// Φ, the innovation gains and the noise scales at `z`.
    fn split(&self, z: &[f64]) -> ([f64; NP], Vec<f64>, Vec<f64>) {
        let phi = self.transform.forward(z);
        let ng = self.gains();
        let gains = z[NP..NP + ng].iter().map(|&w| GAIN.forward(w)).collect();
        let sigma = z[NP + ng..].iter().map(|w| w.exp()).collect();
        (phi, gains, sigma)
    }

    /// [`LogDensity::log_density`] with ∂f/∂Φ from num-dual's `DualSVec64`:
    /// the original implementation, kept as the reference the faster
    /// [`GradDual`] path is tested and benchmarked against.
    pub fn log_density_reference(&self, z: &[f64], grad: &mut [f64]) -> Result<f64, DensityError> {
        match (self.gains(), NP) {
            (0, _) => self.log_density_with::<DualSVec64<NP>, NP>(z, grad),
            (_, 6) => self.log_density_with::<DualSVec64<8>, 8>(z, grad),
            (_, 7) => self.log_density_with::<DualSVec64<9>, 9>(z, grad),
            (_, 11) => self.log_density_with::<DualSVec64<13>, 13>(z, grad),
            _ => self.log_density_with::<DualSVec64<16>, 16>(z, grad),
        }
    }

    /// The log density and its gradient, with ∂f/∂(Φ, K) from the dual type
    /// `D` of `NL` ≥ NP + gains lanes (Φ in lanes 0..NP, the gains after).
    fn log_density_with<D: ParamDual<NL>, const NL: usize>(
        &self,
        z: &[f64],
        grad: &mut [f64],
    ) -> Result<f64, DensityError> {
        let dim = LogDensity::dim(self);
        let ngain = self.gains();
        if z.len() != dim || grad.len() != dim || NL < NP + ngain {
            return Err(DensityError::Dimension {
                got: z.len().min(grad.len()),
                expected: dim,
            });
        }
        let (phi, gains, sigma) = self.split(z);
        let ng = sigma.len();
        let inv_var: Vec<f64> = sigma.iter().map(|s| 1.0 / (s * s)).collect();

        // Likelihood: Σ_i Σ_k −r²/(2σ_k²) − log σ_k, with ∂/∂(Φ, K) from one
        // forward-mode pass per transition.
        let seeded = M::Params::<D>::from_array(std::array::from_fn(|j| D::seed(phi[j], j)));
        let gains_d: Vec<D> = gains.iter().enumerate().map(|(j, &k)| D::seed(k, NP + j)).collect();
        let mut ss = vec![0.0; ng];
        let mut g_lanes = [0.0; NL];
        let group = &self.noise.group;
        self.walk::<D>(&seeded, &gains_d, |tr, out| {
            for k in 0..group.len() {
                let g = group[k];
                let r = residual(k, tr.next[k], out[k].value());
                ss[g] += r * r;
                // ∂(−r²/2σ²)/∂Φ = (r/σ²) ∂f/∂Φ.
                let w = r * inv_var[g];
                let eps = out[k].lanes();
                for j in 0..NL {
                    g_lanes[j] += w * eps[j];
                }
            }
        })?;
        let counts = self.group_counts();
        let off = NP + ngain;
        let mut lp = 0.0;
        for g in 0..ng {
            lp += -0.5 * ss[g] * inv_var[g] - counts[g] as f64 * z[off + g];
        }

        lp += prior_terms(&self.priors, &self.transform, &phi, z, &g_lanes, grad);
        // Innovation gains: uniform on (0, 1), log-odds transformed.
        for j in 0..ngain {
            let (dk, log_j, dlog_j) = GAIN.jacobian(z[NP + j]);
            lp += log_j;
            grad[NP + j] = g_lanes[NP + j] * dk + dlog_j;
        }
        // Noise: half-normal priors on σ = e^w, with log-Jacobian w.
        for g in 0..ng {
            let s2 = sigma[g] * sigma[g];
            let scale2 = self.noise.scales[g] * self.noise.scales[g];
            lp += -0.5 * s2 / scale2 + z[off + g];
            grad[off + g] = -(counts[g] as f64) + ss[g] * inv_var[g] - s2 / scale2 + 1.0;
        }
        if lp.is_finite() && grad.iter().all(|g| g.is_finite()) {
            Ok(lp)
        } else {
            Err(DensityError::NonFinite)
        }
    }
}

/// The truncated-normal priors' log density (the truncation constant does not
/// depend on Φ) and the transform's log-Jacobian at `z`, with their gradient
/// plus the likelihood's `lanes` (∂/∂Φ) chained through ∂Φ/∂z into
/// `grad[..NP]`. Shared by both likelihoods.
pub(crate) fn prior_terms<const NP: usize>(
    priors: &[Prior; NP],
    transform: &ParamTransform<NP>,
    phi: &[f64; NP],
    z: &[f64],
    lanes: &[f64],
    grad: &mut [f64],
) -> f64 {
    let mut lp = 0.0;
    let mut dphi = [0.0; NP];
    for j in 0..NP {
        let p = &priors[j];
        let d = phi[j] - p.mean;
        lp += -0.5 * d * d / (p.sd * p.sd);
        dphi[j] = lanes[j] - d / (p.sd * p.sd);
    }
    lp + transform.chain(z, &dphi, grad)
}

/// The innovation gains' range: K ∈ (0, 1), uniform prior.
const GAIN: Interval = Interval { lower: 0.0, upper: 1.0 };

/// Names of the innovation gains, in the unconstrained vector's order.
pub const GAIN_NAMES: [&str; 2] = ["k_vel", "k_omega"];

/// The residual of state component `k`; headings are compared modulo 2π.
fn residual(k: usize, measured: f64, predicted: f64) -> f64 {
    let r = measured - predicted;
    if k == 2 { wrap_angle(r) } else { r }
}

impl<M: Dynamics<NX, NP>, const NX: usize, const NP: usize> LogDensity for Posterior<M, NX, NP> {
    fn dim(&self) -> usize {
        NP + self.gains() + self.noise.names.len()
    }

    fn names(&self) -> Vec<String> {
        M::Params::<f64>::NAMES
            .iter()
            .chain(&GAIN_NAMES[..self.gains()])
            .chain(&self.noise.names)
            .map(|s| s.to_string())
            .collect()
    }

    fn log_density(&self, z: &[f64], grad: &mut [f64]) -> Result<f64, DensityError> {
        // The lane count is a compile-time constant: Φ alone, or Φ and the two gains.
        match (self.gains(), NP) {
            (0, _) => self.log_density_with::<GradDual<NP>, NP>(z, grad),
            (_, 6) => self.log_density_with::<GradDual<8>, 8>(z, grad),
            (_, 7) => self.log_density_with::<GradDual<9>, 9>(z, grad),
            (_, 11) => self.log_density_with::<GradDual<13>, 13>(z, grad),
            _ => self.log_density_with::<GradDual<16>, 16>(z, grad),
        }
    }

    fn constrain(&self, z: &[f64]) -> Vec<f64> {
        let (phi, gains, sigma) = self.split(z);
        phi.into_iter().chain(gains).chain(sigma).collect()
    }

    fn support(&self) -> Vec<(f64, f64)> {
        self.priors
            .iter()
            .map(|p| (p.lower, p.upper))
            .chain(std::iter::repeat_n((GAIN.lower, GAIN.upper), self.gains()))
            .chain(std::iter::repeat_n((0.0, f64::INFINITY), self.noise.names.len()))
            .collect()
    }

    fn initial_point(&self) -> Vec<f64> {
        let mut z = self.transform.start(&self.priors);
        // Gains start at ½.
        z.extend(std::iter::repeat_n(0.0, self.gains()));
        z.extend(self.initial_sigma.iter().map(|s| s.ln()));
        z
    }
}

/// A learner model family's posterior for an object, boxed over the model,
/// with the default integrator at `substeps` coarsest substeps
/// ([`DEFAULT_LEVELS`] Richardson runs).
pub fn posterior(
    kind: ModelKind,
    spec: &ObjectSpec,
    trajectories: &[Trajectory],
    substeps: u32,
) -> Result<Box<dyn LogDensity>, LearnError> {
    posterior_with(
        kind,
        spec,
        trajectories,
        Integrator::new(substeps, DEFAULT_LEVELS)?,
        Velocity::default(),
    )
}

/// [`posterior`] with an explicit integrator.
pub fn posterior_with(
    kind: ModelKind,
    spec: &ObjectSpec,
    trajectories: &[Trajectory],
    integrator: Integrator,
    velocity: Velocity,
) -> Result<Box<dyn LogDensity>, LearnError> {
    spec.validate_geometry().map_err(LearnError::Object)?;
    let substeps = integrator.substeps;
    let levels = integrator.levels;
    let legs: Vec<Vec2<f64>> = spec
        .legs
        .iter()
        .map(|l| Vec2::new(l.position[0], l.position[1]))
        .collect();
    let none = |n: usize| LearnError::NoData {
        trajectories: trajectories.len().max(n),
        longest: trajectories.iter().map(Trajectory::len).max().unwrap_or(0),
    };
    Ok(match kind {
        ModelKind::PointMassWheel => {
            let tr = transitions::<6>(trajectories, &legs, substeps)?;
            if tr.is_empty() {
                return Err(none(0));
            }
            Box::new(
                Posterior::<PointMassWheel, 6, 7>::new(tr, spec.priors.point_mass_wheel()?)?
                    .with_levels(levels)?
                    .with_force(integrator.force)
                    .with_velocity(velocity),
            )
        }
        ModelKind::TwoWheel => {
            let tr = transitions::<6>(trajectories, &legs, substeps)?;
            if tr.is_empty() {
                return Err(none(0));
            }
            Box::new(
                Posterior::<TwoWheel, 6, 11>::new(tr, spec.priors.two_wheel()?)?
                    .with_levels(levels)?
                    .with_force(integrator.force)
                    .with_velocity(velocity),
            )
        }
        ModelKind::FrictionOnly => {
            let tr = transitions::<3>(trajectories, &legs, substeps)?;
            if tr.is_empty() {
                return Err(none(0));
            }
            Box::new(
                Posterior::<FrictionOnly, 3, 6>::new(tr, spec.priors.friction_only()?)?
                    .with_levels(levels)?
                    .with_force(integrator.force)
                    .with_velocity(velocity),
            )
        }
    })
}
