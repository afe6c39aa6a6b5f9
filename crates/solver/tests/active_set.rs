//! The active-set node solver against Clarabel, relaxation by relaxation: on random QPs whose
//! equality rows chain like dynamics, and on every node of the MPC problems' branch and bound.

use caster_model::{Create2, PointMassWheel, PointMassWheelParams, StepConfig, Vec2, linearize};
use caster_solver::{
    ActiveSetCounts, ActiveSetNode, BnbSettings, Bounds, ClarabelNode, Footprint, ForceLimits, Horizon,
    ManipulationProblem, Miqp, MotionProblem, NodeSolution, NodeSolver, NodeStatus, Obstacle, Scene, SoftClearance,
    Status, Weights, mps, nominal_states, nominal_traj, opt_manipulate, opt_motion,
};
use nalgebra::SVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Solves every relaxation with both solvers, checks they agree, and returns Clarabel's.
#[derive(Default)]
struct Compare {
    ours: ActiveSetNode,
    clarabel: ClarabelNode,
    compared: usize,
    infeasible: usize,
}

impl NodeSolver for Compare {
    fn solve(&mut self, problem: &Miqp, lb: &[f64], ub: &[f64]) -> NodeSolution {
        let theirs = self.clarabel.solve(problem, lb, ub);
        let ours = self.ours.solve(problem, lb, ub);
        match (&theirs.status, &ours.status) {
            (NodeStatus::Solved, NodeStatus::Solved) => {
                let scale = theirs.objective.abs().max(1.0);
                assert!(
                    (ours.objective - theirs.objective).abs() <= 1e-5 * scale,
                    "objective {} against Clarabel's {}",
                    ours.objective,
                    theirs.objective
                );
                assert!(ours.bound <= ours.objective + 1e-12 * scale);
                let mut node = problem.clone();
                node.lb = lb.to_vec();
                node.ub = ub.to_vec();
                let v = node.max_violation(&ours.x);
                assert!(v <= 1e-7, "violation {v}");
                self.compared += 1;
            }
            (NodeStatus::Infeasible, NodeStatus::Infeasible) => self.infeasible += 1,
            // Clarabel unsure: nothing to compare with.
            (NodeStatus::Inaccurate | NodeStatus::Failed(_), _) => {}
            (a, b) => panic!("Clarabel {a:?}, active set {b:?}"),
        }
        theirs
    }
}

/// A random QP like an MPC: states chained by random linear dynamics from a fixed start,
/// inputs in a box, binaries switching Big-M rows on the states, convex costs on the
/// states and inputs only (so the binaries need the regularisation).
fn chained(r: &mut ChaCha8Rng) -> Miqp {
    let nx = r.random_range(1..4);
    let steps = r.random_range(2..7);
    let mut m = Miqp::default();
    let mut x: Vec<usize> = (0..nx)
        .map(|i| {
            let v = r.random_range(-1.0..1.0);
            m.add_var(format!("x{i}_0"), v, v, false)
        })
        .collect();
    for h in 0..steps {
        let u = m.add_var(format!("u_{h}"), -2.0, 2.0, false);
        m.add_p(u, u, r.random_range(0.01..1.0));
        let next: Vec<usize> = (0..nx)
            .map(|i| m.add_var(format!("x{i}_{}", h + 1), -4.0, 4.0, false))
            .collect();
        for i in 0..nx {
            let mut terms = vec![(next[i], 1.0)];
            for k in 0..nx {
                terms.push((x[k], -r.random_range(-0.9..0.9)));
            }
            terms.push((u, -r.random_range(-1.0..1.0)));
            m.add_row(
                format!("dyn_{i}_{h}"),
                &terms,
                caster_solver::Sense::Eq,
                r.random_range(-0.2..0.2),
            );
            m.add_square(r.random_range(0.1..2.0), next[i], None, r.random_range(-2.0..2.0));
        }
        if r.random_bool(0.6) {
            // x_0 ≥ a − M z and x_0 ≤ b + M (1 − z): one side or the other.
            let z = m.add_var(format!("z_{h}"), 0.0, 1.0, true);
            let (a, b) = (r.random_range(-1.0..1.0), r.random_range(-1.0..1.0));
            m.add_row(
                format!("lo_{h}"),
                &[(next[0], 1.0), (z, 10.0)],
                caster_solver::Sense::Ge,
                a,
            );
            m.add_row(
                format!("hi_{h}"),
                &[(next[0], 1.0), (z, 10.0)],
                caster_solver::Sense::Le,
                b + 10.0,
            );
        }
        x = next;
    }
    m
}

