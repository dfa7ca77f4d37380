//! The sweep runner end to end: expansion, ids, bad input, atomic writes, kill and resume,
//! failure isolation, Parquet round trip, and re-plotting without a solver (issue 3).

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use isphr::core::probes::Series;
use isphr::experiment::spec::{self, Experiment};
use isphr::experiment::{figures, runner, store};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_isphr-batch")
}

/// A scratch directory under the system temp dir, removed when dropped (also when the test fails), so
/// repeated test runs leave nothing behind.
struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = PathBuf;
    fn deref(&self) -> &PathBuf {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

fn scratch(name: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!("isphr-test-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    Scratch(d)
}

fn parse(text: &str) -> Experiment {
    spec::parse(text, "test.yaml").unwrap_or_else(|e| panic!("{e}"))
}

fn parse_err(text: &str) -> String {
    match spec::parse(text, "bad.yaml") {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    }
}

const SMALL: &str = "name: small
case: {name: dam_break, params: {particles: 200}}
methods: [wcsph]
t_end: 0.05
";

#[test]
fn expansion_takes_the_product_and_zips() {
    let e = parse(&format!("{SMALL}axes:\n  particles: [200, 800]\n  xsph_eps: [0.0, 0.01, 0.02]\n"));
    assert_eq!(e.jobs.len(), 6);
    let e = parse(&format!(
        "{SMALL}axes:\n  particles: [200, 800]\n  dt: [0.0004, 0.0002]\n  xsph_eps: [0.0, 0.01]\nzip: [[particles, dt]]\n"
    ));
    assert_eq!(e.jobs.len(), 4, "zip pairs particles with dt, times 2 xsph values");
    let pairs: Vec<(u64, f64)> = e
        .jobs
        .iter()
        .map(|j| (j.case_params.get("particles").unwrap().as_u64().unwrap(), j.dt_tilde))
        .collect();
    assert!(pairs.contains(&(200, 0.0004)) && pairs.contains(&(800, 0.0002)));
    assert!(!pairs.contains(&(200, 0.0002)));
    // the method's own dt when dt is not swept (docs/method.md §11)
    assert_eq!(parse(SMALL).jobs[0].dt_tilde, 0.000313);
    // a method entry's dt overrides the default
    let e = parse("name: x\ncase: {name: dam_break, params: {particles: 200}}\nmethods: [{name: wcsph, dt: 0.0002}]\nt_end: 0.05\n");
    assert_eq!(e.jobs[0].dt_tilde, 0.0002);
    // indices follow the canonical order
    assert!(e.jobs.iter().enumerate().all(|(k, j)| j.index == k));
}

#[test]
fn a_method_parameter_axis_multiplies_only_the_methods_that_have_it() {
    // xsph_eps is a WCSPH parameter; the dam-break case has no such key, so it must not
    // reach the case, and the jobs carry it in their method parameters
    let e = parse(&format!("{SMALL}axes:\n  xsph_eps: [0.0, 0.02]\n"));
    assert_eq!(e.jobs.len(), 2);
    for j in &e.jobs {
        assert!(j.method_params.contains_key("xsph_eps"));
        assert!(!j.case_params.contains_key("xsph_eps"));
    }
}

#[test]
fn ids_depend_on_resolved_parameters_not_on_the_text() {
    let a = parse(&format!("{SMALL}axes:\n  particles: [200, 800]\n  xsph_eps: [0.0, 0.02]\n"));
    // keys reordered, axes reordered, a default written out, an integer written as a float
    let b = parse(
        "t_end: 0.05\nmethods: [wcsph]\naxes:\n  xsph_eps: [0.02, 0.0]\n  particles: [800, 200]\nname: renamed\ncase:\n  params: {particles: 200, rho0: 1000, top_wall: true}\n  name: dam_break\n",
    );
    let mut ia: Vec<&String> = a.jobs.iter().map(|j| &j.id).collect();
    let mut ib: Vec<&String> = b.jobs.iter().map(|j| &j.id).collect();
    ia.sort();
    ib.sort();
    assert_eq!(ia, ib);
    // adding a value adds a job and leaves the others alone
    let c = parse(&format!("{SMALL}axes:\n  particles: [200, 800, 1800]\n  xsph_eps: [0.0, 0.02]\n"));
    assert_eq!(c.jobs.len(), 6);
    for id in ia {
        assert!(c.jobs.iter().any(|j| &j.id == id));
    }
    // a changed parameter changes the id
    let d = parse(&format!("{SMALL}axes:\n  particles: [200, 800]\n  xsph_eps: [0.0, 0.03]\n"));
    assert_eq!(d.jobs.iter().filter(|j| a.jobs.iter().any(|k| k.id == j.id)).count(), 2);
}

#[test]
fn bad_input_is_located_and_explained() {
    // each: (text, expected fragments)
    let cases: Vec<(String, Vec<&str>)> = vec![
        (format!("{SMALL}axis:\n  particles: [200]\n"), vec!["bad.yaml:5:1", "unknown key `axis`", "did you mean `axes`"]),
        (format!("{SMALL}axes:\n  partcles: [200]\n"), vec!["bad.yaml:6:3", "axes.partcles", "did you mean `particles`"]),
        (
            "name: x\ncase: {name: dam_break, params: {particles: 200, top_wal: true}}\nmethods: [wcsph]\nt_end: 1\n".into(),
            vec!["bad.yaml:2:", "case.params", "unknown key `top_wal`", "did you mean `top_wall`"],
        ),
        (SMALL.replace("t_end: 0.05", "t_end: soon"), vec!["bad.yaml:4:8", "t_end", "invalid type"]),
        (SMALL.replace("t_end: 0.05\n", ""), vec!["bad.yaml", "missing field `t_end`"]),
        (format!("{SMALL}axes:\n  particles: []\n"), vec!["bad.yaml:6:14", "axes.particles", "at least one value"]),
        (format!("{SMALL}axes:\n  dt: [0.001, -0.002]\n"), vec!["bad.yaml:6:15", "axes.dt[1]", "must be positive"]),
        (SMALL.replace("t_end: 0.05", "t_end: 0"), vec!["bad.yaml:4:8", "t_end", "must be positive"]),
        (
            format!("{SMALL}axes:\n  particles: [200, 1000]\n"),
            vec!["bad.yaml:6:20", "axes.particles[1]", "1000 particles give no integer lattice", "nearest: 968, 1058"],
        ),
        (SMALL.replace("[wcsph]", "[wcpsh]"), vec!["bad.yaml:3:11", "methods[0]", "unknown method `wcpsh`", "did you mean `wcsph`"]),
        (SMALL.replace("name: dam_break", "name: dambreak"), vec!["bad.yaml:2:14", "case.name", "unknown case `dambreak`", "did you mean `dam_break`"]),
        (
            format!("{SMALL}axes:\n  particles: [200, 800]\n  dt: [0.001]\nzip: [[particles, dt]]\n"),
            vec!["bad.yaml:8:", "zip[0][1]", "equal lengths"],
        ),
    ];
    for (text, want) in cases {
        let msg = parse_err(&text);
        for w in want {
            assert!(msg.contains(w), "message `{msg}` lacks `{w}` for:\n{text}");
        }
    }
}

#[test]
fn bad_input_runs_nothing_and_exits_2() {
    let dir = scratch("bad");
    let file = dir.join("bad.yaml");
    fs::write(&file, SMALL.replace("t_end: 0.05", "t_end: -1")).unwrap();
    let out = Command::new(bin()).arg("run").arg(&file).arg("--out").arg(dir.join("res")).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("isphr-batch: ") && err.contains("bad.yaml:4:8: t_end: must be positive"),
        "{err}"
    );
    assert!(!dir.join("res").exists(), "nothing may be written for bad input");
}

#[test]
fn series_parquet_round_trip() {
    let dir = scratch("parquet");
    let s = Series {
        names: vec!["a".into(), "b_over_c".into()],
        step: vec![0, 10, 20],
        t_tilde: vec![0.0, 0.1, 0.2],
        values: vec![vec![1.0, 2.5, -3.0], vec![f64::NAN, 1e-300, 7.0]],
    };
    let mut df = store::series_frame(&s).unwrap();
    let f = fs::File::create(dir.join("series.parquet")).unwrap();
    polars_io::parquet::write::ParquetWriter::new(f).finish(&mut df).unwrap();
    let back = store::read_series(&dir).unwrap();
    assert_eq!(back.names, s.names);
    assert_eq!(back.step, s.step);
    assert_eq!(back.t_tilde, s.t_tilde);
    assert_eq!(back.values[0], s.values[0]);
    assert!(back.values[1][0].is_nan() && back.values[1][1..] == s.values[1][1..]);
}

/// Options of a quiet sweep into `out` on `threads` threads, nothing forced.
fn quiet_opts(out: &Path, threads: usize) -> runner::SweepOptions {
    runner::SweepOptions {
        out: out.to_path_buf(),
        threads,
        force: false,
        retry_failed: false,
        quiet: true,
        shard: None,
    }
}

fn write_exp(dir: &Path, text: &str) -> PathBuf {
    let f = dir.join("exp.yaml");
    fs::write(&f, text).unwrap();
    f
}

fn summary_ids(out: &Path) -> Vec<(String, String)> {
    let df = store::read_parquet(&out.join("summary.parquet")).unwrap();
    let ids = df.column("id").unwrap().str().unwrap().no_null_iter().map(String::from).collect::<Vec<_>>();
    let st = df.column("status").unwrap().str().unwrap().no_null_iter().map(String::from).collect::<Vec<_>>();
    ids.into_iter().zip(st).collect()
}

#[test]
fn a_failing_job_is_recorded_and_the_sweep_goes_on() {
    let dir = scratch("fail");
    // dt~ = 0.02 is 60 times the WCSPH step (CFL ≈ 3): it diverges within a few steps
    let file = write_exp(
        &dir,
        &format!("{}axes:\n  dt: [0.0003, 0.02]\n", SMALL.replace("t_end: 0.05", "t_end: 0.2")),
    );
    let out = dir.join("res");
    let o = Command::new(bin()).arg(&file).arg("--out").arg(&out).arg("--quiet").output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("failed: wcsph-") && err.contains("diverged"), "{err}");
    let rows = summary_ids(&out);
    assert_eq!(rows.len(), 2);
    assert_eq!(rows.iter().filter(|r| r.1 == "ok").count(), 1);
    let df = store::read_parquet(&out.join("summary.parquet")).unwrap();
    let reasons: Vec<String> =
        df.column("reason").unwrap().str().unwrap().no_null_iter().map(String::from).collect();
    assert!(reasons.iter().any(|r| r.contains("diverged") && r.contains("step")), "{reasons:?}");
    // a plain rerun keeps the failure and runs nothing; --retry-failed runs it again
    let o = Command::new(bin()).arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("0 jobs to run, 2 already done"));
    let o = Command::new(bin()).arg(&file).arg("--out").arg(&out).arg("--retry-failed").output().unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("1 jobs to run, 1 already done"));
}

