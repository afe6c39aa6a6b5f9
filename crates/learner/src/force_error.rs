//! The force-error likelihood: the force the measured motion needs (the model crate's inverse dynamics) against the force measured, with the one-axis sensor's unseen lateral force integrated out.
//!
//! Why it exists beside the paper's one-step prediction likelihood
//! ([`crate::Posterior`]) is in `docs/learner.md` ("The force-error
//! likelihood"): when the measured force has errors larger than the
//! inertial force m·a, a likelihood that predicts motion from force prefers
//! a model whose force does nothing, which is a heavy one; a likelihood on
//! the force puts the sensor's errors on the side of the equation they are on.

use crate::data::Trajectory;
use crate::density::{DensityError, LogDensity, ParamDual, check_priors, prior_terms};
use crate::error::LearnError;
use crate::transform::ParamTransform;
use caster_model::GradDual;
use caster_model::{DataState, Dynamics, ParamSet, Prior, Vec2};
use nalgebra::{DMatrix, SVector};
use std::marker::PhantomData;

/// How motion is differentiated: a local cubic fitted by least squares to
/// the poses (and the force) over `window` samples centred on each kept
/// sample, in the samples' own times (a Savitzky–Golay filter when they are
/// evenly spaced), keeping every `stride`-th sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Smoother {
    /// Samples per fit, odd, at least 5.
    pub window: usize,
    /// Keep every `stride`-th centre: neighbouring fits share samples, so
    /// their residuals are correlated, and keeping all of them would count
    /// the same information several times.
    pub stride: usize,
}

impl Smoother {
    /// 9 samples (0.9 s at the datasets' 10 Hz; `docs/learner.md` has the
    /// window's measured effect) and every 4th centre.
    pub const DEFAULT: Smoother = Smoother { window: 9, stride: 4 };

    /// Checks the window is odd and at least 5 (a cubic needs 4 points and a
    /// residual) and the stride positive.
    pub fn validate(&self) -> Result<(), LearnError> {
        if self.window < 5 || self.window.is_multiple_of(2) {
            return Err(LearnError::Settings(format!(
                "smoothing window {} must be odd and at least 5",
                self.window
            )));
        }
        if self.stride == 0 {
            return Err(LearnError::Settings("smoothing stride must be at least 1".into()));
        }
        Ok(())
    }
}

impl Default for Smoother {
    fn default() -> Self {
        Smoother::DEFAULT
    }
}

/// One smoothed sample: state, its rate, the measured force and the direction it was not measured in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceSample<const NX: usize> {
    /// The state: pose for NX = 3, pose and velocity for NX = 6.
    pub state: DataState<NX>,
    /// Its time derivative: pose rate for NX = 3, velocity and acceleration for NX = 6.
    pub rate: SVector<f64, NX>,
    /// The smoothed measured force on the leg, world frame [N].
    pub force: Vec2<f64>,
    /// The unit world direction across the gripper axis, which the sensor does not see.
    pub lateral: Vec2<f64>,
    /// The grasped leg in the object frame [m].
    pub leg: Vec2<f64>,
}

/// Local cubic weights: row k maps the window's values to the k-th
/// derivative at the centre (k = 0, 1, 2), for the centre-relative times `tau`.
fn cubic_weights(tau: &[f64]) -> Option<DMatrix<f64>> {
    // Scale time to about unit range so the normal equations stay well conditioned.
    let scale = tau.iter().fold(0.0_f64, |m, t| m.max(t.abs())).max(1e-12);
    let v = DMatrix::from_fn(tau.len(), 4, |r, c| (tau[r] / scale).powi(c as i32));
    let normal = v.transpose() * &v;
    let hat = normal.try_inverse()? * v.transpose();
    Some(DMatrix::from_fn(3, tau.len(), |k, j| match k {
        0 => hat[(0, j)],
        1 => hat[(1, j)] / scale,
        _ => 2.0 * hat[(2, j)] / (scale * scale),
    }))
}

