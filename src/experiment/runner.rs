//! Running jobs: one job from its resolved parameters (`execute`), and a sweep on a rayon
//! pool with resume, failure isolation, progress and the summary at the end (`run_sweep`).
//!
//! Parallelism: with J pending jobs and T threads, min(J, T) jobs run at once and each gets
//! T / min(J, T) threads inside (its own pool), so a sweep never oversubscribes the cores.
//! A job's numbers do not depend on its thread count (every parallel loop gathers per particle).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Instant, SystemTime};

use anyhow::{Context, Result};
use serde_yaml::Mapping;

use super::progress::Progress;
use super::registry;
use super::spec::{Experiment, Job};
use super::store::{self, JobFiles, JobRecord};
use crate::core::particles::Kind;
use crate::core::time_loop::{self, RunControl};

/// Number of solver runs started in this process (tests use it to prove that plotting runs none).
pub static SOLVER_RUNS: AtomicUsize = AtomicUsize::new(0);

/// CPU seconds consumed by the calling thread.
pub fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn now_rfc3339() -> String {
    humantime::format_rfc3339_seconds(SystemTime::now()).to_string()
}

/// What `execute` produced: the record and the tables.
pub struct Executed {
    /// The job record (status, timings, metrics).
    pub record: JobRecord,
    /// Probe series.
    pub series: Option<crate::core::probes::Series>,
    /// Snapshots.
    pub snapshots: Vec<crate::core::probes::Snapshot>,
    /// Per-particle tables of a case without a time loop.
    pub columns: Vec<(String, Vec<f64>)>,
}

fn blank_record(job: &Job, threads: usize) -> JobRecord {
    JobRecord {
        id: job.id.clone(),
        index: job.index,
        method: job.method.clone(),
        case: job.case.clone(),
        dt_tilde: job.dt_tilde,
        t_end: job.t_end,
        case_params: job.case_params.clone(),
        method_params: job.method_params.clone(),
        axis_values: job.axis_values.clone(),
        static_case: job.static_case,
        status: "failed".into(),
        reason: String::new(),
        wall_s: 0.0,
        cpu_s: 0.0,
        steps: 0,
        n_steps: job.n_steps(),
        fluid_particles: 0,
        total_particles: 0,
        s: f64::NAN,
        threads,
        mipps: 0.0,
        neighbour_pairs_per_s_millions: 0.0,
        t_neighbours: 0.0,
        t_assembly: 0.0,
        t_solve: 0.0,
        t_rest: 0.0,
        solver_iterations: 0,
        max_residual: 0.0,
        lu_fallbacks: 0,
        row_fallback_steps: 0,
        metrics: Default::default(),
        outputs: Some(job.outputs.clone()),
        finished: String::new(),
    }
}

/// Run one job with `threads` threads inside it. Never panics: a panic becomes a failed record.
pub fn execute(job: &Job, threads: usize, progress: &(dyn Fn(u64, f64) + Sync)) -> Executed {
    let mut record = blank_record(job, threads);
    let result = catch_unwind(AssertUnwindSafe(|| execute_inner(job, threads, progress, &mut record)));
    let (series, snapshots, columns) = match result {
        Ok(Ok(out)) => out,
        Ok(Err(e)) => {
            record.status = "failed".into();
            record.reason = format!("{e:#}");
            (None, Vec::new(), Vec::new())
        }
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            record.status = "failed".into();
            record.reason = format!("panic: {msg}");
            (None, Vec::new(), Vec::new())
        }
    };
    record.finished = now_rfc3339();
    Executed { record, series, snapshots, columns }
}

type Outputs =
    (Option<crate::core::probes::Series>, Vec<crate::core::probes::Snapshot>, Vec<(String, Vec<f64>)>);

