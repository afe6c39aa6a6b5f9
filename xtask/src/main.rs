//! `cargo xtask`: the project's runner for everything that touches files, the command line or plots.

mod datasets;
mod evaluate;
mod export;
mod learn;
mod plot;
mod report;
mod reproduce;
mod scenarios;
mod simulate;
mod stats;

use anyhow::Context as _;
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};

// The node solver and the problem builders allocate and free many short-lived
// buffers per relaxation; glibc's allocator spent about a tenth of a trial
// on them (docs/PERFORMANCE.md). Allocation never changes a result.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Caster's tasks. Run `cargo xtask <task> --help` for a task's options.
#[derive(Parser)]
#[command(name = "cargo xtask", arg_required_else_help = true)]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// The whole paper: learning, model comparison, simulation, physical-style
    /// and contact-plant trials; writes REPORT.md, report.json, trials.jsonl and
    /// figures/ under --out. Resumable: finished trials and cached posteriors
    /// are kept and skipped.
    // `--seed -1` is a value to refuse by name, not an unknown flag.
    #[command(allow_negative_numbers = true)]
    Reproduce {
        /// Output folder [default: results, or results/quick with --quick, so
        /// that a quick run never replaces a full run's posteriors and report].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Trials per cell (the paper: 50).
        #[arg(long, default_value_t = 50)]
        trials: usize,
        /// At most 5 trials per cell and 2 short chains (100 + 100 draws).
        #[arg(long)]
        quick: bool,
        /// Run one phase only (the report is written from everything recorded).
        #[arg(long, value_enum)]
        only: Option<reproduce::Phase>,
        /// Objects, comma-separated (default: all).
        #[arg(long, value_delimiter = ',')]
        objects: Vec<String>,
        /// Tasks, comma-separated (default: all).
        #[arg(long, value_delimiter = ',')]
        tasks: Vec<u32>,
        /// Worker threads for trials (default: all cores). Results do not depend on it.
        #[arg(long)]
        jobs: Option<usize>,
        /// Base seed of the trials.
        #[arg(long, default_value_t = 2026)]
        seed: u64,
        /// The scenario folder.
        #[arg(long, default_value = "scenarios")]
        scenarios: PathBuf,
        /// The datasets folder.
        #[arg(long, default_value = "datasets")]
        datasets: PathBuf,
    },
    /// Closed-loop trials of the controller in the simulator.
    // `--latency -0.1` is a value to refuse by name, not an unknown flag.
    #[command(allow_negative_numbers = true)]
    Simulate {
        /// The object, by file name in scenarios/objects.
        #[arg(long)]
        object: String,
        /// The task id in scenarios/tasks.toml.
        #[arg(long)]
        task: u32,
        /// How many trials.
        #[arg(long, default_value_t = 10)]
        trials: usize,
        /// `model` (the learned model family, the paper's protocol with
        /// --posterior) or `hifi` (the contact plant).
        #[arg(long, default_value = "model")]
        plant: String,
        /// `mpc` (the paper's method) or `lqr` (its baseline).
        #[arg(long, default_value = "mpc")]
        method: String,
        /// Draw the trial (room, footprint every second, robot path, goal,
        /// held leg, mode changes) to this SVG; with several trials, trial k
        /// to FILE.k.svg. Relative to the workspace root, folders created.
        #[arg(long)]
        svg: Option<PathBuf>,
        /// Base seed; trial k uses seed + k.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Simulated time limit per trial [s].
        #[arg(long, default_value_t = 180.0)]
        time_limit: f64,
        /// Print every control step.
        #[arg(long)]
        verbose: bool,
        /// Motion-capture latency [s]: the poses the controller gets are this
        /// old (the physical-style trials of `reproduce` use 0.1).
        #[arg(long, default_value_t = 0.0)]
        latency: f64,
        /// Success region, position [m] and heading [rad] (the physical-style
        /// trials use 0.2,0.3).
        // A negative bound is then refused by the trials, by name, rather
        // than taken for an unknown flag.
        #[arg(long, value_delimiter = ',', default_value = "0.1,0.2", allow_hyphen_values = true)]
        region: Vec<f64>,
        /// A `cargo xtask learn` output folder for the point-mass model: plan
        /// with its posterior mean, draw each model-plant trial's truth from it
        /// (`<out>/learn/<object>/point-mass` of a `reproduce` run; with a
        /// trial's seed from its trials.jsonl, `--trials 1` reruns that trial).
        /// Without it the planner takes the object file's prior means, and so
        /// does the `model` plant's truth: the plant is then the planning
        /// model plus noise, not the paper's protocol.
        #[arg(long)]
        posterior: Option<PathBuf>,
        /// The scenario folder.
        #[arg(long, default_value = "scenarios")]
        scenarios: PathBuf,
    },
    /// Write the exact MIQP of one MPC step as free MPS (for Gurobi or SCIP)
    /// and print our own result on it as one JSON line.
    // `--step -1` is a value to refuse by name, not an unknown flag.
    #[command(allow_negative_numbers = true)]
    ExportMiqp {
        /// The object, by file name in scenarios/objects.
        #[arg(long)]
        object: String,
        /// The task id in scenarios/tasks.toml.
        #[arg(long)]
        task: u32,
        /// 0: the nominal problem at the task's start, the `mpc_step` bench's
        /// (fixed horizon, rates and weights, a disk clearance: controller.toml
        /// is not read for it); K > 0: the problem of the K-th manipulation
        /// step of a closed-loop MPC run (contact plant, seed 1), as the
        /// controller configured by controller.toml builds it.
        #[arg(long, default_value_t = 0)]
        step: usize,
        /// Where to write the MPS file (relative to the workspace root, folders created).
        #[arg(long)]
        out: PathBuf,
        /// The scenario folder.
        #[arg(long, default_value = "scenarios")]
        scenarios: PathBuf,
    },
    /// Load and validate every scenario file (robot, room, objects, tasks) and
    /// check every task against every object for collisions.
    Scenarios {
        /// The scenario folder (`--scenarios`, as the other tasks call it, works too).
        #[arg(long, visible_alias = "scenarios", default_value = "scenarios")]
        dir: PathBuf,
    },
    /// Regenerate the synthetic force/motion datasets from the scenario
    /// objects, deterministically (see docs/datasets.md).
    Datasets {
        /// Verify the committed files instead of writing: fails naming the
        /// first file that differs from what the generator makes.
        #[arg(long)]
        check: bool,
        /// Also draw an SVG per object of a few trajectories and their forces.
        #[arg(long)]
        plot: bool,
        /// The scenario folder.
        #[arg(long, default_value = "scenarios")]
        scenarios: PathBuf,
        /// Record with a two-axis force sensor (the lateral component too), for
        /// studying what the paper's one-axis sensor hides; write these
        /// elsewhere with --dir, since the committed data are one-axis.
        #[arg(long)]
        two_axis_force: bool,
        /// The datasets folder.
        #[arg(long, default_value = "datasets")]
        dir: PathBuf,
    },
    /// Sample a model's posterior for an object by NUTS and write
    /// <out>/<object>/<model>/{summary.json, draws.csv, trace.svg, pairs.svg}.
    // `--target-accept -0.5` is a value to refuse by name, not an unknown flag.
    #[command(allow_negative_numbers = true)]
    Learn {
        /// The object (a name under scenarios/objects and datasets).
        #[arg(long, default_value = "walker")]
        object: String,
        /// The model: point-mass, two-wheel or friction-only.
        #[arg(long, default_value = "point-mass")]
        model: String,
        /// Kept draws per chain.
        #[arg(long, default_value_t = 5000)]
        draws: usize,
        /// Warm-up iterations per chain.
        #[arg(long, default_value_t = 1000)]
        tune: usize,
        /// Chains (run in parallel).
        #[arg(long, default_value_t = 4)]
        chains: usize,
        /// Seed of all sampler randomness.
        #[arg(long, default_value_t = 2026)]
        seed: u64,
        /// The likelihood: `force` (the force the motion needs against the
        /// force measured) or `prediction` (the paper's one-step prediction of
        /// the motion); docs/learner.md says why the default is `force`.
        #[arg(long, value_enum, default_value_t = learn::Likelihood::Force)]
        likelihood: learn::Likelihood,
        /// Integrator substeps per sample step of the prediction likelihood (docs/learner.md).
        #[arg(long, default_value_t = caster_learner::DEFAULT_SUBSTEPS)]
        substeps: u32,
        /// Threads for the chains.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// The mean acceptance statistic warm-up adapts the step size to
        /// (0 to 1); raise it (0.9, 0.95) when the run warns of divergences.
        #[arg(long, default_value_t = caster_learner::SamplerConfig::default().target_accept)]
        target_accept: f64,
        /// The mass matrix warm-up adapts: `diag` or `low-rank` (for
        /// parameters that trade against each other).
        #[arg(long, value_enum, default_value_t = learn::Mass::Diag)]
        mass_matrix: learn::Mass,
        /// Output root.
        #[arg(long, default_value = "results/learn")]
        out: PathBuf,
        /// Training CSV folder (default datasets/<object>/train).
        #[arg(long)]
        dataset: Option<PathBuf>,
        /// Object file (default scenarios/objects/<object>.toml).
        #[arg(long)]
        object_file: Option<PathBuf>,
    },
    /// Predict every object's test trajectories with each model's posterior
    /// mean, with and without feedback; write <results>/models/{errors.json,
    /// errors.svg, trajectories.svg}. Learns missing posteriors first, into
    /// <results>/learn (all twelve at the defaults: about 10 minutes); with
    /// --draws 0, evaluates only the posteriors already there.
    // `--draws -5` is a value to refuse by name, not an unknown flag.
    #[command(allow_negative_numbers = true)]
    EvaluateModels {
        /// Draws per chain for posteriors that must be learned first.
        #[arg(long, default_value_t = 5000)]
        draws: usize,
        /// Warm-up for posteriors that must be learned first.
        #[arg(long, default_value_t = 1000)]
        tune: usize,
        /// Integrator substeps.
        #[arg(long, default_value_t = caster_learner::DEFAULT_SUBSTEPS)]
        substeps: u32,
        /// The results folder.
        #[arg(long, default_value = "results")]
        results: PathBuf,
        /// Objects, comma-separated (default: every object folder of --datasets).
        #[arg(long, value_delimiter = ',')]
        objects: Vec<String>,
        /// The scenario folder.
        #[arg(long, default_value = "scenarios")]
        scenarios: PathBuf,
        /// The datasets folder (each object's test/ trajectories are predicted).
        #[arg(long, default_value = "datasets")]
        datasets: PathBuf,
    },
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.task {
        Task::Reproduce {
            out,
            trials,
            quick,
            only,
            objects,
            tasks,
            jobs,
            seed,
            scenarios,
            datasets,
        } => reproduce::run(&reproduce::Options {
            out: workspace_path(out.unwrap_or_else(|| PathBuf::from(if quick { "results/quick" } else { "results" }))),
            trials,
            quick,
            only,
            objects,
            tasks,
            jobs,
            seed,
            scenarios: workspace_path(scenarios),
            datasets: workspace_path(datasets),
        }),
        Task::Learn {
            object,
            model,
            draws,
            tune,
            chains,
            seed,
            likelihood,
            substeps,
            threads,
            target_accept,
            mass_matrix,
            out,
            dataset,
            object_file,
        } => learn::run(&learn::LearnArgs {
            likelihood,
            sampler: caster_learner::SamplerConfig {
                chains,
                tune,
                draws,
                seed,
                threads,
                target_accept,
                mass_matrix: mass_matrix.into(),
                ..caster_learner::SamplerConfig::default()
            },
            substeps,
            out: workspace_path(out),
            dataset: workspace_path(dataset.unwrap_or_else(|| PathBuf::from("datasets").join(&object).join("train"))),
            object_file: workspace_path(
                object_file.unwrap_or_else(|| PathBuf::from("scenarios/objects").join(format!("{object}.toml"))),
            ),
            object,
            model,
        }),
        Task::EvaluateModels {
            draws,
            tune,
            substeps,
            results,
            objects,
            scenarios,
            datasets,
        } => evaluate::run(&evaluate::EvalArgs {
            datasets: workspace_path(datasets),
            scenarios: workspace_path(scenarios),
            results: workspace_path(results),
            sampler: caster_learner::SamplerConfig {
                tune,
                draws,
                ..caster_learner::SamplerConfig::default()
            },
            substeps,
            objects,
        }),
        Task::Scenarios { dir } => scenarios::run(&workspace_path(dir)),
        Task::Simulate {
            object,
            task,
            trials,
            plant,
            method,
            svg,
            seed,
            time_limit,
            verbose,
            latency,
            region,
            posterior,
            scenarios,
        } => simulate::run(
            &workspace_path(scenarios),
            &simulate::Options {
                object,
                task,
                trials,
                plant,
                seed,
                time_limit,
                verbose,
                latency,
                region: match region[..] {
                    [p, h] => [p, h],
                    _ => anyhow::bail!("--region takes two numbers, position,heading; got {region:?}"),
                },
                method,
                svg: svg.map(workspace_path),
                posterior: posterior.map(workspace_path),
            },
        ),
        Task::ExportMiqp {
            object,
            task,
            step,
            out,
            scenarios,
        } => export::run(&workspace_path(scenarios), &object, task, step, &workspace_path(out)),
        Task::Datasets {
            check,
            plot,
            two_axis_force,
            scenarios,
            dir,
        } => {
            let dir = workspace_path(dir);
            let committed = workspace_path(PathBuf::from("datasets"));
            let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
                (Ok(a), Ok(b)) => a == b,
                _ => a == b,
            };
            if two_axis_force && !check && same(&dir, &committed) {
                anyhow::bail!(
                    "--two-axis-force would overwrite the committed one-axis data in {}: give another --dir",
                    committed.display()
                );
            }
            datasets::run(&workspace_path(scenarios), &dir, check, plot, two_axis_force)
        }
    }
}

