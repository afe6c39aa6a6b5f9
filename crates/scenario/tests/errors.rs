//! Every kind of rejection, from small self-contained files, with the field and location it reports.

use caster_scenario::{ScenarioError, parse_object, parse_robot, parse_room, parse_tasks, validate_task};

/// A valid 0.4 m square object with a wheel and two glides.
const OBJECT: &str = r#"
name = "box"
mass = 3.0
inertia = 0.2
com = [0.0, 0.0]
footprint = [[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2]]

[[legs]]
name = "a"
position = [-0.18, 0.18]
diameter = 0.04
graspable = true
contact = { kind = "wheel", angle = 0.0, rolling = 3.0, lateral = 30.0 }

[[legs]]
name = "b"
position = [0.18, -0.18]
diameter = 0.04
graspable = true
contact = { kind = "glide", mu = 0.2, viscous = 1.0, v_reg = 0.02 }

[[legs]]
name = "c"
position = [0.18, 0.18]
diameter = 0.04
graspable = false
contact = { kind = "glide", mu = 0.2, viscous = 1.0, v_reg = 0.02 }

[priors.point_mass_wheel]
m = { mean = 3.0, sd = 1.2, lower = 0.5, upper = 15.0 }
inertia = { mean = 0.2, sd = 0.08, lower = 0.01, upper = 3.0 }
x_c = { mean = 0.0, sd = 0.1, lower = -0.2, upper = 0.2 }
y_c = { mean = 0.0, sd = 0.1, lower = -0.2, upper = 0.2 }
mu_x = { mean = 30.0, sd = 20.0, lower = 0.0, upper = 200.0 }
mu_y = { mean = 5.0, sd = 5.0, lower = 0.0, upper = 200.0 }
theta_mu = { mean = 0.0, sd = 0.3, lower = -1.5707963267948966, upper = 1.5707963267948966 }

[priors.two_wheel]
m = { mean = 3.0, sd = 1.2, lower = 0.5, upper = 15.0 }
inertia = { mean = 0.2, sd = 0.08, lower = 0.01, upper = 3.0 }
x_c = { mean = 0.0, sd = 0.1, lower = -0.2, upper = 0.2 }
y_c = { mean = 0.0, sd = 0.1, lower = -0.2, upper = 0.2 }
mu_x_r = { mean = 15.0, sd = 10.0, lower = 0.0, upper = 200.0 }
mu_y_r = { mean = 3.0, sd = 3.0, lower = 0.0, upper = 200.0 }
mu_x_l = { mean = 15.0, sd = 10.0, lower = 0.0, upper = 200.0 }
mu_y_l = { mean = 3.0, sd = 3.0, lower = 0.0, upper = 200.0 }
x_s = { mean = 0.0, sd = 0.05, lower = -0.2, upper = 0.2 }
y_s = { mean = 0.1, sd = 0.1, lower = -0.2, upper = 0.2 }
b = { mean = 0.18, sd = 0.05, lower = 0.02, upper = 0.2 }

[priors.friction_only]
x_c = { mean = 0.0, sd = 0.1, lower = -0.2, upper = 0.2 }
y_c = { mean = 0.0, sd = 0.1, lower = -0.2, upper = 0.2 }
mu_x = { mean = 30.0, sd = 20.0, lower = 0.1, upper = 200.0 }
mu_y = { mean = 5.0, sd = 5.0, lower = 0.1, upper = 200.0 }
mu_theta = { mean = 2.0, sd = 2.0, lower = 0.01, upper = 50.0 }
theta_mu = { mean = 0.0, sd = 0.3, lower = -1.5707963267948966, upper = 1.5707963267948966 }
"#;

const ROOM: &str = r#"
name = "test_room"
walls = { x_min = 0.0, x_max = 5.0, y_min = 0.0, y_max = 4.0 }

[[obstacles]]
name = "bed"
rect = { x_min = 0.0, x_max = 2.0, y_min = 1.5, y_max = 2.5 }

[[obstacles]]
name = "plant"
polygon = [[4.0, 3.0], [4.5, 3.0], [4.25, 3.5]]
"#;

const ROBOT: &str = "max_speed = 0.5\nmax_radius = 2.0\nwheel_base = 0.235\nbody_radius = 0.17\n\
                     gripper_offset = 0.25\naxial_force_max = 20.0\nlateral_force_max = 3.0\n";

const TASKS: &str = r#"
[[tasks]]
id = 1
name = "first"
object_start = [3.0, 1.0, 0.0]
object_goal = [1.0, 1.0, 1.5707963267948966]
robot_start = [3.0, 3.0, 0.0]

