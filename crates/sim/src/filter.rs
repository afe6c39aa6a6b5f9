//! Digital Butterworth low-pass filtering, used to smooth noisy sampled force signals (e.g. 10 Hz contact forces).
//!
//! The design follows the textbook route: the poles of the analog Butterworth prototype are placed on a circle
//! whose radius is the *pre-warped* cutoff, and the bilinear transform maps them into the z-plane. Pre-warping makes
//! the digital response at every frequency `f` equal the analog response at `tan(π f / fs)`, so the −3 dB point lands
//! exactly on the requested cutoff rather than being pulled towards DC.
//!
//! The transfer function is kept factored as a cascade of second-order sections (plus one first-order section for odd
//! orders) instead of one high-order polynomial: expanding a 6th-order polynomial whose poles crowd near `z = 1` at low
//! cutoffs loses most of its significant digits, while each section on its own stays well conditioned.
//!
//! [`Butterworth::filtfilt`] runs the cascade forwards and then backwards, which squares the magnitude response and
//! cancels the phase, so force peaks are smoothed without being shifted in time.

use std::f64::consts::{PI, SQRT_2};

/// Largest order [`Butterworth::low_pass`] accepts.
///
/// Practical Butterworth designs stay far below this; the bound exists so that an absurd order is reported as an
/// error instead of exhausting memory while allocating sections.
pub const MAX_ORDER: usize = 64;

/// What can go wrong when designing or running a [`Butterworth`] filter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterError {
    /// The requested order is zero or larger than [`MAX_ORDER`].
    #[error("filter order {order} is outside 1..={max}", max = MAX_ORDER)]
    InvalidOrder {
        /// The rejected order.
        order: usize,
    },
    /// A frequency is NaN, infinite, zero or negative.
    #[error("{name} is {value} Hz; it must be finite and positive")]
    InvalidFrequency {
        /// Which frequency was rejected (`"cutoff"` or `"sample rate"`).
        name: &'static str,
        /// The rejected value in hertz.
        value: f64,
    },
    /// The cutoff is at or above the Nyquist frequency, where a low-pass design is meaningless.
    #[error("cutoff {cutoff_hz} Hz is not below the Nyquist frequency {nyquist} Hz", nyquist = sample_hz / 2.0)]
    AboveNyquist {
        /// The requested cutoff in hertz.
        cutoff_hz: f64,
        /// The sample rate in hertz.
        sample_hz: f64,
    },
    /// The cutoff is so small relative to the sample rate that the rounded `f64` coefficients no longer realise the
    /// design: a section is not strictly stable, or the gain at the cutoff is off `1/√2` by more than 0.1 %.
    #[error(
        "cutoff {cutoff_hz} Hz is too low relative to the sample rate {sample_hz} Hz to realise with f64 coefficients"
    )]
    Unrealisable {
        /// The requested cutoff in hertz.
        cutoff_hz: f64,
        /// The sample rate in hertz.
        sample_hz: f64,
    },
    /// An input sample is NaN or infinite.
    #[error("input sample {index} is not finite")]
    NonFinite {
        /// Position of the first offending sample in the input slice.
        index: usize,
    },
}

/// One second-order section `(b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²)`; a first-order section has `b2 = a2 = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Section {
    b: [f64; 3],
    a: [f64; 2],
}

impl Section {
    /// Scales the numerator `shape` so that the section's gain at `z = 1` is exactly one *for the rounded
    /// denominator actually stored*. Deriving the numerator from the analog constants instead would leave a DC bias
    /// of order `ε / K²` at low cutoffs, and a force filter must not change the mean force.
    fn with_unity_dc(shape: [f64; 3], a: [f64; 2]) -> Self {
        let gain = (1.0 + a[0] + a[1]) / (shape[0] + shape[1] + shape[2]);
        Self {
            b: shape.map(|c| c * gain),
            a,
        }
    }

    /// The stability triangle for `1 + a1 z⁻¹ + a2 z⁻²`; checked on the rounded coefficients because that is the
    /// filter that actually runs.
    fn is_stable(&self) -> bool {
        let [a1, a2] = self.a;
        a1.is_finite() && a2.is_finite() && a2.abs() < 1.0 && a1.abs() < 1.0 + a2
    }

    /// Gain at DC, `B(1) / A(1)`.
    fn dc_gain(&self) -> f64 {
        (self.b[0] + self.b[1] + self.b[2]) / (1.0 + self.a[0] + self.a[1])
    }

