//! The paper's three planning problems as MIQPs: `opt_manipulate` (object states and force under the
//! linearized dynamics), `opt_motion` (the robot to a grasp pose, with the curvature disjunction),
//! and `nominal_traj` (the object's path without dynamics).

use crate::bnb::{self, BnbSettings, Stats, Status};
use crate::error::SolverError;
use crate::miqp::{Miqp, Sense};
use crate::node::NodeSolver;
use crate::obstacles::{Bounds, HalfSpaces, Obstacle, Presolve, SideKey, WALL_NORMALS, add_outside, inflate};
use caster_model::{Create2, LinearStep, MAX_COORDINATE, wrap_angle};
use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::DualSVec64;
use std::collections::{BTreeMap, HashMap};

/// The paper's cost weights: ω1 on the path length, ω2 on the terminal
/// error, each split into position and heading so the controller can
/// schedule heading weight up near the goal; plus a small force effort.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weights {
    /// ω1 on ‖Δ(x, y)‖² per step.
    pub path_position: f64,
    /// ω1 on (Δθ)² per step.
    pub path_heading: f64,
    /// ω2 on ‖(x, y)_H − goal‖².
    pub terminal_position: f64,
    /// ω2 on (θ_H − θ_goal)².
    pub terminal_heading: f64,
    /// On ‖u‖² per step; keeps the force unique when the path alone does
    /// not fix it (not in the paper; 0 disables it).
    pub effort: f64,
}

impl Weights {
    fn check(&self) -> Result<(), SolverError> {
        for (name, w) in [
            ("path_position", self.path_position),
            ("path_heading", self.path_heading),
            ("terminal_position", self.terminal_position),
            ("terminal_heading", self.terminal_heading),
            ("effort", self.effort),
        ] {
            if !(w.is_finite() && w >= 0.0) {
                return Err(SolverError::Mpc {
                    field: "weights",
                    reason: format!("{name} = {w} must be finite and ≥ 0"),
                });
            }
        }
        Ok(())
    }
}

/// The room as the planner sees it: walls and convex obstacles.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The walls' inner faces.
    pub walls: Bounds,
    /// Obstacles.
    pub obstacles: Vec<Obstacle>,
}

impl Scene {
    /// The largest clearance a body at `p` has in the planner's sense: the
    /// least of its distance inside the walls and its [`Obstacle::separation`]
    /// from every obstacle. A plan starting at `p` with a larger clearance is
    /// infeasible at its first step.
    pub fn clearance(&self, p: [f64; 2]) -> f64 {
        self.obstacles
            .iter()
            .map(|o| o.separation(p))
            .fold(self.walls.inner_distance(p), f64::min)
    }

    /// The largest margin a footprint (`vertices` in the body frame) at
    /// `pose` keeps in the sense of [`Footprint`]: the least over the walls
    /// of the nearest vertex's distance inside, and over the obstacles of
    /// the best face's margin (max over faces of n·p − b − extent). Positive
    /// means no vertex is inside the walls' complement and no obstacle face
    /// has the footprint on its inner side; a separating line exists. At
    /// most the polygons' true distance. With `band` > 0, the least of it
    /// over headings within `band` of `pose`'s (at most; the extents are
    /// maximised face by face). No vertices, or a NaN or infinite vertex,
    /// pose or band, gives −∞: treated as touching, so a guard that compares
    /// it stops rather than drives on (max over an empty or NaN list of
    /// extents would have read as infinitely clear).
    pub fn footprint_clearance(&self, pose: [f64; 3], vertices: &[[f64; 2]], band: f64) -> f64 {
        self.footprint_margin(pose, vertices, band, false)
    }

    /// [`Scene::footprint_clearance`] with the footprint's own faces among
    /// the separating lines too, as a plan with [`Footprint::own_faces`]
    /// keeps it: at least `footprint_clearance`, and still at most the true
    /// distance. At `band` 0 it is, for each convex obstacle, the polygons'
    /// largest gap along a face normal of either, so positive exactly when
    /// they do not touch.
    pub fn footprint_clearance_with_own_faces(&self, pose: [f64; 3], vertices: &[[f64; 2]], band: f64) -> f64 {
        self.footprint_margin(pose, vertices, band, true)
    }

    fn footprint_margin(&self, pose: [f64; 3], vertices: &[[f64; 2]], band: f64, own_faces: bool) -> f64 {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if vertices.is_empty() || !vertices.iter().all(|v| finite(v)) || !finite(&pose) || !finite(&[band]) {
            return f64::NEG_INFINITY;
        }
        let p = [pose[0], pose[1]];
        let margin = |(n, d): ([f64; 2], f64)| d - extent(vertices, pose[2], band, n);
        let walls = WALL_NORMALS.into_iter().zip(self.walls.face_distances(p)).map(margin);
        let own = own_faces.then(|| OwnFaces::new(vertices, band));
        let obstacles = self.obstacles.iter().map(|o| {
            let by_own = own
                .iter()
                .flat_map(|own| own.against(pose[2], o))
                .map(|(n, b)| n[0] * p[0] + n[1] * p[1] - b);
            o.faces(p).map(margin).chain(by_own).fold(f64::NEG_INFINITY, f64::max)
        });
        walls.chain(obstacles).fold(f64::INFINITY, f64::min)
    }

    /// The Euclidean distance from `p` to the nearest wall or obstacle
    /// (negative inside one): at least [`Scene::clearance`], more near an
    /// obstacle's corner.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        self.obstacles
            .iter()
            .map(|o| o.distance(p))
            .fold(self.walls.inner_distance(p), f64::min)
    }
}

/// Clearance kept softly: at every step h ≥ 1 a slack s_h ∈ [0, `max_slack`]
/// by which the planned origin may come nearer the walls and obstacles than
/// its clearance, paid `penalty` per metre in the objective. An exact
/// penalty: with `penalty` above the hard problem's multipliers the plan is
/// the hard one whenever that is feasible, and when it is not (noise pushed
/// the object into its margin) there is still a plan, the one that gets out
/// of the margin soonest, instead of none.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoftClearance {
    /// Cost per metre of slack per step.
    pub penalty: f64,
    /// The most slack a step may take [m].
    pub max_slack: f64,
}

impl SoftClearance {
    fn check(&self) -> Result<(), SolverError> {
        if !(self.penalty.is_finite() && self.penalty > 0.0) {
            return Err(SolverError::Mpc {
                field: "soft_clearance.penalty",
                reason: format!("{} must be finite and > 0", self.penalty),
            });
        }
        if !(self.max_slack.is_finite() && self.max_slack >= 0.0) {
            return Err(SolverError::Mpc {
                field: "soft_clearance.max_slack",
                reason: format!("{} must be finite and ≥ 0", self.max_slack),
            });
        }
        Ok(())
    }
}

