//! Scalar and planar-geometry aliases shared by every model, generic over dual numbers.

use nalgebra::{SVector, Vector2};
use num_dual::DualNum;
use std::ops::{Add, Mul, Sub};

/// The scalar every equation is written in: `f64` for simulation, a num-dual
/// vector dual for exact Jacobians. Nothing else about the type is assumed.
pub trait Scalar: DualNum<Primitive = f64> + Copy + Send + Sync {}
impl<T: DualNum<Primitive = f64> + Copy + Send + Sync> Scalar for T {}

/// A scalar `T` that combines with values of type `H`: `H` is `T` itself,
/// or plain `f64` data. On dual numbers a product with `f64` data costs one
/// multiply per derivative lane, against the product rule's two multiplies
/// and an add for data lifted to a dual, whose lanes are all zero.
pub trait With<H>: Scalar + Add<H, Output = Self> + Sub<H, Output = Self> + Mul<H, Output = Self> + From<H> {}
impl<T, H> With<H> for T where T: Scalar + Add<H, Output = T> + Sub<H, Output = T> + Mul<H, Output = T> + From<H> {}

/// A planar vector over the scalar `T`.
pub type Vec2<T> = Vector2<T>;

/// A state or input vector of fixed size over the scalar `T`.
pub type Vector<T, const N: usize> = SVector<T, N>;

/// Lifts an `f64` into the scalar type (a constant: zero derivative part).
#[inline]
pub fn c<T: Scalar>(v: f64) -> T {
    T::from(v)
}

/// Rotates `v` by the angle whose sine and cosine are given: [`rotate_by`]
/// with all three of one scalar type.
#[inline(always)]
pub fn rotate<T: Scalar>(sin: T, cos: T, v: Vec2<T>) -> Vec2<T> {
    rotate_by(sin, cos, v)
}

/// Rotates `v` by an angle whose sine and cosine are of type `H` (data, or
/// `T` itself), each product written `T * H`.
#[inline(always)]
pub fn rotate_by<T: With<H>, H: Scalar>(sin: H, cos: H, v: Vec2<T>) -> Vec2<T> {
    Vec2::new(v.x * cos - v.y * sin, v.x * sin + v.y * cos)
}

/// Rotates `v` by minus the angle whose sine and cosine are given.
#[inline(always)]
pub fn rotate_back<T: Scalar>(sin: T, cos: T, v: Vec2<T>) -> Vec2<T> {
    Vec2::new(cos * v.x + sin * v.y, -sin * v.x + cos * v.y)
}

/// `ω × a` for a planar angular velocity `ω` about +z, i.e. `J a` with `J` the
/// rotation by +90°.
#[inline(always)]
pub fn perp<T: Scalar>(a: Vec2<T>) -> Vec2<T> {
    Vec2::new(-a.y, a.x)
}

/// The planar cross product `a × b` (the z component).
#[inline(always)]
pub fn cross<T: Scalar>(a: Vec2<T>, b: Vec2<T>) -> T {
    a.x * b.y - a.y * b.x
}

/// Wraps an angle into (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut w = a.rem_euclid(two_pi);
    if w > std::f64::consts::PI {
        w -= two_pi;
    }
    w
}
