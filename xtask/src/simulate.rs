//! `cargo xtask simulate`: closed-loop trials of the controller in the simulator, with per-trial lines
//! and one JSON summary line.

use crate::scenarios;
use anyhow::{Context, Result, anyhow, bail};
use caster_controller::{
    ControlInput, Controller, ControllerConfig, GripperCommand, LqrControl, Mode, MpcControl, MpcPlanner,
    ObjectGeometry, Planner,
};
use caster_model::{ParamSet, PointMassWheel, PointMassWheelParams, wrap_angle};
use caster_sim::{Body, EventKind, Gripper, LearnedParams, Plant, ProcessNoise, Sim, SimConfig};
use caster_solver::BnbSettings;
use std::path::Path;
use std::time::Instant;

/// Options of one `simulate` run.
pub struct Options {
    /// Object name.
    pub object: String,
    /// Task id.
    pub task: u32,
    /// Number of trials.
    pub trials: usize,
    /// `model` or `hifi`.
    pub plant: String,
    /// Base seed; trial k uses seed + k.
    pub seed: u64,
    /// Simulated time limit per trial [s] (the paper: 180).
    pub time_limit: f64,
    /// Print every step's mode and planning time.
    pub verbose: bool,
    /// `mpc` (the paper's method) or `lqr` (its baseline).
    pub method: String,
    /// Draw each trial to this SVG (`FILE.k.svg` for trial k when several).
    pub svg: Option<std::path::PathBuf>,
    /// A `cargo xtask learn` output folder (with draws.csv) for the point-mass
    /// model: the planner uses the posterior mean and each `model`-plant
    /// trial a posterior draw. Without it both use the prior means.
    pub posterior: Option<std::path::PathBuf>,
}

/// Posterior draws of Φ1 from a `draws.csv` written by `cargo xtask learn`.
fn read_draws(dir: &Path) -> Result<Vec<PointMassWheelParams>> {
    let path = dir.join("draws.csv");
    let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| anyhow!("{}: empty", path.display()))?
        .split(',')
        .collect();
    let names = <PointMassWheelParams as ParamSet<f64, 7>>::NAMES;
    let cols: Vec<usize> = names
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == n)
                .ok_or_else(|| anyhow!("{}: no column `{n}`", path.display()))
        })
        .collect::<Result<_>>()?;
    let mut draws = Vec::new();
    for (k, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        let value = |c: usize| -> Result<f64> {
            let f = fields
                .get(c)
                .ok_or_else(|| anyhow!("{}:{}: too few fields", path.display(), k + 2))?;
            f.parse::<f64>()
                .with_context(|| format!("{}:{}: `{f}` is not a number", path.display(), k + 2))
        };
        let a: [f64; 7] = [
            value(cols[0])?,
            value(cols[1])?,
            value(cols[2])?,
            value(cols[3])?,
            value(cols[4])?,
            value(cols[5])?,
            value(cols[6])?,
        ];
        let p = PointMassWheelParams::from_array(a);
        p.validate().with_context(|| format!("{}:{}", path.display(), k + 2))?;
        draws.push(p);
    }
    if draws.is_empty() {
        bail!("{}: no draws", path.display());
    }
    Ok(draws)
}

struct Outcome {
    success: bool,
    collision: Option<String>,
    pos_err: f64,
    ori_err: f64,
    time_s: f64,
    regrasps: usize,
    repositions: usize,
    plan_ms: Vec<f64>,
}

