//! `GradDual<N>`: a first-order forward-mode dual number with `N` derivative lanes always present in a plain array.
//!
//! Why not num-dual's `DualSVec64<N>`: it stores the derivative as an
//! `Option<SVector<f64, N>>`, so every operation branches on the option and
//! moves it through nalgebra's generic arithmetic; profiling the learner's log
//! density showed that machinery, not the equations, dominating the time
//! (`docs/PERFORMANCE.md`). Here the lanes are a `[f64; N]` that the compiler
//! unrolls and vectorizes. It implements num-dual's `DualNum`, so it is a
//! [`crate::Scalar`] and runs this crate's one copy of the equations
//! unchanged: for the learner's ∂/∂Φ and the MPC's ∂f/∂x, ∂f/∂u
//! ([`crate::jacobians`]).
//!
//! The only calculus written here is the definition of a dual number: the sum,
//! product, quotient and remainder rules, and the chain rule. Every elementary function (sin, exp, …) takes
//! its value and first derivative from num-dual's scalar `Dual64`, so no
//! derivative formula is copied. The tests check the result against
//! num-dual's own: [`crate::param_jacobian`] in the learner's tests, and
//! `jacobians_on_num_dual` in this crate's `linearize` tests.

use num_dual::{Dual64, DualNum, DualStruct, Mappable};
use num_traits::{FromPrimitive, Inv, Num, One, Signed, Zero};
use std::fmt;
use std::iter::{Product, Sum};
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Rem, RemAssign, Sub, SubAssign};

/// A dual number `re + Σ_j eps[j] ε_j` with `N` derivative lanes.
///
/// Comparisons look at the real part only, as num-dual's do, so generic code
/// takes the same branches as on `f64`.
#[derive(Clone, Copy, Debug)]
pub struct GradDual<const N: usize> {
    /// The value.
    pub re: f64,
    /// The derivative with respect to each of the `N` seeded variables.
    pub eps: [f64; N],
}

impl<const N: usize> GradDual<N> {
    /// A constant: every derivative lane zero.
    #[inline]
    pub fn constant(re: f64) -> Self {
        GradDual { re, eps: [0.0; N] }
    }

    /// The variable number `index` at value `re`: derivative 1 in lane
    /// `index`, 0 elsewhere. An index ≥ N seeds nothing (a constant).
    #[inline]
    pub fn variable(re: f64, index: usize) -> Self {
        let mut eps = [0.0; N];
        if let Some(e) = eps.get_mut(index) {
            *e = 1.0;
        }
        GradDual { re, eps }
    }

    /// The chain rule for a unary function with value `f0` and derivative `f1` at `self.re`.
    #[inline]
    fn chain(&self, f0: f64, f1: f64) -> Self {
        GradDual {
            re: f0,
            eps: self.eps.map(|e| e * f1),
        }
    }

    /// Applies a unary function whose value and first derivative num-dual's `Dual64` computes.
    #[inline]
    fn unary(&self, f: impl Fn(Dual64) -> Dual64) -> Self {
        let d = f(Dual64::new(self.re, 1.0));
        self.chain(d.re, d.eps)
    }
}

impl<const N: usize> From<f64> for GradDual<N> {
    #[inline]
    fn from(re: f64) -> Self {
        Self::constant(re)
    }
}

// Arithmetic between duals: sum, difference, product and quotient rules.

impl<const N: usize> Add for GradDual<N> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        let mut eps = self.eps;
        for (e, b) in eps.iter_mut().zip(&o.eps) {
            *e += b;
        }
        GradDual {
            re: self.re + o.re,
            eps,
        }
    }
}

impl<const N: usize> Sub for GradDual<N> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        let mut eps = self.eps;
        for (e, b) in eps.iter_mut().zip(&o.eps) {
            *e -= b;
        }
        GradDual {
            re: self.re - o.re,
            eps,
        }
    }
}

