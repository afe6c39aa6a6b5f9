//! Model evaluation on held-out trajectories: prediction from the measured start with measured forces, without
//! feedback and with the state reset to the measured one every few seconds, and the final displacement error.

use crate::data::Trajectory;
use crate::density::{DEFAULT_LEVELS, Integrator};
use crate::error::LearnError;
use caster_model::{
    Dynamics, FrictionOnly, FrictionOnlyParams, ModelKind, ParamSet, PointMassWheel, PointMassWheelParams, StepConfig,
    TwoWheel, TwoWheelParams, Vec2,
};

/// Measured and predicted poses of one trajectory over the evaluated samples.
#[derive(Clone, Debug, PartialEq)]
pub struct Rollout {
    /// Sample times [s].
    pub t: Vec<f64>,
    /// Measured poses.
    pub actual: Vec<[f64; 3]>,
    /// Predicted without feedback.
    pub open_loop: Vec<[f64; 3]>,
    /// Predicted with the state reset to the measured one every feedback period.
    pub feedback: Vec<[f64; 3]>,
}

/// The final displacement errors of one trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prediction {
    /// |predicted − actual| position at the end, without feedback [m].
    pub open_loop: f64,
    /// The same with feedback [m].
    pub feedback: f64,
}

impl Rollout {
    /// |predicted − actual displacement| at the last sample, for both predictions. Both start at the
    /// measured pose, so this is the distance between the predicted and measured end positions.
    pub fn final_errors(&self) -> Prediction {
        let (a, o, f) = (
            self.actual[self.actual.len() - 1],
            self.open_loop[self.open_loop.len() - 1],
            self.feedback[self.feedback.len() - 1],
        );
        Prediction {
            open_loop: ((o[0] - a[0]).powi(2) + (o[1] - a[1]).powi(2)).sqrt(),
            feedback: ((f[0] - a[0]).powi(2) + (f[1] - a[1]).powi(2)).sqrt(),
        }
    }
}

fn roll<M: Dynamics<NX, NP>, const NX: usize, const NP: usize>(
    traj: &Trajectory,
    legs: &[Vec2<f64>],
    p: &M::Params<f64>,
    period: f64,
    substeps: u32,
) -> Result<Rollout, LearnError> {
    traj.check_legs(legs.len())?;
    if let Some(leg) = legs.iter().find(|l| !(l.x.is_finite() && l.y.is_finite())) {
        return Err(LearnError::Settings(format!(
            "leg position ({}, {}) is not finite",
            leg.x, leg.y
        )));
    }
    // Every model is evaluated over the same samples, 1..=n−2, where the
    // inertial models have a central-difference velocity.
    let (first, last) = (1, traj.len() - 2);
    // The learner's own integrator: the same Richardson runs and force over the step.
    let weights = Integrator::new(substeps, DEFAULT_LEVELS)?.weights();
    let mut out = Rollout {
        t: Vec::new(),
        actual: Vec::new(),
        open_loop: Vec::new(),
        feedback: Vec::new(),
    };
    let mut open = traj.state::<NX>(first);
    let mut fb = open;
    let mut last_reset = traj.t[first];
    let pose = |x: &nalgebra::SVector<f64, NX>| [x[0], x[1], x[2]];
    for i in first..=last {
        if i > first && traj.t[i] - last_reset >= period - 1e-9 {
            fb = traj.state::<NX>(i);
            last_reset = traj.t[i];
        }
        out.t.push(traj.t[i]);
        out.actual.push(traj.pose[i]);
        out.open_loop.push(pose(&open));
        out.feedback.push(pose(&fb));
        if i == last {
            break;
        }
        let leg = legs[traj.leg[i]];
        let u = crate::density::interval_force(traj, i);
        let profile = crate::density::force_profile(traj, i, true);
        let cfg = StepConfig::new(traj.t[i + 1] - traj.t[i], substeps)?;
        open = Integrator::extrapolate::<M, f64, NX, NP>(&weights, &open, &u, Some(&profile), &leg, p, &cfg)?;
        fb = Integrator::extrapolate::<M, f64, NX, NP>(&weights, &fb, &u, Some(&profile), &leg, p, &cfg)?;
        // Parameters inside their domain can still be beyond what the step
        // resolves (a friction of 1e300): a rollout gone non-finite is no
        // prediction, and its error no number to average.
        if !open.iter().chain(fb.iter()).all(|v| v.is_finite()) {
            return Err(LearnError::Settings(format!(
                "{}: the prediction went non-finite at {} s; the parameters are beyond what the step resolves",
                traj.origin,
                traj.t[i + 1]
            )));
        }
    }
    Ok(out)
}

/// Predicts a trajectory with model `kind` and parameters `params` (its Φ
/// in the flat order; extra entries such as noise scales are ignored) from
/// the measured state at sample 1, driven by the measured forces, without
/// feedback and with a reset to the measured state every `period` seconds.
/// Each step is the learner's: [`DEFAULT_LEVELS`] Richardson runs from
/// `substeps` substeps, under the Catmull–Rom force between the samples.
pub fn predict(
    kind: ModelKind,
    params: &[f64],
    legs: &[Vec2<f64>],
    traj: &Trajectory,
    period: f64,
    substeps: u32,
) -> Result<Rollout, LearnError> {
    traj.check()?;
    // Samples 1..=n−2 are predicted (the ends have no central-difference
    // velocity), so three samples give no step at all, and an error of
    // exactly 0 that would pull the mean down.
    if traj.len() < 4 {
        return Err(LearnError::TooShort {
            origin: traj.origin.clone(),
            samples: traj.len(),
            needs: 4,
            purpose: "a prediction of one step",
        });
    }
    // An infinite period never resets (the feedback rollout is the open
    // loop's); zero or less would reset at every sample and hide all error.
    if period.is_nan() || period <= 0.0 {
        return Err(LearnError::Settings(format!(
            "the feedback period is {period} s; it must be positive (infinite for no feedback)"
        )));
    }
    fn take<const N: usize>(params: &[f64]) -> Result<[f64; N], LearnError> {
        params
            .get(..N)
            .and_then(|s| s.try_into().ok())
            .ok_or_else(|| LearnError::Settings(format!("need {N} parameters, got {}", params.len())))
    }
    match kind {
        ModelKind::PointMassWheel => {
            let p = PointMassWheelParams::from_array(take::<7>(params)?);
            p.validate()?;
            roll::<PointMassWheel, 6, 7>(traj, legs, &p, period, substeps)
        }
        ModelKind::TwoWheel => {
            let p = TwoWheelParams::from_array(take::<11>(params)?);
            p.validate()?;
            roll::<TwoWheel, 6, 11>(traj, legs, &p, period, substeps)
        }
        ModelKind::FrictionOnly => {
            let p = FrictionOnlyParams::from_array(take::<6>(params)?);
            p.validate()?;
            roll::<FrictionOnly, 3, 6>(traj, legs, &p, period, substeps)
        }
    }
}

/// Final displacement errors of every trajectory (see [`predict`]).
pub fn evaluate(
    kind: ModelKind,
    params: &[f64],
    legs: &[Vec2<f64>],
    trajectories: &[Trajectory],
    period: f64,
    substeps: u32,
) -> Result<Vec<Prediction>, LearnError> {
    trajectories
        .iter()
        .map(|t| predict(kind, params, legs, t, period, substeps).map(|r| r.final_errors()))
        .collect()
}
