//! What a tip trace measures (SPEC §6): the propagation distance, v(d), the steady velocity over
//! the final window, the end of the start-up transient, and the oscillation of y_tip as a function
//! of x_tip — where it ran, its amplitude, wavelength, number of periods, onset distance and the
//! velocity at onset v_c. Pure functions on [`TipSample`]s; no state, no plotting.
//!
//! **The start-up transient** ([`settle_time`]) is found from the trace itself: the seed relaxes,
//! the crack accelerates and, when the seed was kicked, turns and slows once more while the kick's
//! effect decays. The speed s(x) is the mean over the preceding `min_window_distance` of the
//! advancing front (a stretch longer than the kick's dip and than one wavelength, so an oscillation
//! of v does not move it); the transient ends at the first point where s comes within `v_arrest`
//! of its largest value over the run: the tip speed has reached its plateau. A crack that never
//! runs (s ≤ v_arrest everywhere) or never covers that stretch has no transient to remove.
//!
//! **The oscillation** is read off the advancing front after the transient (samples where x_tip
//! exceeds every earlier x_tip), twice, from two first mean paths, and the reading whose chain
//! (below) holds more crossings is kept. One is piecewise linear: a least-squares line
//! y = a + b x over the final window's length at the end and over each stretch of the same length
//! before it, so a slow drift of the crack is not an oscillation. The other is a moving average
//! over `min_window_distance` (twice the paper's smallest wavelength), which follows a drift
//! within a stretch and keeps a wander longer than the wave from making the chain, but takes a
//! wave longer than itself for drift; within half that of either end, where the average has no
//! full window, it is the lines. The residual r = y − mean path is
//! cut into half-periods by its crossings of zero with hysteresis ±θ, θ = hysteresis_fraction ·
//! amp_threshold, so that noise and grid locking (|r| ≲ h/2) make no crossings. An oscillation is a
//! chain of crossings anywhere after the transient whose half-periods all lie within gap_factor of
//! the chain's median, over at least one period, with ½ (max r − min r) ≥ amp_threshold between
//! its first and last crossing; of several, the one with the most crossings (the later on a tie).
//! Once a chain gives a wavelength λ₀, the mean path becomes a moving average over λ₀ (which
//! removes the wave exactly), the last stretch's line, used within λ₀/2 of the end, is refitted
//! together with the wave (a fractional period would tilt a plain line), and the chain is found
//! again. Its measurements:
//! - amplitude A = ½ (max r − min r) between the chain's first and last crossing;
//! - periods = (n − 1)/2 for n crossings in the chain;
//! - wavelength λ = 2 (x_last − x_first)/(n − 1), reported only with ≥ min_periods_wavelength
//!   periods, so a λ from half a period is never reported;
//! - onset: the first point of the front, searched from one wavelength before the chain's first
//!   crossing, where the residual's half peak-to-peak over the preceding half wavelength reaches
//!   θ; reported as a distance d from x_tip(0), and v_c = v at that point of the front. The mean
//!   path is uncertain within λ/2 of the onset, so the onset is resolved to about λ/4;
//! - its stretch: the times and x_tip of the chain's first and last crossing.
//!
//! Without an oscillation the amplitude is that of the final window (½ peak-to-peak about its
//! line) and the periods are those its crossings make.

use crate::model::observing::ClassifyConfig;
use crate::observers::observe::TipSample;
use crate::observers::result::Stretch;
use serde::{Deserialize, Serialize};

/// The measurements of one trace. Lengths in ξ, speeds in c_s; `None` where a quantity does not
/// exist.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TraceAnalysis {
    /// d = x_tip(end) − x_tip(0).
    pub distance: Option<f64>,
    /// Mean speed over the final window, Δx_tip/Δt.
    pub v_steady: Option<f64>,
    /// Propagation within the final window.
    pub window_distance: f64,
    /// Start time of the final window.
    pub window_start: f64,
    /// Half peak-to-peak of y_tip about its line over the final window.
    pub window_amplitude: Option<f64>,
    /// End of the start-up transient ([`settle_time`]).
    pub settled: Option<f64>,
    /// Where the oscillation ran, after the transient; `None` without one. With it, the amplitude,
    /// wavelength, periods and onset below are its own; without, the amplitude is the final
    /// window's.
    pub oscillation: Option<Stretch>,
    pub amplitude: Option<f64>,
    pub wavelength: Option<f64>,
    pub periods: Option<f64>,
    pub onset_distance: Option<f64>,
    pub v_onset: Option<f64>,
    /// The tip was not found at the end (no broken material left).
    pub tip_lost: bool,
}