impl<const N: usize> Mul for GradDual<N> {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        let mut eps = [0.0; N];
        for j in 0..N {
            eps[j] = self.eps[j] * o.re + o.eps[j] * self.re;
        }
        GradDual {
            re: self.re * o.re,
            eps,
        }
    }
}

impl<const N: usize> Div for GradDual<N> {
    type Output = Self;
    #[inline]
    fn div(self, o: Self) -> Self {
        let inv = o.re.recip();
        let re = self.re * inv;
        // (a/b)' = (a' − (a/b) b') / b
        let mut eps = [0.0; N];
        for j in 0..N {
            eps[j] = (self.eps[j] - re * o.eps[j]) * inv;
        }
        GradDual { re, eps }
    }
}

impl<const N: usize> Rem for GradDual<N> {
    type Output = Self;
    /// a mod b = a − b·trunc(a/b); the truncation is locally constant.
    #[inline]
    fn rem(self, o: Self) -> Self {
        let q = (self.re / o.re).trunc();
        let mut eps = self.eps;
        for (e, b) in eps.iter_mut().zip(&o.eps) {
            *e -= q * b;
        }
        GradDual {
            re: self.re % o.re,
            eps,
        }
    }
}

impl<const N: usize> Neg for GradDual<N> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        GradDual {
            re: -self.re,
            eps: self.eps.map(|e| -e),
        }
    }
}

// Arithmetic with a constant f64.

impl<const N: usize> Add<f64> for GradDual<N> {
    type Output = Self;
    #[inline]
    fn add(self, o: f64) -> Self {
        GradDual {
            re: self.re + o,
            ..self
        }
    }
}

impl<const N: usize> Sub<f64> for GradDual<N> {
    type Output = Self;
    #[inline]
    fn sub(self, o: f64) -> Self {
        GradDual {
            re: self.re - o,
            ..self
        }
    }
}

impl<const N: usize> Mul<f64> for GradDual<N> {
    type Output = Self;
    #[inline]
    fn mul(self, o: f64) -> Self {
        GradDual {
            re: self.re * o,
            eps: self.eps.map(|e| e * o),
        }
    }
}

impl<const N: usize> Div<f64> for GradDual<N> {
    type Output = Self;
    #[inline]
    fn div(self, o: f64) -> Self {
        GradDual {
            re: self.re / o,
            eps: self.eps.map(|e| e / o),
        }
    }
}

impl<const N: usize> Rem<f64> for GradDual<N> {
    type Output = Self;
    #[inline]
    fn rem(self, o: f64) -> Self {
        GradDual {
            re: self.re % o,
            ..self
        }
    }
}

/// The operators on references and the compound assignments, forwarded to the by-value ones.
macro_rules! forward_ops {
    ($($trait:ident $method:ident $assign:ident $assign_method:ident),*) => {$(
        impl<'a, const N: usize> $trait<&'a GradDual<N>> for GradDual<N> {
            type Output = GradDual<N>;
            #[inline]
            fn $method(self, o: &'a GradDual<N>) -> GradDual<N> {
                $trait::$method(self, *o)
            }
        }
        impl<'a, const N: usize> $trait<GradDual<N>> for &'a GradDual<N> {
            type Output = GradDual<N>;
            #[inline]
            fn $method(self, o: GradDual<N>) -> GradDual<N> {
                $trait::$method(*self, o)
            }
        }
        impl<'a, 'b, const N: usize> $trait<&'b GradDual<N>> for &'a GradDual<N> {
            type Output = GradDual<N>;
            #[inline]
            fn $method(self, o: &'b GradDual<N>) -> GradDual<N> {
                $trait::$method(*self, *o)
            }
        }
        impl<const N: usize> $assign for GradDual<N> {
            #[inline]
            fn $assign_method(&mut self, o: GradDual<N>) {
                *self = $trait::$method(*self, o);
            }
        }
        impl<const N: usize> $assign<f64> for GradDual<N> {
            #[inline]
            fn $assign_method(&mut self, o: f64) {
                *self = $trait::$method(*self, o);
            }
        }
    )*};
}

