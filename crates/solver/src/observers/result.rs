//! The result of a run, as `result.json` holds it: execution status kept apart from the physical
//! outcome, the derived constants, the final tip, and the observables (null where they do not exist).

use crate::observers::outcome::{Outcome, SplitKind};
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
/// Filled by the built-in observers (`crate::observers::builtin_observers`); null where a quantity
/// does not exist.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Observables {
    /// The class (SPEC §7): arrested, straight, oscillatory, tip-split, inconclusive; null for a
    /// run that did not complete.
    pub outcome: Option<Outcome>,
    /// symmetric or asymmetric, with tip-split only.
    pub split_kind: Option<SplitKind>,
    /// Mean speed over the final window. For a tip-split run this and the oscillation's
    /// measurements below (v_onset, wavelength, amplitude, periods, onset_distance) are of the
    /// crack before the split, up to `classify.min_branch_length` behind the split point.
    pub v_steady: Option<f64>,
    /// Speed at the onset of oscillations, v_c.
    pub v_onset: Option<f64>,
    /// Oscillation wavelength λ (y_tip against x_tip); null below `min_periods_wavelength` periods.
    pub wavelength: Option<f64>,
    /// Half peak-to-peak of the detrended y_tip over the oscillation (`stretch`), or over the
    /// final window where the run ended in no oscillation.
    pub amplitude: Option<f64>,
    /// Periods of the oscillation seen (counted from crossings of the mean path).
    pub periods: Option<f64>,
    /// ℓ = √A for r ≥ 0.5 and r ≥ 0.3, mean over the final window; null when not local to the tip.
    pub ell_05: Option<f64>,
    pub ell_03: Option<f64>,
    /// Γ(v) = energy consumed at the tip per unit advance over the final window (μξ).
    pub gamma_measured: Option<f64>,
    /// Propagation distance d = x_tip(end) − x_tip(0).
    pub distance: Option<f64>,
    /// Distance d at the onset of oscillations.
    pub onset_distance: Option<f64>,
    /// Why the classifier decided as it did, in words.
    pub outcome_reason: Option<String>,
    /// The first split seen in the φ field (time, lab x and y of the split point, branches).
    pub split: Option<SplitEvent>,
    /// How many samples ℓ0.5 is the mean of (those where its region was local to the tip).
    pub ell_samples: Option<u32>,
    /// The energies at the end (μξ).
    pub energy: Option<EnergyBudget>,
    /// The thresholds the class was decided with.
    pub classify: Option<crate::model::observing::ClassifyConfig>,
    /// When the start-up transient ended (ξ/c_s): the class reads the run after it.
    pub settled: Option<f64>,
    /// The stretch of the run that the class names and its λ, A and periods were measured over:
    /// the oscillation (oscillatory, or a split after oscillations), else the final window (of
    /// the trace before the split, for a split).
    pub stretch: Option<Stretch>,
    /// The version of the classifier that decided the class
    /// (`observers::classify::CLASSIFIER_VERSION`); null for a result classified before versions
    /// were kept. `pfrac sweep reclassify` brings older ones up to date.
    pub classifier: Option<u32>,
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

/// The energies at the end of a run (μξ per unit thickness).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyBudget {
    /// Σ w g(φ) e(H).
    pub elastic: f64,
    pub kinetic: f64,
    /// Σ w ½κ|∇φ|², the gradient part of the surface energy.
    pub gradient: f64,
    /// Σ w e_c (1 − g(φ)), the rest of it.
    pub degradation: f64,
    /// Cumulative φ dissipation.
    pub dissipated: f64,
    /// Cumulative energy taken by the drag.
    pub drag: f64,
    /// Surface energy carried out of the box by the treadmill.
    pub dropped_surface: f64,
    /// Elastic and kinetic energy of broken material (φ < ½) carried out by the treadmill.
    pub dropped_broken: f64,
}

/// A split and the time it was first seen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplitEvent {
    pub t: f64,
    #[serde(flatten)]
    pub at: Split,
}

/// A split found in the φ field: where it starts and how long its shortest branch is.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Split {
    /// Lab-frame x of the split point (the last column with a single broken band), ξ.
    pub x: f64,
    /// y of the band at the split point, ξ.
    pub y: f64,
    /// Extent along x of the shortest branch, ξ.
    pub branch_length: f64,
    /// Number of branches just ahead of the split point.
    pub branches: usize,
}

/// A stretch of a run's crack path, from one time and x_tip (lab frame) to another.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stretch {
    pub t_from: f64,
    pub t_to: f64,
    pub x_from: f64,
    pub x_to: f64,
}
