//! `isphr-batch`: run, plan, plot and inspect SPH parameter sweeps. Thin: parses arguments
//! and calls the experiment layer. Errors print as `isphr-batch: …` and exit with status 2;
//! a sweep in which any job failed exits with status 1.

/// `println!` that ends the program quietly (status 0) when standard output is closed, as in
/// `isphr-batch plan … | head`, instead of panicking on the broken pipe.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout().lock(), $($t)*) {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                std::process::exit(0);
            }
            panic!("isphr-batch: cannot write to standard output: {e}");
        }
    }};
}

mod args;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::Parser;

use args::{Cli, Command, MergeAfterArg, RunOpts, SlurmArgs};
use isphr::experiment::{figures, runner, slurm, spec, store};

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("isphr-batch: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn dispatch(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Some(Command::Run { file, opts }) => run(&file, &opts),
        Some(Command::Plan { file }) => plan(&file),
        Some(Command::Plot { results, quiet }) => plot(&results, quiet),
        Some(Command::Status { results }) => status(&results),
        Some(Command::Merge { results, metrics, quiet }) => merge(&results, metrics, quiet),
        Some(Command::Slurm { file, opts }) => slurm_cmd(&file, &opts),
        None => match cli.file {
            Some(file) => run(&file, &cli.run),
            None => bail!("no experiment file given (try `isphr-batch --help`)"),
        },
    }
}

fn default_threads() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}

fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let (i, n) = s.split_once('/').context("--shard takes I/N, e.g. 0/4")?;
    let (i, n): (usize, usize) =
        (i.trim().parse().context("--shard I")?, n.trim().parse().context("--shard N")?);
    if n == 0 || i >= n {
        bail!("--shard {i}/{n}: need 0 ≤ I < N");
    }
    Ok((i, n))
}

fn run(file: &Path, a: &RunOpts) -> Result<ExitCode> {
    let exp = spec::load(file)?;
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("results").join(&exp.name));
    let opts = runner::SweepOptions {
        out: out.clone(),
        threads: a.jobs.unwrap_or_else(default_threads).max(1),
        force: a.force,
        retry_failed: a.retry_failed,
        quiet: a.quiet,
        shard: a.shard.as_deref().map(parse_shard).transpose()?,
    };
    let report = runner::run_sweep(&exp, &opts)?;
    if opts.shard.is_none() {
        let records = figures::records_from_summary(&out)?;
        let files = figures::render_all(&exp.figures, &records, &out)?;
        if !a.quiet {
            eprintln!("{} figures in {}", files.len(), out.join("figures").display());
        }
    }
    if !a.quiet {
        eprintln!(
            "{}: {} jobs, {} run ok now, {} done before, {} failed; results in {}",
            exp.name,
            report.planned,
            report.ran_ok,
            report.skipped,
            report.failed.len(),
            out.display()
        );
    }
    for (id, why) in &report.failed {
        eprintln!("failed: {id}: {why}");
    }
    Ok(if report.failed.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

fn plan(file: &Path) -> Result<ExitCode> {
    let exp = spec::load(file)?;
    let mut rows = vec![vec!["#".to_string(), "id".into(), "method".into(), "dt~".into(), "steps".into()]];
    rows[0].extend(exp.axis_names.iter().filter(|a| *a != "dt").cloned());
    for j in &exp.jobs {
        let mut row = vec![
            j.index.to_string(),
            j.id.clone(),
            j.method.clone(),
            format!("{}", j.dt_tilde),
            j.n_steps().to_string(),
        ];
        for a in exp.axis_names.iter().filter(|a| *a != "dt") {
            let v = j
                .axis_values
                .iter()
                .find(|(k, _)| k == a)
                .map(|(_, v)| spec::canonical_text(v))
                .unwrap_or_else(|| "-".into());
            row.push(v);
        }
        rows.push(row);
    }
    let widths: Vec<usize> =
        (0..rows[0].len()).map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0)).collect();
    for r in &rows {
        let line: Vec<String> = r.iter().zip(&widths).map(|(v, w)| format!("{v:<w$}")).collect();
        say!("{}", line.join("  ").trim_end());
    }
    say!(
        "{} jobs (case {}, t_end {})",
        exp.jobs.len(),
        exp.jobs.first().map(|j| j.case.as_str()).unwrap_or("-"),
        exp.jobs.first().map(|j| j.t_end).unwrap_or(0.0)
    );
    Ok(ExitCode::SUCCESS)
}