    /// Direct-form II transposed, in place: two state variables per section, good rounding behaviour in floating
    /// point, and a closed-form steady state that [`Butterworth::filtfilt`] relies on.
    fn run(&self, data: &mut [f64], state: [f64; 2]) {
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        let [mut s1, mut s2] = state;
        for v in data.iter_mut() {
            let x = *v;
            let y = b0 * x + s1;
            s1 = b1 * x - a1 * y + s2;
            s2 = b2 * x - a2 * y;
            *v = y;
        }
    }

    /// `|H(e^{jω})|` given `(sin ω, cos ω)` and `(sin 2ω, cos 2ω)`.
    fn magnitude(&self, (s1, c1): (f64, f64), (s2, c2): (f64, f64)) -> f64 {
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        let num = (b0 + b1 * c1 + b2 * c2).hypot(b1 * s1 + b2 * s2);
        let den = (1.0 + a1 * c1 + a2 * c2).hypot(a1 * s1 + a2 * s2);
        num / den
    }
}

/// A digital Butterworth low-pass filter realised as a cascade of second-order sections with `f64` coefficients.
///
/// Build one with [`Butterworth::low_pass`], then apply it causally with [`Butterworth::filter`] or with zero phase
/// with [`Butterworth::filtfilt`]. The DC gain is exactly one, so constant signals (a resting contact force) pass
/// unchanged.
#[derive(Debug, Clone, PartialEq)]
pub struct Butterworth {
    order: usize,
    cutoff_hz: f64,
    sample_hz: f64,
    sections: Vec<Section>,
}

impl Butterworth {
    /// Designs a low-pass filter of the given `order` whose magnitude is `1/√2` (−3.01 dB) at `cutoff_hz` for
    /// signals sampled at `sample_hz`.
    ///
    /// # Errors
    ///
    /// - [`FilterError::InvalidOrder`] if `order` is zero or above [`MAX_ORDER`];
    /// - [`FilterError::InvalidFrequency`] if either frequency is non-finite or not positive;
    /// - [`FilterError::AboveNyquist`] if `cutoff_hz >= sample_hz / 2`;
    /// - [`FilterError::Unrealisable`] if `cutoff_hz / sample_hz` is so small (around `1e-7` and below for orders of
    ///   two and more) that rounding the coefficients to `f64` destroys the design: a section is no longer strictly
    ///   stable, or the realised gain at the cutoff is off `1/√2` by more than 0.1 %.
    pub fn low_pass(order: usize, cutoff_hz: f64, sample_hz: f64) -> Result<Self, FilterError> {
        if order == 0 || order > MAX_ORDER {
            return Err(FilterError::InvalidOrder { order });
        }
        check_frequency("cutoff", cutoff_hz)?;
        check_frequency("sample rate", sample_hz)?;
        let ratio = cutoff_hz / sample_hz;
        // The ratio, not `cutoff_hz >= sample_hz / 2`, because it is what the design uses; it may overflow to
        // infinity for extreme inputs, which this comparison also rejects.
        if ratio >= 0.5 {
            return Err(FilterError::AboveNyquist { cutoff_hz, sample_hz });
        }

        // Pre-warped analog cutoff for the bilinear map s = (1 − z⁻¹)/(1 + z⁻¹); the usual factor 2·fs cancels
        // between the warp and the map, so it is left out of both.
        let k = (PI * ratio).tan();
        let k2 = k * k;

        // Most damped sections first, the resonant pole pair last, so no intermediate signal carries a high-Q peak
        // before the other sections have attenuated it; a small effect in f64, but free.
        let mut sections = Vec::with_capacity(order.div_ceil(2));
        if order % 2 == 1 {
            // The real prototype pole at s = −1 gives K / (s + K).
            sections.push(Section::with_unity_dc([1.0, 1.0, 0.0], [(k - 1.0) / (k + 1.0), 0.0]));
        }
        for i in (0..order / 2).rev() {
            // Prototype pole pair at −sin θ ± j cos θ on the unit circle, giving K² / (s² + 2 sin θ K s + K²).
            let theta = PI * (2 * i + 1) as f64 / (2 * order) as f64;
            let d = 2.0 * theta.sin() * k;
            let a0 = 1.0 + d + k2;
            let a = [2.0 * (k2 - 1.0) / a0, (1.0 - d + k2) / a0];
            sections.push(Section::with_unity_dc([1.0, 2.0, 1.0], a));
        }

        let unrealisable = FilterError::Unrealisable { cutoff_hz, sample_hz };
        if !sections
            .iter()
            .all(|s| s.is_stable() && s.b[0] > 0.0 && s.b.iter().all(|c| c.is_finite()))
        {
            return Err(unrealisable);
        }
        // At very low cutoffs the pole pairs crowd against z = 1 and the rounded coefficients silently describe a
        // different filter long before they turn unstable; the defining property is the cheapest test of that.
        let filter = Self {
            order,
            cutoff_hz,
            sample_hz,
            sections,
        };
        let cutoff_error = (filter.magnitude(cutoff_hz) * SQRT_2 - 1.0).abs();
        if cutoff_error.is_nan() || cutoff_error > 1e-3 {
            return Err(unrealisable);
        }
        Ok(filter)
    }

