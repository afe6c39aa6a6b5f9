//! The paper's comparison: plan once, then track that plan with time-varying LQR, never replanning,
//! never changing leg and never repositioning; and give up for good where the tracking law, rolled
//! out on the planning model, heads into the room (the safety stop).

use crate::lqr::{Tracker, tv_lqr};
use crate::machine::{ControlInput, Planner};
use crate::mpc::MpcControl;
use crate::planner::{Choice, LegCosts};
use caster_model::{Dynamics, LinearStep, Twist, Vec2, linearize};
use caster_solver::{Plan, Presolve, Stats, Status};
use nalgebra::{SVector, Vector2};

/// Reference steps (5 s at the default period) over which the open-loop
/// optimizer must have stayed put for [`settled`].
const SETTLE_STEPS: usize = 50;

/// Whether the last `window` states all lie within 2 mm and 5 mrad of the
/// newest one, at speeds below 1 mm/s and 5 mrad/s: the object is at rest.
fn settled(states: &[SVector<f64, 6>], window: usize) -> bool {
    let Some(last) = states.last() else { return false };
    states.len() > window
        && last[3].hypot(last[4]) < 1e-3
        && last[5].abs() < 5e-3
        && states[states.len() - 1 - window..].iter().all(|s| {
            (s[0] - last[0]).hypot(s[1] - last[1]) < 2e-3 && caster_model::wrap_angle(s[2] - last[2]).abs() < 5e-3
        })
}

/// Steps (2 s at the default period) over which the safety stop rolls the
/// tracking law out. At 1 s the baseline still met the room in 2 of the
/// `model` plant's 800 trials, a chair spinning up faster than the model
/// said; at 0.5 s in 3.
const SAFETY_STEPS: usize = 20;

/// `u`, scaled down to at most `max` in norm.
fn clip(u: SVector<f64, 2>, max: f64) -> SVector<f64, 2> {
    if u.norm() > max { u * (max / u.norm()) } else { u }
}

/// LQR tracking of an initial optimal plan, with a safety stop
/// ([`Planner::gave_up`]).
pub struct LqrControl<M: Dynamics<6, NP>, const NP: usize> {
    /// The MPC layer, used once for the plan and for robot motion.
    pub mpc: MpcControl<M, NP>,
    choice: Option<Choice>,
    tracker: Option<Tracker>,
    step: usize,
    /// The safety stop fired: the baseline plans nothing more.
    aborted: bool,
    /// Most reference steps (the plan stops earlier at the goal).
    pub max_steps: usize,
}

impl<M: Dynamics<6, NP>, const NP: usize> LqrControl<M, NP> {
    /// Wraps an MPC layer, with its offset-free correction off: the
    /// reference is the optimizer on the planning model alone, where the
    /// "prediction error" would only be the plan's own linearization error.
    pub fn new(mut mpc: MpcControl<M, NP>) -> Self {
        mpc.planner.config.disturbance_gain = 0.0;
        LqrControl {
            mpc,
            choice: None,
            tracker: None,
            step: 0,
            aborted: false,
            max_steps: 900,
        }
    }

    /// The initial optimal plan to the goal: the receding-horizon optimizer
    /// run once, open loop, on the planning model from the grasp, recorded.
    fn reference(&mut self, x0: SVector<f64, 6>, goal: [f64; 3], choice: &Choice) -> Option<Tracker> {
        let p = &self.mpc.planner;
        let (dt, leg, params, tol) = (
            p.config.dt,
            p.object.legs[choice.leg],
            p.params,
            p.config.goal_tolerance,
        );
        let cfg = caster_model::StepConfig::new(dt, 10).ok()?;
        let mut x = x0;
        let (mut states, mut inputs) = (vec![x], Vec::<Vector2<f64>>::new());
        for _ in 0..self.max_steps {
            if (x[0] - goal[0]).hypot(x[1] - goal[1]) < tol[0]
                && caster_model::wrap_angle(x[2] - goal[2]).abs() < tol[1]
            {
                break;
            }
            let input = ControlInput {
                object_pose: [x[0], x[1], x[2]],
                object_velocity: [x[3], x[4], x[5]],
                robot_pose: [0.0; 3],
                grasped: Some(choice.leg),
            };
            // Once the optimizer has come to rest short of the goal, each
            // further solve starts where the last did and repeats its input,
            // so the rest of the reference is that input held, not hundreds
            // more solves (they were a fifth of the reproduction's time).
            let u = match inputs.last() {
                Some(&u) if settled(&states, SETTLE_STEPS) => Vec2::new(u[0], u[1]),
                _ => match self.mpc.manipulate(&input, goal, choice) {
                    Some(plan) => Vec2::new(plan.inputs[0][0], plan.inputs[0][1]),
                    // The optimizer found no plan from a predicted state:
                    // the reference is what it planned until then. Starting
                    // over next period from the measured state would be
                    // replanning, which the baseline does not do (and it
                    // was most of its time on the contact plant: the rack's
                    // task 2 made 20000 solves in one trial).
                    None => break,
                },
            };
            x = M::step(&x, &u, &leg, &params, &cfg);
            states.push(x);
            inputs.push(Vector2::new(u.x, u.y));
        }
        if inputs.is_empty() {
            return None;
        }
        let linear: Vec<LinearStep<6>> = linearize::<M, 6, NP>(&states, &inputs, &leg, &params, &cfg).ok()?;
        let gains = tv_lqr(
            &linear,
            &[100.0, 100.0, 10.0, 1.0, 1.0, 0.1],
            0.01,
            &[100.0, 100.0, 10.0, 1.0, 1.0, 0.1],
        )?;
        Some(Tracker { states, inputs, gains })
    }
}