/// The curve v(d) of Fig. 1c: (d = x_tip − x_tip(0), v) for every sample with a tip.
pub fn velocity_curve(tips: &[TipSample]) -> Vec<(f64, f64)> {
    let Some(x0) = tips.iter().map(|s| s.x_tip).find(|x| x.is_finite()) else {
        return Vec::new();
    };
    tips.iter()
        .filter(|s| s.x_tip.is_finite())
        .map(|s| (s.x_tip - x0, s.v))
        .collect()
}

/// The start time of the final window: (1 − fraction) of the way from the first to the last sample.
pub fn window_start(tips: &[TipSample], fraction: f64) -> f64 {
    match (tips.first(), tips.last()) {
        (Some(a), Some(b)) => b.t - fraction * (b.t - a.t),
        _ => 0.0,
    }
}

/// Least-squares line y = a + b x.
pub fn linear_fit(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    if x.is_empty() {
        return (0.0, 0.0);
    }
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
    }
    let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    (my - b * mx, b)
}

/// The line of a least-squares fit y = c0 + c1 x + a sin kx + b cos kx: the mean path of a
/// wave of known wavenumber k, free of the tilt a plain line picks up from a fractional period.
pub fn line_under_wave(x: &[f64], y: &[f64], k: f64) -> Option<(f64, f64)> {
    if x.len() < 5 {
        return None;
    }
    let x0 = x[0];
    let mut m = [[0.0f64; 5]; 4];
    for (&xi, &yi) in x.iter().zip(y) {
        let b = [1.0, xi - x0, (k * xi).sin(), (k * xi).cos()];
        for r in 0..4 {
            for c in 0..4 {
                m[r][c] += b[r] * b[c];
            }
            m[r][4] += b[r] * yi;
        }
    }
    // Gaussian elimination with partial pivoting on the 4×4 normal equations.
    for col in 0..4 {
        let p = (col..4).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))?;
        m.swap(col, p);
        if m[col][col].abs() < 1e-12 {
            return None;
        }
        let pivot = m[col];
        for (r, row) in m.iter_mut().enumerate() {
            if r != col {
                let f = row[col] / pivot[col];
                for (x, p) in row.iter_mut().zip(pivot).skip(col) {
                    *x -= f * p;
                }
            }
        }
    }
    let c1 = m[1][4] / m[1][1];
    let c0 = m[0][4] / m[0][0] - c1 * x0;
    Some((c0, c1))
}

/// Positions of the zero crossings of r(x) that carry it from below −θ to above +θ or back.
/// Each is interpolated linearly at the last sign change before the band was left.
pub fn crossings(x: &[f64], r: &[f64], theta: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut state = 0i8;
    let mut last_zero: Option<f64> = None;
    for k in 0..r.len() {
        if k > 0 && (r[k - 1] <= 0.0) != (r[k] <= 0.0) {
            let t = r[k - 1] / (r[k - 1] - r[k]);
            last_zero = Some(x[k - 1] + t * (x[k] - x[k - 1]));
        }
        let side = if r[k] > theta {
            1
        } else if r[k] < -theta {
            -1
        } else {
            0
        };
        if side != 0 && side != state {
            if state != 0 {
                if let Some(z) = last_zero {
                    out.push(z);
                }
            }
            state = side;
        }
    }
    out
}

