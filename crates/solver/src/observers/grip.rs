//! The grip check: a run ends when its crack reaches the top or bottom grip, since a crack that
//! cuts the strip has ended the experiment (the load no longer passes through any tip).

use crate::numerics::state::State;
use crate::observers::observe::{Observer, ObserverError, Schedule, View};

/// Where broken material first came within reach of a grip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GripHit {
    pub t: f64,
    /// Lab-frame x of the broken node nearest the grip (the leftmost of the nearest), ξ.
    pub x: f64,
    /// Its distance from the edge, ξ.
    pub distance: f64,
    pub top: bool,
}

/// The broken node (φ < ½) nearest the top or bottom edge, if one lies within `reach` ξ of it:
/// at equal distance the bottom edge before the top and the leftmost node. Reads the k rows
/// within reach at each end of every column (contiguous in memory): O(n_x k).
pub fn grip_hit(state: &State, reach: f64) -> Option<GripHit> {
    let g = state.grid;
    let k = ((reach / g.h + 1e-9).floor() as usize).min((g.ny - 1) / 2);
    // (rows from the edge, top, column) of the nearest broken node so far.
    let mut best: Option<(usize, bool, usize)> = None;
    for i in 0..g.nx {
        let col = &state.f.phi[g.idx(i, 0)..g.idx(i, 0) + g.ny];
        let bottom = (0..=k).find(|&d| col[d] < 0.5).map(|d| (d, false));
        let top = (0..=k)
            .find(|&d| col[g.ny - 1 - d] < 0.5)
            .map(|d| (d, true));
        for (d, is_top) in [bottom, top].into_iter().flatten() {
            if best.is_none_or(|(bd, bt, _)| (d, is_top) < (bd, bt)) {
                best = Some((d, is_top, i));
            }
        }
    }
    best.map(|(d, top, i)| GripHit {
        t: state.t,
        x: state.lab_x(g.x(i)),
        distance: d as f64 * g.h,
        top,
    })
}

/// Ends the run at the first look that finds broken material within `reach` ξ of a grip
/// (`observe.stop_at_grip`; the observer is not built when it is 0). It looks as often as the tip
/// is measured.
pub struct GripObserver {
    every: u64,
    reach: f64,
    hit: Option<GripHit>,
}

impl GripObserver {
    pub fn new(every: u64, reach: f64) -> Self {
        GripObserver {
            every,
            reach,
            hit: None,
        }
    }
}

impl Observer for GripObserver {
    fn name(&self) -> &'static str {
        "grip"
    }
    fn schedule(&self) -> Schedule {
        Schedule::Steps(self.every)
    }
    fn observe(&mut self, view: &View<'_>) -> Result<(), ObserverError> {
        if self.hit.is_none() {
            self.hit = grip_hit(view.state, self.reach);
        }
        Ok(())
    }
    fn stop(&self, _view: &View<'_>) -> Option<String> {
        self.hit.map(|h| {
            format!(
                "a crack reached the {} grip at t = {:.1} (x = {:.1}, {:.2} ξ from the edge, \
                 observe.stop_at_grip = {}): the strip is cut",
                if h.top { "top" } else { "bottom" },
                h.t,
                h.x,
                h.distance,
                self.reach
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numerics::grid::Grid;

    #[test]
    fn broken_material_is_found_within_reach_of_either_grip_and_not_beyond() {
        // 20 × 10 ξ² at h = 0.5, intact, the treadmill 4 columns on.
        let mut s = State::intact(Grid::new(41, 21, 0.5), 0.01);
        s.shift = 4;
        assert_eq!(grip_hit(&s, 2.0), None);
        let g = s.grid;
        // Five rows (2.5 ξ) below the top edge: out of reach of 2 ξ, within 2.5.
        s.f.phi[g.idx(7, g.ny - 6)] = 0.2;
        assert_eq!(grip_hit(&s, 2.0), None);
        let hit = grip_hit(&s, 2.5).expect("within 2.5 ξ");
        assert!(
            hit.top && hit.distance == 2.5 && hit.x == s.lab_x(3.5),
            "{hit:?}"
        );
        // Nearer the bottom edge: that one is the nearest now; φ = ½ is not broken.
        s.f.phi[g.idx(3, 2)] = 0.5;
        assert!(grip_hit(&s, 2.5).unwrap().top);
        s.f.phi[g.idx(3, 2)] = 0.49;
        let hit = grip_hit(&s, 2.5).unwrap();
        assert!(
            !hit.top && hit.distance == 1.0 && hit.x == s.lab_x(1.5),
            "{hit:?}"
        );
    }
}
