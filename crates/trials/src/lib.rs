//! Closed-loop trials: the controller driving the simulated robot and object, one trial at a time,
//! with the outcome, planning-time histograms and solver counts. No IO: callers read the files.

use caster_controller::{
    ControlInput, Controller, ControllerConfig, GripperCommand, LqrControl, Mode, MpcControl, MpcPlanner,
    ObjectGeometry, Planner,
};
use caster_model::{Create2, ObjectSpec, ParamSet, PointMassWheel, PointMassWheelParams, wrap_angle};
use caster_scenario::{Room, Task, TaskPoses};
use caster_sim::{Body, EventKind, Gripper, LearnedParams, Plant, ProcessNoise, Sim, SimConfig};
use caster_solver::{BnbSettings, Scene};
use std::time::Instant;

/// What can stop a trial.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    /// The simulator refused a setting or a step.
    #[error(transparent)]
    Sim(#[from] caster_sim::SimError),
    /// The room or a solver setting is unusable.
    #[error(transparent)]
    Solver(#[from] caster_solver::SolverError),
    /// The controller refused its configuration, robot or goal.
    #[error(transparent)]
    Controller(#[from] caster_controller::ControllerError),
    /// A bad argument, named.
    #[error("{field}: {reason}")]
    Invalid {
        /// What was wrong.
        field: &'static str,
        /// Why.
        reason: String,
    },
}

/// Per control step: time, true object pose, true robot pose, mode, held leg.
pub type Sample = (f64, [f64; 3], [f64; 3], Mode, Option<usize>);

/// The planner's view of the room: walls and obstacles as convex polygons.
pub fn scene(room: &Room) -> Result<Scene, TrialError> {
    let w = room.walls;
    Ok(Scene {
        walls: caster_solver::Bounds {
            x_lo: w.x_min,
            x_hi: w.x_max,
            y_lo: w.y_min,
            y_hi: w.y_max,
        },
        obstacles: room
            .obstacles
            .iter()
            .map(|o| caster_solver::Obstacle::from_points(&o.name, &o.polygon))
            .collect::<Result<_, _>>()?,
    })
}

/// Whether `spec` could get from its start to its goal in `task` at all, by a test that
/// never refuses a task that can be done. The footprint holds a disk of radius r about
/// the object's origin, so the origin of an object that gets through keeps r from the
/// furniture. The route is searched among the obstacles' sides pushed out by c, whose
/// corners reach c / sin(θ/2) from a corner of angle θ: with c = r · sin(θ_min/2) for
/// the room's sharpest corner, that stays within r, so a way for the object is a way
/// for the route. A goal walled in by furniture is refused here, before trials spend
/// their time limit on it.
pub fn check_route(room: &Room, spec: &ObjectSpec, task: &Task) -> Result<(), TrialError> {
    let poses = task.poses_for(&spec.name);
    let sharpest = room
        .obstacles
        .iter()
        .flat_map(|o| corner_half_angle_sines(&o.polygon))
        .fold(1.0, f64::min);
    let clearance = inscribed_radius(&spec.footprint) * sharpest;
    let [start, goal] = [poses.object_start, poses.object_goal].map(|p| [p[0], p[1]]);
    match scene(room)?.route(start, goal, clearance) {
        Some(_) => Ok(()),
        None => Err(TrialError::Invalid {
            field: "route",
            reason: format!(
                "task {}: `{}` cannot get from its start ({:.2}, {:.2}) to its goal ({:.2}, {:.2}): the \
                 furniture and walls leave no way through for its origin at {clearance:.3} m from them",
                task.id, spec.name, start[0], start[1], goal[0], goal[1],
            ),
        }),
    }
}

/// sin(θ/2) for each corner θ of a convex polygon.
fn corner_half_angle_sines(polygon: &[[f64; 2]]) -> Vec<f64> {
    let n = polygon.len();
    (0..n)
        .map(|i| {
            let (p, c, q) = (polygon[(i + n - 1) % n], polygon[i], polygon[(i + 1) % n]);
            let (u, v) = ([p[0] - c[0], p[1] - c[1]], [q[0] - c[0], q[1] - c[1]]);
            let cos = (u[0] * v[0] + u[1] * v[1]) / (u[0].hypot(u[1]) * v[0].hypot(v[1]));
            (0.5 * (1.0 - cos.clamp(-1.0, 1.0))).sqrt()
        })
        .collect()
}

/// The radius of the largest disk about the origin inside a convex, counter-clockwise
/// footprint (0 when the origin is outside it).
fn inscribed_radius(footprint: &[[f64; 2]]) -> f64 {
    let n = footprint.len();
    (0..n)
        .map(|i| {
            let (a, b) = (footprint[i], footprint[(i + 1) % n]);
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            // The origin's signed distance to the side's line, positive inside.
            (ex * (-a[1]) - ey * (-a[0])) / ex.hypot(ey)
        })
        .fold(f64::INFINITY, f64::min)
        .max(0.0)
}

/// The larger side of an object's footprint bounding box [m].
pub fn footprint_size(spec: &ObjectSpec) -> f64 {
    let extent = |k: usize| {
        let v = spec.footprint.iter().map(|p| p[k]);
        v.clone().fold(f64::MIN, f64::max) - v.fold(f64::MAX, f64::min)
    };
    extent(0).max(extent(1))
}

/// The `model` plant's pose noise per step (σ_position [m], σ_heading [rad])
/// when the posterior draws carry none (the force-error likelihood's do not).
pub const DEFAULT_POSE_NOISE: [f64; 2] = [0.0025, 0.013];

/// The largest one-step pose noise (σ_position [m], σ_heading [rad]) a
/// draw may carry: ten times the learner's prior scales (0.05 m, 0.1 rad),
/// beyond any posterior they give. A larger one is a file in other units or
/// a mistake, and would throw the object across the room in one period.
pub const MAX_POSE_NOISE: [f64; 2] = [0.5, 1.0];

/// One posterior draw: Φ1 and, when the likelihood learned them, the
/// one-step noise scales of position [m] and heading [rad].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Draw {
    /// Φ1.
    pub params: PointMassWheelParams,
    /// (σ_position [m], σ_heading [rad]) per step, if learned.
    pub sigma: Option<[f64; 2]>,
}

/// The control method of a trial.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Algorithm 2 with MPC (the paper's method).
    Mpc,
    /// Time-varying LQR along the first plan (the paper's baseline).
    Lqr,
}

