//! What a cell of 50 trials can say: Wilson intervals for its rates and
//! an exact paired test of MPC against LQR, for the report.

/// The two-sided 95 % quantile of the standard normal.
const Z95: f64 = 1.959_963_984_540_054;

/// The 95 % Wilson score interval of a rate of `k` in `n`, as fractions.
/// Unlike the normal interval it stays inside [0, 1] and does not shrink to
/// a point at 0 of n or n of n, the cells this report has most of.
pub(crate) fn wilson95(k: usize, n: usize) -> Option<(f64, f64)> {
    if n == 0 || k > n {
        return None;
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = Z95 * Z95;
    let d = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / d;
    let half = Z95 * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / d;
    // At 0 of n (n of n) the lower (upper) end is 0 (1) exactly; the
    // formula leaves a rounding error of 1e-19 there.
    let lo = if k == 0.0 { 0.0 } else { (centre - half).max(0.0) };
    let hi = if k == n { 1.0 } else { (centre + half).min(1.0) };
    Some((lo, hi))
}

/// McNemar's exact test of paired outcomes: of the pairs in which only one
/// method succeeded, `b` went to the first and `c` to the second. The
/// two-sided probability, were either method as likely to be that one, of
/// a split at least as uneven; 1 with no such pair.
pub(crate) fn mcnemar_exact(b: usize, c: usize) -> f64 {
    let n = b + c;
    let k = b.min(c);
    // Binomial(n, 1/2) terms in logs, so that no term underflows for large n.
    let mut ln_term = -(n as f64) * std::f64::consts::LN_2;
    let mut tail = ln_term.exp();
    for i in 1..=k {
        ln_term += ((n - i + 1) as f64 / i as f64).ln();
        tail += ln_term.exp();
    }
    (2.0 * tail).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the intervals tabulated by Newcombe (1998), "Two-sided
    /// confidence intervals for the single proportion", Statistics in
    /// Medicine 17, 857–872, method 3: 0/10 and 5/10 (he lists 0–0.2775 and
    /// 0.2366–0.7634), and the full cell's 50 of 50.
    #[test]
    fn wilson_intervals_match_the_tabulated_ones() {
        let close = |(a, b): (f64, f64), (x, y): (f64, f64)| (a - x).abs() < 5e-5 && (b - y).abs() < 5e-5;
        assert!(close(wilson95(0, 10).unwrap(), (0.0, 0.2775)));
        assert_eq!(wilson95(0, 800).unwrap().0, 0.0);
        assert!(close(wilson95(5, 10).unwrap(), (0.2366, 0.7634)));
        let (lo, hi) = wilson95(50, 50).unwrap();
        assert!((lo - 0.9287).abs() < 5e-5 && hi == 1.0, "{lo} {hi}");
        // Symmetric in successes and failures.
        let (a, b) = wilson95(3, 50).unwrap();
        let (c, d) = wilson95(47, 50).unwrap();
        assert!((a - (1.0 - d)).abs() < 1e-12 && (b - (1.0 - c)).abs() < 1e-12);
        assert_eq!(wilson95(0, 0), None);
        assert_eq!(wilson95(6, 5), None);
    }

    /// Against the binomial sums by hand: 0 and 5 is 2/32, 1 and 9 is
    /// 2 × 11/1024, a tie is 1.
    #[test]
    fn the_paired_test_is_the_two_sided_binomial_tail() {
        assert!((mcnemar_exact(0, 5) - 0.0625).abs() < 1e-15);
        assert!((mcnemar_exact(9, 1) - 22.0 / 1024.0).abs() < 1e-15);
        assert_eq!(mcnemar_exact(4, 4), 1.0);
        assert_eq!(mcnemar_exact(0, 0), 1.0);
        // Large n: 100 to 0 is 2^-99, no underflow to 0.
        let p = mcnemar_exact(100, 0);
        assert!(p > 0.0 && (p.log2() + 99.0).abs() < 1e-9, "{p}");
    }
}
