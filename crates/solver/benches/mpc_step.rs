//! Criterion bench `mpc_step`: `opt_manipulate` at H = 15 for the walker, on states along each task's
//! closed-loop run, warm-started from the previous step's plan as in closed loop.
//!
//! Before criterion's own measurement it prints, per task and overall, the
//! median and p99 of one solve over the closed-loop steps (each problem is
//! built before the clock starts), warm and cold, with nodes per solve, and
//! the growth with H and with the number of obstacles near the object. The
//! problems keep a disk clearance, not the controller's footprint rows, and
//! are searched to `BnbSettings::new()`'s gap: the controller's own planning
//! time is measured in closed loop (`planning_ms` in reproduce's report).

#![allow(clippy::print_stdout)] // A bench reports what it measured.

use caster_model::{Dynamics, LinearStep, PointMassWheel, PointMassWheelParams, StepConfig, Vec2, linearize};
use caster_scenario::{Room, Task, parse_object, parse_room, parse_tasks};
use caster_solver::{
    ActiveSetNode, BnbSettings, Bounds, Branching, Built, ClarabelNode, ForceLimits, Horizon, ManipulationProblem,
    NodeSolver, Obstacle, Plan, Scene, WarmStart, Weights, nominal_states, nominal_traj, opt_manipulate,
};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::SVector;
use std::time::{Duration, Instant};

const WEIGHTS: Weights = Weights {
    path_position: 1.0,
    path_heading: 0.05,
    terminal_position: 10.0,
    terminal_heading: 1.0,
    effort: 1e-4,
};
const LEG: [f64; 2] = [-0.25, 0.2];

fn walker_params() -> PointMassWheelParams {
    // The walker's prior means (scenarios/objects/walker.toml).
    PointMassWheelParams {
        m: 2.5,
        inertia: 0.15,
        x_c: 0.0,
        y_c: 0.0,
        mu_x: 50.0,
        mu_y: 15.0,
        theta_mu: 0.0,
    }
}

fn scene(room: &Room) -> Scene {
    let w = room.walls;
    Scene {
        walls: Bounds {
            x_lo: w.x_min,
            x_hi: w.x_max,
            y_lo: w.y_min,
            y_hi: w.y_max,
        },
        obstacles: room
            .obstacles
            .iter()
            .map(|o| Obstacle::from_points(&o.name, &o.polygon).expect("validated room"))
            .collect(),
    }
}

/// The node solvers compared.
#[derive(Clone, Copy, Debug)]
enum Node {
    ActiveSet,
    Clarabel,
}

impl Node {
    fn solver(self) -> Box<dyn NodeSolver> {
        match self {
            Node::ActiveSet => Box::new(ActiveSetNode::default()),
            Node::Clarabel => Box::new(ClarabelNode::default()),
        }
    }
}

/// One MPC step's problem, with the previous plan's warm start.
struct Step {
    built: Built,
    warm: Option<WarmStart>,
}

fn build(
    start: SVector<f64, 6>,
    goal: [f64; 3],
    linear: &[LinearStep<6>],
    horizon: Horizon,
    scene: &Scene,
    clearance: f64,
) -> Built {
    let force = ForceLimits {
        headings: vec![start[2] + std::f64::consts::FRAC_PI_2],
        axial: 20.0,
        lateral: 10.0,
    };
    opt_manipulate(&ManipulationProblem {
        footprint: None,
        start,
        goal,
        linear,
        horizon,
        weights: WEIGHTS,
        force,
        scene,
        clearance,
        step_clearance: None,
        force_rate: 0.0,
        previous_force: None,
        soft_clearance: None,
    })
    .expect("valid problem")
}

