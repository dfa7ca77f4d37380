//! isphr: 2D free-surface flow with SPH (WCSPH, ISPH, CISPH1, CISPH2, ISPH_R) as a batch
//! experiment runner. The method is documented in docs/method.md.
//!
//! Dependency rule (one-way arrows): `experiment` → `methods`, `cases` → `core`. Cases and
//! methods never import each other; `core` names no method, case, YAML or Parquet.
//! The same inputs give the same numbers on the same machine and thread count.

pub mod cases;
pub mod core;
pub mod experiment;
pub mod methods;
