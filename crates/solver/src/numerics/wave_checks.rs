//! What the frozen-φ wave checks share: the unit tests of graded rows and
//! tests/solver/elastodynamics.rs, which includes this file by path (it uses std alone).

/// Time of the peak of a sampled signal, refined by a parabola through the top three samples.
pub fn peak_time(ts: &[f64], vs: &[f64]) -> f64 {
    let k = (1..vs.len() - 1)
        .max_by(|&a, &b| vs[a].total_cmp(&vs[b]))
        .unwrap();
    let (a, b, c) = (vs[k - 1], vs[k], vs[k + 1]);
    let s = 0.5 * (a - c) / (a - 2.0 * b + c);
    ts[k] + s * (ts[k + 1] - ts[k])
}

/// The displacement (u_x, u_y) of the energy checks' pulse at (x, y) from its centre: a Gaussian
/// bump of height 2·10⁻³ and width 2 ξ, u_y half of u_x.
pub fn pulse(x: f64, y: f64) -> (f64, f64) {
    let b = 2e-3 * (-(x * x + y * y) / 4.0).exp();
    (b, 0.5 * b)
}

/// (max − min)/mean of a conserved total's samples.
pub fn spread(totals: impl Iterator<Item = f64>) -> f64 {
    let (mut lo, mut hi, mut sum, mut n) = (f64::MAX, f64::MIN, 0.0, 0.0);
    for tot in totals {
        lo = lo.min(tot);
        hi = hi.max(tot);
        sum += tot;
        n += 1.0;
    }
    (hi - lo) / (sum / n)
}
