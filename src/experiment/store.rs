//! The results directory: per-job records written atomically, Parquet tables, the summary.
//!
//! Layout: `<out>/experiment.yaml` (the file as run), `<out>/manifest.json`, one directory per
//! finished job `<out>/jobs/<id>/` holding `job.json` (parameters, status, timings, metrics),
//! `series.parquet` and `snapshots.parquet`, and `<out>/summary.parquet`. A job directory is
//! written under a temporary name and renamed into place when complete, so a killed process
//! leaves either the whole directory or none of it. Imports polars and serde_json.

use std::collections::BTreeMap;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use polars::prelude::*;
use polars_io::parquet::read::ParquetReader;
use polars_io::parquet::write::{ParquetCompression, ParquetWriter};
use polars_io::SerReader;
use serde::{Deserialize, Serialize};

use crate::core::probes::{Series, Snapshot};

/// Everything known about a finished job, as stored in `job.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobRecord {
    /// Stable id.
    pub id: String,
    /// Position in the canonical order of the experiment it was run from.
    pub index: usize,
    /// Method name.
    pub method: String,
    /// Case name.
    pub case: String,
    /// Time step in t~.
    pub dt_tilde: f64,
    /// End time in t~.
    pub t_end: f64,
    /// Resolved case parameters.
    pub case_params: serde_yaml::Mapping,
    /// Resolved method parameters.
    pub method_params: serde_yaml::Mapping,
    /// The axis values that made the job.
    pub axis_values: Vec<(String, serde_yaml::Value)>,
    /// A case without a time loop (no series or snapshots; per-particle `values.parquet`).
    #[serde(default)]
    pub static_case: bool,
    /// `ok` or `failed`.
    pub status: String,
    /// Why it failed (empty when ok).
    pub reason: String,
    /// Wall seconds of the time loop.
    pub wall_s: f64,
    /// CPU seconds of the threads that ran the job.
    pub cpu_s: f64,
    /// Steps completed.
    pub steps: u64,
    /// Steps planned.
    pub n_steps: u64,
    /// Fluid particles M.
    pub fluid_particles: usize,
    /// All particles (fluid, wall, dummy).
    pub total_particles: usize,
    /// Particle spacing s (m).
    pub s: f64,
    /// Threads the job used.
    pub threads: usize,
    /// Fluid particle-steps per second / 1e6.
    pub mipps: f64,
    /// Neighbour-list entries per second of the whole loop / 1e6.
    pub neighbour_pairs_per_s_millions: f64,
    /// Seconds in the neighbour search.
    pub t_neighbours: f64,
    /// Seconds in interactions or assembly.
    pub t_assembly: f64,
    /// Seconds in the linear solve.
    pub t_solve: f64,
    /// Other seconds.
    pub t_rest: f64,
    /// Sum of solver iterations.
    pub solver_iterations: u64,
    /// Largest relative residual.
    pub max_residual: f64,
    /// Sparse LU solves taken after an iterative failure (absent in records before 2026-12-21).
    #[serde(default)]
    pub lu_fallbacks: u64,
    /// Steps whose pressure system was rebuilt with ISPH's rows (`fallback_isph_rows`; absent before
    /// 2026-12-21).
    #[serde(default)]
    pub row_fallback_steps: u64,
    /// Error metrics against references (null where undefined).
    pub metrics: BTreeMap<String, Option<f64>>,
    /// What was recorded (absent in records of builds before 2026-12-14).
    #[serde(default)]
    pub outputs: Option<crate::experiment::spec::Outputs>,
    /// RFC 3339 time the job finished.
    pub finished: String,
}

/// A job's outputs before they are written.
pub struct JobFiles<'a> {
    /// The record.
    pub record: &'a JobRecord,
    /// Probe series, if any.
    pub series: Option<&'a Series>,
    /// Snapshots.
    pub snapshots: &'a [Snapshot],
    /// Per-particle tables of a case without a time loop.
    pub columns: &'a [(String, Vec<f64>)],
}

