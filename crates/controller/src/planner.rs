//! Algorithm 1 ("opt"): a manipulation plan for every graspable leg, costed by manipulation, motion,
//! repositioning and re-grasping, and the least-cost leg chosen.

use crate::config::ControllerConfig;
use crate::geometry::{ObjectGeometry, steer_gripper, to_world};
use caster_model::{Create2, Dynamics, LinearStep, StepConfig, Vec2, linearize};
use caster_solver::{
    BnbSettings, Footprint, ForceLimits, Horizon, ManipulationProblem, Plan, Scene, SoftClearance, Status, WarmStart,
    Weights, inflate, nominal_states, nominal_traj, opt_manipulate,
};
use nalgebra::SVector;
use std::time::{Duration, Instant};

/// One leg's four costs (infinite when no plan exists).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegCosts {
    /// The leg.
    pub leg: usize,
    /// c_manipulation: the plan's objective.
    pub manipulation: f64,
    /// c_motion: the robot's way to the grasp pose.
    pub motion: f64,
    /// c_reposition: repositionings the plan would need, times their cost.
    pub reposition: f64,
    /// c_grasp: zero for the leg held, else the scheduled re-grasp cost.
    pub grasp: f64,
    /// The solver's status on the manipulation problem; `None` when it was
    /// not solved: the robot cannot stand at the leg's grasp (`motion` is
    /// infinite), or its motion and grasp costs alone exceed another leg's
    /// total, so it cannot be chosen.
    pub status: Option<Status>,
}

impl LegCosts {
    /// c_T = c_motion + c_grasp + c_manipulation + c_reposition.
    pub fn total(&self) -> f64 {
        self.motion + self.grasp + self.manipulation + self.reposition
    }
}

/// The chosen leg and everything the modes need to use it.
#[derive(Clone, Debug, PartialEq)]
pub struct Choice {
    /// The leg l*.
    pub leg: usize,
    /// The manipulation plan π for it.
    pub plan: Plan,
    /// Robot heading relative to the object while holding the leg [rad].
    pub relative_heading: f64,
    /// Every evaluated leg's costs.
    pub costs: Vec<LegCosts>,
}

/// Whether the robot can take `leg` of the object standing at `object`: its
/// body, grown by `config.stand_margin`, is clear of the room at the grasp
/// pose (approaching along the leg's radial direction, `ObjectGeometry::approach`)
/// and at the pre-grasp pose `config.pre_grasp_distance` behind it.
/// Algorithm 1 gives every other leg an infinite motion cost, so an object
/// with no such leg at a task's start is never moved (`cargo xtask
/// scenarios` lists those pairs).
pub fn can_grasp(
    geometry: &ObjectGeometry,
    robot: &Create2,
    scene: &Scene,
    config: &ControllerConfig,
    object: [f64; 3],
    leg: usize,
) -> bool {
    let heading = object[2] + geometry.approach(leg);
    [0.0, config.pre_grasp_distance].iter().all(|&back| {
        let pose = geometry.grasp_pose(object, leg, heading, robot, back);
        clear_of(scene, pose, robot.body_radius + config.stand_margin)
    })
}

/// Whether a disk of `radius` at `pose` is clear of the walls and every
/// obstacle, by parry's exact distance.
pub fn clear_of(scene: &Scene, pose: [f64; 3], radius: f64) -> bool {
    use parry2d_f64::math::{Pose, Vector};
    let w = &scene.walls;
    let inside = pose[0] - radius > w.x_lo
        && pose[0] + radius < w.x_hi
        && pose[1] - radius > w.y_lo
        && pose[1] + radius < w.y_hi;
    let at = Pose::new(Vector::new(pose[0], pose[1]), 0.0);
    let ball = parry2d_f64::shape::Ball::new(radius);
    inside
        && scene.obstacles.iter().all(|o| {
            parry2d_f64::query::distance(&at, &ball, &Pose::IDENTITY, &o.shape).is_ok_and(|d| d.distance > 0.0)
        })
}

/// Picks the least-cost leg, or `None` if every total is infinite (StayPut).
pub fn select(costs: &[LegCosts]) -> Option<usize> {
    costs
        .iter()
        .filter(|c| c.total().is_finite())
        .min_by(|a, b| a.total().total_cmp(&b.total()))
        .map(|c| c.leg)
}

/// Counts over every branch-and-bound solve a planner ran.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SolveLog {
    /// Solves.
    pub solves: usize,
    /// Branch-and-bound nodes over all solves.
    pub nodes: usize,
    /// Solves whose first incumbent came from the warm start.
    pub warm_start_hits: usize,
    /// Solves given a warm start.
    pub warm_starts: usize,
    /// Solves by final status: optimal, feasible within a gap, infeasible,
    /// node limit, time limit, numerical failure.
    pub statuses: [usize; 6],
    /// Wall time in solves.
    pub solve_time: Duration,
    /// Problems that could not be built or solved at all (an error, not an
    /// infeasible problem): the planner then has no plan, as for an
    /// infeasible one, and this says why.
    pub errors: usize,
    /// The last such error.
    pub last_error: Option<String>,
}

