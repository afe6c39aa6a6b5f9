//! Every tunable of the controller in one typed config, with the documented defaults of docs/controller.md.

use serde::Deserialize;

/// A value that moves from `near` (object at its goal) to `far` (object
/// `far_distance` or more from it), linearly in the distance.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schedule {
    /// At the goal.
    pub near: f64,
    /// Far from the goal.
    pub far: f64,
}

impl Schedule {
    /// The value at fraction `s` ∈ [0, 1] of the way from near to far.
    pub fn at(&self, s: f64) -> f64 {
        self.near + (self.far - self.near) * s.clamp(0.0, 1.0)
    }
}

/// Which solver takes branch and bound's node relaxations.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NodeSolverChoice {
    /// [`caster_solver::ActiveSetNode`]: the dual active-set method on the
    /// condensed relaxation, with Clarabel for what it does not handle.
    #[default]
    ActiveSet,
    /// [`caster_solver::ClarabelNode`] on every relaxation.
    Clarabel,
}

impl NodeSolverChoice {
    /// A fresh solver of this kind.
    pub fn solver(self) -> Box<dyn caster_solver::NodeSolver> {
        match self {
            NodeSolverChoice::ActiveSet => Box::new(caster_solver::ActiveSetNode::default()),
            NodeSolverChoice::Clarabel => Box::new(caster_solver::ClarabelNode::default()),
        }
    }
}

/// The longest MPC horizon a configuration may ask for, in steps: the solver's
/// bound, 20 s at the default period, thirteen times the default's 15 steps.
pub const MAX_HORIZON: usize = caster_solver::MAX_HORIZON_STEPS;

/// The largest cost weight, cost or weight ratio a configuration may set.
pub const MAX_WEIGHT: f64 = 1e6;