/// Directory of job `id` under `out`.
pub fn job_dir(out: &Path, id: &str) -> PathBuf {
    out.join("jobs").join(id)
}

fn write_parquet(path: &Path, df: &mut DataFrame) -> Result<()> {
    let mut f = fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    ParquetWriter::new(&mut f)
        .with_compression(ParquetCompression::Zstd(None))
        .finish(df)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    f.sync_all()?;
    Ok(())
}

/// Read a whole Parquet file.
pub fn read_parquet(path: &Path) -> Result<DataFrame> {
    let f = fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    ParquetReader::new(f).finish().map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))
}

/// The series as a table: step, t_tilde, one column per probe.
pub fn series_frame(s: &Series) -> Result<DataFrame> {
    let mut cols = vec![
        Column::new("step".into(), s.step.iter().map(|&v| v as i64).collect::<Vec<i64>>()),
        Column::new("t_tilde".into(), s.t_tilde.clone()),
    ];
    for (name, v) in s.names.iter().zip(&s.values) {
        cols.push(Column::new(name.as_str().into(), v.clone()));
    }
    Ok(DataFrame::new(s.len(), cols)?)
}

/// Snapshots as one long table: t_tilde, step, id, kind, x, y, u, v, p, free_surface.
pub fn snapshots_frame(snaps: &[Snapshot]) -> Result<DataFrame> {
    let n: usize = snaps.iter().map(|s| s.id.len()).sum();
    let mut t = Vec::with_capacity(n);
    let mut step = Vec::with_capacity(n);
    let mut id = Vec::with_capacity(n);
    let mut kind = Vec::with_capacity(n);
    let (mut x, mut y, mut u, mut v, mut p, mut fs_) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for s in snaps {
        for k in 0..s.id.len() {
            t.push(s.t_tilde);
            step.push(s.step as i64);
            id.push(s.id[k] as i64);
            kind.push(s.kind[k].name());
            x.push(s.pos[k][0]);
            y.push(s.pos[k][1]);
            u.push(s.vel[k][0]);
            v.push(s.vel[k][1]);
            p.push(s.p[k]);
            fs_.push(s.free_surface[k]);
        }
    }
    Ok(DataFrame::new(
        n,
        vec![
            Column::new("t_tilde".into(), t),
            Column::new("step".into(), step),
            Column::new("id".into(), id),
            Column::new("kind".into(), kind),
            Column::new("x".into(), x),
            Column::new("y".into(), y),
            Column::new("u".into(), u),
            Column::new("v".into(), v),
            Column::new("p".into(), p),
            Column::new("free_surface".into(), fs_),
        ],
    )?)
}

/// `<host>-<pid>`: the suffix of temporary names, unique among the processes that share a
/// results directory (shards on several nodes of a cluster write into the same directory).
fn tmp_suffix() -> String {
    let host = fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    let host: String =
        host.trim().chars().filter(|c| c.is_ascii_alphanumeric() || ".-_".contains(*c)).collect();
    format!("{host}-{}", std::process::id())
}

/// Write a job's directory atomically: build it under `jobs/.tmp-<id>-<host>-<pid>`, then rename.
/// An existing directory for the same id (a forced rerun) is replaced.
pub fn write_job(out: &Path, files: &JobFiles) -> Result<()> {
    let jobs = out.join("jobs");
    fs::create_dir_all(&jobs)?;
    let id = &files.record.id;
    let tmp = jobs.join(format!(".tmp-{id}-{}", tmp_suffix()));
    if tmp.exists() {
        fs::remove_dir_all(&tmp)?;
    }
    fs::create_dir(&tmp)?;
    if let Some(series) = files.series {
        write_parquet(&tmp.join("series.parquet"), &mut series_frame(series)?)?;
    }
    if !files.record.static_case {
        write_parquet(&tmp.join("snapshots.parquet"), &mut snapshots_frame(files.snapshots)?)?;
    }
    if !files.columns.is_empty() {
        let height = files.columns[0].1.len();
        let cols = files.columns.iter().map(|(n, v)| Column::new(n.as_str().into(), v.clone())).collect();
        write_parquet(&tmp.join("values.parquet"), &mut DataFrame::new(height, cols)?)?;
    }
    // job.json last: its presence inside a renamed directory marks a complete job
    let json = serde_json::to_vec_pretty(files.record)?;
    let mut f = fs::File::create(tmp.join("job.json"))?;
    f.write_all(&json)?;
    f.sync_all()?;
    drop(f);
    let dest = jobs.join(id);
    if dest.exists() {
        let old = jobs.join(format!(".old-{id}-{}", tmp_suffix()));
        fs::rename(&dest, &old)?;
        fs::rename(&tmp, &dest)?;
        fs::remove_dir_all(&old)?;
    } else {
        fs::rename(&tmp, &dest)?;
    }
    sync_dir(&jobs);
    Ok(())
}

