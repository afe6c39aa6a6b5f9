//! The MPC problems: obstacle clearance checked with parry, infeasibility reported, the linearized
//! plan against the nonlinear model, the curvature disjunction, and the MPS round trip.

use caster_model::{Create2, Dynamics, LinearStep, PointMassWheel, PointMassWheelParams, StepConfig, Vec2, linearize};
use caster_solver::mps;
use caster_solver::route::along;
use caster_solver::{
    BnbSettings, Bounds, ClarabelNode, Footprint, ForceLimits, Horizon, ManipulationProblem, MotionProblem, Obstacle,
    Scene, SoftClearance, Status, Weights, inflate, nominal_states, nominal_traj, nominal_traj_stepped, opt_manipulate,
    opt_motion,
};
use nalgebra::SVector;
use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::query;
use parry2d_f64::shape::Ball;

/// Branch-and-bound settings without a wall-clock limit that binds: these
/// tests check what is found, and a loaded machine must not change it.
fn settings() -> BnbSettings {
    BnbSettings::new()
        .with_time_limit(std::time::Duration::from_secs(3600))
        .expect("a positive limit")
}

fn rect(name: &str, x0: f64, x1: f64, y0: f64, y1: f64) -> Obstacle {
    Obstacle::from_points(name, &[[x0, y0], [x1, y0], [x1, y1], [x0, y1]]).expect("convex")
}

fn scene(obstacles: Vec<Obstacle>) -> Scene {
    Scene {
        walls: Bounds {
            x_lo: 0.0,
            x_hi: 5.0,
            y_lo: 0.0,
            y_hi: 4.0,
        },
        obstacles,
    }
}

const WEIGHTS: Weights = Weights {
    path_position: 1.0,
    path_heading: 0.1,
    terminal_position: 10.0,
    terminal_heading: 1.0,
    effort: 1e-4,
};

/// A manipulation problem with hard clearances of 0.2 m about the origin,
/// the gripper's limits along heading 0 and no force smoothing: the base the
/// bad-input cases change one field of.
fn plain<'a>(
    start: SVector<f64, 6>,
    goal: [f64; 3],
    linear: &'a [LinearStep<6>],
    horizon: Horizon,
    scene: &'a Scene,
) -> ManipulationProblem<'a, 6> {
    ManipulationProblem {
        footprint: None,
        start,
        goal,
        linear,
        horizon,
        weights: WEIGHTS,
        force: ForceLimits {
            headings: vec![0.0],
            axial: 20.0,
            lateral: 3.0,
        },
        scene,
        clearance: 0.2,
        step_clearance: None,
        force_rate: 0.0,
        previous_force: None,
        soft_clearance: None,
    }
}

fn distance_to(obstacle: &Obstacle, p: [f64; 2]) -> f64 {
    let d = query::distance(
        &Pose::new(Vector::new(p[0], p[1]), 0.0),
        &Ball::new(0.0),
        &Pose::IDENTITY,
        &obstacle.shape,
    )
    .expect("supported");
    d.distance
}

#[test]
fn planned_positions_keep_the_clearance_from_every_obstacle() {
    let s = scene(vec![rect("bed", 1.5, 2.5, 0.8, 2.2), rect("table", 3.2, 3.8, 2.6, 3.4)]);
    let horizon = Horizon {
        steps: 20,
        dt: 0.3,
        rate: [0.4, 0.4, 0.5],
        terminal: None,
    };
    let clearance = 0.3;
    for (start, goal) in [
        ([0.8, 1.5, 0.0], [4.2, 1.5, 0.0]),
        ([0.6, 0.5, 0.0], [3.5, 3.7, 1.0]),
        ([4.5, 3.0, 0.0], [1.0, 1.4, 0.5]),
    ] {
        let built = nominal_traj(start, goal, &horizon, &WEIGHTS, &s, clearance).expect("valid");
        let plan = built
            .solve(&mut ClarabelNode::default(), &settings(), None)
            .expect("solves");
        assert_eq!(plan.status, Status::Optimal, "{start:?} → {goal:?}");
        for (h, p) in plan.poses().iter().enumerate().skip(1) {
            for o in &s.obstacles {
                let d = distance_to(o, [p[0], p[1]]);
                assert!(d >= clearance - 1e-6, "step {h}: {p:?} is {d} from {}", o.name);
            }
            assert!(
                p[0] >= clearance - 1e-6
                    && p[0] <= 5.0 - clearance + 1e-6
                    && p[1] >= clearance - 1e-6
                    && p[1] <= 4.0 - clearance + 1e-6
            );
        }
        let end = plan.poses()[horizon.steps];
        let gap = |p: [f64; 3]| (p[0] - goal[0]).hypot(p[1] - goal[1]);
        assert!(gap(end) < gap(start) - 1.0, "{start:?} → {goal:?} ends at {end:?}");
        assert!(
            plan.presolve.pairs_dropped > 0,
            "far sides are presolved away: {:?}",
            plan.presolve
        );
    }
}

#[test]
fn a_walled_in_goal_is_infeasible_and_so_is_a_start_inside_an_obstacle() {
    let walls = vec![
        rect("w", 2.0, 2.2, 1.0, 3.0),
        rect("e", 2.8, 3.0, 1.0, 3.0),
        rect("s", 2.0, 3.0, 1.0, 1.2),
        rect("n", 2.0, 3.0, 2.8, 3.0),
    ];
    let s = scene(walls);
    let horizon = Horizon {
        steps: 15,
        dt: 0.3,
        rate: [0.4, 0.4, 0.5],
        terminal: Some([0.1, 0.1, 0.2]),
    };
    let built = nominal_traj([0.5, 0.5, 0.0], [2.5, 2.0, 0.0], &horizon, &WEIGHTS, &s, 0.1).expect("valid");
    let plan = built
        .solve(&mut ClarabelNode::default(), &settings(), None)
        .expect("no error");
    assert_eq!(plan.status, Status::Infeasible);
    assert!(plan.states.is_empty());
    let inside = nominal_traj(
        [2.1, 2.0, 0.0],
        [0.5, 0.5, 0.0],
        &Horizon {
            terminal: None,
            ..horizon
        },
        &WEIGHTS,
        &s,
        0.1,
    )
    .expect("valid");
    let plan = inside
        .solve(&mut ClarabelNode::default(), &settings(), None)
        .expect("no error");
    assert_eq!(plan.status, Status::Infeasible);
}

#[test]
fn a_start_inside_the_clearance_leaves_along_a_rising_one() {
    // A robot just let go 5 cm from a table's face, wanting 0.21 m: one
    // clearance for every step has no first step; rising by 0.1 m a step
    // from what the start has, the path leaves, and each pose keeps its
    // step's clearance (parry's distance; square-cornered inflation keeps
    // at least the Euclidean one).
    let table = rect("table", 2.0, 2.5, 1.5, 2.5);
    let s = scene(vec![table.clone()]);
    let horizon = Horizon {
        steps: 12,
        dt: 0.4,
        rate: [0.35, 0.35, 1.5],
        terminal: None,
    };
    let (start, goal) = ([2.25, 1.45, 0.0], [2.25, 0.6, 0.0]);
    let want = 0.21;
    let one = nominal_traj(start, goal, &horizon, &WEIGHTS, &s, want).expect("valid");
    let plan = one
        .solve(&mut ClarabelNode::default(), &settings(), None)
        .expect("no error");
    assert_eq!(plan.status, Status::Infeasible);
    let from = s.clearance([start[0], start[1]]) - 0.005;
    assert!((from - 0.045).abs() < 1e-9, "the start keeps {from}");
    let ramp: Vec<f64> = (1..=horizon.steps).map(|h| want.min(from + 0.1 * h as f64)).collect();
    let stepped = nominal_traj_stepped(start, goal, &horizon, &WEIGHTS, &s, &ramp).expect("valid");
    let plan = stepped
        .solve(&mut ClarabelNode::default(), &settings(), None)
        .expect("no error");
    assert_eq!(plan.status, Status::Optimal);
    for (h, p) in plan.poses().iter().enumerate().skip(1) {
        let d = distance_to(&table, [p[0], p[1]]);
        assert!(
            d >= ramp[h - 1] - 1e-6,
            "step {h} is {d} from the table, wanting {}",
            ramp[h - 1]
        );
    }
    let end = plan.poses()[horizon.steps];
    assert!((end[0] - goal[0]).hypot(end[1] - goal[1]) < 0.05, "ends at {end:?}");
}

