//! `cargo xtask`: the project's runner for everything that touches files, the command line or plots.

mod datasets;
mod plot;
mod scenarios;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// Caster's tasks. Run `cargo xtask <task> --help` for a task's options.
#[derive(Parser)]
#[command(name = "cargo xtask", arg_required_else_help = true)]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Load and validate every scenario file (robot, room, objects, tasks) and
    /// check every task against every object for collisions.
    Scenarios {
        /// The scenario folder.
        #[arg(long, default_value = "scenarios")]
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
        /// The datasets folder.
        #[arg(long, default_value = "datasets")]
        dir: PathBuf,
    },
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.task {
        Task::Scenarios { dir } => scenarios::run(&workspace_path(dir)),
        Task::Datasets {
            check,
            plot,
            scenarios,
            dir,
        } => datasets::run(&workspace_path(scenarios), &workspace_path(dir), check, plot),
    }
}

/// Resolves a relative path against the workspace root, so tasks work from any
/// directory `cargo xtask` is run in.
fn workspace_path(path: PathBuf) -> PathBuf {
    if path.is_absolute() {
        return path;
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    root.join(path)
}