impl SolveLog {
    /// The value of `r`, or `None` with its error counted and kept.
    pub fn keep<T, E: std::fmt::Display>(&mut self, r: Result<T, E>) -> Option<T> {
        match r {
            Ok(v) => Some(v),
            Err(e) => {
                self.errors += 1;
                self.last_error = Some(e.to_string());
                None
            }
        }
    }

    /// Records one solve.
    pub fn record(&mut self, plan: &Plan, warm: bool, elapsed: Duration) {
        self.solves += 1;
        self.nodes += plan.stats.nodes;
        self.warm_starts += usize::from(warm);
        self.warm_start_hits += usize::from(plan.stats.warm_start_used);
        let k = match plan.status {
            Status::Optimal => 0,
            Status::Feasible { .. } => 1,
            Status::Infeasible => 2,
            Status::NodeLimit => 3,
            Status::TimeLimit => 4,
            Status::NumericalFailure => 5,
        };
        self.statuses[k] += 1;
        self.solve_time += elapsed;
    }
}

/// The MPC planner over a learned model `M` with `NP` parameters.
pub struct MpcPlanner<M: Dynamics<6, NP>, const NP: usize> {
    /// Tunables.
    pub config: ControllerConfig,
    /// The robot.
    pub robot: Create2,
    /// The object's geometry.
    pub object: ObjectGeometry,
    /// The planning model's parameters (the posterior mean, in the paper).
    pub params: M::Params<f64>,
    /// Walls and obstacles.
    pub scene: Scene,
    /// Branch-and-bound settings.
    pub settings: BnbSettings,
    /// Every graspable leg's costs from the last [`Self::opt`], also when no
    /// leg had a finite total (empty when even the nominal path failed).
    pub costs: Vec<LegCosts>,
    /// What the solves since the last reset did.
    pub log: SolveLog,
    /// The last `opt_manipulate` problem built (for export).
    pub last_built: Option<caster_solver::Built>,
    /// Algorithm 1's manipulation plans for the object state they were made from.
    pub cache: Option<OptCache>,
}

/// What [`MpcPlanner::opt`] keeps between runs while the object stands still.
#[derive(Clone, Debug, Default)]
pub struct OptCache {
    /// The object state the plans start from.
    pub x: SVector<f64, 6>,
    /// Their goal.
    pub goal: [f64; 3],
    /// The nominal path and its obstacle sides, once solved.
    pub nominal: Option<(Vec<SVector<f64, 6>>, WarmStart)>,
    /// Each leg's manipulation plan, once solved.
    pub plans: Vec<(usize, Option<Plan>)>,
}

/// Below this speed [m/s] and yaw rate [rad/s] the object counts as still.
const STILL_SPEED: f64 = 0.01;
/// How far [m] and how much turned [rad] a still object may be from the one
/// Algorithm 1's kept plans start from (a few standard deviations of the
/// tracker's pose noise).
const CACHE_POSITION: f64 = 0.01;
const CACHE_HEADING: f64 = 0.02;

/// The margin a planned step keeps beyond the footprint's reach [m]: the
/// plant's truth and noise move the object a few millimetres off the plan
/// each step, and a plan that keeps exactly the reach grazes the face.
const REACH_MARGIN: f64 = 0.03;

/// [`REACH_MARGIN`] for a plan that also separates by the footprint's own
/// faces [m]. The obstacles' faces alone keep a footprint off a corner
/// farther than they say, a margin the exact test gives up. At 3 cm the
/// contact plant's walker, planned past the bed's corner in task 3, met
/// it in 4 of 50 trials (none without own faces); at 5 cm in 1, with the
/// blue chair's task 3 unchanged (docs/controller.md, twenty-sixth pass).
const OWN_FACES_MARGIN: f64 = 0.05;

/// How near the room [m] a plan may bring the footprint, by the exact test
/// at each planned pose (less [`PLAN_CHECK_SLACK`]), before the next
/// attempt is tried instead
/// ([`MpcPlanner::keeps_clear`]). Each attempt's rows keep their margins
/// over a heading band about headings the plan is free to leave, so a plan
/// can be sound in its rows and still swing a corner into the room: the
/// contact plant's walker, beside the bed's corner in task 3, was planned
/// from 9.6 mm to 3.1 mm of it in one step and met it (docs/controller.md,
/// thirty-first pass).
const PLAN_CHECK_MARGIN: f64 = 0.02;

/// How much nearer than [`PLAN_CHECK_MARGIN`], or than a start already
/// within it, a plan's step may come by that test [m]: a plan that holds
/// the object where it stands is not refused for rounding.
const PLAN_CHECK_SLACK: f64 = 0.001;

/// How much a planned step's clearance may exceed the previous step's (and
/// the first step's the start's, less the 1 cm margin of
/// [`MpcPlanner::clearance_at`]) [m].
const CLEARANCE_RISE: f64 = 0.015;

