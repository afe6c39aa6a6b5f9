//! `cargo xtask datasets`: regenerates (or, with `--check`, verifies) the synthetic force/motion recordings.

use crate::scenarios;
use anyhow::{Context, Result, bail};
use caster_model::{Contact, ObjectSpec};
use caster_sim::dataset::{Protocol, Trial, collect};
use caster_sim::{Plant, PlantObject, SimConfig, physics_substeps};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

/// The base seed; each object's seed adds a hash of its name, so adding an
/// object never changes another's data.
pub const BASE_SEED: u64 = 2026;

/// The CSV header, fixed by `docs/datasets.md`.
pub const HEADER: &str = "t,leg,fx,fy,x,y,theta,robot_x,robot_y,robot_theta";

/// FNV-1a, a stable hash that does not depend on the Rust version.
fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The seed of one object's recordings.
pub fn object_seed(name: &str) -> u64 {
    BASE_SEED.wrapping_add(fnv1a(name) % 1_000_000_007)
}

/// Every file of one object's dataset, by path relative to the datasets folder.
fn render(
    spec: &ObjectSpec,
    config: &SimConfig,
    protocol: &Protocol,
    trials: &[Trial],
    seed: u64,
) -> Result<BTreeMap<PathBuf, String>> {
    let mut files = BTreeMap::new();
    let dir = PathBuf::from(&spec.name);
    for (i, trial) in trials.iter().enumerate() {
        let (split, k) = if i < protocol.train {
            ("train", i)
        } else {
            ("test", i - protocol.train)
        };
        files.insert(dir.join(split).join(format!("{k:03}.csv")), csv(trial));
    }
    files.insert(dir.join("truth.toml"), truth(spec, config, protocol, trials, seed)?);
    Ok(files)
}

fn csv(trial: &Trial) -> String {
    let mut out = String::with_capacity(64 * (trial.rows.len() + 1));
    out.push_str(HEADER);
    out.push('\n');
    for r in &trial.rows {
        // Fixed decimals keep the files byte-for-byte reproducible and small:
        // 0.1 mm and 1e-4 rad are below the motion-capture noise.
        let _ = writeln!(
            out,
            "{:.1},{},{:.4},{:.4},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5}",
            r.t, r.leg, r.force.x, r.force.y, r.object[0], r.object[1], r.object[2], r.robot[0], r.robot[1], r.robot[2]
        );
    }
    out
}