/// The smoothed samples of every trajectory, for a state of dimension `NX`.
///
/// A window that spans a change of grasped leg is skipped (the force jumps
/// there); a trajectory shorter than the window gives no samples.
pub fn force_samples<const NX: usize>(
    trajectories: &[Trajectory],
    legs: &[Vec2<f64>],
    smoother: Smoother,
) -> Result<Vec<ForceSample<NX>>, LearnError> {
    crate::data::state_dimension::<NX>()?;
    smoother.validate()?;
    let h = smoother.window / 2;
    let mut out = Vec::new();
    for traj in trajectories {
        traj.check()?;
        traj.check_legs(legs.len())?;
        if traj.len() < smoother.window {
            continue;
        }
        for i in (h..traj.len() - h).step_by(smoother.stride) {
            let window = i - h..=i + h;
            let leg_index = traj.leg[i];
            if traj.leg[window.clone()].iter().any(|&l| l != leg_index) {
                continue;
            }
            // In range: every sample's leg was checked above.
            let leg = legs[leg_index];
            let tau: Vec<f64> = window.clone().map(|j| traj.t[j] - traj.t[i]).collect();
            let w = cubic_weights(&tau).ok_or_else(|| LearnError::Data {
                origin: traj.origin.clone(),
                line: i + 2,
                reason: "the sample times around this line do not determine a local cubic".into(),
            })?;
            let fit = |k: usize, value: &dyn Fn(usize) -> f64| -> f64 {
                window.clone().enumerate().map(|(c, j)| w[(k, c)] * value(j)).sum()
            };
            let pose: [[f64; 3]; 3] = std::array::from_fn(|k| std::array::from_fn(|a| fit(k, &|j| traj.pose[j][a])));
            let force = Vec2::new(fit(0, &|j| traj.force[j][0]), fit(0, &|j| traj.force[j][1]));
            let heading = traj.robot_heading[i];
            let (x, rate) = if NX == 6 {
                (
                    SVector::<f64, NX>::from_fn(|r, _| pose[r / 3][r % 3]),
                    SVector::<f64, NX>::from_fn(|r, _| pose[1 + r / 3][r % 3]),
                )
            } else {
                (
                    SVector::<f64, NX>::from_fn(|r, _| pose[0][r]),
                    SVector::<f64, NX>::from_fn(|r, _| pose[1][r]),
                )
            };
            out.push(ForceSample {
                state: DataState::new(x),
                rate,
                force,
                lateral: Vec2::new(-heading.sin(), heading.cos()),
                leg,
            });
        }
    }
    Ok(out)
}

/// Names of the force-error likelihood's noise scales, in the unconstrained vector's order.
pub const FORCE_NOISE_NAMES: [&str; 3] = ["sigma_force", "sigma_torque", "sigma_lateral"];

/// Half-normal prior scales of σ_force [N], σ_torque [N m] and σ_lateral [N].
const FORCE_NOISE_SCALES: [f64; 3] = [10.0, 5.0, 10.0];

/// The posterior of model `M`'s Φ under the force-error likelihood.
///
/// Each sample's residual r = M ν̇ + D ν − Q_r(F) (`Dynamics::force_residual`)
/// is Gaussian with covariance diag(σ_f², σ_f², σ_τ²) + σ_lat² b bᵀ, where
/// b = −Q_r(e_⊥) is the generalized force of a unit force across the
/// gripper axis: the sensor's unseen lateral force as a zero-mean Gaussian
/// of scale σ_lat, integrated out. Unconstrained vector: the NP
/// interval-transformed parameters, then log σ_f, log σ_τ, log σ_lat.
#[derive(Clone, Debug)]
pub struct ForceErrorPosterior<M, const NX: usize, const NP: usize> {
    samples: Vec<ForceSample<NX>>,
    priors: [Prior; NP],
    transform: ParamTransform<NP>,
    initial_sigma: [f64; 3],
    _model: PhantomData<M>,
}

