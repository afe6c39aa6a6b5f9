//! The paper's three parameter sets Φ1, Φ2, Φ3 as typed structs, and their flat-vector form.

use crate::error::ModelError;
use crate::math::Scalar;
use crate::polygon::MAX_COORDINATE;

/// A parameter set that converts to and from a flat array of `N` scalars, in
/// the order of [`ParamSet::NAMES`] (the paper's order). The learner samples
/// the flat form; everything else reads the named fields.
pub trait ParamSet<T: Scalar, const N: usize>: Sized + Copy {
    /// Field names, exactly as the paper writes them (ASCII spelling).
    const NAMES: [&'static str; N];
    /// The physical domain of each field, in the order of `NAMES`.
    const DOMAINS: [Domain; N];
    /// The set's name, for messages.
    const SET: &'static str;
    /// The flat vector, in the order of `NAMES`.
    fn to_array(&self) -> [T; N];
    /// Builds the set from a flat vector in the order of `NAMES`.
    fn from_array(a: [T; N]) -> Self;
}

/// Which quantity a parameter is, so validation knows its physical domain.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Domain {
    /// Strictly positive (mass, inertia, half axle length).
    Positive,
    /// Zero or positive (viscous friction coefficients).
    NonNegative,
    /// A position [m] within ±`MAX_COORDINATE`, the bound on every
    /// coordinate the crates take.
    Real,
    /// An angle in radians, within ±2π: beyond it the value is almost
    /// surely degrees, which a finite check alone would take.
    Angle,
}

/// The bound on an [`Domain::Angle`] parameter [rad].
pub const MAX_ANGLE: f64 = std::f64::consts::TAU;

/// Checks every field of a parameter set is finite and inside its physical
/// domain: the check behind each set's `validate`, for code generic over the set.
pub fn check_params<P: ParamSet<f64, N>, const N: usize>(p: &P) -> Result<(), ModelError> {
    for ((value, name), domain) in p.to_array().into_iter().zip(P::NAMES).zip(P::DOMAINS) {
        let ok = value.is_finite()
            && match domain {
                Domain::Positive => value > 0.0,
                Domain::NonNegative => value >= 0.0,
                Domain::Real => value.abs() <= MAX_COORDINATE,
                Domain::Angle => value.abs() <= MAX_ANGLE,
            };
        if !ok {
            return Err(ModelError::InvalidParameter {
                set: P::SET,
                name,
                value,
                domain,
            });
        }
    }
    Ok(())
}

macro_rules! param_set {
    (
        $(#[$meta:meta])*
        $name:ident, $n:literal {
            $( $(#[$fmeta:meta])* $field:ident : $domain:ident ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        // Serde: a trial record names its true parameters by field.
        #[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct $name<T = f64> {
            $( $(#[$fmeta])* pub $field: T, )+
        }

        impl<T: Scalar> ParamSet<T, $n> for $name<T> {
            const NAMES: [&'static str; $n] = [$(stringify!($field)),+];
            const DOMAINS: [Domain; $n] = [$(Domain::$domain),+];
            const SET: &'static str = stringify!($name);
            fn to_array(&self) -> [T; $n] {
                [$(self.$field),+]
            }
            fn from_array(a: [T; $n]) -> Self {
                let [$($field),+] = a;
                Self { $($field),+ }
            }
        }

        impl $name<f64> {
            /// The physical domain of each field, in the order of `NAMES`.
            pub const DOMAINS: [Domain; $n] = <Self as ParamSet<f64, $n>>::DOMAINS;

            /// Lifts the parameters into another scalar type as constants.
            pub fn lift<T: Scalar>(&self) -> $name<T> {
                $name { $($field: T::from(self.$field)),+ }
            }

            /// Checks every field is finite and inside its physical domain.
            pub fn validate(&self) -> Result<(), ModelError> {
                check_params::<Self, $n>(self)
            }
        }
    };
}

param_set! {
    /// Φ1 = ⟨m, I, x_c, y_c, μ_x, μ_y, θ_μ⟩: a point mass on one wheel.
    ///
    /// The wheel sits at the object frame's origin, turned by `theta_mu`, and
    /// the centre of mass at (x_c, y_c) from it. In the wheel frame x is the axle (lateral) direction and y
    /// the rolling direction, so `mu_x` is usually much larger than `mu_y`.
    PointMassWheelParams, 7 {
        /// Mass m [kg].
        m: Positive,
        /// Rotational inertia I about the centre of mass [kg m²].
        inertia: Positive,
        /// Centre of mass x_c in the object frame [m].
        x_c: Real,
        /// Centre of mass y_c in the object frame [m].
        y_c: Real,
        /// Viscous friction μ_x along the wheel-frame x axis [N s/m].
        mu_x: NonNegative,
        /// Viscous friction μ_y along the wheel-frame y axis [N s/m].
        mu_y: NonNegative,
        /// Wheel orientation θ_μ in the object frame [rad].
        theta_mu: Angle,
    }
}

param_set! {
    /// Φ2 = ⟨m, I, x_c, y_c, μ_{x,r}, μ_{y,r}, μ_{x,l}, μ_{y,l}, x_s, y_s, b⟩: two
    /// fixed wheels on one shaft.
    ///
    /// The wheel frames coincide with the object frame (the paper assumes the
    /// wheel orientation known): the shaft lies along the object x axis, the
    /// right wheel at (x_s + b, y_s) and the left one at (x_s − b, y_s).
    TwoWheelParams, 11 {
        /// Mass m [kg].
        m: Positive,
        /// Rotational inertia I about the centre of mass [kg m²].
        inertia: Positive,
        /// Centre of mass x_c in the object frame [m].
        x_c: Real,
        /// Centre of mass y_c in the object frame [m].
        y_c: Real,
        /// Right wheel friction μ_{x,r} along the shaft [N s/m].
        mu_x_r: NonNegative,
        /// Right wheel friction μ_{y,r} along the rolling direction [N s/m].
        mu_y_r: NonNegative,
        /// Left wheel friction μ_{x,l} along the shaft [N s/m].
        mu_x_l: NonNegative,
        /// Left wheel friction μ_{y,l} along the rolling direction [N s/m].
        mu_y_l: NonNegative,
        /// Shaft centre x_s in the object frame [m].
        x_s: Real,
        /// Shaft centre y_s in the object frame [m].
        y_s: Real,
        /// Half the distance between the wheels, b (the paper's shaft is 2b) [m].
        b: Positive,
    }
}

param_set! {
    /// Φ3 = ⟨x_c, y_c, μ_x, μ_y, μ_θ, θ_μ⟩: friction only, no inertia.
    ///
    /// Quasi-static: the velocity follows the applied force through the wheel's
    /// μ_x, μ_y (at the centre of mass, turned by θ_μ) and the rotational
    /// resistance μ_θ.
    FrictionOnlyParams, 6 {
        /// Centre of resistance x_c in the object frame [m].
        x_c: Real,
        /// Centre of resistance y_c in the object frame [m].
        y_c: Real,
        /// Viscous friction μ_x along the wheel-frame x axis [N s/m].
        mu_x: Positive,
        /// Viscous friction μ_y along the wheel-frame y axis [N s/m].
        mu_y: Positive,
        /// Rotational resistance μ_θ [N m s/rad].
        mu_theta: Positive,
        /// Wheel orientation θ_μ in the object frame [rad].
        theta_mu: Angle,
    }
}
