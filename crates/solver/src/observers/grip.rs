//! The edge checks: a run ends when its crack reaches the top or bottom grip, since a crack that
//! cuts the strip has ended the experiment (the load no longer passes through any tip); and, on
//! graded rows, when broken material comes near the fine band's edge, since beyond it the cells
//! are coarser than h and would no longer resolve the crack.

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
    let k = if g.graded() {
        // Rows within reach of the bottom edge (the rows are symmetric, so of the top's too).
        let y0 = g.y(0);
        (1..=(g.ny - 1) / 2)
            .take_while(|&d| g.y(d) - y0 <= reach + 1e-9)
            .last()
            .unwrap_or(0)
    } else {
        ((reach / g.h + 1e-9).floor() as usize).min((g.ny - 1) / 2)
    };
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
        distance: if g.graded() {
            g.y(d) - g.y(0)
        } else {
            d as f64 * g.h
        },
        top,
    })
}

/// Where broken material first came within `margin` of the fine band's edge |y| = `edge`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BandHit {
    pub t: f64,
    /// Lab-frame x and grid y of the broken node farthest from the crack line (the leftmost
    /// of the farthest), ξ.
    pub x: f64,
    pub y: f64,
}

/// The broken node (φ < ½) with the largest |y| among those with |y| ≥ edge − margin, if any:
/// at equal |y| the lower one and the leftmost. Reads only the rows at |y| ≥ edge − margin.
pub fn band_hit(state: &State, edge: f64, margin: f64) -> Option<BandHit> {
    let g = state.grid;
    let near = edge - margin;
    let rows: Vec<usize> = (0..g.ny).filter(|&j| g.y(j).abs() >= near).collect();
    let mut best: Option<(f64, usize, usize)> = None;
    for i in 0..g.nx {
        let col = &state.f.phi[g.idx(i, 0)..g.idx(i, 0) + g.ny];
        for &j in &rows {
            if col[j] < 0.5 {
                let ay = g.y(j).abs();
                if best.is_none_or(|(b, bj, _)| ay > b || (ay == b && j < bj)) {
                    best = Some((ay, j, i));
                }
            }
        }
    }
    best.map(|(_, j, i)| BandHit {
        t: state.t,
        x: state.lab_x(g.x(i)),
        y: g.y(j),
    })
}

/// Ends a graded run at the first look that finds broken material within `observe.band_margin`
/// of the fine band's edge (built only for graded rows). It looks as often as the tip is
/// measured.
pub struct BandObserver {
    every: u64,
    edge: f64,
    margin: f64,
    hit: Option<BandHit>,
}

impl BandObserver {
    pub fn new(every: u64, edge: f64, margin: f64) -> Self {
        BandObserver {
            every,
            edge,
            margin,
            hit: None,
        }
    }
}

impl Observer for BandObserver {
    fn name(&self) -> &'static str {
        "band"
    }
    fn schedule(&self) -> Schedule {
        Schedule::Steps(self.every)
    }
    fn observe(&mut self, view: &View<'_>) -> Result<(), ObserverError> {
        if self.hit.is_none() {
            self.hit = band_hit(view.state, self.edge, self.margin);
        }
        Ok(())
    }
    fn stop(&self, _view: &View<'_>) -> Option<String> {
        self.hit.map(|h| {
            format!(
                "broken material within {} ξ of the fine band's edge |y| = {} at t = {:.1} \
                 (x = {:.1}, y = {:.2}; observe.band_margin): the cells beyond are coarser than h",
                self.margin, self.edge, h.t, h.x, h.y
            )
        })
    }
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

    #[test]
    fn broken_material_near_the_fine_band_edge_is_found_and_not_inside_the_band() {
        let y = crate::model::grading::graded_rows(0.25, 40.0, 6.0, 1.0, 1.25);
        let mut s = State::intact(Grid::with_rows(41, 0.25, y), 0.01);
        let g = s.grid;
        let row = |y: f64| (0..g.ny).find(|&j| (g.y(j) - y).abs() < 1e-9).unwrap();
        // A crack along y = 0 and a branch up to y = 2.75: inside the band, beyond reach.
        for i in 0..20 {
            s.f.phi[g.idx(i, row(0.0))] = 0.0;
        }
        s.f.phi[g.idx(15, row(2.75))] = 0.1;
        assert_eq!(band_hit(&s, 6.0, 3.0), None);
        // A branch at y = −3: 3 ξ from the edge, found; the other, at 3.25, farther out wins.
        s.f.phi[g.idx(12, row(-3.0))] = 0.2;
        let hit = band_hit(&s, 6.0, 3.0).expect("within 3 ξ");
        assert_eq!((hit.x, hit.y), (3.0, -3.0));
        s.f.phi[g.idx(9, row(3.25))] = 0.4;
        assert_eq!(band_hit(&s, 6.0, 3.0).unwrap().y, 3.25);
        // Grip reach on graded rows counts ξ, not rows.
        let top = g.ny - 1;
        let d = g.y(top) - g.y(top - 1);
        assert!(d > 0.9, "{d}");
        s.f.phi[g.idx(5, top - 1)] = 0.0;
        assert!(grip_hit(&s, 0.99 * d).is_none());
        let hit = grip_hit(&s, d).expect("within reach of the top");
        assert!(hit.top && (hit.distance - d).abs() < 1e-12, "{hit:?}");
    }
}
