//! The MPC planning layer for the modes: Algorithm 1 through [`MpcPlanner`], manipulation replanned
//! every step along the previous plan, and robot motion by `opt_motion` around the room and the object.

use crate::geometry::{go_to, to_world};
use crate::machine::{ControlInput, Planner};
use crate::planner::{Choice, LegCosts, MpcPlanner};
use caster_model::{Dynamics, Twist, Vec2};
use caster_solver::route::along;
use caster_solver::{Horizon, Obstacle, Plan, Scene, WarmStart, Weights, nominal_traj_stepped};
use nalgebra::SVector;
use std::time::Instant;

/// Closed-loop state around an [`MpcPlanner`].
pub struct MpcControl<M: Dynamics<6, NP>, const NP: usize> {
    /// Algorithm 1 and the manipulation problems.
    pub planner: MpcPlanner<M, NP>,
    /// The object's footprint in its frame, an obstacle for the robot's motion.
    pub footprint: Vec<[f64; 2]>,
    previous: Option<(usize, Plan)>,
    /// The estimated pose disturbance per step (offset-free MPC); its
    /// velocity part stays zero.
    disturbance: SVector<f64, 6>,
    /// The robot's planned path and how many steps ago it was planned.
    path: Option<(Vec<[f64; 3]>, usize, [f64; 3])>,
}

impl<M: Dynamics<6, NP>, const NP: usize> MpcControl<M, NP> {
    /// With `avoid_legs`, pure pursuit's waypoint towards `target`: on the
    /// shortest route (`Scene::route`) among the room and the footprint
    /// grown by `OBJECT_PATH_MARGIN`, the body's radius plus `PATH_MARGIN`
    /// from both, the farthest point up to `LOOKAHEAD` along it whose chord
    /// keeps `CHORD_MARGIN` from the legs. The MIQP path sees 4.8 s ahead,
    /// and behind the object it stalled where going round first leads away
    /// (the gray chair's robot in task 3 stood 150 s between the wall and
    /// the chair). `None` without a route (the caller falls back to the
    /// MIQP path).
    fn route_waypoint(&self, input: &ControlInput, target: [f64; 3]) -> Option<[f64; 3]> {
        let here = input.robot_pose;
        let want = self.planner.robot.body_radius + PATH_MARGIN;
        let scene = self.scene_with_object(input, OBJECT_PATH_MARGIN);
        let from = Vec2::new(here[0], here[1]);
        let centre = Vec2::new(input.object_pose[0], input.object_pose[1]);
        // With the body over the footprint (just let go, or pushed there),
        // first straight out, away from the footprint's centre: a route
        // from there runs along the legs it stands among. Only the margin
        // beyond is left to the route, whose first leg may start in it:
        // escaping from all of it, the robot swung between escape and route
        // at the margin's edge.
        let over = scene
            .obstacles
            .last()
            .map_or(f64::INFINITY, |o| o.separation([here[0], here[1]]) + OBJECT_PATH_MARGIN);
        let far = (target[0] - here[0]).hypot(target[1] - here[1]);
        if over < self.planner.robot.body_radius + CHORD_MARGIN && far > LOOKAHEAD {
            let out = from - centre;
            if out.norm() > 1e-9 {
                let w = from + out.normalize() * LOOKAHEAD;
                return Some([w.x, w.y, out.y.atan2(out.x)]);
            }
        }
        // The grasp's approach stands inside the object's margin, and a
        // route that may end in it may also run along the object to get
        // there (the chair's robot, route and goal both in the margin,
        // passed its legs 1 cm off). Route to where the approach, moved
        // straight out from the footprint's centre, leaves the margin; from
        // there the robot drives straight in.
        let goal = Vec2::new(target[0], target[1]);
        // Clear of the room as well: moved out into the bed, the entry
        // drove the blue chair's robot into it.
        let out = (goal - centre).try_normalize(1e-9)?;
        let entry = (0..=50)
            .map(|k| goal + out * (0.02 * k as f64))
            .find(|&p| scene.clearance([p.x, p.y]) >= want + 0.01)?;
        let to_entry = (entry - from).norm();
        if to_entry < CORNER_STEP || (goal - from).norm() < (goal - entry).norm() {
            return Some(target);
        }
        let route = scene.route([here[0], here[1]], [entry.x, entry.y], want)?;
        // Already nearer a leg than the margin, a chord may not bring the
        // body nearer still.
        let now = self
            .planner
            .object
            .leg_gap(input.object_pose, from, self.planner.robot.body_radius, None);
        let need = CHORD_MARGIN.min(now - 1e-3);
        let clear = |w: [f64; 2]| {
            let gap = self.planner.object.sweep_gap(
                input.object_pose,
                from,
                Vec2::new(w[0], w[1]),
                self.planner.robot.body_radius,
                None,
            );
            gap >= need
        };
        // The farthest point up to LOOKAHEAD whose chord is clear, not
        // nearer than just past the first corner: aiming at the corner
        // itself, go_to's speed falls with the distance and the robot
        // creeps towards it for ever.
        let corner = (route[1][0] - here[0]).hypot(route[1][1] - here[1]);
        let past = (corner + CORNER_STEP).min(LOOKAHEAD);
        let w = (0..)
            .map(|k| LOOKAHEAD - CORNER_STEP * k as f64)
            .take_while(|&l| l > past)
            .filter_map(|l| along(&route, l))
            .find(|&w| clear(w))
            .or_else(|| along(&route, past))?;
        Some([w[0], w[1], (w[1] - here[1]).atan2(w[0] - here[0])])
    }

