//! Sweeps on SLURM (issue 5): shard coverage and the sbatch scripts without SLURM, then a real
//! single-node SLURM (munged + slurmctld + slurmd from Debian's packages, recipe in
//! docs/cluster.md) running a sweep as a job array plus its merge job, compared with a local run.
//!
//! The SLURM test needs root and the packages `slurmctld slurmd slurm-client munge`; without
//! them it says why on stderr and passes. `ISPHR_REQUIRE_SLURM=1` (set by `.ci/run` when the
//! install worked) turns that skip into a failure.

use std::collections::BTreeMap;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant, SystemTime};

use isphr::experiment::runner::{self, jobs_in_shard, shard_of};
use isphr::experiment::slurm::{self, MergeAfter, SlurmOptions, SlurmSweep};
use isphr::experiment::spec::{self, Experiment};
use isphr::experiment::store;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_isphr-batch")
}

/// A scratch directory, removed when dropped (also when the test fails).
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let d = std::env::temp_dir().join(format!("isphr-slurm-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        Scratch(d.canonicalize().unwrap())
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

fn parse(text: &str) -> Experiment {
    spec::parse(text, "test.yaml").unwrap_or_else(|e| panic!("{e}"))
}

/// Five short dam-break jobs; job 3 has dt~ = 0.02, 60 times the stable WCSPH step, and
/// diverges within a few steps (with 5 shards it is alone in shard 3).
const SWEEP: &str = "name: slurm_sweep
case: {name: dam_break, params: {particles: 200}}
methods: [wcsph]
axes:
  xsph_eps: [0.0, 0.005, 0.01, 0.015, 0.02]
  dt: [0.0003, 0.0003, 0.0003, 0.02, 0.0003]
zip: [[xsph_eps, dt]]
t_end: 0.3
outputs: {interval: 0.01, snapshots: [0.3]}
figures:
  - {kind: time_history, probe: x_front_over_l}
  - {kind: snapshot, time: 0.3}
";
const FAILING: usize = 3;

// ---------------------------------------------------------------- without SLURM

#[test]
fn every_job_is_in_exactly_one_shard_for_any_shard_count() {
    let e = parse(
        "name: cov\ncase: {name: dam_break, params: {particles: 200}}\nmethods: [wcsph]\naxes:\n  xsph_eps: [0.0, 0.001, 0.002, 0.003, 0.004, 0.005, 0.006]\nt_end: 0.05\n",
    );
    let jobs = e.jobs.len();
    assert_eq!(jobs, 7);
    let mut all: Vec<&str> = e.jobs.iter().map(|j| j.id.as_str()).collect();
    all.sort_unstable();
    for n in 1..=jobs + 3 {
        let mut seen: Vec<&str> = Vec::new();
        for i in 0..n {
            for j in jobs_in_shard(&e.jobs, i, n) {
                assert_eq!(shard_of(j.index, n), i);
                seen.push(&j.id);
            }
        }
        assert_eq!(seen.len(), jobs, "N = {n}: {} jobs in the shards, {jobs} in the table", seen.len());
        seen.sort_unstable();
        assert_eq!(seen, all, "N = {n}: the shards' union is not the job table");
        // the shard count the SLURM array uses never leaves a shard empty
        let used = slurm::shard_count(jobs, Some(n));
        assert_eq!(used, n.min(jobs));
        assert!((0..used).all(|i| !jobs_in_shard(&e.jobs, i, used).is_empty()), "N = {n}: empty shard");
    }
    assert_eq!(slurm::shard_count(jobs, None), jobs, "one shard per job by default");
    // shards outside 0..N are empty; the canonical order decides (round robin)
    assert!(jobs_in_shard(&e.jobs, 5, 3).is_empty());
    let s1: Vec<usize> = jobs_in_shard(&e.jobs, 1, 3).iter().map(|j| j.index).collect();
    assert_eq!(s1, vec![1, 4]);
}

#[test]
fn array_specs_and_shard_lists() {
    assert_eq!(slurm::array_spec(&[0, 1, 2, 3, 4], Some(2)), "0-4%2");
    assert_eq!(slurm::array_spec(&[0, 1, 2, 3, 4], None), "0-4");
    assert_eq!(slurm::array_spec(&[0, 1, 2], Some(8)), "0-2", "a throttle above the task count is dropped");
    assert_eq!(slurm::array_spec(&[2, 5], Some(1)), "2,5%1");
    assert_eq!(slurm::array_spec(&[0, 1, 2, 7, 9, 10], None), "0-2,7,9-10");
    let e = parse(SWEEP);
    let nowhere = Path::new("/nonexistent");
    assert_eq!(slurm::parse_shard_list("5, 2,2", 6, &e, nowhere).unwrap(), vec![2, 5]);
    assert_eq!(slurm::parse_shard_list("0-2,4", 5, &e, nowhere).unwrap(), vec![0, 1, 2, 4]);
    assert!(slurm::parse_shard_list("5", 5, &e, nowhere).unwrap_err().to_string().contains("does not exist"));
    assert!(slurm::parse_shard_list("x", 5, &e, nowhere).is_err());
    // `failed`: every shard with a job that is not done; with no results, all of them
    assert_eq!(slurm::parse_shard_list("failed", 5, &e, nowhere).unwrap(), vec![0, 1, 2, 3, 4]);
}

fn sweep_for(dir: &Path, tasks: Vec<usize>) -> SlurmSweep {
    SlurmSweep {
        name: "slurm_sweep".into(),
        jobs: 5,
        binary: PathBuf::from("/opt/isphr/bin/isphr-batch"),
        experiment: dir.join("experiment.yaml"),
        results: dir.to_path_buf(),
        shards: 5,
        tasks,
    }
}

#[test]
fn the_scripts_call_the_same_binary_with_the_shard() {
    let dir = Path::new("/cluster/results/slurm_sweep");
    let o = SlurmOptions {
        array_max: Some(2),
        time: Some("00:30:00".into()),
        cpus_per_task: 4,
        partition: Some("short".into()),
        sbatch_args: vec!["--account=sph".into()],
        ..Default::default()
    };
    let a = slurm::render_array_script(&sweep_for(dir, (0..5).collect()), &o);
    for want in [
        "#!/bin/bash\n",
        "#SBATCH --array=0-4%2\n",
        "#SBATCH --output=/cluster/results/slurm_sweep/slurm/%A_%a.out\n",
        "#SBATCH --cpus-per-task=4\n",
        "#SBATCH --time=00:30:00\n",
        "#SBATCH --partition=short\n",
        "#SBATCH --account=sph\n",
        "exec /opt/isphr/bin/isphr-batch run /cluster/results/slurm_sweep/experiment.yaml --out /cluster/results/slurm_sweep --shard \"$SLURM_ARRAY_TASK_ID/5\" --jobs \"${SLURM_CPUS_PER_TASK:-1}\"\n",
    ] {
        assert!(a.contains(want), "array script lacks `{want}`:\n{a}");
    }
    assert!(!a.contains("--retry-failed"));
    // every #SBATCH line comes before the first command (sbatch stops reading at it)
    let first_cmd = a.lines().position(|l| !l.is_empty() && !l.starts_with('#')).unwrap();
    assert!(a.lines().skip(first_cmd).all(|l| !l.starts_with("#SBATCH")));
    let m = slurm::render_merge_script(&sweep_for(dir, (0..5).collect()), &o);
    for want in [
        "#SBATCH --output=/cluster/results/slurm_sweep/slurm/%j_merge.out\n",
        "#SBATCH --time=00:30:00\n",
        "set -eu\n/opt/isphr/bin/isphr-batch merge /cluster/results/slurm_sweep\n/opt/isphr/bin/isphr-batch plot /cluster/results/slurm_sweep\n",
    ] {
        assert!(m.contains(want), "merge script lacks `{want}`:\n{m}");
    }
    // a resubmission of two shards that reruns their failures
    let o = SlurmOptions { retry_failed: true, ..Default::default() };
    let a = slurm::render_array_script(&sweep_for(dir, vec![2, 4]), &o);
    assert!(
        a.contains("#SBATCH --array=2,4\n") && a.contains("/5\" --jobs") && a.contains(" --retry-failed\n")
    );
    assert_eq!(MergeAfter::Ok.dependency("17"), "afterok:17");
    assert_eq!(MergeAfter::Any.dependency("17"), "afterany:17");
    // what cannot go into an #SBATCH line is refused
    let bad = sweep_for(Path::new("/results/with space"), vec![0]);
    assert!(slurm::validate(&bad, &SlurmOptions::default()).is_err());
    let bad_time = SlurmOptions { time: Some("1 hour".into()), ..Default::default() };
    assert!(slurm::validate(&sweep_for(dir, vec![0]), &bad_time).is_err());
}

#[test]
fn a_shard_cleans_only_its_own_leftovers() {
    let dir = Scratch::new("leftovers");
    let e = parse(&SWEEP.replace("0.3", "0.003"));
    let out = dir.0.join("res");
    let jobs = out.join("jobs");
    // shard 1 of 5 owns job 1; a half-written directory of job 2 belongs to a shard in flight
    let mine = jobs.join(format!(".tmp-{}-othernode-999", e.jobs[1].id));
    let theirs = jobs.join(format!(".tmp-{}-othernode-998", e.jobs[2].id));
    fs::create_dir_all(&mine).unwrap();
    fs::create_dir_all(&theirs).unwrap();
    let opts = runner::SweepOptions {
        out: out.clone(),
        threads: 1,
        force: false,
        retry_failed: false,
        quiet: true,
        shard: Some((1, 5)),
    };
    let rep = runner::run_sweep(&e, &opts).unwrap();
    assert_eq!((rep.planned, rep.ran_ok), (1, 1));
    assert!(!mine.exists(), "the shard's own leftover stays");
    assert!(theirs.exists(), "a shard removed another shard's directory in flight");
    assert!(out.join("manifest.shard-1-of-5.json").exists() && !out.join("summary.parquet").exists());
}

/// Columns that measure the run (time, speed, threads) rather than its result.
const RUN_COLUMNS: [&str; 9] = [
    "wall_s",
    "cpu_s",
    "mipps",
    "neighbour_pairs_per_s_millions",
    "t_neighbours",
    "t_assembly",
    "t_solve",
    "t_rest",
    "threads",
];

/// The summaries have the same columns, ids, statuses, reasons, parameters and metrics.
fn assert_same_summary(local: &Path, other: &Path) {
    let a = store::read_parquet(&local.join("summary.parquet")).unwrap();
    let b = store::read_parquet(&other.join("summary.parquet")).unwrap();
    let names = |df: &polars::prelude::DataFrame| -> Vec<String> {
        df.get_column_names().iter().map(|s| s.to_string()).collect()
    };
    assert_eq!(names(&a), names(&b), "different columns");
    assert_eq!(a.height(), b.height(), "different row counts");
    let mut compared = 0;
    for name in names(&a) {
        if RUN_COLUMNS.contains(&name.as_str()) {
            continue;
        }
        let (ca, cb) = (a.column(&name).unwrap(), b.column(&name).unwrap());
        assert!(ca.equals_missing(cb), "column `{name}` differs:\nlocal {ca:?}\nother {cb:?}");
        compared += 1;
    }
    assert!(compared > 20, "only {compared} columns compared");
    for must in ["id", "status", "reason", "steps", "front_error_martin_moyce"] {
        assert!(names(&a).iter().any(|n| n == must), "no `{must}` column");
    }
}

fn run_ok(cmd: &mut Command) -> Output {
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{cmd:?}: {}\n{}", o.status, String::from_utf8_lossy(&o.stderr));
    o
}

#[test]
fn the_array_script_run_task_by_task_gives_the_local_summary() {
    // what SLURM does, by hand: every task of array.sbatch with its SLURM_ARRAY_TASK_ID, then
    // merge.sbatch; the result must be the local run's
    let dir = Scratch::new("byhand");
    let file = dir.0.join("exp.yaml");
    fs::write(&file, SWEEP).unwrap();
    let local = dir.0.join("local");
    let o =
        Command::new(bin()).arg("run").arg(&file).arg("--out").arg(&local).arg("--quiet").output().unwrap();
    assert_eq!(o.status.code(), Some(1), "one job diverges: {}", String::from_utf8_lossy(&o.stderr));
    let cl = dir.0.join("cluster");
    let o =
        run_ok(Command::new(bin()).arg("slurm").arg(&file).arg("--out").arg(&cl).arg("--shards").arg("4"));
    let printed = String::from_utf8_lossy(&o.stdout);
    assert!(printed.contains("sbatch --parsable") && printed.contains("--dependency=afterok:"), "{printed}");
    let script = fs::read_to_string(cl.join("slurm/array.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0-3\n"), "{script}");
    // outside SLURM the script refuses to run
    let o = Command::new("bash")
        .arg(cl.join("slurm/array.sbatch"))
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    for i in 0..4 {
        let o = Command::new("bash")
            .arg(cl.join("slurm/array.sbatch"))
            .env("SLURM_ARRAY_TASK_ID", i.to_string())
            .env("SLURM_CPUS_PER_TASK", "1")
            .output()
            .unwrap();
        // shard 3 of 4 holds job 3, the diverging one
        let want = if i == FAILING { 1 } else { 0 };
        assert_eq!(o.status.code(), Some(want), "task {i}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(!cl.join("summary.parquet").exists(), "a shard wrote the summary");
    }
    run_ok(Command::new("bash").arg(cl.join("slurm/merge.sbatch")));
    assert_same_summary(&local, &cl);
    assert!(cl.join("figures/snapshot_t0.3.png").exists());
}

// ---------------------------------------------------------------- a real single-node SLURM

/// Say why the SLURM test does not run. Written to the stderr handle itself, which the test
/// harness does not capture, so it shows in `cargo test` output.
fn skip(why: &str) {
    if std::env::var("ISPHR_REQUIRE_SLURM").is_ok_and(|v| v == "1") {
        panic!("ISPHR_REQUIRE_SLURM=1 but the SLURM test cannot run: {why}");
    }
    let _ = writeln!(std::io::stderr(), "\nSKIPPED slurm_array_*: {why}\n");
}

fn find_program(name: &str) -> Option<PathBuf> {
    let path = std::env::var("PATH").unwrap_or_default();
    let found = path
        .split(':')
        .chain(["/usr/sbin", "/usr/bin", "/sbin", "/bin"])
        .map(|d| Path::new(d).join(name))
        .find(|p| p.is_file());
    found
}

fn pid_alive(pid: i32) -> bool {
    // a killed daemon can linger as a zombie until init reaps it: that counts as gone
    match fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => stat.rsplit(')').next().is_some_and(|rest| !rest.trim_start().starts_with('Z')),
        Err(_) => false,
    }
}

fn read_pid(file: &Path) -> Option<i32> {
    fs::read_to_string(file).ok()?.trim().parse().ok()
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// A running single-node SLURM with its own configuration, ports and state in a scratch
/// directory. Dropping it stops the daemons it started, by PID, then removes the directory.
struct Slurm {
    dir: PathBuf,
    conf: PathBuf,
    /// (name, pid file) of the daemons this test started, in stopping order.
    started: Vec<(&'static str, PathBuf)>,
    programs: BTreeMap<&'static str, PathBuf>,
}

impl Slurm {
    /// Start munged (unless one runs), slurmctld and slurmd; wait for the node to be idle.
    fn start() -> Result<Slurm, String> {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            return Err("needs root to start munged, slurmctld and slurmd".into());
        }
        let mut programs = BTreeMap::new();
        for name in ["munged", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo", "scontrol", "runuser"] {
            match find_program(name) {
                Some(p) => programs.insert(name, p),
                None => {
                    return Err(format!(
                        "`{name}` not found: SLURM is not installed (apt-get install slurmctld slurmd slurm-client munge)"
                    ))
                }
            };
        }
        let dir = std::env::temp_dir().join(format!("isphr-slurmd-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        for d in ["log", "spool/slurmd", "spool/slurmctld"] {
            fs::create_dir_all(dir.join(d)).map_err(|e| e.to_string())?;
        }
        let conf = dir.join("slurm.conf");
        let mut slurm = Slurm { dir: dir.clone(), conf: conf.clone(), started: Vec::new(), programs };
        // the node line from `slurmd -C` (CPUs alone would leave RealMemory at 1 MB)
        let o = Command::new(&slurm.programs["slurmd"]).arg("-C").output().map_err(|e| e.to_string())?;
        let first = String::from_utf8_lossy(&o.stdout).lines().next().unwrap_or("").to_string();
        let node = first.split_once(' ').map(|(_, rest)| rest.to_string()).unwrap_or_default();
        if !o.status.success() || !node.contains("CPUs=") {
            return Err(format!("`slurmd -C` printed no node line: {first}"));
        }
        let s = dir.display();
        // own ports, so that a SLURM already on this machine is left alone
        let (ctld_port, d_port) = (free_port(), free_port());
        let text = format!(
            "ClusterName=ci\nSlurmctldHost=localhost\nSlurmctldPort={ctld_port}\nSlurmdPort={d_port}\n\
             SlurmUser=root\nSlurmdUser=root\nAuthType=auth/munge\nCredType=cred/munge\nMpiDefault=none\n\
             ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nJobAcctGatherType=jobacct_gather/none\n\
             AccountingStorageType=accounting_storage/none\nJobCompType=jobcomp/filetxt\n\
             JobCompLoc={s}/log/jobcomp.txt\nSchedulerType=sched/backfill\n\
             SchedulerParameters=batch_sched_delay=0,sched_min_interval=0,bf_interval=1\n\
             SelectType=select/cons_tres\nSelectTypeParameters=CR_Core\nReturnToService=2\nMailProg=/bin/true\n\
             DependencyParameters=kill_invalid_depend\nSlurmctldPidFile={s}/slurmctld.pid\n\
             SlurmdPidFile={s}/slurmd.pid\nSlurmdSpoolDir={s}/spool/slurmd\nStateSaveLocation={s}/spool/slurmctld\n\
             SlurmctldLogFile={s}/log/slurmctld.log\nSlurmdLogFile={s}/log/slurmd.log\n\
             NodeName=localhost {node} State=UNKNOWN\nPartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n"
        );
        fs::write(&conf, text).map_err(|e| e.to_string())?;
        // munged: reuse one that runs, else start it as the munge user
        let munge_pid = Path::new("/run/munge/munged.pid");
        if !read_pid(munge_pid).is_some_and(pid_alive) {
            let ok = Command::new("install")
                .args(["-d", "-o", "munge", "-g", "munge", "-m", "0755", "/run/munge"])
                .status()
                .is_ok_and(|s| s.success());
            let o = Command::new(&slurm.programs["runuser"])
                .args(["-u", "munge", "--"])
                .arg(&slurm.programs["munged"])
                .output()
                .map_err(|e| e.to_string())?;
            if !ok || !o.status.success() {
                return Err(format!("munged did not start: {}", String::from_utf8_lossy(&o.stderr).trim()));
            }
            slurm.started.push(("munged", munge_pid.to_path_buf()));
        }
        slurm.daemon("slurmctld", &[], "slurmctld.pid")?;
        slurm.daemon("slurmd", &["-N", "localhost"], "slurmd.pid")?;
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let o = slurm.cmd("sinfo").args(["-h", "-n", "localhost", "-o", "%t"]).output();
            let state = o.map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string()).unwrap_or_default();
            if state == "idle" {
                return Ok(slurm);
            }
            if Instant::now() > deadline {
                return Err(format!("the node is `{state}`, not idle, after 30 s; {}", slurm.log_tail()));
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    fn daemon(&mut self, name: &'static str, args: &[&str], pid_file: &str) -> Result<(), String> {
        let o = self.cmd(name).args(args).output().map_err(|e| e.to_string())?;
        if !o.status.success() {
            return Err(format!(
                "{name} did not start: {}; {}",
                String::from_utf8_lossy(&o.stderr),
                self.log_tail()
            ));
        }
        let pid_file = self.dir.join(pid_file);
        let deadline = Instant::now() + Duration::from_secs(10);
        while read_pid(&pid_file).is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(50));
        }
        self.started.push((name, pid_file));
        Ok(())
    }

    fn log_tail(&self) -> String {
        let mut s = String::new();
        for f in ["slurmctld.log", "slurmd.log"] {
            let text = fs::read_to_string(self.dir.join("log").join(f)).unwrap_or_default();
            let lines: Vec<&str> = text.lines().collect();
            s.push_str(&format!("{f}: {}\n", lines[lines.len().saturating_sub(5)..].join("\n  ")));
        }
        s
    }

    /// A SLURM command (or any program) with SLURM_CONF pointing at this cluster.
    fn cmd(&self, name: &str) -> Command {
        let mut c = Command::new(self.programs.get(name).map(|p| p.as_os_str()).unwrap_or(name.as_ref()));
        c.env("SLURM_CONF", &self.conf);
        c
    }

    /// Wait until none of these jobs is in the queue; false on timeout.
    fn wait_gone(&self, ids: &[&str], timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        let list = ids.join(",");
        while Instant::now() < deadline {
            let o = self.cmd("squeue").args(["-h", "-o", "%i %T", "-j", &list]).output().unwrap();
            // an error means the ids are unknown: purged, hence done
            if !o.status.success() || o.stdout.iter().all(|b| b.is_ascii_whitespace()) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(300));
        }
        false
    }

    /// The job completion records: one map of `Key=Value` fields per line.
    fn jobcomp(&self) -> Vec<BTreeMap<String, String>> {
        let text = fs::read_to_string(self.dir.join("log/jobcomp.txt")).unwrap_or_default();
        text.lines()
            .map(|l| {
                l.split_whitespace()
                    .filter_map(|f| f.split_once('='))
                    .map(|(k, v)| (k.to_string(), v.to_string()))
                    .collect()
            })
            .collect()
    }
}

impl Drop for Slurm {
    fn drop(&mut self) {
        for (name, pid_file) in self.started.iter().rev() {
            let Some(pid) = read_pid(pid_file) else {
                let _ =
                    writeln!(std::io::stderr(), "slurm test: no pid in {} for {name}", pid_file.display());
                continue;
            };
            // SAFETY: kill with a pid we read from the daemon's own pid file.
            unsafe { libc::kill(pid, libc::SIGTERM) };
            let deadline = Instant::now() + Duration::from_secs(10);
            while pid_alive(pid) && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(50));
            }
            if pid_alive(pid) {
                // SAFETY: as above.
                unsafe { libc::kill(pid, libc::SIGKILL) };
            }
        }
        let _ = fs::remove_dir_all(&self.dir);
    }
}

