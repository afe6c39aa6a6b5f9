//! Study: NUTS cost and recovery under likelihood, integrator and mass-matrix choices, on the walker's training data or
//! on simulated model-plant data with known Φ1.
//!
//! `sampler_study walker|recovery SUBSTEPS LEVELS diag|lowrank TUNE DRAWS CHAINS [OPTIONS]`, OPTIONS a `-`-joined list:
//! `measured` (the central-difference one-step likelihood), `mean`/`foh` (force held at the mean / linear over a step),
//! and for `recovery` data `nomocap`, `noforce`, `nowheel` (no sensor or wheel noise), `stiffgrasp` (10× grasp
//! stiffness and damping), `fast` (robot commanded at 100 Hz, every tenth sample kept), `synthetic` (poses remade by the
//! truth model at 1 ms from the recorded forces). Environment: `GRASP_K`, `GRASP_C` (grasp stiffness, damping),
//! `CUTOFF` (force filter [Hz]), `ACCEPT` (target acceptance), `START` (start-search iterations; 0 starts at the
//! prior means).

use caster_learner::{
    Integrator, MassMatrix, SamplerConfig, Trajectory, parse_trajectory, posterior_with, sample, summarize,
};
use caster_model::{ModelKind, PointMassWheelParams};
use caster_sim::dataset::{Protocol, Trial, collect};
use caster_sim::{LearnedParams, Plant, ProcessNoise, SimConfig};
use std::path::Path;
use std::time::Instant;

const TRUTH: PointMassWheelParams = PointMassWheelParams {
    m: 2.5,
    inertia: 0.15,
    x_c: 0.02,
    y_c: -0.03,
    mu_x: 40.0,
    mu_y: 5.0,
    theta_mu: 0.05,
};

fn to_csv(trial: &Trial) -> String {
    let mut s = String::from("t,leg,fx,fy,x,y,theta,robot_x,robot_y,robot_theta\n");
    for r in &trial.rows {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            r.t, r.leg, r.force.x, r.force.y, r.object[0], r.object[1], r.object[2], r.robot[0], r.robot[1], r.robot[2]
        ));
    }
    s
}

fn walker_data(legs: usize) -> Vec<Trajectory> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets/walker/train");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("readable")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|f| parse_trajectory(&std::fs::read_to_string(f).expect("file"), "x", legs).expect("parses"))
        .collect()
}

/// The same forces and starts, but poses from the truth model itself at 1 ms with the force ramped linearly between samples.
fn resimulate(spec: &caster_model::ObjectSpec, data: Vec<Trajectory>) -> Vec<Trajectory> {
    use caster_model::{Dynamics, PointMassWheel, Vec2};
    data.into_iter()
        .map(|mut t| {
            let p0 = t.pose[0];
            let mut x = nalgebra::SVector::<f64, 6>::new(p0[0], p0[1], p0[2], 0.0, 0.0, 0.0);
            for i in 0..t.t.len() - 1 {
                let leg = Vec2::new(spec.legs[t.leg[i]].position[0], spec.legs[t.leg[i]].position[1]);
                let n = 100;
                let h = (t.t[i + 1] - t.t[i]) / n as f64;
                for k in 0..n {
                    let s = (k as f64 + 0.5) / n as f64;
                    let f = Vec2::new(
                        t.force[i][0] + s * (t.force[i + 1][0] - t.force[i][0]),
                        t.force[i][1] + s * (t.force[i + 1][1] - t.force[i][1]),
                    );
                    x = PointMassWheel::substep(&x, &f, &leg, &TRUTH, h);
                }
                t.pose[i + 1] = [x[0], x[1], x[2]];
            }
            t
        })
        .collect()
}