[[tasks]]
id = 2
name = "second"
object_start = [3.0, 3.0, 0.0]
object_goal = [3.5, 1.0, 0.0]
robot_start = [1.0, 0.5, 0.0]
"#;

/// The field of an `Invalid` error, and its reason; anything else fails the test.
fn invalid(r: Result<impl std::fmt::Debug, ScenarioError>) -> (String, String, String) {
    match r {
        Err(ScenarioError::Invalid { origin, field, reason }) => (origin, field, reason),
        other => panic!("expected an Invalid error, got {other:?}"),
    }
}

/// The location and message of a `Parse` error; anything else fails the test.
fn parse_error(r: Result<impl std::fmt::Debug, ScenarioError>) -> (String, usize, usize, String) {
    match r {
        Err(ScenarioError::Parse {
            origin,
            line,
            column,
            message,
        }) => (origin, line, column, message),
        other => panic!("expected a Parse error, got {other:?}"),
    }
}

/// Validates task `index` of `tasks` for the test object in the test room.
fn check_task(tasks: &str, index: usize) -> Result<(), ScenarioError> {
    let room = parse_room(ROOM, "room.toml")?;
    let robot = parse_robot(ROBOT, "robot.toml")?;
    let object = parse_object(OBJECT, "box.toml")?;
    let tasks = parse_tasks(tasks, "tasks.toml")?;
    let task = tasks.get(index).ok_or_else(|| ScenarioError::Invalid {
        origin: "test".into(),
        field: "index".into(),
        reason: "no such task".into(),
    })?;
    validate_task(&room, &robot, &object, task)
}

#[test]
fn fixtures_are_valid() {
    assert!(parse_object(OBJECT, "box.toml").is_ok());
    assert!(parse_room(ROOM, "room.toml").is_ok());
    assert!(parse_robot(ROBOT, "robot.toml").is_ok());
    assert_eq!(check_task(TASKS, 0), Ok(()));
    assert_eq!(check_task(TASKS, 1), Ok(()));
}

#[test]
fn syntax_error_has_line_and_column() {
    // Line 3 (the text starts with a newline), the stray `=` at column 8.
    let text = OBJECT.replace("mass = 3.0", "mass = = 3.0");
    let (origin, line, column, message) = parse_error(parse_object(&text, "box.toml"));
    assert_eq!((origin.as_str(), line, column), ("box.toml", 3, 8), "{message}");
    let shown = parse_object(&text, "box.toml")
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(shown.starts_with("box.toml:3:8: "), "{shown}");
}

#[test]
fn type_error_has_line_and_column() {
    let text = ROBOT.replace("wheel_base = 0.235", "wheel_base = \"wide\"");
    let (_, line, column, _) = parse_error(parse_robot(&text, "robot.toml"));
    assert_eq!((line, column), (3, 14));
}

#[test]
fn an_array_with_a_value_too_many_is_an_error_at_its_line_not_truncated() {
    // toml alone reads the first N values of a longer array and drops the rest:
    // a robot start [x, y, θ, 9] would have run with θ and no word.
    let cases = [
        (
            "tasks.toml",
            TASKS.replace("robot_start = [3.0, 3.0, 0.0]", "robot_start = [3.0, 3.0, 0.0, 9.0]"),
            7,
        ),
        (
            "box.toml",
            OBJECT.replace("com = [0.0, 0.0]", "com = [0.0, 0.0, 99.0]"),
            5,
        ),
        (
            "box.toml",
            OBJECT.replace("position = [-0.18, 0.18]", "position = [-0.18, 0.18, nan]"),
            10,
        ),
        (
            "box.toml",
            OBJECT.replace("[0.2, -0.2], [0.2, 0.2]", "[0.2, -0.2, 7.0], [0.2, 0.2]"),
            6,
        ),
        (
            "room.toml",
            ROOM.replace("[4.5, 3.0], [4.25, 3.5]", "[4.5, 3.0], [4.25, 3.5, 1.0]"),
            11,
        ),
    ];
    for (origin, text, want) in cases {
        let (at, line, _, message) = match origin {
            "tasks.toml" => parse_error(parse_tasks(&text, origin)),
            "room.toml" => parse_error(parse_room(&text, origin)),
            _ => parse_error(parse_object(&text, origin)),
        };
        assert_eq!((at.as_str(), line), (origin, want), "{message}");
        assert!(
            message.contains("invalid length") && message.contains("expected an array of exactly"),
            "{message}"
        );
    }
    let short = TASKS.replace("robot_start = [3.0, 3.0, 0.0]", "robot_start = [3.0, 3.0]");
    let (_, line, _, message) = parse_error(parse_tasks(&short, "tasks.toml"));
    assert_eq!(line, 7, "{message}");
}