/// The controller's configuration (the `[controller]` table of a scenario).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// MPC horizon H.
    pub horizon: usize,
    /// Control period dT [s].
    pub dt: f64,
    /// Object pose-rate limits (ẋ, ẏ, θ̇) for planning [m/s, m/s, rad/s].
    #[serde(deserialize_with = "caster_model::exact::array")]
    pub object_rate: [f64; 3],
    /// Distance at which the schedules reach their `far` values [m].
    pub far_distance: f64,
    /// ω1 on the object's path length, position part.
    pub path_position: f64,
    /// ω1 heading part, as a ratio of the position part (low far away).
    pub path_heading_ratio: Schedule,
    /// ω2 on the terminal position error.
    pub terminal_position: f64,
    /// ω2 heading part, as a ratio of the position part (rises near the goal).
    pub terminal_heading_ratio: Schedule,
    /// Effort weight on ‖u‖².
    pub effort: f64,
    /// Weight on the force's change per step ‖u_h − u_{h−1}‖², the first
    /// against the force last applied: keeps successive plans from flipping
    /// the leg's motion step to step (0 disables it).
    pub force_rate: f64,
    /// Cost of releasing and re-grasping another leg (high far from the goal).
    pub regrasp_cost: Schedule,
    /// Weight of the robot's straight-line distance to a grasp pose in c_motion [1/m].
    pub motion_cost_per_metre: f64,
    /// Cost of one repositioning action found by simulating a plan.
    pub reposition_cost: f64,
    /// Where the controller stops: position [m] and heading [rad]. A little
    /// inside the paper's goal region (0.1 m, 0.2 rad), so that measurement
    /// noise does not leave the true pose just outside it.
    #[serde(deserialize_with = "caster_model::exact::array")]
    pub goal_tolerance: [f64; 2],
    /// Grasp zone ε_r around the pre-grasp pose: position [m], heading [rad].
    #[serde(deserialize_with = "caster_model::exact::array")]
    pub grasp_zone: [f64; 2],
    /// How far behind the grasp pose the pre-grasp pose sits [m].
    pub pre_grasp_distance: f64,
    /// check_limits: the robot body may come no closer than this to the
    /// segment between two legs [m].
    pub stuck_margin: f64,
    /// check_limits: largest angle between the robot heading and the
    /// grasped leg's inward direction before repositioning [rad].
    pub max_grasp_angle: f64,
    /// Rerun Algorithm 1 after this many steps even without a change.
    pub replan_every: usize,
    /// "Change": the object left its planned tube by more than this [m].
    pub replan_tube: f64,
    /// Whether `check_limits` may send the robot to reposition near the
    /// force or geometry limits of the grasp (the paper's LQR baseline does
    /// not). Off by default since the fourth pass: with a learned posterior
    /// every release cost more than it saved (docs/controller.md).
    pub reposition: bool,
    /// With `avoid_legs`, whether a manipulation step about to press the
    /// body into a leg it does not hold repositions (true, the default) or
    /// stops the robot there (false; held back for a second, it changes
    /// leg). The paper's "about to get stuck between two legs".
    pub reposition_at_legs: bool,
    /// Release only once the object is this still: speed [m/s] and yaw
    /// rate [rad/s]. A released object keeps whatever momentum it had, and
    /// the point-mass model has no yaw friction of its own.
    #[serde(deserialize_with = "caster_model::exact::array")]
    pub settle_speed: [f64; 2],
    /// A grasp pose counts as reachable when the robot's body, grown by this,
    /// is clear of the room there [m].
    pub stand_margin: f64,
    /// The longest a repositioning may take before Algorithm 1 chooses
    /// afresh [s].
    pub reposition_time: f64,
    /// The longest the robot holds a stopped grasp waiting for the object to
    /// settle before it releases anyway [s].
    pub settle_time: f64,
    /// Manipulating one leg this long [s] without bringing the object
    /// `stall_progress` nearer its goal, or driving to one this long without
    /// coming `stall_progress` nearer its pre-grasp pose, the robot is stuck
    /// on that leg: Algorithm 1 chooses again, and for this long leaves the
    /// leg out unless no other will do (0 turns the test off). On the
    /// contact plant 211 of 800 MPC trials ended at the time limit in
    /// manipulation, many held for a minute or more where the plans no
    /// longer moved the object; on the `model` plant 9 of the gray chair's
    /// 50 in task 2 ended with the robot rocking beside a leg on its way to
    /// another (docs/controller.md, fifteenth pass).
    pub stall_time: f64,
    /// The progress that restarts `stall_time`'s clock [m]: the fall in
    /// position error plus heading error, a radian counting as the
    /// tolerance's ratio (`goal_tolerance` manipulating, `grasp_zone`
    /// driving), so that the tolerance's heading counts as its position.
    pub stall_progress: f64,
    /// Offset-free MPC: the weight in [0, 1] of each new one-step pose
    /// prediction error in the running estimate of a constant pose
    /// disturbance per step, which every manipulation plan then includes
    /// (0 turns it off). It removes the steady-state offset a model error
    /// otherwise leaves near the goal.
    pub disturbance_gain: f64,
    /// Whether the manipulation force box takes the robot's measured heading
    /// relative to the object (true) or the relative heading of the grasp
    /// Algorithm 1 chose (false, the default); docs/controller.md has both
    /// measured: the measured frame is better for the chairs and the rack
    /// and worse for the walker.
    pub measured_force_frame: bool,
    /// Whether the robot keeps its body out of the object's legs: its path
    /// keeps `OBJECT_PATH_MARGIN` more from the footprint and rises to its
    /// margin from a start inside it, pure pursuit's chords and the motion
    /// commands keep clear of the legs, and a manipulation step about to
    /// press the body into a leg repositions (`reposition_at_legs`). Off
    /// by default: on the `model` plant, where nothing stops the body, the
    /// controller without it passes through legs, and with it loses more
    /// trials than it saves (docs/controller.md, tenth pass). Without it,
    /// the motion commands still keep clear of the legs of an object
    /// within 8 cm of the room, where a bump can push it into the room,
    /// and a robot wedged between legs may push through them
    /// (twenty-seventh pass).
    pub avoid_legs: bool,
    /// The fraction in (0, 1] of the gripper's axial and lateral force
    /// limits the manipulation plans may use. The grasp slips at the
    /// lateral limit, and a plan that uses all of it slips at the first
    /// error in the model or the force (docs/controller.md).
    pub force_fraction: f64,
    /// The fraction in (0, 1] of the same limits the attempts after the
    /// first may use: once the nominal headings have no plan keeping every
    /// clearance, the object is turning in its margin beside the room, and
    /// the force that stops the turn is worth the risk of a slip. At 0.6
    /// the blue chair, turning about its held leg in task 3's corner,
    /// could not be braked (docs/controller.md, thirtieth pass).
    pub fallback_force_fraction: f64,
    /// The fraction in [0, 1] of the gripper's measured offset from the held
    /// leg that one period's command corrects, on top of the planned leg
    /// displacement. At 1 the whole offset, mostly mocap noise of a few
    /// millimetres, is corrected in one 0.1 s period, which shakes the held
    /// object. A lower gain succeeds more often on both plants, but the
    /// contact plant's collisions rise with it, so 1 stays the default
    /// (docs/controller.md, twenty-second pass).
    pub grasp_gain: f64,
    /// Soft clearances: when a manipulation plan keeping every clearance
    /// exactly is infeasible, plan again letting each step come up to
    /// `clearance_slack` nearer the room, at this cost per metre per step
    /// (0 keeps the clearances hard and leaves such a step without a plan).
    pub clearance_penalty: f64,
    /// The most a soft-clearance plan may come nearer than the clearance [m].
    pub clearance_slack: f64,
    /// How much more than its margin a manipulation plan keeps from the
    /// room where it can [m]: a soft band, at `preferred_clearance_penalty`
    /// per metre per step, on top of the hard margin (0 = off). With the
    /// hard 3 cm alone the plans hugged the furniture they passed, and one
    /// step the model had not foreseen put the object into it (the blue
    /// chair along the bed's foot in task 2; docs/controller.md, twelfth
    /// pass).
    pub preferred_clearance: f64,
    /// Cost per metre per step of coming inside `preferred_clearance`.
    pub preferred_clearance_penalty: f64,
    /// Branch and bound stops once its incumbent is within this relative
    /// gap of the best bound, in [0, 1). Plans are replanned every period,
    /// so proving the last per cent of optimality buys nothing: at 1e-4 a
    /// walker step near the bed took the whole node limit (300 nodes,
    /// 0.5 s) to close gaps of 1–8 % (docs/controller.md, sixth pass).
    pub mip_gap: f64,
    /// Keep the manipulation plans' clearances face by face between the
    /// footprint, turned to each step's nominal heading, and the room
    /// (`solver::Footprint`), instead of as one disk about the origin whose
    /// radius is the worst face's reach. The disk asks a long object for
    /// its reach across the room's other faces too, so beside furniture it
    /// is clamped down to what the start has and keeps no margin at all.
    pub footprint_clearance: bool,
    /// With `footprint_clearance`, each step keeps its margin for every
    /// heading within this of its nominal one [rad]: room for the plan to
    /// turn off the nominal headings, and the object off the plan.
    pub heading_band: f64,
    /// With `footprint_clearance`, when no plan keeps the obstacles' faces
    /// alone, plan again with the footprint's own faces as separating lines
    /// too (`solver::Footprint::own_faces`), whose clearances the
    /// obstacles' faces alone overstate off their corners, at several
    /// times the nodes.
    pub own_faces: bool,
    /// The most branch-and-bound nodes a solve may take. A node limit, not a
    /// time limit, so that the same seed gives the same run on any machine.
    pub node_limit: usize,
    /// Branch and bound also stops once this many nodes have gone by
    /// without a better incumbent (0 = never). The warm start, the previous
    /// plan shifted, is usually the incumbent a solve ends on: of 112
    /// manipulation solves that took the whole node limit, 106 never
    /// improved on it, and they were half of all manipulation solve time
    /// (docs/controller.md, sixteenth pass).
    pub mip_stall_nodes: usize,
    /// The node relaxations' solver. Both give the same relaxations to
    /// within their tolerances (the solver's `active_set` tests); the
    /// active-set one takes about half the time (docs/PERFORMANCE.md).
    pub node_solver: NodeSolverChoice,
    /// The node solver of the robot's own path guide (`nominal_traj_stepped`
    /// round the room and the released object). Its hard instances end at
    /// the node limit with gaps near 98 %, and there Clarabel's interior
    /// relaxations led best-first search to better incumbents: on the gray
    /// chair's task 1 after a lost grasp, 5.46 against 11.39 at one replan,
    /// and 8 of 8 trials against 5 of 8 reached the next leg
    /// (docs/controller.md, fourteenth pass). The path is replanned every 5 s
    /// at most, so its cost is small either way.
    pub path_node_solver: NodeSolverChoice,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            horizon: 15,
            dt: 0.1,
            object_rate: [0.3, 0.3, 0.6],
            far_distance: 1.0,
            path_position: 1.0,
            path_heading_ratio: Schedule { near: 0.5, far: 0.02 },
            terminal_position: 10.0,
            terminal_heading_ratio: Schedule { near: 1.0, far: 0.05 },
            effort: 1e-4,
            force_rate: 0.01,
            regrasp_cost: Schedule { near: 2.0, far: 50.0 },
            motion_cost_per_metre: 1.0,
            reposition_cost: 5.0,
            goal_tolerance: [0.08, 0.16],
            grasp_zone: [0.04, 0.15],
            pre_grasp_distance: 0.12,
            stuck_margin: 0.03,
            max_grasp_angle: 1.2,
            replan_every: 20,
            replan_tube: 0.1,
            reposition: false,
            reposition_at_legs: true,
            settle_speed: [0.02, 0.05],
            settle_time: 2.0,
            stall_time: 20.0,
            stall_progress: 0.05,
            reposition_time: 20.0,
            stand_margin: 0.05,
            disturbance_gain: 0.3,
            measured_force_frame: false,
            avoid_legs: false,
            force_fraction: 0.6,
            fallback_force_fraction: 0.9,
            grasp_gain: 1.0,
            clearance_penalty: 1000.0,
            clearance_slack: 0.05,
            preferred_clearance: 0.07,
            preferred_clearance_penalty: 100.0,
            mip_gap: 0.02,
            node_limit: 300,
            mip_stall_nodes: 50,
            node_solver: NodeSolverChoice::ActiveSet,
            path_node_solver: NodeSolverChoice::Clarabel,
            footprint_clearance: true,
            heading_band: 0.1,
            own_faces: true,
        }
    }
}