    /// The filter order (the number of poles).
    pub fn order(&self) -> usize {
        self.order
    }

    /// The −3 dB cutoff frequency in hertz.
    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    /// The sample rate in hertz the filter was designed for.
    pub fn sample_hz(&self) -> f64 {
        self.sample_hz
    }

    /// The number of cascaded sections: `order / 2` second-order ones plus one first-order one for odd orders.
    pub fn num_sections(&self) -> usize {
        self.sections.len()
    }

    /// Filters `x` causally (forwards only) from zero initial state.
    ///
    /// The output lags the input by the filter's group delay and starts with a transient, because the zero state
    /// corresponds to a signal that was zero before `x[0]`. Use [`Butterworth::filtfilt`] for offline smoothing.
    ///
    /// # Errors
    ///
    /// [`FilterError::NonFinite`] with the index of the first NaN or infinite sample; one such sample would otherwise
    /// contaminate every later output through the recursion.
    pub fn filter(&self, x: &[f64]) -> Result<Vec<f64>, FilterError> {
        check_samples(x)?;
        let mut y = x.to_vec();
        for section in &self.sections {
            section.run(&mut y, [0.0; 2]);
        }
        Ok(y)
    }

    /// Filters `x` forwards and then backwards, giving zero phase shift and the squared magnitude response
    /// (−6.02 dB at the cutoff, twice the stop-band attenuation of [`Butterworth::filter`]).
    ///
    /// Start-up transients are suppressed the way scipy's `sosfiltfilt(..., padtype='odd')` does it:
    ///
    /// - each end is padded by odd reflection about the end sample (`2·x[0] − x[i]` before the start and
    ///   `2·x[n−1] − x[n−1−i]` after the end), which continues the signal's level *and* slope, with
    ///   `min(3·(2·num_sections + 1), x.len() − 1)` samples so that the remaining transient falls in padding that is
    ///   discarded;
    /// - every section's state starts at its steady state for a constant input equal to the first sample of the
    ///   padded signal (scipy's `sosfilt_zi` scaled by that sample), and the backward pass likewise starts at the
    ///   steady state for the last forward output, so a constant signal produces no transient at all.
    ///
    /// Because the reflection is anchored on the end samples, the first and last outputs stay close to the first and
    /// last inputs: noise on an end sample is not smoothed away, so drop a few samples at each end when that matters.
    ///
    /// Empty input gives empty output and a single sample is returned unchanged. Samples whose magnitude approaches
    /// `f64::MAX` may overflow to infinity in the reflection.
    ///
    /// # Errors
    ///
    /// [`FilterError::NonFinite`] with the index of the first NaN or infinite sample.
    pub fn filtfilt(&self, x: &[f64]) -> Result<Vec<f64>, FilterError> {
        check_samples(x)?;
        let (Some(&first), Some(&last)) = (x.first(), x.last()) else {
            return Ok(Vec::new());
        };
        let n = x.len();
        if n == 1 {
            return Ok(x.to_vec());
        }

        let pad = (3 * (2 * self.sections.len() + 1)).min(n - 1);
        let mut y = Vec::with_capacity(n + 2 * pad);
        y.extend((1..=pad).rev().map(|i| 2.0 * first - x[i]));
        y.extend_from_slice(x);
        y.extend((1..=pad).map(|i| 2.0 * last - x[n - 1 - i]));

        self.run_from_steady_state(&mut y);
        y.reverse();
        self.run_from_steady_state(&mut y);
        y.reverse();

        y.truncate(pad + n);
        y.drain(..pad);
        Ok(y)
    }