#[test]
fn unknown_field_rejected() {
    let text = OBJECT.replace("inertia = 0.2\n", "inertia = 0.2\ncolour = \"blue\"\n");
    let (_, line, column, message) = parse_error(parse_object(&text, "box.toml"));
    assert_eq!((line, column), (5, 1));
    assert!(message.contains("unknown field `colour`"), "{message}");
}

#[test]
fn unknown_contact_field_and_kind_rejected() {
    let text = OBJECT.replace("mu = 0.2, viscous", "mu = 0.2, sticky = 1.0, viscous");
    let (_, _, _, message) = parse_error(parse_object(&text, "box.toml"));
    assert!(message.contains("sticky"), "{message}");
    let text = OBJECT.replace("kind = \"glide\"", "kind = \"skid\"");
    let (_, _, _, message) = parse_error(parse_object(&text, "box.toml"));
    assert!(message.contains("skid"), "{message}");
}

#[test]
fn unknown_field_in_other_files_rejected() {
    let (_, line, _, _) = parse_error(parse_robot(&format!("{ROBOT}colour = 1\n"), "robot.toml"));
    assert_eq!(line, 8);
    assert!(
        parse_error(parse_room(
            &ROOM.replace("name = \"plant\"", "name = \"plant\"\nheight = 1.0"),
            "room.toml"
        ))
        .3
        .contains("height")
    );
    assert!(
        parse_error(parse_tasks(
            &TASKS.replace("id = 2", "id = 2\ncolour = 1"),
            "tasks.toml"
        ))
        .3
        .contains("colour")
    );
}

#[test]
fn missing_field_rejected() {
    let text = OBJECT.replace("inertia = 0.2\n", "");
    assert!(parse_error(parse_object(&text, "box.toml")).3.contains("inertia"));
}

#[test]
fn non_positive_mass_rejected() {
    for mass in ["0.0", "-3.0", "nan"] {
        let text = OBJECT.replace("mass = 3.0", &format!("mass = {mass}"));
        let (origin, field, _) = invalid(parse_object(&text, "box.toml"));
        assert_eq!((origin.as_str(), field.as_str()), ("box.toml", "mass"));
    }
}

#[test]
fn leg_outside_footprint_rejected() {
    let text = OBJECT.replace("position = [0.18, -0.18]", "position = [0.25, -0.18]");
    let (_, field, reason) = invalid(parse_object(&text, "box.toml"));
    assert_eq!(field, "legs[1].position");
    assert!(reason.contains("outside the footprint"), "{reason}");
}

#[test]
fn leg_diameter_outside_gripper_range_rejected() {
    let text = OBJECT.replace(
        "diameter = 0.04\ngraspable = true\ncontact = { kind = \"glide\"",
        "diameter = 0.08\ngraspable = true\ncontact = { kind = \"glide\"",
    );
    let e = parse_object(&text, "box.toml")
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.starts_with("box.toml: field `legs[1].diameter`: 0.08 m is outside 0.030..=0.050 m"),
        "{e}"
    );
}

#[test]
fn prior_bounds_excluding_mean_rejected() {
    let text = OBJECT.replace(
        "b = { mean = 0.18, sd = 0.05, lower = 0.02, upper = 0.2 }",
        "b = { mean = 0.3, sd = 0.05, lower = 0.02, upper = 0.2 }",
    );
    let (_, field, reason) = invalid(parse_object(&text, "box.toml"));
    assert_eq!(field, "priors.two_wheel.b.mean");
    assert!(reason.contains("outside the prior's bounds"), "{reason}");
}

#[test]
fn prior_missing_or_unknown_parameter_rejected() {
    let text = OBJECT.replace("mu_theta = { mean = 2.0, sd = 2.0, lower = 0.01, upper = 50.0 }\n", "");
    let (_, field, reason) = invalid(parse_object(&text, "box.toml"));
    assert_eq!(field, "priors.friction_only.mu_theta");
    assert!(reason.contains("friction_only"), "{reason}");
    let text = OBJECT.replace(
        "[priors.friction_only]\n",
        "[priors.friction_only]\nm = { mean = 3.0, sd = 1.0, lower = 0.5, upper = 9.0 }\n",
    );
    let (_, field, _) = invalid(parse_object(&text, "box.toml"));
    assert_eq!(field, "priors.friction_only.m");
}

#[test]
fn no_graspable_leg_rejected() {
    let text = OBJECT.replace("graspable = true", "graspable = false");
    let (_, field, reason) = invalid(parse_object(&text, "box.toml"));
    assert_eq!(field, "legs");
    assert!(reason.contains("graspable"), "{reason}");
}