/// The results directory and its experiment, from a directory or a file inside it.
fn results_dir(path: &Path) -> Result<(PathBuf, spec::Experiment)> {
    let dir = if path.is_file() {
        path.parent().unwrap_or(Path::new(".")).to_path_buf()
    } else {
        path.to_path_buf()
    };
    let file = dir.join("experiment.yaml");
    if !file.exists() {
        bail!("{}: not a results directory (no experiment.yaml)", dir.display());
    }
    let exp = spec::load(&file)?;
    Ok((dir, exp))
}

fn plot(path: &Path, quiet: bool) -> Result<ExitCode> {
    let (dir, exp) = results_dir(path)?;
    let records = figures::records_from_summary(&dir)?;
    let files = figures::render_all(&exp.figures, &records, &dir)?;
    if quiet {
        return Ok(ExitCode::SUCCESS);
    }
    for f in &files {
        say!("{}", f.display());
    }
    // tables (level_crossing) are short: print them too
    for f in files.iter().filter(|f| f.extension().is_some_and(|e| e == "md")) {
        say!("\n{}", std::fs::read_to_string(f).with_context(|| format!("cannot read {}", f.display()))?);
    }
    Ok(ExitCode::SUCCESS)
}

fn merge(path: &Path, metrics: bool, quiet: bool) -> Result<ExitCode> {
    let (dir, exp) = results_dir(path)?;
    if metrics {
        let r = runner::recompute_metrics(&dir)?;
        if !quiet {
            say!("{}: metrics recomputed for {} jobs from their series", dir.display(), r.updated);
        }
        for why in &r.skipped {
            eprintln!("isphr-batch: skipped {why}");
        }
    }
    let adopted = runner::adopt_older_results(&exp, &dir)?;
    if !adopted.is_empty() && !quiet {
        say!("{}: {} jobs of an older build given their ids in this plan", dir.display(), adopted.len());
    }
    let orphans = runner::jobs_not_in_plan(&exp, &dir);
    if !orphans.is_empty() {
        eprintln!(
            "isphr-batch: {} job directories are not in the plan of {} (results of an older file or build: \
             a parameter added to a method or case changes its jobs' ids); kept on disk, left out of the \
             summary: {}{}",
            orphans.len(),
            dir.join("experiment.yaml").display(),
            orphans.iter().take(4).cloned().collect::<Vec<_>>().join(", "),
            if orphans.len() > 4 { ", …" } else { "" }
        );
    }
    let records = runner::merge(&exp, &dir)?;
    if !quiet {
        say!(
            "{}: summary of {} of {} jobs",
            dir.join("summary.parquet").display(),
            records.len(),
            exp.jobs.len()
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn status(path: &Path) -> Result<ExitCode> {
    let (dir, exp) = results_dir(path)?;
    let (mut ok, mut failed, mut pending) = (0, 0, 0);
    for j in &exp.jobs {
        let (state, why) = match store::read_job(&dir, &j.id) {
            Ok(r) if !runner::record_matches(j, &r) => {
                pending += 1;
                ("stale", "run with other values of the parameters' defaults; will rerun".to_string())
            }
            Ok(r) if r.status == "ok" && store::job_is_valid_ok(&dir, &j.id) => {
                ok += 1;
                ("done", format!("{:.1} s", r.wall_s))
            }
            Ok(r) if r.status == "ok" => {
                pending += 1;
                ("invalid", "results unreadable or incomplete; will rerun".to_string())
            }
            Ok(r) => {
                failed += 1;
                ("failed", r.reason)
            }
            Err(_) => {
                pending += 1;
                ("pending", String::new())
            }
        };
        say!("{:<4} {:<24} {:<8} {}", j.index, j.id, state, why);
    }
    say!("{ok} done, {failed} failed, {pending} pending of {} jobs", exp.jobs.len());
    Ok(ExitCode::SUCCESS)
}

fn slurm_cmd(file: &Path, a: &SlurmArgs) -> Result<ExitCode> {
    let exp = spec::load(file)?;
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("results").join(&exp.name));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let results = out.canonicalize().with_context(|| format!("cannot resolve {}", out.display()))?;
    let n = slurm::shard_count(exp.jobs.len(), a.shards);
    let tasks: Vec<usize> = match &a.only_shards {
        Some(list) => slurm::parse_shard_list(list, n, &exp, &results)?,
        None => (0..n).collect(),
    };
    if tasks.is_empty() {
        eprintln!(
            "{}: every job of the {n} shards is done; nothing to submit (`isphr-batch merge {}` rebuilds the summary)",
            exp.name,
            results.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    if a.only_shards.is_some() && !a.retry_failed {
        let with_failures: Vec<String> = tasks
            .iter()
            .filter(|&&i| {
                runner::jobs_in_shard(&exp.jobs, i, n)
                    .iter()
                    .any(|j| store::read_job(&results, &j.id).is_ok_and(|r| r.status != "ok"))
            })
            .map(|i| i.to_string())
            .collect();
        if !with_failures.is_empty() {
            eprintln!(
                "note: shards {} hold failed jobs; without --retry-failed they are reported again, not rerun",
                with_failures.join(",")
            );
        }
    }
    let opts = slurm::SlurmOptions {
        array_max: a.array_max,
        time: a.time.clone(),
        cpus_per_task: a.cpus_per_task,
        partition: a.partition.clone(),
        retry_failed: a.retry_failed,
        merge_after: match a.merge_after {
            MergeAfterArg::Ok => slurm::MergeAfter::Ok,
            MergeAfterArg::Any => slurm::MergeAfter::Any,
        },
        sbatch_args: a.sbatch_arg.clone(),
    };
    // the shards run a frozen copy of the experiment: editing the file while the array waits
    // in the queue cannot change the plan under it
    let experiment = results.join("experiment.yaml");
    store::write_atomic(&experiment, exp.source.as_bytes())?;
    let binary = std::env::current_exe()
        .and_then(|p| p.canonicalize())
        .context("cannot find the isphr-batch binary's own path")?;
    let sweep = slurm::SlurmSweep {
        name: exp.name.clone(),
        jobs: exp.jobs.len(),
        binary,
        experiment,
        results: results.clone(),
        shards: n,
        tasks: tasks.clone(),
    };
    let scripts = slurm::write_scripts(&sweep, &opts)?;
    let array = slurm::array_spec(&tasks, opts.array_max);
    eprintln!(
        "{}: {} jobs in {n} shards; array {array}; scripts {} and {}",
        exp.name,
        exp.jobs.len(),
        scripts.array.display(),
        scripts.merge.display()
    );
    if !a.submit {
        eprintln!("submit them with:");
        say!("{}", slurm::submit_commands(&scripts, &opts));
        return Ok(ExitCode::SUCCESS);
    }
    let (array_id, merge_id) = slurm::submit(&scripts, &opts)?;
    say!("array job {array_id}");
    say!("merge job {merge_id}");
    eprintln!(
        "logs in {}/slurm/{array_id}_<shard>.out and {merge_id}_merge.out; `isphr-batch status {}` shows progress",
        results.display(),
        results.display()
    );
    Ok(ExitCode::SUCCESS)
}
