//! Progress of a sweep: indicatif bars on a terminal (a sweep bar and one bar per running
//! job showing t~ / t_end and steps per second), plain periodic log lines otherwise (CI,
//! SLURM logs), nothing with `--quiet`. Output goes to stderr.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::spec::Job;

/// How often a plain log line is written per running job.
const LOG_EVERY: Duration = Duration::from_secs(15);

/// The sweep's progress display.
pub struct Progress {
    multi: Option<MultiProgress>,
    sweep: Option<ProgressBar>,
    plain: bool,
    total: usize,
    done: Mutex<usize>,
    started: Instant,
    last_line: Mutex<Instant>,
}

/// One running job's display.
pub struct JobBar {
    bar: Option<ProgressBar>,
    last_log: Mutex<Instant>,
    id: String,
    plain: bool,
    t_end: f64,
}

impl Progress {
    /// Progress for `total` jobs to run (`skipped` were done already).
    pub fn new(total: usize, skipped: usize, quiet: bool) -> Self {
        let tty = std::io::stderr().is_terminal();
        if !quiet {
            eprintln!("{total} jobs to run, {skipped} already done");
        }
        let (multi, sweep) = if quiet || !tty {
            (None, None)
        } else {
            let multi = MultiProgress::with_draw_target(ProgressDrawTarget::stderr_with_hz(4));
            let bar = multi.add(ProgressBar::new(total as u64));
            bar.set_style(
                ProgressStyle::with_template(
                    "{prefix:>8} [{bar:30}] {pos}/{len} jobs  {elapsed_precise} eta {eta}",
                )
                .unwrap()
                .progress_chars("=> "),
            );
            bar.set_prefix("sweep");
            bar.enable_steady_tick(Duration::from_millis(500));
            (Some(multi), Some(bar))
        };
        let plain = !quiet && !tty;
        Self {
            multi,
            sweep,
            plain,
            total,
            done: Mutex::new(0),
            started: Instant::now(),
            last_line: Mutex::new(Instant::now()),
        }
    }

    /// A bar for a job that starts now.
    pub fn start_job(&self, job: &Job) -> JobBar {
        let bar = self.multi.as_ref().map(|m| {
            let b = m.add(ProgressBar::new(1000));
            b.set_style(
                ProgressStyle::with_template("{prefix:>24} [{bar:30}] {msg}").unwrap().progress_chars("=> "),
            );
            b.set_prefix(job.id.clone());
            b
        });
        if self.plain && self.total <= 64 {
            eprintln!("start {} ({} steps)", job.id, job.n_steps());
        }
        JobBar {
            bar,
            last_log: Mutex::new(Instant::now()),
            id: job.id.clone(),
            plain: self.plain,
            t_end: job.t_end,
        }
    }

    /// A job ended.
    pub fn finish_job(&self, bar: JobBar, job: &Job, ok: bool, reason: &str, wall: f64) {
        if let Some(b) = bar.bar {
            b.finish_and_clear();
        }
        let mut done = self.done.lock().unwrap();
        *done += 1;
        if let Some(s) = &self.sweep {
            s.inc(1);
        }
        let line = if ok {
            format!("done  {} in {wall:.1} s ({}/{})", job.id, *done, self.total)
        } else {
            format!("FAILED {}: {reason} ({}/{})", job.id, *done, self.total)
        };
        match &self.multi {
            Some(m) => {
                let _ = m.println(line);
            }
            // large sweeps of short jobs: every failure, but only every 5 s a line for success
            None if self.plain && (!ok || self.total <= 64 || *done == self.total || self.log_due()) => {
                eprintln!("{line} [{:.0} s elapsed]", self.started.elapsed().as_secs_f64())
            }
            None => {}
        }
    }

    fn log_due(&self) -> bool {
        let mut last = self.last_line.lock().unwrap();
        if last.elapsed() >= Duration::from_secs(5) {
            *last = Instant::now();
            true
        } else {
            false
        }
    }

    /// All jobs ended.
    pub fn finish(&self) {
        if let Some(s) = &self.sweep {
            s.finish_and_clear();
        }
    }
}

impl JobBar {
    /// Step `k` of `n` reached at time t~; rate-limited.
    pub fn tick(&self, k: u64, n: u64, t_tilde: f64, start: Instant) {
        if let Some(b) = &self.bar {
            if k % 8 == 0 || k == n {
                let rate = k as f64 / start.elapsed().as_secs_f64().max(1e-9);
                b.set_position(k * 1000 / n.max(1));
                b.set_message(format!("t~ {t_tilde:.3}/{:.3}  {rate:.0} steps/s", self.t_end));
            }
        } else if self.plain && k % 16 == 0 {
            let mut last = self.last_log.lock().unwrap();
            if last.elapsed() >= LOG_EVERY {
                *last = Instant::now();
                let rate = k as f64 / start.elapsed().as_secs_f64().max(1e-9);
                eprintln!("  {} t~ {t_tilde:.3}/{:.3} step {k}/{n} ({rate:.0} steps/s)", self.id, self.t_end);
            }
        }
    }
}