fn truth(spec: &ObjectSpec, config: &SimConfig, protocol: &Protocol, trials: &[Trial], seed: u64) -> Result<String> {
    let plant = PlantObject::from_spec(spec, config.gravity).with_context(|| format!("object `{}`", spec.name))?;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# Ground truth of the `{}` recordings: written by `cargo xtask datasets`; do not edit.",
        spec.name
    );
    let _ = writeln!(
        t,
        "# Plant: the `hifi` contact simulator of crates/sim. Protocol: docs/datasets.md.\n"
    );
    let _ = writeln!(t, "object = \"{}\"\nseed = {seed}\nplant = \"hifi\"\n", spec.name);
    let _ = writeln!(
        t,
        "[protocol]\ntrials = {}\ntrain = {}\ntest = {}",
        protocol.trials,
        protocol.train,
        protocol.trials - protocol.train
    );
    let _ = writeln!(
        t,
        "min_duration = {:?}\nmax_duration = {:?}",
        protocol.min_duration, protocol.max_duration
    );
    let _ = writeln!(
        t,
        "sample_rate_hz = {:?}\nforce_filter = \"butterworth order {} cutoff {:?} Hz, zero-phase\"\n",
        1.0 / config.control_dt,
        protocol.filter_order,
        protocol.filter_cutoff_hz
    );
    let m = config.mocap;
    let _ = writeln!(
        t,
        "[sensors]\nmocap_position_sd = {:?}\nmocap_angle_sd = {:?}\nmocap_latency = {:?}\nforce_axes = {}\nforce_noise_sd = {:?}\nwheel_speed_noise_sd = {:?}\n",
        m.position_sd,
        m.angle_sd,
        m.latency,
        if config.force_sensor.lateral { 2 } else { 1 },
        config.force_sensor.noise_sd,
        config.robot.wheel_noise_sd
    );
    let _ = writeln!(
        t,
        "[body]\nmass = {:?}\ninertia = {:?}\ncom = [{:?}, {:?}]\n",
        spec.mass, spec.inertia, spec.com[0], spec.com[1]
    );
    for (leg, p) in spec.legs.iter().zip(&plant.legs) {
        let _ = writeln!(
            t,
            "[[legs]]\nname = \"{}\"\nposition = [{:?}, {:?}]\nload = {:.4}",
            leg.name, leg.position[0], leg.position[1], p.load
        );
        let contact = match leg.contact {
            Contact::Wheel {
                angle,
                rolling,
                lateral,
            } => format!("{{ kind = \"wheel\", angle = {angle:?}, rolling = {rolling:?}, lateral = {lateral:?} }}"),
            Contact::Caster {
                trail,
                rolling,
                lateral,
                swivel_damping,
            } => format!(
                "{{ kind = \"caster\", trail = {trail:?}, rolling = {rolling:?}, lateral = {lateral:?}, swivel_damping = {swivel_damping:?} }}"
            ),
            Contact::Glide { mu, viscous, v_reg } => {
                format!("{{ kind = \"glide\", mu = {mu:?}, viscous = {viscous:?}, v_reg = {v_reg:?} }}")
            }
        };
        let _ = writeln!(t, "contact = {contact}\n");
    }
    for (i, trial) in trials.iter().enumerate() {
        let _ = writeln!(
            t,
            "[[trials]]\nindex = {i}\nseed = {}\nleg = {}\nmode = \"{}\"\napproach = {:.4}\nduration = {:.1}\n",
            trial.seed,
            trial.leg,
            if trial.push { "push" } else { "pull" },
            trial.approach,
            trial.rows.last().map_or(0.0, |r| r.t)
        );
    }
    Ok(t)
}

/// Generates every object's dataset in memory.
fn generate(scenario_dir: &Path, two_axis: bool) -> Result<(BTreeMap<PathBuf, String>, Vec<String>)> {
    let loaded = scenarios::load(scenario_dir)?;
    let mut config = SimConfig::default();
    config.force_sensor.lateral = two_axis;
    let protocol = Protocol::PAPER;
    let mut files = BTreeMap::new();
    let mut summaries = Vec::new();
    for spec in &loaded.objects {
        let seed = object_seed(&spec.name);
        let trials = collect(spec, &loaded.robot, &config, Plant::Hifi, &protocol, seed)
            .with_context(|| format!("recording `{}`", spec.name))?;
        files.extend(render(spec, &config, &protocol, &trials, seed)?);
        let plant = PlantObject::from_spec(spec, config.gravity).with_context(|| format!("object `{}`", spec.name))?;
        let physics_dt = config.control_dt / f64::from(physics_substeps(&plant, &loaded.robot, &Plant::Hifi, &config));
        summaries.push(summary(&spec.name, seed, physics_dt, &trials));
    }
    Ok((files, summaries))
}

/// One line of the summary table.
fn summary(name: &str, seed: u64, physics_dt: f64, trials: &[Trial]) -> String {
    let pushes = trials.iter().filter(|t| t.push).count();
    let durations: Vec<f64> = trials.iter().map(|t| t.rows.last().map_or(0.0, |r| r.t)).collect();
    let min = durations.iter().copied().fold(f64::INFINITY, f64::min);
    let max = durations.iter().copied().fold(0.0, f64::max);
    let mean = durations.iter().sum::<f64>() / durations.len().max(1) as f64;
    // A trial's seed is base + 1000 i + attempt, so its attempt number is recoverable.
    let redrawn: u64 = trials
        .iter()
        .enumerate()
        .map(|(i, t)| t.seed.wrapping_sub(seed).wrapping_sub(1000 * i as u64))
        .sum();
    format!(
        "{name:<12} {seed:<11} {pushes:>4}  {:>4}  {min:>6.1} / {mean:>4.1} / {max:>4.1}        {redrawn:>4}             {:.3}",
        trials.len() - pushes,
        physics_dt * 1e3
    )
}

