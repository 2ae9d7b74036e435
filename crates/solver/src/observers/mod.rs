//! The observers: what a run measures on its fields on their schedules (the tip, the energy
//! budget, ℓ, the grips, the split and the class) and the record they fill ([`result`]). Read the
//! model and the numerics; the driver runs them.

pub mod analysis;
pub mod budget;
pub mod classify;
pub mod ell;
pub mod grip;
pub mod observe;
pub mod outcome;
pub mod result;
pub mod tip;

use crate::model::scene::Scene;
use observe::Observer;

/// The observers a scene enables through `[observe]`, added by [`crate::run`] before any the caller
/// passes. A disabled observer is not built, so it costs nothing. Always on: the energy budget
/// and Γ (O(L_y) work per look), the split check (O(cells) every `split_every`) and the classifier
/// (at the end only, after the split check it reads). ℓ is on unless `ell_every = 0`, the grip
/// check (O(L_x) per look, with the tip) unless `stop_at_grip = 0`.
pub fn builtin_observers(scene: &Scene) -> Vec<Box<dyn Observer>> {
    let o = &scene.observe;
    let mut v: Vec<Box<dyn Observer>> = vec![Box::new(
        crate::observers::budget::BudgetObserver::new(o.tip_every as u64),
    )];
    v.push(Box::new(crate::observers::classify::SplitObserver::new(
        o.split_every,
        scene.classify.min_branch_length,
        o.stop_after_split,
    )));
    if o.stop_at_grip > 0.0 {
        v.push(Box::new(crate::observers::grip::GripObserver::new(
            o.tip_every as u64,
            o.stop_at_grip,
        )));
    }
    if scene.graded() {
        v.push(Box::new(crate::observers::grip::BandObserver::new(
            o.tip_every as u64,
            scene.band_edge(),
            o.band_margin,
        )));
    }
    if o.ell_every > 0.0 {
        v.push(Box::new(crate::observers::ell::EllObserver::new(
            o.ell_every,
            crate::observers::ell::EllParams {
                radius: o.ell_radius,
                seed_radius: o.ell_seed_radius,
                phi_min: o.ell_phi_min,
            },
        )));
    }
    v.push(Box::new(crate::observers::classify::ClassifyObserver::new(
        scene.classify.clone(),
    )));
    v
}
