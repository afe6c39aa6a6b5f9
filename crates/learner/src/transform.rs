//! The map from the sampler's unconstrained coordinates to Φ: a log-odds interval transform per bounded parameter, and a sum-and-split transform for each pair the model says enters its equations only through its sum.
//!
//! Why the pair transform: the two-wheel model's axle frictions μ_x,r and
//! μ_x,l act only as μ_x,r + μ_x,l (`Dynamics::SUMMED_PAIRS`), so the
//! posterior is a ridge along their difference that only the prior bounds.
//! Where the ridge meets a bound, the per-parameter log-odds transform bends
//! it into a curved valley no mass matrix follows (`docs/learner.md`). With
//! the sum S and the split w as coordinates, the data speak to S alone and w
//! carries the prior's conditional: the same posterior, nearly a product.

use crate::density::Interval;
use caster_model::Prior;

/// Unit interval of a pair's split.
const UNIT: Interval = Interval { lower: 0.0, upper: 1.0 };

/// Unconstrained z ↔ Φ for NP bounded parameters, some of them in pairs.
///
/// A single parameter is θ = l + (u − l) σ(z). A pair (i, j) uses z_i for
/// the sum S = θ_i + θ_j on (l_i + l_j, u_i + u_j) and z_j for the split
/// w = σ(z_j): θ_i = a(S) + (b(S) − a(S)) w and θ_j = S − θ_i, where
/// (a(S), b(S)) = (max(l_i, S − u_j), min(u_i, S − l_j)) is the range of θ_i
/// that keeps both inside their bounds. That is a bijection of ℝ² onto the
/// open rectangle, with |∂(θ_i, θ_j)/∂(S, w)| = b(S) − a(S).
#[derive(Clone, Debug, PartialEq)]
pub struct ParamTransform<const NP: usize> {
    bounds: [Interval; NP],
    pairs: Vec<(usize, usize)>,
}

/// One pair's geometry at a sum S: the range of θ_i and its slopes in S.
struct PairRange {
    a: f64,
    b: f64,
    da: f64,
    db: f64,
}

impl<const NP: usize> ParamTransform<NP> {
    /// The transform of the priors' bounds, pairing `pairs` (indices below NP,
    /// each used at most once; out-of-range or repeated indices are ignored
    /// rather than trusted, so a pair never aliases another coordinate).
    pub fn new(priors: &[Prior; NP], pairs: &[(usize, usize)]) -> Self {
        let bounds = priors.map(|p| Interval {
            lower: p.lower,
            upper: p.upper,
        });
        let mut used = [false; NP];
        let mut kept = Vec::new();
        for &(i, j) in pairs {
            if i < NP && j < NP && i != j && !used[i] && !used[j] {
                used[i] = true;
                used[j] = true;
                kept.push((i, j));
            }
        }
        ParamTransform { bounds, pairs: kept }
    }

    /// The pairs in use, (sum coordinate, split coordinate).
    pub fn pairs(&self) -> &[(usize, usize)] {
        &self.pairs
    }

    fn sum_interval(&self, i: usize, j: usize) -> Interval {
        Interval {
            lower: self.bounds[i].lower + self.bounds[j].lower,
            upper: self.bounds[i].upper + self.bounds[j].upper,
        }
    }

    fn range(&self, i: usize, j: usize, s: f64) -> PairRange {
        let (bi, bj) = (self.bounds[i], self.bounds[j]);
        let (a, da) = if s - bj.upper > bi.lower {
            (s - bj.upper, 1.0)
        } else {
            (bi.lower, 0.0)
        };
        let (b, db) = if s - bj.lower < bi.upper {
            (s - bj.lower, 1.0)
        } else {
            (bi.upper, 0.0)
        };
        PairRange { a, b, da, db }
    }

    /// Φ(z) (the first NP entries of `z`).
    pub fn forward(&self, z: &[f64]) -> [f64; NP] {
        let mut phi: [f64; NP] = std::array::from_fn(|k| self.bounds[k].forward(z[k]));
        for &(i, j) in &self.pairs {
            let s = self.sum_interval(i, j).forward(z[i]);
            let w = UNIT.forward(z[j]);
            let r = self.range(i, j, s);
            phi[i] = r.a + (r.b - r.a) * w;
            phi[j] = s - phi[i];
        }
        phi
    }