#[test]
fn invalid_robot_rejected() {
    let text = ROBOT.replace("body_radius = 0.17", "body_radius = -0.17");
    let (origin, field, _) = invalid(parse_robot(&text, "robot.toml"));
    assert_eq!((origin.as_str(), field.as_str()), ("robot.toml", "body_radius"));
}

#[test]
fn object_start_inside_obstacle_rejected() {
    // The footprint reaches y 1.6 > 1.5, into the bed.
    let tasks = TASKS.replace("object_start = [3.0, 1.0, 0.0]", "object_start = [1.0, 1.4, 0.0]");
    let (origin, field, reason) = invalid(check_task(&tasks, 0));
    assert_eq!(
        (origin.as_str(), field.as_str()),
        ("tasks.toml", "tasks[0].object_start")
    );
    assert!(
        reason.contains("task 1") && reason.contains("`box`") && reason.contains("obstacle `bed`"),
        "{reason}"
    );
}

#[test]
fn object_goal_inside_obstacle_rejected() {
    let tasks = TASKS.replace("object_goal = [3.5, 1.0, 0.0]", "object_goal = [4.25, 3.3, 0.0]");
    let (_, field, reason) = invalid(check_task(&tasks, 1));
    assert_eq!(field, "tasks[1].object_goal");
    assert!(
        reason.contains("task 2") && reason.contains("obstacle `plant`"),
        "{reason}"
    );
}

#[test]
fn touching_an_obstacle_counts() {
    // The rotated footprint's edge lies exactly on the bed's side x = 2.0.
    let tasks = TASKS.replace(
        "object_goal = [1.0, 1.0, 1.5707963267948966]",
        "object_goal = [2.2, 2.0, 1.5707963267948966]",
    );
    let (_, field, _) = invalid(check_task(&tasks, 0));
    assert_eq!(field, "tasks[0].object_goal");
}

#[test]
fn object_beyond_walls_rejected() {
    let tasks = TASKS.replace("object_goal = [3.5, 1.0, 0.0]", "object_goal = [4.9, 1.0, 0.0]");
    let (_, field, reason) = invalid(check_task(&tasks, 1));
    assert_eq!(field, "tasks[1].object_goal");
    assert!(reason.contains("walls"), "{reason}");
}

#[test]
fn robot_start_inside_obstacle_rejected() {
    let tasks = TASKS.replace("robot_start = [3.0, 3.0, 0.0]", "robot_start = [2.1, 2.0, 0.0]");
    let (_, field, reason) = invalid(check_task(&tasks, 0));
    assert_eq!(field, "tasks[0].robot_start");
    assert!(
        reason.contains("robot body") && reason.contains("obstacle `bed`"),
        "{reason}"
    );
}

#[test]
fn robot_start_at_wall_or_on_object_rejected() {
    let tasks = TASKS.replace("robot_start = [3.0, 3.0, 0.0]", "robot_start = [0.1, 0.5, 0.0]");
    let (_, field, reason) = invalid(check_task(&tasks, 0));
    assert_eq!(field, "tasks[0].robot_start");
    assert!(reason.contains("walls"), "{reason}");
    let tasks = TASKS.replace("robot_start = [3.0, 3.0, 0.0]", "robot_start = [3.3, 1.0, 0.0]");
    let (_, field, reason) = invalid(check_task(&tasks, 0));
    assert_eq!(field, "tasks[0].robot_start");
    assert!(reason.contains("object's footprint"), "{reason}");
}

#[test]
fn override_moves_the_checked_pose_and_is_named() {
    let task = "[[tasks]]\nid = 1\nname = \"t\"\nobject_start = [1.0, 1.4, 0.0]\nobject_goal = [3.5, 1.0, 0.0]\n\
                robot_start = [4.0, 0.5, 0.0]\n[[tasks.overrides]]\nobject = \"box\"\nobject_start = [1.0, 1.2, 0.0]\n\
                reason = \"clear of the bed\"\n";
    // The base start overlaps the bed; the override for this object clears it.
    assert_eq!(check_task(task, 0), Ok(()));
    // The same override for another object leaves the base pose, which collides.
    let other = task.replace("object = \"box\"", "object = \"rack\"");
    let (_, field, _) = invalid(check_task(&other, 0));
    assert_eq!(field, "tasks[0].object_start");
    // An override that is itself in collision is reported under its own path.
    let bad = task.replace("object_start = [1.0, 1.2, 0.0]", "object_start = [1.0, 1.35, 0.0]");
    let (_, field, reason) = invalid(check_task(&bad, 0));
    assert_eq!(field, "tasks[0].overrides[0].object_start");
    assert!(reason.contains("obstacle `bed`"), "{reason}");
}