fn execute_inner(
    job: &Job,
    threads: usize,
    progress: &(dyn Fn(u64, f64) + Sync),
    record: &mut JobRecord,
) -> Result<Outputs> {
    SOLVER_RUNS.fetch_add(1, Ordering::SeqCst);
    let case = registry::make_case(&job.case, &job.case_params)
        .map_err(|e| anyhow::anyhow!("{}: {}", e.path, e.message))?;
    if let Some(result) = case.evaluate() {
        let start = Instant::now();
        let cpu0 = thread_cpu_seconds();
        let out = result?;
        record.wall_s = start.elapsed().as_secs_f64();
        record.cpu_s = thread_cpu_seconds() - cpu0;
        record.t_assembly = record.wall_s;
        record.steps = 1;
        record.fluid_particles = out.particles;
        record.total_particles = out.particles;
        record.s = out.s;
        for (name, v) in out.metrics {
            record.metrics.insert(name, v.is_finite().then_some(v));
        }
        record.status = "ok".into();
        return Ok((None, Vec::new(), out.columns));
    }
    let mut method = registry::make_method(&job.method, &job.method_params)
        .map_err(|e| anyhow::anyhow!("{}: {}", e.path, e.message))?;
    let setup = case.setup()?;
    record.s = setup.s;
    record.fluid_particles = setup.particles.count(Kind::Fluid);
    record.total_particles = setup.particles.len();
    let t_ref = setup.physics.t_ref();
    let dt = job.dt_tilde * t_ref;
    let n_steps = job.n_steps();
    let output_every = ((job.outputs.interval / job.dt_tilde).round() as u64).max(1);
    let mut snapshot_steps: Vec<u64> =
        job.outputs.snapshots.iter().map(|&t| ((t / job.dt_tilde).round() as u64).min(n_steps)).collect();
    snapshot_steps.sort_unstable();
    snapshot_steps.dedup();
    let ctl = RunControl { dt, n_steps, output_every, snapshot_steps };
    let probes = setup.probes.clone();
    let mut run = |record: &mut JobRecord| {
        let mut sys = setup.system(threads);
        let entries0 = sys.neighbour_entries;
        let cpu0 = cpu_of_pool(threads);
        let mut progress_fn = |k: u64, t: f64| progress(k, t);
        let out = time_loop::run(&mut sys, method.as_mut(), &probes, &ctl, &mut progress_fn);
        record.cpu_s = cpu_of_pool(threads) - cpu0;
        record.neighbour_pairs_per_s_millions = if out.totals.wall > 0.0 {
            (sys.neighbour_entries - entries0) as f64 / out.totals.wall / 1e6
        } else {
            0.0
        };
        out
    };
    let out = if threads > 1 {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .context("cannot build a thread pool")?;
        pool.install(|| run(record))
    } else {
        run(record)
    };
    let t = out.totals;
    record.steps = out.steps;
    record.wall_s = t.wall;
    record.t_neighbours = t.neighbours;
    record.t_assembly = t.assembly;
    record.t_solve = t.solve;
    record.t_rest = t.rest;
    record.solver_iterations = t.solver_iterations;
    record.max_residual = t.max_residual;
    record.lu_fallbacks = t.lu_fallbacks;
    record.row_fallback_steps = t.row_fallback_steps;
    record.mipps =
        if t.wall > 0.0 { record.fluid_particles as f64 * out.steps as f64 / t.wall / 1e6 } else { 0.0 };
    let mut series = out.series;
    for (name, v) in case.metrics(&series) {
        record.metrics.insert(name, v.is_finite().then_some(v));
    }
    for (name, column) in case.reference_columns(&series) {
        series.names.push(name);
        series.values.push(column);
    }
    match out.error {
        None => {
            record.status = "ok".into();
        }
        Some(e) => {
            record.status = "failed".into();
            record.reason = e.to_string();
        }
    }
    Ok((Some(series), out.snapshots, Vec::new()))
}

/// CPU seconds of the threads running this job: the caller's thread when serial, else the
/// sum over the current rayon pool's threads (the caller waits inside `install`).
fn cpu_of_pool(threads: usize) -> f64 {
    if threads > 1 && rayon::current_thread_index().is_some() {
        let per: Vec<f64> = rayon::broadcast(|_| thread_cpu_seconds());
        per.iter().sum()
    } else {
        thread_cpu_seconds()
    }
}

/// Options of a sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Results directory.
    pub out: PathBuf,
    /// Threads in all.
    pub threads: usize,
    /// Recompute jobs that are done.
    pub force: bool,
    /// Rerun jobs that failed.
    pub retry_failed: bool,
    /// No progress output.
    pub quiet: bool,
    /// Run only the jobs of this shard: (i, n) keeps jobs whose index ≡ i (mod n) (`shard_of`).
    pub shard: Option<(usize, usize)>,
}

/// How a sweep went.
#[derive(Debug, Clone, Default)]
pub struct SweepReport {
    /// Jobs in the plan (or shard).
    pub planned: usize,
    /// Jobs skipped because they were done.
    pub skipped: usize,
    /// Jobs run now that finished ok.
    pub ran_ok: usize,
    /// Failed jobs (run now or earlier and not retried): (id, reason).
    pub failed: Vec<(String, String)>,
}