/// The planned body's footprint, for clearances kept face by face: a
/// step's clearance is then the margin between each wall or obstacle face
/// and the footprint turned to that step's heading, not a disk about the
/// origin. The footprint reaches max over vertices c of −n·R(θ)c towards a
/// face with outward normal n, so keeping the origin that much (plus the
/// margin) outside the face's line keeps every vertex outside it. A long
/// object beside a wall then needs only its half-width, not its
/// circumradius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Footprint<'a> {
    /// Vertices in the body frame [m].
    pub vertices: &'a [[f64; 2]],
    /// The heading each step h = 1 … H is taken at (one value: every step)
    /// [rad]; the nominal trajectory's, which the plan follows closely.
    pub headings: &'a [f64],
    /// Each step's extent is the most over headings within this of its
    /// heading [rad, ≥ 0]: a margin for the plan turning off the nominal
    /// headings, and the true object off the plan.
    pub band: f64,
    /// Also separate the footprint from each obstacle by the footprint's own
    /// faces, not only the obstacle's. For convex polygons at the step's
    /// heading the test is then exact at a zero margin (the polygons are
    /// apart iff a face of one separates them), and with a margin it is
    /// conservative only corner to corner; the obstacle's faces alone are
    /// conservative off all its corners. Up to one binary more per face and
    /// (step, obstacle) pair near a corner, and a weaker relaxation: the
    /// search takes several times the nodes.
    pub own_faces: bool,
}

impl Footprint<'_> {
    fn check(&self, steps: usize) -> Result<(), SolverError> {
        if !(self.band.is_finite() && self.band >= 0.0) {
            return Err(SolverError::Mpc {
                field: "footprint.band",
                reason: format!("{} must be finite and ≥ 0", self.band),
            });
        }
        if self.vertices.is_empty() || !self.vertices.iter().flatten().all(|v| v.is_finite()) {
            return Err(SolverError::Mpc {
                field: "footprint.vertices",
                reason: "need at least one vertex, all finite".into(),
            });
        }
        if !(self.headings.len() == 1 || self.headings.len() == steps) || !self.headings.iter().all(|h| h.is_finite()) {
            return Err(SolverError::Mpc {
                field: "footprint.headings",
                reason: format!(
                    "{} values: give one finite heading, or one per step ({steps})",
                    self.headings.len()
                ),
            });
        }
        Ok(())
    }

    /// How far the footprint at step `h` ≥ 1 reaches towards a face with
    /// outward unit normal `n`: max over vertices c and headings θ within
    /// the band of θ_h of −n·R(θ)c. With no headings, the most over every
    /// heading (the footprint's reach turned any way).
    pub fn extent(&self, h: usize, n: [f64; 2]) -> f64 {
        if self.headings.is_empty() {
            return extent(self.vertices, 0.0, std::f64::consts::PI, n);
        }
        extent(self.vertices, self.heading(h), self.band, n)
    }

    /// The heading step h ≥ 1 is taken at.
    fn heading(&self, h: usize) -> f64 {
        self.headings[(h.max(1) - 1).min(self.headings.len() - 1)]
    }

    /// The sines and cosines of the ends of step h's heading band.
    fn band_ends(&self, h: usize) -> BandEnds {
        band_ends(self.heading(h), self.band)
    }
}

/// sin and cos of θ − band and θ + band.
type BandEnds = [(f64, f64); 2];

fn band_ends(theta: f64, band: f64) -> BandEnds {
    [(theta - band).sin_cos(), (theta + band).sin_cos()]
}

/// The part of [`extent`] for one face normal that no heading changes:
/// each vertex c with the angle φ and length r of its term's (A, B) =
/// (−n·c, n×c). A plan's build takes the extent of every face at every
/// step, so these are computed once per face and build, not at every step
/// (the extent was 4.5 % of a trial; docs/PERFORMANCE.md).
#[derive(Clone, Debug)]
pub(crate) struct FaceReach {
    n: [f64; 2],
    terms: Vec<([f64; 2], f64, f64)>,
}

impl FaceReach {
    pub(crate) fn new(vertices: &[[f64; 2]], n: [f64; 2]) -> Self {
        let terms = vertices
            .iter()
            .map(|v| {
                let (a, b) = (-(n[0] * v[0] + n[1] * v[1]), n[0] * v[1] - n[1] * v[0]);
                (*v, b.atan2(a), a.hypot(b))
            })
            .collect();
        FaceReach { n, terms }
    }