#[test]
fn random_chained_relaxations_match_clarabel() {
    let mut r = ChaCha8Rng::seed_from_u64(11);
    let mut cmp = Compare::default();
    for _ in 0..300 {
        let m = chained(&mut r);
        let (mut lb, mut ub) = (m.lb.clone(), m.ub.clone());
        for &b in &m.binaries {
            match r.random_range(0..3) {
                0 => ub[b] = 0.0,
                1 => lb[b] = 1.0,
                _ => {}
            }
        }
        cmp.solve(&m, &lb, &ub);
    }
    assert!(
        cmp.compared >= 150 && cmp.infeasible >= 5,
        "{} / {}",
        cmp.compared,
        cmp.infeasible
    );
    assert_eq!(cmp.ours.counts.fallback, 0, "{:?}", cmp.ours.counts);
}

#[test]
fn an_equality_row_with_no_new_variable_goes_to_clarabel() {
    let mut m = Miqp::default();
    let a = m.add_var("a", -1.0, 1.0, false);
    let b = m.add_var("b", -1.0, 1.0, false);
    let c = m.add_var("c", -1.0, 1.0, false);
    m.add_square(1.0, a, None, 0.7);
    m.add_square(1.0, c, None, -0.3);
    m.add_row("c_def", &[(c, 1.0), (a, -0.5), (b, 0.2)], caster_solver::Sense::Eq, 0.1);
    // Every variable of this row is in the row above: it defines none of its own.
    m.add_row("again", &[(a, 1.0), (c, -1.0)], caster_solver::Sense::Eq, 0.0);
    let mut cmp = Compare::default();
    cmp.solve(&m, &m.lb, &m.ub);
    assert_eq!(cmp.compared, 1);
    assert_eq!(
        cmp.ours.counts,
        ActiveSetCounts {
            active_set: 0,
            fallback: 1,
            warm: 0
        }
    );
}

const WEIGHTS: Weights = Weights {
    path_position: 1.0,
    path_heading: 0.1,
    terminal_position: 10.0,
    terminal_heading: 1.0,
    effort: 1e-4,
};

fn rect(name: &str, x0: f64, x1: f64, y0: f64, y1: f64) -> Obstacle {
    Obstacle::from_points(name, &[[x0, y0], [x1, y0], [x1, y1], [x0, y1]]).expect("convex")
}

fn room() -> Scene {
    Scene {
        walls: Bounds {
            x_lo: 0.0,
            x_hi: 5.0,
            y_lo: 0.0,
            y_hi: 4.0,
        },
        obstacles: vec![rect("bed", 0.0, 2.1, 1.6, 2.6), rect("table", 3.0, 3.6, 2.6, 3.2)],
    }
}

fn settings() -> BnbSettings {
    BnbSettings::new()
        .with_time_limit(std::time::Duration::from_secs(3600))
        .expect("positive")
}

fn horizon() -> Horizon {
    Horizon {
        steps: 15,
        dt: 0.1,
        rate: [0.4, 0.4, 0.6],
        terminal: None,
    }
}

/// The walker pulled from `start` towards `goal` past the bed and the table, with the
/// footprint or about its origin, hard or soft.
fn manipulation(start: [f64; 3], goal: [f64; 3], footprint: bool, soft: bool) -> caster_solver::Built {
    let s = room();
    let params = PointMassWheelParams {
        m: 2.5,
        inertia: 0.15,
        x_c: 0.0,
        y_c: -0.03,
        mu_x: 50.0,
        mu_y: 15.0,
        theta_mu: 0.0,
    };
    let nominal = nominal_traj(start, goal, &horizon(), &WEIGHTS, &s, 0.36)
        .expect("valid")
        .solve(&mut ClarabelNode::default(), &settings(), None)
        .expect("solves");
    let mut states = nominal_states::<6>(&nominal.poses(), 0.1);
    if states.is_empty() {
        states = vec![SVector::<f64, 6>::new(start[0], start[1], start[2], 0.0, 0.0, 0.0); 16];
    }
    states[0] = SVector::<f64, 6>::new(start[0], start[1], start[2], 0.05, -0.02, 0.01);
    let inputs = vec![Vec2::new(1.0, -0.5); 15];
    let leg = Vec2::new(-0.25, 0.2);
    let linear =
        linearize::<PointMassWheel, 6, 7>(&states, &inputs, &leg, &params, &StepConfig::PAPER).expect("lengths");
    let vertices = [[-0.3, -0.25], [0.3, -0.25], [0.3, 0.25], [-0.3, 0.25]];
    let headings: Vec<f64> = (0..15).map(|h| start[2] + 0.01 * h as f64).collect();
    let margins = vec![0.03; 15];
    let p = ManipulationProblem {
        start: states[0],
        goal,
        linear: &linear,
        horizon: horizon(),
        weights: WEIGHTS,
        force: ForceLimits {
            headings: vec![start[2] + std::f64::consts::FRAC_PI_2],
            axial: 20.0,
            lateral: 10.0,
        },
        scene: &s,
        clearance: if footprint { 0.03 } else { 0.36 },
        step_clearance: footprint.then_some(margins.as_slice()),
        force_rate: 0.01,
        previous_force: Some([2.0, 1.0]),
        soft_clearance: soft.then_some(SoftClearance {
            penalty: 1000.0,
            max_slack: 0.05,
        }),
        footprint: footprint.then(|| Footprint {
            vertices: &vertices,
            headings: &headings,
            band: 0.1,
            own_faces: false,
        }),
    };
    opt_manipulate(&p).expect("valid")
}