#[allow(clippy::print_stdout)]
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let source = arg(1, "walker");
    let substeps: u32 = arg(2, "1").parse().expect("substeps");
    let levels: u32 = arg(3, "1").parse().expect("levels");
    let mm = if arg(4, "diag") == "lowrank" {
        MassMatrix::LowRank
    } else {
        MassMatrix::Diagonal
    };
    let tune: usize = arg(5, "250").parse().expect("tune");
    let draws: usize = arg(6, "250").parse().expect("draws");
    let chains: usize = arg(7, "2").parse().expect("chains");
    let noise = arg(8, "default");
    let spec = caster_scenario::parse_object(include_str!("../../../scenarios/objects/walker.toml"), "walker.toml")
        .expect("walker");
    let data = if source == "walker" {
        walker_data(spec.legs.len())
    } else {
        let robot =
            caster_scenario::parse_robot(include_str!("../../../scenarios/robot.toml"), "robot.toml").expect("robot");
        let mut config = SimConfig::default();
        config.force_sensor.lateral = true;
        if noise.contains("nomocap") {
            config.mocap.position_sd = 0.0;
            config.mocap.angle_sd = 0.0;
        }
        if noise.contains("noforce") {
            config.force_sensor.noise_sd = 0.0;
        }
        if noise.contains("nowheel") {
            config.robot.wheel_noise_sd = 0.0;
        }
        if noise.contains("stiffgrasp") {
            config.grasp.stiffness *= 10.0;
            config.grasp.damping *= 10.0;
        }
        if let Some(k) = std::env::var("GRASP_K").ok().and_then(|v| v.parse().ok()) {
            config.grasp.stiffness = k;
        }
        if let Some(c) = std::env::var("GRASP_C").ok().and_then(|v| v.parse().ok()) {
            config.grasp.damping = c;
        }
        let cutoff: f64 = std::env::var("CUTOFF").ok().and_then(|v| v.parse().ok()).unwrap_or(2.0);
        let protocol = Protocol {
            trials: 50,
            train: 50,
            min_duration: 3.0,
            max_duration: 6.0,
            filter_cutoff_hz: cutoff,
            ..Protocol::PAPER
        };
        let plant = Plant::Model {
            params: LearnedParams::PointMassWheel(TRUTH),
            noise: ProcessNoise::NONE,
        };
        let every = if noise.contains("fast") {
            config.control_dt = 0.01;
            10
        } else {
            1
        };
        collect(&spec, &robot, &config, plant, &protocol, 7)
            .expect("trials")
            .into_iter()
            .map(|mut t| {
                t.rows = t.rows.into_iter().step_by(every).collect();
                parse_trajectory(&to_csv(&t), "sim", spec.legs.len()).expect("parses")
            })
            .collect()
    };
    let data = if noise.contains("synthetic") {
        resimulate(&spec, data)
    } else {
        data
    };
    let mut integrator = Integrator::new(substeps, levels).expect("integrator");
    integrator.force = if noise.contains("foh") {
        caster_learner::ForceHold::Linear
    } else if noise.contains("mean") {
        caster_learner::ForceHold::Mean
    } else {
        caster_learner::ForceHold::Cubic
    };
    let velocity = if !noise.contains("measured") {
        caster_learner::Velocity::Innovation
    } else {
        caster_learner::Velocity::Measured
    };
    let density = posterior_with(ModelKind::PointMassWheel, &spec, &data, integrator, velocity).expect("posterior");
    let cfg = SamplerConfig {
        chains,
        tune,
        draws,
        seed: 11,
        mass_matrix: mm,
        start_iterations: std::env::var("START")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(SamplerConfig::default().start_iterations),
        target_accept: std::env::var("ACCEPT")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(SamplerConfig::default().target_accept),
        ..SamplerConfig::default()
    };
    let start = Instant::now();
    let samples = sample(density.as_ref(), &cfg).expect("samples");
    let wall = start.elapsed().as_secs_f64();
    let tune_steps: u64 = samples.chains.iter().map(|c| c.tune_steps).sum();
    let draw_steps: u64 = samples.chains.iter().flat_map(|c| c.steps.iter()).sum();
    println!(
        "{source} {noise} S={substeps} L={levels} {mm:?}: wall {wall:.1} s, tune steps {tune_steps} ({:.1}/it), draw steps {draw_steps} ({:.1}/it), divergences {}, step sizes {:?}",
        tune_steps as f64 / (tune * chains) as f64,
        draw_steps as f64 / (draws * chains) as f64,
        samples.divergences(),
        samples
            .chains
            .iter()
            .map(|c| (c.step_size * 1000.0).round() / 1000.0)
            .collect::<Vec<_>>()
    );
    let truth = [
        TRUTH.m,
        TRUTH.inertia,
        TRUTH.x_c,
        TRUTH.y_c,
        TRUTH.mu_x,
        TRUTH.mu_y,
        TRUTH.theta_mu,
    ];
    let mut covered = 0;
    for (j, name) in samples.names.iter().enumerate() {
        let s = summarize(&samples.column(j)).expect("summary");
        let cov = if j < 7 && source != "walker" {
            let c = s.hdi_3 <= truth[j] && truth[j] <= s.hdi_97;
            covered += usize::from(c);
            format!(
                "truth {:.4} {}  z {:+.2}",
                truth[j],
                if c { "in" } else { "OUT" },
                (s.mean - truth[j]) / s.sd
            )
        } else {
            String::new()
        };
        println!(
            "  {name:12} mean {:10.5} sd {:9.5} hdi [{:10.5}, {:10.5}] ess {:6.0}/{:6.0} rhat {:.3} {cov}",
            s.mean, s.sd, s.hdi_3, s.hdi_97, s.ess_bulk, s.ess_tail, s.r_hat
        );
    }
    if source != "walker" {
        println!("  covered {covered}/7");
    }
}