impl Method {
    /// `mpc` or `lqr`.
    pub fn parse(s: &str) -> Result<Method, TrialError> {
        match s {
            "mpc" => Ok(Method::Mpc),
            "lqr" => Ok(Method::Lqr),
            other => Err(TrialError::Invalid {
                field: "method",
                reason: format!("`{other}`: expected `mpc` or `lqr`"),
            }),
        }
    }
    /// The name `parse` takes.
    pub fn name(self) -> &'static str {
        match self {
            Method::Mpc => "mpc",
            Method::Lqr => "lqr",
        }
    }
}

/// What the object is simulated with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlantKind {
    /// The learned point-mass model with a posterior draw as truth, plus noise.
    Model,
    /// The contact plant.
    Hifi,
}

impl PlantKind {
    /// `model` or `hifi`.
    pub fn parse(s: &str) -> Result<PlantKind, TrialError> {
        match s {
            "model" => Ok(PlantKind::Model),
            "hifi" => Ok(PlantKind::Hifi),
            other => Err(TrialError::Invalid {
                field: "plant",
                reason: format!("`{other}`: expected `model` or `hifi`"),
            }),
        }
    }
}

/// One trial's settings besides the cell.
#[derive(Clone, Copy, Debug)]
pub struct TrialSpec {
    /// MPC or LQR.
    pub method: Method,
    /// What the object is simulated with.
    pub plant: PlantKind,
    /// Seed of the plant's noise and of the posterior draw.
    pub seed: u64,
    /// Simulated time limit [s].
    pub time_limit: f64,
    /// Motion-capture latency [s].
    pub latency: f64,
    /// Success region: position [m] and heading [rad].
    pub region: [f64; 2],
}

/// The longest motion-capture latency a trial takes [s]. The pose tracker
/// carries each measured pose forward to the present at its tracked velocity,
/// which stands in for the motion of the last few control periods, not of
/// seconds: a chair turning at 0.5 rad/s under a pull that changes every
/// period is not where a second's extrapolation puts it. Motion capture
/// lags by tens of milliseconds; the paper's physical trials, about 0.1 s.
pub const MAX_LATENCY: f64 = 1.0;

/// The longest time limit a trial takes [s]: twenty times the paper's 180 s.
pub const MAX_TIME_LIMIT: f64 = 3600.0;

