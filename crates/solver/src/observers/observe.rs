//! Observers: what a run measures besides stepping, each on its own schedule, apart from the
//! stepping loop. The tip log is kept by the driver (it steers the treadmill); everything else
//! plugs in through [`Observer`], so a scene pays only for the observers it enables.

use crate::model::scene::Scene;
use crate::model::setup::Setup;
use crate::numerics::state::State;
use crate::observers::result::RunResult;
use serde::{Deserialize, Serialize};

/// One row of the tip log (`tip.csv`): lab-frame positions in ξ, time in ξ/c_s, energies in μξ².
/// Every column after `v` reads as zero where a log lacks it (one written before it existed).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TipSample {
    pub t: f64,
    pub x_tip: f64,
    pub y_tip: f64,
    pub v: f64,
    #[serde(default)]
    pub shift: u64,
    #[serde(default)]
    pub elastic: f64,
    #[serde(default)]
    pub kinetic: f64,
    #[serde(default)]
    pub surface: f64,
    /// Cumulative energy dissipated by the φ dynamics (plus the surface energy of dropped columns).
    #[serde(default)]
    pub dissipated: f64,
    /// Cumulative energy taken by the drag on nearly massless nodes.
    #[serde(default)]
    pub drag: f64,
    /// Cumulative energy (elastic + surface + kinetic) of the columns the treadmill dropped.
    #[serde(default)]
    pub dropped: f64,
    /// Cumulative elastic energy of the pre-strained columns the treadmill appended (W·h each).
    #[serde(default)]
    pub injected: f64,
    /// elastic + kinetic + surface + dissipated + drag + dropped − injected: conserved up to the
    /// discretisation error (no boundary does work).
    #[serde(default)]
    pub total: f64,
    #[serde(default)]
    pub min_j: f64,
    #[serde(default)]
    pub healed: u64,
}

impl TipSample {
    /// The f64 columns, in the order of the struct and of [`TipSample::CSV_HEADER`] (without
    /// `shift` and `healed`, the integers).
    fn floats(&self) -> [f64; 13] {
        [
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
        ]
    }
    /// Writes the sample bit for bit (checkpoints).
    pub fn save(&self, w: &mut crate::checkpoint::Writer) {
        for v in self.floats() {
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
    /// One line of `tip.csv`, in [`TipSample::CSV_HEADER`]'s order (`shift` after `v`).
    pub fn csv_row(&self) -> String {
        let f = self.floats();
        let (before, after) = f.split_at(4);
        let mut row: Vec<String> = before.iter().map(f64::to_string).collect();
        row.push(self.shift.to_string());
        row.extend(after.iter().map(f64::to_string));
        row.push(self.healed.to_string());
        row.join(",")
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

/// Why an observer could not take or write what it measures. Never physics: the run goes on,
/// and the driver logs the error with the observer's name.
#[derive(Debug, thiserror::Error)]
pub enum ObserverError {
    /// A file the observer writes (the streamed tip log, a picture) could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A picture could not be drawn or encoded.
    #[error("{}: {why}", path.display())]
    Render {
        path: std::path::PathBuf,
        why: String,
    },
}

impl ObserverError {
    /// The error of an I/O call on `path`, for `map_err`.
    pub fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> ObserverError + '_ {
        move |source| ObserverError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// A measurement on a schedule. Errors are I/O or similar, never physics ([`ObserverError`]).
pub trait Observer: Send {
    fn name(&self) -> &'static str;
    fn schedule(&self) -> Schedule;
    fn observe(&mut self, view: &View<'_>) -> Result<(), ObserverError>;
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
    fn finish(&mut self, _view: &View<'_>, _result: &mut RunResult) -> Result<(), ObserverError> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_csv_row_is_its_columns_in_the_header_order() {
        let s = TipSample {
            t: 1.5,
            x_tip: 2.0,
            y_tip: -3.25,
            v: 4.0,
            shift: 5,
            elastic: 6.0,
            kinetic: 7.0,
            surface: 8.0,
            dissipated: 9.0,
            drag: 1e-3,
            dropped: 11.0,
            injected: 12.0,
            total: f64::NAN,
            min_j: 0.1,
            healed: 15,
        };
        assert_eq!(
            s.csv_row(),
            "1.5,2,-3.25,4,5,6,7,8,9,0.001,11,12,NaN,0.1,15"
        );
        assert_eq!(
            TipSample::CSV_HEADER.split(',').count(),
            s.csv_row().split(',').count()
        );
    }
}
