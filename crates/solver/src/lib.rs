//! pfrac-solver: the nonlinear phase-field model of dynamic fracture (Lubomirsky, Chen, Karma,
//! Bouchbinder, PRL 121, 134301 (2018)) — materials, scene, discretisation, stepping, observers.
//! No async, no SQL, no CLI.

// Index loops over corners, Gauss points and lanes mirror the formulas they implement.
#![allow(clippy::needless_range_loop)]

pub mod analysis;
pub mod budget;
pub mod checkpoint;
pub mod classify;
pub mod discretisation;
pub mod ell;
pub mod grid;
pub mod grip;
pub(crate) mod lanes;
pub mod material;
pub mod observe;
pub mod output;
pub mod phasefield;
pub mod result;
pub mod scene;
pub mod setup;
pub mod simulation;
pub mod state;
pub mod stepper;
pub mod tip;

pub use material::{Mat2, Material, MaterialKind};
pub use result::{Observables, RunResult, Status};
pub use scene::{Scene, SceneError};
pub use setup::Setup;
pub use simulation::{peek, run, RunOptions, RunOutput, SOLVER_VERSION};