/// How far a trial's clock [s] may pass its time limit and still be within
/// it: the simulator's time is a sum of substeps, and 1800 periods of 0.1 s
/// come to 180.0000000005 s. Compared exactly, a trial that ran to the limit
/// with its object in the goal region was a failure for that last half
/// nanosecond (three of `results/full53`'s 3210 trials).
const CLOCK_SLACK: f64 = 1e-6;

impl TrialSpec {
    /// Checks the time limit, the latency and the success region, so that a
    /// NaN or a negative setting is refused by name rather than run.
    pub fn validate(&self) -> Result<(), TrialError> {
        let invalid = |field, reason: String| Err(TrialError::Invalid { field, reason });
        if !(self.time_limit.is_finite() && self.time_limit > 0.0) {
            return invalid(
                "time_limit",
                format!("is {} s; it must be finite and positive", self.time_limit),
            );
        }
        if !(self.latency.is_finite() && (0.0..=MAX_LATENCY).contains(&self.latency)) {
            return invalid(
                "latency",
                format!(
                    "is {} s; it must be from 0 to {MAX_LATENCY} s, over which the pose tracker's \
                     constant-velocity extrapolation stands for the object's motion",
                    self.latency
                ),
            );
        }
        if !self.region.iter().all(|r| r.is_finite() && *r > 0.0) {
            return invalid(
                "region",
                format!("is {:?}; both bounds must be finite and positive", self.region),
            );
        }
        // Every heading is within π of the goal's, so a bound of π or more
        // would count any heading a success.
        if self.region[1] >= std::f64::consts::PI {
            return invalid(
                "region",
                format!(
                    "heading bound {} rad must be below π; every heading is within π",
                    self.region[1]
                ),
            );
        }
        if self.time_limit > MAX_TIME_LIMIT {
            return invalid(
                "time_limit",
                format!(
                    "is {} s, more than {MAX_TIME_LIMIT} s: a trial keeps every step's record, and one that \
                     stays put would run until then",
                    self.time_limit
                ),
            );
        }
        Ok(())
    }
}

/// Planning times in log bins, 20 per decade from 1 µs, so that trials can be
/// merged and quantiles read without keeping every step.
///
/// Read back (from trials.jsonl) its bins must be increasing and at most
/// [`Histogram::LAST_BIN`], as written: quantiles walk them in order.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "RawHistogram")]
pub struct Histogram {
    /// (bin, count) for the bins used, in increasing bin order.
    pub bins: Vec<(u16, u32)>,
}

#[derive(serde::Deserialize)]
struct RawHistogram {
    bins: Vec<(u16, u32)>,
}

impl TryFrom<RawHistogram> for Histogram {
    type Error = String;
    fn try_from(raw: RawHistogram) -> Result<Self, String> {
        if let Some(w) = raw.bins.windows(2).find(|w| w[0].0 >= w[1].0) {
            return Err(format!("histogram bins {} and {} are out of order", w[0].0, w[1].0));
        }
        if let Some(b) = raw.bins.iter().find(|b| b.0 > Histogram::LAST_BIN) {
            return Err(format!(
                "histogram bin {} is past the last, {}",
                b.0,
                Histogram::LAST_BIN
            ));
        }
        Ok(Histogram { bins: raw.bins })
    }
}

impl Histogram {
    const PER_DECADE: f64 = 20.0;
    const LOWEST_MS: f64 = 1e-3;
    /// The last bin: 1e17 ms, where every longer time is counted.
    pub const LAST_BIN: u16 = 400;

    fn bin(ms: f64) -> u16 {
        ((ms.max(Self::LOWEST_MS) / Self::LOWEST_MS).log10() * Self::PER_DECADE)
            .floor()
            .clamp(0.0, f64::from(Self::LAST_BIN)) as u16
    }

    /// The histogram of these times [ms]. A time below 1 µs (0, or a negative
    /// or NaN one, which no clock gives) counts in the first bin.
    pub fn from_samples(ms: &[f64]) -> Histogram {
        let mut h = Histogram::default();
        for &m in ms {
            h.add(Self::bin(m), 1);
        }
        h
    }

    fn add(&mut self, bin: u16, count: u32) {
        match self.bins.binary_search_by_key(&bin, |b| b.0) {
            // Saturating: a count past 4e9 steps stays at the most, not wrapped to a few.
            Ok(i) => self.bins[i].1 = self.bins[i].1.saturating_add(count),
            Err(i) => self.bins.insert(i, (bin, count)),
        }
    }