fn walker() -> PointMassWheelParams {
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

/// One manipulation plan for the walker pulled by its front-left leg.
fn manipulation_plan(
    start: SVector<f64, 6>,
    goal: [f64; 3],
    s: &Scene,
    iterations: usize,
) -> (caster_solver::Plan, Vec<LinearStep<6>>) {
    let dt = 0.1;
    let horizon = Horizon {
        steps: 15,
        dt,
        rate: [0.4, 0.4, 0.6],
        terminal: None,
    };
    let nominal = nominal_traj([start[0], start[1], start[2]], goal, &horizon, &WEIGHTS, s, 0.36)
        .expect("valid")
        .solve(&mut ClarabelNode::default(), &settings(), None)
        .expect("solves");
    let mut states = nominal_states::<6>(&nominal.poses(), dt);
    states[0] = start;
    let inputs = vec![Vec2::zeros(); horizon.steps];
    let leg = Vec2::new(-0.25, 0.2);
    let linear =
        linearize::<PointMassWheel, 6, 7>(&states, &inputs, &leg, &walker(), &StepConfig::PAPER).expect("lengths");
    let force = ForceLimits {
        headings: vec![start[2] + std::f64::consts::FRAC_PI_2],
        axial: 20.0,
        lateral: 10.0,
    };
    let solve = |linear: &[LinearStep<6>]| {
        let p = ManipulationProblem {
            force: force.clone(),
            clearance: 0.36,
            ..plain(start, goal, linear, horizon, s)
        };
        opt_manipulate(&p)
            .expect("valid")
            .solve(&mut ClarabelNode::default(), &settings(), None)
            .expect("solves")
    };
    let mut plan = solve(&linear);
    let mut linear = linear;
    // Re-linearize along the plan itself, as closed-loop MPC does along the
    // previous step's plan.
    for _ in 0..iterations {
        let states: Vec<SVector<f64, 6>> = plan.states.iter().map(|x| SVector::from_column_slice(x)).collect();
        let inputs: Vec<Vec2<f64>> = plan.inputs.iter().map(|u| Vec2::new(u[0], u[1])).collect();
        linear =
            linearize::<PointMassWheel, 6, 7>(&states, &inputs, &leg, &walker(), &StepConfig::PAPER).expect("lengths");
        plan = solve(&linear);
    }
    (plan, linear)
}

#[test]
fn the_linearized_plan_tracks_the_nonlinear_model_at_walking_speeds() {
    let s = scene(vec![rect("bed", 0.0, 2.1, 1.6, 2.6)]);
    let start = SVector::<f64, 6>::new(3.0, 1.0, 0.0, 0.0, 0.0, 0.0);
    let drift = |plan: &caster_solver::Plan| {
        let mut x = start;
        let leg = Vec2::new(-0.25, 0.2);
        let mut worst: f64 = 0.0;
        for (h, u) in plan.inputs.iter().enumerate() {
            x = PointMassWheel::step(&x, &Vec2::new(u[0], u[1]), &leg, &walker(), &StepConfig::PAPER);
            let planned = &plan.states[h + 1];
            worst = worst.max((x[0] - planned[0]).hypot(x[1] - planned[1]));
        }
        worst
    };
    let (first, _) = manipulation_plan(start, [1.5, 1.0, 0.3], &s, 0);
    let (plan, _) = manipulation_plan(start, [1.5, 1.0, 0.3], &s, 2);
    assert_eq!(plan.status, Status::Optimal);
    let (d0, d2) = (drift(&first), drift(&plan));
    // Stated tolerance: 1 cm over the 1.5 s horizon once linearized along
    // the plan (closed-loop MPC linearizes along the previous plan).
    assert!(
        d2 < 0.01,
        "nonlinear rollout drifts {d2} m from the plan (first linearization: {d0} m)"
    );
    assert!(d2 <= d0);
    let plan = &plan;
    let moved = (plan.states[15][0] - start[0]).abs();
    assert!(moved > 0.05, "the plan moves the walker ({moved} m)");
}

#[test]
fn force_limits_need_one_heading_or_one_per_step() {
    let s = scene(vec![rect("bed", 0.0, 2.1, 1.6, 2.6)]);
    let start = SVector::<f64, 6>::new(2.6, 1.2, 0.3, 0.0, 0.0, 0.0);
    let linear = linearize::<PointMassWheel, 6, 7>(
        &[start; 6],
        &[Vec2::zeros(); 5],
        &Vec2::new(0.25, 0.2),
        &walker(),
        &StepConfig::PAPER,
    )
    .expect("ok");
    let problem = |headings: Vec<f64>| {
        opt_manipulate(&ManipulationProblem {
            footprint: None,
            start,
            goal: [3.0, 1.0, 0.3],
            linear: &linear,
            horizon: Horizon {
                steps: 5,
                dt: 0.1,
                rate: [0.5, 0.5, 1.0],
                terminal: None,
            },
            weights: WEIGHTS,
            force: ForceLimits {
                headings,
                axial: 20.0,
                lateral: 3.0,
            },
            scene: &s,
            clearance: 0.36,
            step_clearance: None,
            force_rate: 0.0,
            previous_force: None,
            soft_clearance: None,
        })
    };
    assert!(problem(vec![0.3]).is_ok());
    assert!(problem(vec![0.3; 5]).is_ok());
    for bad in [vec![], vec![0.3; 3], vec![0.3; 6], vec![f64::NAN]] {
        let err = problem(bad.clone()).err().unwrap_or_else(|| panic!("{bad:?} built"));
        assert!(err.to_string().contains("force.headings"), "{bad:?}: {err}");
    }
}

#[test]
fn mps_round_trips_exactly() {
    let s = scene(vec![
        rect("bed", 0.0, 2.1, 1.6, 2.6),
        rect("cabinet", 4.4, 5.0, 0.0, 1.2),
    ]);
    let start = SVector::<f64, 6>::new(2.6, 1.2, 0.3, 0.0, 0.0, 0.0);
    let dt = 0.1;
    let states = vec![start; 16];
    let inputs = vec![Vec2::zeros(); 15];
    let linear =
        linearize::<PointMassWheel, 6, 7>(&states, &inputs, &Vec2::new(0.25, 0.2), &walker(), &StepConfig::PAPER)
            .expect("ok");
    let force = ForceLimits {
        headings: vec![0.3],
        axial: 20.0,
        lateral: 3.0,
    };
    let horizon = Horizon {
        steps: 15,
        dt,
        rate: [0.5, 0.5, 1.0],
        terminal: None,
    };
    let built = opt_manipulate(&ManipulationProblem {
        footprint: None,
        start,
        goal: [1.2, 1.1, 1.57],
        linear: &linear,
        horizon,
        weights: WEIGHTS,
        force,
        scene: &s,
        clearance: 0.36,
        step_clearance: None,
        force_rate: 0.0,
        previous_force: None,
        soft_clearance: None,
    })
    .expect("valid");
    assert!(
        !built.miqp.binaries.is_empty(),
        "near the bed there are binaries to export"
    );
    let text = mps::write(&built.miqp, "walker_task1");
    let back = mps::read(&text).expect("parses");
    let m = &built.miqp;
    assert_eq!(back.names, m.names);
    // The names are the solver's documented ones.
    for expected in ["x_0_0", "x_x_1", "x_th_1", "u_x_0", "u_y_0"] {
        assert!(
            m.names.iter().any(|n| n == expected),
            "no variable `{expected}` in {:?}",
            m.names
        );
    }
    let rows: Vec<&str> = m.rows.iter().map(|r| r.name.as_str()).collect();
    for expected in ["rate_0_1_hi", "axial_0_lo", "dyn_0_0", "any_bed_3"] {
        assert!(rows.contains(&expected), "no row `{expected}` in {rows:?}");
    }
    assert_eq!((&back.lb, &back.ub, &back.q), (&m.lb, &m.ub, &m.q));
    assert_eq!(back.binaries, m.binaries);
    assert_eq!(back.constant, m.constant);
    let sorted = |p: &[(usize, usize, f64)]| {
        let mut p = p.to_vec();
        p.sort_by_key(|a| (a.0, a.1));
        p
    };
    assert_eq!(sorted(&back.p), sorted(&m.p));
    assert_eq!(back.rows.len(), m.rows.len());
    for (a, b) in back.rows.iter().zip(&m.rows) {
        let mut ta = a.terms.clone();
        let mut tb = b.terms.clone();
        ta.sort_by_key(|t| t.0);
        tb.sort_by_key(|t| t.0);
        assert_eq!((&a.name, a.sense, a.rhs, ta), (&b.name, b.sense, b.rhs, tb));
    }
    assert!(mps::read("ROWS\n X bad\n").is_err());
    // Empty, or cut short before ENDATA, the text would read as a smaller problem.
    let half = text[..text.len() / 2].rfind('\n').expect("lines");
    for cut in ["", &text[..=half]] {
        let err = mps::read(cut).unwrap_err().to_string();
        assert!(err.contains("no ENDATA"), "{err}");
    }
    // A value Rust would read as NaN or infinity, and a column naming a row
    // twice, are the file's errors at their line.
    let head = "NAME t\nROWS\n N obj\n L c\nCOLUMNS\n";
    for (body, line, what) in [
        (" x obj NaN\n", 6, "finite"),
        (" x c inf\n", 6, "finite"),
        (" x obj 1\n x c 1 c 2\n", 7, "second time"),
    ] {
        let err = mps::read(&format!("{head}{body}")).unwrap_err().to_string();
        assert!(
            err.contains(&format!("line {line}")) && err.contains(what),
            "{body:?}: {err}"
        );
    }
}

#[test]
fn robot_motion_respects_the_curvature_disjunction() {
    let robot = Create2 {
        max_speed: 0.5,
        max_radius: 2.0,
        wheel_base: 0.235,
        body_radius: 0.17,
        gripper_offset: 0.25,
        axial_force_max: 20.0,
        lateral_force_max: 3.0,
    };
    let s = scene(vec![rect("bed", 0.0, 2.1, 1.6, 2.6)]);
    let horizon = Horizon {
        steps: 12,
        dt: 0.2,
        rate: [0.5, 0.5, robot.max_omega()],
        terminal: None,
    };
    let p = MotionProblem {
        robot: &robot,
        start: [4.5, 2.0, std::f64::consts::PI],
        goal: [3.6, 0.8, -1.2],
        nominal: &[],
        horizon,
        weights: WEIGHTS,
        scene: &s,
    };
    // Nominal commands no robot has are refused, not linearized into an
    // "infeasible" problem.
    let wild = [[1e300, 1e300]; 12];
    let err = opt_motion(&MotionProblem { nominal: &wild, ..p }).unwrap_err();
    assert!(err.to_string().contains("nominal"), "{err}");
    let plan = opt_motion(&p)
        .expect("valid")
        .solve(&mut ClarabelNode::default(), &settings(), None)
        .expect("solves");
    assert_eq!(plan.status, Status::Optimal);
    for [v, w] in &plan.inputs {
        let straight = w.abs() < 1e-6;
        assert!(
            straight || v.abs() <= robot.max_radius * w.abs() + 1e-6,
            "v = {v}, ω = {w}"
        );
        assert!(v.abs() + 0.5 * robot.wheel_base * w.abs() <= robot.max_speed + 1e-6);
    }
    let end = plan.poses()[12];
    let start_gap = (4.5f64 - 3.6).hypot(2.0 - 0.8);
    assert!(
        (end[0] - 3.6).hypot(end[1] - 0.8) < start_gap,
        "it approaches the grasp pose: {end:?}"
    );
}

#[test]
fn bad_problems_are_errors_not_panics() {
    let s = scene(vec![]);
    let h = Horizon {
        steps: 0,
        dt: 0.1,
        rate: [0.5, 0.5, 1.0],
        terminal: None,
    };
    assert!(nominal_traj([1.0, 1.0, 0.0], [2.0, 2.0, 0.0], &h, &WEIGHTS, &s, 0.2).is_err());
    // Too long a horizon would allocate its dense Hessian before failing.
    for steps in [caster_solver::MAX_HORIZON_STEPS + 1, 1 << 40, usize::MAX] {
        let long = Horizon { steps, ..h };
        let err = nominal_traj([1.0, 1.0, 0.0], [2.0, 2.0, 0.0], &long, &WEIGHTS, &s, 0.2).unwrap_err();
        assert!(err.to_string().contains("horizon.steps"), "{err}");
    }
    let h = Horizon { steps: 5, ..h };
    assert!(nominal_traj([f64::NAN, 1.0, 0.0], [2.0, 2.0, 0.0], &h, &WEIGHTS, &s, 0.2).is_err());
    assert!(nominal_traj([1.0, 1.0, 0.0], [2.0, 2.0, 0.0], &h, &WEIGHTS, &s, -0.2).is_err());
    let bad = Weights {
        path_position: -1.0,
        ..WEIGHTS
    };
    assert!(nominal_traj([1.0, 1.0, 0.0], [2.0, 2.0, 0.0], &h, &bad, &s, 0.2).is_err());
    assert!(Obstacle::from_points("line", &[[0.0, 0.0], [1.0, 0.0]]).is_err());
    // Listed clockwise, a square's normals would point inwards and the Big-M
    // rows would keep plans inside it; a dent would make the rows wrong.
    let clockwise = [[-1.0, -1.0], [-1.0, 1.0], [1.0, 1.0], [1.0, -1.0]];
    let err = Obstacle::from_points("box", &clockwise).unwrap_err().to_string();
    assert!(err.contains("`box`") && err.contains("clockwise"), "{err}");
    let dented = [[0.0, 0.0], [2.0, 0.0], [1.0, 0.5], [2.0, 2.0], [0.0, 2.0]];
    assert!(Obstacle::from_points("dent", &dented).is_err());
    let collinear = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]];
    assert!(Obstacle::from_points("flat", &collinear).is_err());
    let err = opt_manipulate(&plain(SVector::zeros(), [1.0, 1.0, 0.0], &[], h, &s));
    assert!(err.is_err());
    let _ = PointMassWheel::KIND;
    // A start velocity past the coordinate cap overflowed the rows into a NaN
    // plan called optimal; walls at ±∞, built in code, held infinities.
    let states = vec![SVector::<f64, 6>::new(1.0, 1.0, 0.0, 0.0, 0.0, 0.0); h.steps + 1];
    let inputs = vec![Vec2::zeros(); h.steps];
    let linear =
        linearize::<PointMassWheel, 6, 7>(&states, &inputs, &Vec2::new(0.2, 0.0), &walker(), &StepConfig::PAPER)
            .expect("lengths");
    let fast = SVector::<f64, 6>::new(1.0, 1.0, 0.0, 0.0, 1e308, 0.0);
    let err = opt_manipulate(&plain(fast, [2.0, 2.0, 0.0], &linear, h, &s)).unwrap_err();
    assert!(
        err.to_string().contains("start") && err.to_string().contains("1e308"),
        "{err}"
    );
    let mut open = scene(vec![]);
    open.walls.x_hi = f64::INFINITY;
    let err = nominal_traj([1.0, 1.0, 0.0], [2.0, 2.0, 0.0], &h, &WEIGHTS, &open, 0.2).unwrap_err();
    assert!(err.to_string().contains("scene.walls"), "{err}");
    // A state without a heading has no pose to plan.
    let flat = vec![
        LinearStep::<2> {
            a: nalgebra::SMatrix::identity(),
            b: nalgebra::SMatrix::zeros(),
            c: SVector::zeros(),
        };
        h.steps
    ];
    let six = plain(states[0], [2.0, 2.0, 0.0], &linear, h, &s);
    let two = ManipulationProblem::<2> {
        footprint: None,
        start: SVector::<f64, 2>::new(1.0, 1.0),
        goal: six.goal,
        linear: &flat,
        horizon: h,
        weights: WEIGHTS,
        force: six.force.clone(),
        scene: &s,
        clearance: 0.2,
        step_clearance: None,
        force_rate: 0.0,
        previous_force: None,
        soft_clearance: None,
    };
    let err = opt_manipulate(&two).unwrap_err();
    assert!(err.to_string().contains("start"), "{err}");
    // With no headings the footprint's reach is the most over every heading.
    let square = [[0.2, 0.2], [-0.2, 0.2], [-0.2, -0.2], [0.2, -0.2]];
    let f = Footprint {
        vertices: &square,
        headings: &[],
        band: 0.0,
        own_faces: false,
    };
    assert!((f.extent(1, [1.0, 0.0]) - 0.2 * 2f64.sqrt()).abs() < 1e-12);
}

