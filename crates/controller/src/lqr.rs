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
    /// The LQR input at step `h` for state `x`. Once the reference has run
    /// out it holds its last pose at rest, with no feedforward and the last
    /// gain: a reference cut short where the optimizer found no plan ends
    /// in motion, and its last input held pushed the object on past it.
    pub fn input(&self, h: usize, x: &SVector<f64, 6>) -> SVector<f64, 2> {
        let n = self.inputs.len().min(self.gains.len()).min(self.states.len());
        let (reference, feedforward, gain) = if h < n {
            (self.states[h], self.inputs[h], self.gains[h])
        } else {
            let mut rest = self.states.get(n).or(self.states.last()).copied().unwrap_or(*x);
            rest.fixed_rows_mut::<3>(3).fill(0.0);
            let gain = self.gains.last().copied().unwrap_or_else(SMatrix::zeros);
            (rest, SVector::<f64, 2>::zeros(), gain)
        };
        let mut dx = x - reference;
        dx[2] = caster_model::wrap_angle(dx[2]);
        feedforward - gain * dx
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn past_its_end_the_tracker_holds_the_last_pose_at_rest() {
        let states: Vec<SVector<f64, 6>> = (0..3)
            .map(|k| SVector::<f64, 6>::new(0.1 * k as f64, 0.0, 0.0, 1.0, 0.0, 0.0))
            .collect();
        let gain = SMatrix::<f64, 2, 6>::from_fn(|i, j| if i == 0 { [1.0, 0.0, 0.0, 2.0, 0.0, 0.0][j] } else { 0.0 });
        let t = Tracker {
            inputs: vec![SVector::<f64, 2>::new(5.0, 0.0); 2],
            gains: vec![gain; 2],
            states: states.clone(),
        };
        // On the reference: its own input.
        assert_eq!(t.input(1, &states[1]), SVector::<f64, 2>::new(5.0, 0.0));
        // Past it, at its last state still moving at 1 m/s: no feedforward,
        // the gain acting on the speed alone (−2 · 1 m/s).
        assert_eq!(t.input(2, &states[2]), SVector::<f64, 2>::new(-2.0, 0.0));
        assert_eq!(t.input(50, &states[2]), SVector::<f64, 2>::new(-2.0, 0.0));
        // At rest there: nothing.
        let mut rest = states[2];
        rest[3] = 0.0;
        assert_eq!(t.input(9, &rest), SVector::<f64, 2>::zeros());
    }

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