    /// [`extent`] at `theta`, with `ends` its band's.
    fn at(&self, theta: f64, band: f64, ends: &BandEnds) -> f64 {
        let n = self.n;
        let at = |(s, c): (f64, f64), v: &[f64; 2]| -(n[0] * (c * v[0] - s * v[1]) + n[1] * (s * v[0] + c * v[1]));
        self.terms
            .iter()
            .map(|(v, phi, r)| {
                if wrap_angle(phi - theta).abs() <= band {
                    *r
                } else {
                    at(ends[0], v).max(at(ends[1], v))
                }
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// [`Footprint::extent`] at step h, with `ends` its band's.
    fn at_step(&self, f: &Footprint, h: usize, ends: &BandEnds) -> f64 {
        self.at(f.heading(h), f.band, ends)
    }
}

/// max over `vertices` c and θ ∈ [theta − band, theta + band] of −n·R(θ)c.
/// Each vertex's term is A cos θ + B sin θ = r cos(θ − φ): its most is r if
/// φ lies in the band, else at an end of it.
pub(crate) fn extent(vertices: &[[f64; 2]], theta: f64, band: f64, n: [f64; 2]) -> f64 {
    FaceReach::new(vertices, n).at(theta, band, &band_ends(theta, band))
}

/// The footprint's own faces as separating directions. For two convex
/// polygons at fixed headings, a separating line exists iff one exists
/// along a face normal of either, so the obstacle's faces alone are
/// conservative off its corners: a footprint turned beside a corner is
/// separated only by one of its own faces. For each footprint edge, its
/// body-frame normal ñ pointing away from the vertices' mean, and the most
/// the footprint reaches along ñ over the band, max over |φ| ≤ band and
/// vertices c of ñ·R(φ)c. The reach does not depend on the heading θ it is
/// taken at: ñ turns with the body, R(θ)ñ · R(θ + φ)c = ñ · R(φ)c.
#[derive(Clone, Debug)]
pub(crate) struct OwnFaces {
    faces: Vec<([f64; 2], f64)>,
}

impl OwnFaces {
    pub(crate) fn new(vertices: &[[f64; 2]], band: f64) -> Self {
        let n = vertices.len() as f64;
        let mean = vertices
            .iter()
            .fold([0.0, 0.0], |m, v| [m[0] + v[0] / n, m[1] + v[1] / n]);
        let ends = band_ends(0.0, band);
        let faces = (0..vertices.len())
            .filter_map(|i| {
                let (a, b) = (vertices[i], vertices[(i + 1) % vertices.len()]);
                let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                let len = ex.hypot(ey);
                if len.is_nan() || len <= 1e-9 {
                    return None;
                }
                let mut normal = [ey / len, -ex / len];
                if normal[0] * (a[0] - mean[0]) + normal[1] * (a[1] - mean[1]) < 0.0 {
                    normal = [-normal[0], -normal[1]];
                }
                // FaceReach measures along −n.
                let reach = FaceReach::new(vertices, [-normal[0], -normal[1]]).at(0.0, band, &ends);
                Some((normal, reach))
            })
            .collect();
        OwnFaces { faces }
    }

    /// Each face at heading `theta` against `obstacle`, as a half-plane
    /// n·p ≥ b that keeps the footprint at origin p (turned within the
    /// band) on the near side of the face's line and the obstacle beyond
    /// it: n = −R(θ)ñ, b = max over the obstacle's vertices v of n·v plus
    /// the reach. Without a clearance; add it to b.
    pub(crate) fn against<'a>(
        &'a self,
        theta: f64,
        obstacle: &'a Obstacle,
    ) -> impl Iterator<Item = ([f64; 2], f64)> + 'a {
        let (s, c) = theta.sin_cos();
        self.faces.iter().map(move |(m, reach)| {
            let n = [-(c * m[0] - s * m[1]), -(s * m[0] + c * m[1])];
            let far = obstacle
                .shape
                .points()
                .iter()
                .map(|v| n[0] * v.x + n[1] * v.y)
                .fold(f64::NEG_INFINITY, f64::max);
            (n, far + reach)
        })
    }

    pub(crate) fn len(&self) -> usize {
        self.faces.len()
    }
}

/// Horizon, step and the pose-rate limits ξ̇_max = (ẋ, ẏ, θ̇) of the planned body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Horizon {
    /// Steps H.
    pub steps: usize,
    /// dT [s].
    pub dt: f64,
    /// |Δξ / dT| ≤ rate, per component.
    pub rate: [f64; 3],
    /// If set, the final pose must lie within these half-widths (x, y, θ) of
    /// the goal: a hard terminal set, for the last approach.
    pub terminal: Option<[f64; 3]>,
}

/// The most steps a [`Horizon`] may have: 20 s at a 0.1 s period. The
/// condensed Hessian is dense in the horizon's inputs, so its memory grows
/// as the square of the steps (5000 asked for 33 GB). This is a bound on
/// what may be built, not a practical horizon: every step near an obstacle
/// adds binaries, and the search grows steeply with them (the `mpc_step`
/// bench's growth with H, docs/PERFORMANCE.md). The controller plans 15
/// steps; for long horizons round furniture, expect the node or time limit
/// to end the search ([`Status::Feasible`], [`Status::NodeLimit`],
/// [`Status::TimeLimit`]).
pub const MAX_HORIZON_STEPS: usize = 200;

impl Horizon {
    fn check(&self) -> Result<(), SolverError> {
        if !(1..=MAX_HORIZON_STEPS).contains(&self.steps) {
            return Err(SolverError::Mpc {
                field: "horizon.steps",
                reason: format!("{} must be from 1 to {MAX_HORIZON_STEPS}", self.steps),
            });
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(SolverError::Mpc {
                field: "horizon.dt",
                reason: format!("{} must be positive", self.dt),
            });
        }
        if !self.rate.iter().all(|r| r.is_finite() && *r > 0.0) {
            return Err(SolverError::Mpc {
                field: "horizon.rate",
                reason: format!("{:?} must be positive", self.rate),
            });
        }
        if let Some(t) = self.terminal
            && !t.iter().all(|r| r.is_finite() && *r >= 0.0)
        {
            return Err(SolverError::Mpc {
                field: "horizon.terminal",
                reason: format!("{t:?} must be finite and ≥ 0"),
            });
        }
        Ok(())
    }
}

/// Gripper force limits, as a box in the gripper frame for the robot
/// heading at each step: |u·e| ≤ axial, |u·n| ≤ lateral. A box is linear, so
/// the relaxations stay QPs.
#[derive(Clone, Debug, PartialEq)]
pub struct ForceLimits {
    /// Robot heading at each step (one value: the same for all steps) [rad].
    pub headings: Vec<f64>,
    /// Push/pull limit [N].
    pub axial: f64,
    /// Sideways limit [N].
    pub lateral: f64,
}

/// A solved plan.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// How the search ended.
    pub status: Status,
    /// Objective of the plan.
    pub objective: f64,
    /// States x_0..x_H (empty without a plan).
    pub states: Vec<Vec<f64>>,
    /// Inputs u_0..u_{H−1}: forces (F_x, F_y) or robot commands (v, ω).
    pub inputs: Vec<[f64; 2]>,
    /// Value of every obstacle binary, by meaning.
    pub binaries: Vec<(SideKey, bool)>,
    /// Branch-and-bound statistics.
    pub stats: Stats,
    /// What presolve removed.
    pub presolve: Presolve,
    /// The most clearance slack any step took [m] (0 for hard clearances).
    pub clearance_slack: f64,
}

impl Plan {
    /// The binaries shifted one step earlier, as the next step's warm start.
    pub fn shifted(&self) -> WarmStart {
        let mut map = HashMap::new();
        for (k, v) in &self.binaries {
            if k.step >= 1 {
                map.insert(SideKey { step: k.step - 1, ..*k }, *v);
            }
            // The last step repeats its own value.
            map.entry(*k).or_insert(*v);
        }
        WarmStart { binaries: map }
    }

    /// The planned poses (x, y, θ).
    pub fn poses(&self) -> Vec<[f64; 3]> {
        self.states.iter().map(|s| [s[0], s[1], s[2]]).collect()
    }
}

/// Binary values to try first.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WarmStart {
    /// Obstacle binaries by meaning.
    pub binaries: HashMap<SideKey, bool>,
}

/// A MIQP with the variable map needed to read a plan back.
#[derive(Clone, Debug)]
pub struct Built {
    /// The problem.
    pub miqp: Miqp,
    x: Vec<Vec<usize>>,
    u: Vec<[usize; 2]>,
    keys: Vec<(SideKey, usize)>,
    /// Each key's side as a half-plane n·p ≥ b, as its step keeps it.
    sides: Vec<([f64; 2], f64)>,
    slack: Vec<usize>,
    /// What presolve removed.
    pub presolve: Presolve,
}