/// Whether the generator could have named `path`: a trial's `NNN.csv`, or `truth.toml`.
fn generator_named(path: &Path) -> bool {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
    name == "truth.toml"
        || name
            .strip_suffix(".csv")
            .is_some_and(|stem| stem.len() == 3 && stem.bytes().all(|b| b.is_ascii_digit()))
}

fn list(d: &Path) -> Result<Vec<PathBuf>> {
    match fs::read_dir(d) {
        Ok(entries) => entries
            .map(|e| Ok(e.with_context(|| format!("listing {}", d.display()))?.path()))
            .collect(),
        Err(_) => Ok(Vec::new()),
    }
}

/// The CSV files of one object folder's `train/` and `test/`.
fn recordings(object: &Path) -> Result<Vec<PathBuf>> {
    let mut found = Vec::new();
    for split in ["train", "test"] {
        for file in list(&object.join(split))? {
            if file.is_file() && file.extension().is_some_and(|e| e == "csv") {
                found.push(file);
            }
        }
    }
    Ok(found)
}

/// Every file of the generator's layout under `dir`, relative to `dir`:
/// `<object>/truth.toml` and `<object>/{train,test}/*.csv`, in the object
/// folders the generator owns, those holding its `truth.toml`. A folder
/// without one (a user's own recordings, beside the generated ones) is not
/// the generator's to check or remove, and nor is anything outside the
/// layout (`--dir results` holds posteriors too).
fn existing(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut found = Vec::new();
    for object in list(dir)?.into_iter().filter(|p| p.is_dir()) {
        let truth = object.join("truth.toml");
        if truth.is_file() {
            found.push(truth);
            found.extend(recordings(&object)?);
        }
    }
    let mut found: Vec<PathBuf> = found
        .into_iter()
        .map(|p| p.strip_prefix(dir).map(Path::to_path_buf).unwrap_or(p))
        .collect();
    found.sort();
    Ok(found)
}

/// Refuses to write where the files are not the generator's: an object
/// folder holding recordings but no `truth.toml` (they would be overwritten
/// or mixed with generated ones), or, in a folder of the generator's, a CSV
/// it would never name (`learn` reads every CSV of the folder).
fn check_ownership(dir: &Path, files: &BTreeMap<PathBuf, String>, present: &[PathBuf]) -> Result<()> {
    let objects: std::collections::BTreeSet<&Path> = files
        .keys()
        .filter_map(|rel| rel.components().next().map(|c| Path::new(c.as_os_str())))
        .collect();
    for object in objects {
        refuse_foreign(&dir.join(object))?;
    }
    if let Some(rel) = present
        .iter()
        .find(|rel| !files.contains_key(*rel) && !generator_named(rel))
    {
        return Err(stray(&dir.join(rel)));
    }
    Ok(())
}

/// Refuses an object folder that holds recordings but not the generator's
/// `truth.toml`: someone else's data, which `learn` would read with the rest.
fn refuse_foreign(folder: &Path) -> Result<()> {
    if folder.join("truth.toml").is_file() {
        return Ok(());
    }
    if let Some(csv) = recordings(folder)?.first() {
        bail!(
            "{} holds recordings the generator did not write ({}, with no truth.toml in the \
             folder): keep your own data in another folder, or give `--dir` an empty one",
            folder.display(),
            csv.display()
        );
    }
    Ok(())
}

/// The error for a CSV the generator would never name, in a folder of its own.
fn stray(path: &Path) -> anyhow::Error {
    anyhow::anyhow!(
        "{} is not a file the generator names, in a folder it writes: move it out \
         (`learn` reads every CSV of a train folder)",
        path.display()
    )
}

