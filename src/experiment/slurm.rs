//! SLURM job arrays over the job table. The sweep is cut into N shards (`runner::shard_of`:
//! job index mod N); one array task runs one shard by calling this same binary as
//! `isphr-batch run EXP --out RESULTS --shard $SLURM_ARRAY_TASK_ID/N`, so the physics and the
//! results layout are those of a local run. A second, dependent job (`afterok` on the array by
//! default) runs `isphr-batch merge` and `isphr-batch plot`.
//!
//! Rendering the two sbatch scripts is pure (`render_array_script`, `render_merge_script`);
//! `write_scripts` puts them in `<results>/slurm/` and `submit` hands them to `sbatch
//! --parsable`. Logs go to `<results>/slurm/%A_%a.out` (array job id, task id) and
//! `<results>/slurm/%j_merge.out`.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};

use super::runner::jobs_in_shard;
use super::spec::Experiment;
use super::store;

/// When the merge job may start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MergeAfter {
    /// After every task of the array ended with exit status 0 (`afterok`): a failed job holds
    /// the merge back, and with `DependencyParameters=kill_invalid_depend` SLURM cancels it.
    #[default]
    Ok,
    /// After every task ended, however (`afterany`): the summary then records the failures.
    Any,
}

impl MergeAfter {
    /// The `--dependency` value for array job `id`.
    pub fn dependency(self, id: &str) -> String {
        match self {
            MergeAfter::Ok => format!("afterok:{id}"),
            MergeAfter::Any => format!("afterany:{id}"),
        }
    }
}

/// Options of `isphr-batch slurm`.
#[derive(Debug, Clone)]
pub struct SlurmOptions {
    /// At most this many array tasks at once (`%K`).
    pub array_max: Option<usize>,
    /// Time limit of each task and of the merge job (`--time`).
    pub time: Option<String>,
    /// CPUs per task; the shard runs with `--jobs $SLURM_CPUS_PER_TASK`.
    pub cpus_per_task: usize,
    /// Partition (`--partition`).
    pub partition: Option<String>,
    /// Pass `--retry-failed` to the shards (rerun jobs that failed before).
    pub retry_failed: bool,
    /// The merge job's dependency on the array.
    pub merge_after: MergeAfter,
    /// Further `#SBATCH` options for both scripts, e.g. `--account=abc`.
    pub sbatch_args: Vec<String>,
}

impl Default for SlurmOptions {
    fn default() -> Self {
        Self {
            array_max: None,
            time: None,
            cpus_per_task: 1,
            partition: None,
            retry_failed: false,
            merge_after: MergeAfter::Ok,
            sbatch_args: Vec::new(),
        }
    }
}

/// What the scripts are about: absolute paths and the shard layout.
#[derive(Debug, Clone)]
pub struct SlurmSweep {
    /// Experiment name.
    pub name: String,
    /// Jobs in the plan.
    pub jobs: usize,
    /// The `isphr-batch` binary (absolute).
    pub binary: PathBuf,
    /// The experiment file the shards run (absolute; the copy in the results directory).
    pub experiment: PathBuf,
    /// The results directory (absolute).
    pub results: PathBuf,
    /// Number of shards N.
    pub shards: usize,
    /// The array's task ids (shard numbers), ascending.
    pub tasks: Vec<usize>,
}

/// N: the requested number of shards, at most the number of jobs (no empty shard), at least 1.
pub fn shard_count(jobs: usize, requested: Option<usize>) -> usize {
    requested.unwrap_or(jobs).min(jobs).max(1)
}

/// The shards that have a job that is not done (failed, missing or unreadable) in `out`:
/// what to resubmit after an array ended with failed or cancelled tasks.
pub fn unfinished_shards(exp: &Experiment, out: &Path, n: usize) -> Vec<usize> {
    (0..n)
        .filter(|&i| {
            jobs_in_shard(&exp.jobs, i, n).iter().any(|j| {
                !store::job_is_valid_ok(out, &j.id)
                    || !store::read_job(out, &j.id).is_ok_and(|r| super::runner::record_matches(j, &r))
            })
        })
        .collect()
}