/// How far inside a side a position may be and still count as keeping it
/// (a route along a side or through a corner) [m].
const ROUTE_GRAZE: f64 = 1e-6;

impl Built {
    /// The obstacle sides a planned position path keeps, as a warm start:
    /// at each step, for each obstacle, the side the step's position is
    /// farthest outside of. `positions[h]` is step h's (x, y); steps past
    /// its end take its last. A step whose position is inside an obstacle
    /// takes the sides of the latest earlier position that is not: a route
    /// to a goal inside an obstacle's margin (a grasp pose beside a leg)
    /// enters it on its last leg, and the plan stops where it enters. A
    /// route that keeps the clearances ([`Scene::route`] sampled at the
    /// horizon's steps) then gives the sides of a feasible plan, which
    /// branch and bound completes in one relaxation as its first incumbent.
    pub fn warm_start_along(&self, positions: &[[f64; 2]]) -> WarmStart {
        let Some(last) = positions.last() else {
            return WarmStart::default();
        };
        let outside = |k: usize, p: &[f64; 2]| {
            let (n, b) = self.sides[k];
            n[0] * p[0] + n[1] * p[1] - b
        };
        let mut by_step: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for (k, (key, _)) in self.keys.iter().enumerate() {
            by_step.entry(key.step).or_default().push(k);
        }
        let mut binaries = HashMap::new();
        let mut held: Option<[f64; 2]> = None;
        for (step, ks) in by_step {
            // Each obstacle's side farthest outside at p, and how far.
            let sides_at = |p: &[f64; 2]| {
                let mut best: BTreeMap<usize, (usize, f64)> = BTreeMap::new();
                for &k in &ks {
                    let d = outside(k, p);
                    let e = best.entry(self.keys[k].0.obstacle).or_insert((k, d));
                    if d > e.1 {
                        *e = (k, d);
                    }
                }
                best
            };
            let p = *positions.get(step).unwrap_or(last);
            let mut best = sides_at(&p);
            if best.values().all(|&(_, d)| d >= -ROUTE_GRAZE) {
                held = Some(p);
            } else if let Some(q) = held {
                best = sides_at(&q);
            }
            for &k in &ks {
                let chosen = best.get(&self.keys[k].0.obstacle).is_some_and(|&(c, _)| c == k);
                binaries.insert(self.keys[k].0, chosen);
            }
        }
        WarmStart { binaries }
    }

    /// Solves it, warm-started by `warm` if given.
    pub fn solve(
        &self,
        node: &mut dyn NodeSolver,
        settings: &BnbSettings,
        warm: Option<&WarmStart>,
    ) -> Result<Plan, SolverError> {
        let assignment: Option<Vec<(usize, f64)>> = warm.map(|w| {
            self.keys
                .iter()
                .filter_map(|(k, j)| w.binaries.get(k).map(|&v| (*j, if v { 1.0 } else { 0.0 })))
                .collect()
        });
        let sol = bnb::solve(&self.miqp, node, settings, assignment.as_deref())?;
        let (states, inputs, binaries, clearance_slack) = match &sol.x {
            Some(x) => (
                self.x.iter().map(|row| row.iter().map(|&j| x[j]).collect()).collect(),
                self.u.iter().map(|&[a, b]| [x[a], x[b]]).collect(),
                self.keys.iter().map(|(k, j)| (*k, x[*j] > 0.5)).collect(),
                self.slack.iter().map(|&j| x[j]).fold(0.0, f64::max),
            ),
            None => (Vec::new(), Vec::new(), Vec::new(), 0.0),
        };
        Ok(Plan {
            status: sol.status,
            objective: sol.objective,
            states,
            inputs,
            binaries,
            stats: sol.stats,
            presolve: self.presolve,
            clearance_slack,
        })
    }
}

