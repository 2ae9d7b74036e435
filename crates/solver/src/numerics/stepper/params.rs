//! The step's parameters and what a step reports: [`StepParams`], [`Failure`], [`StepStats`].

use crate::model::discretisation::{Element, Grips, PhiScheme, Quadrature};
use serde::Serialize;

/// The per-run constants of a step.
#[derive(Clone, Copy, Debug)]
pub struct StepParams {
    pub e_c: f64,
    pub kappa: f64,
    pub chi: f64,
    /// This step's Δt, and the previous one (the kick spans their mean).
    pub dt: f64,
    pub dt_prev: f64,
    /// φ updates this step (the main pass's and the sub-steps); [`StepParams::set_dt`] keeps
    /// it at what `phi_scheme` needs for Δt/Δt_φ,max.
    pub n_sub: usize,
    /// How the φ updates combine ([`PhiScheme::stage`]).
    pub phi_scheme: PhiScheme,
    /// The explicit φ diffusion limit Δt_φ,max.
    pub dt_phi_max: f64,
    pub kinetic_term: bool,
    /// The irreversibility: φ may not increase where φ < this (0 = off; the scene's
    /// `irreversible_below` when `irreversible`).
    pub irreversible_below: f64,
    pub freeze_phi: bool,
    pub g_floor: f64,
    /// Nodes with φ below this take the φ sub-steps (with their neighbourhood): 1 − the scene's
    /// `phi_tail`.
    pub phi_active: f64,
    /// And moved by at least this in the step's first φ update: the scene's `phi_still`.
    pub phi_still: f64,
    pub drag_gamma: f64,
    pub drag_g_thr: f64,
    /// Mass scaling of light material: m_a ≥ Σ w g N_a s_c / s_allow (see [`crate::numerics::stepper::Stepper::step`]).
    pub mass_scaling: bool,
    /// The stiffening the current Δt tolerates, (Δt_base/Δt)².
    pub s_allow: f64,
    pub eps0: f64,
    /// Extra velocity damping rate of every node, in c_s/ξ: the scene's `damping`, raised during
    /// the relaxation phase.
    pub damping: f64,
    /// The scene's `mass_mix` (0: lumped mass only).
    pub mass_mix: f64,
    pub element: Element,
    pub grips: Grips,
    pub quadrature: Quadrature,
}

impl StepParams {
    /// Changes Δt for the next step, and the φ sub-steps with it.
    pub fn set_dt(&mut self, dt: f64) {
        self.dt_prev = self.dt;
        self.dt = dt;
        self.n_sub = if self.freeze_phi {
            1
        } else {
            self.phi_scheme.updates(dt / self.dt_phi_max)
        };
    }

    /// The step and the previous change's weight of φ update j (1: the main pass's).
    pub fn phi_stage(&self, j: usize) -> (f64, f64) {
        self.phi_scheme.stage(self.dt, self.n_sub, j)
    }
}

/// Why a step failed. Cells are (column, row) in the grid frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Failure {
    NonFinite { cell: (usize, usize) },
    NonPositiveJacobian { cell: (usize, usize), j: f64 },
    EnergyGrowth { total: f64, initial: f64 },
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::NonFinite { cell } => {
                write!(f, "non-finite energy or stress in cell {cell:?}")
            }
            Failure::NonPositiveJacobian { cell, j } => {
                write!(
                    f,
                    "det F = {j:.4} ≤ 0 in intact material (φ ≥ ½), cell {cell:?}"
                )
            }
            Failure::EnergyGrowth { total, initial } => {
                write!(f, "total energy grew from {initial:.6e} to {total:.6e}")
            }
        }
    }
}

/// What one step measured, summed in a fixed order.
#[derive(Clone, Debug, Default, Serialize)]
pub struct StepStats {
    /// Σ w g(φ) e(H) at uⁿ, φⁿ.
    pub elastic: f64,
    /// Σ w [½κ|∇φ|² + e_c(1 − g(φ))] at φⁿ.
    pub surface: f64,
    /// ½ Σ |p|²/m, averaged over the two half steps around tⁿ.
    pub kinetic: f64,
    /// Energy released by the φ dynamics in this step, −Σ_a R_a Δφ_a over the sub-steps.
    pub dissipated: f64,
    /// Kinetic energy taken by the drag on nearly massless nodes in this step.
    pub drag: f64,
    /// Kinetic energy taken by the sponges in this step (it leaves the box).
    pub absorbed: f64,
    /// Smallest det F over quadrature points with φ ≥ ½, and over all points.
    pub min_j_intact: f64,
    pub min_j: f64,
    /// Where the smallest det F is (cell column, row).
    pub min_j_cell: (usize, usize),
    /// The fastest node: its speed |v|, mass per area m/A, φ and (column, row).
    pub vmax: f64,
    pub vmax_mass: f64,
    pub vmax_phi: f64,
    pub vmax_node: (usize, usize),
    /// Nodes whose φ < ½ tried to increase (held by the irreversibility).
    pub healed: u64,
    /// Largest [`crate::model::material::Material::stiffening`] over cells that carry load (g ≥ drag_g_thr).
    pub stiffening: f64,
    /// Cells where the TNH regulariser or the NH J-extension acted is not tracked here.
    #[serde(skip)]
    pub failure: Option<Failure>,
}

impl StepStats {
    pub(super) fn empty() -> Self {
        StepStats {
            min_j_intact: f64::INFINITY,
            min_j: f64::INFINITY,
            ..Default::default()
        }
    }
    pub(super) fn merge(&mut self, o: &StepStats) {
        self.elastic += o.elastic;
        self.surface += o.surface;
        self.kinetic += o.kinetic;
        self.dissipated += o.dissipated;
        self.drag += o.drag;
        self.absorbed += o.absorbed;
        self.min_j_intact = self.min_j_intact.min(o.min_j_intact);
        if o.min_j < self.min_j {
            self.min_j = o.min_j;
            self.min_j_cell = o.min_j_cell;
        }
        if o.vmax > self.vmax {
            self.vmax = o.vmax;
            self.vmax_mass = o.vmax_mass;
            self.vmax_phi = o.vmax_phi;
            self.vmax_node = o.vmax_node;
        }
        self.healed += o.healed;
        self.stiffening = self.stiffening.max(o.stiffening);
        if self.failure.is_none() {
            self.failure = o.failure.clone();
        }
    }
}