/// Parse `--only-shards`: a list like `2,5,7-9`, or `failed` (the unfinished shards, see
/// `unfinished_shards`). Every number must be below `n`. Sorted, without repeats.
pub fn parse_shard_list(text: &str, n: usize, exp: &Experiment, out: &Path) -> Result<Vec<usize>> {
    let text = text.trim();
    if text == "failed" {
        return Ok(unfinished_shards(exp, out, n));
    }
    let mut v = Vec::new();
    for part in text.split(',').map(str::trim) {
        let (a, b) = match part.split_once('-') {
            Some((a, b)) => (a.trim(), b.trim()),
            None => (part, part),
        };
        let a: usize = a.parse().with_context(|| format!("--only-shards: `{part}` is not a shard number"))?;
        let b: usize = b.parse().with_context(|| format!("--only-shards: `{part}` is not a shard number"))?;
        if a > b {
            bail!("--only-shards: `{part}`: the range runs backwards");
        }
        if b >= n {
            bail!("--only-shards: shard {b} does not exist (shards are 0..{}, N = {n})", n - 1);
        }
        v.extend(a..=b);
    }
    v.sort_unstable();
    v.dedup();
    Ok(v)
}

/// SLURM's `--array` value for these task ids: runs compressed (`0-4`, `2,5`, `0-2,7`), then
/// `%K` if a throttle below the number of tasks is given.
pub fn array_spec(tasks: &[usize], array_max: Option<usize>) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut k = 0;
    while k < tasks.len() {
        let mut e = k;
        while e + 1 < tasks.len() && tasks[e + 1] == tasks[e] + 1 {
            e += 1;
        }
        parts.push(if e == k { tasks[k].to_string() } else { format!("{}-{}", tasks[k], tasks[e]) });
        k = e + 1;
    }
    let mut s = parts.join(",");
    match array_max {
        Some(m) if m < tasks.len() => s.push_str(&format!("%{m}")),
        _ => {}
    }
    s
}

/// A word for a POSIX shell, in single quotes.
pub fn sh_quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@".contains(c)) {
        return s.to_string();
    }
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn job_name(name: &str) -> String {
    let n: String =
        name.chars().map(|c| if c.is_ascii_alphanumeric() || "._-".contains(c) { c } else { '_' }).collect();
    format!("isphr-{n}")
}