#[test]
fn a_start_or_goal_the_room_cannot_hold_is_an_error_not_an_optimal_plan() {
    // Each of these was "solved" Optimal: the start outside the walls stood
    // still (the bounds never exclude the start), and a goal in a wall or in
    // the cabinet was approached as near as the clearance let, for ever.
    let s = scene(vec![rect("cabinet", 2.6, 3.4, 1.1, 1.9)]);
    let h = Horizon {
        steps: 10,
        dt: 0.1,
        rate: [0.5, 0.5, 1.0],
        terminal: None,
    };
    let cases = [
        ([7.0, 1.5, 0.0], [4.0, 1.5, 0.0], "start", "outside the walls"),
        ([1.0, 1.5, 0.0], [9.0, 1.5, 0.0], "goal", "outside the walls"),
        ([1.0, 1.5, 0.0], [3.0, 1.5, 0.0], "goal", "inside obstacle `cabinet`"),
    ];
    for (start, goal, field, why) in cases {
        let err = nominal_traj(start, goal, &h, &WEIGHTS, &s, 0.2)
            .unwrap_err()
            .to_string();
        assert!(err.contains(field) && err.contains(why), "{start:?} → {goal:?}: {err}");
    }
    let err = nominal_traj([1.0, 1.5, 0.0], [f64::NAN, 1.5, 0.0], &h, &WEIGHTS, &s, 0.2).unwrap_err();
    assert!(err.to_string().contains("not finite"), "{err}");
    // The manipulation problem refuses a blocked goal as the path problem does.
    let states = vec![SVector::<f64, 6>::new(1.0, 1.5, 0.0, 0.0, 0.0, 0.0); h.steps + 1];
    let inputs = vec![Vec2::zeros(); h.steps];
    let linear =
        linearize::<PointMassWheel, 6, 7>(&states, &inputs, &Vec2::new(0.2, 0.0), &walker(), &StepConfig::PAPER)
            .expect("lengths");
    let err = opt_manipulate(&plain(states[0], [3.0, 1.5, 0.0], &linear, h, &s)).unwrap_err();
    assert!(err.to_string().contains("inside obstacle `cabinet`"), "{err}");
    // A goal beside the cabinet, within the clearance but outside it, is a
    // goal the plan approaches as near as it may: not an error.
    let near = nominal_traj([1.0, 1.5, 0.0], [2.5, 1.5, 0.0], &h, &WEIGHTS, &s, 0.2).expect("builds");
    let plan = near
        .solve(&mut ClarabelNode::default(), &settings(), None)
        .expect("solves");
    assert!(plan.status.has_plan(), "{:?}", plan.status);
    // The robot's path problem takes a blocked target on purpose, and stops
    // short of it: a guide towards a grasp pose that may be by a wall.
    let blocked = nominal_traj_stepped([1.0, 1.5, 0.0], [3.0, 1.5, 0.0], &h, &WEIGHTS, &s, &[0.2])
        .expect("builds")
        .solve(&mut ClarabelNode::default(), &settings(), None)
        .expect("solves");
    assert!(blocked.status.has_plan(), "{:?}", blocked.status);
    let last = blocked.states.last().expect("a plan");
    assert!(last[0] < 2.6 - 0.2 + 1e-6, "{last:?}");
    assert!(!Status::Infeasible.has_plan() && !Status::NodeLimit.has_plan());
    assert!(Status::Feasible { gap: 0.5 }.has_plan());
}