/// Pose variables (the first three state components) over the horizon with
/// their reachable boxes, rate rows, obstacle rows and the path/terminal cost.
fn pose_trajectory(
    name: &str,
    x0: &[f64],
    extra_bounds: &[(f64, f64)],
    goal: [f64; 3],
    horizon: &Horizon,
    weights: &Weights,
    scene: &Scene,
    clearance: &[f64],
    footprint: Option<&Footprint>,
    soft: Option<SoftClearance>,
) -> Result<Built, SolverError> {
    horizon.check()?;
    if let Some(f) = footprint {
        f.check(horizon.steps)?;
    }
    weights.check()?;
    if let Some(soft) = &soft {
        soft.check()?;
    }
    let give = soft.map_or(0.0, |s| s.max_slack);
    if clearance.len() != 1 && clearance.len() != horizon.steps {
        return Err(SolverError::Mpc {
            field: "clearance",
            reason: format!(
                "{} values: give one, or one per step ({})",
                clearance.len(),
                horizon.steps
            ),
        });
    }
    // A footprint's margin may be negative: a start already nearer than
    // the margin may be planned out of it gradually.
    if let Some(c) = clearance
        .iter()
        .find(|c| !(c.is_finite() && (**c >= 0.0 || footprint.is_some())))
    {
        return Err(SolverError::Mpc {
            field: "clearance",
            reason: format!("{c} must be finite and ≥ 0 (any finite value with a footprint)"),
        });
    }
    // Step h ≥ 1 keeps clearance[h − 1] (or the one value).
    let at = |h: usize| clearance[(h.max(1) - 1).min(clearance.len() - 1)];
    within_cap("start", x0)?;
    within_cap("goal", &goal)?;
    // The pose is the first three components; a smaller state has none.
    if x0.len() < 3 {
        return Err(SolverError::Mpc {
            field: "start",
            reason: format!("{} components; a state starts with the pose (x, y, θ)", x0.len()),
        });
    }
    // Built in code, the walls are not checked by any file's parser; at ±∞
    // the wall rows would hold infinities.
    let b = &scene.walls;
    if ![b.x_lo, b.x_hi, b.y_lo, b.y_hi]
        .iter()
        .all(|v| v.abs() <= MAX_COORDINATE)
        || b.x_lo >= b.x_hi
        || b.y_lo >= b.y_hi
    {
        return Err(SolverError::Mpc {
            field: "scene.walls",
            reason: format!("{b:?}: need finite walls within ±{MAX_COORDINATE}, lower below upper"),
        });
    }
    // A start outside the walls is bad input, not a plan: the bounds never
    // exclude the start (a start a little too near a wall may back away), so
    // it would be "solved" Optimal, standing still.
    if scene.walls.inner_distance([x0[0], x0[1]]) < 0.0 {
        return Err(SolverError::Mpc {
            field: "start",
            reason: format!("({}, {}) is outside the walls {:?}", x0[0], x0[1], scene.walls),
        });
    }
    let w = &scene.walls;
    // Each step's clearance from the walls at x_lo, x_hi, y_lo and y_hi:
    // the margin, plus the footprint's extent towards each.
    let wall_reach = footprint.map(|f| WALL_NORMALS.map(|n| FaceReach::new(f.vertices, n)));
    let wall_clearance: Vec<[f64; 4]> = (0..=horizon.steps)
        .map(|h| match (footprint, &wall_reach) {
            (Some(f), Some(reach)) => {
                let ends = f.band_ends(h);
                let mut c = [0.0; 4];
                for (c, r) in c.iter_mut().zip(reach) {
                    *c = at(h) + r.at_step(f, h, &ends);
                }
                c
            }
            _ => [at(h); 4],
        })
        .collect();
    for (h, c) in wall_clearance.iter().enumerate().skip(1) {
        if !(w.x_lo + c[0] < w.x_hi - c[1] && w.y_lo + c[2] < w.y_hi - c[3]) {
            return Err(SolverError::Mpc {
                field: "scene.walls",
                reason: format!("{w:?} leave no room for step {h}'s clearances {c:?}"),
            });
        }
    }
    // With a footprint, every step's obstacle rows are the bare faces moved
    // out by the margin and the footprint's extent at that step's heading
    // (`moved` is rewritten step by step).
    let bare: Vec<HalfSpaces> = if footprint.is_some() {
        scene
            .obstacles
            .iter()
            .map(|o| inflate(o, 0.0))
            .collect::<Result<_, _>>()?
    } else {
        Vec::new()
    };
    let bare_reach: Vec<Vec<FaceReach>> = match footprint {
        Some(f) => bare
            .iter()
            .map(|h| h.normals.iter().map(|n| FaceReach::new(f.vertices, *n)).collect())
            .collect(),
        None => Vec::new(),
    };
    // And the footprint's own faces after the obstacle's, their normals
    // turning with each step's heading (`OwnFaces`).
    let own = footprint
        .filter(|f| f.own_faces)
        .map(|f| OwnFaces::new(f.vertices, f.band));
    let mut moved: Vec<HalfSpaces> = bare
        .iter()
        .map(|h| {
            let extra = own.as_ref().map_or(0, OwnFaces::len);
            let mut h = h.clone();
            h.normals.extend(std::iter::repeat_n([0.0, 0.0], extra));
            h.offsets.extend(std::iter::repeat_n(0.0, extra));
            h
        })
        .collect();
    // One inflation per distinct clearance, shared by the steps that keep it.
    let mut inflated: Vec<(f64, Vec<HalfSpaces>)> = Vec::new();
    for &c in clearance {
        if footprint.is_none() && !inflated.iter().any(|(v, _)| *v == c) {
            let halves = scene
                .obstacles
                .iter()
                .map(|o| inflate(o, c))
                .collect::<Result<_, _>>()?;
            inflated.push((c, halves));
        }
    }
    // The goal heading nearest the start's, so the cost never asks for a full turn.
    let goal = [goal[0], goal[1], x0[2] + wrap_angle(goal[2] - x0[2])];
    let (steps, dt) = (horizon.steps, horizon.dt);
    let mut m = Miqp::default();
    let mut presolve = Presolve::default();
    let mut keys = Vec::new();
    let mut sides = Vec::new();
    let mut slacks = Vec::new();
    let mut x: Vec<Vec<usize>> = Vec::with_capacity(steps + 1);
    for h in 0..=steps {
        let clearance = at(h);
        let wc = wall_clearance[h];
        let reach = |k: usize| horizon.rate[k] * dt * h as f64;
        // Inside the walls shrunk by the clearance (less any slack), but
        // never excluding the start (a start a little too close to a wall
        // may still move away).
        let x_lo = (x0[0] - reach(0)).max((w.x_lo + wc[0] - give).min(x0[0]));
        let x_hi = (x0[0] + reach(0)).min((w.x_hi - wc[1] + give).max(x0[0]));
        let y_lo = (x0[1] - reach(1)).max((w.y_lo + wc[2] - give).min(x0[1]));
        let y_hi = (x0[1] + reach(1)).min((w.y_hi - wc[3] + give).max(x0[1]));
        let mut row = Vec::with_capacity(x0.len());
        if h == 0 {
            for (k, v) in x0.iter().enumerate() {
                row.push(m.add_var(format!("{name}_{k}_0"), *v, *v, false));
            }
        } else {
            row.push(m.add_var(format!("{name}_x_{h}"), x_lo, x_hi, false));
            row.push(m.add_var(format!("{name}_y_{h}"), y_lo, y_hi, false));
            row.push(m.add_var(format!("{name}_th_{h}"), x0[2] - reach(2), x0[2] + reach(2), false));
            // A bound that comes from the reachable box (not the walls) is
            // implied by the rate rows chained from the fixed start.
            m.set_lazy(row[0], x_lo == x0[0] - reach(0), x_hi == x0[0] + reach(0));
            m.set_lazy(row[1], y_lo == x0[1] - reach(1), y_hi == x0[1] + reach(1));
            m.set_lazy(row[2], true, true);
            for (k, &(lo, hi)) in extra_bounds.iter().enumerate() {
                let j = m.add_var(format!("{name}_{}_{h}", k + 3), lo, hi, false);
                m.set_lazy(j, true, true);
                row.push(j);
            }
            let prev = &x[h - 1];
            for k in 0..3 {
                let lim = horizon.rate[k] * dt;
                m.add_row(
                    format!("rate_{k}_{h}_hi"),
                    &[(row[k], 1.0), (prev[k], -1.0)],
                    Sense::Le,
                    lim,
                );
                m.add_row(
                    format!("rate_{k}_{h}_lo"),
                    &[(row[k], 1.0), (prev[k], -1.0)],
                    Sense::Ge,
                    -lim,
                );
            }
            m.add_square(weights.path_position, row[0], Some(prev[0]), 0.0);
            m.add_square(weights.path_position, row[1], Some(prev[1]), 0.0);
            m.add_square(weights.path_heading, row[2], Some(prev[2]), 0.0);
            let slack = soft.map(|soft| {
                let s = m.add_var(format!("{name}_slack_{h}"), 0.0, soft.max_slack, false);
                m.q[s] += soft.penalty;
                slacks.push(s);
                // The walls' clearance less the slack, as rows where the box
                // does not already keep it; each never excludes the start
                // with the whole slack taken.
                let walls = [
                    (row[0], 1.0, (w.x_lo + wc[0]).min(x0[0] + give), x_lo),
                    (row[0], -1.0, (-(w.x_hi - wc[1])).min(-x0[0] + give), -x_hi),
                    (row[1], 1.0, (w.y_lo + wc[2]).min(x0[1] + give), y_lo),
                    (row[1], -1.0, (-(w.y_hi - wc[3])).min(-x0[1] + give), -y_hi),
                ];
                for (k, (j, sign, rhs, boxed)) in walls.into_iter().enumerate() {
                    if boxed < rhs {
                        m.add_row(format!("{name}_wall_{k}_{h}"), &[(j, sign), (s, 1.0)], Sense::Ge, rhs);
                    }
                }
                (s, soft.max_slack)
            });
            let bounds = Bounds { x_lo, x_hi, y_lo, y_hi };
            let halves = match footprint {
                Some(f) => {
                    let ends = f.band_ends(h);
                    for (o, ((half, bare), reach)) in moved.iter_mut().zip(&bare).zip(&bare_reach).enumerate() {
                        for ((offset, b), r) in half.offsets.iter_mut().zip(&bare.offsets).zip(reach) {
                            *offset = b + clearance + r.at_step(f, h, &ends);
                        }
                        if let Some(own) = &own {
                            // An own face is worth a binary only where it
                            // holds and every obstacle face fails: near the
                            // obstacle's corners. Elsewhere in the box it
                            // adds no position (even with the whole slack),
                            // and only doubles the search; it is marked as
                            // holding nowhere, and presolve fixes it.
                            let k = bare.offsets.len();
                            let inside = bounds
                                .clipped(half.normals[..k].iter().copied().zip(half.offsets[..k].iter().copied()));
                            for (j, (n, b)) in own.against(f.heading(h), &scene.obstacles[o]).enumerate() {
                                let b = b + clearance;
                                let gains = inside.iter().any(|p| n[0] * p[0] + n[1] * p[1] + give >= b);
                                half.normals[k + j] = n;
                                half.offsets[k + j] = if gains { b } else { f64::INFINITY };
                            }
                        }
                    }
                    moved.as_slice()
                }
                None => inflated
                    .iter()
                    .find(|(v, _)| *v == clearance)
                    .map(|(_, h)| h.as_slice())
                    .unwrap_or_default(),
            };
            for (o, half) in halves.iter().enumerate() {
                let created = add_outside(&mut m, &mut presolve, half, o, h, (row[0], row[1]), &bounds, slack);
                sides.extend(
                    created
                        .iter()
                        .map(|(k, _)| (half.normals[k.side], half.offsets[k.side])),
                );
                keys.extend(created);
            }
        }
        x.push(row);
    }
    let last = &x[steps];
    m.add_square(weights.terminal_position, last[0], None, goal[0]);
    m.add_square(weights.terminal_position, last[1], None, goal[1]);
    m.add_square(weights.terminal_heading, last[2], None, goal[2]);
    if let Some(t) = horizon.terminal {
        for k in 0..3 {
            m.add_row(format!("terminal_{k}_hi"), &[(last[k], 1.0)], Sense::Le, goal[k] + t[k]);
            m.add_row(format!("terminal_{k}_lo"), &[(last[k], 1.0)], Sense::Ge, goal[k] - t[k]);
        }
    }
    Ok(Built {
        miqp: m,
        x,
        u: Vec::new(),
        keys,
        sides,
        slack: slacks,
        presolve,
    })
}

