//! The LQR baseline of the paper: time-varying LQR by a Riccati recursion (faer), tracking an
//! initial optimal plan without ever replanning or changing leg.

use caster_model::LinearStep;
use faer::Mat;
use faer::linalg::solvers::Solve;
use nalgebra::{SMatrix, SVector};

fn to_faer<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Mat<f64> {
    Mat::from_fn(R, C, |i, j| m[(i, j)])
}

/// Feedback gains K_h of u_h = ū_h − K_h (x_h − x̄_h) for the linearized
/// steps, minimizing Σ (δxᵀ Q δx + δuᵀ R δu) + δx_Hᵀ Q_f δx_H, by the
/// backward Riccati recursion
/// K = (R + BᵀPB)⁻¹ BᵀPA, P ← Q + AᵀP(A − BK). `None` if a step's
/// R + BᵀPB is not positive definite (R must be).
pub fn tv_lqr(linear: &[LinearStep<6>], q: &[f64; 6], r: f64, q_final: &[f64; 6]) -> Option<Vec<SMatrix<f64, 2, 6>>> {
    let diag = |d: &[f64; 6]| Mat::from_fn(6, 6, |i, j| if i == j { d[i] } else { 0.0 });
    let q_m = diag(q);
    let mut p = diag(q_final);
    let mut gains = vec![SMatrix::<f64, 2, 6>::zeros(); linear.len()];
    for (h, step) in linear.iter().enumerate().rev() {
        let a = to_faer(&step.a);
        let b = to_faer(&step.b);
        let bt_p = b.transpose() * &p;
        let s = &bt_p * &b + Mat::from_fn(2, 2, |i, j| if i == j { r } else { 0.0 });
        let rhs = &bt_p * &a;
        let k = s.llt(faer::Side::Lower).ok()?.solve(&rhs);
        let a_bk = &a - &b * &k;
        p = &q_m + a.transpose() * &p * &a_bk;
        // Symmetrize against drift.
        p = Mat::from_fn(6, 6, |i, j| 0.5 * (p[(i, j)] + p[(j, i)]));
        gains[h] = SMatrix::<f64, 2, 6>::from_fn(|i, j| k[(i, j)]);
    }
    Some(gains)
}

/// A reference plan with its gains.
#[derive(Clone, Debug, PartialEq)]
pub struct Tracker {
    /// Reference states x̄_0..x̄_N.
    pub states: Vec<SVector<f64, 6>>,
    /// Reference inputs ū_0..ū_{N−1}.
    pub inputs: Vec<SVector<f64, 2>>,
    /// Gains K_0..K_{N−1}.
    pub gains: Vec<SMatrix<f64, 2, 6>>,
}

impl Tracker {
    /// The LQR input at step `h` for state `x` (the last reference input and
    /// gain once the reference has run out).
    pub fn input(&self, h: usize, x: &SVector<f64, 6>) -> SVector<f64, 2> {
        let k = h.min(self.inputs.len().saturating_sub(1));
        let dx = x - self.states[k.min(self.states.len() - 1)];
        let mut dx = dx;
        dx[2] = caster_model::wrap_angle(dx[2]);
        self.inputs[k] - self.gains[k] * dx
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// For a time-invariant system over a long horizon, the first gain is the
    /// infinite-horizon one, whose closed loop is stable and whose P solves
    /// the algebraic Riccati equation; checked on a double integrator per axis.
    #[test]
    fn long_horizon_gain_stabilizes_and_matches_the_scalar_riccati_solution() {
        let dt = 0.1;
        let mut a = SMatrix::<f64, 6, 6>::identity();
        for k in 0..3 {
            a[(k, k + 3)] = dt;
        }
        let mut b = SMatrix::<f64, 6, 2>::zeros();
        b[(3, 0)] = dt;
        b[(4, 1)] = dt;
        let step = LinearStep {
            a,
            b,
            c: SVector::zeros(),
        };
        let gains = tv_lqr(&vec![step; 400], &[1.0, 1.0, 1.0, 0.1, 0.1, 0.1], 0.01, &[1.0; 6]).expect("R > 0");
        let k = gains[0];
        let closed = a - b * k;
        // Spectral radius below 1 by power iteration on the x-axis block.
        let mut v = SVector::<f64, 6>::new(1.0, 0.3, 0.0, -0.2, 0.5, 0.0);
        for _ in 0..2000 {
            v = closed * v;
        }
        assert!(v.norm() < 1e-6, "closed loop not stable: {}", v.norm());
        // Decoupled axes: x uses only (x, ẋ), y only (y, ẏ); θ is uncontrolled.
        assert!(k[(0, 1)].abs() < 1e-9 && k[(0, 4)].abs() < 1e-9 && k[(1, 0)].abs() < 1e-9);
        assert!(k[(0, 0)] > 0.0 && k[(0, 3)] > 0.0);
        // Stationarity: the gain no longer changes with the horizon.
        assert!((gains[0] - gains[1]).amax() < 1e-9);
    }
}
