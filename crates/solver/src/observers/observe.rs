//! Observers: what a run measures besides stepping, each on its own schedule, apart from the
//! stepping loop. The tip log is kept by the driver (it steers the treadmill); everything else
//! plugs in through [`Observer`], so a scene pays only for the observers it enables.

use crate::model::scene::{Scene, SceneError};
use crate::model::setup::Setup;
use crate::numerics::state::State;
use crate::observers::result::RunResult;
use serde::{Deserialize, Serialize};

/// Schedules and switches of the observers (`[observe]` in a scene file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserveConfig {
    /// Steps between tip measurements (also the treadmill's cadence).
    pub tip_every: u32,
    /// Window (ξ/c_s) of the backward difference that smooths v = dx_tip/dt.
    pub v_window: f64,
    /// Time (ξ/c_s) between looks for tip splitting in the φ field; 0 looks only at the end.
    pub split_every: f64,
    /// Time (ξ/c_s) a run goes on after the split check first sees a tip-split, then it ends
    /// (completed, the reason says why); 0 runs on to t_end. The class and the measurements of a
    /// split run come from the crack before the split, so the rest of the run only grows the
    /// branches. Scenes stored before the key existed ran on: they read as 0
    /// ([`crate::Scene::upgrade_canonical`]).
    pub stop_after_split: f64,
    /// Distance (ξ) from the top or bottom edge at which broken material (φ < ½) ends the run
    /// (completed, the reason says where): a crack that reaches a grip has cut the strip, and
    /// what follows is the grip's, not the crack's (SVK runs that go on fail there).
    /// 0 runs on. Scenes stored before the key existed ran on: they read as 0.
    pub stop_at_grip: f64,
    /// Time (ξ/c_s) between samples of ℓ over the final window; 0 switches ℓ off.
    pub ell_every: f64,
    /// Half-side (ξ) of the square around the tip where the nonlinear region of ℓ is sought.
    pub ell_radius: f64,
    /// Radius (ξ) around the tip within which the nonlinear region must start.
    pub ell_seed_radius: f64,
    /// Least φ of material counted as intact for ℓ (SPEC §3: ½).
    pub ell_phi_min: f64,
}

impl Default for ObserveConfig {
    fn default() -> Self {
        ObserveConfig {
            tip_every: 10,
            v_window: 2.0,
            split_every: 5.0,
            stop_after_split: 20.0,
            stop_at_grip: 1.0,
            ell_every: 2.0,
            ell_radius: 50.0,
            ell_seed_radius: 2.0,
            ell_phi_min: 0.5,
        }
    }
}

impl ObserveConfig {
    pub fn validate(&self) -> Result<(), SceneError> {
        if !(self.tip_every >= 1 && self.tip_every <= 100_000) {
            return Err(crate::model::scene::range_error(
                "observe.tip_every",
                self.tip_every,
                "1 ≤ tip_every ≤ 100000 (steps)",
            ));
        }
        if !(self.v_window > 0.0 && self.v_window <= 1000.0) {
            return Err(crate::model::scene::range_error(
                "observe.v_window",
                self.v_window,
                "0 < v_window ≤ 1000 (ξ/c_s)",
            ));
        }
        for (key, v) in [
            ("observe.split_every", self.split_every),
            ("observe.stop_after_split", self.stop_after_split),
            ("observe.stop_at_grip", self.stop_at_grip),
            ("observe.ell_every", self.ell_every),
        ] {
            if !(0.0..=1e6).contains(&v) {
                return Err(crate::model::scene::range_error(
                    key,
                    v,
                    "0 ≤ value ≤ 1e6 (ξ/c_s; 0 = off)",
                ));
            }
        }
        if !(self.ell_radius > 0.0 && self.ell_radius <= 1e4) {
            return Err(crate::model::scene::range_error(
                "observe.ell_radius",
                self.ell_radius,
                "0 < ell_radius ≤ 1e4 (ξ)",
            ));
        }
        if !(self.ell_seed_radius > 0.0 && self.ell_seed_radius <= self.ell_radius) {
            return Err(crate::model::scene::range_error(
                "observe.ell_seed_radius",
                self.ell_seed_radius,
                "0 < ell_seed_radius ≤ ell_radius (ξ)",
            ));
        }
        if !(self.ell_phi_min >= 0.5 && self.ell_phi_min < 1.0) {
            return Err(crate::model::scene::range_error(
                "observe.ell_phi_min",
                self.ell_phi_min,
                "0.5 ≤ ell_phi_min < 1",
            ));
        }
        Ok(())
    }
}