#[test]
fn scene_clearance_is_the_largest_inflation_a_point_stays_outside() {
    let table = rect("table", 1.0, 2.0, 1.0, 1.5);
    let s = scene(vec![table.clone()]);
    // Off the corner (2, 1.5) by (0.3, 0.2): 0.36 m away, but the square-cornered
    // inflation reaches it at 0.3.
    for p in [[2.3, 1.7], [0.5, 1.2], [1.4, 0.6], [1.5, 2.2]] {
        let c = table.separation(p);
        let outside = |h: &caster_solver::HalfSpaces| {
            h.normals
                .iter()
                .zip(&h.offsets)
                .any(|(n, b)| n[0] * p[0] + n[1] * p[1] > *b)
        };
        assert!(
            outside(&inflate(&table, c - 1e-9).expect("valid")),
            "{p:?} outside at {c}"
        );
        assert!(
            !outside(&inflate(&table, c + 1e-9).expect("valid")),
            "{p:?} inside past {c}"
        );
        assert!(c <= distance_to(&table, p) + 1e-12);
        // The scene's clearance is the least of that and the walls'.
        let walls = p[0].min(5.0 - p[0]).min(p[1]).min(4.0 - p[1]);
        assert_eq!(s.clearance(p), c.min(walls));
    }
    assert!((s.clearance([2.3, 1.7]) - 0.3).abs() < 1e-12);
    // Inside an obstacle, negative.
    assert!(s.clearance([1.5, 1.2]) < 0.0);
}

