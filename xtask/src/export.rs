//! `cargo xtask export-miqp`: writes one MPC step's exact MIQP as free MPS, and prints our own result on it.

use crate::scenarios;
use anyhow::{Context, Result, anyhow, bail};
use caster_model::{ParamSet, PointMassWheel, PointMassWheelParams, StepConfig, Vec2, linearize};
use caster_solver::{
    BnbSettings, ClarabelNode, ForceLimits, Horizon, ManipulationProblem, Status, Weights, mps, nominal_states,
    nominal_traj, opt_manipulate,
};
use nalgebra::SVector;
use std::path::Path;
use std::time::Instant;

/// The planner's defaults for the exported problem (documented in docs/solver.md).
const WEIGHTS: Weights = Weights {
    path_position: 1.0,
    path_heading: 0.05,
    terminal_position: 10.0,
    terminal_heading: 1.0,
    effort: 1e-4,
};

/// Builds the MPC problem of `task` for `object` at step `step`, writes it to
/// `out`, solves it and prints one JSON line with the result.
pub fn run(scenario_dir: &Path, object: &str, task_id: u32, step: usize, out: &Path) -> Result<()> {
    let loaded = scenarios::load(scenario_dir)?;
    // The checks `simulate` makes, so that a task it refuses (a start in
    // the furniture, a goal boxed in, a controller period the loop cannot
    // run) is refused here too, naming the file and field, rather than
    // exported as a problem no trial would pose.
    let cell = crate::simulate::cell(&loaded, scenario_dir, object, task_id, None)?;
    let spec = &cell.spec;
    let task = loaded
        .tasks
        .iter()
        .find(|t| t.id == task_id)
        .ok_or_else(|| anyhow!("no task {task_id} in {}", scenario_dir.join("tasks.toml").display()))?;
    // The planner's model: Φ1 at the object's prior means (a learned
    // posterior mean replaces it once `cargo xtask learn` has run).
    let priors = spec
        .priors
        .point_mass_wheel()
        .with_context(|| format!("priors of `{object}`"))?;
    let params = PointMassWheelParams::from_array(priors.map(|p| p.mean));
    let built = if step == 0 {
        nominal_problem(&loaded, spec, task, params)?
    } else {
        closed_loop_problem(&loaded, spec, task, params, step)?
    };
    let text = mps::write(&built.miqp, &format!("caster_{object}_task{task_id}_step{step}"));
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        crate::make_folder(parent)?;
    }
    std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))?;
    let t = Instant::now();
    let plan = built.solve(&mut ClarabelNode::default(), &BnbSettings::new(), None)?;
    let solve_us = t.elapsed().as_micros();
    let status = match plan.status {
        Status::Optimal => "Optimal".to_string(),
        Status::Feasible { gap } => format!("Feasible(gap={gap:e})"),
        other => format!("{other:?}"),
    };
    let json = serde_json::json!({
        "objective": plan.objective,
        "status": status,
        "solve_us": solve_us,
        "nodes": plan.stats.nodes,
        "n_vars": built.miqp.n_vars(),
        "n_bin": built.miqp.binaries.len(),
        "n_cons": built.miqp.rows.len(),
    });
    #[allow(clippy::print_stdout)]
    {
        println!("{json}");
    }
    Ok(())
}

/// The manipulation MIQP the MPC controller solves at its `step`-th
/// manipulation step of a closed-loop run (contact plant, seed 1).
fn closed_loop_problem(
    loaded: &scenarios::Loaded,
    spec: &caster_model::ObjectSpec,
    task: &caster_scenario::Task,
    params: PointMassWheelParams,
    step: usize,
) -> Result<caster_solver::Built> {
    use caster_controller::{GripperCommand, Mode};
    use caster_sim::{Gripper, Plant, Sim, SimConfig};
    let poses = task.poses_for(&spec.name);
    let config = loaded.controller.for_object(&spec.name)?;
    let geometry = caster_trials::geometry(spec, &loaded.robot);
    let scene = caster_trials::scene(&loaded.room)?;
    let mut controller = caster_trials::mpc_controller(
        &loaded.robot,
        spec,
        &geometry,
        params,
        &config,
        &scene,
        poses.object_goal,
    )?;
    let mut sim = Sim::new(
        spec,
        &loaded.robot,
        &loaded.room,
        Plant::Hifi,
        SimConfig::default(),
        poses.object_start,
        poses.robot_start,
        1,
    )?;
    let mut obs = sim.observe();
    let mut tracker = caster_trials::PoseTracker::new(config.dt)?;
    let mut seen = 0;
    while sim.time() < 180.0 {
        let input = tracker.update(&obs)?;
        let d = controller.step(&input);
        if d.mode == Mode::Manipulation {
            seen += 1;
            if seen == step {
                return controller
                    .planner
                    .planner
                    .last_built
                    .clone()
                    .ok_or_else(|| anyhow!("manipulation step {step} built no problem"));
            }
        }
        if d.mode == Mode::Done {
            break;
        }
        let gripper = if d.gripper == GripperCommand::Close {
            Gripper::Close
        } else {
            Gripper::Open
        };
        obs = sim.step(d.twist, gripper)?;
    }
    bail!(
        "--step {step}: the closed loop of task {} ended after {seen} manipulation steps",
        task.id
    )
}