impl<M: Dynamics<6, NP>, const NP: usize> MpcPlanner<M, NP> {
    /// Distance fraction for the weight schedules: 0 at the goal, 1 at `far_distance`.
    fn far(&self, x: &SVector<f64, 6>, goal: [f64; 3]) -> f64 {
        ((x[0] - goal[0]).hypot(x[1] - goal[1]) / self.config.far_distance).clamp(0.0, 1.0)
    }

    /// The scheduled cost weights.
    pub fn weights(&self, x: &SVector<f64, 6>, goal: [f64; 3]) -> Weights {
        let s = self.far(x, goal);
        let c = &self.config;
        Weights {
            path_position: c.path_position,
            path_heading: c.path_position * c.path_heading_ratio.at(s),
            terminal_position: c.terminal_position,
            terminal_heading: c.terminal_position * c.terminal_heading_ratio.at(s),
            effort: c.effort,
        }
    }

    fn horizon(&self) -> Horizon {
        Horizon {
            steps: self.config.horizon,
            dt: self.config.dt,
            rate: self.config.object_rate,
            terminal: None,
        }
    }

    /// The object's clearance about its origin.
    ///
    /// The footprint's circumradius keeps every corner off the obstacles,
    /// but it is too conservative near furniture (it puts the walker's task-2
    /// start inside the inflated armchair). So: the circumradius, or as much
    /// of it as the pose has in the planner's own (square-cornered) sense
    /// less 1 cm. Never more than the pose has: a floor above it (half the
    /// larger side, until 2026-12-15) made the rack's task-2 start, 0.30 m
    /// from the armchair's corner, infeasible before the first step, and the
    /// robot stayed put for the whole trial; [`Self::step_clearances`]
    /// raises it again as the object moves away.
    pub fn clearance_at(&self, pose: [f64; 3]) -> f64 {
        (self.scene.clearance([pose[0], pose[1]]) - 0.01).clamp(0.0, self.object.radius)
    }

    /// The clearance of each planned step h = 1 … H: [`Self::clearance_at`]
    /// the start, raised towards what the footprint reaches across any wall
    /// or obstacle face at the step's nominal heading
    /// ([`ObjectGeometry::reach`]) by at most [`CLEARANCE_RISE`] per step.
    /// The first step then asks 5 mm more than the start has: little enough
    /// to stay feasible (the object may move 3 cm a step), and more than
    /// nothing, since a plan replanned every step that may stay where it is
    /// for one step postpones backing off forever. With the start's clearance alone, the
    /// clearance followed the object down 1 cm per step as it neared the
    /// bed, and a walker turned 0.94 rad put a corner into it (task 1 on the
    /// `model` plant with the learned posterior; docs/controller.md).
    pub fn step_clearances(&self, start: [f64; 3], headings: &[f64]) -> Vec<f64> {
        let base = self.clearance_at(start);
        let large = (self.object.radius + REACH_MARGIN).max(base);
        let faces = self.face_normals();
        headings
            .iter()
            .enumerate()
            .map(|(k, &theta)| {
                let reach = faces.iter().map(|n| self.object.reach(theta, *n)).fold(0.0, f64::max);
                let want = (reach + REACH_MARGIN).max(base).min(large);
                want.min(base + CLEARANCE_RISE * (k + 1) as f64)
            })
            .collect()
    }

    /// The footprint's vertices, as the solver takes them.
    fn footprint(&self) -> Vec<[f64; 2]> {
        self.object.footprint.iter().map(|v| [v.x, v.y]).collect()
    }

    /// The margin each planned step h = 1 … H keeps between the footprint
    /// and every face ([`caster_solver::Footprint`]) over the heading band:
    /// [`REACH_MARGIN`], or, when the start keeps less, what it keeps less
    /// 1 cm, rising by [`CLEARANCE_RISE`] a step back to it (the same
    /// ratchet as [`Self::step_clearances`], for the same reasons). Negative
    /// when the start's band reaches over a face: the band is a margin, not
    /// a contact, and the plan has to turn or back out of it.
    /// With `own_faces`, the start's margin is measured as a plan with the
    /// footprint's own faces keeps it ([`Footprint::own_faces`]), which is
    /// more off an obstacle's corner, and the margin rises to
    /// `OWN_FACES_MARGIN` (5 cm).
    pub fn footprint_margins(&self, start: [f64; 3], own_faces: bool) -> Vec<f64> {
        let (vertices, band) = (self.footprint(), self.config.heading_band);
        let has = if own_faces {
            self.scene.footprint_clearance_with_own_faces(start, &vertices, band)
        } else {
            self.scene.footprint_clearance(start, &vertices, band)
        };
        let target = if own_faces { OWN_FACES_MARGIN } else { REACH_MARGIN };
        let base = (has - 0.01).min(target);
        (1..=self.config.horizon)
            .map(|k| (base + CLEARANCE_RISE * k as f64).min(target))
            .collect()
    }

