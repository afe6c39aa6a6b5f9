//! Recovery: NUTS on data made by the simulator's `model` plant from known Φ1 finds them again.

use caster_learner::{
    DEFAULT_SUBSTEPS, LearnError, LogDensity, SamplerConfig, Smoother, Summary, Trajectory, force_error_posterior,
    parse_trajectory, posterior, sample, summarize,
};
use caster_model::{ModelKind, ObjectSpec, ParamSet, PointMassWheelParams};
use caster_sim::dataset::{Protocol, Trial, collect};
use caster_sim::{LearnedParams, Plant, ProcessNoise, SimConfig};
use std::sync::OnceLock;

const WALKER: &str = include_str!("../../../scenarios/objects/walker.toml");
const BLUE_CHAIR: &str = include_str!("../../../scenarios/objects/blue_chair.toml");
const GRAY_CHAIR: &str = include_str!("../../../scenarios/objects/gray_chair.toml");
const RACK: &str = include_str!("../../../scenarios/objects/rack.toml");
const ROBOT: &str = include_str!("../../../scenarios/robot.toml");

/// The walker-like truth the data are made from.
const TRUTH: PointMassWheelParams = PointMassWheelParams {
    m: 2.5,
    inertia: 0.15,
    x_c: 0.02,
    y_c: -0.03,
    mu_x: 40.0,
    mu_y: 5.0,
    theta_mu: 0.05,
};

const TRUE_VALUES: [f64; 7] = [
    TRUTH.m,
    TRUTH.inertia,
    TRUTH.x_c,
    TRUTH.y_c,
    TRUTH.mu_x,
    TRUTH.mu_y,
    TRUTH.theta_mu,
];

const NAMES: [&str; 7] = ["m", "inertia", "x_c", "y_c", "mu_x", "mu_y", "theta_mu"];

/// The robot is commanded this many times per recorded sample.
const COMMANDS_PER_SAMPLE: usize = 10;

fn to_csv(trial: &Trial) -> String {
    let mut s = String::from("t,leg,fx,fy,x,y,theta,robot_x,robot_y,robot_theta\n");
    for r in trial.rows.iter().step_by(COMMANDS_PER_SAMPLE) {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            r.t, r.leg, r.force.x, r.force.y, r.object[0], r.object[1], r.object[2], r.robot[0], r.robot[1], r.robot[2]
        ));
    }
    s
}

/// 50 trials of 3–6 s on the model plant with the truth, no process noise,
/// the default motion-capture and force-sensor noise, recorded at 10 Hz.
///
/// Three settings make the recorded force the force the model felt, which
/// the learner's likelihood assumes (`docs/learner.md`, "Recovery"):
/// - a two-axis force sensor: the default one-axis sensor drops the lateral force;
/// - the robot commanded at 100 Hz and every tenth sample kept: commands that
///   change at the sample instants put a kink in the grasp force at every
///   sample, which no curve through the samples follows;
/// - a compliant grasp (200 N/m rather than 2000 N/m): the stiff spring rings
///   at about 5 Hz, the 10 Hz sampling's Nyquist frequency.
fn recovery_data(spec: &ObjectSpec, truth: PointMassWheelParams, trials: usize) -> Vec<Trajectory> {
    let robot = caster_scenario::parse_robot(ROBOT, "robot.toml").expect("robot file");
    let mut config = SimConfig::default();
    config.force_sensor.lateral = true;
    config.control_dt /= COMMANDS_PER_SAMPLE as f64;
    config.grasp.stiffness = 200.0;
    let protocol = Protocol {
        trials,
        train: trials,
        min_duration: 3.0,
        max_duration: 6.0,
        ..Protocol::PAPER
    };
    let plant = Plant::Model {
        params: LearnedParams::PointMassWheel(truth),
        noise: ProcessNoise::NONE,
    };
    let trials = collect(spec, &robot, &config, plant, &protocol, 7).expect("simulated trials");
    trials
        .iter()
        .enumerate()
        .map(|(i, t)| parse_trajectory(&to_csv(t), &format!("sim/{i:03}.csv"), spec.legs.len()).expect("parses"))
        .collect()
}

/// The seven Φ1 summaries of `density` sampled by 2 chains of 300 warm-up
/// and `draws` draws, seed 11, the learner's defaults otherwise, with no
/// divergence (200 warm-up left one once the recordings stopped at body
/// contact).
fn summaries(density: &dyn LogDensity, draws: usize) -> Result<Vec<Summary>, LearnError> {
    let cfg = SamplerConfig {
        chains: 2,
        tune: 300,
        draws,
        seed: 11,
        ..SamplerConfig::default()
    };
    let samples = sample(density, &cfg)?;
    assert_eq!(samples.divergences(), 0);
    (0..7).map(|j| summarize(&samples.column(j))).collect()
}

/// The true values outside their 94% HDI, described.
fn outside_hdi(s: &[Summary], truth: [f64; 7]) -> Vec<String> {
    s.iter()
        .zip(truth)
        .zip(NAMES)
        .filter(|((s, t), _)| !(s.hdi_3 <= *t && *t <= s.hdi_97))
        .map(|((s, t), n)| format!("{n}: {t} outside [{:.4}, {:.4}]", s.hdi_3, s.hdi_97))
        .collect()
}

/// Samples the walker's recovery posterior once for both tests, 200 draws per chain.
fn recovered() -> &'static Result<Vec<Summary>, LearnError> {
    static SUMMARIES: OnceLock<Result<Vec<Summary>, LearnError>> = OnceLock::new();
    SUMMARIES.get_or_init(|| {
        let spec = caster_scenario::parse_object(WALKER, "walker.toml").expect("walker file");
        let data = recovery_data(&spec, TRUTH, 50);
        summaries(
            posterior(ModelKind::PointMassWheel, &spec, &data, DEFAULT_SUBSTEPS)?.as_ref(),
            200,
        )
    })
}

