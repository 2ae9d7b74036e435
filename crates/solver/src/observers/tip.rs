//! The crack tip: the front-most point of the φ = ½ contour, interpolated inside cells (SPEC §6).
//!
//! Along every node row the last crossing of φ = ½ from broken (φ < ½) to intact is found by linear
//! interpolation; the row with the largest crossing and its two neighbours are fitted by a parabola
//! x(y), whose vertex gives a sub-cell x_tip and y_tip.

use crate::numerics::grid::Grid;

/// A tip position in the grid frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tip {
    pub x: f64,
    pub y: f64,
}

/// The x of row j's rightmost φ = ½ crossing, searching leftwards from node column `from`
/// (`None` where the row has no broken node there): the rightmost node with φ < ½, interpolated
/// towards its right neighbour (which is intact, so 0 < t ≤ 1).
fn row_crossing(grid: &Grid, phi: &[f64], j: usize, from: usize) -> Option<f64> {
    let i = (0..=from).rev().find(|&i| phi[grid.idx(i, j)] < 0.5)?;
    let a = phi[grid.idx(i, j)];
    if i + 1 >= grid.nx {
        return Some(grid.x(i));
    }
    let b = phi[grid.idx(i + 1, j)];
    let t = (0.5 - a) / (b - a);
    Some(grid.x(i) + t.clamp(0.0, 1.0) * grid.h)
}

/// Finds the tip, or `None` when no node is broken.
///
/// The front-most crossing is in the rightmost node column with a broken node: a row whose last
/// broken node is further left crosses at most at that column's x, and every row broken in it
/// crosses beyond. So the scan stops at that column (columns are contiguous), and only the
/// front row's two neighbours are followed further left.
pub fn find_tip(grid: &Grid, phi: &[f64]) -> Option<Tip> {
    let ny = grid.ny;
    let front = (0..grid.nx)
        .rev()
        .find(|&i| phi[i * ny..(i + 1) * ny].iter().any(|&v| v < 0.5))?;
    // The first row with the largest crossing in the front column.
    let (jm, xm) = first_largest(
        (0..ny)
            .filter(|&j| phi[grid.idx(front, j)] < 0.5)
            .filter_map(|j| row_crossing(grid, phi, j, front).map(|x| (j, x))),
    )?;
    let neighbour = |j: Option<usize>| {
        j.filter(|&j| j < ny)
            .and_then(|j| row_crossing(grid, phi, j, front))
    };
    let (xl, xu) = (neighbour(jm.checked_sub(1)), neighbour(Some(jm + 1)));
    Some(vertex(grid, jm, xm, xl, xu))
}

/// The first (row, crossing) with the largest crossing.
fn first_largest(rows: impl Iterator<Item = (usize, f64)>) -> Option<(usize, f64)> {
    rows.fold(None, |best, (j, x)| match best {
        Some((_, bx)) if bx >= x => best,
        _ => Some((j, x)),
    })
}

/// The tip from the front row jm's crossing xm and its neighbours' (`None` where a neighbour
/// has none): the vertex of the parabola x(y) through the three, within half a row of jm, or
/// the front row's crossing where the three do not bend backwards.
fn vertex(grid: &Grid, jm: usize, xm: f64, xl: Option<f64>, xu: Option<f64>) -> Tip {
    let y0 = grid.y(jm);
    let (Some(xl), Some(xu)) = (xl, xu) else {
        return Tip { x: xm, y: y0 };
    };
    // Parabola through (−dl, xl), (0, xm), (du, xu): x = xm + b s + c s² (dl = du = h on a
    // uniform grid).
    let h = grid.h;
    let (dl, du) = if grid.graded() {
        (y0 - grid.y(jm - 1), grid.y(jm + 1) - y0)
    } else {
        (h, h)
    };
    let (b, c) = if grid.graded() {
        let (sl, su) = ((xm - xl) / dl, (xu - xm) / du);
        let c = (su - sl) / (dl + du);
        (su - c * du, c)
    } else {
        ((xu - xl) / (2.0 * h), (xu + xl - 2.0 * xm) / (2.0 * h * h))
    };
    if c < 0.0 {
        let s = (-b / (2.0 * c)).clamp(-0.5 * dl, 0.5 * du);
        Tip {
            x: xm + b * s + c * s * s,
            y: y0 + s,
        }
    } else {
        Tip { x: xm, y: y0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The definition, row by row over the whole grid: what [`find_tip`]'s early stop must equal.
    fn tip_by_every_row(grid: &Grid, phi: &[f64]) -> Option<Tip> {
        let xs: Vec<Option<f64>> = (0..grid.ny)
            .map(|j| row_crossing(grid, phi, j, grid.nx - 1))
            .collect();
        let (jm, xm) = first_largest(xs.iter().enumerate().filter_map(|(j, x)| x.map(|x| (j, x))))?;
        let xl = jm.checked_sub(1).and_then(|k| xs[k]);
        Some(vertex(grid, jm, xm, xl, xs.get(jm + 1).copied().flatten()))
    }

    proptest! {
        /// Ragged fronts (each row broken up to its own column, with random φ values and
        /// unbroken rows), so neighbours of the front row often end further left.
        #[test]
        fn the_early_stop_finds_the_tip_the_full_scan_finds(
            ends in proptest::collection::vec(proptest::option::of(0usize..30), 12),
            vals in proptest::collection::vec(0.0f64..1.0, 30 * 12),
        ) {
            let grid = Grid::new(30, 12, 0.25);
            let mut phi = vec![1.0; grid.nodes()];
            for (j, end) in ends.iter().enumerate() {
                for i in 0..=end.unwrap_or(0) {
                    let v = vals[grid.idx(i, j)];
                    phi[grid.idx(i, j)] = if *end == Some(i) { 0.49 * v } else { v };
                }
            }
            prop_assert_eq!(find_tip(&grid, &phi), tip_by_every_row(&grid, &phi));
        }
    }

    #[test]
    fn tip_of_a_parabolic_front_is_found_between_rows() {
        let grid = Grid::new(81, 41, 0.25);
        let (xt, yt) = (12.3, 0.37);
        let mut phi = vec![1.0; grid.nodes()];
        for i in 0..grid.nx {
            for j in 0..grid.ny {
                let (x, y) = (grid.x(i), grid.y(j));
                // broken where x < xt − (y − yt)², a smooth front
                let d = xt - (y - yt).powi(2) - x;
                phi[grid.idx(i, j)] = (0.5 - d).clamp(0.0, 1.0);
            }
        }
        let t = find_tip(&grid, &phi).unwrap();
        assert!((t.x - xt).abs() < 0.02, "{t:?}");
        assert!((t.y - yt).abs() < 0.02, "{t:?}");
    }
}