/// The shard (0..n) that the job at position `index` of the canonical job order belongs to:
/// `index mod n`. Round robin rather than contiguous blocks, so that every shard gets a share
/// of the cheap and of the expensive jobs when an axis grows (particle counts, small steps).
pub fn shard_of(index: usize, n: usize) -> usize {
    assert!(n > 0, "a sweep has at least one shard");
    index % n
}

/// The jobs of shard `i` of `n` (`shard_of(job.index, n) == i`), in plan order.
pub fn jobs_in_shard(jobs: &[Job], i: usize, n: usize) -> Vec<&Job> {
    jobs.iter().filter(|j| shard_of(j.index, n) == i).collect()
}

/// Whether a job should run now.
pub fn needs_run(out: &Path, job: &Job, force: bool, retry_failed: bool) -> bool {
    if force {
        return true;
    }
    match store::read_job(out, &job.id) {
        Err(_) => true,
        Ok(rec) if !record_matches(job, &rec) => true,
        Ok(rec) if rec.status == "ok" => !store::job_is_valid_ok(out, &job.id),
        Ok(_) => retry_failed,
    }
}

/// Whether a stored record was made with this job's parameters: the same method, case, dt~ and t_end,
/// and every resolved case and method parameter equal, where a parameter the record does not have
/// (added to the code after it was run) counts as equal when the job holds it at its default. A record
/// that fails this under the job's id was run with a default that has changed since (the id leaves
/// defaults out, [`Job::canonical`]), and the job reruns.
pub fn record_matches(job: &Job, rec: &JobRecord) -> bool {
    let same = |now: &Mapping, then: &Mapping, defaults: Option<Mapping>| {
        let defaults = defaults.unwrap_or_default();
        then.iter().all(|(k, v)| now.get(k) == Some(v))
            && now.iter().all(|(k, v)| then.contains_key(k) || defaults.get(k) == Some(v))
    };
    job.method == rec.method
        && job.case == rec.case
        && job.dt_tilde == rec.dt_tilde
        && job.t_end == rec.t_end
        && same(&job.case_params, &rec.case_params, registry::case_defaults(&job.case))
        && same(&job.method_params, &rec.method_params, registry::method_defaults(&job.method))
}

/// Write the manifest and the experiment file into the results directory.
fn write_manifest(
    exp: &Experiment,
    opts: &SweepOptions,
    started: &str,
    finished: Option<&str>,
) -> Result<()> {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default().trim().to_string();
    let manifest = serde_json::json!({
        "experiment": exp.name,
        "code_version": env!("CARGO_PKG_VERSION"),
        "git_commit": option_env!("ISPHR_GIT_COMMIT").unwrap_or("unknown"),
        "host": host,
        "threads": opts.threads,
        "shard": opts.shard.map(|(i, n)| format!("{i}/{n}")),
        "jobs": exp.jobs.len(),
        "started": started,
        "finished": finished,
    });
    let name = match opts.shard {
        Some((i, n)) => format!("manifest.shard-{i}-of-{n}.json"),
        None => "manifest.json".into(),
    };
    store::write_atomic(&opts.out.join(name), serde_json::to_string_pretty(&manifest)?.as_bytes())?;
    store::write_atomic(&opts.out.join("experiment.yaml"), exp.source.as_bytes())?;
    Ok(())
}

/// Rebuild `summary.parquet` from the job directories of the plan; returns the records.
pub fn merge(exp: &Experiment, out: &Path) -> Result<Vec<JobRecord>> {
    let mut records: Vec<JobRecord> = exp
        .jobs
        .iter()
        .filter_map(|j| store::read_job(out, &j.id).ok().filter(|r| record_matches(j, r)))
        .collect();
    store::write_summary(out, &mut records)?;
    Ok(records)
}

/// What [`recompute_metrics`] did.
#[derive(Debug, Default)]
pub struct RecomputeReport {
    /// Jobs whose `job.json` was rewritten.
    pub updated: usize,
    /// Jobs left as they were, each with why (unreadable series, parameters this build rejects).
    pub skipped: Vec<String>,
}