#[test]
fn interrupted_writes_leave_nothing_half_written_and_are_cleaned() {
    let dir = scratch("atomic");
    let e = parse(SMALL);
    let out = dir.join("res");
    // a crash between writing and renaming leaves only a hidden temporary directory
    fs::create_dir_all(out.join("jobs").join(format!(".tmp-{}-999", e.jobs[0].id))).unwrap();
    fs::write(out.join("jobs").join(format!(".tmp-{}-999", e.jobs[0].id)).join("job.json"), "{trunc")
        .unwrap();
    assert!(runner::needs_run(&out, &e.jobs[0], false, false), "a temporary directory is not a result");
    let opts = quiet_opts(&out, 1);
    let rep = runner::run_sweep(&e, &opts).unwrap();
    assert_eq!(rep.ran_ok, 1);
    let names: Vec<String> = fs::read_dir(out.join("jobs"))
        .unwrap()
        .map(|d| d.unwrap().file_name().to_string_lossy().into())
        .collect();
    assert_eq!(names, vec![e.jobs[0].id.clone()], "leftovers removed, one complete job directory");
    assert!(store::job_is_valid_ok(&out, &e.jobs[0].id));
    // a corrupt table makes the job invalid, and it is rerun
    fs::write(store::job_dir(&out, &e.jobs[0].id).join("series.parquet"), b"PAR1garbage").unwrap();
    assert!(!store::job_is_valid_ok(&out, &e.jobs[0].id));
    let rep = runner::run_sweep(&e, &opts).unwrap();
    assert_eq!((rep.ran_ok, rep.skipped), (1, 0));
    assert!(store::job_is_valid_ok(&out, &e.jobs[0].id));
}

