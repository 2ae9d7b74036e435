//! The time stepper: one step of the variational Q1 discretisation (SPEC §2, §5), generic over the
//! material so each law gets its own loop.
//!
//! The discrete energy is U = Σ_cells Σ_q w_q [½κ|∇φ_q|² + g(φ_q)(e(H_q) − e_c)] with 2×2 Gauss
//! points, T = ½ Σ_a |p_a|²/m_a with the mass lumped from the same quadrature,
//! m_a = max(Σ_q w_q g(φ_q) N_a(x_q), g_floor A_a). Forces are −∂U/∂u_a; the φ residual is
//! ∂(U − T)/∂φ_a, so D_q = e_q − e_c − ½|v|²_q carries the kinetic term. Leapfrog on (u, p):
//! p ← p + Δt f(uⁿ, φⁿ); u ← u + Δt p/m. φ takes n_sub explicit sub-steps whose stabilising
//! reaction part is implicit with its row sum (SPEC §9, item 1):
//! φ_a ← φ_a − Δt_φ χ R_a / (A_a + Δt_φ χ Σ_q w_q max(0, g″(φ_q) D_q) N_a(x_q)).
//!
//! The step adapts to the material's stiffening (the driver lowers Δt to Δt_base/√s over cells
//! that carry load, g ≥ drag_g_thr). Light cells are left out of that — a wide-open broken band
//! of a stiffening law would otherwise stall the run — and instead their nodes are mass-scaled:
//! m_a ≥ Σ_q w_q g(φ_q) N_a s_c / s_allow, with s_c the cell's stiffening and
//! s_allow = (Δt_base/Δt)², which keeps ω Δt inside the stability limit. Broken material has no
//! physical inertia to speak of, so this only slows the motion of nodes that carry no load.
//!
//! One pass does everything: node columns are split into fixed-width chunks run in parallel, and
//! each chunk rolls a pair of cell-column buffers and gathers every node's sum from its four cells
//! in a fixed order. The chunk width does not depend on the thread count, so results are
//! bit-identical for any number of threads. New values go to a second set of fields (double
//! buffering), since neighbouring chunks read the old ones.
//!
//! Where each part lives: `params` (what a step takes and reports), `quiet` (the blocks that may
//! skip φ work), `element` (the cell's element on lanes: corners, points, gradients, scatter),
//! `cell` (the cell kernel, the quiet cells' expanded path among it), `expanded` (the expansion's
//! algebra), `node` (the gather and the leapfrog update), `phi` (the φ sub-steps and the D_q they
//! read), `ops` (the operations a step asks for, and the bound they give), `scratch` (what a
//! chunk keeps between steps), `isa` (the main pass compiled per
//! instruction set, and the dispatch) and `driver` ([`Stepper`]). The per-block kernels are
//! `#[inline(always)]`, so that they are compiled inside the `#[target_feature]` functions `isa`
//! makes; a kernel left out of line runs every lane operation as a call (`.ci/lane-calls.sh`).

mod cell;
mod driver;
mod element;
mod expanded;
mod isa;
mod node;
mod ops;
mod params;
mod phi;
mod quiet;
mod scratch;
#[cfg(test)]
pub(crate) mod tests;

pub use driver::Stepper;
pub use expanded::EXPANSION_TAU;
pub use isa::Isa;
pub use ops::{bound_seconds, throughput, Census, Ops, PathOps, Throughput, NH_OPS};
pub use params::{Failure, StepParams, StepStats};

use crate::lanes::LANES;

/// Node columns per parallel chunk (fixed, for determinism across thread counts). Each chunk
/// computes the cell column left of its first node column again (its halo), so the width sets that
/// overhead: 32 halves 16's (docs/performance.md). The width changes no field, only how the energy
/// ledger's sums are grouped (≈ 10⁻¹⁵).
const CHUNK: usize = 32;

/// Quantities a cell gives its corners.
const FX: usize = 0;
const FY: usize = 1;
const MASS: usize = 2;
const MS: usize = 3;
const RES: usize = 4;
const POS: usize = 5;
const NQ: usize = 6;
/// Padding of the per-column scratch arrays, so that every lane load stays in bounds.
const PAD: usize = 2 * LANES;
/// A φ update that lands within 10⁻¹² of 1 lands on 1 (g changes by 6·10⁻²⁴ there). Without it
/// the φ profile's exponential tail, and round-off, leave φ = 1 − tiny over most of the box,
/// and no block would be [`Quiet`].
const PHI_SNAP: f64 = 1.0 - 1e-12;