    /// Adds another histogram's counts.
    pub fn merge(&mut self, other: &Histogram) {
        for &(b, c) in &other.bins {
            self.add(b, c);
        }
    }

    /// How many samples.
    pub fn count(&self) -> u64 {
        self.bins.iter().map(|b| u64::from(b.1)).sum()
    }

    /// The q-quantile as its bin's upper edge [ms] (within 12 % above); NaN if
    /// empty or for a q outside [0, 1].
    pub fn quantile(&self, q: f64) -> f64 {
        let n = self.count();
        if n == 0 || !(0.0..=1.0).contains(&q) {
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
pub struct Outcome {
    /// In the region in time, without collision.
    pub success: bool,
    /// The first contact of object or robot with the room, if any.
    pub collision: Option<String>,
    /// Final position error [m].
    pub pos_err: f64,
    /// Final heading error [rad].
    pub ori_err: f64,
    /// Simulated time at the end [s].
    pub time_s: f64,
    /// Changes of the held leg.
    pub regrasps: usize,
    /// Repositioning actions.
    pub repositions: usize,
    /// The mode at the end.
    pub last_mode: String,
    /// Every control step's planning time.
    pub plan: Histogram,
    /// The steps where Algorithm 1 ran.
    pub opt: Histogram,
    /// Branch-and-bound solves.
    pub solves: usize,
    /// Their nodes.
    pub nodes: usize,
    /// Solves given a warm start.
    pub warm_starts: usize,
    /// Solves whose first incumbent was the warm start.
    pub warm_start_hits: usize,
    /// Planning problems that could not be built or solved at all (an error,
    /// not an infeasible problem; `SolveLog::errors`); 0 in trials recorded
    /// before it was counted.
    #[serde(default)]
    pub solver_errors: usize,
    /// The deepest the robot body went into a leg it did not hold [m]
    /// (`Sim::leg_overlap`); `None` in trials recorded before it was measured.
    #[serde(default)]
    pub leg_overlap: Option<f64>,
    /// The controller's mode when that depth was reached.
    #[serde(default)]
    pub leg_overlap_mode: Option<String>,
    /// The `model` plant's true Φ1, the posterior draw this trial's seed
    /// picked: what a failure analysis conditions on. `None` on the contact
    /// plant and in trials recorded before it.
    #[serde(default)]
    pub truth: Option<PointMassWheelParams>,
    /// Per control step: time, true object pose, true robot pose, mode, held leg.
    #[serde(skip)]
    pub history: Vec<Sample>,
}

/// Everything the trials of one object and task share.
pub struct Cell {
    /// The object.
    pub spec: ObjectSpec,
    /// The robot.
    pub robot: Create2,
    /// The room.
    pub room: Room,
    /// The room as the planner sees it.
    pub scene: Scene,
    /// The object as the controller sees it.
    pub geometry: ObjectGeometry,
    /// The controller's configuration.
    pub config: ControllerConfig,
    /// Start and goal poses.
    pub poses: TaskPoses,
    /// Posterior draws (or the prior means alone).
    pub draws: Vec<Draw>,
    /// The planning model: the draws' mean.
    pub params: PointMassWheelParams,
}

/// The paper's success region, position [m] and heading [rad], which the
/// controller's `goal_tolerance` is stated against.
pub const PAPER_REGION: [f64; 2] = [0.1, 0.2];

impl Cell {
    /// The cell of one object and task, planning with the mean of `draws`
    /// (the object's prior means when `None`).
    pub fn new(
        spec: &ObjectSpec,
        robot: &Create2,
        room: &Room,
        task: &Task,
        config: ControllerConfig,
        draws: Option<Vec<Draw>>,
    ) -> Result<Cell, TrialError> {
        config.validate().map_err(|reason| TrialError::Invalid {
            field: "controller",
            reason,
        })?;
        // The loop runs the controller once per simulator period, so a plan made for
        // another period would be applied at the wrong times.
        let period = SimConfig::default().control_dt;
        if config.dt != period {
            return Err(TrialError::Invalid {
                field: "controller.dt",
                reason: format!(
                    "{} s, but the trials run the controller once per simulator period, {period} s",
                    config.dt
                ),
            });
        }
        // The trial scales the tolerance by its region over the paper's, so a
        // tolerance at or past the paper's region stops the controller where
        // no trial can succeed: every one would fail at once, "done".
        if config.goal_tolerance[0] >= PAPER_REGION[0] || config.goal_tolerance[1] >= PAPER_REGION[1] {
            return Err(TrialError::Invalid {
                field: "controller.goal_tolerance",
                reason: format!(
                    "{:?}: where the controller stops must lie inside the paper's success region, \
                     below {} m and {} rad (each trial scales both by its own region)",
                    config.goal_tolerance, PAPER_REGION[0], PAPER_REGION[1]
                ),
            });
        }
        let priors = spec.priors.point_mass_wheel().map_err(|e| TrialError::Invalid {
            field: "priors.point_mass_wheel",
            reason: format!("`{}`: {e}", spec.name),
        })?;
        let draws = draws.unwrap_or_else(|| {
            vec![Draw {
                params: PointMassWheelParams::from_array(priors.map(|p| p.mean)),
                sigma: None,
            }]
        });
        if draws.is_empty() {
            return Err(TrialError::Invalid {
                field: "draws",
                reason: format!("no posterior draws for `{}`", spec.name),
            });
        }
        // A posterior's draws lie in its priors' support; one outside (NaN, a
        // massless walker, a friction of 1e308 whose plant went NaN at once)
        // did not come from this object's posterior.
        let names = <PointMassWheelParams as ParamSet<f64, 7>>::NAMES;
        for (k, d) in draws.iter().enumerate() {
            let values = d.params.to_array();
            if let Some(i) = (0..7).find(|&i| !priors[i].supports(values[i])) {
                return Err(TrialError::Invalid {
                    field: "draws",
                    reason: format!(
                        // `{:?}` prints 1e300 as such, and 15.2 as 15.2.
                        "draw {k} of `{}` has {} = {:?}, outside its prior's support [{}, {}]",
                        spec.name, names[i], values[i], priors[i].lower, priors[i].upper
                    ),
                });
            }
            if d.sigma.is_some_and(|s| {
                !s.iter()
                    .zip(MAX_POSE_NOISE)
                    .all(|(v, max)| v.is_finite() && (0.0..=max).contains(v))
            }) {
                return Err(TrialError::Invalid {
                    field: "draws",
                    reason: format!(
                        "draw {k} of `{}` has pose noise {:?}; it must be finite, non-negative and at most {:?} \
                         (m, rad) a step",
                        spec.name, d.sigma, MAX_POSE_NOISE
                    ),
                });
            }
        }
        check_route(room, spec, task)?;
        let mean: [f64; 7] =
            std::array::from_fn(|i| draws.iter().map(|d| d.params.to_array()[i]).sum::<f64>() / draws.len() as f64);
        Ok(Cell {
            spec: spec.clone(),
            robot: robot.clone(),
            room: room.clone(),
            scene: scene(room)?,
            geometry: geometry(spec, robot),
            config,
            poses: task.poses_for(&spec.name),
            draws,
            params: PointMassWheelParams::from_array(mean),
        })
    }

    /// A trial's true parameters: a posterior draw picked by a multiplicative
    /// hash of its seed.
    fn truth(&self, seed: u64) -> Result<Draw, TrialError> {
        // `Cell::new` refuses an empty list, but the field is public.
        if self.draws.is_empty() {
            return Err(TrialError::Invalid {
                field: "draws",
                reason: format!("no posterior draws for `{}` to draw a model plant from", self.spec.name),
            });
        }
        Ok(self.draws[(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 33) as usize % self.draws.len()])
    }
}

/// Runs one trial to its end; `trace`, when given, receives a line per control step.
pub fn run_trial(cell: &Cell, t: &TrialSpec, trace: Option<&mut dyn FnMut(String)>) -> Result<Outcome, TrialError> {
    t.validate()?;
    let w = cell.room.walls;
    let diagonal = (w.x_max - w.x_min).hypot(w.y_max - w.y_min);
    if t.region[0] >= diagonal {
        return Err(TrialError::Invalid {
            field: "region",
            reason: format!(
                "position bound {} m is at least the room's diagonal, {diagonal:.2} m: every pose in the room \
                 would be a success",
                t.region[0]
            ),
        });
    }
    let drawn = match t.plant {
        PlantKind::Model => Some(cell.truth(t.seed)?),
        PlantKind::Hifi => None,
    };
    let plant = match drawn {
        Some(truth) => {
            // The pose noise the regression learned per step, when it learned
            // one; else about what the prediction likelihood learned on the
            // walker (2.3 mm, 0.011 rad; docs/reproduce.md).
            let [position_sd, angle_sd] = truth.sigma.unwrap_or(DEFAULT_POSE_NOISE);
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
        None => Plant::Hifi,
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
    let scale = [t.region[0] / PAPER_REGION[0], t.region[1] / PAPER_REGION[1]];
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
            let run = run_loop(&mut controller, &mut sim, t.time_limit, trace, &config, t.latency)?;
            (run, controller.planner.planner.log.clone())
        }
        Method::Lqr => {
            let lqr_config = ControllerConfig {
                reposition: false,
                replan_every: usize::MAX / 2,
                replan_tube: 1e9,
                stall_time: 0.0,
                ..config.clone()
            };
            let mut c = Controller::new(
                LqrControl::new(controller.planner),
                lqr_config.clone(),
                cell.robot.clone(),
                cell.geometry.clone(),
                cell.poses.object_goal,
            )?;
            let run = run_loop(&mut c, &mut sim, t.time_limit, trace, &lqr_config, t.latency)?;
            (run, c.planner.mpc.planner.log.clone())
        }
    };
    let truth = sim.truth().object_pose;
    let g = cell.poses.object_goal;
    let pos_err = (truth[0] - g[0]).hypot(truth[1] - g[1]);
    let ori_err = wrap_angle(truth[2] - g[2]).abs();
    let success = run.collision.is_none()
        && pos_err < t.region[0]
        && ori_err < t.region[1]
        && sim.time() <= t.time_limit + CLOCK_SLACK;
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
        solver_errors: log.errors,
        leg_overlap: Some(sim.leg_overlap()),
        leg_overlap_mode: run.overlap_mode.map(|m| format!("{m:?}")),
        truth: drawn.map(|d| d.params),
        history: run.history,
    })
}

/// The object as the controller sees it.
pub fn geometry(spec: &ObjectSpec, robot: &Create2) -> ObjectGeometry {
    ObjectGeometry {
        legs: spec
            .legs
            .iter()
            .map(|l| caster_model::Vec2::new(l.position[0], l.position[1]))
            .collect(),
        graspable: spec.legs.iter().map(|l| l.graspable).collect(),
        leg_radius: spec.legs.iter().map(|l| 0.5 * l.diameter).collect(),
        com: caster_model::Vec2::new(spec.com[0], spec.com[1]),
        radius: spec.footprint.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max),
        footprint: spec
            .footprint
            .iter()
            .map(|p| caster_model::Vec2::new(p[0], p[1]))
            .collect(),
        lateral_force_max: spec.lateral_force_max.unwrap_or(robot.lateral_force_max),
    }
}