impl<M: Dynamics<NX, NP>, const NX: usize, const NP: usize> ForceErrorPosterior<M, NX, NP> {
    /// Builds the posterior from smoothed samples and the truncated-normal
    /// priors (in the order of the model's parameter names).
    pub fn new(samples: Vec<ForceSample<NX>>, priors: [Prior; NP]) -> Result<Self, LearnError> {
        check_priors::<M, NX, NP>(&priors)?;
        if samples.is_empty() {
            return Err(LearnError::NoData {
                trajectories: 0,
                longest: 0,
            });
        }
        let transform = ParamTransform::new(&priors, M::SUMMED_PAIRS);
        let mut post = ForceErrorPosterior {
            samples,
            priors,
            transform,
            initial_sigma: [1.0, 0.3, 1.0],
            _model: PhantomData,
        };
        // Start σ_f and σ_τ at the residual RMS of the prior means, so warm-up
        // does not spend its first trajectories rescaling them.
        let means = M::Params::<f64>::from_array(priors.map(|p| p.mean));
        let (mut ss_f, mut ss_t) = (0.0, 0.0);
        for s in &post.samples {
            let r = M::force_residual(&s.state, &s.rate, &s.force, &s.leg, &means);
            ss_f += r[0] * r[0] + r[1] * r[1];
            ss_t += r[2] * r[2];
        }
        let n = post.samples.len() as f64;
        for (slot, rms, scale) in [
            (0, (ss_f / (2.0 * n)).sqrt(), FORCE_NOISE_SCALES[0]),
            (1, (ss_t / n).sqrt(), FORCE_NOISE_SCALES[1]),
        ] {
            if rms.is_finite() && rms > 0.0 {
                post.initial_sigma[slot] = rms.min(scale);
            }
        }
        Ok(post)
    }

    /// The samples it was built from.
    pub fn samples(&self) -> &[ForceSample<NX>] {
        &self.samples
    }

    fn check_dimensions(&self, z: &[f64], grad: &[f64]) -> Result<(), DensityError> {
        let dim = NP + 3;
        if z.len() != dim || grad.len() != dim {
            return Err(DensityError::Dimension {
                got: z.len().min(grad.len()),
                expected: dim,
            });
        }
        Ok(())
    }

    /// The log density and its gradient: the model's equations on Φ's `NP`
    /// [`GradDual`] lanes, and the Gaussian's derivatives with respect to
    /// the residual, the lateral direction and the three log σ by hand.
    ///
    /// Why by hand: carried on dual lanes, this likelihood's 30 or so
    /// operations per sample on NP + 3 lanes cost about as much as the
    /// residual itself (a third of the learner's time in `perf`). By hand
    /// it is six multiply-adds of NP lanes per sample. The formulas are
    /// below; [`Self::log_density_reference`] computes the same on duals
    /// throughout, and the tests hold the two together and against central
    /// differences.
    fn log_density_fast(&self, z: &[f64], grad: &mut [f64]) -> Result<f64, DensityError> {
        self.check_dimensions(z, grad)?;
        let phi = self.transform.forward(z);
        let seeded = M::Params::<GradDual<NP>>::from_array(std::array::from_fn(|j| GradDual::variable(phi[j], j)));
        let w = [z[NP], z[NP + 1], z[NP + 2]];
        let (inv_f, inv_t, s_lat) = ((-2.0 * w[0]).exp(), (-2.0 * w[1]).exp(), (2.0 * w[2]).exp());
        let d = [inv_f, inv_f, inv_t];
        let mut value = 0.0;
        let mut dphi = [0.0; NP];
        // ∂/∂(1/σ_f²), ∂/∂(1/σ_τ²) and ∂/∂σ_lat² of the sum.
        let (mut by_inv_f, mut by_inv_t, mut by_s) = (0.0, 0.0, 0.0);
        for sample in &self.samples {
            let r = M::force_residual(&sample.state, &sample.rate, &sample.force, &sample.leg, &seeded);
            // b = residual(F + e_⊥) − residual(F) = −Q_r(e_⊥).
            let q = M::generalized_force(&sample.state, &sample.lateral, &sample.leg, &seeded);
            let rv = r.map(|v| v.re);
            let b = q.map(|v| -v.re);
            // Sherman–Morrison for Σ = D₀ + s b bᵀ, D₀ = diag(1/d):
            // t = −½ (rᵀD₀⁻¹r − s (bᵀD₀⁻¹r)²/(1 + s bᵀD₀⁻¹b) + log(1 + s bᵀD₀⁻¹b)).
            let (mut quad, mut br, mut bb) = (0.0, 0.0, 0.0);
            for k in 0..3 {
                quad += d[k] * rv[k] * rv[k];
                br += d[k] * b[k] * rv[k];
                bb += d[k] * b[k] * b[k];
            }
            let den = 1.0 + s_lat * bb;
            value += -0.5 * (quad - s_lat * br * br / den + den.ln());
            // ∂t/∂br = g and ∂t/∂bb = −h/2, with:
            let g = s_lat * br / den;
            let h = g * g + s_lat / den;
            for k in 0..3 {
                // ∂t/∂r_k = d_k (g b_k − r_k); ∂t/∂b_k = d_k (g r_k − h b_k), and ∂b_k = −∂q_k.
                let by_r = d[k] * (g * b[k] - rv[k]);
                let by_q = -d[k] * (g * rv[k] - h * b[k]);
                for j in 0..NP {
                    dphi[j] += by_r * r[k].eps[j] + by_q * q[k].eps[j];
                }
                let by_d = -0.5 * rv[k] * rv[k] + g * b[k] * rv[k] - 0.5 * h * b[k] * b[k];
                if k < 2 {
                    by_inv_f += by_d;
                } else {
                    by_inv_t += by_d;
                }
            }
            by_s += -0.5 * (bb / den - br * br / (den * den));
        }
        // log det D₀ summed over samples: n (2 log σ_f + log σ_τ).
        let n = self.samples.len() as f64;
        value -= (2.0 * w[0] + w[1]) * n;
        let mut lanes = [0.0; 3];
        // 1/σ² = e^{−2w} and σ_lat² = e^{2w}.
        lanes[0] = -2.0 * inv_f * by_inv_f - 2.0 * n;
        lanes[1] = -2.0 * inv_t * by_inv_t - n;
        lanes[2] = 2.0 * s_lat * by_s;
        let all: Vec<f64> = dphi.iter().chain(&lanes).copied().collect();
        self.finish(value, &phi, z, &all, grad)
    }

