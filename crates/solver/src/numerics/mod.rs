//! The numerics: the node grid, the fields on it, and the stepper that advances them (SPEC §2, §5).
//! Reads the model; knows nothing of observers or runs.

pub mod grid;
pub mod state;
pub mod stepper;

#[cfg(test)]
mod graded_tests;
#[cfg(test)]
mod wave_checks;