fn job_ids(stdout: &[u8]) -> (String, String) {
    let text = String::from_utf8_lossy(stdout);
    let find = |what: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(what))
            .map(|s| s.trim().to_string())
            .unwrap_or_else(|| panic!("no `{what}` line in: {text}"))
    };
    (find("array job "), find("merge job "))
}

fn mtime(p: &Path) -> SystemTime {
    fs::metadata(p).unwrap().modified().unwrap()
}

#[test]
fn slurm_array_matches_a_local_run_and_resubmits_a_failed_shard() {
    let t0 = Instant::now();
    let dir = Scratch::new("real");
    let file = dir.0.join("exp.yaml");
    fs::write(&file, SWEEP).unwrap();
    let slurm = match Slurm::start() {
        Ok(s) => s,
        Err(why) => return skip(&why),
    };
    // a copy of the binary: the scripts name its absolute path, and a rebuild of the shared
    // target directory while the array runs must not swap it
    let exe = dir.0.join("isphr-batch");
    fs::copy(bin(), &exe).unwrap();
    eprintln!("SLURM idle after {:.1} s", t0.elapsed().as_secs_f64());
    let e = spec::load(&file).unwrap();
    let cl = dir.0.join("cluster");

    // 1. the whole sweep: 5 shards, at most 2 at once, and the merge job after ok
    let o = run_ok(
        slurm
            .cmd(exe.to_str().unwrap())
            .args(["slurm", file.to_str().unwrap(), "--out", cl.to_str().unwrap()])
            .args(["--array-max", "2", "--time", "00:05:00", "--cpus-per-task", "1", "--submit"]),
    );
    let (array, merge) = job_ids(&o.stdout);
    let script = fs::read_to_string(cl.join("slurm/array.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0-4%2\n"), "{script}");
    assert!(script.contains(&format!("exec {} run ", exe.display())), "{script}");
    // meanwhile, the local run of the same experiment
    let local = dir.0.join("local");
    let local_run = Command::new(&exe)
        .args(["run", file.to_str().unwrap(), "--out", local.to_str().unwrap(), "--quiet"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(
        slurm.wait_gone(&[&array, &merge], Duration::from_secs(60)),
        "array {array} still queued after 60 s"
    );
    eprintln!("array {array} and merge {merge} done after {:.1} s", t0.elapsed().as_secs_f64());

    // the failed shard is visible to SLURM: its task FAILED with exit 1, the others COMPLETED,
    // and the merge job was cancelled (afterok never satisfied) instead of running
    let comp = slurm.jobcomp();
    let tasks: BTreeMap<usize, (String, String)> = comp
        .iter()
        .filter(|r| r.get("ArrayJobId") == Some(&array))
        .map(|r| (r["ArrayTaskId"].parse().unwrap(), (r["JobState"].clone(), r["ExitCode"].clone())))
        .collect();
    assert_eq!(tasks.len(), 5, "{tasks:?}");
    for (i, (state, code)) in &tasks {
        if *i == FAILING {
            assert_eq!((state.as_str(), code.as_str()), ("FAILED", "1:0"), "task {i}");
        } else {
            assert_eq!((state.as_str(), code.as_str()), ("COMPLETED", "0:0"), "task {i}");
        }
    }
    let m = comp.iter().find(|r| r.get("JobId") == Some(&merge)).expect("the merge job has a record");
    assert_eq!(m["JobState"], "CANCELLED", "{m:?}");
    assert!(!cl.join("summary.parquet").exists(), "the merge ran although a shard failed");
    let failed = store::read_job(&cl, &e.jobs[FAILING].id).unwrap();
    assert!(failed.status == "failed" && failed.reason.contains("diverged"), "{failed:?}");
    let log = fs::read_to_string(cl.join(format!("slurm/{array}_{FAILING}.out"))).unwrap();
    assert!(log.contains(&format!("failed: {}", e.jobs[FAILING].id)), "{log}");
    let o = run_ok(Command::new(&exe).arg("status").arg(&cl));
    assert!(String::from_utf8_lossy(&o.stdout).contains("4 done, 1 failed, 0 pending of 5 jobs"));
    let before: Vec<SystemTime> =
        e.jobs.iter().map(|j| mtime(&store::job_dir(&cl, &j.id).join("job.json"))).collect();

    // 2. resubmit the failed shard alone, rerunning its failure, and merge whatever the outcome
    let o = run_ok(
        slurm
            .cmd(exe.to_str().unwrap())
            .args(["slurm", file.to_str().unwrap(), "--out", cl.to_str().unwrap()])
            .args(["--array-max", "2", "--only-shards", "failed", "--retry-failed", "--merge-after", "any"])
            .arg("--submit"),
    );
    let (array2, merge2) = job_ids(&o.stdout);
    let script = fs::read_to_string(cl.join("slurm/array.sbatch")).unwrap();
    assert!(script.contains(&format!("#SBATCH --array={FAILING}\n")) && script.contains("--retry-failed"));
    assert!(slurm.wait_gone(&[&array2, &merge2], Duration::from_secs(40)), "resubmission still queued");
    eprintln!("resubmission {array2} + merge {merge2} done after {:.1} s", t0.elapsed().as_secs_f64());
    let comp = slurm.jobcomp();
    let again: Vec<&BTreeMap<String, String>> =
        comp.iter().filter(|r| r.get("ArrayJobId") == Some(&array2)).collect();
    assert_eq!(again.len(), 1, "only the failed shard runs again: {again:?}");
    assert_eq!(again[0]["ArrayTaskId"], FAILING.to_string());
    assert_eq!(again[0]["JobState"], "FAILED", "the physics still diverges");
    let m = comp.iter().find(|r| r.get("JobId") == Some(&merge2)).expect("the merge job has a record");
    assert_eq!(m["JobState"], "COMPLETED", "{m:?}");
    for (j, t) in e.jobs.iter().zip(&before) {
        let now = mtime(&store::job_dir(&cl, &j.id).join("job.json"));
        if j.index == FAILING {
            assert!(now > *t, "the failed job was not rerun");
        } else {
            assert_eq!(now, *t, "{} (shard {}) was rerun", j.id, j.index);
        }
    }

    // 3. the summary SLURM's merge job wrote is the local run's: ids, statuses, reasons,
    // parameters, steps and metrics; and the figures are there
    let lo = local_run.wait_with_output().unwrap();
    assert_eq!(lo.status.code(), Some(1), "{}", String::from_utf8_lossy(&lo.stderr));
    assert_same_summary(&local, &cl);
    for f in fs::read_dir(local.join("figures")).unwrap() {
        let name = f.unwrap().file_name();
        assert!(cl.join("figures").join(&name).exists(), "{name:?} not drawn by the merge job");
    }
    let merge_log = fs::read_to_string(cl.join(format!("slurm/{merge2}_merge.out"))).unwrap();
    assert!(merge_log.contains("summary of 5 of 5 jobs"), "{merge_log}");
    drop(slurm);
    eprintln!("SLURM test took {:.1} s", t0.elapsed().as_secs_f64());
}