    /// The log density and its gradient on the dual type `D` of `NL` = NP +
    /// 3 lanes (Φ, then the three log σ) throughout: the reference.
    fn log_density_with<D: ParamDual<NL>, const NL: usize>(
        &self,
        z: &[f64],
        grad: &mut [f64],
    ) -> Result<f64, DensityError> {
        self.check_dimensions(z, grad)?;
        if NL != NP + 3 {
            return Err(DensityError::Dimension {
                got: NL,
                expected: NP + 3,
            });
        }
        let phi = self.transform.forward(z);
        let seeded = M::Params::<D>::from_array(std::array::from_fn(|j| D::seed(phi[j], j)));
        let log_sigma: [D; 3] = std::array::from_fn(|k| D::seed(z[NP + k], NP + k));
        let inv_f = (log_sigma[0] * -2.0).exp();
        let inv_t = (log_sigma[1] * -2.0).exp();
        let s_lat = (log_sigma[2] * 2.0).exp();
        let inv_d = [inv_f, inv_f, inv_t];
        let mut sum = D::from(0.0);
        for s in &self.samples {
            let r = M::force_residual(&s.state, &s.rate, &s.force, &s.leg, &seeded);
            let q = M::generalized_force(&s.state, &s.lateral, &s.leg, &seeded);
            let mut quad = D::from(0.0);
            let mut br = D::from(0.0);
            let mut bb = D::from(0.0);
            for k in 0..3 {
                let b = -q[k];
                let u = b * inv_d[k];
                quad += r[k] * r[k] * inv_d[k];
                br += u * r[k];
                bb += u * b;
            }
            let denom = s_lat * bb + 1.0;
            sum += (quad - s_lat * br * br / denom + denom.ln()) * -0.5;
        }
        let n = self.samples.len() as f64;
        sum -= (log_sigma[0] * 2.0 + log_sigma[1]) * n;
        self.finish(sum.value(), &phi, z, &sum.lanes(), grad)
    }

    /// Adds the priors to the likelihood's value and lanes (∂/∂Φ, then
    /// ∂/∂log σ) and writes the gradient in the unconstrained coordinates.
    fn finish(
        &self,
        likelihood: f64,
        phi: &[f64; NP],
        z: &[f64],
        lanes: &[f64],
        grad: &mut [f64],
    ) -> Result<f64, DensityError> {
        let mut lp = likelihood + prior_terms(&self.priors, &self.transform, phi, z, lanes, grad);
        // Half-normal priors on σ = e^w, with log-Jacobian w.
        for k in 0..3 {
            let w = z[NP + k];
            let s2 = (2.0 * w).exp();
            let scale2 = FORCE_NOISE_SCALES[k] * FORCE_NOISE_SCALES[k];
            lp += -0.5 * s2 / scale2 + w;
            grad[NP + k] = lanes[NP + k] - s2 / scale2 + 1.0;
        }
        if lp.is_finite() && grad.iter().all(|g| g.is_finite()) {
            Ok(lp)
        } else {
            Err(DensityError::NonFinite)
        }
    }

