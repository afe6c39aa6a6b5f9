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

/// One posterior draw: Φ1 and, when the likelihood learned them, the
/// one-step noise scales of position [m] and heading [rad].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Draw {
    pub(crate) params: PointMassWheelParams,
    pub(crate) sigma: Option<[f64; 2]>,
}

/// Posterior draws of Φ1 from a `draws.csv` written by `cargo xtask learn`.
pub(crate) fn read_draws(dir: &Path) -> Result<Vec<Draw>> {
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
    let sigma_cols = ["sigma_pos", "sigma_theta"].map(|n| header.iter().position(|h| *h == n));
    let mut draws = Vec::new();
    for (k, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        let value = |c: usize| -> Result<f64> {
            let f = fields
                .get(c)
                .ok_or_else(|| anyhow!("{}:{}: too few fields", path.display(), k + 2))?;
            let v = f
                .parse::<f64>()
                .with_context(|| format!("{}:{}: `{f}` is not a number", path.display(), k + 2))?;
            if !v.is_finite() {
                bail!("{}:{}: `{}` is {v}", path.display(), k + 2, header[c]);
            }
            Ok(v)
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
        let sigma = match sigma_cols {
            [Some(a), Some(b)] => Some([value(a)?, value(b)?]),
            _ => None,
        };
        draws.push(Draw { params: p, sigma });
    }
    if draws.is_empty() {
        bail!("{}: no draws", path.display());
    }
    Ok(draws)
}

/// The control method of a trial.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum Method {
    /// Algorithm 2 with MPC (the paper's method).
    Mpc,
    /// Time-varying LQR along the first plan (the paper's baseline).
    Lqr,
}

impl Method {
    pub(crate) fn parse(s: &str) -> Result<Method> {
        match s {
            "mpc" => Ok(Method::Mpc),
            "lqr" => Ok(Method::Lqr),
            other => bail!("--method {other}: expected `mpc` or `lqr`"),
        }
    }
    pub(crate) fn name(self) -> &'static str {
        match self {
            Method::Mpc => "mpc",
            Method::Lqr => "lqr",
        }
    }
}

/// What the object is simulated with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum PlantKind {
    /// The learned point-mass model with a posterior draw as truth, plus noise.
    Model,
    /// The contact plant.
    Hifi,
}

impl PlantKind {
    pub(crate) fn parse(s: &str) -> Result<PlantKind> {
        match s {
            "model" => Ok(PlantKind::Model),
            "hifi" => Ok(PlantKind::Hifi),
            other => bail!("--plant {other}: expected `model` or `hifi`"),
        }
    }
}

/// One trial's settings besides the cell.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TrialSpec {
    pub(crate) method: Method,
    pub(crate) plant: PlantKind,
    pub(crate) seed: u64,
    /// Simulated time limit [s].
    pub(crate) time_limit: f64,
    /// Motion-capture latency [s].
    pub(crate) latency: f64,
    /// Success region: position [m] and heading [rad].
    pub(crate) region: [f64; 2],
}

/// Planning times in log bins, 20 per decade from 1 µs, so that trials can be
/// merged and quantiles read without keeping every step.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct Histogram {
    /// (bin, count) for the bins used.
    pub(crate) bins: Vec<(u16, u32)>,
}

impl Histogram {
    const PER_DECADE: f64 = 20.0;
    const LOWEST_MS: f64 = 1e-3;

    fn bin(ms: f64) -> u16 {
        ((ms.max(Self::LOWEST_MS) / Self::LOWEST_MS).log10() * Self::PER_DECADE)
            .floor()
            .clamp(0.0, 400.0) as u16
    }

    pub(crate) fn from_samples(ms: &[f64]) -> Histogram {
        let mut h = Histogram::default();
        for &m in ms {
            h.add(Self::bin(m), 1);
        }
        h
    }