    /// The planner's room with the object's footprint, grown by `margin`,
    /// as one more obstacle.
    fn scene_with_object(&self, input: &ControlInput, margin: f64) -> Scene {
        let world: Vec<[f64; 2]> = grown(&self.footprint, margin)
            .iter()
            .map(|p| {
                let w = to_world(input.object_pose, *p);
                [w.x, w.y]
            })
            .collect();
        let mut obstacles = self.planner.scene.obstacles.clone();
        if let Ok(o) = Obstacle::from_points("object", &world) {
            obstacles.push(o);
        }
        Scene {
            walls: self.planner.scene.walls,
            obstacles,
        }
    }

    /// Wraps a planner.
    pub fn new(planner: MpcPlanner<M, NP>, footprint: Vec<[f64; 2]>) -> Self {
        MpcControl {
            planner,
            footprint,
            previous: None,
            disturbance: SVector::zeros(),
            path: None,
        }
    }
}

/// How much further than its body radius the robot's path keeps from the
/// room and the object's footprint [m].
const PATH_MARGIN: f64 = 0.04;

/// How much further than the room the robot's path keeps from the object's
/// footprint [m]: the object's legs stand near its corners, where the path's
/// straight steps between knots and pure pursuit's chords cut inside the
/// margin the knots keep.
const OBJECT_PATH_MARGIN: f64 = 0.05;

/// How far from the object's legs pure pursuit's chord must keep the
/// robot's body [m].
const CHORD_MARGIN: f64 = 0.02;

/// How far ahead along the route pure pursuit aims [m].
const LOOKAHEAD: f64 = 0.3;

/// The step, along the route, between the waypoints tried for a clear
/// chord; also how far past the route's first corner the nearest one is [m].
const CORNER_STEP: f64 = 0.05;

/// A convex counter-clockwise polygon with every edge moved out by `d`.
fn grown(vertices: &[[f64; 2]], d: f64) -> Vec<Vec2<f64>> {
    let n = vertices.len();
    let v = |k: usize| Vec2::new(vertices[k % n][0], vertices[k % n][1]);
    if d == 0.0 {
        return (0..n).map(v).collect();
    }
    let normal = |a: Vec2<f64>, b: Vec2<f64>| {
        let e = (b - a).normalize();
        Vec2::new(e.y, -e.x)
    };
    (0..n)
        .map(|k| {
            let (p, c, q) = (v(k + n - 1), v(k), v(k + 1));
            let (n1, n2) = (normal(p, c), normal(c, q));
            // Where the two moved edges meet.
            c + (n1 + n2) * (d / (1.0 + n1.dot(&n2)))
        })
        .collect()
}