fn sync_dir(dir: &Path) {
    if let Ok(d) = fs::File::open(dir) {
        let _ = d.sync_all();
    }
}

/// Write a file atomically (temporary name in the same directory, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    fs::create_dir_all(dir)?;
    let tmp = dir.join(format!(".{}.tmp-{}", path.file_name().unwrap().to_string_lossy(), tmp_suffix()));
    let mut f = fs::File::create(&tmp)?;
    f.write_all(bytes)?;
    f.sync_all()?;
    drop(f);
    fs::rename(&tmp, path)?;
    sync_dir(dir);
    Ok(())
}

/// Read a job's record if its directory is complete and readable; Err says what is wrong.
pub fn read_job(out: &Path, id: &str) -> Result<JobRecord> {
    let dir = job_dir(out, id);
    let text = fs::read(dir.join("job.json")).with_context(|| format!("{}: no job.json", dir.display()))?;
    let rec: JobRecord =
        serde_json::from_slice(&text).with_context(|| format!("{}: unreadable job.json", dir.display()))?;
    if rec.id != id {
        bail!("{}: job.json belongs to {}", dir.display(), rec.id);
    }
    Ok(rec)
}

/// Whether a job is done: its record reads, says ok, and its tables read with the rows claimed.
pub fn job_is_valid_ok(out: &Path, id: &str) -> bool {
    let Ok(rec) = read_job(out, id) else { return false };
    if rec.status != "ok" || rec.steps != rec.n_steps {
        return false;
    }
    let dir = job_dir(out, id);
    let readable = |name: &str| !dir.join(name).exists() || read_parquet(&dir.join(name)).is_ok();
    let snapshots_ok =
        if rec.static_case { true } else { read_parquet(&dir.join("snapshots.parquet")).is_ok() };
    readable("series.parquet") && readable("values.parquet") && snapshots_ok
}

/// Remove leftovers of interrupted writes (`jobs/.tmp-*`, `jobs/.old-*`).
pub fn clean_leftovers(out: &Path) -> Result<usize> {
    clean_matching(out, |_| true)
}

/// Remove the leftovers of interrupted writes of these jobs only (`jobs/.tmp-<id>-*`,
/// `jobs/.old-<id>-*`), leaving those of jobs that another process (a shard) may be writing.
pub fn clean_leftovers_of<'a>(out: &Path, ids: impl IntoIterator<Item = &'a str>) -> Result<usize> {
    let ids: Vec<&str> = ids.into_iter().collect();
    clean_matching(out, |rest| {
        ids.iter().any(|id| rest.strip_prefix(id).is_some_and(|tail| tail.starts_with('-')))
    })
}

/// Ids of the job directories in `out/jobs/`, sorted; the leftovers of interrupted writes (`.tmp-…`,
/// `.old-…`) are not jobs.
pub fn stored_job_ids(out: &Path) -> Vec<String> {
    let mut ids: Vec<String> = fs::read_dir(out.join("jobs"))
        .map(|rd| {
            rd.flatten()
                .filter_map(|e| e.file_name().into_string().ok())
                .filter(|id| !id.starts_with('.'))
                .collect()
        })
        .unwrap_or_default();
    ids.sort();
    ids
}