/// The object's manipulation problem for one grasped leg.
#[derive(Clone, Debug)]
pub struct ManipulationProblem<'a, const NX: usize> {
    /// Measured object state x_0 (pose first).
    pub start: SVector<f64, NX>,
    /// Goal pose.
    pub goal: [f64; 3],
    /// (A_h, B_h, c_h) along the nominal trajectory, one per step.
    pub linear: &'a [LinearStep<NX>],
    /// Horizon and pose-rate limits (`linear.len()` must equal its steps).
    pub horizon: Horizon,
    /// Cost weights.
    pub weights: Weights,
    /// Gripper force limits.
    pub force: ForceLimits,
    /// Walls and obstacles.
    pub scene: &'a Scene,
    /// Clearance of the object about its origin [m].
    pub clearance: f64,
    /// A clearance per step h = 1 … H instead, when given (for example one
    /// that follows the footprint's reach at the nominal headings).
    pub step_clearance: Option<&'a [f64]>,
    /// Weight on ‖u_h − u_{h−1}‖² [1/N²] (0 disables it), with u_{−1} the
    /// force applied last (`previous_force`), when given.
    pub force_rate: f64,
    /// The force the previous plan applied first, world frame [N].
    pub previous_force: Option<[f64; 2]>,
    /// Keep the clearances softly (`None`: hard, the paper's).
    pub soft_clearance: Option<SoftClearance>,
    /// The object's footprint: when given, the clearances are margins kept
    /// face by face between it and the room (`None`: about the origin).
    pub footprint: Option<Footprint<'a>>,
}