fn state(input: &ControlInput) -> SVector<f64, 6> {
    let (p, v) = (input.object_pose, input.object_velocity);
    SVector::<f64, 6>::new(p[0], p[1], p[2], v[0], v[1], v[2])
}

/// A plan's states and inputs shifted one step earlier (the last repeated).
fn shifted(plan: &Plan) -> (Vec<SVector<f64, 6>>, Vec<Vec2<f64>>) {
    let mut states: Vec<SVector<f64, 6>> = plan
        .states
        .iter()
        .skip(1)
        .map(|s| SVector::from_column_slice(s))
        .collect();
    if let Some(last) = states.last().copied() {
        states.push(last);
    }
    let mut inputs: Vec<Vec2<f64>> = plan.inputs.iter().skip(1).map(|u| Vec2::new(u[0], u[1])).collect();
    inputs.push(inputs.last().copied().unwrap_or_else(Vec2::zeros));
    (states, inputs)
}

impl<M: Dynamics<6, NP>, const NP: usize> Planner for MpcControl<M, NP> {
    fn opt(
        &mut self,
        input: &ControlInput,
        goal: [f64; 3],
        current: Option<usize>,
        exclude: Option<usize>,
    ) -> Option<Choice> {
        self.planner
            .opt(&state(input), goal, input.robot_pose, current, exclude)
    }

    fn can_stand(&self, pose: [f64; 3]) -> bool {
        self.planner.can_stand(pose)
    }

    fn last_costs(&self) -> Vec<LegCosts> {
        self.planner.costs.clone()
    }

    fn room_clearance(&self, point: [f64; 2]) -> f64 {
        self.planner.scene.clearance(point)
    }

    fn room_distance(&self, point: [f64; 2]) -> f64 {
        self.planner.scene.distance(point)
    }

    fn interrupted(&mut self) {
        self.previous = None;
        self.disturbance = SVector::zeros();
    }

    fn manipulate(&mut self, input: &ControlInput, goal: [f64; 3], choice: &Choice) -> Option<Plan> {
        let x = state(input);
        // Offset-free MPC: the pose the last plan predicted for now against
        // the measured one, filtered into a constant disturbance per step.
        let gain = self.planner.config.disturbance_gain;
        let same_leg = self
            .previous
            .as_ref()
            .filter(|(leg, _)| *leg == choice.leg)
            .map(|(_, p)| p);
        match same_leg.and_then(|p| p.states.get(1)) {
            Some(p) => {
                let e = [x[0] - p[0], x[1] - p[1], caster_model::wrap_angle(x[2] - p[2])];
                for k in 0..3 {
                    self.disturbance[k] += gain * (e[k] - self.disturbance[k]);
                }
            }
            None => self.disturbance = SVector::zeros(),
        }
        let horizon = self.planner.config.horizon;
        // The first step on a leg starts from Algorithm 1's plan for it, made
        // from about where the object still stands (the robot has only driven
        // to the grasp since, and closing it nudges the object by a few
        // millimetres): linearized along it, warm-started by its sides.
        let chosen = &choice.plan;
        let from_choice = same_leg.is_none()
            && chosen.states.len() == horizon + 1
            && chosen.states.first().is_some_and(|s0| {
                (s0[0] - x[0]).hypot(s0[1] - x[1]) < 0.03 && caster_model::wrap_angle(s0[2] - x[2]).abs() < 0.05
            });
        let (states, inputs, passes, warm) = match same_leg {
            Some(plan) if plan.states.len() == horizon + 1 => {
                let (s, u) = shifted(plan);
                (s, u, 1, Some(plan.shifted()))
            }
            None if from_choice => (
                chosen.states.iter().map(|s| SVector::from_column_slice(s)).collect(),
                chosen.inputs.iter().map(|u| Vec2::new(u[0], u[1])).collect(),
                1,
                Some(WarmStart {
                    binaries: chosen.binaries.iter().copied().collect(),
                }),
            ),
            _ => (
                self.planner.nominal(&x, goal)?,
                vec![Vec2::zeros(); self.planner.config.horizon],
                2,
                None,
            ),
        };
        // Tracking the leg turns the robot away from the grasp Algorithm 1
        // chose; which frame serves the force box better is measured, not
        // obvious (docs/controller.md).
        let relative_heading = match input.grasped {
            Some(_) if self.planner.config.measured_force_frame => {
                caster_model::wrap_angle(input.robot_pose[2] - input.object_pose[2])
            }
            _ => choice.relative_heading,
        };
        let plan = self.planner.manipulate(
            &x,
            goal,
            choice.leg,
            relative_heading,
            states,
            inputs,
            passes,
            warm.as_ref(),
            &self.disturbance,
            same_leg.and_then(|p| p.inputs.first().copied()),
        )?;
        if plan.states.is_empty() {
            self.previous = None;
            return None;
        }
        self.previous = Some((choice.leg, plan.clone()));
        Some(plan)
    }