/// Where `on_disk` first departs from what the generator `made`, in words:
/// a line that differs, or, when every line both have agrees, how their
/// lengths differ (a file cut at a line end, or with a blank line more).
fn first_difference(on_disk: &str, made: &str) -> String {
    let (a, b) = (on_disk.lines().count(), made.lines().count());
    match on_disk.lines().zip(made.lines()).position(|(x, y)| x != y) {
        Some(i) => format!("first at line {}", i + 1),
        None if a != b => format!("the file has {a} lines, the generator's {b}"),
        // `lines` takes \r\n for a line end too.
        None if on_disk.contains('\r') => "its lines end in \\r\\n, the generator's in \\n".to_string(),
        None => format!("line {a} has no line end"),
    }
}

/// `cargo xtask datasets [--check] [--plot]`.
pub fn run(scenario_dir: &Path, out_dir: &Path, check: bool, plot: bool, two_axis: bool) -> Result<()> {
    // Before the minutes of simulation: a folder that cannot be read (a
    // file of that name, say) fails now.
    if let Some(file) = crate::file_in_the_way(out_dir) {
        bail!("{} is not a folder: {} is a file", out_dir.display(), file.display());
    }
    let (files, summaries) = generate(scenario_dir, two_axis)?;
    report("object       seed        push  pull  duration min/mean/max [s]  redrawn attempts  physics dt [ms]");
    for line in &summaries {
        report(line);
    }
    let present = existing(out_dir)?;
    if check {
        for (rel, text) in &files {
            let path = out_dir.join(rel);
            let on_disk = fs::read_to_string(&path)
                .with_context(|| format!("{} is missing: run `cargo xtask datasets`", path.display()))?;
            if &on_disk != text {
                bail!(
                    "{} differs from what the generator makes ({}): run `cargo xtask datasets`",
                    path.display(),
                    first_difference(&on_disk, text)
                );
            }
        }
        for rel in &present {
            if !files.contains_key(rel) {
                if generator_named(rel) {
                    bail!(
                        "{} is not made by the generator: remove it or run `cargo xtask datasets`",
                        out_dir.join(rel).display()
                    );
                }
                return Err(stray(&out_dir.join(rel)));
            }
        }
        // A datasets folder that checks holds the generator's files alone.
        for object in list(out_dir)?.into_iter().filter(|p| p.is_dir()) {
            refuse_foreign(&object)?;
        }
        report(&format!("datasets: all {} files match the generator", files.len()));
    } else {
        check_ownership(out_dir, &files, &present)?;
        for rel in &present {
            if !files.contains_key(rel) {
                let path = out_dir.join(rel);
                fs::remove_file(&path).with_context(|| format!("removing stale {}", path.display()))?;
                report(&format!("removed {}: the generator no longer makes it", path.display()));
            }
        }
        let mut bytes = 0;
        // Each object's truth.toml first: it marks the folder as the
        // generator's, so a run stopped half way can be run again.
        let truth_first = files
            .iter()
            .filter(|(rel, _)| rel.ends_with("truth.toml"))
            .chain(files.iter().filter(|(rel, _)| !rel.ends_with("truth.toml")));
        for (rel, text) in truth_first {
            let path = out_dir.join(rel);
            if let Some(parent) = path.parent() {
                crate::make_folder(parent)?;
            }
            fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
            bytes += text.len();
        }
        report(&format!(
            "datasets: wrote {} files, {:.2} MB",
            files.len(),
            bytes as f64 / 1e6
        ));
    }
    if plot {
        crate::plot::datasets(scenario_dir, out_dir)?;
    }
    Ok(())
}

#[allow(clippy::print_stdout)]
fn report(line: &str) {
    println!("{line}");
}

#[cfg(test)]
mod tests {
    use super::{check_ownership, existing, first_difference, generator_named};
    use std::collections::BTreeMap;
    use std::fs;
    use std::path::{Path, PathBuf};

    #[test]
    fn a_difference_is_placed_by_line_even_past_the_last_line_both_have() {
        let made = "t,leg\n0,1\n0.1,1\n";
        assert_eq!(first_difference("t,leg\n0,2\n0.1,1\n", made), "first at line 2");
        assert_eq!(
            first_difference("t,leg\n0,1\n", made),
            "the file has 2 lines, the generator's 3"
        );
        assert_eq!(
            first_difference("t,leg\n0,1\n0.1,1\n\n", made),
            "the file has 4 lines, the generator's 3"
        );
        assert_eq!(first_difference("t,leg\n0,1\n0.1,1", made), "line 3 has no line end");
        assert_eq!(
            first_difference("t,leg\r\n0,1\r\n0.1,1\r\n", made),
            "its lines end in \\r\\n, the generator's in \\n"
        );
    }