/// Builds `opt_manipulate`.
pub fn opt_manipulate<const NX: usize>(p: &ManipulationProblem<'_, NX>) -> Result<Built, SolverError> {
    check_goal(p.scene, p.goal)?;
    if p.linear.len() != p.horizon.steps {
        return Err(SolverError::Mpc {
            field: "linear",
            reason: format!("{} linear steps for a horizon of {}", p.linear.len(), p.horizon.steps),
        });
    }
    let f = &p.force;
    if !(f.axial.is_finite() && f.axial > 0.0 && f.lateral.is_finite() && f.lateral > 0.0) {
        return Err(SolverError::Mpc {
            field: "force",
            reason: format!("limits {} / {} must be positive", f.axial, f.lateral),
        });
    }
    if !(p.force_rate.is_finite() && p.force_rate >= 0.0) {
        return Err(SolverError::Mpc {
            field: "force_rate",
            reason: format!("{} must be finite and non-negative", p.force_rate),
        });
    }
    if p.previous_force.is_some_and(|u| !u.iter().all(|v| v.is_finite())) {
        return Err(SolverError::Mpc {
            field: "previous_force",
            reason: format!("{:?} must be finite", p.previous_force),
        });
    }
    let steps = p.horizon.steps;
    if !(f.headings.len() == 1 || f.headings.len() == steps) || !f.headings.iter().all(|h| h.is_finite()) {
        return Err(SolverError::Mpc {
            field: "force.headings",
            reason: format!(
                "{} values: give one finite heading, or one per step ({steps})",
                f.headings.len()
            ),
        });
    }
    // Velocity states get a box of twice the pose rate (or more, if the
    // start is faster): finite for export, lazy because the rate rows keep
    // it inactive in practice, and exact regardless.
    let extra: Vec<(f64, f64)> = (3..NX)
        .map(|k| {
            let r = 2.0 * p.horizon.rate[(k - 3).min(2)] + p.start[k].abs();
            (-r, r)
        })
        .collect();
    let mut b = pose_trajectory(
        "x",
        p.start.as_slice(),
        &extra,
        p.goal,
        &p.horizon,
        &p.weights,
        p.scene,
        p.step_clearance.unwrap_or(std::slice::from_ref(&p.clearance)),
        p.footprint.as_ref(),
        p.soft_clearance,
    )?;
    let m = &mut b.miqp;
    for h in 0..p.horizon.steps {
        // The gripper-frame box below implies |u_x|, |u_y| ≤ ‖(axial, lateral)‖.
        let reach = f.axial.hypot(f.lateral);
        let ux = m.add_var(format!("u_x_{h}"), -reach, reach, false);
        let uy = m.add_var(format!("u_y_{h}"), -reach, reach, false);
        m.set_lazy(ux, true, true);
        m.set_lazy(uy, true, true);
        let heading = f.headings[h.min(f.headings.len() - 1)];
        let (s, c) = heading.sin_cos();
        m.add_row(format!("axial_{h}_hi"), &[(ux, c), (uy, s)], Sense::Le, f.axial);
        m.add_row(format!("axial_{h}_lo"), &[(ux, c), (uy, s)], Sense::Ge, -f.axial);
        m.add_row(format!("lateral_{h}_hi"), &[(ux, -s), (uy, c)], Sense::Le, f.lateral);
        m.add_row(format!("lateral_{h}_lo"), &[(ux, -s), (uy, c)], Sense::Ge, -f.lateral);
        m.add_p(ux, ux, 2.0 * p.weights.effort);
        m.add_p(uy, uy, 2.0 * p.weights.effort);
        if p.force_rate > 0.0 {
            match (h, p.previous_force) {
                (0, Some(prev)) => {
                    m.add_square(p.force_rate, ux, None, prev[0]);
                    m.add_square(p.force_rate, uy, None, prev[1]);
                }
                (0, None) => {}
                _ => {
                    let [px, py] = b.u[h - 1];
                    m.add_square(p.force_rate, ux, Some(px), 0.0);
                    m.add_square(p.force_rate, uy, Some(py), 0.0);
                }
            }
        }
        let step = &p.linear[h];
        for r in 0..NX {
            // x_{h+1,r} − Σ A x_h − Σ B u = c
            let mut terms = vec![(b.x[h + 1][r], 1.0)];
            for k in 0..NX {
                terms.push((b.x[h][k], -step.a[(r, k)]));
            }
            terms.push((ux, -step.b[(r, 0)]));
            terms.push((uy, -step.b[(r, 1)]));
            m.add_row(format!("dyn_{r}_{h}"), &terms, Sense::Eq, step.c[r]);
        }
        b.u.push([ux, uy]);
    }
    Ok(b)
}

/// Refuses a pose or state with a NaN or infinite entry, naming `field`.
/// Refuses values that are not finite or lie past `MAX_COORDINATE`: a start
/// velocity of 1e308 overflowed the rows into NaN plans the search still
/// called optimal, and nominal commands of 1e300 m/s made the problem merely
/// "infeasible".
fn within_cap(field: &'static str, v: &[f64]) -> Result<(), SolverError> {
    match v.iter().position(|x| !x.is_finite() || x.abs() > MAX_COORDINATE) {
        None => Ok(()),
        Some(k) => Err(SolverError::Mpc {
            field,
            reason: format!("component {k}, {:?}, is not finite within ±{MAX_COORDINATE}", v[k]),
        }),
    }
}

/// Refuses a goal the room cannot hold: outside the walls, or inside an
/// obstacle. Planned for, such a goal would be approached as near as the
/// clearance lets and the plan reported `Optimal`, for ever short of it.
fn check_goal(scene: &Scene, goal: [f64; 3]) -> Result<(), SolverError> {
    // First, since the distances below fold NaN away (max and min skip it).
    within_cap("goal", &goal)?;
    let p = [goal[0], goal[1]];
    if scene.walls.inner_distance(p) < 0.0 {
        return Err(SolverError::Mpc {
            field: "goal",
            reason: format!("({}, {}) is outside the walls {:?}", goal[0], goal[1], scene.walls),
        });
    }
    if let Some(o) = scene.obstacles.iter().find(|o| o.separation(p) < 0.0) {
        return Err(SolverError::Mpc {
            field: "goal",
            reason: format!("({}, {}) is inside obstacle `{}`", goal[0], goal[1], o.name),
        });
    }
    Ok(())
}

/// The path problem without dynamics: the poses alone, whose solution is the
/// nominal trajectory the dynamics are linearized along. A goal outside the
/// walls or inside an obstacle is an error.
pub fn nominal_traj(
    start: [f64; 3],
    goal: [f64; 3],
    horizon: &Horizon,
    weights: &Weights,
    scene: &Scene,
    clearance: f64,
) -> Result<Built, SolverError> {
    check_goal(scene, goal)?;
    nominal_traj_stepped(start, goal, horizon, weights, scene, &[clearance])
}

/// [`nominal_traj`] with a clearance per step: `clearances[h − 1]` for step
/// h ≥ 1 (one per step, or one for all). A start nearer the room than the clearance
/// wanted can then ramp up to it, where one clearance would make the first
/// step infeasible.
///
/// Unlike [`nominal_traj`], it takes a goal the room cannot hold, and plans
/// towards it as near as the clearances let: it serves a robot's path to a
/// target that may be blocked (a grasp pose by a wall, or behind the object
/// it is to take), a guide to drive along rather than a place to reach.
/// Compare the plan's last pose with the goal to tell the two apart.
pub fn nominal_traj_stepped(
    start: [f64; 3],
    goal: [f64; 3],
    horizon: &Horizon,
    weights: &Weights,
    scene: &Scene,
    clearances: &[f64],
) -> Result<Built, SolverError> {
    pose_trajectory("n", &start, &[], goal, horizon, weights, scene, clearances, None, None)
}

/// Model states along planned poses: the poses, and for the inertial models
/// (NX = 6) the velocities by forward differences (the last repeats), so a
/// nominal path can be linearized along. `dt` is the poses' spacing; a zero
/// or NaN one gives non-finite velocities, which `linearize` refuses by step.
pub fn nominal_states<const NX: usize>(poses: &[[f64; 3]], dt: f64) -> Vec<SVector<f64, NX>> {
    (0..poses.len())
        .map(|h| {
            let mut x = SVector::<f64, NX>::zeros();
            for k in 0..3.min(NX) {
                x[k] = poses[h][k];
            }
            if NX >= 6 && poses.len() > 1 {
                let (a, b) = if h + 1 < poses.len() { (h, h + 1) } else { (h - 1, h) };
                for k in 0..3 {
                    x[3 + k] = (poses[b][k] - poses[a][k]) / dt;
                }
            }
            x
        })
        .collect()
}