forward_ops!(
    Add add AddAssign add_assign,
    Sub sub SubAssign sub_assign,
    Mul mul MulAssign mul_assign,
    Div div DivAssign div_assign,
    Rem rem RemAssign rem_assign
);

impl<const N: usize> Neg for &GradDual<N> {
    type Output = GradDual<N>;
    #[inline]
    fn neg(self) -> GradDual<N> {
        -*self
    }
}

impl<const N: usize> Inv for GradDual<N> {
    type Output = Self;
    #[inline]
    fn inv(self) -> Self {
        DualNum::recip(&self)
    }
}

impl<const N: usize> Sum for GradDual<N> {
    fn sum<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Self::zero(), |a, b| a + b)
    }
}

impl<const N: usize> Product for GradDual<N> {
    fn product<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Self::one(), |a, b| a * b)
    }
}

impl<const N: usize> PartialEq for GradDual<N> {
    fn eq(&self, o: &Self) -> bool {
        self.re == o.re
    }
}

impl<const N: usize> PartialEq<f64> for GradDual<N> {
    fn eq(&self, o: &f64) -> bool {
        self.re == *o
    }
}

impl<const N: usize> PartialOrd for GradDual<N> {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        self.re.partial_cmp(&o.re)
    }
}

impl<const N: usize> PartialOrd<f64> for GradDual<N> {
    fn partial_cmp(&self, o: &f64) -> Option<std::cmp::Ordering> {
        self.re.partial_cmp(o)
    }
}

impl<const N: usize> fmt::Display for GradDual<N> {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "{}", self.re)?;
        for (j, e) in self.eps.iter().enumerate() {
            write!(f, " + {e}ε{j}")?;
        }
        Ok(())
    }
}

impl<const N: usize> Zero for GradDual<N> {
    fn zero() -> Self {
        Self::constant(0.0)
    }
    fn is_zero(&self) -> bool {
        self.re == 0.0
    }
}

impl<const N: usize> One for GradDual<N> {
    fn one() -> Self {
        Self::constant(1.0)
    }
}

impl<const N: usize> Num for GradDual<N> {
    type FromStrRadixErr = <f64 as Num>::FromStrRadixErr;
    /// A number read from text is a constant.
    fn from_str_radix(s: &str, radix: u32) -> Result<Self, Self::FromStrRadixErr> {
        f64::from_str_radix(s, radix).map(Self::constant)
    }
}

impl<const N: usize> Signed for GradDual<N> {
    fn abs(&self) -> Self {
        if self.re.is_sign_negative() { -*self } else { *self }
    }
    fn abs_sub(&self, o: &Self) -> Self {
        if self.re > o.re { *self - *o } else { Self::zero() }
    }
    fn signum(&self) -> Self {
        Self::constant(if self.re > 0.0 {
            1.0
        } else if self.re < 0.0 {
            -1.0
        } else {
            0.0
        })
    }
    fn is_positive(&self) -> bool {
        self.re > 0.0
    }
    fn is_negative(&self) -> bool {
        self.re < 0.0
    }
}

impl<const N: usize> FromPrimitive for GradDual<N> {
    fn from_i64(n: i64) -> Option<Self> {
        f64::from_i64(n).map(Self::constant)
    }
    fn from_u64(n: u64) -> Option<Self> {
        f64::from_u64(n).map(Self::constant)
    }
    fn from_f64(n: f64) -> Option<Self> {
        Some(Self::constant(n))
    }
}

impl<const N: usize> DualStruct for GradDual<N> {
    type Real = f64;
    type Inner = f64;
    fn re(&self) -> f64 {
        self.re
    }
    fn from_inner(inner: &f64) -> Self {
        Self::constant(*inner)
    }
}