/// The `#SBATCH` lines both scripts share.
fn common_directives(o: &SlurmOptions) -> String {
    let mut s = String::new();
    if let Some(t) = &o.time {
        s.push_str(&format!("#SBATCH --time={t}\n"));
    }
    if let Some(p) = &o.partition {
        s.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    for a in &o.sbatch_args {
        s.push_str(&format!("#SBATCH {a}\n"));
    }
    s
}

fn path_text(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

/// The array script: one task per shard.
pub fn render_array_script(s: &SlurmSweep, o: &SlurmOptions) -> String {
    let res = path_text(&s.results);
    let logs = format!("{res}/slurm");
    let mut cmd = format!(
        "exec {} run {} --out {} --shard \"$SLURM_ARRAY_TASK_ID/{}\" --jobs \"${{SLURM_CPUS_PER_TASK:-1}}\"",
        sh_quote(&path_text(&s.binary)),
        sh_quote(&path_text(&s.experiment)),
        sh_quote(&res),
        s.shards
    );
    if o.retry_failed {
        cmd.push_str(" --retry-failed");
    }
    format!(
        "#!/bin/bash
# Written by `isphr-batch slurm` ({version}): experiment `{name}`, {jobs} jobs in {n} shards.
# Array task I runs shard I: the jobs whose index in `isphr-batch plan` is ≡ I (mod {n}).
# Resubmit some shards by hand (here 2 and 5): sbatch --array=2,5 {script}
#   (or `isphr-batch slurm EXPERIMENT --only-shards failed --submit`), then merge.
#SBATCH --job-name={jname}
#SBATCH --array={array}
#SBATCH --output={logs}/%A_%a.out
#SBATCH --chdir={res}
#SBATCH --ntasks=1
#SBATCH --cpus-per-task={cpus}
{common}set -u
if [ -z \"${{SLURM_ARRAY_TASK_ID:-}}\" ]; then
  echo \"isphr-batch: this is a SLURM array script; submit it with sbatch\" >&2
  exit 2
fi
echo \"shard $SLURM_ARRAY_TASK_ID/{n} of {name} on $(hostname), array job ${{SLURM_ARRAY_JOB_ID:-?}}\" >&2
{cmd}
",
        version = env!("CARGO_PKG_VERSION"),
        name = s.name,
        jobs = s.jobs,
        n = s.shards,
        script = sh_quote(&format!("{logs}/array.sbatch")),
        jname = job_name(&s.name),
        array = array_spec(&s.tasks, o.array_max),
        cpus = o.cpus_per_task,
        common = common_directives(o),
    )
}

/// The merge job: the summary from every job directory, then the figures.
pub fn render_merge_script(s: &SlurmSweep, o: &SlurmOptions) -> String {
    let res = path_text(&s.results);
    let bin = sh_quote(&path_text(&s.binary));
    format!(
        "#!/bin/bash
# Written by `isphr-batch slurm` ({version}): summary and figures of `{name}` once its array ended.
#SBATCH --job-name={jname}-merge
#SBATCH --output={res}/slurm/%j_merge.out
#SBATCH --chdir={res}
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
{common}set -eu
{bin} merge {qres}
{bin} plot {qres}
",
        version = env!("CARGO_PKG_VERSION"),
        name = s.name,
        jname = job_name(&s.name),
        common = common_directives(o),
        qres = sh_quote(&res),
    )
}

/// Check the options and paths that end up in `#SBATCH` lines.
pub fn validate(s: &SlurmSweep, o: &SlurmOptions) -> Result<()> {
    let res = path_text(&s.results);
    if res.chars().any(|c| c.is_whitespace() || "\"'%\\".contains(c)) {
        bail!("{res}: a results directory for SLURM must not contain spaces, quotes, `%` or `\\` (it goes into #SBATCH --output)");
    }
    if o.cpus_per_task == 0 {
        bail!("--cpus-per-task must be at least 1");
    }
    if o.array_max == Some(0) {
        bail!("--array-max must be at least 1");
    }
    if let Some(t) = &o.time {
        if t.is_empty() || !t.chars().all(|c| c.is_ascii_digit() || c == ':' || c == '-') {
            bail!("--time {t}: use SLURM's form, e.g. 01:30:00, 90 or 1-12:00:00");
        }
    }
    if let Some(p) = &o.partition {
        if p.is_empty() || p.chars().any(|c| c.is_whitespace()) {
            bail!("--partition `{p}`: a partition name has no spaces");
        }
    }
    for a in &o.sbatch_args {
        if !a.starts_with('-') || a.contains('\n') {
            bail!("--sbatch-arg `{a}`: give one sbatch option, e.g. --account=abc");
        }
    }
    if s.tasks.is_empty() {
        bail!("no shards to submit");
    }
    if let Some(&t) = s.tasks.iter().find(|&&t| t >= s.shards) {
        bail!("shard {t} does not exist (N = {})", s.shards);
    }
    Ok(())
}

/// The two scripts as written.
#[derive(Debug, Clone)]
pub struct Scripts {
    /// `<results>/slurm/array.sbatch`.
    pub array: PathBuf,
    /// `<results>/slurm/merge.sbatch`.
    pub merge: PathBuf,
}

/// Write both scripts into `<results>/slurm/` (creating it: SLURM does not create log
/// directories) and return their paths.
pub fn write_scripts(s: &SlurmSweep, o: &SlurmOptions) -> Result<Scripts> {
    validate(s, o)?;
    let dir = s.results.join("slurm");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let scripts = Scripts { array: dir.join("array.sbatch"), merge: dir.join("merge.sbatch") };
    store::write_atomic(&scripts.array, render_array_script(s, o).as_bytes())?;
    store::write_atomic(&scripts.merge, render_merge_script(s, o).as_bytes())?;
    Ok(scripts)
}

/// The shell lines that submit both scripts by hand.
pub fn submit_commands(scripts: &Scripts, o: &SlurmOptions) -> String {
    let dep = o.merge_after.dependency("${A%%;*}");
    format!(
        "A=$(sbatch --parsable {}) && sbatch --dependency={dep} {}",
        sh_quote(&path_text(&scripts.array)),
        sh_quote(&path_text(&scripts.merge))
    )
}

/// Run `sbatch --parsable ARGS…` and return the job id it prints (`id` or `id;cluster`).
pub fn sbatch<I, S>(args: I) -> Result<String>
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    let out = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .output()
        .context("cannot run sbatch (is SLURM installed and on PATH?)")?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        bail!(
            "sbatch failed ({}): {}{}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim(),
            stdout.trim()
        );
    }
    let id = stdout.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch printed no job id: `{}`", stdout.trim());
    }
    Ok(id)
}

/// Submit the array, then the merge job depending on it. Returns (array id, merge id).
pub fn submit(scripts: &Scripts, o: &SlurmOptions) -> Result<(String, String)> {
    let array = sbatch([scripts.array.as_os_str()])?;
    let dep = format!("--dependency={}", o.merge_after.dependency(&array));
    let merge = sbatch([OsStr::new(&dep), scripts.merge.as_os_str()])
        .with_context(|| format!("array job {array} was submitted, but its merge job was not"))?;
    Ok((array, merge))
}
