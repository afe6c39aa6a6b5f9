//! `cargo xtask scenarios`: loads and validates every scenario file and prints a summary.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use caster_controller::ControllerConfig;
use caster_model::{Create2, ObjectSpec};
use caster_scenario::{
    Room, Task, parse_object, parse_robot, parse_room, parse_tasks, validate_overrides, validate_task,
};

/// Everything in a scenarios directory, parsed and checked file by file.
pub(crate) struct Loaded {
    pub(crate) robot: Create2,
    pub(crate) room: Room,
    pub(crate) tasks: Vec<Task>,
    pub(crate) objects: Vec<ObjectSpec>,
    /// `controller.toml`'s tables.
    pub(crate) controller: ControllerFile,
}

/// `controller.toml`: the `[controller]` table, and per-object tables
/// `[objects.<name>]` that override some of its keys for one object.
#[derive(Clone, Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ControllerFile {
    #[serde(default)]
    controller: toml::Table,
    #[serde(default)]
    objects: std::collections::BTreeMap<String, toml::Table>,
    #[serde(skip)]
    pub(crate) origin: String,
}

impl ControllerFile {
    /// The validated configuration for `object`: the `[controller]` keys,
    /// then the object's own.
    pub(crate) fn for_object(&self, object: &str) -> Result<ControllerConfig> {
        let mut merged = self.controller.clone();
        if let Some(over) = self.objects.get(object) {
            merged.extend(over.clone());
        }
        let config: ControllerConfig = merged
            .try_into()
            .with_context(|| format!("{}: [objects.{object}] is not a valid override", self.origin))?;
        let table = if self.objects.contains_key(object) {
            format!("[controller] with [objects.{object}] over it")
        } else {
            "[controller]".to_string()
        };
        config
            .validate()
            .map_err(|e| anyhow::anyhow!("{}: {table}, for `{object}`: {e}", self.origin))?;
        Ok(config)
    }
}

/// Loads and validates `robot.toml`, `room.toml`, `tasks.toml` and
/// `objects/*.toml` in `dir`, checks every task with every object, and prints
/// a short table. Fails naming the file (and field) at the first unusable
/// file, or listing every task × object pair that does not work.
pub fn run(dir: &Path) -> Result<()> {
    let loaded = load(dir)?;
    let mut failures = Vec::new();
    for task in &loaded.tasks {
        for object in &loaded.objects {
            if let Err(e) = validate_task(&loaded.room, &loaded.robot, object, task) {
                failures.push(e.to_string());
            } else if let Err(e) = caster_trials::check_route(&loaded.room, object, task) {
                failures.push(format!("{}: {e}", origin(dir, &dir.join("room.toml"))));
            } else if let Err(e) = crate::simulate::cell(&loaded, dir, &object.name, task.id, None) {
                // The rest of what the trials check before any runs (a
                // `goal_tolerance` past the paper's region), so that this
                // command passes only what `simulate` and `reproduce` take.
                failures.push(format!("{e:#}"));
            }
        }
    }
    if !failures.is_empty() {
        bail!(
            "{} task × object pairs are invalid:\n  {}",
            failures.len(),
            failures.join("\n  ")
        );
    }
    let report = summary(&loaded, &reach(&loaded)?);
    // Printing the summary is this command's whole output.
    #[allow(clippy::print_stdout)]
    {
        print!("{report}");
    }
    Ok(())
}

fn read(path: &Path) -> Result<String> {
    fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))
}

/// The name a file goes by in messages: relative to the scenarios folder's
/// parent (`scenarios/objects/walker.toml`), whatever directory the task runs in.
fn origin(dir: &Path, path: &Path) -> String {
    match (dir.file_name(), path.strip_prefix(dir)) {
        (Some(name), Ok(rel)) => Path::new(name).join(rel).display().to_string(),
        _ => path.display().to_string(),
    }
}

