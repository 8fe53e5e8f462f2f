//! broadbench-core: orientation filters and error-metric kernels for the BROAD benchmark.
//!
//! Convention (stated once for the whole project): SI units (rad/s, m/s², µT), quaternions
//! `[w, x, y, z]`, and an orientation `q` maps sensor-frame vectors to the ENU earth frame:
//! `v_E = q ⊗ v_S ⊗ q*`. Filters whose native frame differs convert at their output.
//!
//! This crate has no Python dependency; `broadbench-py` is the thin binding.

pub mod baseline;
pub mod error;
pub mod filters;
pub mod grid;
pub mod lanes;
pub mod metrics;
pub mod plugin;
pub mod quat;
pub mod simd;

pub use error::CoreError;