/// Runs `steps` closed-loop MPC steps from the task's start on the model
/// itself, linearizing along the previous plan shifted by one step.
fn closed_loop(task: &Task, scene: &Scene, horizon: Horizon, steps: usize, clearance: f64) -> Vec<Step> {
    let poses = task.poses_for("walker");
    let goal = poses.object_goal;
    let p = walker_params();
    let leg = Vec2::new(LEG[0], LEG[1]);
    let mut x = SVector::<f64, 6>::new(
        poses.object_start[0],
        poses.object_start[1],
        poses.object_start[2],
        0.0,
        0.0,
        0.0,
    );
    let nominal = nominal_traj(poses.object_start, goal, &horizon, &WEIGHTS, scene, clearance)
        .expect("valid")
        .solve(&mut ClarabelNode::default(), &BnbSettings::new(), None)
        .expect("solves");
    if nominal.states.is_empty() {
        println!(
            "  task {}: no nominal path ({:?}) at clearance {clearance} m",
            task.id, nominal.status
        );
        return Vec::new();
    }
    let mut states = nominal_states::<6>(&nominal.poses(), horizon.dt);
    let mut inputs = vec![Vec2::zeros(); horizon.steps];
    let mut prev: Option<Plan> = None;
    let mut out = Vec::new();
    for _ in 0..steps {
        states[0] = x;
        let linear =
            linearize::<PointMassWheel, 6, 7>(&states, &inputs, &leg, &p, &StepConfig::PAPER).expect("lengths");
        let built = build(x, goal, &linear, horizon, scene, clearance);
        let warm = prev.as_ref().map(Plan::shifted);
        let plan = built
            .solve(&mut ClarabelNode::default(), &BnbSettings::new(), warm.as_ref())
            .expect("solves");
        out.push(Step { built, warm });
        if plan.inputs.is_empty() {
            break;
        }
        let u = Vec2::new(plan.inputs[0][0], plan.inputs[0][1]);
        x = PointMassWheel::step(&x, &u, &leg, &p, &StepConfig::PAPER);
        // Shift the plan by one step to linearize the next one along.
        states = plan
            .states
            .iter()
            .skip(1)
            .map(|s| SVector::from_column_slice(s))
            .collect();
        states.push(*states.last().expect("nonempty"));
        inputs = plan.inputs.iter().skip(1).map(|u| Vec2::new(u[0], u[1])).collect();
        inputs.push(*inputs.last().unwrap_or(&Vec2::zeros()));
        prev = Some(plan);
    }
    out
}