    /// Whether a plan's poses keep the footprint clear of the room as the
    /// exact test sees it at each planned heading (the separation along the
    /// faces of both polygons, [`Scene::footprint_clearance_with_own_faces`]
    /// with no band): every step at least [`PLAN_CHECK_MARGIN`] from it, or
    /// no nearer than the start when the start already is, both less
    /// [`PLAN_CHECK_SLACK`]. A pose without three coordinates fails, and so
    /// does every plan from a start whose gap is not finite (a NaN pose).
    pub fn keeps_clear(&self, start: [f64; 3], states: &[Vec<f64>]) -> bool {
        let vertices = self.footprint();
        let gap = |pose: [f64; 3]| self.scene.footprint_clearance_with_own_faces(pose, &vertices, 0.0);
        let from = gap(start);
        if !from.is_finite() {
            return false;
        }
        let floor = from.min(PLAN_CHECK_MARGIN) - PLAN_CHECK_SLACK;
        states.iter().skip(1).all(|s| match s.as_slice() {
            [x, y, theta, ..] => gap([*x, *y, *theta]) >= floor,
            _ => false,
        })
    }

    /// The walls' and the obstacles' face normals, once per plan.
    fn face_normals(&self) -> Vec<[f64; 2]> {
        let walls = [[1.0, 0.0], [0.0, 1.0]];
        let faces = self
            .scene
            .obstacles
            .iter()
            .filter_map(|o| inflate(o, 0.0).ok())
            .flat_map(|h| h.normals);
        walls.into_iter().chain(faces).collect()
    }

    fn step_config(&self) -> StepConfig {
        StepConfig::new(self.config.dt, 10).unwrap_or(StepConfig::PAPER)
    }

