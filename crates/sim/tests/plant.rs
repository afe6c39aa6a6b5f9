//! The simulator against physics and hand-computed facts: conservation, dissipation, caster alignment,
//! robot limits, collision timing, body contact, grasp slip and determinism.

use caster_model::{Contact, Create2, ObjectSpec, PointMassWheelParams, Twist, Vec2};
use caster_scenario::{Room, parse_object, parse_robot, parse_room};
use caster_sim::contact::leg_force;
use caster_sim::{
    Body, BodyState, EventKind, Gripper, LearnedParams, Plant, PlantObject, ProcessNoise, Sim, SimConfig,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn walker() -> ObjectSpec {
    parse_object(include_str!("../../../scenarios/objects/walker.toml"), "walker.toml").expect("shipped file")
}

fn gray_chair() -> ObjectSpec {
    parse_object(
        include_str!("../../../scenarios/objects/gray_chair.toml"),
        "gray_chair.toml",
    )
    .expect("shipped file")
}

fn robot() -> Create2 {
    parse_robot(include_str!("../../../scenarios/robot.toml"), "robot.toml").expect("shipped file")
}

fn open_room() -> Room {
    parse_room(
        "name = \"lab\"\nwalls = { x_min = -5.0, x_max = 5.0, y_min = -5.0, y_max = 5.0 }\n",
        "lab.toml",
    )
    .expect("valid room")
}

fn quiet() -> SimConfig {
    let mut c = SimConfig::default();
    c.robot.wheel_noise_sd = 0.0;
    c.mocap.position_sd = 0.0;
    c.mocap.angle_sd = 0.0;
    c.force_sensor.noise_sd = 0.0;
    c
}

fn moving_state(object: &PlantObject, r: &mut StdRng) -> BodyState {
    let mut s = object.at_rest([
        r.random_range(-1.0..1.0),
        r.random_range(-1.0..1.0),
        r.random_range(-3.0..3.0),
    ]);
    s.com_velocity = Vec2::new(r.random_range(-0.5..0.5), r.random_range(-0.5..0.5));
    s.omega = r.random_range(-1.0..1.0);
    for phi in &mut s.swivel {
        *phi = r.random_range(-3.0..3.0);
    }
    s
}

#[test]
fn momentum_is_conserved_without_friction_or_force() {
    let mut spec = gray_chair();
    for leg in &mut spec.legs {
        leg.contact = Contact::Caster {
            trail: 0.035,
            rolling: 0.0,
            lateral: 0.0,
            swivel_damping: 0.02,
        };
    }
    let object = PlantObject::from_spec(&spec, 9.81).expect("valid");
    let mut r = StdRng::seed_from_u64(1);
    for _ in 0..10 {
        let mut s = moving_state(&object, &mut r);
        let p0 = s.com_velocity * object.mass;
        let l0 = object.mass * (s.com.x * s.com_velocity.y - s.com.y * s.com_velocity.x) + object.inertia * s.omega;
        for _ in 0..3000 {
            object.substep(&mut s, &[], 1e-3);
        }
        let l1 = object.mass * (s.com.x * s.com_velocity.y - s.com.y * s.com_velocity.x) + object.inertia * s.omega;
        assert!((s.com_velocity * object.mass - p0).norm() < 1e-12, "linear momentum");
        assert!(
            (l1 - l0).abs() < 1e-9,
            "angular momentum about the world origin: {l0} then {l1}"
        );
    }
}

#[test]
fn energy_only_decreases_with_friction_and_no_force() {
    let mut r = StdRng::seed_from_u64(2);
    for spec in [walker(), gray_chair()] {
        let object = PlantObject::from_spec(&spec, 9.81).expect("valid");
        let h = 1e-3_f64.min(0.5 / object.stiffness_rate());
        for _ in 0..10 {
            let mut s = moving_state(&object, &mut r);
            let mut e = object.kinetic_energy(&s);
            for _ in 0..3000 {
                object.substep(&mut s, &[], h);
                let next = object.kinetic_energy(&s);
                assert!(
                    next <= e * (1.0 + 1e-12),
                    "{}: energy rose from {e} to {next}",
                    spec.name
                );
                e = next;
            }
            assert!(e < 1e-3, "{}: friction should nearly stop it in 3 s, KE {e}", spec.name);
        }
    }
}

#[test]
fn caster_swivel_aligns_with_a_steady_motion_direction() {
    let caster = Contact::Caster {
        trail: 0.035,
        rolling: 2.5,
        lateral: 25.0,
        swivel_damping: 0.02,
    };
    let theta = 0.4;
    let v = Vec2::new(0.3, 0.1);
    for start in [-2.5, -1.0, 0.5, 2.0, 3.0] {
        let mut phi: f64 = start;
        for _ in 0..3000 {
            phi += 1e-3 * leg_force(&caster, v, 0.0, theta, phi, 10.0).swivel_rate;
        }
        // The rolling direction (wheel-frame y) at world angle θ + φ + π/2
        // points along the motion, with the wheel trailing behind.
        let rolling = theta + phi + std::f64::consts::FRAC_PI_2;
        let err = caster_model::wrap_angle(rolling - v.y.atan2(v.x));
        assert!(err.abs() < 1e-3, "start {start}: misaligned by {err} rad");
    }
}

#[test]
fn robot_commands_never_exceed_speed_or_curvature_limits() {
    let robot = robot();
    let spec = walker();
    let mut sim = Sim::new(
        &spec,
        &robot,
        &open_room(),
        Plant::Hifi,
        SimConfig::default(),
        [3.0, 3.0, 0.0],
        [0.0, 0.0, 0.0],
        7,
    )
    .expect("valid");
    let mut r = StdRng::seed_from_u64(3);
    for _ in 0..200 {
        let cmd = Twist {
            v: r.random_range(-1.5..1.5),
            omega: r.random_range(-6.0..6.0),
        };
        sim.step(cmd, Gripper::Open).expect("finite command");
        let t = sim.truth();
        assert!(
            robot.is_feasible(t.command, 1e-12),
            "{cmd:?} executed as {:?}",
            t.command
        );
        let speed = t.robot_velocity[0].hypot(t.robot_velocity[1]);
        assert!(speed <= robot.max_speed + 1e-3, "body speed {speed}");
        if t.robot_pose[0].abs() > 3.0 || t.robot_pose[1].abs() > 3.0 {
            break;
        }
    }
    assert!(
        sim.step(
            Twist {
                v: f64::NAN,
                omega: 0.0
            },
            Gripper::Open
        )
        .is_err()
    );
}

#[test]
fn driving_into_a_wall_reports_the_contact_at_the_expected_time() {
    let spec = walker();
    let mut sim = Sim::new(
        &spec,
        &robot(),
        &open_room(),
        Plant::Hifi,
        quiet(),
        [2.0, 2.0, 0.0],
        [-3.0, -2.0, std::f64::consts::PI],
        1,
    )
    .expect("valid");
    for _ in 0..60 {
        sim.step(Twist { v: 0.5, omega: 0.0 }, Gripper::Open).expect("finite");
    }
    let hit = sim
        .events()
        .iter()
        .find(|e| {
            matches!(
                &e.kind,
                EventKind::Contact {
                    a: Body::Robot,
                    b: Body::Wall
                }
            )
        })
        .expect("the robot reaches the wall at x = -5");
    // From x = −3 to x = −5 + 0.17 is 1.83 m at 0.5 m/s, plus the wheels'
    // 0.08 s lag: 3.74 s.
    assert!((hit.t - 3.74).abs() < 0.05, "contact at {} s", hit.t);
}

#[test]
fn the_body_pressed_against_a_leg_is_pushed_off_its_path() {
    // The gray chair's front legs are at x = ±0.22, y = 0.22 (radius 0.02):
    // the robot enters between them 5 cm off centre and so overlaps one.
    let spec = gray_chair();
    let run = |with_chair: bool| {
        let room = open_room();
        let chair_pose = if with_chair { [0.0, 0.0, 0.0] } else { [3.0, 3.0, 0.0] };
        let mut sim = Sim::new(
            &spec,
            &robot(),
            &room,
            Plant::Hifi,
            quiet(),
            chair_pose,
            [0.05, 0.6, -std::f64::consts::FRAC_PI_2],
            1,
        )
        .expect("valid");
        let mut peak = Vec2::zeros();
        for _ in 0..25 {
            sim.step(Twist { v: 0.2, omega: 0.0 }, Gripper::Open).expect("finite");
            if sim.truth().body_force.norm() > peak.norm() {
                peak = sim.truth().body_force;
            }
        }
        (sim.truth().robot_pose, peak, sim.truth().object_pose)
    };
    let (free, free_peak, _) = run(false);
    let (pushed, peak, chair) = run(true);
    assert_eq!(free_peak, Vec2::zeros());
    // The right leg (x = +0.22) presses the body towards −x.
    assert!(peak.x < -1.0, "peak disturbance {peak:?} N");
    assert!(
        pushed[0] < free[0] - 1e-4,
        "knocked towards −x: {} against {}",
        pushed[0],
        free[0]
    );
    assert!(
        chair[0].hypot(chair[1]) > 1e-3 || chair[2].abs() > 1e-3,
        "and the chair pushed"
    );
}

/// A robot whose gripper point sits on `leg` of an object at the origin,
/// approaching along the object's −y (from behind it).
fn behind_leg(spec: &ObjectSpec, leg: usize, robot: &Create2) -> [f64; 3] {
    let p = spec.legs[leg].position;
    [p[0], p[1] - robot.gripper_offset, std::f64::consts::FRAC_PI_2]
}

#[test]
fn grasp_pushes_the_object_and_slips_past_the_lateral_limit() {
    let robot = robot();
    let spec = gray_chair();
    let rear = 2; // rear_left
    let mut sim = Sim::new(
        &spec,
        &robot,
        &open_room(),
        Plant::Hifi,
        quiet(),
        [0.0, 0.0, 0.0],
        behind_leg(&spec, rear, &robot),
        3,
    )
    .expect("valid");
    sim.step(Twist { v: 0.0, omega: 0.0 }, Gripper::Close).expect("finite");
    assert_eq!(sim.grasped(), Some(rear));
    for _ in 0..20 {
        sim.step(Twist { v: 0.2, omega: 0.0 }, Gripper::Close).expect("finite");
    }
    let t = sim.truth();
    assert!(t.object_pose[1] > 0.2, "pushed forward: {:?}", t.object_pose);
    let obs = sim.observe();
    assert!(obs.axial_force > 0.0, "pushing reads positive: {}", obs.axial_force);
    // Turning in place swings the gripper sideways against the chair.
    for _ in 0..30 {
        sim.step(Twist { v: 0.0, omega: 2.0 }, Gripper::Close).expect("finite");
    }
    assert_eq!(sim.grasped(), None);
    assert!(
        sim.events()
            .iter()
            .any(|e| matches!(e.kind, EventKind::GraspLost { leg, .. } if leg == rear))
    );
}

#[test]
fn same_seed_same_run_bit_for_bit() {
    let run = |seed: u64| {
        let robot = robot();
        let spec = walker();
        let mut sim = Sim::new(
            &spec,
            &robot,
            &open_room(),
            Plant::Hifi,
            SimConfig::default(),
            [0.0, 0.0, 0.0],
            behind_leg(&spec, 2, &robot),
            seed,
        )
        .expect("valid");
        let mut out = Vec::new();
        for k in 0..40 {
            let cmd = Twist {
                v: 0.15,
                omega: if k > 20 { 0.2 } else { 0.0 },
            };
            out.push(sim.step(cmd, Gripper::Close).expect("finite"));
        }
        out
    };
    assert_eq!(run(11), run(11));
    assert_ne!(run(11), run(12));
}

#[test]
fn model_plant_moves_by_the_learned_model() {
    let (mut sim, spec) = model_walker_sim(ProcessNoise::NONE);
    let params = walker_model();
    sim.step(Twist { v: 0.0, omega: 0.0 }, Gripper::Close).expect("finite");
    // Pulling is stable; pushing a model-1 object, which has no rotational
    // friction, is not.
    for _ in 0..20 {
        sim.step(Twist { v: -0.2, omega: 0.0 }, Gripper::Close).expect("finite");
    }
    let t = sim.truth();
    assert!(t.object_pose[1] < -0.2 && t.object_velocity[1] < -0.1, "{t:?}");
    let bad = Plant::Model {
        params: LearnedParams::PointMassWheel(PointMassWheelParams { m: -1.0, ..params }),
        noise: ProcessNoise::NONE,
    };
    let err = Sim::new(
        &spec,
        &robot(),
        &open_room(),
        bad,
        quiet(),
        [0.0; 3],
        [1.0, 1.0, 0.0],
        5,
    )
    .err()
    .expect("negative mass");
    assert!(err.to_string().contains("`m`"), "{err}");
}

#[test]
fn motion_capture_latency_reports_the_pose_of_one_period_ago() {
    let robot = robot();
    let spec = walker();
    let mut config = quiet();
    config.mocap.latency = 0.1;
    let mut sim = Sim::new(
        &spec,
        &robot,
        &open_room(),
        Plant::Hifi,
        config,
        [0.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        2,
    )
    .expect("valid");
    let mut previous = sim.truth().robot_pose;
    for _ in 0..10 {
        let obs = sim.step(Twist { v: 0.3, omega: 0.3 }, Gripper::Open).expect("finite");
        for k in 0..3 {
            assert!(
                (obs.robot_pose[k] - previous[k]).abs() < 1e-12,
                "{:?} vs {previous:?}",
                obs.robot_pose
            );
        }
        previous = sim.truth().robot_pose;
    }
}

/// Φ1 parameters near the walker's body values.
fn walker_model() -> PointMassWheelParams {
    PointMassWheelParams {
        m: 2.5,
        inertia: 0.15,
        x_c: 0.0,
        y_c: -0.03,
        mu_x: 50.0,
        mu_y: 15.0,
        theta_mu: 0.0,
    }
}

/// The walker on the model plant, the robot's gripper on leg 2.
fn model_walker_sim(noise: ProcessNoise) -> (Sim, ObjectSpec) {
    let robot = robot();
    let spec = walker();
    let plant = Plant::Model {
        params: LearnedParams::PointMassWheel(walker_model()),
        noise,
    };
    let start = behind_leg(&spec, 2, &robot);
    let sim = Sim::new(&spec, &robot, &open_room(), plant, quiet(), [0.0; 3], start, 5).expect("valid");
    (sim, spec)
}

fn held_leg(pose: [f64; 3], leg: [f64; 2]) -> [f64; 2] {
    let (s, c) = pose[2].sin_cos();
    [pose[0] + c * leg[0] - s * leg[1], pose[1] + s * leg[0] + c * leg[1]]
}

#[test]
fn model_plant_noise_turns_the_object_about_the_held_leg() {
    let noise = ProcessNoise {
        position_sd: 0.01,
        angle_sd: 0.05,
        velocity_sd: 0.0,
        angular_velocity_sd: 0.0,
    };
    let (mut sim, spec) = model_walker_sim(noise);
    let leg = spec.legs[2].position;
    let start = held_leg(sim.truth().object_pose, leg);
    let mut turned: f64 = 0.0;
    for _ in 0..10 {
        let obs = sim.step(Twist { v: 0.0, omega: 0.0 }, Gripper::Close).expect("finite");
        assert_eq!(obs.grasped, Some(2));
        let t = sim.truth();
        let now = held_leg(t.object_pose, leg);
        let moved = (now[0] - start[0]).hypot(now[1] - start[1]);
        // Only the grasp spring's give moves it: no force, so well under 1 mm.
        assert!(moved < 1e-3, "the held leg moved {moved} m");
        turned = turned.max(t.object_pose[2].abs());
    }
    assert!(turned > 0.03, "the noise never turned the object ({turned} rad)");
}

#[test]
fn a_released_model_plant_object_comes_to_rest() {
    let (mut sim, _) = model_walker_sim(ProcessNoise::NONE);
    sim.step(Twist { v: 0.0, omega: 0.0 }, Gripper::Close).expect("finite");
    for _ in 0..15 {
        sim.step(Twist { v: -0.2, omega: 0.6 }, Gripper::Close).expect("finite");
    }
    let v0 = sim.truth().object_velocity;
    assert!(v0[2].abs() > 0.05, "no spin to stop: {v0:?}");
    let obs = sim.step(Twist { v: 0.0, omega: 0.0 }, Gripper::Open).expect("finite");
    assert_eq!(obs.grasped, None);
    for _ in 0..9 {
        sim.step(Twist { v: 0.0, omega: 0.0 }, Gripper::Open).expect("finite");
    }
    // Friction only adds to the decay, so one second is at most e^(-1/τ).
    let bound = (-1.0 / caster_sim::MODEL_REST_TIME).exp() * 1.05;
    let v = sim.truth().object_velocity;
    for k in 0..3 {
        assert!(
            v[k].abs() <= v0[k].abs() * bound + 1e-6,
            "component {k}: {v:?} from {v0:?}"
        );
    }
}

#[test]
fn in_the_model_plant_the_body_passes_the_legs_it_does_not_hold() {
    // The drive of `the_body_pressed_against_a_leg_is_pushed_off_its_path`,
    // on the model plant: a leg that pushed the robot could not be pushed
    // back (the models take one force), so neither happens.
    let spec = gray_chair();
    let params = PointMassWheelParams {
        m: 3.5,
        inertia: 0.3,
        x_c: 0.0,
        y_c: 0.0,
        mu_x: 20.0,
        mu_y: 20.0,
        theta_mu: 0.0,
    };
    let run = |with_chair: bool| {
        let chair_pose = if with_chair { [0.0, 0.0, 0.0] } else { [3.0, 3.0, 0.0] };
        let plant = Plant::Model {
            params: LearnedParams::PointMassWheel(params),
            noise: ProcessNoise::NONE,
        };
        let start = [0.05, 0.6, -std::f64::consts::FRAC_PI_2];
        let mut sim = Sim::new(&spec, &robot(), &open_room(), plant, quiet(), chair_pose, start, 1).expect("valid");
        for _ in 0..25 {
            sim.step(Twist { v: 0.2, omega: 0.0 }, Gripper::Open).expect("finite");
            assert_eq!(sim.truth().body_force, Vec2::zeros());
        }
        (sim.truth().robot_pose, sim.truth().object_pose, sim.leg_overlap())
    };
    let (free, _, none) = run(false);
    let (through, chair, overlap) = run(true);
    assert_eq!(free, through);
    assert_eq!(chair, [0.0, 0.0, 0.0]);
    // What it did is measured: the body's centre (radius 0.17) passed
    // 0.17 m from the leg at x = 0.22 (radius 0.019), 0.019 m inside it.
    assert_eq!(none, 0.0);
    assert!((overlap - 0.019).abs() < 1e-3, "overlap {overlap} m");
}

#[test]
fn a_room_built_in_code_that_its_file_would_not_pass_or_a_far_off_pose_is_refused() {
    let build = |room: &Room, object: [f64; 3]| {
        Sim::new(
            &walker(),
            &robot(),
            room,
            Plant::Hifi,
            quiet(),
            object,
            [-1.0, 0.0, 0.0],
            1,
        )
        .err()
        .map(|e| e.to_string())
    };
    assert_eq!(build(&open_room(), [0.0; 3]), None);
    let mut nan = open_room();
    nan.walls.x_max = f64::NAN;
    assert!(build(&nan, [0.0; 3]).is_some_and(|e| e.contains("room `lab`: walls")));
    let mut clockwise = open_room();
    clockwise.obstacles.push(caster_scenario::Obstacle {
        name: "box".into(),
        polygon: vec![[2.0, 2.0], [2.0, 3.0], [3.0, 3.0], [3.0, 2.0]],
    });
    let err = build(&clockwise, [0.0; 3]).expect("refused");
    assert!(err.contains("obstacles[0] `box`"), "{err}");
    let err = build(&open_room(), [1e300, 1e300, 0.0]).expect("refused");
    assert!(err.contains("initial object pose"), "{err}");
}

#[test]
fn an_implausibly_light_object_is_refused_with_its_mass_named_instead_of_running_for_days() {
    // The shipped objects step at the 1 ms cap: 100 substeps per period.
    let config = SimConfig::default();
    for spec in [walker(), gray_chair()] {
        let object = PlantObject::from_spec(&spec, config.gravity).expect("shipped object");
        assert_eq!(
            caster_sim::physics_substeps(&object, &robot(), &Plant::Hifi, &config),
            100
        );
    }
    // A 10 mg walker would need millions of substeps a period, on either plant.
    let mut light = walker();
    light.mass = 1e-5;
    let noise = ProcessNoise::NONE;
    for plant in [
        Plant::Hifi,
        Plant::Model {
            params: LearnedParams::PointMassWheel(walker_model()),
            noise,
        },
    ] {
        let object = PlantObject::from_spec(&light, config.gravity).expect("valid spec");
        assert!(caster_sim::physics_substeps(&object, &robot(), &plant, &config) > caster_sim::MAX_PHYSICS_SUBSTEPS);
        let err = Sim::new(
            &light,
            &robot(),
            &open_room(),
            plant,
            quiet(),
            [0.0; 3],
            [-1.0, 0.0, 0.0],
            1,
        )
        .err()
        .expect("refused");
        let text = err.to_string();
        assert!(
            text.contains("walker") && text.contains("`mass`") && text.contains("0.00001 kg"),
            "{text}"
        );
    }
    // So light that the count saturates: said as a bound, not as a count.
    light.mass = 1e-300;
    let err = Sim::new(
        &light,
        &robot(),
        &open_room(),
        Plant::Hifi,
        quiet(),
        [0.0; 3],
        [-1.0, 0.0, 0.0],
        1,
    )
    .err()
    .expect("refused")
    .to_string();
    assert!(err.contains("needs more than 4294967295 physics substeps"), "{err}");
}

/// The robot's pose after 3 s of pulling the walker's leg 2 at 0.15 m/s on the contact plant.
fn pull_for_three_seconds(config: SimConfig) -> [f64; 3] {
    let (spec, robot) = (walker(), robot());
    let start = behind_leg(&spec, 2, &robot);
    let mut sim = Sim::new(&spec, &robot, &open_room(), Plant::Hifi, config, [0.0; 3], start, 1).expect("valid");
    let mut pose = start;
    for _ in 0..30 {
        pose = sim
            .step(Twist { v: 0.15, omega: 0.0 }, Gripper::Close)
            .expect("steps")
            .robot_pose;
    }
    pose
}

#[test]
fn a_stiffer_grasp_or_body_contact_takes_more_substeps_and_stays_stable() {
    // At 1 ms substeps a 1e7 N/m grasp spring is past the explicit step's
    // stability bound: the robot spun 5.3 rad in 3 s. Counting the springs'
    // natural frequencies in the substep, a stiffer grasp is only a more rigid one.
    let reference = pull_for_three_seconds(quiet());
    for stiffness in [1e7, 1e9] {
        let mut config = quiet();
        config.grasp.stiffness = stiffness;
        let object = PlantObject::from_spec(&walker(), config.gravity).expect("shipped");
        assert!(caster_sim::physics_substeps(&object, &robot(), &Plant::Hifi, &config) > 100);
        let pose = pull_for_three_seconds(config);
        let moved = (pose[0] - reference[0]).hypot(pose[1] - reference[1]);
        assert!(
            moved < 0.05 && (pose[2] - reference[2]).abs() < 0.1,
            "grasp {stiffness:e} N/m: {pose:?} against {reference:?}"
        );
    }
    // Stiffer still needs more substeps than a period may take: refused, by name.
    for (field, set) in [
        (
            "grasp",
            (|c: &mut SimConfig| c.grasp.stiffness = 1e12) as fn(&mut SimConfig),
        ),
        ("body_contact", |c: &mut SimConfig| c.body_contact.stiffness = 1e12),
    ] {
        let mut config = quiet();
        set(&mut config);
        let err = Sim::new(
            &walker(),
            &robot(),
            &open_room(),
            Plant::Hifi,
            config,
            [0.0; 3],
            [-1.0, 0.0, 0.0],
            1,
        )
        .err()
        .expect("refused");
        assert!(err.to_string().contains(field), "{err}");
    }
}

#[test]
fn a_model_plant_whose_state_goes_non_finite_is_an_error_not_a_pose() {
    // A friction of 1e308 N s/m passes the parameter's domain (non-negative,
    // finite) and overflows in the first substep.
    let (spec, robot) = (walker(), robot());
    let plant = Plant::Model {
        params: LearnedParams::PointMassWheel(PointMassWheelParams {
            mu_x: 1e308,
            mu_y: 1e308,
            ..walker_model()
        }),
        noise: ProcessNoise::NONE,
    };
    let start = behind_leg(&spec, 2, &robot);
    let mut sim = Sim::new(&spec, &robot, &open_room(), plant, quiet(), [0.0; 3], start, 5).expect("valid");
    let mut ended = None;
    for _ in 0..20 {
        match sim.step(Twist { v: 0.15, omega: 0.0 }, Gripper::Close) {
            Ok(o) => assert!(o.object_pose.iter().all(|v| v.is_finite()), "{o:?}"),
            Err(e) => {
                ended = Some(e);
                break;
            }
        }
    }
    let err = ended.expect("diverged").to_string();
    assert!(err.contains("diverged"), "{err}");
}