/// The same data under the force-error likelihood (the learner's default), 300 draws per chain.
fn recovered_force_error() -> &'static Result<Vec<Summary>, LearnError> {
    static SUMMARIES: OnceLock<Result<Vec<Summary>, LearnError>> = OnceLock::new();
    SUMMARIES.get_or_init(|| {
        let spec = caster_scenario::parse_object(WALKER, "walker.toml").expect("walker file");
        let data = recovery_data(&spec, TRUTH, 50);
        summaries(
            force_error_posterior(ModelKind::PointMassWheel, &spec, &data, Smoother::DEFAULT)?.as_ref(),
            300,
        )
    })
}

/// The force-error likelihood's means are within 10% too (measured: m +7.5%,
/// I +6%, μ_x −1.7%, μ_y +0.3%). Its HDIs are not held to covering the
/// truth: the local cubic's smoothing biases m and I by more than their
/// posterior sd (`docs/learner.md`, "The force-error likelihood").
#[test]
fn force_error_means_are_recovered_within_ten_percent() {
    let s = recovered_force_error()
        .as_ref()
        .expect("the recovery posterior samples");
    for j in [0, 1, 4, 5] {
        let rel = (s[j].mean - TRUE_VALUES[j]).abs() / TRUE_VALUES[j];
        assert!(
            rel < 0.10,
            "{}: mean {} is {:.1}% from {}",
            NAMES[j],
            s[j].mean,
            100.0 * rel,
            TRUE_VALUES[j]
        );
        assert!(s[j].r_hat < 1.05, "{}: r_hat {}", NAMES[j], s[j].r_hat);
    }
    assert!((s[2].mean - TRUTH.x_c).abs() < 0.01 && (s[3].mean - TRUTH.y_c).abs() < 0.01);
    assert!((s[6].mean - TRUTH.theta_mu).abs() < 0.02);
}

#[test]
fn point_mass_means_are_recovered_within_ten_percent() {
    let s = recovered().as_ref().expect("the recovery posterior samples");
    let mut far = Vec::new();
    for j in [0, 1, 4, 5] {
        let rel = (s[j].mean - TRUE_VALUES[j]).abs() / TRUE_VALUES[j];
        if rel >= 0.10 {
            far.push(format!(
                "{}: mean {} is {:.1}% from {}",
                NAMES[j],
                s[j].mean,
                100.0 * rel,
                TRUE_VALUES[j]
            ));
        }
        assert!(s[j].r_hat < 1.05, "{}: r_hat {}", NAMES[j], s[j].r_hat);
    }
    assert!(far.is_empty(), "{far:?}");
    // The centre of mass and wheel angle are not held to 10% (they are near
    // zero), but they must be close in absolute terms.
    assert!((s[2].mean - TRUTH.x_c).abs() < 0.01 && (s[3].mean - TRUTH.y_c).abs() < 0.01);
    assert!((s[6].mean - TRUTH.theta_mu).abs() < 0.02);
}

/// The acceptance: the 94% HDI covers at least 6 of the 7 true values.
#[test]
fn point_mass_hdi_covers_six_of_seven_true_values() {
    let s = recovered().as_ref().expect("the recovery posterior samples");
    let outside = outside_hdi(s, TRUE_VALUES);
    assert!(
        outside.len() <= 1,
        "the 94% HDI misses {} of 7 true values: {outside:?}",
        outside.len()
    );
}

/// The other three objects, each with its own geometry (legs, footprint) and
/// a truth of its plant's mass, inertia and centre of mass and an
/// anisotropic wheel (distinct μ_x and μ_y, so that the quarter-turn mirror
/// mode of `docs/learner.md`, "Label switching", is far): the same data
/// protocol and sampler settings as the walker's, the prediction likelihood.
#[test]
fn point_mass_hdi_covers_six_of_seven_true_values_on_every_object() {
    let cases = [
        ("blue_chair", BLUE_CHAIR, [5.0, 0.5, 0.0, -0.04, 12.0, 6.0, 0.1]),
        ("gray_chair", GRAY_CHAIR, [4.0, 0.3, 0.0, -0.03, 10.0, 5.0, -0.05]),
        ("rack", RACK, [3.5, 0.35, 0.0, 0.0, 60.0, 10.0, 0.0]),
    ];
    let mut misses = Vec::new();
    for (name, toml, truth) in cases {
        let spec = caster_scenario::parse_object(toml, &format!("{name}.toml")).expect("object file");
        let data = recovery_data(&spec, PointMassWheelParams::from_array(truth), 50);
        let density = posterior(ModelKind::PointMassWheel, &spec, &data, DEFAULT_SUBSTEPS).expect("posterior");
        let s = summaries(density.as_ref(), 200).expect("the recovery posterior samples");
        let outside = outside_hdi(&s, truth);
        let far: Vec<String> = [0, 1, 4, 5]
            .into_iter()
            .filter(|&j| (s[j].mean - truth[j]).abs() >= 0.10 * truth[j])
            .map(|j| format!("{}: mean {:.4} against {}", NAMES[j], s[j].mean, truth[j]))
            .collect();
        eprintln!("{name}: means {:?}", s.iter().map(|x| x.mean).collect::<Vec<_>>());
        if outside.len() > 1 || !far.is_empty() {
            misses.push(format!("{name}: {outside:?} {far:?}"));
        }
    }
    assert!(misses.is_empty(), "{misses:?}");
}