#[test]
fn every_node_of_the_mpc_searches_matches_clarabel_and_so_does_the_plan() {
    let mut cmp = Compare::default();
    let cases = [
        ([3.0, 1.0, 0.0], [1.2, 1.1, 1.2]),
        ([4.2, 2.2, 1.5], [2.6, 3.4, 0.0]),
        ([2.6, 3.5, 3.1], [0.8, 3.3, 3.1]),
        ([1.0, 0.8, 0.3], [4.0, 1.0, 0.0]),
    ];
    let mut plans = 0;
    for (start, goal) in cases {
        for (footprint, soft) in [(false, false), (true, false), (true, true)] {
            let built = manipulation(start, goal, footprint, soft);
            // The condensing does not depend on the order of a row's terms, which MPS
            // does not keep.
            let read = mps::read(&mps::write(&built.miqp, "m")).expect("round trip");
            let mut node = ActiveSetNode::default();
            node.solve(&read, &read.lb, &read.ub);
            assert_eq!(
                node.counts,
                ActiveSetCounts {
                    active_set: 1,
                    fallback: 0,
                    warm: 0
                }
            );
            let reference = built
                .solve(&mut ClarabelNode::default(), &settings(), None)
                .expect("solves");
            let checked = built.solve(&mut cmp, &settings(), None).expect("solves");
            let ours = built
                .solve(&mut ActiveSetNode::default(), &settings(), None)
                .expect("solves");
            assert_eq!(checked.status, reference.status);
            if reference.status == Status::Optimal {
                plans += 1;
                assert_eq!(ours.status, Status::Optimal, "{start:?} → {goal:?}");
                let gap = settings().gap_rel() * reference.objective.abs().max(1.0);
                assert!(
                    (ours.objective - reference.objective).abs() <= 2.0 * gap + 1e-6,
                    "{start:?} → {goal:?} ({footprint}, {soft}): {} against {}",
                    ours.objective,
                    reference.objective
                );
            } else {
                assert_eq!(ours.status, reference.status);
            }
        }
    }
    // The robot's path problem and the nominal trajectory.
    let robot = Create2 {
        max_speed: 0.5,
        max_radius: 2.0,
        wheel_base: 0.235,
        body_radius: 0.17,
        gripper_offset: 0.25,
        axial_force_max: 20.0,
        lateral_force_max: 3.0,
    };
    let s = room();
    let motion = MotionProblem {
        robot: &robot,
        start: [4.5, 2.0, std::f64::consts::PI],
        goal: [3.6, 0.8, -1.2],
        nominal: &[],
        horizon: Horizon {
            steps: 12,
            dt: 0.2,
            rate: [0.5, 0.5, robot.max_omega()],
            terminal: None,
        },
        weights: WEIGHTS,
        scene: &s,
    };
    opt_motion(&motion)
        .expect("valid")
        .solve(&mut cmp, &settings(), None)
        .expect("solves");
    nominal_traj([4.2, 2.2, 1.5], [0.6, 3.4, 0.0], &horizon(), &WEIGHTS, &s, 0.36)
        .expect("valid")
        .solve(&mut cmp, &settings(), None)
        .expect("solves");
    assert!(plans >= 8, "{plans} optimal plans");
    assert!(cmp.compared >= 40, "{} relaxations compared", cmp.compared);
    assert_eq!(cmp.ours.counts.fallback, 0, "{:?}", cmp.ours.counts);
}