impl ControllerConfig {
    /// Checks every value is finite and in range.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("dt", self.dt),
            ("far_distance", self.far_distance),
            ("path_position", self.path_position),
            ("terminal_position", self.terminal_position),
            ("pre_grasp_distance", self.pre_grasp_distance),
            ("max_grasp_angle", self.max_grasp_angle),
            ("replan_tube", self.replan_tube),
            ("settle_time", self.settle_time),
            ("reposition_time", self.reposition_time),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("controller.{name} = {v} must be finite and positive"));
            }
        }
        // The plan's cost terms are weighed against each other, the least
        // (effort, 1e-4) against the largest (clearance_penalty, 1e3); a
        // weight past MAX_WEIGHT would swamp the rest beyond what the node
        // solvers' 1e-8 tolerances resolve, and is almost surely a typo.
        let weights = [
            ("path_position", self.path_position),
            ("terminal_position", self.terminal_position),
            ("effort", self.effort),
            ("force_rate", self.force_rate),
            ("clearance_penalty", self.clearance_penalty),
            ("preferred_clearance_penalty", self.preferred_clearance_penalty),
            ("motion_cost_per_metre", self.motion_cost_per_metre),
            ("reposition_cost", self.reposition_cost),
            ("path_heading_ratio.near", self.path_heading_ratio.near),
            ("path_heading_ratio.far", self.path_heading_ratio.far),
            ("terminal_heading_ratio.near", self.terminal_heading_ratio.near),
            ("terminal_heading_ratio.far", self.terminal_heading_ratio.far),
            ("regrasp_cost.near", self.regrasp_cost.near),
            ("regrasp_cost.far", self.regrasp_cost.far),
        ];
        let non_negative = [
            ("clearance_slack", self.clearance_slack),
            ("preferred_clearance", self.preferred_clearance),
            ("heading_band", self.heading_band),
            ("stuck_margin", self.stuck_margin),
            ("stand_margin", self.stand_margin),
            ("stall_time", self.stall_time),
        ];
        for (name, v) in non_negative.into_iter().chain(weights) {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("controller.{name} = {v} must be finite and ≥ 0"));
            }
        }
        for (name, v) in weights {
            if v > MAX_WEIGHT {
                return Err(format!(
                    "controller.{name} = {v:e} is more than the largest weight accepted, {MAX_WEIGHT:e}"
                ));
            }
        }
        // Angles past a half turn mean nothing here (a heading error or band
        // of π already takes every heading); past it the value is almost
        // surely in degrees.
        for (name, v) in [
            ("max_grasp_angle", self.max_grasp_angle),
            ("heading_band", self.heading_band),
            ("grasp_zone[1]", self.grasp_zone[1]),
            ("goal_tolerance[1]", self.goal_tolerance[1]),
        ] {
            if v > std::f64::consts::PI {
                return Err(format!(
                    "controller.{name} = {v} rad is more than π; angles are in radians, not degrees"
                ));
            }
        }
        if !(0.0..=1.0).contains(&self.disturbance_gain) {
            return Err(format!(
                "controller.disturbance_gain = {} must be in [0, 1]",
                self.disturbance_gain
            ));
        }
        if !(0.0..=1.0).contains(&self.grasp_gain) {
            return Err(format!("controller.grasp_gain = {} must be in [0, 1]", self.grasp_gain));
        }
        for (field, value) in [
            ("force_fraction", self.force_fraction),
            ("fallback_force_fraction", self.fallback_force_fraction),
        ] {
            if !(value > 0.0 && value <= 1.0) {
                return Err(format!("controller.{field} = {value} must be in (0, 1]"));
            }
        }
        for (field, value) in [
            ("horizon", self.horizon),
            ("replan_every", self.replan_every),
            ("node_limit", self.node_limit),
        ] {
            if value == 0 {
                return Err(format!("controller.{field} = 0 must be at least 1"));
            }
        }
        if self.horizon > MAX_HORIZON {
            return Err(format!(
                "controller.horizon = {} is more than {MAX_HORIZON} steps: the MIQP's dense condensed \
                 Hessian grows as the square of it (5000 steps asked for 33 GB)",
                self.horizon
            ));
        }
        if !(0.0..1.0).contains(&self.mip_gap) {
            return Err(format!("controller.mip_gap = {} must be in [0, 1)", self.mip_gap));
        }
        for (name, v) in [
            ("object_rate", &self.object_rate[..]),
            ("goal_tolerance", &self.goal_tolerance[..]),
            ("grasp_zone", &self.grasp_zone[..]),
            ("settle_speed", &self.settle_speed[..]),
            ("stall_progress", &[self.stall_progress][..]),
        ] {
            if !v.iter().all(|x| x.is_finite() && *x > 0.0) {
                return Err(format!("controller.{name} = {v:?} must be finite and positive"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::ControllerConfig;

    #[test]
    fn a_weight_past_the_cap_is_refused_by_name() {
        let at_cap = ControllerConfig {
            clearance_penalty: super::MAX_WEIGHT,
            ..ControllerConfig::default()
        };
        assert!(at_cap.validate().is_ok());
        let c = ControllerConfig {
            clearance_penalty: 1e300,
            ..ControllerConfig::default()
        };
        assert!(
            c.validate()
                .unwrap_err()
                .contains("controller.clearance_penalty = 1e300 is more than the largest weight accepted")
        );
        let mut c = ControllerConfig::default();
        c.regrasp_cost.far = 2e6;
        assert!(c.validate().unwrap_err().contains("controller.regrasp_cost.far"));
    }

    #[test]
    fn an_angle_in_degrees_is_refused_by_name() {
        let c = ControllerConfig {
            max_grasp_angle: 12.0,
            ..ControllerConfig::default()
        };
        assert!(
            c.validate()
                .unwrap_err()
                .contains("controller.max_grasp_angle = 12 rad")
        );
        let c = ControllerConfig {
            heading_band: 10.0,
            ..ControllerConfig::default()
        };
        assert!(c.validate().unwrap_err().contains("controller.heading_band"));
        let c = ControllerConfig {
            goal_tolerance: [0.08, 11.0],
            ..ControllerConfig::default()
        };
        assert!(c.validate().unwrap_err().contains("goal_tolerance[1]"));
        let c = ControllerConfig {
            max_grasp_angle: std::f64::consts::PI,
            ..ControllerConfig::default()
        };
        assert!(c.validate().is_ok(), "a half turn itself is taken");
    }

    #[test]
    fn the_defaults_validate_and_a_bad_disturbance_gain_is_named() {
        assert!(ControllerConfig::default().validate().is_ok());
        for bad in [-0.1, 1.5, f64::NAN] {
            let c = ControllerConfig {
                disturbance_gain: bad,
                ..ControllerConfig::default()
            };
            let err = c.validate().unwrap_err();
            assert!(err.contains("disturbance_gain"), "{err}");
        }
        let off = ControllerConfig {
            disturbance_gain: 0.0,
            ..ControllerConfig::default()
        };
        assert!(off.validate().is_ok());
        for bad in [0.0, 1.2, f64::NAN] {
            let c = ControllerConfig {
                force_fraction: bad,
                ..ControllerConfig::default()
            };
            assert!(c.validate().unwrap_err().contains("force_fraction"));
            let c = ControllerConfig {
                fallback_force_fraction: bad,
                ..ControllerConfig::default()
            };
            assert!(c.validate().unwrap_err().contains("controller.fallback_force_fraction"));
        }
        for bad in [-0.5, 1.01, f64::NAN] {
            let c = ControllerConfig {
                grasp_gain: bad,
                ..ControllerConfig::default()
            };
            assert!(c.validate().unwrap_err().contains("grasp_gain"));
        }
        for horizon in [0, super::MAX_HORIZON + 1, 5000] {
            let c = ControllerConfig {
                horizon,
                ..ControllerConfig::default()
            };
            assert!(c.validate().unwrap_err().contains("controller.horizon"));
        }
        let longest = ControllerConfig {
            horizon: super::MAX_HORIZON,
            ..ControllerConfig::default()
        };
        assert!(longest.validate().is_ok());
        for (time, progress, field) in [
            (-1.0, 0.05, "stall_time"),
            (f64::NAN, 0.05, "stall_time"),
            (20.0, 0.0, "stall_progress"),
            (20.0, f64::INFINITY, "stall_progress"),
        ] {
            let c = ControllerConfig {
                stall_time: time,
                stall_progress: progress,
                ..ControllerConfig::default()
            };
            let err = c.validate().unwrap_err();
            assert!(err.contains(field), "{err}");
        }
        let off = ControllerConfig {
            stall_time: 0.0,
            ..ControllerConfig::default()
        };
        assert!(off.validate().is_ok());
    }
}