fn percentile(sorted: &[Duration], q: f64) -> Duration {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// Times one solve of every (already built) step, warm and cold.
fn time_steps(steps: &[Step], settings: &BnbSettings, node: Node) -> (Vec<Duration>, Vec<Duration>, f64, f64) {
    let (mut warm, mut cold) = (Vec::new(), Vec::new());
    let (mut nodes_warm, mut nodes_cold) = (0usize, 0usize);
    let (mut qp, mut qp_time, mut iters) = (0usize, Duration::ZERO, 0u64);
    for s in steps {
        let t = Instant::now();
        let plan = s
            .built
            .solve(node.solver().as_mut(), settings, s.warm.as_ref())
            .expect("solves");
        warm.push(t.elapsed());
        nodes_warm += plan.stats.nodes;
        qp += plan.stats.qp_solves;
        qp_time += plan.stats.qp_time;
        iters += plan.stats.iterations;
        let t = Instant::now();
        let plan = s.built.solve(node.solver().as_mut(), settings, None).expect("solves");
        cold.push(t.elapsed());
        nodes_cold += plan.stats.nodes;
    }
    warm.sort();
    cold.sort();
    if qp > 0 {
        println!(
            "    {node:?}: {qp} QPs, {:?} and {:.1} iterations each",
            qp_time / qp as u32,
            iters as f64 / qp as f64
        );
    }
    let n = steps.len().max(1) as f64;
    (warm, cold, nodes_warm as f64 / n, nodes_cold as f64 / n)
}

fn benches(c: &mut Criterion) {
    let room = parse_room(include_str!("../../../scenarios/room.toml"), "room.toml").expect("shipped");
    let tasks = parse_tasks(include_str!("../../../scenarios/tasks.toml"), "tasks.toml").expect("shipped");
    let walker = parse_object(include_str!("../../../scenarios/objects/walker.toml"), "walker.toml").expect("shipped");
    // Half the walker's width: its circumradius (0.355 m) puts task 2's start
    // inside the inflated armchair.
    let clearance = 0.275;
    let _ = &walker;
    let scene = scene(&room);
    let horizon = Horizon {
        steps: 15,
        dt: 0.1,
        rate: [0.4, 0.4, 0.6],
        terminal: None,
    };
    // CASTER_BRANCHING=most measures the most-fractional rule instead of the default.
    let settings = match std::env::var("CASTER_BRANCHING").as_deref() {
        Ok("most") => BnbSettings::new().with_branching(Branching::MostFractional),
        _ => BnbSettings::new(),
    };
    let labels = ["open space", "near the bed", "in the corner", "against the wall"];
    let mut all_warm = Vec::new();
    let mut all_cold = Vec::new();
    let mut per_task = Vec::new();
    println!(
        "mpc_step: opt_manipulate, walker, H = 15, 40 closed-loop steps per task (the solve; each problem built beforehand)"
    );
    for (task, label) in tasks.iter().zip(labels) {
        let steps = closed_loop(task, &scene, horizon, 40, clearance);
        if steps.is_empty() {
            continue;
        }
        let bins: f64 = steps.iter().map(|s| s.built.miqp.binaries.len() as f64).sum::<f64>() / steps.len() as f64;
        for node in [Node::Clarabel, Node::ActiveSet] {
            let (warm, cold, nw, nc) = time_steps(&steps, &settings, node);
            println!(
                "  task {} ({label}), {node:?}: warm median {:?} p99 {:?} | cold median {:?} p99 {:?} | nodes warm {nw:.1} cold {nc:.1} | binaries {bins:.1}",
                task.id,
                percentile(&warm, 0.5),
                percentile(&warm, 0.99),
                percentile(&cold, 0.5),
                percentile(&cold, 0.99)
            );
            if matches!(node, Node::ActiveSet) {
                all_warm.extend(warm);
                all_cold.extend(cold);
            }
        }
        per_task.push((task.id, steps));
    }
    all_warm.sort();
    all_cold.sort();
    println!(
        "  all tasks, ActiveSet: warm median {:?} p99 {:?} | cold median {:?} p99 {:?}",
        percentile(&all_warm, 0.5),
        percentile(&all_warm, 0.99),
        percentile(&all_cold, 0.5),
        percentile(&all_cold, 0.99)
    );
    for h in [10, 15, 20] {
        let hz = Horizon { steps: h, ..horizon };
        let steps = closed_loop(&tasks[0], &scene, hz, 20, clearance);
        let (warm, _, nw, _) = time_steps(&steps, &settings, Node::ActiveSet);
        println!(
            "  H = {h}: task 1 warm median {:?} p99 {:?}, nodes {nw:.1}",
            percentile(&warm, 0.5),
            percentile(&warm, 0.99)
        );
    }
    for k in [0, 1, 2, 4] {
        let sub = Scene {
            walls: scene.walls,
            obstacles: scene.obstacles.iter().take(k).cloned().collect(),
        };
        let steps = closed_loop(&tasks[1], &sub, horizon, 20, clearance);
        let (warm, _, nw, _) = time_steps(&steps, &settings, Node::ActiveSet);
        println!(
            "  {k} obstacles: task 2 warm median {:?} p99 {:?}, nodes {nw:.1}",
            percentile(&warm, 0.5),
            percentile(&warm, 0.99)
        );
    }

    let mut group = c.benchmark_group("mpc_step");
    for (id, steps) in &per_task {
        for node in [Node::ActiveSet, Node::Clarabel] {
            let mut k = 0;
            group.bench_function(format!("task{id}_warm/{node:?}"), |b| {
                b.iter(|| {
                    let s = &steps[k % steps.len()];
                    k += 1;
                    s.built
                        .solve(node.solver().as_mut(), &BnbSettings::new(), s.warm.as_ref())
                        .expect("solves")
                })
            });
        }
    }
    // What solve's well-formedness and convexity checks (Miqp::check) add to a step.
    for (id, steps) in &per_task {
        group.bench_function(format!("task{id}_check"), |b| {
            b.iter(|| steps[0].built.miqp.check().expect("valid"))
        });
    }
    group.finish();
    let _ = PointMassWheel::KIND;
}

criterion_group!(mpc_step, benches);
criterion_main!(mpc_step);