    /// `opt_manipulate` for `leg`, linearized along `states`/`inputs` and
    /// once more along its own plan.
    pub fn manipulate(
        &mut self,
        x: &SVector<f64, 6>,
        goal: [f64; 3],
        leg: usize,
        relative_heading: f64,
        mut states: Vec<SVector<f64, 6>>,
        mut inputs: Vec<Vec2<f64>>,
        passes: usize,
        warm: Option<&WarmStart>,
        disturbance: &SVector<f64, 6>,
        previous_force: Option<[f64; 2]>,
    ) -> Option<Plan> {
        let weights = self.weights(x, goal);
        let horizon = self.horizon();
        let mut plan = None;
        // Each pass after the first is warm-started by the one before: it is
        // linearized along that pass's plan, so its binaries are usually right.
        let mut own_warm: Option<WarmStart> = None;
        for _ in 0..passes.max(1) {
            let warm = own_warm.as_ref().or(warm);
            states[0] = *x;
            let linear = linearize::<M, 6, NP>(
                &states,
                &inputs,
                &self.object.legs[leg],
                &self.params,
                &self.step_config(),
            );
            let mut linear: Vec<LinearStep<6>> = self.log.keep(linear)?;
            for step in &mut linear {
                step.c += disturbance;
            }
            let headings: Vec<f64> = states
                .iter()
                .take(horizon.steps)
                .map(|s| s[2] + relative_heading)
                .collect();
            let box_of = |fraction: f64| ForceLimits {
                headings: headings.clone(),
                axial: fraction * self.robot.axial_force_max,
                lateral: fraction * self.object.lateral_force_max,
            };
            let force = box_of(self.config.force_fraction);
            // Past the first attempt the object is in its margin: brake it
            // with what the grasp holds, not only the everyday share.
            let fallback = box_of(self.config.fallback_force_fraction);
            let nominal_headings: Vec<f64> = (1..=horizon.steps)
                .map(|k| states.get(k).map_or(x[2], |s| s[2]))
                .collect();
            // The nominal headings may turn the object where its turned reach
            // does not fit (the blue chair in task 3's corner, 0.4 m from both
            // the wall and the bedside table): then plan keeping the reach of
            // the heading it has, and turn once out of the corner.
            let held = vec![x[2]; horizon.steps];
            // And when neither keeps every clearance exactly (noise pushed
            // the object into its margin), plan with soft clearances: a plan
            // that backs out of the margin rather than none, which stopped
            // the robot while the object swung on into the furniture.
            let soft = (self.config.clearance_penalty > 0.0).then_some(SoftClearance {
                penalty: self.config.clearance_penalty,
                max_slack: self.config.clearance_slack,
            });
            // Where it can, a plan keeps `preferred_clearance` more than its
            // margin: the same rows, soft down to the margin, so the first two
            // attempts are as feasible as hard margins would be.
            let c = &self.config;
            let preferred =
                (c.preferred_clearance > 0.0 && c.preferred_clearance_penalty > 0.0).then_some(SoftClearance {
                    penalty: c.preferred_clearance_penalty,
                    max_slack: c.preferred_clearance,
                });
            let extra = preferred.map_or(0.0, |p| p.max_slack);
            // The obstacles' faces alone are conservative off their corners;
            // with the footprint's own faces too, only corner to corner
            // (`Footprint::own_faces`), at several times the search's
            // nodes. So they come in only when neither heading has a plan
            // without them: the blue chair turned in task 3's corner, whose
            // reach across the 0.8 m gap beside the bedside table the
            // table's faces alone overstate (docs/controller.md, twenty-sixth
            // pass).
            let own = self.config.footprint_clearance && self.config.own_faces;
            let mut attempts = vec![
                (&nominal_headings, preferred, extra, false, &force),
                (&held, preferred, extra, false, &fallback),
            ];
            if own {
                attempts.push((&nominal_headings, preferred, extra, true, &fallback));
            }
            if soft.is_some() {
                attempts.push((&nominal_headings, soft, 0.0, own, &fallback));
            }
            let mut p = None;
            let vertices = self.footprint();
            // The footprint's margins depend on the start alone, not on the
            // attempt's headings; they are measured as the attempt keeps them,
            // the own faces' only once an attempt takes them (most steps plan
            // by the first).
            let start = [x[0], x[1], x[2]];
            let mut margins: [Option<Vec<f64>>; 2] = [None, None];
            // The first plan that the exact test passed over, kept in case
            // no later attempt has one it passes: it still keeps its rows.
            let mut passed_over = None;
            for (headings, soft_clearance, extra, own_faces, force) in attempts {
                let (step_clearance, footprint) = if self.config.footprint_clearance {
                    let margins =
                        margins[usize::from(own_faces)].get_or_insert_with(|| self.footprint_margins(start, own_faces));
                    let footprint = Footprint {
                        vertices: &vertices,
                        headings,
                        band: self.config.heading_band,
                        own_faces,
                    };
                    (margins.iter().map(|m| m + extra).collect::<Vec<f64>>(), Some(footprint))
                } else {
                    let disk = self.step_clearances(start, headings);
                    (disk.iter().map(|m| m + extra).collect(), None)
                };
                let built = opt_manipulate(&ManipulationProblem {
                    start: *x,
                    goal,
                    linear: &linear,
                    horizon,
                    weights,
                    force: force.clone(),
                    scene: &self.scene,
                    clearance: self.clearance_at([x[0], x[1], x[2]]),
                    step_clearance: Some(&step_clearance),
                    force_rate: self.config.force_rate,
                    previous_force,
                    soft_clearance,
                    footprint,
                });
                let built = self.log.keep(built)?;
                let t = Instant::now();
                let solved = built.solve(self.config.node_solver.solver().as_mut(), &self.settings, warm);
                let solved = self.log.keep(solved)?;
                self.log.record(&solved, warm.is_some(), t.elapsed());
                self.last_built = Some(built);
                if solved.status == Status::Infeasible {
                    p = Some(solved);
                    continue;
                }
                // A search stopped by a limit without a plan ends the
                // attempts, as before the check; only a plan is checked.
                if solved.status.has_plan() && !self.keeps_clear(start, &solved.states) {
                    if passed_over.is_none() {
                        // Exported with the plan it made, should it be used.
                        passed_over = Some((solved, self.last_built.take()));
                    }
                    continue;
                }
                p = Some(solved);
                break;
            }
            if p.as_ref().is_none_or(|q| !q.status.has_plan())
                && let Some((q, built)) = passed_over
            {
                p = Some(q);
                self.last_built = built;
            }
            let p = p?;
            if p.states.is_empty() {
                return Some(p);
            }
            states = p.states.iter().map(|s| SVector::from_column_slice(s)).collect();
            inputs = p.inputs.iter().map(|u| Vec2::new(u[0], u[1])).collect();
            own_warm = Some(WarmStart {
                binaries: p.binaries.iter().copied().collect(),
            });
            plan = Some(p);
        }
        plan
    }

    /// The nominal trajectory from `x` to `goal` as model states.
    pub fn nominal(&mut self, x: &SVector<f64, 6>, goal: [f64; 3]) -> Option<Vec<SVector<f64, 6>>> {
        self.nominal_with_sides(x, goal).map(|(states, _)| states)
    }

    /// [`Self::nominal`] with the obstacle sides it took, a warm start for
    /// the manipulation problems linearized along it (their binaries have
    /// the same meaning: step, obstacle, side).
    fn nominal_with_sides(&mut self, x: &SVector<f64, 6>, goal: [f64; 3]) -> Option<(Vec<SVector<f64, 6>>, WarmStart)> {
        let horizon = self.horizon();
        let weights = self.weights(x, goal);
        let built = nominal_traj(
            [x[0], x[1], x[2]],
            goal,
            &horizon,
            &weights,
            &self.scene,
            self.clearance_at([x[0], x[1], x[2]]),
        );
        let built = self.log.keep(built)?;
        let t = Instant::now();
        let plan = built.solve(self.config.node_solver.solver().as_mut(), &self.settings, None);
        let plan = self.log.keep(plan)?;
        self.log.record(&plan, false, t.elapsed());
        if plan.states.is_empty() {
            return None;
        }
        let mut states = nominal_states::<6>(&plan.poses(), horizon.dt);
        states[0] = *x;
        let sides = WarmStart {
            binaries: plan.binaries.iter().copied().collect(),
        };
        Some((states, sides))
    }