/// Runs the trials and prints the results.
pub fn run(scenario_dir: &Path, o: &Options) -> Result<()> {
    let loaded = scenarios::load(scenario_dir)?;
    let spec = loaded
        .objects
        .iter()
        .find(|s| s.name == o.object)
        .ok_or_else(|| anyhow!("no object `{}` in {}", o.object, scenario_dir.join("objects").display()))?;
    let task = loaded
        .tasks
        .iter()
        .find(|t| t.id == o.task)
        .ok_or_else(|| anyhow!("no task {} in {}", o.task, scenario_dir.join("tasks.toml").display()))?;
    // The planning model: Φ1 at the posterior mean (or the prior means
    // without --posterior).
    let priors = spec
        .priors
        .point_mass_wheel()
        .with_context(|| format!("priors of `{}`", spec.name))?;
    let draws = match &o.posterior {
        Some(dir) => read_draws(dir)?,
        None => vec![PointMassWheelParams::from_array(priors.map(|p| p.mean))],
    };
    let mean: [f64; 7] =
        std::array::from_fn(|i| draws.iter().map(|d| d.to_array()[i]).sum::<f64>() / draws.len() as f64);
    let params = PointMassWheelParams::from_array(mean);
    // A trial's true parameters: a posterior draw picked by a multiplicative
    // hash of its seed (the prior means without a posterior).
    let truth = |seed: u64| draws[(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 33) as usize % draws.len()];
    let plant_for = |seed: u64| -> Result<Plant> {
        Ok(match o.plant.as_str() {
            "model" => Plant::Model {
                params: LearnedParams::PointMassWheel(truth(seed)),
                noise: ProcessNoise {
                    position_sd: 0.001,
                    angle_sd: 0.002,
                    velocity_sd: 0.005,
                    angular_velocity_sd: 0.01,
                },
            },
            "hifi" => Plant::Hifi,
            other => bail!("--plant {other}: expected `model` or `hifi`"),
        })
    };
    let scene = scenarios::scene(&loaded.room)?;
    let geometry = geometry(spec, &loaded.robot);
    let config = loaded.controller.for_object(&spec.name)?;
    let poses = task.poses_for(&spec.name);
    let mut outcomes = Vec::new();
    for k in 0..o.trials {
        let seed = o.seed.wrapping_add(k as u64);
        let mut sim = Sim::new(
            spec,
            &loaded.robot,
            &loaded.room,
            plant_for(seed)?,
            SimConfig::default(),
            poses.object_start,
            poses.robot_start,
            seed,
        )?;
        let mut controller = mpc_controller(
            &loaded.robot,
            spec,
            &geometry,
            params,
            &config,
            &scene,
            poses.object_goal,
        )?;
        let run = match o.method.as_str() {
            "mpc" => run_loop(&mut controller, &mut sim, o, &config)?,
            "lqr" => {
                let lqr_config = ControllerConfig {
                    reposition: false,
                    replan_every: usize::MAX / 2,
                    replan_tube: 1e9,
                    ..config.clone()
                };
                let mut c = Controller::new(
                    LqrControl::new(controller.planner),
                    lqr_config.clone(),
                    loaded.robot.clone(),
                    geometry.clone(),
                    poses.object_goal,
                );
                run_loop(&mut c, &mut sim, o, &lqr_config)?
            }
            other => bail!("--method {other}: expected `mpc` or `lqr`"),
        };
        let Run {
            history,
            plan_ms,
            regrasps,
            repositions,
            last_mode,
            collision,
        } = run;
        if let Some(base) = &o.svg {
            let path = if o.trials == 1 {
                base.clone()
            } else {
                base.with_extension(format!("{k}.svg"))
            };
            crate::plot::trial(&path, &loaded.room, spec, poses.object_goal, &history)
                .map_err(|e| anyhow!("drawing {}: {e}", path.display()))?;
        }
        let truth = sim.truth().object_pose;
        let g = poses.object_goal;
        let pos_err = (truth[0] - g[0]).hypot(truth[1] - g[1]);
        let ori_err = wrap_angle(truth[2] - g[2]).abs();
        let success = collision.is_none() && pos_err < 0.1 && ori_err < 0.2 && sim.time() <= o.time_limit;
        report(&format!(
            "trial {k} seed {seed}: {} in {:.1} s, error {:.3} m / {:.3} rad, mode {:?}, repositions {repositions}, regrasps {regrasps}{}",
            if success { "success" } else { "failure" },
            sim.time(),
            pos_err,
            ori_err,
            last_mode,
            collision.as_ref().map_or(String::new(), |c| format!(", collision {c}"))
        ));
        outcomes.push(Outcome {
            success,
            collision,
            pos_err,
            ori_err,
            time_s: sim.time(),
            regrasps,
            repositions,
            plan_ms,
        });
    }
    let n = outcomes.len().max(1) as f64;
    let mean = |f: &dyn Fn(&Outcome) -> f64| outcomes.iter().map(f).sum::<f64>() / n;
    let mut all_ms: Vec<f64> = outcomes.iter().flat_map(|x| x.plan_ms.iter().copied()).collect();
    all_ms.sort_by(f64::total_cmp);
    let pct = |q: f64| {
        all_ms
            .get(((all_ms.len().max(1) - 1) as f64 * q).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    let successes = outcomes.iter().filter(|x| x.success).count();
    let json = serde_json::json!({
        "object": o.object, "task": o.task, "method": o.method, "plant": o.plant, "trials": outcomes.len(),
        "successes": successes, "success_rate": successes as f64 / n,
        "collisions": outcomes.iter().filter(|x| x.collision.is_some()).count(),
        "pos_err_mean": mean(&|x| x.pos_err), "ori_err_mean": mean(&|x| x.ori_err), "time_s_mean": mean(&|x| x.time_s),
        "regrasps_mean": mean(&|x| x.regrasps as f64), "repositions_mean": mean(&|x| x.repositions as f64),
        "plan_ms_median": pct(0.5), "plan_ms_p99": pct(0.99),
    });
    report(&json.to_string());
    Ok(())
}

#[allow(clippy::print_stdout)]
fn report(line: &str) {
    println!("{line}");
}

/// The object as the controller sees it.
pub(crate) fn geometry(spec: &caster_model::ObjectSpec, robot: &caster_model::Create2) -> ObjectGeometry {
    ObjectGeometry {
        legs: spec
            .legs
            .iter()
            .map(|l| caster_model::Vec2::new(l.position[0], l.position[1]))
            .collect(),
        graspable: spec.legs.iter().map(|l| l.graspable).collect(),
        com: caster_model::Vec2::new(spec.com[0], spec.com[1]),
        size: scenarios::footprint_size(spec),
        radius: spec.footprint.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max),
        lateral_force_max: spec.lateral_force_max.unwrap_or(robot.lateral_force_max),
    }
}

/// The MPC controller for one trial.
pub(crate) fn mpc_controller(
    robot: &caster_model::Create2,
    spec: &caster_model::ObjectSpec,
    geometry: &ObjectGeometry,
    params: PointMassWheelParams,
    config: &ControllerConfig,
    scene: &caster_solver::Scene,
    goal: [f64; 3],
) -> Result<Controller<MpcControl<PointMassWheel, 7>>> {
    let planner = MpcPlanner::<PointMassWheel, 7> {
        config: config.clone(),
        robot: robot.clone(),
        object: geometry.clone(),
        params,
        scene: scene.clone(),
        // A node limit, not a time limit, so the same seed gives the same run on any machine load.
        settings: BnbSettings::new().with_node_limit(300)?,
        log: caster_controller::SolveLog::default(),
        last_built: None,
    };
    let mpc = MpcControl::new(planner, spec.footprint.clone());
    Ok(Controller::new(
        mpc,
        config.clone(),
        robot.clone(),
        geometry.clone(),
        goal,
    ))
}

/// The controller's input from a measurement and the previous measured
/// object pose: velocities by a backward difference over one period.
pub(crate) fn control_input(obs: &caster_sim::Observation, prev: [f64; 3], dt: f64) -> ControlInput {
    let v = [
        (obs.object_pose[0] - prev[0]) / dt,
        (obs.object_pose[1] - prev[1]) / dt,
        wrap_angle(obs.object_pose[2] - prev[2]) / dt,
    ];
    ControlInput {
        object_pose: obs.object_pose,
        object_velocity: v,
        robot_pose: obs.robot_pose,
        grasped: obs.grasped,
    }
}

/// What one trial's loop returns.
struct Run {
    /// Per control step: time, true object pose, true robot pose, mode, held leg.
    history: Vec<crate::plot::Sample>,
    plan_ms: Vec<f64>,
    regrasps: usize,
    repositions: usize,
    last_mode: Mode,
    collision: Option<String>,
}

/// Closes the loop between a controller and the simulator until Done, a
/// collision or the time limit.
fn run_loop<P: Planner>(
    controller: &mut Controller<P>,
    sim: &mut Sim,
    o: &Options,
    config: &ControllerConfig,
) -> Result<Run> {
    let mut obs = sim.observe();
    let mut prev_pose = obs.object_pose;
    let mut plan_ms = Vec::new();
    let (mut regrasps, mut repositions) = (0, 0);
    let mut last_mode = Mode::RobotMotion;
    let mut last_leg = None;
    let mut collision = None;
    let mut history = Vec::new();
    while sim.time() < o.time_limit {
        let input = control_input(&obs, prev_pose, config.dt);
        let t = Instant::now();
        let d = controller.step(&input);
        plan_ms.push(t.elapsed().as_secs_f64() * 1e3);
        if o.verbose {
            report(&format!(
                "  t {:.1} mode {:?} leg {:?} grasped {:?} plan {:.1} ms cmd ({:.2}, {:.2}) object ({:.2}, {:.2}, {:.2})",
                sim.time(),
                d.mode,
                d.leg,
                obs.grasped,
                plan_ms.last().copied().unwrap_or(0.0),
                d.twist.v,
                d.twist.omega,
                obs.object_pose[0],
                obs.object_pose[1],
                obs.object_pose[2]
            ));
        }
        if d.mode == Mode::Repositioning && last_mode != Mode::Repositioning {
            repositions += 1;
        }
        // A re-grasp is holding a leg other than the one held before.
        if obs.grasped.is_some() && last_leg.is_some() && obs.grasped != last_leg {
            regrasps += 1;
        }
        last_mode = d.mode;
        last_leg = obs.grasped.or(last_leg);
        let truth = sim.truth();
        history.push((sim.time(), truth.object_pose, truth.robot_pose, d.mode, obs.grasped));
        if d.mode == Mode::Done {
            break;
        }
        let gripper = match d.gripper {
            GripperCommand::Open => Gripper::Open,
            GripperCommand::Close => Gripper::Close,
        };
        prev_pose = obs.object_pose;
        obs = sim.step(d.twist, gripper)?;
        if let Some(e) = sim.events().iter().find(|e| {
            matches!(
                &e.kind,
                EventKind::Contact {
                    a: Body::Object | Body::Robot,
                    b: Body::Obstacle(_) | Body::Wall
                }
            )
        }) {
            collision = Some(format!("{:?} at {:.1} s", e.kind, e.t));
            break;
        }
    }
    Ok(Run {
        history,
        plan_ms,
        regrasps,
        repositions,
        last_mode,
        collision,
    })
}
