//! Create2 kinematics: clipping onto the feasible command set, exact arcs, gripper geometry.

mod common;

use caster_model::{Create2, Twist, Vec2};
use common::rng;
use rand::Rng;

fn create2() -> Create2 {
    Create2 {
        max_speed: 0.5,
        max_radius: 2.0,
        wheel_base: 0.235,
        body_radius: 0.17,
        gripper_offset: 0.25,
        axial_force_max: 20.0,
        lateral_force_max: 3.0,
    }
}

#[test]
fn clipped_commands_are_always_feasible_and_feasible_ones_unchanged() {
    let robot = create2();
    robot.validate().expect("valid robot");
    let mut r = rng(20);
    for _ in 0..20_000 {
        let cmd = Twist {
            v: r.random_range(-2.0..2.0),
            omega: r.random_range(-8.0..8.0),
        };
        let out = robot.clip(cmd);
        assert!(robot.is_feasible(out, 1e-12), "{cmd:?} clipped to infeasible {out:?}");
        let (l, rr) = robot.wheel_speeds(out);
        assert!(l.abs() <= robot.max_speed && rr.abs() <= robot.max_speed, "{out:?}");
        assert!(out.v.abs() <= robot.max_speed);
        assert!(out.omega == 0.0 || out.v.abs() <= robot.max_radius * out.omega.abs() * (1.0 + 1e-12));
        let again = robot.clip(out);
        assert!(
            (again.v - out.v).abs() <= 1e-12 && (again.omega - out.omega).abs() <= 1e-12,
            "idempotent"
        );
        if robot.is_feasible(cmd, 0.0) {
            assert_eq!(out, cmd, "feasible commands pass through");
        }
        // Never reverses the direction of travel or of turning.
        assert!(out.v * cmd.v >= 0.0 && out.omega * cmd.omega >= 0.0);
    }
    for straight in [Twist { v: 3.0, omega: 0.0 }, Twist { v: -3.0, omega: 0.0 }] {
        let out = robot.clip(straight);
        assert!(out.omega == 0.0 && (out.v - 0.5f64.copysign(straight.v)).abs() < 1e-15);
    }
    assert_eq!(
        robot.clip(Twist {
            v: f64::NAN,
            omega: 1.0
        }),
        Twist { v: 0.0, omega: 0.0 }
    );
}

#[test]
fn gentle_curves_snap_to_the_nearer_of_straight_and_max_radius() {
    let robot = create2();
    // |v/ω| = 0.4/0.01 = 40 m: nearly straight, so it goes straight.
    assert_eq!(robot.clip(Twist { v: 0.4, omega: 0.01 }).omega, 0.0);
    // |v/ω| = 0.4/0.15 ≈ 2.7 m: nearer to the 2 m arc (ω = 0.2) than to straight.
    let out = robot.clip(Twist { v: 0.4, omega: 0.15 });
    assert!((out.omega - 0.2).abs() < 1e-12 && (out.v - 0.4).abs() < 1e-12);
}

#[test]
fn step_follows_the_exact_arc() {
    let robot = create2();
    // Quarter circle of radius 1 m: v = 0.25 m/s, ω = 0.25 rad/s for π/2 / 0.25 s.
    let t = std::f64::consts::FRAC_PI_2 / 0.25;
    let end: [f64; 3] = robot.step([0.0, 0.0, 0.0], 0.25, 0.25, t);
    assert!((end[0] - 1.0).abs() < 1e-12 && (end[1] - 1.0).abs() < 1e-12);
    assert!((end[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    // Straight line and the small-angle branch agree with the limit.
    let straight: [f64; 3] = robot.step([1.0, 2.0, 0.5], 0.4, 0.0, 2.0);
    assert!((straight[0] - (1.0 + 0.8 * 0.5f64.cos())).abs() < 1e-15);
    let tiny: [f64; 3] = robot.step([1.0, 2.0, 0.5], 0.4, 1e-7, 2.0);
    assert!((tiny[0] - straight[0]).abs() < 1e-7 && (tiny[1] - straight[1]).abs() < 1e-6);
}

#[test]
fn gripper_point_and_force_split() {
    let robot = create2();
    let g = robot.gripper_point([1.0, 1.0, std::f64::consts::FRAC_PI_2]);
    assert!((g.x - 1.0).abs() < 1e-15 && (g.y - 1.25).abs() < 1e-15);
    let split = robot.gripper_force(std::f64::consts::FRAC_PI_2, Vec2::new(-2.0, 5.0));
    assert!((split.axial - 5.0).abs() < 1e-12 && (split.lateral - 2.0).abs() < 1e-12);
    assert!(robot.force_feasible(0.0, Vec2::new(19.0, 2.9), robot.lateral_force_max));
    assert!(!robot.force_feasible(0.0, Vec2::new(19.0, 3.1), robot.lateral_force_max));
    assert!(!robot.force_feasible(0.0, Vec2::new(-21.0, 0.0), robot.lateral_force_max));
    // A per-object lateral allowance (the walker) above the axial limit is capped by it.
    assert!(!robot.force_feasible(0.0, Vec2::new(0.0, 25.0), 30.0));
}

#[test]
fn invalid_robots_name_the_field() {
    let mut robot = create2();
    robot.wheel_base = 5.0;
    assert!(
        robot
            .validate()
            .expect_err("wider than the body")
            .to_string()
            .contains("wheel_base")
    );
    let mut robot = create2();
    robot.max_speed = -0.5;
    assert!(
        robot
            .validate()
            .expect_err("negative")
            .to_string()
            .contains("max_speed")
    );
    let mut robot = create2();
    robot.gripper_offset = 0.1;
    assert!(
        robot
            .validate()
            .expect_err("inside body")
            .to_string()
            .contains("gripper_offset")
    );
    let mut robot = create2();
    robot.lateral_force_max = f64::INFINITY;
    assert!(
        robot
            .validate()
            .expect_err("inf")
            .to_string()
            .contains("lateral_force_max")
    );
}

#[test]
fn robots_past_the_caps_are_refused_with_the_cap() {
    type Setter = fn(&mut Create2, f64);
    let cases: [(&str, Setter, f64); 5] = [
        ("max_speed", |r, v| r.max_speed = v, Create2::MAX_SPEED),
        ("max_radius", |r, v| r.max_radius = v, caster_model::MAX_COORDINATE),
        ("gripper_offset", |r, v| r.gripper_offset = v, Create2::MAX_LENGTH),
        ("axial_force_max", |r, v| r.axial_force_max = v, Create2::MAX_FORCE),
        ("lateral_force_max", |r, v| r.lateral_force_max = v, Create2::MAX_FORCE),
    ];
    for (field, set, cap) in cases {
        let mut robot = create2();
        // The force limits are ordered, so the axial one grows with either.
        robot.axial_force_max = Create2::MAX_FORCE;
        set(&mut robot, cap);
        robot.validate().unwrap_or_else(|e| panic!("{field} at its cap: {e}"));
        set(&mut robot, cap * 1.5);
        let message = robot.validate().expect_err(field).to_string();
        assert!(
            message.contains(field) && message.contains("largest accepted"),
            "{message}"
        );
    }
}