    /// Simulates the plan with the robot steering its gripper along the
    /// planned leg positions, and counts how often `check_limits` would send
    /// it to reposition (each time resetting to the best grasp).
    pub fn count_repositions(&self, plan: &Plan, leg: usize, relative_heading: f64) -> usize {
        let Some(first) = plan.states.first() else { return 0 };
        let pose0 = [first[0], first[1], first[2]];
        let mut robot = self.object_grasp_pose(pose0, leg, relative_heading);
        let mut count = 0;
        for s in plan.states.iter().skip(1) {
            let object = [s[0], s[1], s[2]];
            let target = to_world(object, self.object.legs[leg]);
            let cmd = steer_gripper(&self.robot, robot, target, self.config.dt);
            robot = self.robot.step(robot, cmd.v, cmd.omega, self.config.dt);
            if self.object.out_of_limits(
                object,
                robot,
                leg,
                &self.robot,
                self.config.stuck_margin,
                self.config.max_grasp_angle,
            ) {
                count += 1;
                robot = self.object_grasp_pose(object, leg, relative_heading);
            }
        }
        count
    }

    /// Whether the robot's body, grown by `stand_margin`, is clear of the room at `pose`.
    pub fn can_stand(&self, pose: [f64; 3]) -> bool {
        clear_of(&self.scene, pose, self.robot.body_radius + self.config.stand_margin)
    }

    /// The robot pose holding `leg` with the given heading relative to the object.
    pub fn object_grasp_pose(&self, object: [f64; 3], leg: usize, relative_heading: f64) -> [f64; 3] {
        self.object
            .grasp_pose(object, leg, object[2] + relative_heading, &self.robot, 0.0)
    }

