//! Seeded random draws of states, inputs and parameters shared by the model tests.
#![allow(dead_code)]

use caster_model::{FrictionOnlyParams, PointMassWheelParams, TwoWheelParams, Vec2};
use nalgebra::SVector;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

pub fn rng(seed: u64) -> StdRng {
    StdRng::seed_from_u64(seed)
}

pub fn state6(r: &mut StdRng) -> SVector<f64, 6> {
    SVector::<f64, 6>::new(
        r.random_range(-3.0..3.0),
        r.random_range(-3.0..3.0),
        r.random_range(-3.1..3.1),
        r.random_range(-0.5..0.5),
        r.random_range(-0.5..0.5),
        r.random_range(-1.0..1.0),
    )
}

pub fn state3(r: &mut StdRng) -> SVector<f64, 3> {
    SVector::<f64, 3>::new(
        r.random_range(-3.0..3.0),
        r.random_range(-3.0..3.0),
        r.random_range(-3.1..3.1),
    )
}

pub fn force(r: &mut StdRng) -> Vec2<f64> {
    Vec2::new(r.random_range(-20.0..20.0), r.random_range(-20.0..20.0))
}

pub fn leg(r: &mut StdRng) -> Vec2<f64> {
    Vec2::new(r.random_range(-0.4..0.4), r.random_range(-0.4..0.4))
}

pub fn point_mass(r: &mut StdRng) -> PointMassWheelParams {
    PointMassWheelParams {
        m: r.random_range(2.0..5.0),
        inertia: r.random_range(0.1..0.6),
        x_c: r.random_range(-0.1..0.1),
        y_c: r.random_range(-0.1..0.1),
        mu_x: r.random_range(10.0..80.0),
        mu_y: r.random_range(1.0..10.0),
        theta_mu: r.random_range(-0.5..0.5),
    }
}

pub fn two_wheel(r: &mut StdRng) -> TwoWheelParams {
    TwoWheelParams {
        m: r.random_range(2.0..5.0),
        inertia: r.random_range(0.1..0.6),
        x_c: r.random_range(-0.1..0.1),
        y_c: r.random_range(-0.1..0.1),
        mu_x_r: r.random_range(10.0..80.0),
        mu_y_r: r.random_range(1.0..10.0),
        mu_x_l: r.random_range(10.0..80.0),
        mu_y_l: r.random_range(1.0..10.0),
        x_s: r.random_range(-0.1..0.1),
        y_s: r.random_range(0.0..0.3),
        b: r.random_range(0.15..0.35),
    }
}

pub fn friction_only(r: &mut StdRng) -> FrictionOnlyParams {
    FrictionOnlyParams {
        x_c: r.random_range(-0.1..0.1),
        y_c: r.random_range(-0.1..0.1),
        mu_x: r.random_range(10.0..80.0),
        mu_y: r.random_range(1.0..10.0),
        mu_theta: r.random_range(0.5..5.0),
        theta_mu: r.random_range(-0.5..0.5),
    }
}
