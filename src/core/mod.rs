//! The solver core: particles, kernel, neighbour search, body force, probes and the state
//! a method advances. Names no method, case, YAML or Parquet. Imports std, rayon, faer.

pub mod body_force;
pub mod boundary;
mod coarse_space;
pub mod collision;
pub mod free_surface;
pub mod kernel;
pub mod laplacian;
pub mod linear_solver;
pub mod method;
pub mod mls;
pub mod neighbours;
pub mod operators;
pub mod pair_loops;
pub mod particles;
pub mod probes;
pub mod rng;
pub mod shifting;
pub mod simd;
pub mod step_modes;
pub mod system;
pub mod time_loop;