/// y − its moving average over `width` of x (the samples within ±width/2 of each point), where
/// that window lies inside the trace; `fallback` within width/2 of either end.
fn moving_residual(x: &[f64], y: &[f64], width: f64, fallback: &[f64]) -> Vec<f64> {
    let (Some(&x0), Some(&x1)) = (x.first(), x.last()) else {
        return Vec::new();
    };
    let half = 0.5 * width;
    let (mut lo, mut hi, mut sum) = (0usize, 0usize, 0.0);
    (0..x.len())
        .map(|k| {
            while hi < x.len() && x[hi] <= x[k] + half {
                sum += y[hi];
                hi += 1;
            }
            while x[lo] < x[k] - half {
                sum -= y[lo];
                lo += 1;
            }
            if x[k] - half >= x0 && x[k] + half <= x1 {
                y[k] - sum / (hi - lo) as f64
            } else {
                fallback[k]
            }
        })
        .collect()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The front: samples whose x_tip exceeds every earlier one (the crack's advancing path).
fn front(tips: &[TipSample]) -> Vec<TipSample> {
    let mut out: Vec<TipSample> = Vec::new();
    for s in tips
        .iter()
        .filter(|s| s.x_tip.is_finite() && s.y_tip.is_finite())
    {
        if out.last().is_none_or(|p| s.x_tip > p.x_tip) {
            out.push(*s);
        }
    }
    out
}

/// The end of the start-up transient (module docs): the time at which the mean speed over the
/// preceding `min_window_distance` of the front first comes within `v_arrest` of its largest
/// value; the first sample's time where there is no transient to remove.
pub fn settle_time(tips: &[TipSample], cfg: &ClassifyConfig) -> f64 {
    let fr = front(tips);
    let Some(first) = fr.first() else {
        return tips.first().map_or(0.0, |s| s.t);
    };
    let len = cfg.min_window_distance.max(1e-9);
    let mut s: Vec<Option<f64>> = Vec::with_capacity(fr.len());
    let mut j = 0;
    for k in 0..fr.len() {
        while j + 1 < k && fr[j + 1].x_tip <= fr[k].x_tip - len {
            j += 1;
        }
        let ok = fr[k].x_tip - fr[j].x_tip >= len && fr[k].t > fr[j].t;
        s.push(ok.then(|| (fr[k].x_tip - fr[j].x_tip) / (fr[k].t - fr[j].t)));
    }
    let top = s
        .iter()
        .flatten()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    if top <= cfg.v_arrest {
        return first.t;
    }
    fr.iter()
        .zip(&s)
        .find(|(_, v)| v.is_some_and(|v| v >= top - cfg.v_arrest))
        .map_or(first.t, |(p, _)| p.t)
}

/// The chain of crossings that makes the oscillation (module docs): `(first, last)` indices into
/// `cr`, at least one period long with an amplitude of at least `amp_threshold`; `None` when no
/// run of evenly spaced crossings has both.
fn oscillation_chain(
    cr: &[f64],
    x: &[f64],
    r: &[f64],
    cfg: &ClassifyConfig,
) -> Option<(usize, usize)> {
    let halves: Vec<f64> = cr.windows(2).map(|w| w[1] - w[0]).collect();
    let even = |h: &[f64]| {
        let med = median(&mut h.to_vec());
        h.iter()
            .all(|&s| s <= cfg.gap_factor * med && s >= med / cfg.gap_factor)
    };
    let mut best: Option<(usize, usize)> = None;
    let mut i = 0;
    while i + 1 < halves.len() {
        let mut j = i;
        while j + 1 < halves.len() && even(&halves[i..=j + 1]) {
            j += 1;
        }
        // Crossings i..=j+1: at least three (one period), and tall enough.
        if j > i {
            let (lo, hi) = (cr[i], cr[j + 1]);
            let (mn, mx) = x
                .iter()
                .zip(r)
                .filter(|(&xv, _)| xv >= lo && xv <= hi)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (_, &v)| {
                    (a.min(v), b.max(v))
                });
            let tall = 0.5 * (mx - mn) >= cfg.amp_threshold;
            let n = j + 2 - i;
            if tall && best.is_none_or(|(a, b)| n >= b + 1 - a) {
                best = Some((i, j + 1));
            }
        }
        i += 1;
    }
    best
}

/// Analyses a tip trace with the thresholds of `cfg` (module docs).
pub fn analyze_trace(tips: &[TipSample], cfg: &ClassifyConfig) -> TraceAnalysis {
    let mut a = TraceAnalysis {
        tip_lost: tips.last().is_some_and(|s| !s.x_tip.is_finite()),
        ..Default::default()
    };
    let finite: Vec<&TipSample> = tips.iter().filter(|s| s.x_tip.is_finite()).collect();
    let (Some(first), Some(last)) = (finite.first(), finite.last()) else {
        return a;
    };
    a.distance = Some(last.x_tip - first.x_tip);
    let t0 = window_start(tips, cfg.window_fraction);
    a.window_start = t0;
    let win: Vec<&TipSample> = finite.iter().copied().filter(|s| s.t >= t0).collect();
    if win.len() >= 2 {
        let (p, q) = (win[0], win[win.len() - 1]);
        if q.t > p.t {
            a.v_steady = Some((q.x_tip - p.x_tip) / (q.t - p.t));
        }
        a.window_distance = (q.x_tip - p.x_tip).max(0.0);
    }
    if a.tip_lost {
        return a;
    }
    let settled = settle_time(tips, cfg);
    a.settled = Some(settled);
    let all = front(tips);
    let fw: Vec<&TipSample> = all.iter().filter(|s| s.t >= t0).collect();
    if fw.len() < 4 {
        return a;
    }
    let xw: Vec<f64> = fw.iter().map(|s| s.x_tip).collect();
    let yw: Vec<f64> = fw.iter().map(|s| s.y_tip).collect();
    let half_ptp = |c0: f64, c1: f64| {
        let (lo, hi) = xw
            .iter()
            .zip(&yw)
            .map(|(x, y)| y - (c0 + c1 * x))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| {
                (lo.min(r), hi.max(r))
            });
        0.5 * (hi - lo)
    };
    // The front after the transient; the final window's stretch where the run is shorter.
    let mut fr: Vec<TipSample> = all.iter().filter(|s| s.t >= settled).copied().collect();
    if fr.len() < fw.len() {
        fr = fw.iter().map(|s| **s).collect();
    }
    let x: Vec<f64> = fr.iter().map(|s| s.x_tip).collect();
    let y: Vec<f64> = fr.iter().map(|s| s.y_tip).collect();
    let theta = cfg.hysteresis_fraction * cfg.amp_threshold;
    // The mean path near the ends, where a moving average has no full window: piecewise, one
    // least-squares line per stretch as long as the final window, going back from the end (one
    // line extrapolated back would make crossings of its own). The last stretch's line is fitted
    // together with the wave once a wavelength is known, so a fractional period does not tilt it.
    let span = (xw[xw.len() - 1] - xw[0]).max(1e-9);
    let x_end = x[x.len() - 1];
    let segment = |xv: f64| (((x_end - xv) / span).floor().max(0.0)) as usize;
    let n_seg = segment(x[0]) + 1;
    let mut lines = vec![(0.0, 0.0); n_seg];
    let seg_points = |k: usize| -> (Vec<f64>, Vec<f64>) {
        fr.iter()
            .filter(|s| segment(s.x_tip) == k)
            .map(|s| (s.x_tip, s.y_tip))
            .unzip()
    };
    for (k, line) in lines.iter_mut().enumerate() {
        let (sx, sy) = seg_points(k);
        *line = if sx.len() >= 2 {
            linear_fit(&sx, &sy)
        } else {
            (sy.first().copied().unwrap_or(0.0), 0.0)
        };
    }
    let resid = |lines: &[(f64, f64)]| -> Vec<f64> {
        fr.iter()
            .map(|s| {
                let (c0, c1) = lines[segment(s.x_tip)];
                s.y_tip - (c0 + c1 * s.x_tip)
            })
            .collect()
    };
    // One reading from a first mean path: its chain, then with a wavelength known the last
    // stretch's line fitted together with the wave and elsewhere a moving average over one
    // wavelength (which removes the wave exactly and follows a drift without the bias a line
    // gets from a partial oscillation), and the chain found again.
    let read = |r0: Vec<f64>| {
        let mut lines = lines.clone();
        let mut r = r0;
        let mut cr = crossings(&x, &r, theta);
        let mut chain = oscillation_chain(&cr, &x, &r, cfg);
        if let Some((i, j)) = chain {
            let lambda0 = 2.0 * (cr[j] - cr[i]) / (j - i) as f64;
            let (sx, sy) = seg_points(0);
            if let Some(l) = line_under_wave(&sx, &sy, 2.0 * std::f64::consts::PI / lambda0) {
                lines[0] = l;
            }
            r = moving_residual(&x, &y, lambda0, &resid(&lines));
            cr = crossings(&x, &r, theta);
            chain = oscillation_chain(&cr, &x, &r, cfg);
        }
        (lines, r, cr, chain)
    };
    // Two first mean paths: the lines (which keep a wave longer than min_window_distance, which
    // the average would take for drift) and the moving average over min_window_distance (which
    // follows a drift within a stretch, and keeps a wander longer than the wave from making the
    // chain that sets λ). The reading whose chain holds more crossings is the trace's.
    let r_lines = resid(&lines);
    let by_average = read(moving_residual(&x, &y, cfg.min_window_distance, &r_lines));
    let by_lines = read(r_lines);
    let held = |c: Option<(usize, usize)>| c.map_or(0, |(i, j)| j + 1 - i);
    let (lines, r, cr, chain) = if held(by_average.3) > held(by_lines.3) {
        by_average
    } else {
        by_lines
    };
    let (c0, c1) = lines[0];
    let window_amplitude = half_ptp(c0, c1);
    a.window_amplitude = Some(window_amplitude);
    let Some((i, j)) = chain else {
        let n_win = cr.iter().filter(|&&c| c >= xw[0]).count();
        a.amplitude = Some(window_amplitude);
        a.periods = Some(0.5 * n_win.saturating_sub(1) as f64);
        return a;
    };
    let c = &cr[i..=j];
    let n = c.len();
    let periods = 0.5 * (n - 1) as f64;
    let lambda = 2.0 * (c[n - 1] - c[0]) / (n - 1) as f64;
    let (mn, mx) = x
        .iter()
        .zip(&r)
        .filter(|(&xv, _)| xv >= c[0] && xv <= c[n - 1])
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (_, &v)| {
            (a.min(v), b.max(v))
        });
    a.amplitude = Some(0.5 * (mx - mn));
    a.periods = Some(periods);
    if periods >= cfg.min_periods_wavelength {
        a.wavelength = Some(lambda);
    }
    let at = |xc: f64| fr.iter().find(|s| s.x_tip >= xc).or(fr.last()).map(|s| s.t);
    a.oscillation = Some(Stretch {
        t_from: at(c[0]).unwrap_or(settled),
        t_to: at(c[n - 1]).unwrap_or(settled),
        x_from: c[0],
        x_to: c[n - 1],
    });
    // Onset: the first point, from a wavelength before the chain, where the residual's half
    // peak-to-peak over the preceding half wavelength reaches θ.
    let from = c[0] - lambda;
    let x_on = (0..x.len())
        .filter(|&k| x[k] >= from && x[k] <= c[0])
        .find(|&k| {
            let (lo, hi) = (0..=k)
                .rev()
                .take_while(|&m| x[m] >= x[k] - 0.5 * lambda)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), m| {
                    (lo.min(r[m]), hi.max(r[m]))
                });
            0.5 * (hi - lo) >= theta
        })
        .map(|k| x[k])
        .unwrap_or(from.max(x[0]));
    a.onset_distance = Some((x_on - first.x_tip).max(0.0));
    a.v_onset = fr
        .iter()
        .find(|s| s.x_tip >= x_on)
        .or(fr.last())
        .map(|s| s.v);
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A trace at speed v with y_tip = f(x), sampled every dt.
    pub(crate) fn trace(v: f64, t_end: f64, dt: f64, f: impl Fn(f64) -> f64) -> Vec<TipSample> {
        let n = (t_end / dt).round() as usize;
        (0..=n)
            .map(|k| {
                let t = k as f64 * dt;
                let x = 20.0 + v * t;
                TipSample {
                    t,
                    x_tip: x,
                    y_tip: f(x),
                    v,
                    ..Default::default()
                }
            })
            .collect()
    }

    #[test]
    fn sinusoid_wavelength_and_amplitude_within_two_percent() {
        let cfg = ClassifyConfig::default();
        for (lambda, amp) in [(17.0, 1.3), (31.4, 3.0), (44.0, 0.9)] {
            let tips = trace(0.9, 400.0, 0.9, |x| {
                0.1 + amp * (2.0 * std::f64::consts::PI * x / lambda + 0.3).sin()
            });
            let a = analyze_trace(&tips, &cfg);
            let l = a.wavelength.unwrap();
            let m = a.amplitude.unwrap();
            assert!((l - lambda).abs() < 0.02 * lambda, "λ {l} vs {lambda}");
            assert!((m - amp).abs() < 0.02 * amp, "A {m} vs {amp}");
            assert!(a.periods.unwrap() > 5.0, "{a:?}");
            assert!((a.v_steady.unwrap() - 0.9).abs() < 1e-9);
        }
    }

    #[test]
    fn onset_of_a_growing_oscillation_is_found_where_it_starts() {
        // Straight until x = 150, then an oscillation of λ = 25, amplitude 2, at v = 0.9.
        let tips = trace(0.9, 400.0, 0.5, |x| {
            if x < 150.0 {
                0.05 * (x * 7.0).sin()
            } else {
                2.0 * (2.0 * std::f64::consts::PI * (x - 150.0) / 25.0).sin()
            }
        });
        let a = analyze_trace(&tips, &ClassifyConfig::default());
        let d = a.onset_distance.unwrap();
        // The onset is at x = 150, d = 130 from x(0) = 20; resolved to a quarter wavelength.
        assert!((d - 130.0).abs() < 0.25 * 25.0, "{a:?}");
        assert!((a.v_onset.unwrap() - 0.9).abs() < 1e-9);
        assert!((a.wavelength.unwrap() - 25.0).abs() < 0.5);
    }

    #[test]
    fn a_short_last_half_period_does_not_hide_the_oscillation() {
        // λ = 16 with a drift, and a last half-wave of only 4 ξ (a last, faster swing) as the run
        // ends: the trace of sweeps/validation/oscillation.toml at t = 600 ended like this (half
        // periods ~8, then 4.95) and read 0 periods.
        let (l, pi) = (16.0, std::f64::consts::PI);
        let x_cut = 20.0 + 0.9 * 400.0 - 4.6;
        let tips = trace(0.9, 400.0, 0.25, |x| {
            let wave = if x < x_cut {
                (2.0 * pi * (x - x_cut) / l).sin()
            } else {
                1.5 * (pi * (x - x_cut) / 4.0).sin()
            };
            -0.01 * x + wave
        });
        let a = analyze_trace(&tips, &ClassifyConfig::default());
        assert!(a.periods.unwrap() >= 5.0, "{a:?}");
        assert!((a.wavelength.unwrap() - l).abs() < 0.05 * l, "{a:?}");
    }

    #[test]
    fn half_a_period_gives_no_wavelength() {
        // One half-sine bump of 3 ξ over the final window.
        let tips = trace(0.8, 100.0, 0.5, |x| {
            if x > 80.0 {
                3.0 * (std::f64::consts::PI * (x - 80.0) / 20.0).sin().max(0.0)
            } else {
                0.0
            }
        });
        let a = analyze_trace(&tips, &ClassifyConfig::default());
        assert!(a.amplitude.unwrap() > 0.5);
        assert!(a.periods.unwrap() < 1.0, "{a:?}");
        assert_eq!(a.wavelength, None);
    }

    #[test]
    fn grid_locked_tip_has_no_crossings() {
        // y_tip flickering between ±h/2 rows (h = 0.25) is not an oscillation.
        let tips = trace(0.7, 200.0, 0.5, |x| {
            if (x * 3.1).sin() > 0.0 {
                0.125
            } else {
                -0.125
            }
        });
        let a = analyze_trace(&tips, &ClassifyConfig::default());
        assert!(a.amplitude.unwrap() < 0.2);
        assert_eq!(a.periods, Some(0.0));
        assert_eq!(a.wavelength, None);
    }

    #[test]
    fn velocity_curve_is_relative_to_the_start() {
        let tips = trace(0.5, 10.0, 1.0, |_| 0.0);
        let c = velocity_curve(&tips);
        assert_eq!(c.len(), 11);
        assert_eq!(c[0].0, 0.0);
        assert!((c[10].0 - 5.0).abs() < 1e-12);
    }
}