pub(crate) fn load(dir: &Path) -> Result<Loaded> {
    let file = |name: &str| {
        let path = dir.join(name);
        let origin = origin(dir, &path);
        (path, origin)
    };
    let (path, name) = file("robot.toml");
    let robot = parse_robot(&read(&path)?, &name).with_context(|| format!("invalid robot file {name}"))?;
    let (path, name) = file("room.toml");
    let room = parse_room(&read(&path)?, &name).with_context(|| format!("invalid room file {name}"))?;
    let (path, name) = file("tasks.toml");
    let tasks = parse_tasks(&read(&path)?, &name).with_context(|| format!("invalid tasks file {name}"))?;

    let (objects_dir, _) = file("objects");
    let mut paths: Vec<PathBuf> = fs::read_dir(&objects_dir)
        .with_context(|| format!("cannot list {}", objects_dir.display()))?
        .map(|entry| entry.map(|e| e.path()))
        .collect::<Result<_, _>>()
        .with_context(|| format!("cannot list {}", objects_dir.display()))?;
    paths.retain(|p| p.extension().is_some_and(|x| x == "toml"));
    paths.sort();
    if paths.is_empty() {
        bail!("{} holds no object file (*.toml)", objects_dir.display());
    }
    let mut objects = Vec::with_capacity(paths.len());
    for path in &paths {
        let name = origin(dir, path);
        let spec = parse_object(&read(path)?, &name).with_context(|| format!("invalid object file {name}"))?;
        // Overrides and reports refer to objects by name, files by stem; keep them one.
        let stem = path.file_stem().map(|s| s.to_string_lossy()).unwrap_or_default();
        if spec.name != stem {
            bail!(
                "{name}: the object is named `{}`; it must match the file name `{stem}`",
                spec.name
            );
        }
        // The robot's own rule, lateral ≤ axial, for the lateral limit an
        // object sets for its grasp (the walker's frame holds more sideways).
        if let Some(lateral) = spec.lateral_force_max
            && lateral > robot.axial_force_max
        {
            bail!(
                "{name}: lateral_force_max = {lateral} N is more than the robot's axial_force_max, {} N; \
                 the grasp cannot hold more sideways than along the gripper",
                robot.axial_force_max
            );
        }
        objects.push(spec);
    }
    let (path, name) = file("controller.toml");
    // Required, though every key in it is optional: a folder without it
    // would run on the defaults without a word, and lose the shipped
    // per-object overrides (the walker's `force_rate`).
    if !path.exists() {
        bail!("{name}: not found; copy the shipped scenarios/controller.toml (an empty file takes every default)");
    }
    let text = read(&path)?;
    // Typed once first, so that a key of the wrong type or name, in
    // [controller] or in an [objects.<name>] override (each a partial
    // ControllerConfig, whose missing keys default), names its line.
    #[derive(serde::Deserialize)]
    #[allow(dead_code)]
    struct Typed {
        #[serde(default)]
        controller: ControllerConfig,
        #[serde(default)]
        objects: std::collections::BTreeMap<String, ControllerConfig>,
    }
    toml::from_str::<Typed>(&text).with_context(|| format!("invalid controller file {name}"))?;
    let mut controller: ControllerFile =
        toml::from_str(&text).with_context(|| format!("invalid controller file {name}"))?;
    controller.origin = name;
    for object in controller.objects.keys() {
        if !objects.iter().any(|o| &o.name == object) {
            bail!(
                "{}: [objects.{object}]: there is no object `{object}`",
                controller.origin
            );
        }
    }
    for o in &objects {
        controller.for_object(&o.name)?;
    }
    // Every command that loads the folder, not only `scenarios`: a
    // misspelt object in a task's override would otherwise leave that
    // object on the shared poses without a word.
    let names: Vec<&str> = objects.iter().map(|o| o.name.as_str()).collect();
    validate_overrides(&tasks, &names)?;
    Ok(Loaded {
        robot,
        room,
        tasks,
        objects,
        controller,
    })
}

fn extent(points: &[[f64; 2]], axis: usize) -> f64 {
    let lo = points.iter().map(|p| p[axis]).fold(f64::INFINITY, f64::min);
    let hi = points.iter().map(|p| p[axis]).fold(f64::NEG_INFINITY, f64::max);
    hi - lo
}

