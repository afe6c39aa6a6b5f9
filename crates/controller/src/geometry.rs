//! Planar geometry of grasping: legs in the world, approach headings, grasp poses, the
//! stuck-between-legs test, and steering the gripper point.

use caster_model::{Create2, MAX_COORDINATE, Twist, Vec2, inside_convex_ccw, wrap_angle};

/// The object as the controller sees it: legs, centre of mass, footprint.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectGeometry {
    /// Leg positions in the object frame [m].
    pub legs: Vec<Vec2<f64>>,
    /// Whether each leg can be grasped.
    pub graspable: Vec<bool>,
    /// Each leg's radius [m].
    pub leg_radius: Vec<f64>,
    /// Centre of mass in the object frame [m] (for approach directions).
    pub com: Vec2<f64>,
    /// Largest distance of a footprint vertex from the object frame's origin [m].
    pub radius: f64,
    /// Footprint vertices in the object frame [m].
    pub footprint: Vec<Vec2<f64>>,
    /// The gripper's lateral force limit for this object [N].
    pub lateral_force_max: f64,
}

/// Rotates `v` by `theta`.
pub fn rot(theta: f64, v: Vec2<f64>) -> Vec2<f64> {
    let (s, c) = theta.sin_cos();
    Vec2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// World position of an object-frame point for an object at `pose`.
pub fn to_world(pose: [f64; 3], p: Vec2<f64>) -> Vec2<f64> {
    Vec2::new(pose[0], pose[1]) + rot(pose[2], p)
}

impl ObjectGeometry {
    /// Checks what the controller's geometry assumes: at least one leg, each
    /// with a grasp flag and a non-negative radius, a footprint of three or
    /// more vertices, and every coordinate, radius and limit finite. An
    /// infinite vertex would make the edge scans sample forever. The
    /// error names the field.
    pub fn validate(&self) -> Result<(), String> {
        // Finite and within the model crate's coordinate cap: a footprint of
        // 1e12 m is finite, and the guards' sampling along its edges would
        // never end.
        let finite = |v: &Vec2<f64>| v.x.abs() <= MAX_COORDINATE && v.y.abs() <= MAX_COORDINATE;
        if self.legs.is_empty() {
            return Err("object.legs: none".into());
        }
        if self.graspable.len() != self.legs.len() || self.leg_radius.len() != self.legs.len() {
            return Err(format!(
                "object: {} legs, but {} graspable flags and {} leg radii",
                self.legs.len(),
                self.graspable.len(),
                self.leg_radius.len()
            ));
        }
        if let Some(i) = self.legs.iter().position(|l| !finite(l)) {
            return Err(format!(
                "object.legs[{i}]: {:?} is not finite within ±{MAX_COORDINATE} m",
                self.legs[i]
            ));
        }
        if let Some(i) = self.leg_radius.iter().position(|r| !(r.is_finite() && *r >= 0.0)) {
            return Err(format!(
                "object.leg_radius[{i}]: {} must be finite and non-negative",
                self.leg_radius[i]
            ));
        }
        if self.footprint.len() < 3 {
            return Err(format!(
                "object.footprint: {} vertices, at least 3 needed",
                self.footprint.len()
            ));
        }
        if let Some(i) = self.footprint.iter().position(|v| !finite(v)) {
            return Err(format!(
                "object.footprint[{i}]: {:?} is not finite within ±{MAX_COORDINATE} m",
                self.footprint[i]
            ));
        }
        if !finite(&self.com) {
            return Err(format!(
                "object.com: {:?} is not finite within ±{MAX_COORDINATE} m",
                self.com
            ));
        }
        for (field, value, cap) in [
            ("object.radius", self.radius, MAX_COORDINATE),
            ("object.lateral_force_max", self.lateral_force_max, Create2::MAX_FORCE),
        ] {
            if !(value.is_finite() && value > 0.0 && value <= cap) {
                return Err(format!("{field}: {value} must be finite, positive and at most {cap}"));
            }
        }
        if !self.graspable.iter().any(|g| *g) {
            return Err("object.graspable: no leg can be grasped, so Algorithm 1 has nothing to choose".into());
        }
        Ok(())
    }

    /// How far the footprint reaches along the unit world direction `n` at
    /// heading `theta`, either way: max over vertices c of |n · R(θ) c|. An
    /// origin outside a convex obstacle's face-offset (square-cornered)
    /// inflation by at least this for every face normal has every vertex
    /// outside the obstacle.
    pub fn reach(&self, theta: f64, n: [f64; 2]) -> f64 {
        self.footprint
            .iter()
            .map(|c| {
                let w = rot(theta, *c);
                (n[0] * w.x + n[1] * w.y).abs()
            })
            .fold(0.0, f64::max)
    }

    /// Whether the world point `p` lies within the footprint (convex and
    /// counter-clockwise, as `caster_model::check_convex_ccw` checked it
    /// for every scenario's object; a clockwise one covers nothing) of the
    /// object at `object`, its edges included: the robot's centre there is
    /// under it.
    pub fn covers(&self, object: [f64; 3], p: Vec2<f64>) -> bool {
        let local = rot(-object[2], p - Vec2::new(object[0], object[1]));
        inside_convex_ccw(&self.footprint, local.into())
    }

    /// The inward approach heading to `leg` relative to the object frame: the
    /// robot comes from outside, along the leg's radial direction from the
    /// centre of mass, heading inwards.
    pub fn approach(&self, leg: usize) -> f64 {
        let r = self.legs[leg] - self.com;
        wrap_angle(r.y.atan2(r.x) + std::f64::consts::PI)
    }

    /// The robot pose whose gripper point is on `leg` with world heading
    /// `heading`, `back` metres further back along it.
    pub fn grasp_pose(&self, object: [f64; 3], leg: usize, heading: f64, robot: &Create2, back: f64) -> [f64; 3] {
        let l = to_world(object, self.legs[leg]);
        let e = Vec2::new(heading.cos(), heading.sin());
        let p = l - e * (robot.gripper_offset + back);
        [p.x, p.y, heading]
    }

    /// The gap [m] between a robot body of `body_radius` centred at `centre`
    /// and the nearest leg of the object at `object`, negative when they
    /// overlap; `except` leaves one leg out.
    pub fn leg_gap(&self, object: [f64; 3], centre: Vec2<f64>, body_radius: f64, except: Option<usize>) -> f64 {
        self.sweep_gap(object, centre, centre, body_radius, except)
    }

    /// [`leg_gap`](Self::leg_gap) for the body swept along the segment
    /// from `a` to `b`: the least over the segment.
    pub fn sweep_gap(
        &self,
        object: [f64; 3],
        a: Vec2<f64>,
        b: Vec2<f64>,
        body_radius: f64,
        except: Option<usize>,
    ) -> f64 {
        (0..self.legs.len())
            .filter(|&i| Some(i) != except)
            .map(|i| segment_distance(to_world(object, self.legs[i]), a, b) - self.leg_radius[i] - body_radius)
            .fold(f64::INFINITY, f64::min)
    }

    /// Legs in angular order around the centre of mass, so consecutive ones
    /// are neighbours on the footprint.
    fn ring(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.legs.len()).collect();
        let angle = |i: usize| {
            let r = self.legs[i] - self.com;
            r.y.atan2(r.x)
        };
        order.sort_by(|a, b| angle(*a).total_cmp(&angle(*b)));
        order
    }

    /// `check_limits`: whether the robot, holding `leg`, is about to get stuck
    /// between two legs (its body within `margin` of the segment between two
    /// neighbouring legs), or is turned more than `max_angle` from the leg's
    /// inward direction, where the gripper can no longer push usefully.
    pub fn out_of_limits(
        &self,
        object: [f64; 3],
        robot_pose: [f64; 3],
        leg: usize,
        robot: &Create2,
        margin: f64,
        max_angle: f64,
    ) -> bool {
        let c = Vec2::new(robot_pose[0], robot_pose[1]);
        let ring = self.ring();
        for k in 0..ring.len() {
            let (i, j) = (ring[k], ring[(k + 1) % ring.len()]);
            if i == j {
                continue;
            }
            let (a, b) = (to_world(object, self.legs[i]), to_world(object, self.legs[j]));
            if segment_distance(c, a, b) < robot.body_radius + margin {
                return true;
            }
        }
        let inward = object[2] + self.approach(leg);
        wrap_angle(robot_pose[2] - inward).abs() > max_angle
    }
}

