//! Exact Jacobians of the discrete step by forward-mode duals, and linearization along a nominal trajectory.

use crate::dual::GradDual;
use crate::dynamics::{Dynamics, StepConfig};
use crate::error::ModelError;
use crate::math::{Vec2, Vector};
use crate::params::ParamSet;
use nalgebra::{Const, SMatrix, U1};
use num_dual::DualSVec64;

/// The step and its Jacobians at one point: f, A = ∂f/∂x, B = ∂f/∂u.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jacobians<const NX: usize> {
    /// f(x, u): the next state.
    pub f: Vector<f64, NX>,
    /// ∂f/∂x.
    pub a: SMatrix<f64, NX, NX>,
    /// ∂f/∂u, u = (F_x, F_y).
    pub b: SMatrix<f64, NX, 2>,
}

/// One step of the affine model x_{h+1} ≈ A_h x_h + B_h u_h + c_h.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearStep<const NX: usize> {
    /// A_h = ∂f/∂x at the nominal point.
    pub a: SMatrix<f64, NX, NX>,
    /// B_h = ∂f/∂u at the nominal point.
    pub b: SMatrix<f64, NX, 2>,
    /// c_h = f(x̄, ū) − A_h x̄ − B_h ū, so the model is exact at the nominal point.
    pub c: Vector<f64, NX>,
}

fn lift_params<M, T, const NX: usize, const NP: usize>(p: &M::Params<f64>) -> M::Params<T>
where
    M: Dynamics<NX, NP>,
    T: crate::math::Scalar,
{
    M::Params::<T>::from_array(p.to_array().map(T::from))
}

/// f, ∂f/∂x and ∂f/∂u at (x, u), exact to rounding.
///
/// Two passes through the step, on [`GradDual`] lanes: NX seeded with x,
/// then 2 with u. num-dual's `DualSVec64` gives the same numbers
/// (`tests/jacobians.rs`), but its lanes are an `Option` every operation branches on, and
/// this runs for every horizon step of every MPC solve.
pub fn jacobians<M: Dynamics<NX, NP>, const NX: usize, const NP: usize>(
    x: &Vector<f64, NX>,
    u: &Vec2<f64>,
    leg: &Vec2<f64>,
    p: &M::Params<f64>,
    cfg: &StepConfig,
) -> Jacobians<NX> {
    let seeded_x: Vector<GradDual<NX>, NX> = Vector::from_fn(|i, _| GradDual::variable(x[i], i));
    let u_x = u.map(GradDual::<NX>::constant);
    let out_x = M::step(&seeded_x, &u_x, leg, &lift_params::<M, _, NX, NP>(p), cfg);

    let seeded_u: Vec2<GradDual<2>> = Vec2::from_fn(|i, _| GradDual::variable(u[i], i));
    let x_u = x.map(GradDual::<2>::constant);
    let out_u = M::step(&x_u, &seeded_u, leg, &lift_params::<M, _, NX, NP>(p), cfg);

    Jacobians {
        f: out_x.map(|d| d.re),
        a: SMatrix::from_fn(|r, col| out_x[r].eps[col]),
        b: SMatrix::from_fn(|r, col| out_u[r].eps[col]),
    }
}

/// f and ∂f/∂Φ at (x, u): the learner's gradient of one transition.
pub fn param_jacobian<M: Dynamics<NX, NP>, const NX: usize, const NP: usize>(
    x: &Vector<f64, NX>,
    u: &Vec2<f64>,
    leg: &Vec2<f64>,
    p: &M::Params<f64>,
    cfg: &StepConfig,
) -> (Vector<f64, NX>, SMatrix<f64, NX, NP>) {
    let flat = p.to_array();
    let seeded = M::Params::<DualSVec64<NP>>::from_array(std::array::from_fn(|i| {
        DualSVec64::<NP>::from_re(flat[i]).derivative(i)
    }));
    let out = M::step(
        &x.map(DualSVec64::<NP>::from_re),
        &u.map(DualSVec64::<NP>::from_re),
        leg,
        &seeded,
        cfg,
    );
    (
        out.map(|d| d.re),
        SMatrix::from_fn(|r, col| out[r].eps.unwrap_generic(Const::<NP>, U1)[col]),
    )
}

/// Linearizes the step along a nominal trajectory of `H + 1` states and `H`
/// inputs, returning (A_h, B_h, c_h) for h = 0..H. The grasped leg is the
/// same for the whole horizon, as the paper's planner assumes.
pub fn linearize<M: Dynamics<NX, NP>, const NX: usize, const NP: usize>(
    states: &[Vector<f64, NX>],
    inputs: &[Vec2<f64>],
    leg: &Vec2<f64>,
    p: &M::Params<f64>,
    cfg: &StepConfig,
) -> Result<Vec<LinearStep<NX>>, ModelError> {
    if states.len() != inputs.len() + 1 {
        return Err(ModelError::TrajectoryLength {
            states: states.len(),
            inputs: inputs.len(),
        });
    }
    // A massless or NaN model would give finite nonsense or NaN rows to the MPC.
    crate::params::check_params::<M::Params<f64>, NP>(p)?;
    let non_finite = |what, index| ModelError::NonFinite { what, index };
    if !leg.iter().all(|v| v.is_finite()) {
        return Err(non_finite("leg", 0));
    }
    if let Some(h) = states.iter().position(|x| !x.iter().all(|v| v.is_finite())) {
        return Err(non_finite("state", h));
    }
    if let Some(h) = inputs.iter().position(|u| !u.iter().all(|v| v.is_finite())) {
        return Err(non_finite("input", h));
    }
    states
        .iter()
        .zip(inputs)
        .enumerate()
        .map(|(h, (x, u))| {
            let j = jacobians::<M, NX, NP>(x, u, leg, p, cfg);
            let step = LinearStep {
                a: j.a,
                b: j.b,
                c: j.f - j.a * x - j.b * u,
            };
            // Finite inputs can still overflow (a step of 1e300 s).
            let finite = step
                .a
                .iter()
                .chain(step.b.iter())
                .chain(step.c.iter())
                .all(|v| v.is_finite());
            if finite {
                Ok(step)
            } else {
                Err(non_finite("linearization", h))
            }
        })
        .collect()
}