    fn add(&mut self, bin: u16, count: u32) {
        match self.bins.binary_search_by_key(&bin, |b| b.0) {
            Ok(i) => self.bins[i].1 += count,
            Err(i) => self.bins.insert(i, (bin, count)),
        }
    }

    pub(crate) fn merge(&mut self, other: &Histogram) {
        for &(b, c) in &other.bins {
            self.add(b, c);
        }
    }

    pub(crate) fn count(&self) -> u64 {
        self.bins.iter().map(|b| u64::from(b.1)).sum()
    }

    /// The q-quantile as its bin's upper edge [ms] (within 12 % above); NaN if empty.
    pub(crate) fn quantile(&self, q: f64) -> f64 {
        let n = self.count();
        if n == 0 {
            return f64::NAN;
        }
        let want = ((n as f64 * q).ceil() as u64).clamp(1, n);
        let mut seen = 0;
        for &(b, c) in &self.bins {
            seen += u64::from(c);
            if seen >= want {
                return Self::LOWEST_MS * 10f64.powf((f64::from(b) + 1.0) / Self::PER_DECADE);
            }
        }
        f64::NAN
    }
}

/// One finished trial.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub(crate) struct Outcome {
    pub(crate) success: bool,
    pub(crate) collision: Option<String>,
    pub(crate) pos_err: f64,
    pub(crate) ori_err: f64,
    pub(crate) time_s: f64,
    pub(crate) regrasps: usize,
    pub(crate) repositions: usize,
    pub(crate) last_mode: String,
    /// Every control step's planning time.
    pub(crate) plan: Histogram,
    /// The steps where Algorithm 1 ran.
    pub(crate) opt: Histogram,
    pub(crate) solves: usize,
    pub(crate) nodes: usize,
    pub(crate) warm_starts: usize,
    pub(crate) warm_start_hits: usize,
    /// Per control step: time, true object pose, true robot pose, mode, held leg.
    #[serde(skip)]
    pub(crate) history: Vec<crate::plot::Sample>,
}

/// Everything the trials of one object and task share.
pub(crate) struct Cell {
    pub(crate) spec: caster_model::ObjectSpec,
    pub(crate) robot: caster_model::Create2,
    pub(crate) room: caster_scenario::Room,
    pub(crate) scene: caster_solver::Scene,
    pub(crate) geometry: ObjectGeometry,
    pub(crate) config: ControllerConfig,
    pub(crate) poses: caster_scenario::TaskPoses,
    /// Posterior draws (or the prior means alone).
    pub(crate) draws: Vec<Draw>,
    /// The planning model: the draws' mean.
    pub(crate) params: PointMassWheelParams,
}

impl Cell {
    /// The cell of `object` and `task`, planning with the mean of `draws`
    /// (the prior means when `None`).
    pub(crate) fn new(
        loaded: &scenarios::Loaded,
        scenario_dir: &Path,
        object: &str,
        task: u32,
        draws: Option<Vec<Draw>>,
    ) -> Result<Cell> {
        let spec = loaded
            .objects
            .iter()
            .find(|s| s.name == object)
            .ok_or_else(|| anyhow!("no object `{object}` in {}", scenario_dir.join("objects").display()))?;
        let task = loaded
            .tasks
            .iter()
            .find(|t| t.id == task)
            .ok_or_else(|| anyhow!("no task {task} in {}", scenario_dir.join("tasks.toml").display()))?;
        let priors = spec
            .priors
            .point_mass_wheel()
            .with_context(|| format!("priors of `{}`", spec.name))?;
        let draws = draws.unwrap_or_else(|| {
            vec![Draw {
                params: PointMassWheelParams::from_array(priors.map(|p| p.mean)),
                sigma: None,
            }]
        });
        if draws.is_empty() {
            bail!("no posterior draws for `{object}`");
        }
        let mean: [f64; 7] =
            std::array::from_fn(|i| draws.iter().map(|d| d.params.to_array()[i]).sum::<f64>() / draws.len() as f64);
        Ok(Cell {
            spec: spec.clone(),
            robot: loaded.robot.clone(),
            room: loaded.room.clone(),
            scene: scenarios::scene(&loaded.room)?,
            geometry: geometry(spec, &loaded.robot),
            config: loaded.controller.for_object(&spec.name)?,
            poses: task.poses_for(&spec.name),
            draws,
            params: PointMassWheelParams::from_array(mean),
        })
    }

