//! Planning-time histograms: quantiles against sorted samples, merging, and what is read back.

use caster_trials::Histogram;

#[test]
fn quantiles_are_the_bin_edge_just_above_the_sorted_samples() {
    let ms: Vec<f64> = (1..=1000).map(|k| 0.01 * f64::from(k)).collect();
    let h = Histogram::from_samples(&ms);
    assert_eq!(h.count(), 1000);
    for q in [0.01, 0.5, 0.99, 1.0] {
        let exact = ms[((1000.0 * q) as usize).clamp(1, 1000) - 1];
        let got = h.quantile(q);
        // 20 bins a decade: an edge is at most 10^(1/20) ≈ 12 % above.
        assert!(got >= exact && got <= exact * 1.13, "q {q}: {got} against {exact}");
    }
    for q in [-0.1, 1.5, f64::NAN] {
        assert!(h.quantile(q).is_nan(), "{q}");
    }
    assert!(Histogram::default().quantile(0.5).is_nan());
}

#[test]
fn merged_counts_saturate_instead_of_wrapping() {
    let mut a = Histogram {
        bins: vec![(60, u32::MAX)],
    };
    a.merge(&Histogram { bins: vec![(60, 2)] });
    assert_eq!(a.bins, vec![(60, u32::MAX)]);
}

#[test]
fn bins_read_back_must_be_in_order_and_in_range() {
    let h = Histogram::from_samples(&[0.1, 0.2, 5.0]);
    let text = serde_json::to_string(&h).unwrap();
    assert_eq!(serde_json::from_str::<Histogram>(&text).unwrap(), h);
    for bad in [
        r#"{"bins":[[80,1],[40,1],[60,1]]}"#,
        r#"{"bins":[[40,1],[40,1]]}"#,
        r#"{"bins":[[9999,1]]}"#,
    ] {
        let err = serde_json::from_str::<Histogram>(bad).unwrap_err().to_string();
        assert!(err.contains("histogram bin"), "{bad}: {err}");
    }
}
