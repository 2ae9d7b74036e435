//! The time of a sampled signal's peak, for the wave-speed checks: the unit tests of graded rows
//! and tests/solver/elastodynamics.rs, which includes this file by path (it uses std alone).

/// Time of the peak of a sampled signal, refined by a parabola through the top three samples.
pub fn peak_time(ts: &[f64], vs: &[f64]) -> f64 {
    let k = (1..vs.len() - 1)
        .max_by(|&a, &b| vs[a].total_cmp(&vs[b]))
        .unwrap();
    let (a, b, c) = (vs[k - 1], vs[k], vs[k + 1]);
    let s = 0.5 * (a - c) / (a - 2.0 * b + c);
    ts[k] + s * (ts[k + 1] - ts[k])
}