    /// A trial's true parameters: a posterior draw picked by a multiplicative
    /// hash of its seed.
    fn truth(&self, seed: u64) -> Draw {
        self.draws[(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 33) as usize % self.draws.len()]
    }
}

/// Runs one trial to its end.
pub(crate) fn run_trial(cell: &Cell, t: &TrialSpec, verbose: bool) -> Result<Outcome> {
    let plant = match t.plant {
        PlantKind::Model => {
            let truth = cell.truth(t.seed);
            // The pose noise the regression learned per step, when it learned one.
            let [position_sd, angle_sd] = truth.sigma.unwrap_or([0.0025, 0.013]);
            Plant::Model {
                params: LearnedParams::PointMassWheel(truth.params),
                noise: ProcessNoise {
                    position_sd,
                    angle_sd,
                    velocity_sd: 0.005,
                    angular_velocity_sd: 0.01,
                },
            }
        }
        PlantKind::Hifi => Plant::Hifi,
    };
    let mut sim_config = SimConfig::default();
    sim_config.mocap.latency = t.latency;
    let mut sim = Sim::new(
        &cell.spec,
        &cell.robot,
        &cell.room,
        plant,
        sim_config,
        cell.poses.object_start,
        cell.poses.robot_start,
        t.seed,
    )?;
    // The controller stops a little inside the success region (the default
    // tolerance is 0.8 of the paper's 0.1 m / 0.2 rad).
    let scale = [t.region[0] / 0.1, t.region[1] / 0.2];
    let config = ControllerConfig {
        goal_tolerance: [
            cell.config.goal_tolerance[0] * scale[0],
            cell.config.goal_tolerance[1] * scale[1],
        ],
        ..cell.config.clone()
    };
    let mut controller = mpc_controller(
        &cell.robot,
        &cell.spec,
        &cell.geometry,
        cell.params,
        &config,
        &cell.scene,
        cell.poses.object_goal,
    )?;
    let (run, log) = match t.method {
        Method::Mpc => {
            let run = run_loop(&mut controller, &mut sim, t.time_limit, verbose, &config)?;
            (run, controller.planner.planner.log.clone())
        }
        Method::Lqr => {
            let lqr_config = ControllerConfig {
                reposition: false,
                replan_every: usize::MAX / 2,
                replan_tube: 1e9,
                ..config.clone()
            };
            let mut c = Controller::new(
                LqrControl::new(controller.planner),
                lqr_config.clone(),
                cell.robot.clone(),
                cell.geometry.clone(),
                cell.poses.object_goal,
            );
            let run = run_loop(&mut c, &mut sim, t.time_limit, verbose, &lqr_config)?;
            (run, c.planner.mpc.planner.log.clone())
        }
    };
    let truth = sim.truth().object_pose;
    let g = cell.poses.object_goal;
    let pos_err = (truth[0] - g[0]).hypot(truth[1] - g[1]);
    let ori_err = wrap_angle(truth[2] - g[2]).abs();
    let success =
        run.collision.is_none() && pos_err < t.region[0] && ori_err < t.region[1] && sim.time() <= t.time_limit;
    Ok(Outcome {
        success,
        collision: run.collision,
        pos_err,
        ori_err,
        time_s: sim.time(),
        regrasps: run.regrasps,
        repositions: run.repositions,
        last_mode: format!("{:?}", run.last_mode),
        plan: Histogram::from_samples(&run.plan_ms),
        opt: Histogram::from_samples(&run.opt_ms),
        solves: log.solves,
        nodes: log.nodes,
        warm_starts: log.warm_starts,
        warm_start_hits: log.warm_start_hits,
        history: run.history,
    })
}

