//! pfrac-solver: the nonlinear phase-field model of dynamic fracture (Lubomirsky, Chen, Karma,
//! Bouchbinder, PRL 121, 134301 (2018)) — materials, scene, discretisation, stepping, observers.
//! No async, no SQL, no CLI.
//!
//! Four layers, each depending only on those before it:
//! - [`model`]: the laws, the phase field, the scene and what follows from it ([`Setup`]);
//! - [`numerics`]: the grid, the fields and the stepper;
//! - [`observers`]: the measurements taken while a run steps, and the [`RunResult`] they fill;
//! - the driver, here at the top: [`simulation`] (the loop that steps and observes, with its
//!   checkpoints) and [`output`] (what a run writes to disk). It stays at the crate root rather
//!   than in a group of its own because it is what the crate is for: the CLI and the sweep call
//!   [`run`] and [`simulation::Simulation`], and everything else is below them.
//!
//! Three leaves sit below the layers: [`tensor`] ([`Mat2`]), `lanes`, the SIMD vectors of it that
//! the laws' vectorised forms and the kernels are written in (crate-private, see its docs for
//! why), and [`checkpoint`], the byte format that the observers and the driver save their state
//! through. No module imports one above it, and no two import each other; the stepper's tests
//! are the one exception, as they compare whole runs through [`simulation`].

// Index loops over corners, Gauss points and lanes mirror the formulas they implement.
#![allow(clippy::needless_range_loop)]

pub mod checkpoint;
pub(crate) mod lanes;
pub mod model;
pub mod numerics;
pub mod observers;
pub mod output;
pub mod simulation;
pub mod tensor;

pub use model::error::SceneError;
pub use model::material::{Material, MaterialKind};
pub use model::scene::Scene;
pub use model::setup::Setup;
pub use observers::outcome::{Outcome, SplitKind, UnknownName};
pub use observers::result::{Observables, RunResult, Status};
pub use simulation::{
    checkpoint_clock, peek, results_version, run, RunOptions, RunOutput, RESULTS_VERSION,
    SOLVER_VERSION,
};
pub use tensor::Mat2;