/// Remove `jobs/.tmp-X` and `jobs/.old-X` where `pick(X)` says so.
fn clean_matching(out: &Path, pick: impl Fn(&str) -> bool) -> Result<usize> {
    let jobs = out.join("jobs");
    let mut n = 0;
    if let Ok(rd) = fs::read_dir(&jobs) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            let rest = name.strip_prefix(".tmp-").or_else(|| name.strip_prefix(".old-"));
            if rest.is_some_and(&pick) {
                fs::remove_dir_all(e.path())?;
                n += 1;
            }
        }
    }
    Ok(n)
}

/// Flatten a YAML value into a summary cell.
enum Cell {
    Int(i64),
    Float(f64),
    Bool(bool),
    Text(String),
}

fn cell(v: &serde_yaml::Value) -> Cell {
    match v {
        serde_yaml::Value::Bool(b) => Cell::Bool(*b),
        serde_yaml::Value::Number(n) => {
            n.as_i64().map(Cell::Int).unwrap_or_else(|| Cell::Float(n.as_f64().unwrap_or(f64::NAN)))
        }
        serde_yaml::Value::String(s) => Cell::Text(s.clone()),
        other => Cell::Text(serde_json::to_string(other).unwrap_or_default()),
    }
}

/// Build the summary table: one row per record, every parameter and metric a column.
pub fn summary_frame(records: &[JobRecord]) -> Result<DataFrame> {
    let n = records.len();
    let mut cols: Vec<Column> = Vec::new();
    macro_rules! col {
        ($name:expr, $f:expr) => {
            cols.push(Column::new($name.into(), records.iter().map($f).collect::<Vec<_>>()));
        };
    }
    col!("id", |r: &JobRecord| r.id.clone());
    col!("index", |r: &JobRecord| r.index as i64);
    col!("method", |r: &JobRecord| r.method.clone());
    col!("case", |r: &JobRecord| r.case.clone());
    col!("particles", |r: &JobRecord| r.fluid_particles as i64);
    col!("s", |r: &JobRecord| r.s);
    col!("dt_tilde", |r: &JobRecord| r.dt_tilde);
    col!("t_end", |r: &JobRecord| r.t_end);
    // parameters, case first, then method; a method key that clashes gets a `method.` prefix
    let mut keys: Vec<(String, bool, String)> = Vec::new();
    for r in records {
        for k in r.case_params.keys().filter_map(|k| k.as_str()) {
            if k != "particles" && !keys.iter().any(|x| x.0 == k && !x.1) {
                keys.push((k.to_string(), false, k.to_string()));
            }
        }
    }
    for r in records {
        for k in r.method_params.keys().filter_map(|k| k.as_str()) {
            if !keys.iter().any(|x| x.1 && x.2 == k) {
                let clash =
                    keys.iter().any(|x| x.0 == k) || ["id", "method", "case", "s", "status"].contains(&k);
                keys.push((if clash { format!("method.{k}") } else { k.to_string() }, true, k.to_string()));
            }
        }
    }
    for (col_name, is_method, key) in &keys {
        let cells: Vec<Option<Cell>> = records
            .iter()
            .map(|r| {
                let m = if *is_method { &r.method_params } else { &r.case_params };
                m.get(key.as_str()).map(cell)
            })
            .collect();
        let all = |f: fn(&Cell) -> bool| cells.iter().all(|c| c.as_ref().is_none_or(f));
        let name: PlSmallStr = col_name.as_str().into();
        if all(|c| matches!(c, Cell::Int(_))) {
            cols.push(Column::new(
                name,
                cells
                    .iter()
                    .map(|c| c.as_ref().map(|c| if let Cell::Int(i) = c { *i } else { 0 }))
                    .collect::<Vec<_>>(),
            ));
        } else if all(|c| matches!(c, Cell::Int(_) | Cell::Float(_))) {
            cols.push(Column::new(
                name,
                cells
                    .iter()
                    .map(|c| {
                        c.as_ref().map(|c| match c {
                            Cell::Int(i) => *i as f64,
                            Cell::Float(f) => *f,
                            _ => f64::NAN,
                        })
                    })
                    .collect::<Vec<_>>(),
            ));
        } else if all(|c| matches!(c, Cell::Bool(_))) {
            cols.push(Column::new(
                name,
                cells.iter().map(|c| c.as_ref().map(|c| matches!(c, Cell::Bool(true)))).collect::<Vec<_>>(),
            ));
        } else {
            cols.push(Column::new(
                name,
                cells
                    .iter()
                    .map(|c| {
                        c.as_ref().map(|c| match c {
                            Cell::Int(i) => i.to_string(),
                            Cell::Float(f) => f.to_string(),
                            Cell::Bool(b) => b.to_string(),
                            Cell::Text(t) => t.clone(),
                        })
                    })
                    .collect::<Vec<_>>(),
            ));
        }
    }
    col!("status", |r: &JobRecord| r.status.clone());
    col!("reason", |r: &JobRecord| r.reason.clone());
    col!("wall_s", |r: &JobRecord| r.wall_s);
    col!("cpu_s", |r: &JobRecord| r.cpu_s);
    col!("steps", |r: &JobRecord| r.steps as i64);
    col!("total_particles", |r: &JobRecord| r.total_particles as i64);
    col!("threads", |r: &JobRecord| r.threads as i64);
    col!("mipps", |r: &JobRecord| r.mipps);
    col!("neighbour_pairs_per_s_millions", |r: &JobRecord| r.neighbour_pairs_per_s_millions);
    col!("t_neighbours", |r: &JobRecord| r.t_neighbours);
    col!("t_assembly", |r: &JobRecord| r.t_assembly);
    col!("t_solve", |r: &JobRecord| r.t_solve);
    col!("t_rest", |r: &JobRecord| r.t_rest);
    col!("solver_iterations", |r: &JobRecord| r.solver_iterations as i64);
    col!("max_residual", |r: &JobRecord| r.max_residual);
    col!("lu_fallbacks", |r: &JobRecord| r.lu_fallbacks as i64);
    col!("row_fallback_steps", |r: &JobRecord| r.row_fallback_steps as i64);
    let mut metric_names: Vec<&String> = records.iter().flat_map(|r| r.metrics.keys()).collect();
    metric_names.sort();
    metric_names.dedup();
    for m in metric_names {
        let v: Vec<Option<f64>> = records.iter().map(|r| r.metrics.get(m).copied().flatten()).collect();
        cols.push(Column::new(m.as_str().into(), v));
    }
    Ok(DataFrame::new(n, cols)?)
}

/// Write `summary.parquet` atomically from these records (sorted by index, then id).
pub fn write_summary(out: &Path, records: &mut [JobRecord]) -> Result<()> {
    records.sort_by(|a, b| (a.index, &a.id).cmp(&(b.index, &b.id)));
    let mut df = summary_frame(records)?;
    let tmp = out.join(format!(".summary.parquet.tmp-{}", tmp_suffix()));
    write_parquet(&tmp, &mut df)?;
    fs::rename(&tmp, out.join("summary.parquet"))?;
    sync_dir(out);
    Ok(())
}

/// Read back a series table.
pub fn read_series(dir: &Path) -> Result<Series> {
    let df = read_parquet(&dir.join("series.parquet"))?;
    let mut s = Series::default();
    for c in df.columns() {
        let name = c.name().as_str();
        match name {
            "step" => s.step = c.i64()?.no_null_iter().map(|v| v as u64).collect(),
            "t_tilde" => s.t_tilde = c.f64()?.no_null_iter().collect(),
            _ => {
                s.names.push(name.to_string());
                s.values.push(c.f64()?.iter().map(|v| v.unwrap_or(f64::NAN)).collect());
            }
        }
    }
    Ok(s)
}