    /// Robot motion: the exact-curvature `opt_motion` MIQP (two binaries a
    /// step) measured about 500 ms a step here, so the closed loop plans the
    /// robot's path with the pose-only problem (`nominal_traj`, obstacles
    /// inflated by the body radius plus a margin, the object's footprint among
    /// them) and tracks a waypoint 0.4 s ahead with `go_to`, whose commands
    /// `Create2::clip` keeps within the speed and curvature limits.
    fn motion(&mut self, input: &ControlInput, target: [f64; 3]) -> Twist {
        self.previous = None;
        let robot = self.planner.robot.clone();
        let far = (input.robot_pose[0] - target[0]).hypot(input.robot_pose[1] - target[1]);
        if far < 0.3 {
            return go_to(&robot, input.robot_pose, target);
        }
        if self.planner.config.avoid_legs
            && let Some(w) = self.route_waypoint(input, target)
        {
            return go_to(&robot, input.robot_pose, w);
        }
        // Replan the path when the target moved, the robot left it, or
        // every 5 s. Nothing else changes while the robot drives (the room
        // is static and the object released), and replanning every second
        // was a fifth of a trial's planning time near furniture.
        let here = input.robot_pose;
        let stale = match &self.path {
            Some((poses, age, goal)) => {
                let off = poses
                    .iter()
                    .map(|p| (p[0] - here[0]).hypot(p[1] - here[1]))
                    .fold(f64::INFINITY, f64::min);
                *age >= 50 || off > 0.15 || (goal[0] - target[0]).hypot(goal[1] - target[1]) > 0.05
            }
            None => true,
        };
        if stale {
            let avoid = self.planner.config.avoid_legs;
            let scene = self.scene_with_object(input, if avoid { OBJECT_PATH_MARGIN } else { 0.0 });
            let horizon = Horizon {
                steps: 12,
                dt: 0.4,
                rate: [0.35, 0.35, 1.5],
                terminal: None,
            };
            let weights = Weights {
                path_position: 1.0,
                path_heading: 0.02,
                terminal_position: 10.0,
                terminal_heading: 0.5,
                effort: 0.0,
            };
            // A robot that has just let go stands inside the margin kept
            // from the footprint it held (and may stand so by a wall): the
            // path leaves from there, its clearance rising to the margin
            // at 0.1 m a step, where one clearance for every step left it
            // no path and the fallback drove straight at the target, under
            // the object (the gray chair's robot, let go beside its rear
            // legs, drove along them 4 cm from the face).
            // With or without the object in the scene: a robot standing by
            // the chair it let go was left with no path at all (presolve:
            // every position it could reach in the first steps inside the
            // margin) and drove straight at its target, into a leg (the gray
            // chair's task 1, 2026-12-18). From a clear start every step
            // keeps `want`, as before.
            let want = robot.body_radius + PATH_MARGIN;
            let from = (scene.clearance([here[0], here[1]]) - 0.005).max(0.0);
            let clearances: Vec<f64> = (1..=horizon.steps).map(|h| want.min(from + 0.1 * h as f64)).collect();
            let t = Instant::now();
            let plan = nominal_traj_stepped(input.robot_pose, target, &horizon, &weights, &scene, &clearances)
                .ok()
                .and_then(|b| {
                    // A guide for pure pursuit needs no proof of optimality.
                    let settings = self
                        .planner
                        .settings
                        .with_gap(0.05, 1e-9)
                        .unwrap_or(self.planner.settings);
                    // The shortest route's sides as the first incumbent: the
                    // search's own first dives round furniture ended on poor
                    // ones (gaps near 98 % at the node limit), and these
                    // solves were a quarter of the MPC's solve time and most
                    // of the LQR baseline's (docs/controller.md, sixteenth pass).
                    let warm = scene
                        .route([here[0], here[1]], [target[0], target[1]], want)
                        .and_then(|route| {
                            let spacing = horizon.rate[0] * horizon.dt;
                            let positions: Option<Vec<[f64; 2]>> =
                                (0..=horizon.steps).map(|h| along(&route, spacing * h as f64)).collect();
                            positions.map(|p| b.warm_start_along(&p))
                        });
                    b.solve(
                        self.planner.config.path_node_solver.solver().as_mut(),
                        &settings,
                        warm.as_ref(),
                    )
                    .ok()
                    .map(|p| (p, warm.is_some()))
                });
            let plan = plan.map(|(p, warm)| {
                self.planner.log.record(&p, warm, t.elapsed());
                p
            });
            self.path = plan.filter(|p| !p.states.is_empty()).map(|p| (p.poses(), 0, target));
        }
        match &mut self.path {
            Some((poses, age, _)) => {
                *age += 1;
                // Pure pursuit: the first planned pose at least 0.3 m away
                // beyond the one nearest the robot (the path may be seconds
                // old, its start behind the robot).
                let dist = |p: &[f64; 3]| (p[0] - here[0]).hypot(p[1] - here[1]);
                let nearest = (0..poses.len())
                    .min_by(|&a, &b| dist(&poses[a]).total_cmp(&dist(&poses[b])))
                    .unwrap_or(0);
                // Index `poses.len()` stands for the target itself.
                let pose_at = |k: usize| poses.get(k).copied().unwrap_or(target);
                let last = poses[nearest..]
                    .iter()
                    .position(|p| dist(p) > 0.3)
                    .map_or(poses.len(), |k| nearest + k);
                let w = if self.planner.config.avoid_legs {
                    // The chord to it must pass the object's legs: near the
                    // object's corners a 0.3 m chord cuts inside the knots'
                    // margin, so take the farthest pose up to it whose chord
                    // is clear, or the next pose.
                    let from = Vec2::new(here[0], here[1]);
                    let clear = |p: &[f64; 3]| {
                        let to = Vec2::new(p[0], p[1]);
                        let gap = self
                            .planner
                            .object
                            .sweep_gap(input.object_pose, from, to, robot.body_radius, None);
                        gap >= CHORD_MARGIN
                    };
                    let first = (nearest + 1).min(last);
                    (first..=last)
                        .rev()
                        .map(pose_at)
                        .find(clear)
                        .unwrap_or_else(|| pose_at(first))
                } else {
                    pose_at(last)
                };
                go_to(&robot, here, w)
            }
            None => go_to(&robot, input.robot_pose, target),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grown_rectangle_is_the_rectangle_with_every_side_moved_out() {
        let g = grown(&[[-0.2, -0.45], [0.2, -0.45], [0.2, 0.45], [-0.2, 0.45]], 0.05);
        let want = [[-0.25, -0.5], [0.25, -0.5], [0.25, 0.5], [-0.25, 0.5]];
        for (p, w) in g.iter().zip(want) {
            assert!(
                (p.x - w[0]).abs() < 1e-12 && (p.y - w[1]).abs() < 1e-12,
                "{p:?} vs {w:?}"
            );
        }
        // A triangle's sides move out by d too: each edge's line is d further.
        let tri = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        let g = grown(&tri, 0.1);
        for k in 0..3 {
            let (a, b) = (
                Vec2::new(tri[k][0], tri[k][1]),
                Vec2::new(tri[(k + 1) % 3][0], tri[(k + 1) % 3][1]),
            );
            let e = (b - a).normalize();
            let n = Vec2::new(e.y, -e.x);
            for p in [g[k], g[(k + 1) % 3]] {
                assert!((n.dot(&(p - a)) - 0.1).abs() < 1e-12);
            }
        }
    }
}
