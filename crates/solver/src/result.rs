//! The result of a run, as `result.json` holds it: execution status kept apart from the physical
//! outcome, the derived constants, the final tip, and the observables (null where they do not exist).

use serde::{Deserialize, Serialize};

/// Version of the `result.json` format.
pub const RESULT_SCHEMA_VERSION: u32 = 1;

/// How the run ended as a computation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    /// Reached t_end (or stopped by a decided outcome).
    Completed,
    /// Blew up: NaN/Inf, det F ≤ 0 in intact material, or energy growth. Deterministic.
    Diverged,
    /// Stopped from outside (Ctrl-C, a campaign shutting down). Not a result.
    Interrupted,
}

impl Status {
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Completed => "completed",
            Status::Diverged => "diverged",
            Status::Interrupted => "interrupted",
        }
    }
}

/// What the paper measures from a run (SPEC §6–§7). Lengths in ξ, speeds in c_s, energies in μξ.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Observables {
    pub outcome: Option<String>,
    pub split_kind: Option<String>,
    pub v_steady: Option<f64>,
    pub v_onset: Option<f64>,
    pub wavelength: Option<f64>,
    pub amplitude: Option<f64>,
    pub periods: Option<f64>,
    pub ell_05: Option<f64>,
    pub ell_03: Option<f64>,
    pub gamma_measured: Option<f64>,
    pub distance: Option<f64>,
}

/// `result.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    pub schema_version: u32,
    pub solver_version: String,
    pub status: Status,
    pub reason: Option<String>,
    /// Step and cell (column, row in the grid frame) of a divergence.
    pub failure_step: Option<u64>,
    pub failure_cell: Option<(usize, usize)>,
    pub steps: u64,
    pub cells: usize,
    pub nx: usize,
    pub ny: usize,
    pub wall_seconds: f64,
    pub eps0: f64,
    pub gamma0: f64,
    /// The initial Δt and the smallest the adaptive step took.
    pub dt: f64,
    pub dt_min: f64,
    pub n_sub: usize,
    pub t_final: f64,
    /// Final tip, lab frame.
    pub x_tip: Option<f64>,
    pub y_tip: Option<f64>,
    pub shift: u64,
    /// Smallest det F seen in intact material over the run.
    pub min_j: f64,
    /// Node-steps where the irreversibility held φ < ½ from increasing.
    pub healed: u64,
    #[serde(flatten)]
    pub observables: Observables,
}