    /// z(Φ) for Φ strictly inside its bounds.
    pub fn inverse(&self, phi: &[f64; NP]) -> Vec<f64> {
        let mut z: Vec<f64> = (0..NP).map(|k| self.bounds[k].inverse(phi[k])).collect();
        for &(i, j) in &self.pairs {
            let s = phi[i] + phi[j];
            let r = self.range(i, j, s);
            z[i] = self.sum_interval(i, j).inverse(s);
            z[j] = UNIT.inverse((phi[i] - r.a) / (r.b - r.a));
        }
        z
    }

    /// A start strictly inside the bounds at the prior means (a mean on a
    /// bound, μ = 0 at lower = 0, has no finite coordinate): each mean moved
    /// 0.1 % of its width inside, and a pair's split kept 0.1 % inside (0, 1).
    pub fn start(&self, priors: &[Prior; NP]) -> Vec<f64> {
        let phi: [f64; NP] = std::array::from_fn(|k| {
            let b = self.bounds[k];
            let margin = 1e-3 * (b.upper - b.lower);
            priors[k].mean.clamp(b.lower + margin, b.upper - margin)
        });
        let mut z = self.inverse(&phi);
        for &(_, j) in &self.pairs {
            let w = UNIT.forward(z[j]).clamp(1e-3, 1.0 - 1e-3);
            z[j] = UNIT.inverse(w);
        }
        z
    }