/// The MPC controller for one trial.
pub fn mpc_controller(
    robot: &Create2,
    spec: &ObjectSpec,
    geometry: &ObjectGeometry,
    params: PointMassWheelParams,
    config: &ControllerConfig,
    scene: &Scene,
    goal: [f64; 3],
) -> Result<Controller<MpcControl<PointMassWheel, 7>>, TrialError> {
    let planner = MpcPlanner::<PointMassWheel, 7> {
        config: config.clone(),
        robot: robot.clone(),
        object: geometry.clone(),
        params,
        scene: scene.clone(),
        // A node limit, not a time limit, so the same seed gives the same run
        // on any machine load: the settings' default 10 s wall clock is lifted
        // (a search of at most `node_limit` nodes ends by itself).
        settings: match config.mip_stall_nodes {
            0 => BnbSettings::new(),
            k => BnbSettings::new().with_stall_nodes(k)?,
        }
        .with_node_limit(config.node_limit)?
        .with_gap(config.mip_gap, 1e-9)?
        .with_time_limit(std::time::Duration::MAX)?,
        log: caster_controller::SolveLog::default(),
        last_built: None,
        cache: None,
        costs: Vec::new(),
    };
    let mpc = MpcControl::new(planner, spec.footprint.clone());
    Ok(Controller::new(
        mpc,
        config.clone(),
        robot.clone(),
        geometry.clone(),
        goal,
    )?)
}