    /// [`LogDensity::log_density`] on num-dual's `DualSVec64` lanes
    /// throughout: the reference the sampling path is tested against.
    pub fn log_density_reference(&self, z: &[f64], grad: &mut [f64]) -> Result<f64, DensityError> {
        match NP {
            6 => self.log_density_with::<num_dual::DualSVec64<9>, 9>(z, grad),
            7 => self.log_density_with::<num_dual::DualSVec64<10>, 10>(z, grad),
            11 => self.log_density_with::<num_dual::DualSVec64<14>, 14>(z, grad),
            _ => Err(DensityError::Dimension { got: NP, expected: 7 }),
        }
    }
}

impl<M: Dynamics<NX, NP>, const NX: usize, const NP: usize> LogDensity for ForceErrorPosterior<M, NX, NP> {
    fn dim(&self) -> usize {
        NP + 3
    }

    fn names(&self) -> Vec<String> {
        M::Params::<f64>::NAMES
            .iter()
            .chain(&FORCE_NOISE_NAMES)
            .map(|s| s.to_string())
            .collect()
    }

    fn log_density(&self, z: &[f64], grad: &mut [f64]) -> Result<f64, DensityError> {
        self.log_density_fast(z, grad)
    }

    fn constrain(&self, z: &[f64]) -> Vec<f64> {
        self.transform
            .forward(z)
            .into_iter()
            .chain(z[NP..].iter().map(|w| w.exp()))
            .collect()
    }

    fn support(&self) -> Vec<(f64, f64)> {
        self.priors
            .iter()
            .map(|p| (p.lower, p.upper))
            .chain(std::iter::repeat_n((0.0, f64::INFINITY), FORCE_NOISE_NAMES.len()))
            .collect()
    }

    fn initial_point(&self) -> Vec<f64> {
        let mut z = self.transform.start(&self.priors);
        z.extend(self.initial_sigma.iter().map(|s| s.ln()));
        z
    }
}

/// A model family's posterior for an object under the force-error
/// likelihood, boxed over the model (the counterpart of [`crate::posterior`]).
pub fn force_error_posterior(
    kind: caster_model::ModelKind,
    spec: &caster_model::ObjectSpec,
    trajectories: &[Trajectory],
    smoother: Smoother,
) -> Result<Box<dyn LogDensity>, LearnError> {
    use caster_model::{FrictionOnly, ModelKind, PointMassWheel, TwoWheel};
    // The legs' positions enter every residual: a NaN one would otherwise
    // surface as a log density that is not finite, naming no leg.
    spec.validate_geometry().map_err(LearnError::Object)?;
    let legs: Vec<Vec2<f64>> = spec
        .legs
        .iter()
        .map(|l| Vec2::new(l.position[0], l.position[1]))
        .collect();
    let none = || LearnError::NoData {
        trajectories: trajectories.len(),
        longest: trajectories.iter().map(Trajectory::len).max().unwrap_or(0),
    };
    Ok(match kind {
        ModelKind::PointMassWheel => {
            let s = force_samples::<6>(trajectories, &legs, smoother)?;
            if s.is_empty() {
                return Err(none());
            }
            Box::new(ForceErrorPosterior::<PointMassWheel, 6, 7>::new(
                s,
                spec.priors.point_mass_wheel()?,
            )?)
        }
        ModelKind::TwoWheel => {
            let s = force_samples::<6>(trajectories, &legs, smoother)?;
            if s.is_empty() {
                return Err(none());
            }
            Box::new(ForceErrorPosterior::<TwoWheel, 6, 11>::new(
                s,
                spec.priors.two_wheel()?,
            )?)
        }
        ModelKind::FrictionOnly => {
            let s = force_samples::<3>(trajectories, &legs, smoother)?;
            if s.is_empty() {
                return Err(none());
            }
            Box::new(ForceErrorPosterior::<FrictionOnly, 3, 6>::new(
                s,
                spec.priors.friction_only()?,
            )?)
        }
    })
}