/// Runs the trials and prints the results.
pub fn run(scenario_dir: &Path, o: &Options) -> Result<()> {
    let loaded = scenarios::load(scenario_dir)?;
    let draws = match &o.posterior {
        Some(dir) => Some(read_draws(dir)?),
        None => None,
    };
    let cell = Cell::new(&loaded, scenario_dir, &o.object, o.task, draws)?;
    let method = Method::parse(&o.method)?;
    let plant = PlantKind::parse(&o.plant)?;
    let mut outcomes = Vec::new();
    let mut plan = Histogram::default();
    for k in 0..o.trials {
        let seed = o.seed.wrapping_add(k as u64);
        let spec = TrialSpec {
            method,
            plant,
            seed,
            time_limit: o.time_limit,
            latency: 0.0,
            region: [0.1, 0.2],
        };
        let x = run_trial(&cell, &spec, o.verbose)?;
        if let Some(base) = &o.svg {
            let path = if o.trials == 1 {
                base.clone()
            } else {
                base.with_extension(format!("{k}.svg"))
            };
            crate::plot::trial(&path, &cell.room, &cell.spec, cell.poses.object_goal, &x.history)
                .map_err(|e| anyhow!("drawing {}: {e}", path.display()))?;
        }
        report(&format!(
            "trial {k} seed {seed}: {} in {:.1} s, error {:.3} m / {:.3} rad, mode {}, repositions {}, regrasps {}{}",
            if x.success { "success" } else { "failure" },
            x.time_s,
            x.pos_err,
            x.ori_err,
            x.last_mode,
            x.repositions,
            x.regrasps,
            x.collision
                .as_ref()
                .map_or(String::new(), |c| format!(", collision {c}"))
        ));
        plan.merge(&x.plan);
        outcomes.push(x);
    }
    let n = outcomes.len().max(1) as f64;
    let mean = |f: &dyn Fn(&Outcome) -> f64| outcomes.iter().map(f).sum::<f64>() / n;
    let successes = outcomes.iter().filter(|x| x.success).count();
    let json = serde_json::json!({
        "object": o.object, "task": o.task, "method": o.method, "plant": o.plant, "trials": outcomes.len(),
        "successes": successes, "success_rate": successes as f64 / n,
        "collisions": outcomes.iter().filter(|x| x.collision.is_some()).count(),
        "pos_err_mean": mean(&|x| x.pos_err), "ori_err_mean": mean(&|x| x.ori_err), "time_s_mean": mean(&|x| x.time_s),
        "regrasps_mean": mean(&|x| x.regrasps as f64), "repositions_mean": mean(&|x| x.repositions as f64),
        "plan_ms_median": plan.quantile(0.5), "plan_ms_p99": plan.quantile(0.99),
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
    /// Planning times of the steps where Algorithm 1 ran.
    opt_ms: Vec<f64>,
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
    time_limit: f64,
    verbose: bool,
    config: &ControllerConfig,
) -> Result<Run> {
    let mut obs = sim.observe();
    let mut prev_pose = obs.object_pose;
    let mut plan_ms = Vec::new();
    let mut opt_ms = Vec::new();
    let (mut regrasps, mut repositions) = (0, 0);
    let mut last_mode = Mode::RobotMotion;
    let mut last_leg = None;
    let mut collision = None;
    let mut history = Vec::new();
    while sim.time() < time_limit {
        let input = control_input(&obs, prev_pose, config.dt);
        let t = Instant::now();
        let d = controller.step(&input);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        plan_ms.push(ms);
        if d.replanned {
            opt_ms.push(ms);
        }
        if verbose {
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
        opt_ms,
        regrasps,
        repositions,
        last_mode,
        collision,
    })
}
