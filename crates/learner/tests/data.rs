//! Dataset parsing: the committed format, and every bad-data error naming file and line.

use caster_learner::{LearnError, parse_trajectory, posterior};
use caster_model::ModelKind;

const HEADER: &str = "t,leg,fx,fy,x,y,theta,robot_x,robot_y,robot_theta";

fn file(rows: &[&str]) -> String {
    let mut s = format!("{HEADER}\n");
    for r in rows {
        s.push_str(r);
        s.push('\n');
    }
    s
}

const GOOD: [&str; 4] = [
    "0.0,1,0.0,1.0,0.0,0.0,3.1,0,0,0",
    "0.1,1,0.0,1.0,0.0,0.01,-3.1,0,0,0",
    "0.2,1,0.0,1.0,0.0,0.03,-3.0,0,0,0",
    "0.3,1,0.0,1.0,0.0,0.06,-2.9,0,0,0",
];

fn line_of(e: LearnError) -> (String, usize, String) {
    match e {
        LearnError::Data { origin, line, reason } => (origin, line, reason),
        other => panic!("expected a data error, got {other}"),
    }
}

#[test]
fn parses_and_unwraps_headings_and_differences_velocities() {
    let t = parse_trajectory(&file(&GOOD), "a.csv", 4).unwrap();
    assert_eq!(t.len(), 4);
    assert_eq!(t.leg, vec![1; 4]);
    // 3.1 → −3.1 is a turn of 2π − 6.2 = 0.083 rad, not −6.2.
    let tau = std::f64::consts::TAU;
    assert!((t.pose[1][2] - (tau - 3.1)).abs() < 1e-12);
    let v = t.velocity(1);
    assert!((v[1] - 0.15).abs() < 1e-9 && (v[2] - (tau - 6.1) / 0.2).abs() < 1e-9);
}

#[test]
fn a_byte_order_mark_and_windows_line_ends_read_as_the_plain_file() {
    let plain = parse_trajectory(&file(&GOOD), "a.csv", 4).unwrap();
    let windows = format!("\u{feff}{}", file(&GOOD).replace('\n', "\r\n"));
    assert_eq!(parse_trajectory(&windows, "a.csv", 4).unwrap(), plain);
}

#[test]
fn committed_walker_file_parses() {
    let text = include_str!("../../../datasets/walker/train/000.csv");
    let t = parse_trajectory(text, "walker/train/000.csv", 4).unwrap();
    assert!(t.len() > 40);
}

#[test]
fn missing_unknown_and_repeated_columns_are_named() {
    let text = GOOD
        .iter()
        .fold("t,leg,fx,fy,x,y,theta,robot_x,robot_y\n".to_string(), |s, r| {
            s + r + "\n"
        });
    let (origin, line, reason) = line_of(parse_trajectory(&text, "m.csv", 4).unwrap_err());
    assert_eq!((origin.as_str(), line), ("m.csv", 1));
    assert!(reason.contains("missing column `robot_theta`"), "{reason}");

    let text = file(&GOOD).replacen("robot_theta", "heading", 1);
    let (_, line, reason) = line_of(parse_trajectory(&text, "u.csv", 4).unwrap_err());
    assert_eq!(line, 1);
    assert!(reason.contains("unknown column `heading`"), "{reason}");

    let text = file(&GOOD).replacen("robot_theta", "t", 1);
    let (_, _, reason) = line_of(parse_trajectory(&text, "d.csv", 4).unwrap_err());
    assert!(reason.contains("appears twice"), "{reason}");
}

#[test]
fn nan_inf_and_garbage_name_the_line() {
    for bad in ["NaN", "inf", "-inf", "abc"] {
        let mut rows = GOOD;
        let row = format!("0.2,1,{bad},1.0,0.0,0.03,-3.0,0,0,0");
        rows[2] = &row;
        let (_, line, reason) = line_of(parse_trajectory(&file(&rows), "n.csv", 4).unwrap_err());
        assert_eq!(line, 4, "{bad}");
        assert!(reason.contains("`fx`"), "{reason}");
    }
}

