//! The experiment layer: YAML specs with located errors, expansion into jobs with stable
//! ids, the sweep runner on a rayon pool, SLURM job arrays over the same jobs, the results store (Parquet through polars) and the
//! figures (plotters). Uses `cases`, `methods` and `core`; nothing below imports it.

pub mod figures;
pub mod locate;
pub mod progress;
pub mod registry;
pub mod runner;
pub mod slurm;
pub mod spec;
pub mod store;
