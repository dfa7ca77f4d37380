//! Command-line arguments of `isphr-batch` (clap). Each option's help says what it does.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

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
        /// Print nothing but errors (no list of the files written, no tables).
        #[arg(long, short = 'q')]
        quiet: bool,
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
        /// First recompute every stored job's metrics from its time series with this build (after a
        /// metric was added or changed; no solver runs), rewriting each job.json atomically.
        #[arg(long)]
        metrics: bool,
        /// Print nothing but errors and warnings.
        #[arg(long, short = 'q')]
        quiet: bool,
    },
    /// Run the sweep on SLURM: write an sbatch job array (one task per shard, each running
    /// `isphr-batch run --shard I/N`) and a dependent job that merges the summary and draws the
    /// figures, into <results>/slurm/; with --submit, submit both and print their job ids.
    Slurm {
        /// Experiment file.
        file: PathBuf,
        #[command(flatten)]
        opts: SlurmArgs,
    },
}

/// When the merge job of `slurm` starts.
#[derive(Debug, Clone, Copy, Default, ValueEnum)]
pub enum MergeAfterArg {
    /// When every array task exited 0 (afterok); a failed job holds the merge back.
    #[default]
    Ok,
    /// When every array task ended, failed or not (afterany); the summary records failures.
    Any,
}

/// Options of `slurm`.
#[derive(Debug, Clone, Args)]
pub struct SlurmArgs {
    /// Results directory (default: results/<experiment name>/), shared by every node.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Number of shards N, one array task each (default and most: the number of jobs). Shard I
    /// runs the jobs whose plan index is ≡ I (mod N).
    #[arg(long, value_name = "N")]
    pub shards: Option<usize>,
    /// Run at most K array tasks at once (the array's `%K` throttle; default: no limit).
    #[arg(long, value_name = "K")]
    pub array_max: Option<usize>,
    /// Time limit of each array task and of the merge job, in SLURM's form (e.g. 02:00:00).
    #[arg(long, value_name = "HH:MM:SS")]
    pub time: Option<String>,
    /// CPUs per array task; the shard runs with `--jobs $SLURM_CPUS_PER_TASK` threads.
    #[arg(long, value_name = "C", default_value_t = 1)]
    pub cpus_per_task: usize,
    /// SLURM partition for the array and the merge job (default: the cluster's default).
    #[arg(long, value_name = "P")]
    pub partition: Option<String>,
    /// Submit only these shards: a list like `2,5,7-9`, or `failed` for every shard with a job
    /// that is not done (failed, or no results: cancelled, timed out). Use with the same --shards.
    #[arg(long, value_name = "LIST")]
    pub only_shards: Option<String>,
    /// Rerun jobs that failed before (passed to the shards as `run --retry-failed`).
    #[arg(long)]
    pub retry_failed: bool,
    /// When the merge job starts: `ok` (every task exited 0) or `any` (every task ended).
    #[arg(long, value_enum, default_value_t = MergeAfterArg::Ok)]
    pub merge_after: MergeAfterArg,
    /// An extra `#SBATCH` option for both scripts, e.g. `--sbatch-arg=--account=abc` (repeatable).
    #[arg(long, value_name = "OPTION", allow_hyphen_values = true)]
    pub sbatch_arg: Vec<String>,
    /// Submit the array and the merge job with sbatch and print their job ids (default: only
    /// write the scripts and print the commands that submit them).
    #[arg(long)]
    pub submit: bool,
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
