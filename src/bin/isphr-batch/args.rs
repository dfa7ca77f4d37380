//! Command-line arguments of `isphr-batch` (clap). Each option's help says what it does.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Run SPH parameter sweeps from a YAML experiment matrix, store results as Parquet, draw figures.
///
/// `isphr-batch experiments/X.yaml` is short for `isphr-batch run experiments/X.yaml`.
#[derive(Debug, Parser)]
#[command(name = "isphr-batch", version, args_conflicts_with_subcommands = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Experiment file to run (same as `run FILE`).
    pub file: Option<PathBuf>,
    #[command(flatten)]
    pub run: RunOpts,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run every job of an experiment that is not done yet, then write the summary and figures.
    Run {
        /// Experiment file.
        file: PathBuf,
        #[command(flatten)]
        opts: RunOpts,
    },
    /// Print the expanded job table (id, method, dt~, steps, axis values) without running.
    Plan {
        /// Experiment file.
        file: PathBuf,
    },
    /// Redraw every figure from stored results only (no solver runs).
    Plot {
        /// Results directory (or a file inside it, e.g. its summary.parquet).
        results: PathBuf,
    },
    /// Show done / failed / pending for each job of a results directory.
    Status {
        /// Results directory.
        results: PathBuf,
    },
    /// Rebuild summary.parquet from the per-job results (after shards or an interrupted run).
    Merge {
        /// Results directory.
        results: PathBuf,
    },
}

/// Options of a run.
#[derive(Debug, Clone, Args, Default)]
pub struct RunOpts {
    /// Threads in all (default: every core). Jobs run side by side; spare threads go inside jobs.
    #[arg(long, short = 'j')]
    pub jobs: Option<usize>,
    /// Results directory (default: results/<experiment name>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Recompute jobs that are already done.
    #[arg(long)]
    pub force: bool,
    /// Rerun jobs that failed before (by default they are reported, not rerun).
    #[arg(long)]
    pub retry_failed: bool,
    /// Print nothing but errors.
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// Run only shard I of N: the jobs whose index in the plan is ≡ I (mod N).
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
}