    /// Algorithm 1: every graspable leg's plan and costs (but `exclude`'s),
    /// and the cheapest.
    pub fn opt(
        &mut self,
        x: &SVector<f64, 6>,
        goal: [f64; 3],
        robot_pose: [f64; 3],
        current: Option<usize>,
        exclude: Option<usize>,
    ) -> Option<Choice> {
        self.costs.clear();
        // While the object stands still (the robot driving to a grasp) only
        // the motion costs change, so the manipulation plans are kept: near
        // furniture they were most of a trial's planning time.
        let still = |v: &SVector<f64, 6>| v[3].hypot(v[4]) < STILL_SPEED && v[5].abs() < STILL_SPEED;
        let reuse = self.cache.as_ref().is_some_and(|c| {
            c.goal == goal
                && still(x)
                && still(&c.x)
                && (c.x[0] - x[0]).hypot(c.x[1] - x[1]) < CACHE_POSITION
                && caster_model::wrap_angle(c.x[2] - x[2]).abs() < CACHE_HEADING
        });
        if !reuse {
            self.cache = Some(OptCache {
                x: *x,
                goal,
                nominal: None,
                plans: Vec::new(),
            });
        }
        let cache_x = self.cache.as_ref().map_or(*x, |c| c.x);
        let s = self.far(&cache_x, goal);
        // Each leg's motion and grasp costs first: they need no plan.
        let mut legs = Vec::new();
        for leg in 0..self.object.legs.len() {
            if !self.object.graspable[leg] || exclude == Some(leg) {
                continue;
            }
            let x = &cache_x;
            let relative = self.object.approach(leg);
            let grasp_pose = self.object_grasp_pose([x[0], x[1], x[2]], leg, relative);
            // A grasp the robot's body cannot stand at is no grasp, and its
            // plan is not worth solving (near furniture, most of opt's time).
            let reachable = can_grasp(
                &self.object,
                &self.robot,
                &self.scene,
                &self.config,
                [x[0], x[1], x[2]],
                leg,
            );
            let motion = if current == Some(leg) {
                0.0
            } else if !reachable {
                f64::INFINITY
            } else {
                let d = (robot_pose[0] - grasp_pose[0]).hypot(robot_pose[1] - grasp_pose[1]);
                self.config.motion_cost_per_metre * d
            };
            let grasp = if current == Some(leg) {
                0.0
            } else {
                self.config.regrasp_cost.at(s)
            };
            legs.push((leg, relative, motion, grasp));
        }
        // The cheapest to reach first, so that a leg whose motion and grasp
        // alone cost more than a total already found need not be planned: its
        // manipulation objective (squares and penalties) is never below zero,
        // so it cannot win, and skipping it changes no choice. A third of
        // Algorithm 1's time went to such legs (docs/controller.md).
        let mut order: Vec<usize> = (0..legs.len()).collect();
        order.sort_by(|&a, &b| (legs[a].2 + legs[a].3).total_cmp(&(legs[b].2 + legs[b].3)));
        let mut best_total = f64::INFINITY;
        let mut costs = Vec::with_capacity(legs.len());
        let mut plans = Vec::with_capacity(legs.len());
        for k in order {
            let (leg, relative, motion, grasp) = legs[k];
            let x = &cache_x;
            let solve = motion.is_finite() && motion + grasp <= best_total;
            let plan = if solve {
                let cached = self
                    .cache
                    .as_ref()
                    .and_then(|c| c.plans.iter().find(|(l, _)| *l == leg))
                    .map(|(_, p)| p.clone());
                match cached {
                    Some(p) => p,
                    None => {
                        // The nominal path does not depend on the leg: solved once.
                        let nominal = match self.cache.as_ref().and_then(|c| c.nominal.clone()) {
                            Some(n) => n,
                            None => {
                                let n = self.nominal_with_sides(x, goal)?;
                                if let Some(c) = self.cache.as_mut() {
                                    c.nominal = Some(n.clone());
                                }
                                n
                            }
                        };
                        let inputs = vec![Vec2::zeros(); self.config.horizon];
                        let p = self.manipulate(
                            x,
                            goal,
                            leg,
                            relative,
                            nominal.0,
                            inputs,
                            2,
                            Some(&nominal.1),
                            &SVector::zeros(),
                            None,
                        );
                        if let Some(c) = self.cache.as_mut() {
                            c.plans.push((leg, p.clone()));
                        }
                        p
                    }
                }
            } else {
                None
            };
            let (manipulation, status) = match &plan {
                Some(p) if !p.states.is_empty() => (p.objective, Some(p.status)),
                Some(p) => (f64::INFINITY, Some(p.status)),
                None if solve => (f64::INFINITY, Some(Status::NumericalFailure)),
                None => (f64::INFINITY, None),
            };
            let reposition = plan.as_ref().filter(|p| !p.states.is_empty()).map_or(0.0, |p| {
                self.count_repositions(p, leg, relative) as f64 * self.config.reposition_cost
            });
            let c = LegCosts {
                leg,
                manipulation,
                motion,
                reposition,
                grasp,
                status,
            };
            if c.total() < best_total {
                best_total = c.total();
            }
            costs.push(c);
            plans.push((leg, relative, plan));
        }
        // In leg order again, so that a tie goes to the lower leg as before.
        costs.sort_by_key(|c| c.leg);
        self.costs = costs.clone();
        let best = select(&costs)?;
        let (_, relative_heading, plan) = plans.into_iter().find(|(l, _, _)| *l == best)?;
        Some(Choice {
            leg: best,
            plan: plan?,
            relative_heading,
            costs,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::tests::robot;
    use caster_solver::Bounds;

    /// A one-leg object at (2, 2): the leg 0.3 m along the object's x axis
    /// from the centre of mass.
    fn stick() -> ObjectGeometry {
        let bar = vec![
            Vec2::new(-0.35, -0.05),
            Vec2::new(0.35, -0.05),
            Vec2::new(0.35, 0.05),
            Vec2::new(-0.35, 0.05),
        ];
        ObjectGeometry {
            legs: vec![Vec2::new(0.3, 0.0)],
            graspable: vec![true],
            leg_radius: vec![0.02],
            com: Vec2::zeros(),
            radius: 0.36,
            footprint: bar,
            lateral_force_max: 3.0,
        }
    }

    fn room(x_hi: f64, y_hi: f64) -> Scene {
        Scene {
            walls: Bounds {
                x_lo: 0.0,
                x_hi,
                y_lo: 0.0,
                y_hi,
            },
            obstacles: Vec::new(),
        }
    }

    fn planner(scene: Scene) -> MpcPlanner<caster_model::PointMassWheel, 7> {
        MpcPlanner {
            config: ControllerConfig::default(),
            robot: robot(),
            object: stick(),
            params: caster_model::PointMassWheelParams {
                m: 2.5,
                inertia: 0.2,
                x_c: 0.0,
                y_c: 0.0,
                mu_x: 40.0,
                mu_y: 4.0,
                theta_mu: 0.0,
            },
            scene,
            settings: BnbSettings::new(),
            costs: Vec::new(),
            log: SolveLog::default(),
            last_built: None,
            cache: None,
        }
    }

    #[test]
    fn a_plan_is_checked_against_the_exact_gap_at_each_planned_heading() {
        // The 0.7 m × 0.1 m stick lies along a wall at y = 0, its long
        // side 5 cm from it.
        let p = planner(room(4.0, 4.0));
        let start = [2.0, 0.10, 0.0];
        let plan = |poses: &[[f64; 3]]| -> Vec<Vec<f64>> {
            std::iter::once(start)
                .chain(poses.iter().copied())
                .map(|q| vec![q[0], q[1], q[2], 0.0, 0.0, 0.0])
                .collect()
        };
        // Sliding 3.05 cm nearer leaves 1.95 cm: within the 1 mm slack of
        // the 2 cm, clear; 3.15 cm nearer leaves 1.85 cm: not.
        assert!(p.keeps_clear(start, &plan(&[[2.0, 0.085, 0.0], [2.0, 0.0695, 0.0]])));
        assert!(!p.keeps_clear(start, &plan(&[[2.0, 0.085, 0.0], [2.0, 0.0685, 0.0]])));
        // 4.5 cm nearer at the second step leaves 5 mm, 1.5 cm short.
        assert!(!p.keeps_clear(start, &plan(&[[2.0, 0.085, 0.0], [2.0, 0.055, 0.0]])));
        // Turned 0.1 rad where it stands, a corner swings down by
        // 0.35 sin 0.1 − 0.05 (1 − cos 0.1) = 3.5 cm, to 1.5 cm of the
        // wall, though the centre does not move; turned 0.05 rad, to 3.3 cm.
        assert!(!p.keeps_clear(start, &plan(&[[2.0, 0.10, 0.1]])));
        assert!(p.keeps_clear(start, &plan(&[[2.0, 0.10, 0.05]])));
        // From a start 1 cm from the wall, holding it there passes (within
        // the 1 mm slack); 5 mm nearer does not.
        let near = [2.0, 0.06, 0.0];
        let held = vec![vec![2.0, 0.06, 0.0], vec![2.0, 0.0595, 0.0]];
        assert!(p.keeps_clear(near, &held));
        let closer = vec![vec![2.0, 0.06, 0.0], vec![2.0, 0.055, 0.0]];
        assert!(!p.keeps_clear(near, &closer));
        // A step without a heading fails rather than passes, and so does
        // every plan from a NaN start.
        assert!(!p.keeps_clear(start, &[vec![2.0, 0.10, 0.0], vec![2.0, 0.10]]));
        assert!(!p.keeps_clear([f64::NAN, 0.10, 0.0], &plan(&[[2.0, 0.10, 0.0]])));
    }

    #[test]
    fn the_plan_check_separates_by_the_footprints_own_faces_too() {
        // A table over [3, 3.5]²; the stick turned 45°, its end face towards
        // the table's corner, centred at (2.71, 2.71). Its end corners reach
        // x, y = 2.71 + 0.4/√2 = 2.993: the table's faces alone separate it
        // by 7 mm. Its own end face, at 2.71 √2 + 0.35 along the diagonal,
        // lies 3 √2 − 2.71 √2 − 0.35 = 6.0 cm short of the corner: clear of
        // the 2 cm.
        let table = caster_solver::Obstacle::from_points("table", &[[3.0, 3.0], [3.5, 3.0], [3.5, 3.5], [3.0, 3.5]])
            .expect("a square");
        let mut scene = room(5.0, 5.0);
        scene.obstacles.push(table);
        let p = planner(scene);
        let quarter = std::f64::consts::FRAC_PI_4;
        let (start, at) = ([2.0, 2.0, quarter], [2.71, 2.71, quarter]);
        let by_table = p.scene.footprint_clearance(at, &p.footprint(), 0.0);
        assert!((by_table - 0.0072).abs() < 1e-3, "{by_table}");
        let plan = |q: [f64; 3]| vec![vec![start[0], start[1], start[2]], vec![q[0], q[1], q[2]]];
        assert!(p.keeps_clear(start, &plan(at)));
        // 3 cm further along the diagonal the end face is 1.8 cm short.
        assert!(!p.keeps_clear(start, &plan([2.74, 2.74, quarter])));
    }

    #[test]
    fn a_leg_can_be_taken_only_where_the_body_fits_behind_it_at_the_pre_grasp_pose() {
        let (g, r, c) = (stick(), robot(), ControllerConfig::default());
        // Facing the centre of mass from outside, the body's centre stands
        // at the leg plus the gripper offset plus the pre-grasp distance:
        // x = 2.3 + 0.25 + 0.12, and needs the body radius and the stand
        // margin beyond it, up to x = 2.89.
        let need = 2.3 + r.gripper_offset + c.pre_grasp_distance + r.body_radius + c.stand_margin;
        assert!((need - 2.89).abs() < 1e-12);
        assert!(can_grasp(&g, &r, &room(need + 0.01, 5.0), &c, [2.0, 2.0, 0.0], 0));
        assert!(!can_grasp(&g, &r, &room(need - 0.01, 5.0), &c, [2.0, 2.0, 0.0], 0));
        // Turned a quarter, the leg points at +y: the x wall no longer matters.
        let turned = [2.0, 2.0, std::f64::consts::FRAC_PI_2];
        assert!(can_grasp(&g, &r, &room(need - 0.01, need + 0.01), &c, turned, 0));
        assert!(!can_grasp(&g, &r, &room(5.0, need - 0.01), &c, turned, 0));
        // The grasp pose alone would fit there; it is the pre-grasp that does not.
        let at_grasp = ControllerConfig {
            pre_grasp_distance: 1e-9,
            ..c.clone()
        };
        assert!(can_grasp(
            &g,
            &r,
            &room(need - 0.01, 5.0),
            &at_grasp,
            [2.0, 2.0, 0.0],
            0
        ));
    }
}