#[test]
fn a_finite_but_absurd_value_names_the_line_and_column() {
    for (column, row) in [
        ("`x`", "0.2,1,0.0,1.0,1e6,0.03,-3.0,0,0,0"),
        ("`fx`", "0.2,1,1e300,1.0,0.0,0.03,-3.0,0,0,0"),
        ("`robot_theta`", "0.2,1,0.0,1.0,0.0,0.03,-3.0,0,0,-2e4"),
    ] {
        let mut rows = GOOD;
        rows[2] = row;
        let (_, line, reason) = line_of(parse_trajectory(&file(&rows), "a.csv", 4).unwrap_err());
        assert_eq!(line, 4, "{row}");
        assert!(reason.contains(column) && reason.contains("beyond"), "{reason}");
    }
    // Unix timestamps are times too.
    let rows: Vec<String> = GOOD
        .iter()
        .map(|r| {
            let (t, rest) = r.split_once(',').expect("row");
            format!("{},{rest}", 1.7e9 + t.parse::<f64>().expect("t"))
        })
        .collect();
    let rows: Vec<&str> = rows.iter().map(String::as_str).collect();
    assert!(parse_trajectory(&file(&rows), "unix.csv", 4).is_ok());
    // In milliseconds they are past the bound at the first sample, and told so.
    let ms: Vec<String> = rows
        .iter()
        .map(|r| r.replacen("1700000000", "1700000000000", 1))
        .collect();
    let ms: Vec<&str> = ms.iter().map(String::as_str).collect();
    let (_, line, reason) = line_of(parse_trajectory(&file(&ms), "ms.csv", 4).unwrap_err());
    assert_eq!(line, 2);
    assert!(reason.contains("`t`") && reason.contains("milliseconds"), "{reason}");
}

#[test]
fn time_must_increase() {
    let mut rows = GOOD;
    rows[2] = "0.1,1,0.0,1.0,0.0,0.03,-3.0,0,0,0";
    let (_, line, reason) = line_of(parse_trajectory(&file(&rows), "t.csv", 4).unwrap_err());
    assert_eq!(line, 4);
    assert!(reason.contains("does not increase"), "{reason}");
}

#[test]
fn time_must_not_jump_as_times_in_milliseconds_would() {
    let ms: Vec<String> = GOOD
        .iter()
        .map(|r| {
            let (t, rest) = r.split_once(',').expect("a row");
            format!("{},{rest}", t.parse::<f64>().expect("a time") * 1000.0)
        })
        .collect();
    let rows: Vec<&str> = ms.iter().map(String::as_str).collect();
    let (_, line, reason) = line_of(parse_trajectory(&file(&rows), "ms.csv", 4).unwrap_err());
    assert_eq!(line, 3);
    assert!(reason.contains("jumps from 0 s to 100 s"), "{reason}");
}

#[test]
fn leg_must_be_a_leg_of_the_object() {
    let (_, line, reason) = line_of(parse_trajectory(&file(&GOOD), "l.csv", 1).unwrap_err());
    assert_eq!(line, 2);
    assert!(reason.contains("leg 1 is not a leg"), "{reason}");
    let mut rows = GOOD;
    rows[1] = "0.1,1.5,0.0,1.0,0.0,0.01,-3.1,0,0,0";
    assert!(parse_trajectory(&file(&rows), "l.csv", 4).is_err());
}

#[test]
fn short_trajectories_and_ragged_rows_are_rejected() {
    let e = parse_trajectory(&file(&GOOD[..2]), "s.csv", 4).unwrap_err();
    assert_eq!(
        e,
        LearnError::TooShort {
            origin: "s.csv".into(),
            samples: 2,
            needs: 3,
            purpose: "a trajectory",
        }
    );
    let mut rows = GOOD;
    rows[3] = "0.3,1,0.0";
    let (_, line, _) = line_of(parse_trajectory(&file(&rows), "r.csv", 4).unwrap_err());
    assert_eq!(line, 5);
    assert!(parse_trajectory("", "e.csv", 4).is_err());
}

#[test]
fn a_posterior_needs_transitions() {
    let spec =
        caster_scenario::parse_object(include_str!("../../../scenarios/objects/walker.toml"), "walker.toml").unwrap();
    assert!(matches!(
        posterior(ModelKind::PointMassWheel, &spec, &[], 4),
        Err(LearnError::NoData { .. })
    ));
}
