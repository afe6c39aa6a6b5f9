//! The recording protocol: deterministic per seed, trials of the documented length on graspable legs.

use caster_scenario::{parse_object, parse_robot};
use caster_sim::dataset::{Protocol, collect};
use caster_sim::{Plant, SimConfig};

#[test]
fn same_seed_gives_identical_recordings_and_another_seed_does_not() {
    let spec = parse_object(
        include_str!("../../../scenarios/objects/gray_chair.toml"),
        "gray_chair.toml",
    )
    .expect("shipped");
    let robot = parse_robot(include_str!("../../../scenarios/robot.toml"), "robot.toml").expect("shipped");
    let protocol = Protocol {
        trials: 4,
        train: 3,
        ..Protocol::PAPER
    };
    let config = SimConfig::default();
    let a = collect(&spec, &robot, &config, Plant::Hifi, &protocol, 99).expect("records");
    let b = collect(&spec, &robot, &config, Plant::Hifi, &protocol, 99).expect("records");
    let c = collect(&spec, &robot, &config, Plant::Hifi, &protocol, 100).expect("records");
    assert_eq!(a, b);
    assert_ne!(a, c);
    for trial in &a {
        let duration = trial.rows.last().map_or(0.0, |r| r.t);
        assert!(
            (protocol.min_duration..=protocol.max_duration).contains(&duration),
            "{duration} s"
        );
        assert!(spec.legs[trial.leg].graspable);
        for (k, row) in trial.rows.iter().enumerate() {
            assert!((row.t - 0.1 * k as f64).abs() < 1e-9);
            assert!(
                row.force
                    .iter()
                    .chain(&row.object)
                    .chain(&row.robot)
                    .all(|v| v.is_finite())
            );
        }
    }
}

#[test]
fn a_bad_protocol_config_or_object_is_refused_by_name_before_any_trial() {
    let spec = parse_object(include_str!("../../../scenarios/objects/walker.toml"), "walker.toml").expect("shipped");
    let robot = parse_robot(include_str!("../../../scenarios/robot.toml"), "robot.toml").expect("shipped");
    let config = SimConfig::default();
    let ok = Protocol {
        trials: 1,
        train: 1,
        ..Protocol::PAPER
    };
    let cases = [
        (Protocol { trials: 0, ..ok }, "protocol.trials"),
        (
            Protocol {
                trials: usize::MAX,
                ..ok
            },
            "protocol.trials",
        ),
        (Protocol { train: 2, ..ok }, "protocol.train"),
        (
            Protocol {
                min_duration: f64::NAN,
                ..ok
            },
            "protocol.min_duration",
        ),
        (
            Protocol {
                min_duration: 2.0,
                max_duration: 1.0,
                ..ok
            },
            "protocol.max_duration",
        ),
        (
            Protocol {
                max_duration: f64::INFINITY,
                ..ok
            },
            "protocol.max_duration",
        ),
        (Protocol { max_attempts: 0, ..ok }, "protocol.max_attempts"),
    ];
    for (protocol, field) in cases {
        let err = collect(&spec, &robot, &config, Plant::Hifi, &protocol, 1).unwrap_err();
        assert!(err.to_string().contains(field), "{protocol:?}: {err}");
    }
    let mut no_period = config;
    no_period.control_dt = 0.0;
    let err = collect(&spec, &robot, &no_period, Plant::Hifi, &ok, 1).unwrap_err();
    assert!(err.to_string().contains("control_dt"), "{err}");
    let mut no_leg = spec.clone();
    no_leg.legs.iter_mut().for_each(|l| l.graspable = false);
    let err = collect(&no_leg, &robot, &config, Plant::Hifi, &ok, 1).unwrap_err();
    assert!(err.to_string().contains("graspable"), "{err}");
}