/// Creates `dir` and its parents; where one of them is a file, says which
/// (the OS says only "File exists").
fn make_folder(dir: &Path) -> anyhow::Result<()> {
    if let Some(file) = file_in_the_way(dir) {
        anyhow::bail!(
            "cannot create the folder {}: {} is a file",
            dir.display(),
            file.display()
        );
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create the folder {}", dir.display()))
}

/// A CSV file's text, refused when its last line has no line end: a file
/// cut short mid-row (an interrupted copy) that happens to cut in the last
/// column would otherwise parse, with that number cut too (`-1.24034` read
/// as `-1.`).
fn read_csv(path: &Path) -> anyhow::Result<String> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    if !text.is_empty() && !text.ends_with('\n') {
        anyhow::bail!(
            "{}:{}: the last line has no line end, so the file looks cut short; if it is whole, end it with a newline",
            path.display(),
            text.lines().count()
        );
    }
    Ok(text)
}

/// The file at `dir` or at one of its parents, which keeps it from being a folder.
fn file_in_the_way(dir: &Path) -> Option<&Path> {
    dir.ancestors().find(|a| a.is_file())
}

/// Resolves a relative path against the workspace root, so tasks work from any
/// directory `cargo xtask` is run in.
fn workspace_path(path: PathBuf) -> PathBuf {
    if path.is_absolute() {
        return path;
    }
    workspace_root().join(path)
}