/// The nominal problem at the task's start: Φ1 `params`, the first graspable
/// leg, the robot pushing inwards along its radial direction. Its horizon,
/// rates and weights are the `mpc_step` bench's constants, not
/// controller.toml's, so that the exported file is the problem the bench
/// times (`--help` says so); `--step K` exports the controller's own.
fn nominal_problem(
    loaded: &scenarios::Loaded,
    spec: &caster_model::ObjectSpec,
    task: &caster_scenario::Task,
    params: PointMassWheelParams,
) -> Result<caster_solver::Built> {
    let object = spec.name.as_str();
    let task_id = task.id;
    let poses = task.poses_for(object);
    let scene = caster_trials::scene(&loaded.room)?;
    // Clearance: half the object's larger footprint side, the same rule as
    // the mpc_step bench (docs/solver.md says why not the circumradius).
    let clearance = 0.5 * caster_trials::footprint_size(spec);
    let horizon = Horizon {
        steps: 15,
        dt: 0.1,
        rate: [0.4, 0.4, 0.6],
        terminal: None,
    };
    let nominal = nominal_traj(
        poses.object_start,
        poses.object_goal,
        &horizon,
        &WEIGHTS,
        &scene,
        clearance,
    )?
    .solve(&mut ClarabelNode::default(), &BnbSettings::new(), None)?;
    if nominal.states.is_empty() {
        bail!("task {task_id} for `{object}`: no nominal path ({:?})", nominal.status);
    }
    let leg_index = spec
        .legs
        .iter()
        .position(|l| l.graspable)
        .ok_or_else(|| anyhow!("`{object}` has no graspable leg"))?;
    let leg = Vec2::new(spec.legs[leg_index].position[0], spec.legs[leg_index].position[1]);
    let mut states = nominal_states::<6>(&nominal.poses(), horizon.dt);
    let start = SVector::<f64, 6>::new(
        poses.object_start[0],
        poses.object_start[1],
        poses.object_start[2],
        0.0,
        0.0,
        0.0,
    );
    states[0] = start;
    let inputs = vec![Vec2::zeros(); horizon.steps];
    let linear = linearize::<PointMassWheel, 6, 7>(&states, &inputs, &leg, &params, &StepConfig::PAPER)?;
    // The robot pushes inwards along the leg's radial direction.
    let com = Vec2::new(spec.com[0], spec.com[1]);
    let radial = (leg - com).y.atan2(leg.x - com.x);
    let heading = poses.object_start[2] + radial + std::f64::consts::PI;
    let force = ForceLimits {
        headings: vec![heading],
        axial: loaded.robot.axial_force_max,
        lateral: spec.lateral_force_max.unwrap_or(loaded.robot.lateral_force_max),
    };
    Ok(opt_manipulate(&ManipulationProblem {
        footprint: None,
        start,
        goal: poses.object_goal,
        linear: &linear,
        horizon,
        weights: WEIGHTS,
        force,
        scene: &scene,
        clearance,
        step_clearance: None,
        force_rate: 0.0,
        previous_force: None,
        soft_clearance: None,
    })?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_task_that_simulate_refuses_is_refused_here_too_by_field() {
        let root = crate::workspace_root().join("scenarios");
        let dir = std::env::temp_dir().join(format!("caster-export-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("objects")).expect("mkdir");
        // Every object: the tasks' overrides name the chairs and the rack.
        for name in [
            "robot.toml",
            "room.toml",
            "controller.toml",
            "objects/walker.toml",
            "objects/blue_chair.toml",
            "objects/gray_chair.toml",
            "objects/rack.toml",
        ] {
            std::fs::copy(root.join(name), dir.join(name)).expect("copy");
        }
        let tasks = std::fs::read_to_string(root.join("tasks.toml")).expect("tasks");
        let start = "robot_start = [4.5, 2.0, 3.141592653589793]";
        assert!(tasks.contains(start), "task 1's robot start moved; update this test");
        // Past the wall at x = 5 m.
        std::fs::write(
            dir.join("tasks.toml"),
            tasks.replacen(start, "robot_start = [5.1, 2.0, 3.141592653589793]", 1),
        )
        .expect("write");
        let out = dir.join("step.mps");
        for step in [0, 3] {
            let err = format!("{:#}", run(&dir, "walker", 1, step, &out).expect_err("refused"));
            assert!(err.contains("robot_start"), "step {step}: {err}");
            assert!(!out.exists(), "step {step}: a problem was written");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