/// The loop's state estimate: the measured pose, and velocities from an
/// α–β filter on it. A one-period backward difference of mocap poses carries
/// √2 σ/dt of noise (0.18 rad/s at the model plant's 0.013 rad), and the
/// plan's first step moves the held leg by that velocity times dt: ±5 mm a
/// step 0.37 m from a chair's leg, which is ±10 N across a 2000 N/m grasp.
/// The filter cuts the velocity noise about twelvefold and tracks a constant
/// velocity without lag.
///
/// With a known motion-capture latency both poses are carried forward to
/// the present at their tracked velocities before the controller sees
/// them. A plan made from poses a period old acts a period late, and the
/// one-period steering of the held leg becomes a loop with a period's
/// delay in it (docs/controller.md, eighteenth pass). The robot's pose is
/// carried on at its measured velocity, not through the twists it was
/// sent: holding a leg, the robot does not move as commanded.
#[derive(Clone, Debug)]
pub struct PoseTracker {
    dt: f64,
    latency: f64,
    object: AlphaBeta,
    robot: AlphaBeta,
}

/// An α–β filter's state on a pose: the filtered pose and velocity.
#[derive(Clone, Debug, Default)]
struct AlphaBeta(Option<([f64; 3], [f64; 3])>);

impl AlphaBeta {
    /// Folds in a measured pose `z` and returns the velocity.
    fn fold(&mut self, z: [f64; 3], dt: f64) -> [f64; 3] {
        let (pose, vel) = match self.0 {
            None => (z, [0.0; 3]),
            Some((p, v)) => {
                let mut pose = [0.0; 3];
                let mut vel = [0.0; 3];
                for k in 0..3 {
                    let predicted = p[k] + v[k] * dt;
                    let r = if k == 2 {
                        wrap_angle(z[k] - predicted)
                    } else {
                        z[k] - predicted
                    };
                    pose[k] = predicted + PoseTracker::ALPHA * r;
                    vel[k] = v[k] + PoseTracker::BETA * r / dt;
                }
                (pose, vel)
            }
        };
        self.0 = Some((pose, vel));
        vel
    }
}