#[test]
fn killed_sweep_resumes_where_it_stopped() {
    let dir = scratch("kill");
    // six short jobs run one at a time, so the kill lands between or inside jobs
    let file = write_exp(
        &dir,
        "name: kill\ncase: {name: dam_break, params: {particles: 800}}\nmethods: [wcsph]\naxes:\n  xsph_eps: [0.0, 0.002, 0.004, 0.006, 0.008, 0.01]\nt_end: 0.3\n",
    );
    let out = dir.join("res");
    let mut child = Command::new(bin())
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .arg("--jobs")
        .arg("1")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let done = |out: &Path| -> usize {
        fs::read_dir(out.join("jobs"))
            .map(|rd| rd.flatten().filter(|d| !d.file_name().to_string_lossy().starts_with('.')).count())
            .unwrap_or(0)
    };
    let start = Instant::now();
    while done(&out) < 2 && start.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(20));
    }
    eprintln!("killing after {} jobs at {:?}", done(&out), start.elapsed());
    assert!(child.try_wait().unwrap().is_none(), "the sweep ended before it could be killed");
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let before = done(&out);
    assert!((2..6).contains(&before), "killed after {before} jobs");
    // every directory that exists is complete and readable
    let e = spec::load(&file).unwrap();
    let finished: Vec<String> =
        e.jobs.iter().filter(|j| store::job_dir(&out, &j.id).exists()).map(|j| j.id.clone()).collect();
    for id in &finished {
        assert!(store::job_is_valid_ok(&out, id), "{id} half-written");
    }
    let mtimes: Vec<_> = finished
        .iter()
        .map(|id| fs::metadata(store::job_dir(&out, id).join("job.json")).unwrap().modified().unwrap())
        .collect();
    let o = Command::new(bin()).arg(&file).arg("--out").arg(&out).arg("--jobs").arg("2").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(&format!("{} jobs to run, {} already done", 6 - before, before)), "{err}");
    // the jobs done before the kill were not rerun
    for (id, t) in finished.iter().zip(mtimes) {
        assert_eq!(fs::metadata(store::job_dir(&out, id).join("job.json")).unwrap().modified().unwrap(), t);
    }
    assert_eq!(summary_ids(&out).iter().filter(|r| r.1 == "ok").count(), 6);
}