/// One row of the tip log (`tip.csv`): lab-frame positions in ξ, time in ξ/c_s, energies in μξ².
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TipSample {
    pub t: f64,
    pub x_tip: f64,
    pub y_tip: f64,
    pub v: f64,
    pub shift: u64,
    pub elastic: f64,
    pub kinetic: f64,
    pub surface: f64,
    /// Cumulative energy dissipated by the φ dynamics (plus the surface energy of dropped columns).
    pub dissipated: f64,
    /// Cumulative energy taken by the drag on nearly massless nodes.
    pub drag: f64,
    /// Cumulative energy (elastic + surface + kinetic) of the columns the treadmill dropped.
    pub dropped: f64,
    /// Cumulative elastic energy of the pre-strained columns the treadmill appended (W·h each).
    pub injected: f64,
    /// elastic + kinetic + surface + dissipated + drag + dropped − injected: conserved up to the
    /// discretisation error (no boundary does work).
    pub total: f64,
    pub min_j: f64,
    pub healed: u64,
}

impl TipSample {
    /// Writes the sample bit for bit (checkpoints).
    pub fn save(&self, w: &mut crate::checkpoint::Writer) {
        for v in [
            self.t,
            self.x_tip,
            self.y_tip,
            self.v,
            self.elastic,
            self.kinetic,
            self.surface,
            self.dissipated,
            self.drag,
            self.dropped,
            self.injected,
            self.total,
            self.min_j,
        ] {
            w.f64(v);
        }
        w.u64(self.shift);
        w.u64(self.healed);
    }
    /// Reads what [`TipSample::save`] wrote.
    pub fn load(
        r: &mut crate::checkpoint::Reader<'_>,
    ) -> Result<Self, crate::checkpoint::CheckpointError> {
        let mut f = [0.0; 13];
        for x in f.iter_mut() {
            *x = r.f64()?;
        }
        let [t, x_tip, y_tip, v, elastic, kinetic, surface, dissipated, drag, dropped, injected, total, min_j] =
            f;
        Ok(TipSample {
            t,
            x_tip,
            y_tip,
            v,
            shift: r.u64()?,
            elastic,
            kinetic,
            surface,
            dissipated,
            drag,
            dropped,
            injected,
            total,
            min_j,
            healed: r.u64()?,
        })
    }

    pub const CSV_HEADER: &'static str =
        "t,x_tip,y_tip,v,shift,elastic,kinetic,surface,dissipated,drag,dropped,injected,total,min_j,healed";
    pub fn csv_row(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            self.t,
            self.x_tip,
            self.y_tip,
            self.v,
            self.shift,
            self.elastic,
            self.kinetic,
            self.surface,
            self.dissipated,
            self.drag,
            self.dropped,
            self.injected,
            self.total,
            self.min_j,
            self.healed
        )
    }
}

/// What an observer sees: the scene, its derived constants, the state and the tip log so far.
pub struct View<'a> {
    pub scene: &'a Scene,
    pub setup: &'a Setup,
    pub state: &'a State,
    pub tips: &'a [TipSample],
}

/// When an observer runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Schedule {
    /// Every n steps.
    Steps(u64),
    /// Every Δt of simulated time (the first step at or after each multiple).
    Time(f64),
}

/// A measurement on a schedule. Errors are I/O or similar, never physics: the run records them.
pub trait Observer: Send {
    fn name(&self) -> &'static str;
    fn schedule(&self) -> Schedule;
    fn observe(&mut self, view: &View<'_>) -> Result<(), String>;
    /// Writes the observer's state into a checkpoint (observers that keep samples must, so that a
    /// resumed run ends bit for bit as an uninterrupted one).
    fn save(&self, _w: &mut crate::checkpoint::Writer) {}
    /// Reads back what [`Observer::save`] wrote.
    fn load(
        &mut self,
        _r: &mut crate::checkpoint::Reader<'_>,
    ) -> Result<(), crate::checkpoint::CheckpointError> {
        Ok(())
    }
    /// Asked after every step the observers ran on: `Some(reason)` ends the run there (completed),
    /// with that reason.
    fn stop(&self, _view: &View<'_>) -> Option<String> {
        None
    }
    /// Called once at the end; fills the fields of the result the observer owns.
    fn finish(&mut self, _view: &View<'_>, _result: &mut RunResult) -> Result<(), String> {
        Ok(())
    }
}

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
