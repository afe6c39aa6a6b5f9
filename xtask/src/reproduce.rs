//! `cargo xtask reproduce`: the paper's learning, model comparison and trials in one resumable,
//! parallel run, written as `trials.jsonl`, `report.json`, `REPORT.md` and `figures/`.

use crate::learn::{self, LearnArgs};
use crate::simulate;
use crate::{evaluate, report, scenarios};
use anyhow::{Context, Result, anyhow, bail};
use caster_learner::{SamplerConfig, model_cli_name};
use caster_model::ModelKind;
use caster_trials::{Method, Outcome, PlantKind, TrialSpec};
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::{BTreeMap, HashSet};
use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The phases, in the order they run.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    /// Posterior sampling, every object × model.
    Learning,
    /// The three models' prediction errors on the test trajectories.
    Models,
    /// The paper's simulation trials: the `model` plant, MPC and LQR.
    Sim,
    /// The paper's physical trials, on the contact plant with mocap latency.
    Physical,
    /// The simulation table again on the contact plant (beyond the paper).
    Hifi,
}

impl Phase {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Phase::Learning => "learning",
            Phase::Models => "models",
            Phase::Sim => "sim",
            Phase::Physical => "physical",
            Phase::Hifi => "hifi",
        }
    }
}

/// `cargo xtask reproduce` options.
pub struct Options {
    /// Output folder.
    pub out: PathBuf,
    /// Trials per cell (the paper: 50).
    pub trials: usize,
    /// 5 trials per cell and 2 short chains.
    pub quick: bool,
    /// Run only this phase (the report is always written).
    pub only: Option<Phase>,
    /// Objects to run (all when empty).
    pub objects: Vec<String>,
    /// Tasks to run (all when empty).
    pub tasks: Vec<u32>,
    /// Worker threads (all cores when `None`).
    pub jobs: Option<usize>,
    /// Base seed of every trial.
    pub seed: u64,
    /// The scenario folder.
    pub scenarios: PathBuf,
    /// The datasets folder.
    pub datasets: PathBuf,
}

/// The paper's simulation success rates [%], rows walker, blue chair, gray
/// chair, rack, columns tasks 1–4.
pub(crate) const PAPER_SIM: [(&str, [f64; 4]); 4] = [
    ("walker", [96.0, 66.0, 70.0, 56.0]),
    ("blue_chair", [50.0, 24.0, 50.0, 32.0]),
    ("gray_chair", [60.0, 24.0, 38.0, 48.0]),
    ("rack", [16.0, 36.0, 0.0, 0.0]),
];

/// The paper's physical walker trials: task, success [%], mean run time [s].
pub(crate) const PAPER_PHYSICAL: [(u32, f64, f64); 2] = [(1, 80.0, 125.0), (2, 40.0, 160.0)];

/// Physical-style trials: the paper's 5 per task, its wider goal region and our mocap latency.
const PHYSICAL_TRIALS: usize = 5;
const PHYSICAL_REGION: [f64; 2] = [0.2, 0.3];
const PHYSICAL_LATENCY: f64 = 0.1;
const TIME_LIMIT: f64 = 180.0;