    /// log |∂Φ/∂z| at `z`, with the gradient of ℓ(Φ(z)) + log |∂Φ/∂z| in z
    /// written to `grad[..NP]`, given `dphi` = ∂ℓ/∂Φ at Φ(z).
    pub fn chain(&self, z: &[f64], dphi: &[f64; NP], grad: &mut [f64]) -> f64 {
        let mut log_j = 0.0;
        let mut paired = [false; NP];
        for &(i, j) in &self.pairs {
            paired[i] = true;
            paired[j] = true;
            let (ds, log_s, dlog_s) = self.sum_interval(i, j).jacobian(z[i]);
            let (dw, log_w, dlog_w) = UNIT.jacobian(z[j]);
            let s = self.sum_interval(i, j).forward(z[i]);
            let w = UNIT.forward(z[j]);
            let r = self.range(i, j, s);
            let width = r.b - r.a;
            // ∂θ_i/∂S; θ_j = S − θ_i.
            let c = r.da + (r.db - r.da) * w;
            let g_s = dphi[i] * c + dphi[j] * (1.0 - c) + (r.db - r.da) / width;
            let g_w = (dphi[i] - dphi[j]) * width;
            grad[i] = g_s * ds + dlog_s;
            grad[j] = g_w * dw + dlog_w;
            log_j += log_s + log_w + width.ln();
        }
        for k in (0..NP).filter(|&k| !paired[k]) {
            let (dtheta, lj, dlj) = self.bounds[k].jacobian(z[k]);
            log_j += lj;
            grad[k] = dphi[k] * dtheta + dlj;
        }
        log_j
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prior(lower: f64, upper: f64) -> Prior {
        Prior {
            mean: 0.5 * (lower + upper),
            sd: upper - lower,
            lower,
            upper,
        }
    }

    /// Bounds of unequal widths, so a(S) and b(S) change slope at different
    /// sums, and a single parameter between the pair's two.
    fn transform() -> ParamTransform<3> {
        ParamTransform::new(&[prior(0.0, 200.0), prior(-1.0, 2.0), prior(5.0, 60.0)], &[(0, 2)])
    }

    #[test]
    fn the_pair_maps_onto_the_rectangle_and_back() {
        let t = transform();
        for zi in [-30.0, -3.0, -0.2, 0.0, 0.7, 4.0, 30.0] {
            for zj in [-20.0, -1.0, 0.0, 2.5, 20.0] {
                let phi = t.forward(&[zi, 0.3, zj]);
                assert!(
                    (0.0..=200.0).contains(&phi[0]) && (5.0..=60.0).contains(&phi[2]),
                    "{phi:?}"
                );
                if zi.abs() < 10.0 && zj.abs() < 10.0 {
                    let back = t.inverse(&phi);
                    for (a, b) in back.iter().zip([zi, 0.3, zj]) {
                        assert!((a - b).abs() < 1e-9, "z {zi}, {zj}: back {back:?}");
                    }
                }
            }
        }
    }

    /// The log-Jacobian against the determinant of a central-difference Jacobian of `forward`.
    #[test]
    fn log_jacobian_matches_finite_differences() {
        let t = transform();
        let h = 1e-6;
        for z in [[0.1, -0.4, 0.9], [-2.0, 1.0, -1.5], [1.5, 0.0, 3.0], [3.0, 2.0, -0.5]] {
            let mut jac = nalgebra::Matrix3::zeros();
            for c in 0..3 {
                let (mut up, mut down) = (z, z);
                up[c] += h;
                down[c] -= h;
                let (fu, fd) = (t.forward(&up), t.forward(&down));
                for r in 0..3 {
                    jac[(r, c)] = (fu[r] - fd[r]) / (2.0 * h);
                }
            }
            let mut grad = [0.0; 3];
            let log_j = t.chain(&z, &[0.0; 3], &mut grad);
            let fd = jac.determinant().abs().ln();
            assert!((log_j - fd).abs() < 1e-6, "z {z:?}: {log_j} vs {fd}");
        }
    }

    /// The gradient of ℓ(Φ(z)) + log|J| for a smooth ℓ against central differences.
    #[test]
    fn chained_gradient_matches_finite_differences() {
        let t = transform();
        let ell = |p: &[f64; 3]| -0.01 * (p[0] - 30.0).powi(2) + 0.5 * p[1] * p[2] - 0.002 * p[2].powi(2);
        let dell = |p: &[f64; 3]| [-0.02 * (p[0] - 30.0), 0.5 * p[2], 0.5 * p[1] - 0.004 * p[2]];
        let total = |z: &[f64; 3]| {
            let phi = t.forward(z);
            let mut g = [0.0; 3];
            ell(&phi) + t.chain(z, &dell(&phi), &mut g)
        };
        let h = 1e-6;
        for z in [[0.1, -0.4, 0.9], [-2.0, 1.0, -1.5], [1.5, 0.0, 3.0], [-3.5, 0.5, 0.2]] {
            let mut grad = [0.0; 3];
            t.chain(&z, &dell(&t.forward(&z)), &mut grad);
            for c in 0..3 {
                let (mut up, mut down) = (z, z);
                up[c] += h;
                down[c] -= h;
                let fd = (total(&up) - total(&down)) / (2.0 * h);
                assert!(
                    (grad[c] - fd).abs() < 1e-5 * (1.0 + fd.abs()),
                    "z {z:?} [{c}]: {} vs {fd}",
                    grad[c]
                );
            }
        }
    }

    /// e^{log|J|} integrated over the pair's plane is the rectangle's area:
    /// the transform neither loses nor double-counts any of it.
    #[test]
    fn the_jacobian_integrates_to_the_rectangle_area() {
        let t = ParamTransform::<2>::new(&[prior(0.0, 3.0), prior(1.0, 2.0)], &[(0, 1)]);
        let (n, lim) = (1600, 40.0);
        let dz = 2.0 * lim / n as f64;
        let mut area = 0.0;
        for a in 0..n {
            for b in 0..n {
                let z = [-lim + (a as f64 + 0.5) * dz, -lim + (b as f64 + 0.5) * dz];
                let mut g = [0.0; 2];
                area += t.chain(&z, &[0.0; 2], &mut g).exp() * dz * dz;
            }
        }
        assert!((area - 3.0).abs() < 1e-3, "area {area}");
    }

    #[test]
    fn bad_pairs_are_dropped_not_aliased() {
        let p = [prior(0.0, 1.0), prior(0.0, 1.0), prior(0.0, 1.0)];
        assert_eq!(
            ParamTransform::new(&p, &[(0, 0), (1, 5), (0, 2), (2, 1)]).pairs(),
            &[(0, 2)]
        );
    }
}
