//! The solver's physics checks (issue 2): constitutive laws against their energies, wave speeds,
//! energy conservation and convergence order of the elastodynamic scheme, determinism across
//! thread counts, the failure modes of SPEC §9, and the propagation threshold in a small box.
//!
//! This file holds what the topics share; the tests sit in solver/, one file a topic.

use pfrac_solver::model::discretisation::Element;
use pfrac_solver::model::material::{
    linear_energy, Linear, Material, MaterialKind, NeoHookean, SaintVenantKirchhoff, TnhInversion,
    TruncatedNeoHookean, SVK_J_BARRIER,
};
use pfrac_solver::numerics::grid::Grid;
use pfrac_solver::numerics::state::State;
use pfrac_solver::numerics::stepper::Stepper;
use pfrac_solver::simulation::step_params;
use pfrac_solver::{run, Mat2, Outcome, RunOptions, Scene, Setup, Status};
use proptest::prelude::*;

mod elastodynamics;
mod laws;
mod runs;
mod stability;
mod tools;

fn small_scene(sets: &[&str]) -> Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scene::from_toml_with_sets("lx = 40\nly = 20\nt_end = 20\n", &sets).unwrap()
}