/// `Obstacle::distance` is the distance to the nearest of 1000 points along
/// each side outside, and the (negative) separation inside;
/// `Scene::distance` is the least of it and the walls'.
#[test]
fn obstacle_distance_is_the_euclidean_distance_to_the_boundary() {
    let corners = [[1.0, 1.0], [2.0, 0.8], [2.6, 1.6], [1.9, 2.4], [1.1, 2.0]];
    let pentagon = Obstacle::from_points("pentagon", &corners).expect("convex");
    let boundary: Vec<[f64; 2]> = (0..corners.len())
        .flat_map(|i| {
            let (a, b) = (corners[i], corners[(i + 1) % corners.len()]);
            (0..=1000).map(move |k| {
                let t = f64::from(k) / 1000.0;
                [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
            })
        })
        .collect();
    let brute = |p: [f64; 2]| {
        boundary
            .iter()
            .map(|q| (p[0] - q[0]).hypot(p[1] - q[1]))
            .fold(f64::INFINITY, f64::min)
    };
    let s = scene(vec![pentagon.clone()]);
    let mut outside = 0;
    for i in 0..40 {
        for j in 0..32 {
            let p = [0.05 + 0.09 * f64::from(i), 0.05 + 0.09 * f64::from(j)];
            let d = pentagon.distance(p);
            if pentagon.separation(p) > 0.0 {
                outside += 1;
                // The sampled boundary is within half a sample spacing (0.6 mm).
                assert!(d <= brute(p) + 1e-12 && brute(p) - d < 6e-4, "{p:?}: {d}");
                assert!(d >= pentagon.separation(p) - 1e-12);
            } else {
                assert_eq!(d, pentagon.separation(p));
            }
            let walls = p[0].min(5.0 - p[0]).min(p[1]).min(4.0 - p[1]);
            assert_eq!(s.distance(p), d.min(walls));
        }
    }
    assert!(outside > 1000, "most of the grid is outside: {outside}");
    // Off a corner the distance exceeds the separation: (2.6, 1.6) + (0.3, 0).
    assert!(pentagon.distance([2.9, 1.6]) > pentagon.separation([2.9, 1.6]) + 0.01);
}

/// The manipulation horizon of the per-step tests: 15 steps of 0.1 s.
fn fifteen_steps() -> Horizon {
    Horizon {
        steps: 15,
        dt: 0.1,
        rate: [0.4, 0.4, 0.6],
        terminal: None,
    }
}

/// A clearance per step is kept step by step (checked by the obstacle's own
/// separation), and a list of the wrong length is an error naming the field.
#[test]
fn step_clearances_are_kept_step_by_step() {
    let bed = rect("bed", 0.0, 2.1, 1.6, 2.6);
    let s = scene(vec![bed.clone()]);
    let start = SVector::<f64, 6>::new(3.0, 1.0, 0.0, 0.0, 0.0, 0.0);
    let goal = [1.2, 1.1, 1.2];
    let (_, linear) = manipulation_plan(start, goal, &s, 0);
    let horizon = fifteen_steps();
    let force = ForceLimits {
        headings: vec![std::f64::consts::FRAC_PI_2],
        axial: 20.0,
        lateral: 10.0,
    };
    let clearances: Vec<f64> = (1..=15).map(|k| 0.3 + 0.01 * k as f64).collect();
    let mut problem = ManipulationProblem {
        footprint: None,
        start,
        goal,
        linear: &linear,
        horizon,
        weights: WEIGHTS,
        force,
        scene: &s,
        clearance: 0.3,
        step_clearance: Some(&clearances),
        force_rate: 0.0,
        previous_force: None,
        soft_clearance: None,
    };
    let plan = opt_manipulate(&problem)
        .expect("valid")
        .solve(&mut ClarabelNode::default(), &settings(), None)
        .expect("solves");
    assert_eq!(plan.status, Status::Optimal);
    for (h, x) in plan.states.iter().enumerate().skip(1) {
        let sep = bed.separation([x[0], x[1]]);
        assert!(
            sep >= clearances[h - 1] - 1e-6,
            "step {h}: separation {sep} < {}",
            clearances[h - 1]
        );
    }
    problem.step_clearance = Some(&clearances[..3]);
    let Err(err) = opt_manipulate(&problem) else {
        panic!("three clearances for fifteen steps must be an error");
    };
    assert!(err.to_string().contains("clearance"), "{err}");
}

/// The force-rate term: total variation of the planned force falls as its
/// weight rises, a large weight holds every step at the force applied last,
/// and a negative weight or a non-finite previous force is a named error.
#[test]
fn the_force_rate_term_smooths_the_plan_towards_the_last_force() {
    let s = scene(Vec::new());
    let start = SVector::<f64, 6>::new(3.0, 1.0, 0.0, 0.0, 0.0, 0.0);
    let goal = [2.0, 1.5, 0.5];
    let (_, linear) = manipulation_plan(start, goal, &s, 0);
    let horizon = fifteen_steps();
    let force = ForceLimits {
        headings: vec![std::f64::consts::PI],
        axial: 20.0,
        lateral: 10.0,
    };
    let previous = [-1.0, 0.5];
    let problem = |w: f64, prev: [f64; 2]| ManipulationProblem {
        footprint: None,
        start,
        goal,
        linear: &linear,
        horizon,
        weights: WEIGHTS,
        force: force.clone(),
        scene: &s,
        clearance: 0.3,
        step_clearance: None,
        force_rate: w,
        previous_force: Some(prev),
        soft_clearance: None,
    };
    let solve = |w: f64| {
        let problem = problem(w, previous);
        let plan = opt_manipulate(&problem)
            .expect("valid")
            .solve(&mut ClarabelNode::default(), &settings(), None)
            .expect("solves");
        assert_eq!(plan.status, Status::Optimal);
        plan.inputs
    };
    let variation = |u: &[[f64; 2]]| {
        let mut v = (u[0][0] - previous[0]).hypot(u[0][1] - previous[1]);
        for h in 1..u.len() {
            v += (u[h][0] - u[h - 1][0]).hypot(u[h][1] - u[h - 1][1]);
        }
        v
    };
    let (free, some, stiff) = (solve(0.0), solve(1.0), solve(1e6));
    assert!(
        variation(&some) < variation(&free),
        "{} vs {}",
        variation(&some),
        variation(&free)
    );
    for u in &stiff {
        assert!((u[0] - previous[0]).hypot(u[1] - previous[1]) < 1e-3, "{u:?}");
    }
    for (w, prev) in [(-1.0, previous), (0.1, [f64::NAN, 0.0])] {
        let problem = problem(w, prev);
        let Err(err) = opt_manipulate(&problem) else {
            panic!("weight {w}, previous {prev:?} must be an error");
        };
        assert!(
            err.to_string().contains("force_rate") || err.to_string().contains("previous_force"),
            "{err}"
        );
    }
}

/// Soft clearances: where the hard problem is feasible the soft one's plan
/// is the hard one, with no slack; where the clearance asked rises faster
/// than the object can move, the hard problem is infeasible and the soft one
/// plans, coming no nearer than the clearance less the slack it reports, and
/// backing away from the bed; a bad penalty or bound is an error naming it.
#[test]
fn soft_clearances_plan_where_hard_ones_are_infeasible_and_change_nothing_elsewhere() {
    let bed = rect("bed", 0.0, 2.1, 1.6, 2.6);
    let s = scene(vec![bed.clone()]);
    let start = SVector::<f64, 6>::new(3.0, 1.0, 0.0, 0.0, 0.0, 0.0);
    let goal = [1.2, 1.1, 1.2];
    let (_, linear) = manipulation_plan(start, goal, &s, 0);
    let force = ForceLimits {
        headings: vec![std::f64::consts::FRAC_PI_2],
        axial: 20.0,
        lateral: 10.0,
    };
    let soft = SoftClearance {
        penalty: 1000.0,
        max_slack: 0.3,
    };
    let solve = |clearances: &[f64], soft_clearance: Option<SoftClearance>| {
        opt_manipulate(&ManipulationProblem {
            footprint: None,
            start,
            goal,
            linear: &linear,
            horizon: fifteen_steps(),
            weights: WEIGHTS,
            force: force.clone(),
            scene: &s,
            clearance: 0.3,
            step_clearance: Some(clearances),
            force_rate: 0.0,
            previous_force: None,
            soft_clearance,
        })
        .expect("valid")
        .solve(&mut ClarabelNode::default(), &settings(), None)
        .expect("solves")
    };
    let feasible = vec![0.3; 15];
    let (hard, relaxed) = (solve(&feasible, None), solve(&feasible, Some(soft)));
    assert_eq!((hard.status, relaxed.status), (Status::Optimal, Status::Optimal));
    assert!(relaxed.clearance_slack < 1e-6, "{}", relaxed.clearance_slack);
    assert!(
        (hard.objective - relaxed.objective).abs() < 1e-4 * hard.objective.abs().max(1.0),
        "{} vs {}",
        hard.objective,
        relaxed.objective
    );
    // The start is 0.6 m below the bed; 0.8 m from step 1 on is 0.2 m more
    // than the 0.03 m a step the rate limit allows.
    let start_separation = bed.separation([start[0], start[1]]);
    let far = vec![start_separation + 0.2; 15];
    assert_eq!(solve(&far, None).status, Status::Infeasible);
    let plan = solve(&far, Some(soft));
    assert!(matches!(plan.status, Status::Optimal), "{:?}", plan.status);
    assert!(
        plan.clearance_slack > 0.1 && plan.clearance_slack <= soft.max_slack + 1e-9,
        "slack {}",
        plan.clearance_slack
    );
    let separations: Vec<f64> = plan.states.iter().map(|x| bed.separation([x[0], x[1]])).collect();
    for (h, sep) in separations.iter().enumerate().skip(1) {
        assert!(sep + plan.clearance_slack >= far[h - 1] - 1e-6, "step {h}: {sep}");
    }
    // It backs away from the bed over the horizon, as fast as its 10 N of
    // lateral force moves it (8 cm, measured).
    assert!(separations[15] > separations[1] + 0.04, "{separations:?}");
    for bad in [
        SoftClearance { penalty: 0.0, ..soft },
        SoftClearance {
            penalty: f64::NAN,
            ..soft
        },
        SoftClearance {
            max_slack: -0.1,
            ..soft
        },
    ] {
        let Err(err) = opt_manipulate(&ManipulationProblem {
            footprint: None,
            start,
            goal,
            linear: &linear,
            horizon: fifteen_steps(),
            weights: WEIGHTS,
            force: force.clone(),
            scene: &s,
            clearance: 0.3,
            step_clearance: None,
            force_rate: 0.0,
            previous_force: None,
            soft_clearance: Some(bad),
        }) else {
            panic!("{bad:?} must be an error");
        };
        assert!(err.to_string().contains("soft_clearance"), "{err}");
    }
}

/// A 0.9 × 0.5 m footprint about its centre, like the rack's.
const RACK: [[f64; 2]; 4] = [[-0.45, -0.25], [0.45, -0.25], [0.45, 0.25], [-0.45, 0.25]];

fn placed(pose: [f64; 3], vertices: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let (s, c) = pose[2].sin_cos();
    vertices
        .iter()
        .map(|v| [pose[0] + c * v[0] - s * v[1], pose[1] + s * v[0] + c * v[1]])
        .collect()
}

/// The exact distance from the footprint at `pose` to the room: the nearest
/// vertex to a wall, and parry's polygon-to-polygon distance to each obstacle
/// (0 when they overlap).
fn footprint_distance(s: &Scene, pose: [f64; 3], vertices: &[[f64; 2]]) -> f64 {
    let world = placed(pose, vertices);
    let walls = world
        .iter()
        .map(|p| {
            (p[0] - s.walls.x_lo)
                .min(s.walls.x_hi - p[0])
                .min(p[1] - s.walls.y_lo)
                .min(s.walls.y_hi - p[1])
        })
        .fold(f64::INFINITY, f64::min);
    let polygon = Obstacle::from_points("footprint", &world).expect("convex");
    s.obstacles
        .iter()
        .map(|o| {
            query::distance(&Pose::IDENTITY, &polygon.shape, &Pose::IDENTITY, &o.shape)
                .expect("supported")
                .distance
        })
        .fold(walls, f64::min)
}

#[test]
fn footprint_clearance_never_exceeds_the_exact_distance_and_is_exact_beside_a_face() {
    let s = scene(vec![
        rect("bed", 1.0, 4.0, 0.8, 2.6),
        Obstacle::from_points("table", &[[0.6, 3.0], [1.4, 2.9], [1.2, 3.6]]).expect("convex"),
    ]);
    let mut separated = 0;
    for i in 0..25 {
        for j in 0..20 {
            for k in 0..8 {
                let pose = [0.1 + 0.2 * f64::from(i), 0.1 + 0.2 * f64::from(j), 0.4 * f64::from(k)];
                let c = s.footprint_clearance(pose, &RACK, 0.0);
                let exact = footprint_distance(&s, pose, &RACK);
                assert!(c <= exact + 1e-9, "{pose:?}: {c} > exact {exact}");
                if c > 0.0 {
                    separated += 1;
                    assert!(exact > 0.0, "{pose:?}: positive clearance {c} but touching");
                }
            }
        }
    }
    assert!(separated > 300, "{separated} separated poses");
    // Squarely below the bed's face and clear of the walls' corners, the
    // clearance is the gap: 0.8 − (0.5 + 0.25).
    let c = s.footprint_clearance([2.0, 0.5, 0.0], &RACK, 0.0);
    assert!((c - 0.05).abs() < 1e-12, "{c}");
    assert!((footprint_distance(&s, [2.0, 0.5, 0.0], &RACK) - 0.05).abs() < 1e-12);
    // Inside the bed with no vertices, a NaN vertex or a NaN pose: touching, not infinitely clear.
    let mut nan_vertex = RACK.to_vec();
    nan_vertex[1][0] = f64::NAN;
    for (pose, vertices) in [
        ([2.0, 1.5, 0.0], &[][..]),
        ([2.0, 1.5, 0.0], &nan_vertex[..]),
        ([f64::NAN, 0.5, 0.0], &RACK[..]),
    ] {
        assert_eq!(
            s.footprint_clearance(pose, vertices, 0.0),
            f64::NEG_INFINITY,
            "{pose:?}"
        );
    }
}

/// With the footprint's own faces among the separating lines, the clearance
/// lies between the obstacles' faces alone and the exact distance, and at a
/// band of 0 it is positive exactly when the polygons do not touch (two
/// convex polygons are apart iff a face normal of one separates them).
#[test]
fn own_faces_clearance_lies_between_the_obstacle_faces_and_the_exact_distance() {
    let s = scene(vec![
        rect("bed", 1.0, 4.0, 0.8, 2.6),
        Obstacle::from_points("table", &[[0.6, 3.0], [1.4, 2.9], [1.2, 3.6]]).expect("convex"),
    ]);
    let (mut gained, mut separated) = (0, 0);
    for i in 0..25 {
        for j in 0..20 {
            for k in 0..8 {
                let pose = [
                    0.1 + 0.2 * f64::from(i),
                    0.1 + 0.2 * f64::from(j),
                    0.4 * f64::from(k) + 0.1,
                ];
                let exact = footprint_distance(&s, pose, &RACK);
                let faces = s.footprint_clearance(pose, &RACK, 0.0);
                let own = s.footprint_clearance_with_own_faces(pose, &RACK, 0.0);
                assert!(faces <= own + 1e-12, "{pose:?}: {faces} > {own}");
                assert!(own <= exact + 1e-9, "{pose:?}: {own} > exact {exact}");
                assert_eq!(own > 1e-9, exact > 1e-9, "{pose:?}: own {own}, exact {exact}");
                separated += usize::from(exact > 1e-9);
                gained += usize::from(own > 1e-9 && faces <= 0.0);
                for band in [0.1, 0.3] {
                    let banded = s.footprint_clearance_with_own_faces(pose, &RACK, band);
                    let worst = (-10..=10)
                        .map(|t| {
                            footprint_distance(&s, [pose[0], pose[1], pose[2] + band * f64::from(t) / 10.0], &RACK)
                        })
                        .fold(f64::INFINITY, f64::min);
                    assert!(banded <= worst + 1e-9, "{pose:?} band {band}: {banded} > {worst}");
                }
            }
        }
    }
    assert!(separated > 300, "{separated} separated poses");
    assert!(
        gained > 20,
        "the own faces separate {gained} poses the obstacles' faces do not"
    );
}

/// The blue chair's 0.6 m square footprint.
const SQUARE: [[f64; 2]; 4] = [[-0.3, -0.3], [0.3, -0.3], [0.3, 0.3], [-0.3, 0.3]];

/// The manipulation problem of the square held at `heading` (the heading
/// may move only as the horizon's rate lets it), keeping `margins` face by
/// face with a zero band, with or without its own faces.
fn square_problem(
    scene: &Scene,
    start: SVector<f64, 6>,
    goal: [f64; 3],
    linear: &[LinearStep<6>],
    horizon: Horizon,
    margins: &[f64],
    own_faces: bool,
) -> caster_solver::Built {
    let heading = start[2];
    opt_manipulate(&ManipulationProblem {
        force: ForceLimits {
            headings: vec![heading],
            axial: 20.0,
            lateral: 10.0,
        },
        clearance: 0.0,
        step_clearance: Some(margins),
        footprint: Some(Footprint {
            vertices: &SQUARE,
            headings: &[heading],
            band: 0.0,
            own_faces,
        }),
        ..plain(start, goal, linear, horizon, scene)
    })
    .expect("valid")
}

/// A 0.6 m square turned 0.3 rad in the 0.8 m gap between a table and the
/// wall (the blue chair in task 3's corner): by the table's faces its reach
/// of 0.375 m each way leaves no room, though its lowest corner is already
/// past the table's, so there is no plan. With its own faces the plan slides
/// it out along the wall, every step the margin clear by the exact distance.
#[test]
fn own_faces_plan_a_turned_square_out_of_a_gap_the_obstacle_faces_close() {
    let s = scene(vec![rect("table", 0.0, 0.5, 2.7, 3.2)]);
    let heading = std::f64::consts::PI + 0.3;
    let start = SVector::<f64, 6>::new(0.75, 3.59, heading, 0.0, 0.0, 0.0);
    let goal = [2.0, 3.59, heading];
    let margin = 0.03;
    let at_start = [start[0], start[1], heading];
    let (faces, own) = (
        s.footprint_clearance(at_start, &SQUARE, 0.0),
        s.footprint_clearance_with_own_faces(at_start, &SQUARE, 0.0),
    );
    assert!(faces < margin && own > margin, "{faces}, {own}");
    let horizon = Horizon {
        steps: 15,
        dt: 0.1,
        rate: [0.3, 0.3, 1e-4],
        terminal: None,
    };
    let states = vec![start; 16];
    let inputs = vec![Vec2::zeros(); horizon.steps];
    // A grasp on the line through the centre of mass (0, −0.03) along the
    // world's +x at this heading, so that a pull along the wall does not
    // turn it (the heading may move only 1e-4 rad a step).
    let along = [-(0.3f64).cos(), (0.3f64).sin()];
    let leg = Vec2::new(0.3 * along[0], -0.03 + 0.3 * along[1]);
    let linear =
        linearize::<PointMassWheel, 6, 7>(&states, &inputs, &leg, &walker(), &StepConfig::PAPER).expect("lengths");
    let margins = vec![margin; horizon.steps];
    let plan = |own_faces: bool| {
        square_problem(&s, start, goal, &linear, horizon, &margins, own_faces)
            .solve(&mut ClarabelNode::default(), &settings(), None)
            .expect("solves")
    };
    assert_eq!(plan(false).status, Status::Infeasible);
    let with = plan(true);
    assert_eq!(with.status, Status::Optimal);
    assert!(
        with.states[15][0] - start[0] > 0.04,
        "it slides out: {:?}",
        with.states[15]
    );
    // Where the table's faces alone forbid it: below its top face's row and
    // left of its right face's, 0.375 m of reach and the margin from each.
    let reach = 0.3 * (0.3f64.cos() + 0.3f64.sin());
    let forbidden = |x: &Vec<f64>| x[1] < 3.2 + reach + margin && x[0] < 0.5 + reach + margin;
    assert!(with.states[1..].iter().all(forbidden), "{:?}", with.states);
    for x in &with.states[1..] {
        let d = footprint_distance(&s, [x[0], x[1], x[2]], &SQUARE);
        // The heading moves at most 1.5e-4 rad, 0.07 mm at the vertices.
        assert!(d >= margin - 1e-4, "{x:?}: {d}");
    }
}

/// The rows a plan with own faces builds against one obstacle, presolve's
/// drops and fixes and the pruning of own faces included, against brute
/// force: at every step, a point of the step's box keeps some side's row
/// iff the footprint there, at the step's heading, keeps the margin by
/// `footprint_clearance_with_own_faces` over all of both polygons' faces
/// (no face pruned), and every such point is the margin clear by parry's
/// exact distance.
#[test]
fn own_face_rows_keep_exactly_the_positions_the_unpruned_test_keeps() {
    // Walls far off, so that only the table's rows decide.
    let s = Scene {
        walls: Bounds {
            x_lo: 0.0,
            x_hi: 10.0,
            y_lo: 0.0,
            y_hi: 10.0,
        },
        obstacles: vec![rect("table", 4.0, 4.5, 4.0, 4.5)],
    };
    let margin = 0.03;
    let (mut kept, mut refused, mut own_rows, mut fixed) = (0, 0, 0, 0);
    for (start, heading) in [
        ([4.75, 4.85], 0.3),
        ([4.9, 4.9], 0.8),
        ([3.6, 3.5], -0.5),
        ([5.2, 4.2], 0.0),
    ] {
        let x0 = SVector::<f64, 6>::new(start[0], start[1], heading, 0.0, 0.0, 0.0);
        let horizon = Horizon {
            steps: 10,
            dt: 0.1,
            rate: [0.3, 0.3, 1e-4],
            terminal: None,
        };
        let linear = linearize::<PointMassWheel, 6, 7>(
            &vec![x0; 11],
            &[Vec2::zeros(); 10],
            &Vec2::new(0.26, 0.26),
            &walker(),
            &StepConfig::PAPER,
        )
        .expect("lengths");
        let margins = vec![margin; horizon.steps];
        let built = square_problem(&s, x0, [7.0, 7.0, heading], &linear, horizon, &margins, true);
        let m = &built.miqp;
        let var = |name: &str| m.names.iter().position(|n| n == name).expect(name);
        // The table's four faces are sides 0–3, the square's own 4–7.
        own_rows += m
            .rows
            .iter()
            .filter(|r| r.name.starts_with("out_table_") && r.name.rsplit('_').next().is_some_and(|i| i >= "4"))
            .count();
        fixed += built.presolve.sides_fixed;
        for h in 1..=horizon.steps {
            let (px, py) = (var(&format!("x_x_{h}")), var(&format!("x_y_{h}")));
            let rows: Vec<_> = m
                .rows
                .iter()
                .filter(|r| r.name.starts_with(&format!("out_table_{h}_")))
                .collect();
            for i in 0..=40 {
                for j in 0..=40 {
                    let p = [
                        m.lb[px] + (m.ub[px] - m.lb[px]) * f64::from(i) / 40.0,
                        m.lb[py] + (m.ub[py] - m.lb[py]) * f64::from(j) / 40.0,
                    ];
                    // A side's row with its binary at 1 (the Big-M term
                    // then cancels its part of the right-hand side).
                    let holds = |r: &&caster_solver::Row| {
                        let lhs: f64 = r
                            .terms
                            .iter()
                            .map(|&(k, a)| {
                                if k == px {
                                    a * p[0]
                                } else if k == py {
                                    a * p[1]
                                } else {
                                    a
                                }
                            })
                            .sum();
                        lhs >= r.rhs - 1e-9
                    };
                    // No row: presolve dropped the pair, a side holds everywhere.
                    let by_rows = rows.is_empty() || rows.iter().any(holds);
                    let pose = [p[0], p[1], heading];
                    let by_test = s.footprint_clearance_with_own_faces(pose, &SQUARE, 0.0) - margin;
                    if by_test.abs() < 1e-7 {
                        continue;
                    }
                    assert_eq!(
                        by_rows,
                        by_test > 0.0,
                        "step {h} at {p:?}, heading {heading}: {by_test}"
                    );
                    if by_rows {
                        kept += 1;
                        let d = footprint_distance(&s, pose, &SQUARE);
                        assert!(d >= margin - 1e-9, "step {h} at {p:?}: {d}");
                    } else {
                        refused += 1;
                    }
                }
            }
        }
        assert!(m.infeasible.is_none(), "{start:?}: {:?}", m.infeasible);
    }
    assert!(kept > 10_000 && refused > 1000, "{kept} kept, {refused} refused");
    assert!(
        own_rows > 10 && fixed > 20,
        "{own_rows} own-face rows, {fixed} sides fixed"
    );
}

/// The 0.8 m corridor between the bed and the wall fits the rack lengthwise
/// (0.5 m wide) but not its 1.03 m circumscribed disk: with its footprint
/// the plan drives down the corridor keeping the margin at every vertex;
/// with the disk there is no plan.
#[test]
fn a_footprint_plan_keeps_every_vertex_clear_where_the_circumscribed_disk_does_not_fit() {
    let s = scene(vec![rect("bed", 1.0, 5.0, 0.8, 4.0)]);
    let start = SVector::<f64, 6>::new(1.6, 0.4, 0.0, 0.0, 0.0, 0.0);
    let goal = [4.0, 0.4, 0.0];
    let dt = 0.1;
    let horizon = Horizon {
        steps: 15,
        dt,
        rate: [0.3, 0.3, 1e-4],
        terminal: None,
    };
    let states = vec![start; 16];
    let inputs = vec![Vec2::zeros(); horizon.steps];
    let leg = Vec2::new(0.45, 0.25);
    let linear =
        linearize::<PointMassWheel, 6, 7>(&states, &inputs, &leg, &walker(), &StepConfig::PAPER).expect("lengths");
    let margin = 0.03;
    let margins = vec![margin; horizon.steps];
    let plan = |footprint: Option<Footprint>, clearance: f64| {
        opt_manipulate(&ManipulationProblem {
            start,
            goal,
            linear: &linear,
            horizon,
            weights: WEIGHTS,
            force: ForceLimits {
                headings: vec![0.0],
                axial: 20.0,
                lateral: 10.0,
            },
            scene: &s,
            clearance,
            step_clearance: footprint.is_some().then_some(margins.as_slice()),
            force_rate: 0.0,
            previous_force: None,
            soft_clearance: None,
            footprint,
        })
        .expect("valid")
        .solve(&mut ClarabelNode::default(), &settings(), None)
        .expect("solves")
    };
    let radius = 0.45f64.hypot(0.25);
    assert_eq!(plan(None, radius).status, Status::Infeasible);
    let with = plan(
        Some(Footprint {
            vertices: &RACK,
            headings: &[0.0],
            band: 0.0,
            own_faces: false,
        }),
        0.0,
    );
    assert_eq!(with.status, Status::Optimal);
    assert!(
        with.states[15][0] - start[0] > 0.03,
        "it moves down the corridor: {:?}",
        with.states[15]
    );
    for x in &with.states[1..] {
        let d = footprint_distance(&s, [x[0], x[1], x[2]], &RACK);
        // The heading moves at most 1.5e-4 rad, 0.08 mm at the vertices.
        assert!(d >= margin - 1e-4, "{x:?}: {d}");
    }
}

/// The heading band's extents are the most over the band, computed in
/// closed form: against 401 sampled headings. By the walls alone the band's
/// clearance is the least over the band; by an obstacle it may be less
/// (each face takes its own worst heading).
#[test]
fn a_heading_band_takes_the_worst_heading_in_it() {
    let walls = scene(Vec::new());
    let room = scene(vec![rect("bed", 1.0, 4.0, 0.8, 2.6)]);
    for (i, pose) in [[0.6, 0.5, 0.3], [2.5, 3.4, -2.0], [4.4, 0.55, 1.4], [2.2, 0.4, 0.05]]
        .into_iter()
        .enumerate()
    {
        for band in [0.05, 0.2, 0.8] {
            let sampled = |s: &Scene| {
                (0..=400)
                    .map(|k| {
                        let t = pose[2] - band + 2.0 * band * f64::from(k) / 400.0;
                        s.footprint_clearance([pose[0], pose[1], t], &RACK, 0.0)
                    })
                    .fold(f64::INFINITY, f64::min)
            };
            let by_walls = walls.footprint_clearance(pose, &RACK, band);
            // 401 samples over at most 1.6 rad miss a vertex's peak by
            // under 0.52 m × (0.002 rad)² / 2.
            assert!(
                (by_walls - sampled(&walls)).abs() < 1e-5,
                "{i} {band}: {by_walls} vs {}",
                sampled(&walls)
            );
            let by_room = room.footprint_clearance(pose, &RACK, band);
            assert!(by_room <= sampled(&room) + 1e-12, "{i} {band}");
            assert!(by_room <= room.footprint_clearance(pose, &RACK, 0.0));
        }
    }
}

#[test]
fn the_shortest_routes_sides_are_a_first_incumbent_and_change_no_optimum() {
    // Two boxes across the way: the path MIQP has a side to choose for
    // each, at every step. Goals clear of them, and one in a gap narrower
    // than the two margins (as a grasp pose between legs is), which the
    // route enters on its last leg: no position there is outside both.
    let across = scene(vec![rect("a", 1.4, 1.8, 0.6, 2.6), rect("b", 2.8, 3.2, 1.4, 3.6)]);
    let gap = scene(vec![rect("a", 1.4, 1.8, 0.6, 2.6), rect("c", 2.2, 2.6, 0.6, 2.6)]);
    let horizon = Horizon {
        steps: 12,
        dt: 0.4,
        rate: [0.35, 0.35, 1.5],
        terminal: None,
    };
    let clearance = 0.25;
    let exact = settings().with_gap(1e-9, 1e-12).expect("valid");
    let limited = settings().with_node_limit(300).expect("valid");
    for (s, start, goal) in [
        (&across, [0.6, 1.6, 0.0], [2.4, 1.6, 0.0]),
        (&across, [0.6, 2.0, 0.0], [4.2, 1.0, 0.0]),
        (&across, [0.6, 0.5, 0.0], [2.3, 2.2, 0.0]),
        (&gap, [1.2, 3.4, 0.0], [2.0, 2.2, 0.0]),
    ] {
        let built = nominal_traj_stepped(start, goal, &horizon, &WEIGHTS, s, &[clearance]).expect("valid");
        let route = s
            .route([start[0], start[1]], [goal[0], goal[1]], clearance)
            .expect("a route");
        let positions: Vec<[f64; 2]> = (0..=horizon.steps)
            .map(|h| along(&route, horizon.rate[0] * horizon.dt * h as f64).expect("a route has its start"))
            .collect();
        let warm = built.warm_start_along(&positions);
        // The relaxation with the route's sides fixed is integral: the
        // first incumbent. (In the gap, only because the sides are held
        // where the route enters the margins.)
        let first = built
            .solve(&mut ClarabelNode::default(), &limited, Some(&warm))
            .expect("solves");
        assert!(first.stats.warm_start_used, "{goal:?}");
        if std::ptr::eq(s, &gap) {
            // No plan reaches a goal inside both margins, and the
            // relaxations' bounds are far below the best: no proof here.
            continue;
        }
        let cold = built.solve(&mut ClarabelNode::default(), &exact, None).expect("solves");
        let hot = built
            .solve(&mut ClarabelNode::default(), &exact, Some(&warm))
            .expect("solves");
        assert_eq!(
            (cold.status, hot.status),
            (Status::Optimal, Status::Optimal),
            "{goal:?}"
        );
        // Pruning uses bounds alone, so the optimum does not move.
        assert!(
            (hot.objective - cold.objective).abs() <= 1e-6 * cold.objective.abs().max(1.0),
            "{goal:?}: {} with the route's sides, {} without",
            hot.objective,
            cold.objective
        );
        assert!(hot.stats.nodes <= cold.stats.nodes, "{goal:?}");
    }
}

#[test]
fn a_footprints_extent_is_its_reach_maximised_over_the_heading_band() {
    // Against brute force: the most over 4001 headings across the band of
    // −n·R(θ)c over the vertices c.
    let vertices = [[-0.3, -0.25], [0.35, -0.25], [0.35, 0.2], [-0.3, 0.25]];
    for (k, theta) in [0.0, 0.4, 1.9, -2.8, 3.1].into_iter().enumerate() {
        for band in [0.0, 0.1, 0.5] {
            let headings = [theta, theta + 0.3];
            let f = Footprint {
                vertices: &vertices,
                headings: &headings,
                band,
                own_faces: false,
            };
            for a in [0.0, 0.7, 1.6, 2.5, -1.2] {
                let n = [f64::cos(a + k as f64), f64::sin(a + k as f64)];
                for (h, th) in [(1, theta), (2, theta + 0.3), (5, theta + 0.3)] {
                    let brute = (0..=4000)
                        .map(|i| th - band + 2.0 * band * i as f64 / 4000.0)
                        .flat_map(|t| {
                            let (s, c) = t.sin_cos();
                            vertices
                                .iter()
                                .map(move |v| -(n[0] * (c * v[0] - s * v[1]) + n[1] * (s * v[0] + c * v[1])))
                        })
                        .fold(f64::NEG_INFINITY, f64::max);
                    let e = f.extent(h, n);
                    assert!(
                        e >= brute - 1e-12 && e <= brute + 1e-6,
                        "θ {th}, band {band}, n {n:?}: {e} against {brute}"
                    );
                }
            }
        }
    }
}