    /// `|H(e^{jω})|` with `ω = 2π freq_hz / sample_hz`, evaluated section by section rather than from an expanded
    /// polynomial so that it reflects the coefficients that actually run. Non-finite `freq_hz` gives NaN.
    pub fn magnitude(&self, freq_hz: f64) -> f64 {
        let w = 2.0 * PI * freq_hz / self.sample_hz;
        let (one, two) = (w.sin_cos(), (2.0 * w).sin_cos());
        self.sections.iter().map(|s| s.magnitude(one, two)).product()
    }

    /// Runs the cascade in place with every section started at its steady state for a constant input equal to
    /// `data[0]`.
    fn run_from_steady_state(&self, data: &mut [f64]) {
        let Some(&level) = data.first() else {
            return;
        };
        // Steady state of DF-II-T for constant input u and output g·u: s2 = (b2 − a2·g)·u, s1 = (b1 − a1·g)·u + s2.
        // Each section's state is computed before it runs, from the constant level its own input would have; with
        // unity DC gain every section sees `level`, but using the actual gain keeps this right if that ever changes.
        let mut u = level;
        for section in &self.sections {
            let g = section.dc_gain();
            let s2 = (section.b[2] - section.a[1] * g) * u;
            let s1 = (section.b[1] - section.a[0] * g) * u + s2;
            section.run(data, [s1, s2]);
            u *= g;
        }
    }
}

fn check_frequency(name: &'static str, value: f64) -> Result<(), FilterError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(FilterError::InvalidFrequency { name, value })
    }
}

