//! `cargo xtask`: the project's runner for everything that touches files, the command line or plots.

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
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.task {
        Task::Scenarios { dir } => scenarios::run(&workspace_path(dir)),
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