/// The robot's motion problem to a grasp pose.
#[derive(Clone, Debug)]
pub struct MotionProblem<'a> {
    /// The robot.
    pub robot: &'a Create2,
    /// Its pose.
    pub start: [f64; 3],
    /// The grasp pose to reach.
    pub goal: [f64; 3],
    /// Nominal commands (v, ω) per step to linearize the kinematics along
    /// (empty: standing still).
    pub nominal: &'a [[f64; 2]],
    /// Horizon (`rate` bounds the pose change; set it from the robot's limits).
    pub horizon: Horizon,
    /// Cost weights (on the robot's pose).
    pub weights: Weights,
    /// Walls and obstacles (the object's legs among them, as the caller chooses).
    pub scene: &'a Scene,
}

/// Builds `opt_motion`. The Create2 drives straight (ω = 0) or turns with
/// |v| ≤ R_max |ω|: a disjunction of three convex sets, modelled exactly with
/// two binaries per step, left (ω ≥ 0, |v| ≤ R ω) and right (ω ≤ 0,
/// |v| ≤ −R ω), straight when neither; each by Big-M with M from the
/// variable bounds. The kinematics are the robot model's exact arc step,
/// linearized by dual numbers along the nominal commands. A grasp pose
/// outside the walls or inside an obstacle is an error here, where
/// [`nominal_traj_stepped`] plans towards one: the controller steers its
/// robot by the latter, to grasp poses that may be blocked.
pub fn opt_motion(p: &MotionProblem<'_>) -> Result<Built, SolverError> {
    p.robot.validate().map_err(|e| SolverError::Mpc {
        field: "robot",
        reason: e.to_string(),
    })?;
    check_goal(p.scene, p.goal)?;
    within_cap("nominal", p.nominal.as_flattened())?;
    let (steps, dt) = (p.horizon.steps, p.horizon.dt);
    let mut b = pose_trajectory(
        "r",
        &p.start,
        &[],
        p.goal,
        &p.horizon,
        &p.weights,
        p.scene,
        &[p.robot.body_radius],
        None,
        None,
    )?;
    let (vmax, wmax, rmax) = (p.robot.max_speed, p.robot.max_omega(), p.robot.max_radius);
    let half = 0.5 * p.robot.wheel_base;
    // The nominal poses follow the nominal commands exactly.
    let mut nominal_pose = p.start;
    let m = &mut b.miqp;
    for h in 0..steps {
        let u_nom = p.nominal.get(h).copied().unwrap_or([0.0, 0.0]);
        let (f, jac) = robot_jacobian(p.robot, nominal_pose, u_nom, dt);
        // Both bounds are implied by the wheel-speed rows below.
        let v = m.add_var(format!("v_{h}"), -vmax, vmax, false);
        let w = m.add_var(format!("w_{h}"), -wmax, wmax, false);
        m.set_lazy(v, true, true);
        m.set_lazy(w, true, true);
        let zl = m.add_var(format!("zl_{h}"), 0.0, 1.0, true);
        let zr = m.add_var(format!("zr_{h}"), 0.0, 1.0, true);
        m.add_row(format!("mode_{h}"), &[(zl, 1.0), (zr, 1.0)], Sense::Le, 1.0);
        // Straight unless turning: |ω| ≤ ω_max (zl + zr).
        m.add_row(
            format!("straight_{h}_hi"),
            &[(w, 1.0), (zl, -wmax), (zr, -wmax)],
            Sense::Le,
            0.0,
        );
        m.add_row(
            format!("straight_{h}_lo"),
            &[(w, 1.0), (zl, wmax), (zr, wmax)],
            Sense::Ge,
            0.0,
        );
        // Left: ω ≥ −ω_max (1 − zl), ±v − R ω ≤ M (1 − zl), M = v_max + R ω_max.
        let big = vmax + rmax * wmax;
        m.add_row(format!("left_{h}_w"), &[(w, 1.0), (zl, -wmax)], Sense::Ge, -wmax);
        m.add_row(
            format!("left_{h}_p"),
            &[(v, 1.0), (w, -rmax), (zl, big)],
            Sense::Le,
            big,
        );
        m.add_row(
            format!("left_{h}_n"),
            &[(v, -1.0), (w, -rmax), (zl, big)],
            Sense::Le,
            big,
        );
        // Right: ω ≤ ω_max (1 − zr), ±v + R ω ≤ M (1 − zr).
        m.add_row(format!("right_{h}_w"), &[(w, 1.0), (zr, wmax)], Sense::Le, wmax);
        m.add_row(
            format!("right_{h}_p"),
            &[(v, 1.0), (w, rmax), (zr, big)],
            Sense::Le,
            big,
        );
        m.add_row(
            format!("right_{h}_n"),
            &[(v, -1.0), (w, rmax), (zr, big)],
            Sense::Le,
            big,
        );
        // Wheel speeds |v ± ω L/2| ≤ v_max.
        for (sv, sw) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            m.add_row(
                format!("wheel_{h}_{sv}_{sw}"),
                &[(v, sv), (w, sw * half)],
                Sense::Le,
                vmax,
            );
        }
        // r_{h+1} = f(r̄, ū) + J_r (r_h − r̄) + J_u (u − ū)
        for i in 0..3 {
            let mut terms = vec![(b.x[h + 1][i], 1.0)];
            let mut rhs = f[i];
            for k in 0..3 {
                terms.push((b.x[h][k], -jac[(i, k)]));
                rhs -= jac[(i, k)] * nominal_pose[k];
            }
            terms.push((v, -jac[(i, 3)]));
            terms.push((w, -jac[(i, 4)]));
            rhs -= jac[(i, 3)] * u_nom[0] + jac[(i, 4)] * u_nom[1];
            m.add_row(format!("kin_{i}_{h}"), &terms, Sense::Eq, rhs);
        }
        b.u.push([v, w]);
        nominal_pose = [f[0], f[1], f[2]];
    }
    Ok(b)
}

/// The robot's exact arc step and its Jacobian in (pose, v, ω).
fn robot_jacobian(robot: &Create2, pose: [f64; 3], u: [f64; 2], dt: f64) -> ([f64; 3], SMatrix<f64, 3, 5>) {
    let z: [f64; 5] = [pose[0], pose[1], pose[2], u[0], u[1]];
    let d: [DualSVec64<5>; 5] = std::array::from_fn(|i| DualSVec64::<5>::from_re(z[i]).derivative(i));
    let out = robot.step([d[0], d[1], d[2]], d[3], d[4], dt);
    let f = [out[0].re, out[1].re, out[2].re];
    let jac = SMatrix::<f64, 3, 5>::from_fn(|r, c| out[r].eps.unwrap_generic(Const::<5>, U1)[c]);
    (f, jac)
}