fn check_samples(x: &[f64]) -> Result<(), FilterError> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(FilterError::NonFinite { index }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn db(gain: f64) -> f64 {
        20.0 * gain.log10()
    }

    /// The analog Butterworth magnitude at the pre-warped frequency, which the bilinear transform reproduces exactly.
    fn prewarped_analog(order: usize, cutoff_hz: f64, sample_hz: f64, f: f64) -> f64 {
        let ratio = (PI * f / sample_hz).tan() / (PI * cutoff_hz / sample_hz).tan();
        1.0 / (1.0 + ratio.powi(2 * order as i32)).sqrt()
    }

    fn sampled(n: usize, f: f64, sample_hz: f64, phase: f64) -> Vec<f64> {
        (0..n)
            .map(|i| (2.0 * PI * f * i as f64 / sample_hz + phase).cos())
            .collect()
    }

    /// Amplitude and phase of the `f` component of `y[range]` by projection; exact when `range` spans whole periods.
    fn amplitude_phase(y: &[f64], f: f64, sample_hz: f64, range: std::ops::Range<usize>) -> (f64, f64) {
        let count = range.len() as f64;
        let (mut c, mut s) = (0.0, 0.0);
        for i in range {
            let w = 2.0 * PI * f * i as f64 / sample_hz;
            c += y[i] * w.cos();
            s -= y[i] * w.sin();
        }
        let (c, s) = (2.0 * c / count, 2.0 * s / count);
        (c.hypot(s), s.atan2(c))
    }

    fn local_maxima(y: &[f64], range: std::ops::Range<usize>) -> Vec<usize> {
        range.filter(|&i| y[i] > y[i - 1] && y[i] >= y[i + 1]).collect()
    }

    #[test]
    fn cutoff_is_minus_3_db() {
        let half_power_db = -10.0 * 2f64.log10();
        for (cutoff, rate) in [(2.0, 10.0), (1.0, 10.0), (0.5, 10.0), (50.0, 1000.0), (5.0, 1000.0)] {
            let filter = Butterworth::low_pass(6, cutoff, rate).unwrap();
            let at_cutoff = db(filter.magnitude(cutoff));
            assert!(
                (at_cutoff - -3.01).abs() < 0.5,
                "{cutoff} Hz at {rate} Hz: {at_cutoff} dB"
            );
            assert!(
                (at_cutoff - half_power_db).abs() < 1e-9,
                "{cutoff} Hz at {rate} Hz: {at_cutoff} dB"
            );
        }
    }

    #[test]
    fn sixth_order_rolls_off_36_db_per_octave() {
        // The cutoff must be low relative to the sample rate: pre-warping compresses frequencies near Nyquist, which
        // makes the digital roll-off steeper than the analog 6n dB per octave there.
        for cutoff in [2.0, 5.0] {
            let filter = Butterworth::low_pass(6, cutoff, 1000.0).unwrap();
            let f = 4.0 * cutoff;
            let octave_db = db(filter.magnitude(f)) - db(filter.magnitude(2.0 * f));
            assert!(
                (octave_db - 36.0).abs() < 2.0,
                "cutoff {cutoff} Hz: {octave_db} dB per octave"
            );
        }
    }

    #[test]
    fn matches_prewarped_analog_prototype() {
        for order in 1..=8 {
            for (cutoff, rate) in [(2.0, 10.0), (1.0, 10.0), (50.0, 1000.0), (5.0, 1000.0)] {
                let filter = Butterworth::low_pass(order, cutoff, rate).unwrap();
                let nyquist = rate / 2.0;
                for f in [0.0, 0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.99]
                    .map(|x| x * nyquist)
                    .into_iter()
                    .chain([cutoff])
                {
                    let expected = prewarped_analog(order, cutoff, rate, f);
                    let got = filter.magnitude(f);
                    assert!(
                        (got / expected - 1.0).abs() < 1e-9,
                        "order {order}, {cutoff} Hz at {rate} Hz, f = {f}: {got} vs {expected}"
                    );
                }
            }
        }
    }

    #[test]
    fn dc_gain_is_unity() {
        for order in [1, 2, 5, 6, 13, MAX_ORDER] {
            for (cutoff, rate) in [(2.0, 10.0), (1e-3, 1000.0), (4.9, 10.0), (1e-2, 1e3)] {
                let filter = Butterworth::low_pass(order, cutoff, rate).unwrap();
                assert!(
                    (filter.magnitude(0.0) - 1.0).abs() < 1e-12,
                    "order {order}, {cutoff} Hz at {rate} Hz"
                );
            }
        }
        let step = Butterworth::low_pass(6, 2.0, 10.0)
            .unwrap()
            .filter(&[1.0; 400])
            .unwrap();
        assert!((step[399] - 1.0).abs() < 1e-12, "settled step response {}", step[399]);
    }

    #[test]
    fn sections_follow_the_order() {
        for (order, sections) in [(1, 1), (2, 1), (5, 3), (6, 3)] {
            let filter = Butterworth::low_pass(order, 2.0, 10.0).unwrap();
            assert_eq!((filter.order(), filter.num_sections()), (order, sections));
            assert_eq!((filter.cutoff_hz(), filter.sample_hz()), (2.0, 10.0));
        }
    }

    #[test]
    fn filtfilt_passes_constants_unchanged() {
        for order in [1, 3, 6] {
            let filter = Butterworth::low_pass(order, 2.0, 10.0).unwrap();
            for n in [1, 2, 3, 5, 21, 22, 500] {
                let y = filter.filtfilt(&vec![3.7; n]).unwrap();
                assert_eq!(y.len(), n);
                assert!(
                    y.iter().all(|v| (v - 3.7).abs() < 1e-9),
                    "order {order}, n = {n}: {y:?}"
                );
            }
        }
    }

    #[test]
    fn slow_sine_passes_filtfilt_without_phase_shift() {
        let (rate, f) = (10.0, 0.2);
        let filter = Butterworth::low_pass(6, 2.0, rate).unwrap();
        let x = sampled(500, f, rate, 0.3);
        let y = filter.filtfilt(&x).unwrap();
        let interior = 50..450;

        let (amplitude, phase) = amplitude_phase(&y, f, rate, interior.clone());
        assert!((amplitude - 1.0).abs() < 0.01, "amplitude {amplitude}");
        assert!((phase - 0.3).abs() < 1e-3, "phase {phase}");
        assert!(x.iter().zip(&y).all(|(a, b)| (a - b).abs() < 0.01));
        assert_eq!(local_maxima(&x, interior.clone()), local_maxima(&y, interior.clone()));

        // The peak comparison can tell: the causal filter's group delay shifts them.
        let causal = filter.filter(&x).unwrap();
        assert_ne!(local_maxima(&x, interior.clone()), local_maxima(&causal, interior));
    }

    #[test]
    fn fast_sine_is_attenuated_over_40_db_by_filtfilt() {
        for (cutoff, rate, f) in [(2.0, 10.0, 4.5), (1.0, 10.0, 4.0), (50.0, 1000.0, 300.0)] {
            let filter = Butterworth::low_pass(6, cutoff, rate).unwrap();
            let y = filter.filtfilt(&sampled(1000, f, rate, 0.3)).unwrap();
            let (amplitude, _) = amplitude_phase(&y, f, rate, 100..900);
            assert!(
                db(amplitude) < -40.0,
                "{f} Hz through {cutoff} Hz at {rate} Hz: {} dB",
                db(amplitude)
            );
            let worst = y[100..900].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(
                db(worst) < -40.0,
                "{f} Hz through {cutoff} Hz at {rate} Hz: peak {} dB",
                db(worst)
            );
        }
    }

    #[test]
    fn filtfilt_squares_the_magnitude() {
        // At the cutoff one pass gives 1/√2, so forwards and backwards give exactly 1/2.
        let (rate, cutoff) = (10.0, 1.0);
        let filter = Butterworth::low_pass(6, cutoff, rate).unwrap();
        let y = filter.filtfilt(&sampled(600, cutoff, rate, 0.3)).unwrap();
        let (amplitude, phase) = amplitude_phase(&y, cutoff, rate, 100..500);
        assert!((amplitude - 0.5).abs() < 1e-3, "amplitude {amplitude}");
        assert!((phase - 0.3).abs() < 1e-3, "phase {phase}");
    }

    #[test]
    fn causal_filter_agrees_with_magnitude() {
        let (rate, cutoff) = (10.0, 2.0);
        let filter = Butterworth::low_pass(6, cutoff, rate).unwrap();
        for f in [0.5, 1.0, 2.0, 2.5] {
            let y = filter.filter(&sampled(1000, f, rate, 0.3)).unwrap();
            let (amplitude, _) = amplitude_phase(&y, f, rate, 200..1000);
            let expected = filter.magnitude(f);
            assert!((amplitude - expected).abs() < 1e-6, "{f} Hz: {amplitude} vs {expected}");
        }
    }

    #[test]
    fn short_and_empty_inputs() {
        let filter = Butterworth::low_pass(6, 2.0, 10.0).unwrap();
        assert!(filter.filter(&[]).unwrap().is_empty());
        assert!(filter.filtfilt(&[]).unwrap().is_empty());
        assert_eq!(filter.filtfilt(&[-4.25]).unwrap(), vec![-4.25]);
        for n in 2..30 {
            let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin()).collect();
            let y = filter.filtfilt(&x).unwrap();
            assert_eq!(y.len(), n);
            assert!(y.iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn rejects_bad_designs() {
        let order = |order| FilterError::InvalidOrder { order };
        assert_eq!(Butterworth::low_pass(0, 2.0, 10.0), Err(order(0)));
        assert_eq!(
            Butterworth::low_pass(MAX_ORDER + 1, 2.0, 10.0),
            Err(order(MAX_ORDER + 1))
        );
        assert_eq!(Butterworth::low_pass(usize::MAX, 2.0, 10.0), Err(order(usize::MAX)));
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(matches!(
                Butterworth::low_pass(6, bad, 10.0),
                Err(FilterError::InvalidFrequency { name: "cutoff", .. })
            ));
            assert!(matches!(
                Butterworth::low_pass(6, 2.0, bad),
                Err(FilterError::InvalidFrequency {
                    name: "sample rate",
                    ..
                })
            ));
        }
        for cutoff in [5.0, 6.0, 1e300] {
            assert_eq!(
                Butterworth::low_pass(6, cutoff, 10.0),
                Err(FilterError::AboveNyquist {
                    cutoff_hz: cutoff,
                    sample_hz: 10.0
                })
            );
        }
        assert!(Butterworth::low_pass(6, 4.999, 10.0).is_ok());
        // 1e-20 rounds the poles onto z = 1; 1e-8 keeps them stable but moves the 6th-order −3 dB point.
        for (order, cutoff) in [(1, 1e-20), (6, 1e-20), (6, 1e-8)] {
            assert_eq!(
                Butterworth::low_pass(order, cutoff, 1.0),
                Err(FilterError::Unrealisable {
                    cutoff_hz: cutoff,
                    sample_hz: 1.0
                })
            );
        }
        assert!(Butterworth::low_pass(6, 1e-6, 1.0).is_ok());
        assert!(
            !FilterError::AboveNyquist {
                cutoff_hz: 6.0,
                sample_hz: 10.0
            }
            .to_string()
            .is_empty()
        );
    }

    #[test]
    fn rejects_non_finite_samples() {
        let filter = Butterworth::low_pass(6, 2.0, 10.0).unwrap();
        for (index, bad) in [(0, f64::NAN), (3, f64::INFINITY), (4, f64::NEG_INFINITY)] {
            let mut x = vec![1.0; 5];
            x[index] = bad;
            assert_eq!(filter.filter(&x), Err(FilterError::NonFinite { index }));
            assert_eq!(filter.filtfilt(&x), Err(FilterError::NonFinite { index }));
        }
    }
}