/// Recompute the metrics of every stored job in `out/jobs/` that has a time series, from that series, with
/// the current code (after a metric was added or changed since the run), and rewrite its `job.json`
/// atomically; the case is rebuilt from the record's own case parameters, so jobs of an older plan count
/// too, and the series, snapshots and other fields are left as they are (a metric this build no longer
/// computes keeps its old value). A job that cannot be redone (unreadable series, case parameters this
/// build rejects) is skipped with its reason; the others go on. Not meant to run beside a sweep writing
/// the same directory. Run [`merge`] after it to rebuild the summary.
pub fn recompute_metrics(out: &Path) -> Result<RecomputeReport> {
    let mut report = RecomputeReport::default();
    for id in store::stored_job_ids(out) {
        let dir = store::job_dir(out, &id);
        if !dir.join("series.parquet").exists() {
            continue;
        }
        let redo = || -> Result<()> {
            let mut record = store::read_job(out, &id)?;
            let series = store::read_series(&dir)?;
            let case = registry::make_case(&record.case, &record.case_params)
                .map_err(|e| anyhow::anyhow!("{}: {}", e.path, e.message))?;
            for (name, v) in case.metrics(&series) {
                record.metrics.insert(name, v.is_finite().then_some(v));
            }
            store::write_atomic(&dir.join("job.json"), &serde_json::to_vec_pretty(&record)?)
        };
        match redo() {
            Ok(()) => report.updated += 1,
            Err(e) => report.skipped.push(format!("{id}: {e:#}")),
        }
    }
    Ok(report)
}

/// Job directories in `out/jobs/` whose id is not in the plan of `exp`: results of an older version of
/// the file or of the code (a job's id hashes its resolved parameters, so a parameter added to a method
/// or case gives its jobs new ids). [`merge`] leaves them out of the summary; `run` leaves them on disk.
pub fn jobs_not_in_plan(exp: &Experiment, out: &Path) -> Vec<String> {
    let planned: std::collections::BTreeSet<&str> = exp.jobs.iter().map(|j| j.id.as_str()).collect();
    store::stored_job_ids(out).into_iter().filter(|id| !planned.contains(id.as_str())).collect()
}

/// Give stored results of an older build their job's id in today's plan: a job directory that is not in
/// the plan (its id was hashed by a build that counted every parameter, or before a parameter was added)
/// is renamed to the id of the plan job it was run for, when that job has no directory yet, its record
/// matches the job's parameters ([`record_matches`]: new parameters at their defaults) and it recorded the
/// same outputs (from the record, or for older records from the series' sampling and the snapshot steps
/// on disk). Its `job.json` then carries the new id and the job's full parameters. Returns (old id, new
/// id) for each adopted job. A crash between the rename and the rewrite leaves a directory that `run`
/// treats as not done.
pub fn adopt_older_results(exp: &Experiment, out: &Path) -> Result<Vec<(String, String)>> {
    let orphans = jobs_not_in_plan(exp, out);
    if orphans.is_empty() {
        return Ok(Vec::new());
    }
    let mut candidates: Vec<(String, JobRecord)> =
        orphans.into_iter().filter_map(|id| store::read_job(out, &id).ok().map(|r| (id, r))).collect();
    let mut adopted = Vec::new();
    for job in &exp.jobs {
        let to = store::job_dir(out, &job.id);
        if to.exists() {
            continue;
        }
        let Some(k) = candidates
            .iter()
            .position(|(id, r)| record_matches(job, r) && outputs_match(job, r, &store::job_dir(out, id)))
        else {
            continue;
        };
        let (old_id, mut rec) = candidates.swap_remove(k);
        std::fs::rename(store::job_dir(out, &old_id), &to)
            .with_context(|| format!("cannot rename job {old_id} to {}", job.id))?;
        rec.id = job.id.clone();
        rec.case_params = job.case_params.clone();
        rec.method_params = job.method_params.clone();
        rec.outputs = Some(job.outputs.clone());
        store::write_atomic(&to.join("job.json"), &serde_json::to_vec_pretty(&rec)?)?;
        adopted.push((old_id, job.id.clone()));
    }
    Ok(adopted)
}

/// Whether a stored job recorded what `job` asks for: the record's outputs if it has them; otherwise the
/// probe stride of its series and the snapshot steps it holds (those up to the steps it did).
fn outputs_match(job: &Job, rec: &JobRecord, dir: &Path) -> bool {
    if let Some(o) = &rec.outputs {
        return *o == job.outputs;
    }
    if job.static_case {
        return true;
    }
    let Ok(series) = store::read_series(dir) else { return false };
    let every = ((job.outputs.interval / job.dt_tilde).round() as u64).max(1);
    let stride_ok = match series.step.as_slice() {
        [a, b, ..] => b - a == every || (b - a < every && *b == rec.steps),
        _ => rec.steps == 0,
    };
    if !stride_ok {
        return false;
    }
    let n = job.n_steps();
    let mut want: Vec<u64> =
        job.outputs.snapshots.iter().map(|&t| ((t / job.dt_tilde).round() as u64).min(n)).collect();
    want.retain(|&k| k <= rec.steps);
    want.sort_unstable();
    want.dedup();
    let have: Vec<u64> = match store::read_parquet(&dir.join("snapshots.parquet")) {
        Ok(df) => match df.column("step").and_then(|c| c.i64().map(|c| c.clone())) {
            Ok(c) => {
                let mut v: Vec<u64> = c.into_no_null_iter().map(|k| k as u64).collect();
                v.dedup();
                v
            }
            Err(_) => return false,
        },
        Err(_) => return false,
    };
    have == want
}