/// The workspace root, where `scenarios/`, `datasets/` and `results/` live.
fn workspace_root() -> PathBuf {
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    // The parent, not `manifest/..`, so printed paths read `<root>/results`.
    manifest.parent().map_or_else(|| manifest.join(".."), PathBuf::from)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_negative_number_is_read_as_a_value_for_its_option_to_judge() {
        let cli = Cli::try_parse_from([
            "cargo xtask",
            "simulate",
            "--object",
            "walker",
            "--task",
            "1",
            "--latency",
            "-0.1",
            // A list whose first value is negative too.
            "--region",
            "-0.1,0.2",
        ])
        .unwrap_or_else(|e| panic!("{e}"));
        let Task::Simulate { latency, region, .. } = cli.task else {
            panic!("not simulate")
        };
        assert_eq!(latency, -0.1);
        assert_eq!(region, [-0.1, 0.2]);
        // A u64 seed of -1 is clap's own error about the value, not about a flag `-1`.
        let err = Cli::try_parse_from(["cargo xtask", "reproduce", "--seed", "-1"])
            .err()
            .expect("refused")
            .to_string();
        assert!(err.contains("invalid value '-1' for '--seed"), "{err}");
    }

    #[test]
    fn a_figure_folder_under_a_file_is_refused_by_the_file() {
        let dir = std::env::temp_dir().join(format!("caster-svg-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("mkdir");
        let file = dir.join("notes.txt");
        std::fs::write(&file, "x").expect("write");
        let err = format!("{:#}", make_folder(&file.join("figs")).expect_err("refused"));
        assert!(err.contains("notes.txt is a file"), "{err}");
        make_folder(&dir.join("a").join("b")).expect("made");
        assert!(dir.join("a").join("b").is_dir());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