    fn folder(tag: &str, files: &[&str]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("caster-datasets-{tag}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        for rel in files {
            let path = dir.join(rel);
            fs::create_dir_all(path.parent().expect("a parent")).expect("mkdir");
            fs::write(&path, "x").expect("write");
        }
        dir
    }

    /// What the generator would write for `objects`, each with one trial per split.
    fn generated(objects: &[&str]) -> BTreeMap<PathBuf, String> {
        objects
            .iter()
            .flat_map(|o| ["truth.toml", "train/000.csv", "test/000.csv"].map(|f| Path::new(o).join(f)))
            .map(|p| (p, String::new()))
            .collect()
    }

    #[test]
    fn only_files_laid_out_as_the_generators_are_its_to_check_or_remove() {
        let ours = ["walker/truth.toml", "walker/train/000.csv", "walker/test/003.csv"];
        // A posterior and notes beside the datasets, as in `--dir results`,
        // and a user's own recordings in a folder with no truth.toml.
        let theirs = [
            "notes.csv",
            "walker/notes.csv",
            "walker/preview.svg",
            "learn/walker/point-mass/draws.csv",
            "walker/train/old/000.csv",
            "mine/train/000.csv",
            "mine/test/run.csv",
        ];
        let all: Vec<&str> = ours.iter().chain(&theirs).copied().collect();
        let dir = folder("layout", &all);
        let mut want: Vec<PathBuf> = ours.iter().map(PathBuf::from).collect();
        want.sort();
        assert_eq!(existing(&dir).expect("listed"), want);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_generator_names_three_digit_trials_and_the_truth_file_only() {
        for yes in ["walker/train/000.csv", "a/test/049.csv", "a/truth.toml"] {
            assert!(generator_named(Path::new(yes)), "{yes}");
        }
        for no in [
            "a/train/0000.csv",
            "a/train/myrun.csv",
            "a/train/05.csv",
            "a/train/abc.csv",
            "a/x.toml",
        ] {
            assert!(!generator_named(Path::new(no)), "{no}");
        }
    }

    #[test]
    fn recordings_the_generator_did_not_write_are_never_overwritten_or_removed() {
        // The README's own-object walk-through: real recordings where the
        // generator would write its own, and no truth.toml beside them.
        let dir = folder("own", &["tea_cart/train/000.csv", "tea_cart/train/myrun.csv"]);
        let files = generated(&["tea_cart"]);
        let present = existing(&dir).expect("listed");
        assert!(present.is_empty(), "{present:?}");
        let err = check_ownership(&dir, &files, &present)
            .expect_err("refused")
            .to_string();
        assert!(err.contains("tea_cart") && err.contains("truth.toml"), "{err}");
        // Another object's folder is not the generator's business at all.
        let dir2 = folder("other", &["mine/train/000.csv"]);
        let present = existing(&dir2).expect("listed");
        assert!(check_ownership(&dir2, &generated(&["tea_cart"]), &present).is_ok());
        // In a folder of the generator's, a stale trial may go, a stray CSV may not.
        let dir3 = folder(
            "stray",
            &["walker/truth.toml", "walker/train/050.csv", "walker/train/mine.csv"],
        );
        let present = existing(&dir3).expect("listed");
        let err = check_ownership(&dir3, &generated(&["walker"]), &present)
            .expect_err("refused")
            .to_string();
        assert!(err.contains("mine.csv"), "{err}");
        fs::remove_file(dir3.join("walker/train/mine.csv")).expect("rm");
        let present = existing(&dir3).expect("listed");
        assert!(check_ownership(&dir3, &generated(&["walker"]), &present).is_ok());
        for d in [dir, dir2, dir3] {
            let _ = fs::remove_dir_all(&d);
        }
    }
}