/// For each task and object: how many graspable legs the robot can take at
/// the task's start (`caster_controller::can_grasp`, Algorithm 1's own test),
/// of how many. With none, Algorithm 1 finds no leg and the object stays put.
fn reach(l: &Loaded) -> Result<Vec<Vec<(usize, usize)>>> {
    let scene = caster_trials::scene(&l.room)?;
    // Per object once: its configuration, geometry and graspable legs.
    let objects = l
        .objects
        .iter()
        .map(|o| {
            let graspable: Vec<usize> = (0..o.legs.len()).filter(|&k| o.legs[k].graspable).collect();
            Ok((
                o,
                l.controller.for_object(&o.name)?,
                caster_trials::geometry(o, &l.robot),
                graspable,
            ))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(l.tasks
        .iter()
        .map(|task| {
            objects
                .iter()
                .map(|(o, config, geometry, graspable)| {
                    let start = task.poses_for(&o.name).object_start;
                    let can = graspable
                        .iter()
                        .filter(|&&k| caster_controller::can_grasp(geometry, &l.robot, &scene, config, start, k))
                        .count();
                    (can, graspable.len())
                })
                .collect()
        })
        .collect())
}

fn summary(l: &Loaded, reach: &[Vec<(usize, usize)>]) -> String {
    let mut out = String::new();
    let mut line = |s: String| {
        out.push_str(&s);
        out.push('\n');
    };
    line(format!(
        "{:<12} {:>9} {:>13} {:>10} {:>13}",
        "object", "mass [kg]", "size x×y [m]", "graspable", "lateral [N]"
    ));
    for o in &l.objects {
        let graspable = o.legs.iter().filter(|leg| leg.graspable).count();
        let lateral = match o.lateral_force_max {
            Some(f) => format!("{f}"),
            None => format!("{} (robot)", l.robot.lateral_force_max),
        };
        line(format!(
            "{:<12} {:>9.2} {:>13} {:>10} {:>13}",
            o.name,
            o.mass,
            format!("{:.2}×{:.2}", extent(&o.footprint, 0), extent(&o.footprint, 1)),
            format!("{graspable}/{}", o.legs.len()),
            lateral
        ));
    }
    let w = l.room.walls;
    let obstacles: Vec<&str> = l.room.obstacles.iter().map(|o| o.name.as_str()).collect();
    line(String::new());
    line(format!(
        "room {}: {:.2}×{:.2} m, obstacles: {}",
        l.room.name,
        w.x_max - w.x_min,
        w.y_max - w.y_min,
        obstacles.join(", ")
    ));
    let c = &l.controller;
    line(if c.objects.is_empty() {
        format!("controller: {}", c.origin)
    } else {
        let names: Vec<&str> = c.objects.keys().map(String::as_str).collect();
        format!("controller: {}, with overrides for {}", c.origin, names.join(", "))
    });
    line(String::new());
    line(format!("{:<3} {:<70} {}", "id", "task", "overrides"));
    for t in &l.tasks {
        let overrides: Vec<&str> = t.overrides.iter().map(|o| o.object.as_str()).collect();
        let overrides = if overrides.is_empty() {
            "-".to_string()
        } else {
            overrides.join(", ")
        };
        line(format!("{:<3} {:<70} {overrides}", t.id, t.name));
    }
    line(String::new());
    line(format!(
        "all {} task × object pairs valid",
        l.tasks.len() * l.objects.len()
    ));
    line(String::new());
    line("graspable legs the robot can stand at when each task starts:".to_string());
    let names: Vec<String> = l.objects.iter().map(|o| format!("{:>12}", o.name)).collect();
    line(format!("{:<3} {}", "id", names.join(" ")));
    let mut stuck = Vec::new();
    for (t, row) in l.tasks.iter().zip(reach) {
        let cells: Vec<String> = row
            .iter()
            .map(|(can, of)| format!("{:>12}", format!("{can}/{of}")))
            .collect();
        line(format!("{:<3} {}", t.id, cells.join(" ")));
        for (o, (can, _)) in l.objects.iter().zip(row) {
            if *can == 0 {
                stuck.push(format!("task {} × {}", t.id, o.name));
            }
        }
    }
    if !stuck.is_empty() {
        line(format!(
            "warning: no leg to take at the start of {}: Algorithm 1 finds none and the robot stays put; \
             move the start with an override (docs/scenarios.md) if the object should be movable there",
            stuck.join(", ")
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    /// The shipped scenarios with `controller.toml` replaced, in a fresh folder.
    fn with_controller(tag: &str, text: &str) -> PathBuf {
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let dir = std::env::temp_dir().join(format!("caster-scenarios-{tag}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(dir.join("objects")).expect("mkdir");
        for name in ["robot.toml", "room.toml", "tasks.toml"] {
            fs::copy(shipped.join(name), dir.join(name)).expect("copy");
        }
        for entry in fs::read_dir(shipped.join("objects")).expect("objects") {
            let path = entry.expect("entry").path();
            fs::copy(&path, dir.join("objects").join(path.file_name().expect("name"))).expect("copy");
        }
        fs::write(dir.join("controller.toml"), text).expect("write");
        dir
    }

    #[test]
    fn a_bad_key_in_an_object_override_names_its_line_and_a_bad_value_its_table() {
        let cases = [
            (
                "type",
                "[controller]\nhorizon = 15\n\n[objects.walker]\nhorizon = \"x\"\n",
                &["line 5", "expected usize"][..],
            ),
            (
                "name",
                "[objects.walker]\nhorizn = 3\n",
                &["line 2", "unknown field `horizn`"][..],
            ),
            (
                "range",
                "[controller]\nhorizon = 15\n\n[objects.walker]\nhorizon = 0\n",
                &["[objects.walker] over it", "controller.horizon"][..],
            ),
        ];
        for (tag, text, said) in cases {
            let dir = with_controller(tag, text);
            let err = format!("{:#}", load(&dir).err().expect("refused"));
            let _ = fs::remove_dir_all(&dir);
            assert!(err.contains("controller.toml"), "{tag}: {err}");
            for s in said {
                assert!(err.contains(s), "{tag}: `{s}` not in {err}");
            }
        }
    }

    #[test]
    fn an_object_lateral_limit_above_the_robots_axial_one_is_refused_by_its_file() {
        let dir = with_controller("lateral", "");
        let path = dir.join("objects/walker.toml");
        let text = fs::read_to_string(&path).expect("read");
        let shipped = "lateral_force_max = 10.0";
        assert!(
            text.contains(shipped),
            "the walker's lateral limit moved; update this test"
        );
        fs::write(&path, text.replacen(shipped, "lateral_force_max = 1e6", 1)).expect("write");
        let err = format!("{:#}", load(&dir).err().expect("refused"));
        let _ = fs::remove_dir_all(&dir);
        assert!(err.contains("walker.toml: lateral_force_max = 1000000 N"), "{err}");
    }

    #[test]
    fn a_folder_without_a_controller_file_is_refused_naming_it() {
        let dir = with_controller("absent", "");
        fs::remove_file(dir.join("controller.toml")).expect("remove");
        let err = format!("{:#}", load(&dir).err().expect("refused"));
        let _ = fs::remove_dir_all(&dir);
        assert!(err.contains("controller.toml: not found"), "{err}");
    }

    #[test]
    fn a_misspelt_object_in_a_task_override_is_refused_by_every_command_that_loads_the_folder() {
        let dir = with_controller("override", "");
        let tasks = fs::read_to_string(dir.join("tasks.toml")).expect("read");
        let shipped = "object = \"blue_chair\"";
        assert!(tasks.contains(shipped), "the shipped overrides moved; update this test");
        fs::write(
            dir.join("tasks.toml"),
            tasks.replacen(shipped, "object = \"blue_chiar\"", 1),
        )
        .expect("write");
        // `load` is what simulate, export-miqp and reproduce call.
        let err = format!("{:#}", load(&dir).err().expect("refused"));
        let _ = fs::remove_dir_all(&dir);
        assert!(err.contains("tasks.toml") && err.contains("blue_chiar"), "{err}");
        assert!(err.contains(".overrides[0].object"), "{err}");
    }

    #[test]
    fn a_goal_tolerance_the_trials_refuse_fails_the_check_too() {
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let text = fs::read_to_string(shipped.join("controller.toml")).expect("read");
        let line = "goal_tolerance = [0.08, 0.16]";
        assert!(text.contains(line), "the shipped tolerance moved; update this test");
        let dir = with_controller("tolerance", &text.replacen(line, "goal_tolerance = [0.12, 0.16]", 1));
        let err = format!("{:#}", run(&dir).expect_err("refused"));
        let _ = fs::remove_dir_all(&dir);
        assert!(
            err.contains("controller.goal_tolerance") && err.contains("task × object pairs"),
            "{err}"
        );
    }
}
