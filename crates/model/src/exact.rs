//! Fixed-length number arrays read from files exactly: `[x, y, θ]` with a fourth
//! value is an error at its line, not three values and a dropped fourth.
//!
//! toml 1 reading `[f64; N]` from text stops after N elements and ignores the
//! rest (a robot start `[4.5, 2.0, 2.0, 3.14]` became heading 2.0), so every
//! such field of a scenario file goes through [`Exact`], which reads the whole
//! sequence and counts it.

use serde::de::{Deserialize, Deserializer, Error, IgnoredAny, SeqAccess, Visitor};
use std::fmt;

/// N numbers, no more and no fewer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exact<const N: usize>(pub [f64; N]);

impl<'de, const N: usize> Deserialize<'de> for Exact<N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Count<const N: usize>;
        impl<'de, const N: usize> Visitor<'de> for Count<N> {
            type Value = Exact<N>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "an array of exactly {N} numbers")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Exact<N>, A::Error> {
                let mut out = [0.0; N];
                for (i, slot) in out.iter_mut().enumerate() {
                    *slot = seq.next_element()?.ok_or_else(|| A::Error::invalid_length(i, &self))?;
                }
                let mut len = N;
                while seq.next_element::<IgnoredAny>()?.is_some() {
                    len += 1;
                }
                if len > N {
                    return Err(A::Error::invalid_length(len, &self));
                }
                Ok(Exact(out))
            }
        }
        d.deserialize_seq(Count::<N>)
    }
}

/// `#[serde(deserialize_with = "caster_model::exact::array")]` for `[f64; N]`.
pub fn array<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    Exact::<N>::deserialize(d).map(|e| e.0)
}

/// The same for `Vec<[f64; N]>` (a polygon's points).
pub fn arrays<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<Vec<[f64; N]>, D::Error> {
    Vec::<Exact<N>>::deserialize(d).map(|v| v.into_iter().map(|e| e.0).collect())
}

/// The same for `Option<[f64; N]>` (with `#[serde(default)]` for a missing key).
pub fn option_array<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<Option<[f64; N]>, D::Error> {
    Option::<Exact<N>>::deserialize(d).map(|o| o.map(|e| e.0))
}

/// The same for `Option<Vec<[f64; N]>>`.
pub fn option_arrays<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<Option<Vec<[f64; N]>>, D::Error> {
    Option::<Vec<Exact<N>>>::deserialize(d).map(|o| o.map(|v| v.into_iter().map(|e| e.0).collect()))
}

#[cfg(test)]
mod tests {
    #[derive(serde::Deserialize, Debug)]
    struct Pose {
        #[serde(deserialize_with = "super::array")]
        p: [f64; 3],
        #[serde(default, deserialize_with = "super::option_arrays")]
        polygon: Option<Vec<[f64; 2]>>,
    }

    #[test]
    fn exactly_n_numbers_are_read_and_more_or_fewer_are_an_error_at_the_line() {
        let ok: Pose = toml::from_str("p = [1.0, 2.0, 3.0]\n").unwrap();
        assert_eq!((ok.p, ok.polygon), ([1.0, 2.0, 3.0], None));
        let err = toml::from_str::<Pose>("\np = [1.0, 2.0, 3.0, 4.0]\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("line 2") && err.contains("invalid length 4"), "{err}");
        let err = toml::from_str::<Pose>("p = [1.0, 2.0]\n").unwrap_err().to_string();
        assert!(err.contains("invalid length 2"), "{err}");
        let err = toml::from_str::<Pose>("p = [1.0, 2.0, 3.0]\npolygon = [[0.0, 0.0], [1.0, 0.0, nan]]\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("line 2") && err.contains("invalid length 3"), "{err}");
    }
}