impl<M: Dynamics<6, NP>, const NP: usize> Planner for LqrControl<M, NP> {
    /// The first choice, kept: the baseline never changes leg, so it
    /// ignores `exclude`.
    fn opt(
        &mut self,
        input: &ControlInput,
        goal: [f64; 3],
        current: Option<usize>,
        _exclude: Option<usize>,
    ) -> Option<Choice> {
        if self.aborted {
            return None;
        }
        if self.choice.is_none() {
            self.choice = self.mpc.opt(input, goal, current, None);
        }
        self.choice.clone()
    }

    fn manipulate(&mut self, input: &ControlInput, goal: [f64; 3], choice: &Choice) -> Option<Plan> {
        let (p, v) = (input.object_pose, input.object_velocity);
        let x = SVector::<f64, 6>::new(p[0], p[1], p[2], v[0], v[1], v[2]);
        if self.tracker.is_none() {
            self.tracker = self.reference(x, goal, choice);
            self.step = 0;
        }
        if self.aborted {
            return None;
        }
        let tracker = self.tracker.as_ref()?;
        let planner = &self.mpc.planner;
        let axial = planner.robot.axial_force_max;
        let cfg = caster_model::StepConfig::new(planner.config.dt, 10).ok()?;
        let leg = planner.object.legs[choice.leg];
        // The safety stop: the tracking law rolled out on the planning model
        // from the measured state, checked by the plan check MPC's plans
        // pass. Tracking on, the baseline drove the object into the room in
        // 83 of the `model` plant's 800 trials and 203 of the contact
        // plant's (results/full51); it cannot replan round what it sees
        // coming, so it stops (docs/controller.md, thirty-second pass).
        let mut rollout = vec![x.as_slice().to_vec()];
        let (mut xk, mut first) = (x, None);
        for k in 0..SAFETY_STEPS {
            let u = clip(tracker.input(self.step + k, &xk), axial);
            first.get_or_insert(u);
            xk = M::step(&xk, &Vec2::new(u[0], u[1]), &leg, &planner.params, &cfg);
            rollout.push(xk.as_slice().to_vec());
        }
        if !planner.keeps_clear([x[0], x[1], x[2]], &rollout) {
            self.aborted = true;
            return None;
        }
        // The command is the rollout's first step.
        let u = first?;
        let next = rollout[1].clone();
        self.step += 1;
        Some(Plan {
            status: Status::Optimal,
            objective: 0.0,
            states: vec![x.as_slice().to_vec(), next],
            inputs: vec![[u[0], u[1]]],
            binaries: Vec::new(),
            stats: Stats::default(),
            presolve: Presolve::default(),
            clearance_slack: 0.0,
        })
    }

    fn motion(&mut self, input: &ControlInput, target: [f64; 3]) -> Twist {
        self.mpc.motion(input, target)
    }

    fn can_stand(&self, pose: [f64; 3]) -> bool {
        self.mpc.can_stand(pose)
    }

    fn gave_up(&self) -> bool {
        self.aborted
    }

    fn last_costs(&self) -> Vec<LegCosts> {
        self.mpc.last_costs()
    }

    fn room_clearance(&self, point: [f64; 2]) -> f64 {
        self.mpc.room_clearance(point)
    }

    fn room_distance(&self, point: [f64; 2]) -> f64 {
        self.mpc.room_distance(point)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f64, theta: f64, v: f64) -> SVector<f64, 6> {
        SVector::<f64, 6>::new(x, 1.0, theta, v, 0.0, 0.0)
    }

    #[test]
    fn settled_needs_a_full_window_at_rest() {
        let rest: Vec<_> = (0..=SETTLE_STEPS).map(|_| at(2.0, 0.3, 0.0)).collect();
        assert!(settled(&rest, SETTLE_STEPS));
        assert!(!settled(&rest[1..], SETTLE_STEPS), "one state short of the window");
        // Creeping at 0.5 mm/s moves 2.5 mm over the 5 s window: not at rest.
        let creep: Vec<_> = (0..=SETTLE_STEPS)
            .map(|k| at(2.0 + 5e-5 * k as f64, 0.3, 5e-4))
            .collect();
        assert!(!settled(&creep, SETTLE_STEPS));
        // Turning by 10 mrad within the window: not at rest.
        let mut turned = rest.clone();
        turned[0] = at(2.0, 0.31, 0.0);
        assert!(!settled(&turned, SETTLE_STEPS));
        // Still, but moving now.
        let mut moving = rest;
        *moving.last_mut().unwrap() = at(2.0, 0.3, 0.01);
        assert!(!settled(&moving, SETTLE_STEPS));
    }
}