/// Run the jobs of an experiment that are not done, then rebuild the summary.
pub fn run_sweep(exp: &Experiment, opts: &SweepOptions) -> Result<SweepReport> {
    std::fs::create_dir_all(&opts.out).with_context(|| format!("cannot create {}", opts.out.display()))?;
    let started = now_rfc3339();
    write_manifest(exp, opts, &started, None)?;
    let mine: Vec<&Job> = match opts.shard {
        Some((i, n)) => jobs_in_shard(&exp.jobs, i, n),
        None => exp.jobs.iter().collect(),
    };
    // a shard removes only its own jobs' leftovers: the other shards may be writing theirs now
    match opts.shard {
        Some(_) => store::clean_leftovers_of(&opts.out, mine.iter().map(|j| j.id.as_str()))?,
        None => store::clean_leftovers(&opts.out)?,
    };
    if opts.shard.is_none() {
        // a shard leaves this to the unsharded run or the merge: shards share the directory
        adopt_older_results(exp, &opts.out)?;
    }
    let mut report = SweepReport { planned: mine.len(), ..Default::default() };
    let todo: Vec<&Job> =
        mine.iter().copied().filter(|j| needs_run(&opts.out, j, opts.force, opts.retry_failed)).collect();
    report.skipped = mine.len() - todo.len();
    let threads = opts.threads.max(1);
    let concurrent = todo.len().clamp(1, threads);
    let inner = (threads / concurrent).max(1);
    let progress = Progress::new(todo.len(), report.skipped, opts.quiet);
    let results: Mutex<Vec<(String, bool, String)>> = Mutex::new(Vec::new());
    // `concurrent` rayon workers each take the next job from a shared counter (in plan order),
    // so a worker never nests one job inside another on its stack
    let next = AtomicUsize::new(0);
    let write_errors: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let worker = || loop {
        let k = next.fetch_add(1, Ordering::SeqCst);
        let Some(job) = todo.get(k) else { break };
        let bar = progress.start_job(job);
        let start = Instant::now();
        let n = job.n_steps();
        let exec = execute(job, inner, &|k, t| bar.tick(k, n, t, start));
        let ok = exec.record.status == "ok";
        let files = JobFiles {
            record: &exec.record,
            series: exec.series.as_ref(),
            snapshots: &exec.snapshots,
            columns: &exec.columns,
        };
        if let Err(e) = store::write_job(&opts.out, &files) {
            write_errors.lock().unwrap().push(format!("{}: cannot write results: {e:#}", job.id));
        }
        progress.finish_job(bar, job, ok, &exec.record.reason, exec.record.wall_s);
        results.lock().unwrap().push((job.id.clone(), ok, exec.record.reason.clone()));
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(concurrent)
        .stack_size(64 << 20)
        .thread_name(|w| format!("isphr-worker-{w}"))
        .build()
        .context("cannot build the sweep's thread pool")?;
    pool.scope(|s| {
        for _ in 0..concurrent {
            s.spawn(|_| worker());
        }
    });
    progress.finish();
    let errs = write_errors.into_inner().unwrap();
    if !errs.is_empty() {
        anyhow::bail!("{}", errs.join("; "));
    }
    for (_, ok, _) in results.into_inner().unwrap() {
        if ok {
            report.ran_ok += 1;
        }
    }
    // failures: every job of the plan (or shard) whose record says failed
    for j in &mine {
        if let Ok(rec) = store::read_job(&opts.out, &j.id) {
            if rec.status != "ok" {
                report.failed.push((j.id.clone(), rec.reason.clone()));
            }
        }
    }
    if opts.shard.is_none() {
        merge(exp, &opts.out)?;
    }
    write_manifest(exp, opts, &started, Some(&now_rfc3339()))?;
    Ok(report)
}