/// `z` carried `l` seconds on at velocity `v`.
fn ahead(z: [f64; 3], v: [f64; 3], l: f64) -> [f64; 3] {
    [z[0] + v[0] * l, z[1] + v[1] * l, wrap_angle(z[2] + v[2] * l)]
}

impl PoseTracker {
    /// Gain on the pose residual.
    pub const ALPHA: f64 = 0.5;
    /// Gain on the velocity, per period.
    pub const BETA: f64 = 0.1;

    /// A tracker for measurements `dt` apart, starting at rest, without latency.
    pub fn new(dt: f64) -> Result<Self, TrialError> {
        Self::with_latency(dt, 0.0)
    }

    /// A tracker for measurements `dt` apart that are `latency` seconds old:
    /// `dt` finite and positive, `latency` from 0 to [`MAX_LATENCY`].
    pub fn with_latency(dt: f64, latency: f64) -> Result<Self, TrialError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(TrialError::Invalid {
                field: "tracker.dt",
                reason: format!("is {dt} s; it must be finite and positive"),
            });
        }
        if !(latency.is_finite() && (0.0..=MAX_LATENCY).contains(&latency)) {
            return Err(TrialError::Invalid {
                field: "tracker.latency",
                reason: format!("is {latency} s; it must be from 0 to {MAX_LATENCY} s"),
            });
        }
        Ok(Self {
            dt,
            latency,
            object: AlphaBeta::default(),
            robot: AlphaBeta::default(),
        })
    }

    /// Folds in one measurement and returns the controller's input. A NaN or
    /// infinite pose is refused: folded in, it would stay in the velocity
    /// estimate for good.
    pub fn update(&mut self, obs: &caster_sim::Observation) -> Result<ControlInput, TrialError> {
        if !obs.object_pose.iter().chain(&obs.robot_pose).all(|v| v.is_finite()) {
            return Err(TrialError::Invalid {
                field: "measurement",
                reason: format!(
                    "at t = {} s the object pose {:?} or the robot pose {:?} is not finite",
                    obs.t, obs.object_pose, obs.robot_pose
                ),
            });
        }
        let z = obs.object_pose;
        let vel = self.object.fold(z, self.dt);
        if self.latency <= 0.0 {
            return Ok(ControlInput {
                object_pose: z,
                object_velocity: vel,
                robot_pose: obs.robot_pose,
                grasped: obs.grasped,
            });
        }
        let robot_vel = self.robot.fold(obs.robot_pose, self.dt);
        Ok(ControlInput {
            object_pose: ahead(z, vel, self.latency),
            object_velocity: vel,
            robot_pose: ahead(obs.robot_pose, robot_vel, self.latency),
            grasped: obs.grasped,
        })
    }
}

