//! The integration tests, one target so that the workspace links them once: physics checks of the
//! solver, the classifier on real traces, checkpoints, the campaign engine on a real SQLite store
//! with real processes killed, refinement, and Slurm against a real daemon.

mod checkpoint;
mod classify;
mod common;
mod observe;
mod refine;
mod slurm;
mod solver;
mod sweep;