impl<const N: usize> Mappable<Self> for GradDual<N> {
    type Output<O> = O;
    fn map_dual<G: Fn(Self) -> O, O>(self, g: G) -> O {
        g(self)
    }
}

impl<const N: usize> DualNum for GradDual<N> {
    type Primitive = f64;
    const NDERIV: usize = 1;
    type InnerDual = f64;

    fn from_re(re: f64) -> Self {
        Self::constant(re)
    }

    #[inline]
    fn scale(self, factor: &f64) -> Self {
        self * *factor
    }

    #[inline]
    fn recip(&self) -> Self {
        self.unary(|d| d.recip())
    }

    fn powi(&self, n: i32) -> Self {
        self.unary(|d| d.powi(n))
    }
    fn powf(&self, n: f64) -> Self {
        self.unary(|d| d.powf(n))
    }
    fn sqrt(&self) -> Self {
        self.unary(|d| d.sqrt())
    }
    fn cbrt(&self) -> Self {
        self.unary(|d| d.cbrt())
    }
    fn exp(&self) -> Self {
        self.unary(|d| d.exp())
    }
    fn exp2(&self) -> Self {
        self.unary(|d| d.exp2())
    }
    fn exp_m1(&self) -> Self {
        self.unary(|d| d.exp_m1())
    }
    fn ln(&self) -> Self {
        self.unary(|d| d.ln())
    }
    fn log(&self, base: f64) -> Self {
        self.unary(|d| d.log(base))
    }
    fn log2(&self) -> Self {
        self.unary(|d| d.log2())
    }
    fn log10(&self) -> Self {
        self.unary(|d| d.log10())
    }
    fn ln_1p(&self) -> Self {
        self.unary(|d| d.ln_1p())
    }
    fn sin(&self) -> Self {
        self.unary(|d| d.sin())
    }
    fn cos(&self) -> Self {
        self.unary(|d| d.cos())
    }
    fn tan(&self) -> Self {
        self.unary(|d| d.tan())
    }

    /// One f64 sin_cos for both values; num-dual's `Dual64` supplies the derivatives.
    #[inline]
    fn sin_cos(&self) -> (Self, Self) {
        let (s, c) = Dual64::new(self.re, 1.0).sin_cos();
        (self.chain(s.re, s.eps), self.chain(c.re, c.eps))
    }

    fn asin(&self) -> Self {
        self.unary(|d| d.asin())
    }
    fn acos(&self) -> Self {
        self.unary(|d| d.acos())
    }
    fn atan(&self) -> Self {
        self.unary(|d| d.atan())
    }

    /// atan2(y, x) through the two partial derivatives num-dual gives for it.
    fn atan2(&self, other: Self) -> Self {
        let dy = Dual64::new(self.re, 1.0).atan2(Dual64::from_re(other.re));
        let dx = Dual64::from_re(self.re).atan2(Dual64::new(other.re, 1.0));
        let mut eps = [0.0; N];
        for j in 0..N {
            eps[j] = dy.eps * self.eps[j] + dx.eps * other.eps[j];
        }
        GradDual { re: dy.re, eps }
    }

    fn sinh(&self) -> Self {
        self.unary(|d| d.sinh())
    }
    fn cosh(&self) -> Self {
        self.unary(|d| d.cosh())
    }
    fn tanh(&self) -> Self {
        self.unary(|d| d.tanh())
    }
    fn asinh(&self) -> Self {
        self.unary(|d| d.asinh())
    }
    fn acosh(&self) -> Self {
        self.unary(|d| d.acosh())
    }
    fn atanh(&self) -> Self {
        self.unary(|d| d.atanh())
    }
    fn sph_j0(&self) -> Self {
        self.unary(|d| d.sph_j0())
    }
    fn sph_j1(&self) -> Self {
        self.unary(|d| d.sph_j1())
    }
    fn sph_j2(&self) -> Self {
        self.unary(|d| d.sph_j2())
    }
}
