//! The methods on the shared core, behind one trait (docs/method.md §3, §4).
//!
//! A method advances a `System` by one step of a given Δt and reports what it did.
//! Its configuration name is the one used in YAML and Parquet (`wcsph`, `isph`, `cisph1`,
//! `cisph2`, `isph_r`); its paper time step (§11) is `default_dt_tilde`, so no case
//! branches on methods. Imports core only.

pub mod isph_r;
pub mod projection;
pub mod wcsph;

pub use crate::core::method::{Method, StepInfo};

/// The names of the methods this build has.
pub const METHOD_NAMES: &[&str] = &["wcsph", "isph", "cisph1", "cisph2", "isph_r"];

/// The paper's nondimensional time step for a method (§11), if it is known.
pub fn default_dt_tilde(method: &str) -> Option<f64> {
    match method {
        "wcsph" => Some(0.000313),
        "isph" | "cisph1" | "cisph2" => Some(0.002),
        "isph_r" => Some(0.008),
        _ => None,
    }
}

/// The wall layout a method works best with (docs/method.md §8.1), used where a case's
/// `wall_offset` is `auto`: WCSPH's dynamic boundary particles need one uniform lattice
/// (with the wall rows on the walls, the s/2 gap drops the still-water bottom pressure to
/// about 0.6 ρgd); the projection methods apply their wall rows on the walls.
pub fn default_wall_offset(method: &str) -> &'static str {
    match method {
        "wcsph" => "lattice",
        _ => "on_wall",
    }
}