/// What one trial's loop returns.
struct Run {
    /// Per control step: time, true object pose, true robot pose, mode, held leg.
    history: Vec<Sample>,
    plan_ms: Vec<f64>,
    /// Wall time of each Algorithm 1 run (`Decision::opt_ms`), without the rest of its period.
    opt_ms: Vec<f64>,
    regrasps: usize,
    repositions: usize,
    last_mode: Mode,
    collision: Option<String>,
    overlap_mode: Option<Mode>,
}

/// Closes the loop between a controller and the simulator until Done, a
/// collision or the time limit.
fn run_loop<P: Planner>(
    controller: &mut Controller<P>,
    sim: &mut Sim,
    time_limit: f64,
    mut trace: Option<&mut dyn FnMut(String)>,
    config: &ControllerConfig,
    latency: f64,
) -> Result<Run, TrialError> {
    let mut obs = sim.observe();
    let mut tracker = PoseTracker::with_latency(config.dt, latency)?;
    let mut plan_ms = Vec::new();
    let mut opt_ms = Vec::new();
    let (mut regrasps, mut repositions) = (0, 0);
    let mut last_mode = Mode::RobotMotion;
    let mut last_leg = None;
    let mut collision = None;
    let mut overlap_mode = None;
    let mut history = Vec::new();
    // Short of the limit by the clock's rounding, another period would run.
    while sim.time() < time_limit - CLOCK_SLACK {
        let input = tracker.update(&obs)?;
        let t = Instant::now();
        let d = controller.step(&input);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        plan_ms.push(ms);
        if let Some(opt) = d.opt_ms {
            opt_ms.push(opt);
        }
        if let Some(trace) = trace.as_deref_mut() {
            // The true grasp force in the gripper frame: what the slip check sees.
            let truth = sim.truth();
            let (s, c) = truth.robot_pose[2].sin_cos();
            let f = truth.grasp_force;
            trace(format!(
                "  t {:.1} mode {:?} leg {:?} grasped {:?} plan {:.1} ms cmd ({:.2}, {:.2}) object ({:.4}, {:.4}, {:.4}) robot ({:.2}, {:.2}, {:.2}) force ({:.1}, {:.1}) object velocity ({:.3}, {:.3}, {:.3})",
                sim.time(),
                d.mode,
                d.leg,
                obs.grasped,
                plan_ms.last().copied().unwrap_or(0.0),
                d.twist.v,
                d.twist.omega,
                obs.object_pose[0],
                obs.object_pose[1],
                obs.object_pose[2],
                obs.robot_pose[0],
                obs.robot_pose[1],
                obs.robot_pose[2],
                c * f.x + s * f.y,
                -s * f.x + c * f.y,
                truth.object_velocity[0],
                truth.object_velocity[1],
                truth.object_velocity[2]
            ));
        }
        if let Some(trace) = trace.as_deref_mut() {
            for c in &d.costs {
                trace(format!(
                    "    leg {} motion {:.2} grasp {:.2} manipulation {:.2} reposition {:.2} ({:?})",
                    c.leg, c.motion, c.grasp, c.manipulation, c.reposition, c.status
                ));
            }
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
        let seen = sim.events().len();
        let overlap = sim.leg_overlap();
        obs = sim.step(d.twist, gripper)?;
        if sim.leg_overlap() > overlap {
            overlap_mode = Some(d.mode);
        }
        if let Some(trace) = trace.as_deref_mut() {
            for e in &sim.events()[seen..] {
                trace(format!("  event at {:.2} s: {:?}", e.t, e.kind));
            }
        }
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
        overlap_mode,
    })
}

#[cfg(test)]
mod tests {
    use super::{corner_half_angle_sines, inscribed_radius};

    #[test]
    fn the_disk_in_a_footprint_and_the_corners_half_angles_by_hand() {
        let rect = [[-0.275, -0.2], [0.275, -0.2], [0.275, 0.25], [-0.275, 0.25]];
        assert!((inscribed_radius(&rect) - 0.2).abs() < 1e-12);
        // The origin outside the footprint: no disk about it.
        let off = [[0.1, 0.1], [0.5, 0.1], [0.5, 0.5], [0.1, 0.5]];
        assert_eq!(inscribed_radius(&off), 0.0);
        for s in corner_half_angle_sines(&rect) {
            assert!((s - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
        }
        // An equilateral triangle's corners are 60°: sin 30° = 1/2.
        let tri = [[0.0, 0.0], [1.0, 0.0], [0.5, 3f64.sqrt() / 2.0]];
        for s in corner_half_angle_sines(&tri) {
            assert!((s - 0.5).abs() < 1e-12);
        }
    }
}
