//! The per-chunk scratch that the main pass and the φ sub-steps write, kept between steps.

use super::element::Corners;
use super::params::StepStats;
use super::quiet::Quiet;

/// Per-chunk scratch, kept between steps.
pub(super) struct Scratch {
    pub(super) left: Corners,
    pub(super) right: Corners,
    pub(super) v2l: Vec<f64>,
    pub(super) v2r: Vec<f64>,
    pub(super) stats: StepStats,
    /// (elastic, surface, kinetic) of each node column of the chunk: the treadmill's bookkeeping.
    pub(super) col_energy: Vec<[f64; 3]>,
    /// Rows of each node column where φ < `phi_active` after this chunk's last update.
    pub(super) raw: Vec<(usize, usize)>,
    /// φ sub-steps: (dissipated, healed).
    pub(super) sub: (f64, u64),
    /// The blocks whose φ work the main pass skips.
    pub(super) quiet: Quiet,
}