/// Distance from `p` to the segment ab.
pub fn segment_distance(p: Vec2<f64>, a: Vec2<f64>, b: Vec2<f64>) -> f64 {
    let ab = b - a;
    let t = if ab.norm_squared() > 0.0 {
        ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// Where the gripper should be one period on while it holds a leg: moved by
/// the leg's planned displacement `now → next`, plus the fraction `gain` of
/// its measured offset from the leg now. Gain 1 aims at the planned leg
/// position itself; gain 0 follows the plan open loop.
pub fn grasp_target(gripper: Vec2<f64>, now: Vec2<f64>, next: Vec2<f64>, gain: f64) -> Vec2<f64> {
    // Written as the offset left over, so that gain 1 gives `next` to the
    // last bit and the default reproduces the runs made before the gain.
    next + (gripper - now) * (1.0 - gain)
}

/// The command that moves the gripper point from where it is to `target`
/// in one period `dt`: the point `d` ahead of the axle moves as
/// ġ = v e + ω d n, which is invertible for d > 0; then clipped to the limits.
pub fn steer_gripper(robot: &Create2, pose: [f64; 3], target: Vec2<f64>, dt: f64) -> Twist {
    let g = robot.gripper_point(pose);
    let want = (target - g) / dt;
    let (s, c) = pose[2].sin_cos();
    let v = c * want.x + s * want.y;
    let omega = (-s * want.x + c * want.y) / robot.gripper_offset;
    robot.clip(Twist { v, omega })
}

/// A go-to-pose command: turn towards the target, drive, then turn to its
/// heading; clipped to the limits. The fallback when `opt_motion` has no plan.
pub fn go_to(robot: &Create2, pose: [f64; 3], target: [f64; 3]) -> Twist {
    let d = Vec2::new(target[0] - pose[0], target[1] - pose[1]);
    let dist = d.norm();
    let (v, omega) = if dist > 0.03 {
        let bearing = wrap_angle(d.y.atan2(d.x) - pose[2]);
        // Reverse when the target is behind: the Create2 drives both ways.
        let (bearing, sign) = if bearing.abs() > std::f64::consts::FRAC_PI_2 {
            (wrap_angle(bearing + std::f64::consts::PI), -1.0)
        } else {
            (bearing, 1.0)
        };
        let v = if bearing.abs() < 0.3 {
            sign * (0.8 * dist).min(0.3)
        } else {
            0.0
        };
        (v, 2.0 * bearing)
    } else {
        (0.0, 2.0 * wrap_angle(target[2] - pose[2]))
    };
    robot.clip(Twist { v, omega })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn a_geometry_with_a_missing_or_non_finite_part_is_refused_by_field() {
        assert_eq!(chair().validate(), Ok(()));
        let refused = |edit: fn(&mut ObjectGeometry)| {
            let mut g = chair();
            edit(&mut g);
            g.validate().expect_err("refused")
        };
        assert!(refused(|g| g.legs.clear()).contains("object.legs"));
        assert!(
            refused(|g| {
                g.leg_radius.pop();
            })
            .contains("leg radii")
        );
        assert!(refused(|g| g.legs[1].y = f64::NAN).contains("object.legs[1]"));
        assert!(refused(|g| g.leg_radius[0] = -0.01).contains("object.leg_radius[0]"));
        assert!(refused(|g| g.footprint.truncate(2)).contains("at least 3"));
        assert!(refused(|g| g.footprint[0].x = f64::NEG_INFINITY).contains("object.footprint[0]"));
        assert!(refused(|g| g.radius = f64::INFINITY).contains("object.radius"));
        assert!(refused(|g| g.com.x = f64::NAN).contains("object.com"));
    }

    #[test]
    fn the_grasp_target_interpolates_between_the_plan_and_the_planned_leg() {
        let (gripper, now, next) = (Vec2::new(1.0, 2.0), Vec2::new(1.004, 1.997), Vec2::new(1.02, 2.01));
        // Gain 1: the planned leg position exactly, whatever the offset.
        assert_eq!(grasp_target(gripper, now, next, 1.0), next);
        // Gain 0: the gripper moved by the planned displacement alone.
        let open = grasp_target(gripper, now, next, 0.0);
        assert!((open - gripper - (next - now)).norm() < 1e-15);
        // Between: the offset that remains is (1 - gain) of the one now.
        let half = grasp_target(gripper, now, next, 0.25);
        let left = (next - half) - (now - gripper) * 0.75;
        assert!(left.norm() < 1e-15, "{left}");
    }

    #[test]
    fn a_point_is_under_the_footprint_by_its_faces_at_the_objects_pose() {
        let g = chair();
        // The 0.5 m square turned 45°: its corners on the axes, 0.354 m out.
        let pose = [1.0, 2.0, std::f64::consts::FRAC_PI_4];
        let at = |x: f64, y: f64| g.covers(pose, Vec2::new(1.0 + x, 2.0 + y));
        assert!(at(0.0, 0.0));
        assert!(at(0.34, 0.0) && at(0.0, -0.34));
        assert!(!at(0.36, 0.0) && !at(0.0, 0.36));
        // Unturned, (0.3, 0.0) would be outside; turned, (0.2, 0.2) is.
        assert!(at(0.3, 0.0) && !at(0.2, 0.2));
        // On an edge: inside.
        assert!(g.covers([0.0, 0.0, 0.0], Vec2::new(0.25, 0.1)));
    }

    /// The Create2 of scenarios/robot.toml, for the crate's unit tests.
    pub(crate) fn robot() -> Create2 {
        Create2 {
            max_speed: 0.5,
            max_radius: 2.0,
            wheel_base: 0.235,
            body_radius: 0.17,
            gripper_offset: 0.25,
            axial_force_max: 20.0,
            lateral_force_max: 3.0,
        }
    }

    fn chair() -> ObjectGeometry {
        ObjectGeometry {
            legs: vec![
                Vec2::new(-0.22, 0.22),
                Vec2::new(0.22, 0.22),
                Vec2::new(-0.22, -0.22),
                Vec2::new(0.22, -0.22),
            ],
            graspable: vec![true; 4],
            leg_radius: vec![0.019; 4],
            com: Vec2::zeros(),
            radius: 0.25 * 2f64.sqrt(),
            footprint: vec![
                Vec2::new(-0.25, -0.25),
                Vec2::new(0.25, -0.25),
                Vec2::new(0.25, 0.25),
                Vec2::new(-0.25, 0.25),
            ],
            lateral_force_max: 3.0,
        }
    }

    #[test]
    fn reach_is_the_half_side_square_on_and_the_half_diagonal_at_45_degrees() {
        let g = chair();
        assert!((g.reach(0.0, [1.0, 0.0]) - 0.25).abs() < 1e-12);
        assert!((g.reach(0.3, [0.0, -1.0]) - 0.25 * (0.3f64.cos() + 0.3f64.sin())).abs() < 1e-12);
        assert!((g.reach(std::f64::consts::FRAC_PI_4, [1.0, 0.0]) - g.radius).abs() < 1e-12);
        // Never more than the circumradius, whatever the heading and face.
        for k in 0..50 {
            let (t, a) = (0.13 * k as f64, 0.29 * k as f64);
            assert!(g.reach(t, [a.cos(), a.sin()]) <= g.radius + 1e-12);
        }
    }

    #[test]
    fn segment_distance_by_hand() {
        let (a, b) = (Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0));
        assert!((segment_distance(Vec2::new(1.0, 0.5), a, b) - 0.5).abs() < 1e-12);
        assert!((segment_distance(Vec2::new(-1.0, 0.0), a, b) - 1.0).abs() < 1e-12);
        assert!((segment_distance(Vec2::new(3.0, 1.0), a, b) - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn check_limits_fires_as_the_body_nears_the_segment_between_two_legs() {
        let (g, r) = (chair(), robot());
        let object = [0.0, 0.0, 0.0];
        // Holding the rear-left leg from outside along its diagonal: clear.
        let heading = g.approach(2);
        let pose = g.grasp_pose(object, 2, heading, &r, 0.0);
        assert!(!g.out_of_limits(object, pose, 2, &r, 0.03, 1.2));
        // Turned to face −x: the body now sits on the rear edge, between the two rear legs.
        let swung = g.grasp_pose(object, 2, std::f64::consts::PI, &r, 0.0);
        let c = Vec2::new(swung[0], swung[1]);
        let d = segment_distance(c, Vec2::new(-0.22, -0.22), Vec2::new(0.22, -0.22));
        assert!(d < 0.2, "the body is {d} from the rear edge");
        assert!(g.out_of_limits(object, swung, 2, &r, 0.03, 3.0));
    }

    #[test]
    fn leg_gap_is_the_distance_between_body_and_leg_edges_and_sweep_gap_its_least_along_a_segment() {
        let (g, r) = (chair(), robot());
        // From (0, 0.6) the front legs (±0.22, 0.22) are √(0.22² + 0.38²) away.
        let d = (0.22f64.powi(2) + 0.38f64.powi(2)).sqrt() - 0.019 - 0.17;
        let gap = g.leg_gap([0.0, 0.0, 0.0], Vec2::new(0.0, 0.6), r.body_radius, None);
        assert!((gap - d).abs() < 1e-12);
        // Turned by π/2 the chair's legs are the same set; moved, it moves.
        let turned = g.leg_gap(
            [0.0, 0.0, std::f64::consts::FRAC_PI_2],
            Vec2::new(0.0, 0.6),
            r.body_radius,
            None,
        );
        assert!((turned - d).abs() < 1e-12);
        let moved = g.leg_gap([1.0, 0.0, 0.0], Vec2::new(1.0, 0.6), r.body_radius, None);
        assert!((moved - d).abs() < 1e-12);
        // Inside a leg it is negative; leaving that leg out, the next one counts.
        let on = Vec2::new(-0.22, 0.22 + 0.1);
        assert!((g.leg_gap([0.0; 3], on, r.body_radius, None) - (0.1 - 0.189)).abs() < 1e-12);
        assert!(g.leg_gap([0.0; 3], on, r.body_radius, Some(0)) > 0.0);
        // Swept 0.3 m above the front legs, from beyond one to beyond the other.
        let (a, b) = (Vec2::new(-0.6, 0.52), Vec2::new(0.6, 0.52));
        let swept = g.sweep_gap([0.0; 3], a, b, r.body_radius, None);
        assert!((swept - (0.3 - 0.189)).abs() < 1e-12);
        assert!(swept < g.leg_gap([0.0; 3], a, r.body_radius, None));
    }

    #[test]
    fn steering_reaches_a_reachable_gripper_target_in_one_period() {
        let r = robot();
        let pose = [1.0, 1.0, 0.3];
        let g = r.gripper_point(pose);
        let target = g + Vec2::new(0.01, 0.01);
        let cmd = steer_gripper(&r, pose, target, 0.1);
        let next: [f64; 3] = r.step(pose, cmd.v, cmd.omega, 0.1);
        let reached = r.gripper_point(next);
        assert!((reached - target).norm() < 2e-3, "{reached:?} vs {target:?}");
    }
}
