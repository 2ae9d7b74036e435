//! The graded rows a scene asks for (`fine_band`, `h_far`, `grading`): the node rows' y, fine
//! (spacing h) in the band |y| ≤ fine_band around the crack line and coarser beyond it, out to
//! the grips. Columns are not graded: the treadmill moves one column of width h at a time.

/// The node rows' y (ξ, grid frame, from −L_y/2 to L_y/2), symmetric about y = 0, which is a row
/// (the crack line): spacing h for |y| ≤ the band's edge (fine_band rounded to whole rows), then
/// growing by `grading` per row up to `h_far`, then `h_far` out to the grips. The coarse spacings
/// are the smallest run of them that reaches L_y/2, all scaled by the one factor (≤ 1, near 1
/// when the coarse part spans many rows) that puts the last row exactly on L_y/2, so no
/// spacing exceeds `h_far`, and neighbouring coarse spacings keep their ratio `grading` (the
/// band's last and the first coarse one: `grading` times that factor).
pub fn graded_rows(h: f64, ly: f64, fine_band: f64, h_far: f64, grading: f64) -> Vec<f64> {
    let nb = (fine_band / h).round() as usize;
    let edge = nb as f64 * h;
    let target = 0.5 * ly - edge;
    let mut coarse = Vec::new();
    let (mut s, mut sum) = (h, 0.0);
    while sum < target {
        s = (s * grading).min(h_far);
        coarse.push(s);
        sum += s;
    }
    let scale = target / sum;
    let mut upper = Vec::with_capacity(nb + coarse.len() + 1);
    // The band's rows as a uniform grid has them: k·h.
    upper.extend((0..=nb).map(|k| k as f64 * h));
    let mut y = edge;
    let last = coarse.len().saturating_sub(1);
    for (k, s) in coarse.into_iter().enumerate() {
        y += s * scale;
        upper.push(if k == last { 0.5 * ly } else { y });
    }
    let mut rows: Vec<f64> = upper.iter().skip(1).rev().map(|&y| -y).collect();
    rows.extend_from_slice(&upper);
    rows
}

/// The cell heights of rows `y`: their differences, where one is h to within rounding (the
/// band's rows are k·h) exactly h, so that band cells compute with the uniform grid's constants.
pub fn spacings(h: f64, y: &[f64]) -> Vec<f64> {
    y.windows(2)
        .map(|w| w[1] - w[0])
        .map(|d| if (d - h).abs() <= 1e-12 * h { h } else { d })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn graded_rows_are_fine_in_the_band_grow_by_at_most_the_grading_and_end_at_the_grips() {
        for &(h, ly, band, far, g) in &[
            (0.1, 300.0, 25.0, 1.0, 1.1),
            (0.25, 40.0, 5.0, 1.0, 1.25),
            (0.1, 60.0, 8.0, 0.5, 1.05),
        ] {
            let y = graded_rows(h, ly, band, far, g);
            let n = y.len();
            assert_eq!(n % 2, 1);
            let mid = n / 2;
            assert_eq!(y[mid], 0.0);
            assert_eq!((y[0], y[n - 1]), (-0.5 * ly, 0.5 * ly));
            for j in 0..n {
                assert_eq!(y[j], -y[n - 1 - j], "symmetric");
            }
            let dy = spacings(h, &y);
            let nb = (band / h).round() as usize;
            for (r, &d) in dy.iter().enumerate() {
                // Cell r spans rows r and r + 1: in the band when both are.
                if r + 1 > mid - nb && r < mid + nb {
                    assert_eq!(d, h, "band row {r}");
                }
                assert!(d <= far * (1.0 + 1e-12) && d > 0.0, "row {r}: {d}");
            }
            for w in dy.windows(2) {
                let ratio = (w[1] / w[0]).max(w[0] / w[1]);
                assert!(ratio <= g * (1.0 + 1e-9), "ratio {ratio} > {g}");
            }
            assert!(dy.iter().cloned().fold(f64::INFINITY, f64::min) >= h * (1.0 - 1e-12));
        }
    }
}