#[test]
fn plotting_reads_stored_results_and_runs_no_solver() {
    let dir = scratch("plot");
    let text = format!(
        "{SMALL}axes:\n  particles: [200, 800]\noutputs: {{interval: 0.01, snapshots: [0.05]}}\nfigures:\n  - {{kind: time_history, probe: x_front_over_l}}\n  - {{kind: convergence, metric: front_error_koshizuka_oka}}\n  - {{kind: snapshot, time: 0.05}}\n  - {{kind: time_history, probe: x_front_over_l, y_range: [1.0, 1.5], name: front_zoom}}\n"
    );
    // y_range must be a range
    let err = parse_err(&text.replace("y_range: [1.0, 1.5]", "y_range: [1.5, 1.0]"));
    assert!(err.contains("figures[3].y_range") && err.contains("low < high"), "{err}");
    // to t~ = 0.45 so that the first reference points (T = 0.77, 0.84) are covered
    let e = parse(
        &text
            .replace("t_end: 0.05", "t_end: 0.45")
            .replace("[0.05]", "[0.45]")
            .replace("time: 0.05", "time: 0.45"),
    );
    let out = dir.join("res");
    let opts = quiet_opts(&out, 2);
    runner::run_sweep(&e, &opts).unwrap();
    let runs = runner::SOLVER_RUNS.load(std::sync::atomic::Ordering::SeqCst);
    let records = figures::records_from_summary(&out).unwrap();
    assert_eq!(records.len(), 2);
    let files = figures::render_all(&e.figures, &records, &out).unwrap();
    assert_eq!(runner::SOLVER_RUNS.load(std::sync::atomic::Ordering::SeqCst), runs, "plotting ran a solver");
    assert_eq!(files.len(), 8, "{files:?}");
    for f in &files {
        assert!(fs::metadata(f).unwrap().len() > 1000, "{} is nearly empty", f.display());
    }
    // the binary's `plot` redraws them from the directory alone
    for f in &files {
        fs::remove_file(f).unwrap();
    }
    let o = Command::new(bin()).arg("plot").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in &files {
        assert!(f.exists());
    }
    assert!(String::from_utf8_lossy(&o.stdout).contains(&files[0].display().to_string()));
    // `-q`: the same figures, nothing printed; `merge -q` likewise
    for f in &files {
        fs::remove_file(f).unwrap();
    }
    let o = Command::new(bin()).args(["plot", "-q"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(o.stdout.is_empty(), "{}", String::from_utf8_lossy(&o.stdout));
    for f in &files {
        assert!(f.exists());
    }
    let o = Command::new(bin()).args(["merge", "-q"]).arg(&out).output().unwrap();
    assert!(o.status.success() && o.stdout.is_empty(), "{}", String::from_utf8_lossy(&o.stdout));
    // status lists both jobs as done
    let o = Command::new(bin()).arg("status").arg(&out).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("2 done, 0 failed, 0 pending of 2 jobs"));
}

#[test]
fn the_same_experiment_gives_the_same_numbers() {
    let e = parse(SMALL);
    let a = runner::execute(&e.jobs[0], 1, &|_, _| {});
    let b = runner::execute(&e.jobs[0], 2, &|_, _| {});
    assert_eq!(a.record.status, "ok");
    assert_eq!(a.series, b.series, "1 and 2 threads give identical series");
}

const SLOSH: &str = "name: slosh
case: {name: sloshing_small, params: {particles: 288, duration: 0.2}}
methods: [wcsph]
";

#[test]
fn a_case_with_its_own_duration_sets_the_run_length() {
    let e = parse(SLOSH);
    assert_eq!(e.jobs[0].t_end, 0.2);
    assert_eq!(e.jobs[0].n_steps(), (0.2f64 / 0.000313).round() as u64);
    // the duration is a case parameter, so it is an axis like any other
    let e = parse(&format!("{SLOSH}axes:\n  duration: [0.2, 0.4]\n  omega_ratio: [0.8, 0.5]\n"));
    assert_eq!(e.jobs.len(), 4);
    assert!(e.jobs.iter().any(|j| j.t_end == 0.4));
    // the violent case runs a number of forcing periods: 10 × 1.5 s in t~ = t·sqrt(g/d), d = 0.12 m
    let v = parse("name: v\ncase: {name: sloshing_violent}\nmethods: [wcsph]\n");
    assert!((v.jobs[0].t_end - 15.0 / (0.12f64 / 9.81).sqrt()).abs() < 1e-9);
    for (text, want) in [
        (format!("{SLOSH}t_end: 1.0\n"), vec!["bad.yaml:4:1", "t_end", "sets its own run length"]),
        (
            format!("{SLOSH}outputs: {{snapshots: [0.5]}}\n"),
            vec!["bad.yaml:4:23", "outputs.snapshots[0]", "must lie in [0, t_end = 0.2]"],
        ),
        (SLOSH.replace("duration: 0.2", "duration: -1"), vec!["case.params.duration", "must be positive"]),
        (
            SLOSH.replace("particles: 288", "particles: 1000"),
            vec!["1000 particles give no integer lattice", "nearest: 968, 1058"],
        ),
    ] {
        let msg = parse_err(&text);
        for w in want {
            assert!(msg.contains(w), "message `{msg}` lacks `{w}` for:\n{text}");
        }
    }
}

#[test]
fn a_method_entry_can_take_its_own_values_of_an_axis() {
    let full = parse(
        &format!("{SLOSH}axes:\n  particles: [288, 450, 800]\n")
            .replace("methods: [wcsph]", "methods: [wcsph, {name: isph, params: {alpha: 0.0}}]"),
    );
    assert_eq!(full.jobs.len(), 6);
    let text = format!("{SLOSH}axes:\n  particles: [288, 450, 800]\n").replace(
        "methods: [wcsph]",
        "methods: [{name: wcsph, axes: {particles: [288, 450]}}, {name: isph, params: {alpha: 0.0}}]",
    );
    let part = parse(&text);
    let m: Vec<(&str, u64)> = part
        .jobs
        .iter()
        .map(|j| (j.method.as_str(), j.case_params.get("particles").unwrap().as_u64().unwrap()))
        .collect();
    assert_eq!(m, [("wcsph", 288), ("wcsph", 450), ("isph", 288), ("isph", 450), ("isph", 800)]);
    // the same jobs as in the full matrix, so two experiments can share one results directory
    for j in &part.jobs {
        assert!(full.jobs.iter().any(|k| k.id == j.id), "{} is not in the full matrix", j.id);
    }
    for (text, want) in [
        (
            text.replace("axes: {particles: [288, 450]}", "axes: {partcles: [288]}"),
            vec!["methods[0].axes.partcles", "not an axis of the experiment", "did you mean `particles`"],
        ),
        (text.replace("[288, 450]}", "[]}"), vec!["methods[0].axes.particles", "at least one value"]),
        (
            text.replace("[288, 450]}", "[288, 1000]}"),
            vec!["methods[0].axes.particles[1]", "1000 particles give no integer lattice"],
        ),
        (
            format!("{text}  dt: [0.001, 0.002, 0.003]\nzip: [[particles, dt]]\n"),
            vec!["methods[0].axes.particles", "is zipped"],
        ),
    ] {
        let msg = parse_err(&text);
        for w in want {
            assert!(msg.contains(w), "message `{msg}` lacks `{w}` for:\n{text}");
        }
    }
}

#[test]
fn level_crossing_interpolates_in_log_log_between_the_bracketing_counts() {
    use figures::{level_crossing, Crossing};
    let pts = [(3200usize, 0.01, 1e-4), (288, 0.04, 1e-2), (800, 0.02, 1e-3)];
    // log E = −3.4 lies 0.4 of the way from M = 800 (−3) to M = 3200 (−4):
    // log s = log 0.02 + 0.4 (log 0.01 − log 0.02)
    let want = 0.02f64.log10() + 0.4 * (0.01f64.log10() - 0.02f64.log10());
    match level_crossing(&pts, -3.4) {
        Crossing::Between { m, m_next, log10_x } => {
            assert_eq!((m, m_next), (800, 3200));
            assert!((log10_x - want).abs() < 1e-12, "{log10_x} vs {want}");
        }
        other => panic!("{other:?}"),
    }
    // the first crossing counts, even if the error rises again at a finer M
    let bumpy = [(288, 0.04, 1e-2), (800, 0.02, 1e-4), (3200, 0.01, 1e-2), (7200, 0.005, 1e-5)];
    assert!(matches!(level_crossing(&bumpy, -3.0), Crossing::Between { m: 288, m_next: 800, .. }));
    assert!(matches!(level_crossing(&pts, -1.5), Crossing::AtFirst { m: 288, .. }));
    match level_crossing(&pts, -5.0) {
        Crossing::NotReached { min_log10_metric } => assert!((min_log10_metric + 4.0).abs() < 1e-12),
        other => panic!("{other:?}"),
    }
    assert_eq!(level_crossing(&[(288, 0.04, f64::NAN), (800, 0.02, 0.0)], -3.0), Crossing::NoData);
}

#[test]
fn sloshing_results_carry_the_analytic_column_and_the_headline_table() {
    let dir = scratch("slosh");
    let text = format!(
        "{SLOSH}axes:\n  particles: [288, 450]\noutputs: {{interval: 0.01}}\nfigures:\n  - {{kind: time_history, probe: eta_over_d}}\n  - {{kind: level_crossing, metric: e_r_eta, log10_level: -1.0, x: s, reference: {{wcsph: -1.96, isph_r: -1.62}}, name: headline}}\n"
    );
    let file = dir.join("slosh.yaml");
    fs::write(&file, &text).unwrap();
    let out = dir.join("res");
    let o = Command::new(bin())
        .args(["run", "--quiet", "--jobs", "2"])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let records = figures::records_from_summary(&out).unwrap();
    assert_eq!(records.len(), 2);
    let case = isphr::cases::sloshing::SloshingSmall {
        params: isphr::cases::sloshing::SloshingSmallParams {
            particles: 288,
            duration: 0.2,
            ..Default::default()
        },
    };
    for r in &records {
        assert_eq!(r.status, "ok", "{}", r.reason);
        let e = r.metrics.get("e_r_eta").copied().flatten().expect("E_rη in the summary");
        assert!(e.is_finite() && e >= 0.0);
        let s = store::read_series(&store::job_dir(&out, &r.id)).unwrap();
        assert_eq!(
            s.names,
            [
                "eta_over_d",
                "eta_quarter_over_d",
                "eta_top_over_d",
                "eta_analytic_over_d",
                "eta_quarter_analytic_over_d"
            ]
        );
        // the stored analytic column is the linear solution at the stored times
        let a = s.column("eta_analytic_over_d").unwrap();
        assert_eq!(a, case.analytic_eta_over_d(&s.t_tilde).as_slice());
        assert!(a.iter().any(|v| v.abs() > 1e-6), "the forcing should have started the wave");
    }
    // the headline table: every method with a job or a reference value, the reference printed
    let md = fs::read_to_string(out.join("figures/headline.md")).unwrap();
    assert!(md.contains("| wcsph |") && md.contains("| -1.96 |") && md.contains("| isph_r |"), "{md}");
    assert!(md.contains("already at or below the level at the smallest M = 288"), "{md}");
    let csv = fs::read_to_string(out.join("figures/headline.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    // `plot` prints the table beside the file names
    let o = Command::new(bin()).arg("plot").arg(&out).output().unwrap();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("| method |"));
}

/// The `cpu_table` (Table 1): one row per job, failed ones included with their steps done and the
/// wall time projected to all steps; ratios to the `relative_to` job at the same M and between the
/// reference values, all from the stored job records.
#[test]
fn cpu_table_lists_every_job_with_its_ratios() {
    let dir = scratch("cputable");
    let text = "name: t1
case: {name: dam_break, params: {particles: 200}}
methods: [{name: wcsph, axes: {dt: [0.0003, 0.02]}}, isph]
axes: {dt: [0.002]}
t_end: 0.2
figures:
  - {kind: cpu_table, relative_to: isph, reference: {wcsph: 300, isph: 100}, reference_label: paper, name: t1}
";
    let file = dir.join("t1.yaml");
    fs::write(&file, text).unwrap();
    let out = dir.join("res");
    let o = Command::new(bin()).arg(&file).arg("--out").arg(&out).arg("--quiet").output().unwrap();
    // the dt~ = 0.02 WCSPH job diverges (see `a_failing_job_is_recorded_and_the_sweep_goes_on`)
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let records = figures::records_from_summary(&out).unwrap();
    let csv = fs::read_to_string(out.join("figures/t1.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 3, "{csv}");
    let isph = records.iter().find(|r| r.method == "isph").unwrap();
    let base = isph.wall_s / isph.steps as f64 * isph.n_steps as f64;
    let mut failed = 0;
    for (row, r) in rows.iter().zip({
        let mut rs: Vec<_> = records.iter().collect();
        rs.sort_by_key(|r| r.index);
        rs
    }) {
        assert_eq!((row[0], row[4]), (r.method.as_str(), r.status.as_str()));
        assert_eq!(row[5].parse::<u64>().unwrap(), r.steps);
        assert_eq!(row[6].parse::<u64>().unwrap(), r.n_steps);
        let projected = r.wall_s / r.steps as f64 * r.n_steps as f64;
        let (p, ratio): (f64, f64) = (row[10].parse().unwrap(), row[11].parse().unwrap());
        assert!((p / projected - 1.0).abs() < 1e-12);
        assert!((ratio / (projected / base) - 1.0).abs() < 1e-12);
        let reference_ratio: f64 = row[13].parse().unwrap();
        assert_eq!(reference_ratio, if r.method == "wcsph" { 3.0 } else { 1.0 });
        if r.status != "ok" {
            failed += 1;
            assert!(r.steps < r.n_steps, "a failed job stopped early");
        }
    }
    assert_eq!(failed, 1);
    let md = fs::read_to_string(out.join("figures/t1.md")).unwrap();
    assert!(md.contains("ratio to isph") && md.contains("reference: paper"), "{md}");
    // relative_to must name a method of the experiment
    let err = parse_err(&text.replace("relative_to: isph", "relative_to: isph_r"));
    assert!(err.contains("figures[0].relative_to") && err.contains("isph_r"), "{err}");
}

/// `isphr-batch plan … | head`: a reader that closes the pipe early ends the program quietly with
/// status 0, not with a panic on the broken pipe. The plan has 3000 jobs (about 150 kB of table), more
/// than a pipe buffers, so the write after the close does fail.
#[test]
fn plan_into_a_closed_pipe_ends_quietly() {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let dir = scratch("bigplan");
    let values: Vec<String> = (0..3000).map(|k| format!("{:.6}", 0.001 + k as f64 * 1e-6)).collect();
    let text = format!(
        "name: big\ncase: {{name: dam_break, params: {{particles: 200}}}}\nmethods: [wcsph]\naxes: {{dt: [{}]}}\nt_end: 0.1\n",
        values.join(", ")
    );
    let file = dir.join("big.yaml");
    fs::write(&file, text).unwrap();
    let mut child = Command::new(bin())
        .arg("plan")
        .arg(&file)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut first).unwrap();
    assert!(first.starts_with('#'), "{first}");
    // the reader is dropped here: the pipe is closed
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "status {:?}: {stderr}", out.status);
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// `merge --metrics`: a metric that was lost from (or never written to) a job's record is recomputed from
/// the stored series with no solver run, to the same value the run wrote, and the summary carries it.
#[test]
fn merge_recomputes_metrics_from_the_stored_series() {
    let dir = scratch("remetric");
    let e = parse(&SMALL.replace("t_end: 0.05", "t_end: 0.45"));
    let out = dir.join("res");
    let opts = quiet_opts(&out, 1);
    runner::run_sweep(&e, &opts).unwrap();
    let id = &e.jobs[0].id;
    let written = store::read_job(&out, id).unwrap();
    let key = "front_error_koshizuka_oka";
    let value = written.metrics[key].expect("the run computed the metric");
    // an older build's record: without the metric, and with a stale value of another
    let mut old = written.clone();
    old.metrics.remove(key);
    old.metrics.insert("front_speed_over_sqrt_gh".into(), Some(-1.0));
    let path = store::job_dir(&out, id).join("job.json");
    fs::write(&path, serde_json::to_vec_pretty(&old).unwrap()).unwrap();
    let series_written =
        fs::metadata(store::job_dir(&out, id).join("series.parquet")).unwrap().modified().unwrap();
    // a job of an older plan beside it: recomputed too, reported, and left out of the summary
    let stale = store::job_dir(&out, "wcsph-000000000000");
    copy_dir(&store::job_dir(&out, id), &stale);
    let mut rec = store::read_job(&out, id).unwrap();
    rec.id = "wcsph-000000000000".into();
    fs::write(stale.join("job.json"), serde_json::to_vec_pretty(&rec).unwrap()).unwrap();
    let o = Command::new(bin()).args(["merge", "--metrics"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("metrics recomputed for 2 jobs"));
    assert!(String::from_utf8_lossy(&o.stderr).contains("1 job directories are not in the plan"));
    // no solver ran: the series is the one the run wrote
    let series_now =
        fs::metadata(store::job_dir(&out, id).join("series.parquet")).unwrap().modified().unwrap();
    assert_eq!(series_now, series_written);
    let now = store::read_job(&out, id).unwrap();
    assert_eq!(now.metrics[key], Some(value));
    assert_eq!(now.metrics["front_speed_over_sqrt_gh"], written.metrics["front_speed_over_sqrt_gh"]);
    assert_eq!((now.steps, now.wall_s, &now.status), (written.steps, written.wall_s, &written.status));
    let records = figures::records_from_summary(&out).unwrap();
    assert_eq!(records.len(), 1);
    assert_eq!(records[0].metrics[key], Some(value));
    assert_eq!(store::read_job(&out, "wcsph-000000000000").unwrap().metrics[key], Some(value));
}

fn copy_dir(from: &Path, to: &Path) {
    fs::create_dir_all(to).unwrap();
    for e in fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

/// Ids leave the defaults out, so a parameter added to a method (at a default that keeps the old
/// behaviour) leaves the ids and the stored results of its jobs alone; a default that changed is caught by
/// the stored record's parameters, and the job reruns.
#[test]
fn ids_survive_an_added_default_and_a_changed_default_reruns() {
    let e = parse(SMALL);
    let job = &e.jobs[0];
    // the job as an older build, without `xsph_eps` (at its default here), would have made it
    let mut older = job.clone();
    let key = serde_yaml::Value::from("xsph_eps");
    assert!(older.method_params.remove(&key).is_some());
    assert_eq!(older.canonical(), job.canonical());
    // a value off the default is in the id
    let mut other = job.clone();
    other.method_params.insert(key.clone(), serde_yaml::Value::from(0.125));
    assert_ne!(other.canonical(), job.canonical());

    let dir = scratch("defaults");
    let out = dir.join("res");
    let opts = quiet_opts(&out, 1);
    runner::run_sweep(&e, &opts).unwrap();
    assert!(!runner::needs_run(&out, job, false, false));
    let path = store::job_dir(&out, &job.id).join("job.json");
    let written = store::read_job(&out, &job.id).unwrap();
    // a record from before the parameter existed: still this job's result
    let mut rec = written.clone();
    rec.method_params.remove(&key);
    fs::write(&path, serde_json::to_vec_pretty(&rec).unwrap()).unwrap();
    assert!(runner::record_matches(job, &rec));
    assert!(!runner::needs_run(&out, job, false, false));
    // a record run when the default was another value: stale, rerun, not in the summary
    rec.method_params.insert(key, serde_yaml::Value::from(0.125));
    fs::write(&path, serde_json::to_vec_pretty(&rec).unwrap()).unwrap();
    assert!(!runner::record_matches(job, &rec));
    assert!(runner::needs_run(&out, job, false, false));
    assert!(runner::merge(&e, &out).unwrap().is_empty());
    let o = Command::new(bin()).arg("status").arg(&out).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("stale"), "{}", String::from_utf8_lossy(&o.stdout));
    let rep = runner::run_sweep(&e, &opts).unwrap();
    assert_eq!(rep.skipped, 0);
    assert_eq!(store::read_job(&out, &job.id).unwrap().method_params, written.method_params);
}

/// Results of an older build (its id hashed every parameter, its record without `outputs` and without a
/// parameter added since) are given their job's id in today's plan and not rerun; a stored job that
/// recorded other outputs is not taken for it.
#[test]
fn results_of_an_older_build_are_adopted_not_rerun() {
    let text = format!("{SMALL}outputs: {{interval: 0.01, snapshots: [0.05]}}\n");
    let e = parse(&text);
    let job = &e.jobs[0];
    let dir = scratch("adopt");
    let out = dir.join("res");
    let opts = quiet_opts(&out, 1);
    runner::run_sweep(&e, &opts).unwrap();
    let written = store::read_job(&out, &job.id).unwrap();
    let series_written =
        fs::metadata(store::job_dir(&out, &job.id).join("series.parquet")).unwrap().modified().unwrap();
    // as an older build left it
    let old_id = "wcsph-0123456789ab";
    fs::rename(store::job_dir(&out, &job.id), store::job_dir(&out, old_id)).unwrap();
    let mut rec = written.clone();
    rec.id = old_id.into();
    rec.outputs = None;
    rec.method_params.remove(serde_yaml::Value::from("xsph_eps"));
    fs::write(store::job_dir(&out, old_id).join("job.json"), serde_json::to_vec_pretty(&rec).unwrap())
        .unwrap();
    // the same job asked with other outputs does not take it
    let other = parse(&format!("{SMALL}outputs: {{interval: 0.02, snapshots: [0.05]}}\n"));
    assert!(runner::adopt_older_results(&other, &out).unwrap().is_empty());
    let other = parse(&format!("{SMALL}outputs: {{interval: 0.01, snapshots: [0.04]}}\n"));
    assert!(runner::adopt_older_results(&other, &out).unwrap().is_empty());
    assert_eq!(runner::jobs_not_in_plan(&e, &out), [old_id]);
    // the plan's own job does, and the sweep then has nothing to run
    let rep = runner::run_sweep(&e, &opts).unwrap();
    assert_eq!((rep.skipped, rep.ran_ok), (1, 0));
    assert!(runner::jobs_not_in_plan(&e, &out).is_empty());
    let now = store::read_job(&out, &job.id).unwrap();
    assert_eq!(now.method_params, written.method_params);
    assert_eq!(now.outputs, Some(job.outputs.clone()));
    assert_eq!((now.steps, now.wall_s), (written.steps, written.wall_s));
    let series_now =
        fs::metadata(store::job_dir(&out, &job.id).join("series.parquet")).unwrap().modified().unwrap();
    assert_eq!(series_now, series_written);
    assert_eq!(runner::merge(&e, &out).unwrap().len(), 1);
}
