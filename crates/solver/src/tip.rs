//! The crack tip: the front-most point of the φ = ½ contour, interpolated inside cells (SPEC §6).
//!
//! Along every node row the last crossing of φ = ½ from broken (φ < ½) to intact is found by linear
//! interpolation; the row with the largest crossing and its two neighbours are fitted by a parabola
//! x(y), whose vertex gives a sub-cell x_tip and y_tip.

use crate::grid::Grid;

/// A tip position in the grid frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tip {
    pub x: f64,
    pub y: f64,
}

/// The x of the rightmost φ = ½ crossing of every row (`None` where a row has no broken node):
/// the rightmost node with φ < ½, interpolated towards its right neighbour. The grid is scanned
/// column by column from the right (y is contiguous), stopping once every row has been found, so
/// the cost is one pass over φ at most, with no strided access.
fn row_crossings(grid: &Grid, phi: &[f64]) -> Vec<Option<f64>> {
    let ny = grid.ny;
    let mut found: Vec<Option<usize>> = vec![None; ny];
    let mut missing = ny;
    for i in (0..grid.nx).rev() {
        let col = &phi[i * ny..(i + 1) * ny];
        for (&v, f) in col.iter().zip(found.iter_mut()) {
            if v < 0.5 && f.is_none() {
                *f = Some(i);
                missing -= 1;
            }
        }
        if missing == 0 {
            break;
        }
    }
    found
        .iter()
        .enumerate()
        .map(|(j, f)| {
            f.map(|i| {
                let a = phi[grid.idx(i, j)];
                if i + 1 >= grid.nx {
                    return grid.x(i);
                }
                let b = phi[grid.idx(i + 1, j)];
                let t = (0.5 - a) / (b - a);
                grid.x(i) + t.clamp(0.0, 1.0) * grid.h
            })
        })
        .collect()
}

/// Finds the tip, or `None` when no node is broken.
pub fn find_tip(grid: &Grid, phi: &[f64]) -> Option<Tip> {
    let xs = row_crossings(grid, phi);
    let (jm, xm) = xs
        .iter()
        .enumerate()
        .filter_map(|(j, x)| x.map(|x| (j, x)))
        .fold(None, |best: Option<(usize, f64)>, (j, x)| match best {
            Some((_, bx)) if bx >= x => best,
            _ => Some((j, x)),
        })?;
    let y0 = grid.y(jm);
    let (Some(Some(xl)), Some(Some(xu))) =
        (jm.checked_sub(1).map(|k| xs[k]), xs.get(jm + 1).copied())
    else {
        return Some(Tip { x: xm, y: y0 });
    };
    // Parabola through (−h, xl), (0, xm), (h, xu): x = xm + b s + c s².
    let h = grid.h;
    let b = (xu - xl) / (2.0 * h);
    let c = (xu + xl - 2.0 * xm) / (2.0 * h * h);
    if c < 0.0 {
        let s = (-b / (2.0 * c)).clamp(-0.5 * h, 0.5 * h);
        Some(Tip {
            x: xm + b * s + c * s * s,
            y: y0 + s,
        })
    } else {
        Some(Tip { x: xm, y: y0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
