//! The observers: what a run measures on its fields on their schedules (the tip, the energy
//! budget, ℓ, the grips, the split and the class) and the record they fill ([`result`]). Read the
//! model and the numerics; the driver runs them.

pub mod analysis;
pub mod budget;
pub mod classify;
pub mod ell;
pub mod grip;
pub mod observe;
pub mod result;
pub mod tip;