/// 64-bit FNV-1a, for cache keys and seeds: stable across runs and platforms.
pub(crate) fn fnv(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for part in parts {
        for b in part.iter().chain(std::iter::once(&0xff)) {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

/// The hash of every file under `dir` (recursively, in name order) with its relative path.
fn hash_tree(dir: &Path) -> Result<u64> {
    fn walk(dir: &Path, root: &Path, out: &mut Vec<(String, Vec<u8>)>) -> Result<()> {
        let mut entries: Vec<PathBuf> = fs::read_dir(dir)
            .with_context(|| format!("cannot list {}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(&p, root, out)?;
            } else {
                let rel = p.strip_prefix(root).unwrap_or(&p).display().to_string();
                out.push((
                    rel,
                    fs::read(&p).with_context(|| format!("cannot read {}", p.display()))?,
                ));
            }
        }
        Ok(())
    }
    let mut files = Vec::new();
    walk(dir, dir, &mut files)?;
    let parts: Vec<&[u8]> = files.iter().flat_map(|(n, b)| [n.as_bytes(), b.as_slice()]).collect();
    Ok(fnv(&parts))
}

fn hex(h: u64) -> String {
    format!("{h:016x}")
}

/// A trial's seed from the base seed, phase, object, task and trial index.
/// The method is left out on purpose: MPC and LQR trial k see the same true
/// parameters and the same noise, so the comparison is paired.
pub(crate) fn trial_seed(base: u64, phase: Phase, object: &str, task: u32, trial: usize) -> u64 {
    let h = fnv(&[
        &base.to_le_bytes(),
        phase.name().as_bytes(),
        object.as_bytes(),
        &task.to_le_bytes(),
        &(trial as u64).to_le_bytes(),
    ]);
    // SplitMix64's finalizer, so that neighbouring trials get unrelated seeds.
    let mut z = h.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A trial's key in `trials.jsonl`: `phase/object/task/method/trial`.
fn trial_key(phase: Phase, object: &str, task: u32, method: Method, trial: usize) -> String {
    format!("{}/{object}/{task}/{}/{trial}", phase.name(), method.name())
}

/// The most worker threads `--jobs` may ask for.
pub(crate) const MAX_JOBS: usize = 1024;

/// The most trials per cell `--trials` may ask for: 200 times the paper's
/// 50. Every trial's key is listed before the first runs, so a mistyped
/// count would fill the memory before any work.
pub(crate) const MAX_TRIALS: usize = 10_000;

/// One line of `trials.jsonl`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub(crate) struct Record {
    /// `phase/object/task/method/trial`.
    pub(crate) key: String,
    /// Hash of everything the trial depends on (scenarios, posterior, protocol).
    pub(crate) config: String,
    pub(crate) phase: Phase,
    pub(crate) object: String,
    pub(crate) task: u32,
    pub(crate) method: Method,
    pub(crate) plant: PlantKind,
    pub(crate) trial: usize,
    pub(crate) seed: u64,
    /// Wall time of the trial [s].
    pub(crate) wall_s: f64,
    #[serde(flatten)]
    pub(crate) outcome: Outcome,
}

impl Record {
    /// Why this record cannot be what a trial wrote, if it cannot: a key
    /// that disagrees with its fields, a plant other than its phase's, a
    /// number out of range, or a success outside its phase's goal region
    /// or with a collision. Such a line was edited or damaged.
    fn problem(&self) -> Option<String> {
        let key = trial_key(self.phase, &self.object, self.task, self.method, self.trial);
        if self.key != key {
            return Some(format!(
                "its key `{}` disagrees with its fields, which make `{key}`",
                self.key
            ));
        }
        let (plant, _, _, region, _) = protocol(self.phase, 1);
        if self.plant != plant {
            return Some(format!(
                "plant {:?} is not the {} phase's",
                self.plant,
                self.phase.name()
            ));
        }
        let o = &self.outcome;
        for (name, v, max) in [
            ("wall_s", self.wall_s, f64::MAX),
            ("pos_err", o.pos_err, f64::MAX),
            ("ori_err", o.ori_err, std::f64::consts::PI + 1e-9),
            ("time_s", o.time_s, TIME_LIMIT + 1.0),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Some(format!("`{name}` = {v} is out of range"));
            }
        }
        if o.success && (o.collision.is_some() || o.pos_err > region[0] || o.ori_err > region[1]) {
            return Some(format!(
                "a success with a collision or outside the goal region ({} m, {} rad)",
                region[0], region[1]
            ));
        }
        None
    }
}

/// Reads `trials.jsonl`, keeping every complete line; a line cut short by an
/// interrupted run is dropped and the file rewritten without it, and so is
/// one that no trial could have written ([`Record::problem`]), with a warning.
pub(crate) fn read_records(path: &Path) -> Result<Vec<Record>> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut records = Vec::new();
    let mut dropped = 0;
    let mut seen = HashSet::new();
    let last = text.lines().count();
    for (k, line) in text.lines().enumerate() {
        let parsed = serde_json::from_str::<Record>(line).map(|r| {
            let why = r.problem();
            (r, why)
        });
        match parsed {
            Ok((_, Some(why))) => {
                dropped += 1;
                eprintln!(
                    "warning: {}:{}: not a trial's record: {why}; dropped, and its trial runs again",
                    path.display(),
                    k + 1
                );
            }
            Ok((r, None)) => {
                // A trial recorded twice (two runs sharing the folder) counts once.
                if seen.insert((r.key.clone(), r.config.clone())) {
                    records.push(r);
                } else {
                    dropped += 1;
                }
            }
            Err(e) => {
                dropped += 1;
                // A run stopped mid-write leaves its last line cut off; any other bad line
                // was edited or damaged, and is said.
                if k + 1 < last || text.ends_with('\n') {
                    eprintln!(
                        "warning: {}:{}: not a trial record ({e}); dropped, and its trial runs again",
                        path.display(),
                        k + 1
                    );
                }
            }
        }
    }
    if dropped > 0 || !text.is_empty() && !text.ends_with('\n') {
        let tmp = path.with_extension("jsonl.tmp");
        let mut body = String::new();
        for r in &records {
            body.push_str(&serde_json::to_string(r)?);
            body.push('\n');
        }
        fs::write(&tmp, body).with_context(|| format!("cannot write {}", tmp.display()))?;
        fs::rename(&tmp, path).with_context(|| format!("cannot replace {}", path.display()))?;
    }
    Ok(records)
}

fn bar(len: usize, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len as u64);
    if let Ok(style) = ProgressStyle::with_template("{prefix:>9} [{bar:30}] {pos}/{len} {msg} (eta {eta})") {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_prefix(what.to_string());
    pb
}

/// The sampler settings of a run. `--quick` runs 2 chains of 100 warm-up
/// and 100 draws: a preview, in half the time of 4 such chains on the
/// 2-core machine (docs/PERFORMANCE.md).
fn sampler(quick: bool) -> SamplerConfig {
    let d = SamplerConfig::default();
    if quick {
        SamplerConfig {
            chains: 2,
            tune: 100,
            draws: 100,
            ..d
        }
    } else {
        d
    }
}

/// What a run selected.
pub(crate) struct Selection {
    pub(crate) objects: Vec<String>,
    pub(crate) tasks: Vec<u32>,
    pub(crate) trials: usize,
}

/// Runs the reproduction.
pub fn run(o: &Options) -> Result<()> {
    let loaded = scenarios::load(&o.scenarios)?;
    let all_objects: Vec<String> = loaded.objects.iter().map(|s| s.name.clone()).collect();
    let objects = if o.objects.is_empty() {
        all_objects.clone()
    } else {
        for name in &o.objects {
            if !all_objects.contains(name) {
                bail!(
                    "--objects: no object `{name}` in {} (there are: {})",
                    o.scenarios.join("objects").display(),
                    all_objects.join(", ")
                );
            }
        }
        if let Some(twice) = o.objects.iter().enumerate().find(|(i, n)| o.objects[..*i].contains(n)) {
            bail!("--objects: `{}` is given twice", twice.1);
        }
        o.objects.clone()
    };
    let all_tasks: Vec<u32> = loaded.tasks.iter().map(|t| t.id).collect();
    let tasks = if o.tasks.is_empty() {
        all_tasks.clone()
    } else {
        for t in &o.tasks {
            if !all_tasks.contains(t) {
                bail!("--tasks: no task {t} in {}", o.scenarios.join("tasks.toml").display());
            }
        }
        if let Some(twice) = o.tasks.iter().enumerate().find(|(i, t)| o.tasks[..*i].contains(t)) {
            bail!("--tasks: task {} is given twice", twice.1);
        }
        o.tasks.clone()
    };
    for object in &objects {
        let train = o.datasets.join(object).join("train");
        if !train.is_dir() {
            bail!("missing dataset {}: run `cargo xtask datasets`", train.display());
        }
    }
    if phase_cells(Phase::Physical, &objects, &tasks).is_empty() {
        let which = PAPER_PHYSICAL
            .iter()
            .map(|p| p.0.to_string())
            .collect::<Vec<_>>()
            .join(" and ");
        let what = format!("the physical-style trials are the walker's tasks {which}, as the paper's");
        if o.only == Some(Phase::Physical) {
            bail!("--only physical: {what}, and --objects and --tasks select none of them");
        }
        if o.only.is_none() {
            eprintln!("note: {what}; --objects and --tasks select none, so the report's section 4 is empty");
        }
    }
    let trials = if o.quick { o.trials.min(5) } else { o.trials };
    if trials == 0 {
        bail!("--trials must be at least 1");
    }
    if trials > MAX_TRIALS {
        bail!("--trials {trials}: at most {MAX_TRIALS} per cell (the paper's is 50)");
    }
    match o.jobs {
        Some(0) => bail!("--jobs must be at least 1 (leave it out for one per core)"),
        // Each worker is an OS thread with its own stack: a mistyped count
        // asked for a hundred million of them and hung.
        Some(j) if j > MAX_JOBS => {
            bail!("--jobs {j}: at most {MAX_JOBS} (leave it out for one per core; results do not depend on it)")
        }
        _ => {}
    }
    let jobs = o
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| anyhow!("cannot start {jobs} worker threads: {e}"))?;
    crate::make_folder(&o.out.join("figures"))?;
    let runs = |p: Phase| o.only.is_none_or(|only| only == p);
    let started = std::time::Instant::now();
    let mut timings = BTreeMap::new();

    let sampler = sampler(o.quick);
    if runs(Phase::Learning) {
        let t = std::time::Instant::now();
        learning(o, &objects, &sampler)?;
        timings.insert("learning", t.elapsed().as_secs_f64());
    }
    if runs(Phase::Models) {
        let t = std::time::Instant::now();
        models(o, &objects, &sampler)?;
        timings.insert("models", t.elapsed().as_secs_f64());
    }
    let scenario_hash = hash_tree(&o.scenarios)?;
    let log = o.out.join("trials.jsonl");
    let mut done: HashSet<(String, String)> = read_records(&log)?.into_iter().map(|r| (r.key, r.config)).collect();
    for phase in [Phase::Sim, Phase::Physical, Phase::Hifi] {
        if !runs(phase) {
            continue;
        }
        let t = std::time::Instant::now();
        trials_phase(
            o,
            &pool,
            &loaded,
            phase,
            &objects,
            &tasks,
            trials,
            scenario_hash,
            &log,
            &mut done,
        )?;
        timings.insert(phase.name(), t.elapsed().as_secs_f64());
    }
    let selection = Selection { objects, tasks, trials };
    let t = std::time::Instant::now();
    report::write(o, &loaded, &selection, scenario_hash, &timings, &pool)?;
    timings.insert("report", t.elapsed().as_secs_f64());
    say(&format!(
        "wrote {} and {} in {:.0} s ({})",
        o.out.join("REPORT.md").display(),
        o.out.join("report.json").display(),
        started.elapsed().as_secs_f64(),
        timings
            .iter()
            .map(|(k, v)| format!("{k} {v:.0} s"))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    Ok(())
}

#[allow(clippy::print_stdout)]
fn say(line: &str) {
    println!("{line}");
}

/// The cache key of one posterior: its training data, object file and sampler settings.
fn learning_key(o: &Options, object: &str, kind: ModelKind, sampler: &SamplerConfig) -> Result<String> {
    let data = hash_tree(&o.datasets.join(object).join("train"))?;
    let file = o.scenarios.join("objects").join(format!("{object}.toml"));
    let spec = fs::read(&file).with_context(|| format!("cannot read {}", file.display()))?;
    Ok(hex(fnv(&[
        &data.to_le_bytes(),
        &spec,
        model_cli_name(kind).as_bytes(),
        format!("{sampler:?}").as_bytes(),
        learn::Likelihood::default().name().as_bytes(),
        format!("{:?}", caster_learner::Smoother::DEFAULT).as_bytes(),
    ])))
}

/// The hash of a file, if it can be read.
fn file_hash(path: &Path) -> Option<String> {
    fs::read(path).ok().map(|bytes| hex(fnv(&[&bytes])))
}

/// A phase's cache: `dir/cache_key` holds the hash of the inputs (`key`)
/// and that of the `output` file written from them. An output rewritten
/// since by another command into the same folder (`cargo xtask learn` with
/// other settings, `evaluate-models` for fewer objects) no longer matches,
/// so the phase runs again rather than take it as its own.
fn cached(dir: &Path, key: &str, output: &str) -> bool {
    match (fs::read_to_string(dir.join("cache_key")), file_hash(&dir.join(output))) {
        (Ok(k), Some(out)) => k.trim() == format!("{key} {out}"),
        _ => false,
    }
}

/// Records that `dir`'s `output` was made from `key`'s inputs (see [`cached`]).
fn write_cache_key(dir: &Path, key: &str, output: &str) -> Result<()> {
    let out = file_hash(&dir.join(output)).with_context(|| format!("no {} written", dir.join(output).display()))?;
    let file = dir.join("cache_key");
    fs::write(&file, format!("{key} {out}")).with_context(|| format!("cannot write {}", file.display()))
}

/// Whether the posterior in `dir` is the one `key`'s inputs gave ([`cached`] on its draws).
fn posterior_cached(dir: &Path, key: &str) -> bool {
    cached(dir, key, "draws.csv") && dir.join("summary.json").exists()
}

fn learning(o: &Options, objects: &[String], sampler: &SamplerConfig) -> Result<()> {
    let pb = bar(objects.len() * ModelKind::ALL.len(), "learning");
    for object in objects {
        for kind in ModelKind::ALL {
            let dir = o.out.join("learn").join(object).join(model_cli_name(kind));
            let key = learning_key(o, object, kind, sampler)?;
            let cached = posterior_cached(&dir, &key);
            pb.set_message(format!("{object} {}", model_cli_name(kind)));
            if !cached {
                pb.suspend(|| {
                    learn::run(&LearnArgs {
                        object: object.clone(),
                        model: model_cli_name(kind).into(),
                        sampler: *sampler,
                        likelihood: learn::Likelihood::default(),
                        substeps: caster_learner::DEFAULT_SUBSTEPS,
                        out: o.out.join("learn"),
                        dataset: o.datasets.join(object).join("train"),
                        object_file: o.scenarios.join("objects").join(format!("{object}.toml")),
                    })
                })
                .with_context(|| format!("learning {object} {}", model_cli_name(kind)))?;
                write_cache_key(&dir, &key, "draws.csv")?;
            }
            pb.inc(1);
        }
    }
    pb.finish_with_message("done");
    Ok(())
}

fn models(o: &Options, objects: &[String], sampler: &SamplerConfig) -> Result<()> {
    let out = o.out.join("models");
    let mut parts = Vec::new();
    for object in objects {
        for kind in ModelKind::ALL {
            let dir = o.out.join("learn").join(object).join(model_cli_name(kind));
            let k = dir.join("cache_key");
            let key = fs::read_to_string(&k)
                .with_context(|| format!("{} missing: run the learning phase first", k.display()))?;
            // The draws as they are now, whatever the key file says.
            let draws = file_hash(&dir.join("draws.csv")).unwrap_or_default();
            parts.push(format!("{object} {} {draws}", key.trim()));
        }
    }
    parts.push(hex(hash_tree(&o.datasets)?));
    let bytes: Vec<&[u8]> = parts.iter().map(|p| p.as_bytes()).collect();
    let key = hex(fnv(&bytes));
    if cached(&out, &key, "errors.json") {
        say("models: cached");
        return Ok(());
    }
    let pb = bar(1, "models");
    pb.suspend(|| {
        evaluate::run(&evaluate::EvalArgs {
            datasets: o.datasets.clone(),
            scenarios: o.scenarios.clone(),
            results: o.out.clone(),
            sampler: *sampler,
            substeps: caster_learner::DEFAULT_SUBSTEPS,
            objects: objects.to_vec(),
        })
    })?;
    write_cache_key(&out, &key, "errors.json")?;
    pb.inc(1);
    pb.finish_with_message("done");
    Ok(())
}

/// The point-mass posterior draws of `object` under `out`, and their file's hash.
pub(crate) fn posterior(
    out: &Path,
    loaded: &scenarios::Loaded,
    object: &str,
) -> Result<(Vec<caster_trials::Draw>, u64)> {
    let dir = out.join("learn").join(object).join("point-mass");
    let file = dir.join("draws.csv");
    let bytes = fs::read(&file).with_context(|| {
        format!(
            "{} missing: run `cargo xtask reproduce --only learning` (the trials plan with this posterior)",
            file.display()
        )
    })?;
    let priors = simulate::point_mass_priors(loaded, object);
    Ok((simulate::read_draws(&dir, object, priors.as_ref())?, fnv(&[&bytes])))
}

/// The protocol of a trial phase: plant, trials per cell, latency, region, methods.
pub(crate) fn protocol(phase: Phase, trials: usize) -> (PlantKind, usize, f64, [f64; 2], &'static [Method]) {
    match phase {
        Phase::Physical => (
            PlantKind::Hifi,
            trials.min(PHYSICAL_TRIALS),
            PHYSICAL_LATENCY,
            PHYSICAL_REGION,
            &[Method::Mpc],
        ),
        Phase::Hifi => (PlantKind::Hifi, trials, 0.0, [0.1, 0.2], &[Method::Mpc, Method::Lqr]),
        _ => (PlantKind::Model, trials, 0.0, [0.1, 0.2], &[Method::Mpc, Method::Lqr]),
    }
}

/// The objects and tasks a trial phase covers.
pub(crate) fn phase_cells(phase: Phase, objects: &[String], tasks: &[u32]) -> Vec<(String, u32)> {
    let mut cells = Vec::new();
    for object in objects {
        for &task in tasks {
            // The paper ran the walker only, on two tasks.
            if phase == Phase::Physical && (object != "walker" || !PAPER_PHYSICAL.iter().any(|p| p.0 == task)) {
                continue;
            }
            cells.push((object.clone(), task));
        }
    }
    cells
}

/// The configuration hash of a cell's trials. The base seed is part of it:
/// a rerun with another `--seed` in the same `--out` runs its own trials
/// rather than counting the old seed's as its own.
pub(crate) fn cell_config(
    scenario_hash: u64,
    posterior_hash: u64,
    phase: Phase,
    trials_protocol: &str,
    base_seed: u64,
) -> String {
    hex(fnv(&[
        &scenario_hash.to_le_bytes(),
        &posterior_hash.to_le_bytes(),
        &base_seed.to_le_bytes(),
        phase.name().as_bytes(),
        trials_protocol.as_bytes(),
        &TIME_LIMIT.to_le_bytes(),
    ]))
}

fn trials_phase(
    o: &Options,
    pool: &rayon::ThreadPool,
    loaded: &scenarios::Loaded,
    phase: Phase,
    objects: &[String],
    tasks: &[u32],
    trials: usize,
    scenario_hash: u64,
    log: &Path,
    done: &mut HashSet<(String, String)>,
) -> Result<()> {
    let (plant, n, latency, region, methods) = protocol(phase, trials);
    let mut cells = BTreeMap::new();
    let mut configs = BTreeMap::new();
    let mut todo = Vec::new();
    for (object, task) in phase_cells(phase, objects, tasks) {
        let (draws, posterior_hash) = posterior(&o.out, loaded, &object)?;
        let config = cell_config(
            scenario_hash,
            posterior_hash,
            phase,
            &format!("{latency} {region:?}"),
            o.seed,
        );
        let cell = simulate::cell(loaded, &o.scenarios, &object, task, Some(draws))?;
        for &method in methods {
            for k in 0..n {
                let key = trial_key(phase, &object, task, method, k);
                if !done.contains(&(key.clone(), config.clone())) {
                    todo.push((object.clone(), task, method, k, key, config.clone()));
                }
            }
        }
        configs.insert((object.clone(), task), config);
        cells.insert((object, task), cell);
    }
    let total: usize = todo.len();
    let pb = bar(total, phase.name());
    if total == 0 {
        pb.finish_with_message("cached");
        return Ok(());
    }
    let file = fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .with_context(|| format!("cannot open {}", log.display()))?;
    let writer = Mutex::new(file);
    // The walker's trial 0 with each method, for its task's trajectory figure
    // (the report would otherwise run both again).
    let firsts: Mutex<BTreeMap<u32, [Option<Outcome>; 2]>> = Mutex::new(BTreeMap::new());
    let figure_of = |object: &str, k: usize| phase == Phase::Sim && object == "walker" && k == 0;
    // MPC trials take about twice as long as LQR's: start them first, so
    // that the last trials to start are short ones.
    todo.sort_by_key(|t| t.2 == Method::Lqr);
    let results: Vec<Result<(String, String)>> = queued(pool, &todo, |(object, task, method, k, key, config)| {
        let cell = &cells[&(object.clone(), *task)];
        let seed = trial_seed(o.seed, phase, object, *task, *k);
        let spec = TrialSpec {
            method: *method,
            plant,
            seed,
            time_limit: TIME_LIMIT,
            latency,
            region,
        };
        let t = std::time::Instant::now();
        let outcome =
            caster_trials::run_trial(cell, &spec, None).with_context(|| format!("trial {key} (seed {seed})"))?;
        if figure_of(object, *k) {
            let mut f = firsts.lock().map_err(|_| anyhow!("a trial thread panicked"))?;
            f.entry(*task).or_default()[usize::from(*method == Method::Lqr)] = Some(outcome.clone());
        }
        let record = Record {
            key: key.clone(),
            config: config.clone(),
            phase,
            object: object.clone(),
            task: *task,
            method: *method,
            plant,
            trial: *k,
            seed,
            wall_s: t.elapsed().as_secs_f64(),
            outcome,
        };
        let mut line = serde_json::to_string(&record)?;
        line.push('\n');
        {
            // One write per line, flushed before the next trial counts as done.
            let mut f = writer.lock().map_err(|_| anyhow!("a trial thread panicked"))?;
            f.write_all(line.as_bytes())
                .and_then(|()| f.flush())
                .with_context(|| format!("cannot append to {}", log.display()))?;
        }
        pb.inc(1);
        Ok((key.clone(), config.clone()))
    });
    pb.finish_with_message("done");
    for r in results {
        done.insert(r?);
    }
    let firsts = firsts.into_inner().map_err(|_| anyhow!("a trial thread panicked"))?;
    for (task, runs) in firsts {
        let path = report::trajectory_path(&o.out, task);
        let walker = ("walker".to_string(), task);
        match &runs {
            [Some(mpc), Some(lqr)] => report::draw_trajectories(
                &path,
                configs.get(&walker).map(String::as_str),
                &cells[&walker],
                task,
                [mpc, lqr],
            )?,
            // One of the two ran again: a figure from before is stale, and
            // the report draws it afresh.
            _ if path.exists() => {
                fs::remove_file(&path).with_context(|| format!("cannot remove {}", path.display()))?
            }
            _ => {}
        }
    }
    Ok(())
}

/// `f` of every item on the pool's threads, each thread taking the next item
/// in order as it comes free; the results in the items' order.
///
/// Rayon's `par_iter` splits a slice in halves and splits a half again only
/// when another thread steals from it. A thread that ran out of its half
/// found nothing left to steal while the other worked through its own last
/// quarter item by item: in a `--quick` contact-plant phase one thread sat
/// idle for the last 46 of 111 s.
fn queued<T: Sync, R: Send>(pool: &rayon::ThreadPool, items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let mut done: Vec<(usize, R)> = pool
        .broadcast(|_| {
            let mut mine = Vec::new();
            loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(i) else { break };
                mine.push((i, f(item)));
            }
            mine
        })
        .into_iter()
        .flatten()
        .collect();
    done.sort_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options(out: &Path, jobs: usize) -> Options {
        let root = crate::workspace_root();
        Options {
            out: out.to_path_buf(),
            trials: 2,
            quick: false,
            only: Some(Phase::Sim),
            objects: vec!["walker".into()],
            tasks: vec![1],
            jobs: Some(jobs),
            seed: 7,
            scenarios: root.join("scenarios"),
            datasets: root.join("datasets"),
        }
    }

    /// A posterior of one draw at the walker's prior means, as `cargo xtask learn` writes it.
    fn fake_posterior(out: &Path) {
        let dir = out.join("learn").join("walker").join("point-mass");
        fs::create_dir_all(&dir).expect("mkdir");
        fs::write(
            dir.join("draws.csv"),
            "chain,draw,m,inertia,x_c,y_c,mu_x,mu_y,theta_mu\n0,0,2.5,0.15,0.0,0.0,50.0,15.0,0.0\n",
        )
        .expect("write");
    }

    fn outcomes(out: &Path) -> Vec<(String, bool, u64, String)> {
        let mut v: Vec<_> = read_records(&out.join("trials.jsonl"))
            .expect("records")
            .into_iter()
            .map(|r| (r.key, r.outcome.success, r.outcome.pos_err.to_bits(), r.config))
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_record_no_trial_could_have_written_is_dropped_so_that_its_trial_runs_again() {
        let good = r#"{"key":"sim/walker/1/mpc/0","config":"c","phase":"sim","object":"walker","task":1,"method":"mpc","plant":"model","trial":0,"seed":5,"wall_s":0.2,"success":true,"collision":null,"pos_err":0.07,"ori_err":0.06,"time_s":54.2,"regrasps":0,"repositions":0,"last_mode":"Done","plan":{"bins":[[3,2]]},"opt":{"bins":[]},"solves":5,"nodes":9,"warm_starts":4,"warm_start_hits":1,"solver_errors":0,"leg_overlap":0.0,"leg_overlap_mode":null,"truth":null}"#;
        let dir = std::env::temp_dir().join(format!("caster-records-{}", std::process::id()));
        fs::create_dir_all(&dir).expect("mkdir");
        let log = dir.join("trials.jsonl");
        let kept = |line: &str| {
            fs::write(&log, format!("{line}\n")).expect("write");
            read_records(&log).expect("read").len()
        };
        assert_eq!(kept(good), 1);
        for (from, to) in [
            // The key says MPC, the fields LQR.
            (r#""method":"mpc""#, r#""method":"lqr""#),
            (r#""plant":"model""#, r#""plant":"hifi""#),
            (r#""pos_err":0.07"#, r#""pos_err":-5.0"#),
            (r#""time_s":54.2"#, r#""time_s":1e308"#),
            // A success 3 m from the goal, or with a collision.
            (r#""pos_err":0.07"#, r#""pos_err":3.0"#),
            (r#""collision":null"#, r#""collision":"bed""#),
        ] {
            assert!(good.contains(from), "{from}");
            assert_eq!(kept(&good.replacen(from, to, 1)), 0, "{to}");
            assert_eq!(
                fs::read_to_string(&log).expect("read"),
                "",
                "{to}: rewritten without it"
            );
        }
        // A failure may end anywhere.
        let far = good.replacen(r#""success":true"#, r#""success":false"#, 1).replacen(
            r#""pos_err":0.07"#,
            r#""pos_err":3.0"#,
            1,
        );
        assert_eq!(kept(&far), 1);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_worker_or_trial_count_out_of_range_is_refused_before_any_work() {
        let out = std::env::temp_dir().join(format!("caster-reproduce-counts-{}", std::process::id()));
        let _ = fs::remove_dir_all(&out);
        let refused = |o: Options| run(&o).expect_err("refused").to_string();
        assert!(refused(options(&out, 0)).contains("--jobs must be at least 1"));
        let err = refused(options(&out, MAX_JOBS + 1));
        assert!(err.contains("--jobs 1025: at most 1024"), "{err}");
        let err = refused(Options {
            trials: 0,
            ..options(&out, 1)
        });
        assert!(err.contains("--trials must be at least 1"), "{err}");
        let err = refused(Options {
            trials: usize::MAX,
            ..options(&out, 1)
        });
        assert!(err.contains("at most 10000 per cell"), "{err}");
        let err = refused(Options {
            only: Some(Phase::Physical),
            tasks: vec![3],
            ..options(&out, 1)
        });
        assert!(
            err.contains("--only physical") && err.contains("tasks 1 and 2"),
            "{err}"
        );
        assert!(!out.exists(), "nothing was written");
    }

    #[test]
    fn an_interrupted_run_resumes_without_losing_or_repeating_a_trial_on_any_number_of_jobs() {
        let base = std::env::temp_dir().join(format!("caster-reproduce-test-{}", std::process::id()));
        let (a, b) = (base.join("one"), base.join("two"));
        for d in [&a, &b] {
            let _ = fs::remove_dir_all(d);
            fake_posterior(d);
        }
        run(&options(&a, 1)).expect("first run");
        let full = outcomes(&a);
        assert_eq!(full.len(), 4, "2 trials × MPC and LQR");
        // Interrupt: keep the first record and half of the second line.
        let log = a.join("trials.jsonl");
        let text = fs::read_to_string(&log).expect("log");
        let lines: Vec<&str> = text.lines().collect();
        let cut = format!("{}\n{}", lines[0], &lines[1][..lines[1].len() / 2]);
        fs::write(&log, cut).expect("cut");
        run(&options(&a, 2)).expect("resumed run");
        assert_eq!(outcomes(&a), full, "the resumed run recorded the same trials once each");
        // A rerun has nothing left to do and changes nothing.
        run(&options(&a, 2)).expect("rerun");
        assert_eq!(outcomes(&a), full);
        // Another folder on two jobs from scratch: the same records.
        run(&options(&b, 2)).expect("two jobs");
        assert_eq!(outcomes(&b), full);
        let report: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(a.join("report.json")).expect("report")).expect("json");
        assert_eq!(report["sim"]["walker"]["1"]["mpc"]["trials"], 2);
        // The trajectory figure: drawn by the sim phase in `b`, and by the
        // report when it is missing (its trials run again), the same.
        let figure = |d: &Path| fs::read(report::trajectory_path(d, 1)).expect("trajectory figure");
        let drawn = figure(&b);
        assert_eq!(figure(&a), drawn);
        fs::remove_file(report::trajectory_path(&b, 1)).expect("remove");
        run(&options(&b, 2)).expect("rerun without the figure");
        assert_eq!(figure(&b), drawn);
        // The report takes the trials in their order, not the file's (the
        // order they finished in): the same records reversed give the same
        // scatter figure and cells.
        let errors = |d: &Path| fs::read(d.join("figures").join("errors_walker.svg")).expect("errors figure");
        let cells = |d: &Path| {
            let v: serde_json::Value =
                serde_json::from_str(&fs::read_to_string(d.join("report.json")).expect("report")).expect("json");
            v["sim"].clone()
        };
        let (scatter, sim) = (errors(&b), cells(&b));
        let log = b.join("trials.jsonl");
        let text = fs::read_to_string(&log).expect("log");
        let reversed: Vec<&str> = text.lines().rev().collect();
        fs::write(&log, reversed.join("\n") + "\n").expect("reverse");
        run(&options(&b, 2)).expect("rerun on the reversed log");
        assert_eq!(errors(&b), scatter);
        assert_eq!(cells(&b), sim);
        // Another base seed in the same folder runs its own trials: the old
        // seed's are neither counted as its own nor lost.
        let other = Options {
            seed: 8,
            ..options(&a, 2)
        };
        run(&other).expect("another seed");
        let both = outcomes(&a);
        assert_eq!(both.len(), 8, "{both:?}");
        let configs: HashSet<&String> = both.iter().map(|o| &o.3).collect();
        assert_eq!(configs.len(), 2, "one configuration per seed");
        assert!(
            full.iter().all(|o| both.contains(o)),
            "the first seed's trials are kept"
        );
        let report: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(a.join("report.json")).expect("report")).expect("json");
        assert_eq!(
            report["sim"]["walker"]["1"]["mpc"]["trials"], 2,
            "the current seed's trials only"
        );
        assert_ne!(figure(&a), drawn, "the figure is of seed 8's trials");
        // Back to the first seed: every trial is cached, and the figure left
        // by seed 8 is drawn again for seed 7's.
        run(&options(&a, 2)).expect("the first seed again");
        assert_eq!(outcomes(&a), both);
        assert_eq!(figure(&a), drawn);
        let _ = fs::remove_dir_all(&base);
    }

    #[test]
    fn a_posterior_rewritten_after_it_was_cached_is_not_taken_for_the_cached_one() {
        let dir = std::env::temp_dir().join(format!("caster-cache-test-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).expect("mkdir");
        fs::write(dir.join("draws.csv"), "chain,draw,m\n0,0,1.0\n").expect("write");
        fs::write(dir.join("summary.json"), "{}").expect("write");
        assert!(!posterior_cached(&dir, "k"), "no key file");
        let draws = file_hash(&dir.join("draws.csv")).expect("draws");
        fs::write(dir.join("cache_key"), format!("k {draws}")).expect("write");
        assert!(posterior_cached(&dir, "k"));
        assert!(!posterior_cached(&dir, "other inputs"));
        // `cargo xtask learn` into the same folder with other settings.
        fs::write(dir.join("draws.csv"), "chain,draw,m\n0,0,2.0\n").expect("write");
        assert!(!posterior_cached(&dir, "k"));
        // A key file of before this check (the key alone) is not trusted either.
        fs::write(dir.join("cache_key"), "k").expect("write");
        assert!(!posterior_cached(&dir, "k"));
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_queue_runs_every_item_once_and_keeps_their_order_on_any_number_of_threads() {
        // Uneven work, heaviest first as the trial phases order it.
        let items: Vec<u64> = (0..200).map(|i| (200 - i) * 1000).collect();
        let counted = AtomicUsize::new(0);
        for threads in [1, 2, 5] {
            counted.store(0, Ordering::Relaxed);
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let out = queued(&pool, &items, |&n| {
                counted.fetch_add(1, Ordering::Relaxed);
                (0..n).fold(n, |a, b| a.wrapping_mul(31).wrapping_add(b))
            });
            let expected: Vec<u64> = items
                .iter()
                .map(|&n| (0..n).fold(n, |a, b| a.wrapping_mul(31).wrapping_add(b)))
                .collect();
            assert_eq!(out, expected, "{threads} threads");
            assert_eq!(counted.load(Ordering::Relaxed), items.len(), "{threads} threads");
        }
    }

    #[test]
    fn seeds_depend_on_the_trial_not_on_the_method_or_its_neighbours() {
        let s = |k| trial_seed(2026, Phase::Sim, "walker", 1, k);
        assert_ne!(s(0), s(1));
        assert_eq!(s(3), trial_seed(2026, Phase::Sim, "walker", 1, 3));
        assert_ne!(s(0), trial_seed(2026, Phase::Hifi, "walker", 1, 0));
        assert_ne!(s(0), trial_seed(2026, Phase::Sim, "walker", 2, 0));
    }
}
