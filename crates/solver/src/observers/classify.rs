//! The classifier: which class a run falls in (SPEC §7), from its tip trace and its φ field, with
//! every threshold a named, stored parameter (`[classify]` in a scene, copied into `result.json`).
//!
//! A run's physical outcome is kept apart from its execution status: a diverged or interrupted run
//! gets no class. The class reads the whole run after its start-up transient, whose end the trace
//! itself gives (the tip speed reaching its plateau,
//! [`settle_time`](crate::observers::analysis::settle_time)); an oscillation counts
//! wherever after it it ran ([`analyze_trace`]), not only in a final window. The rules, in order:
//! 1. `tip-split` when the φ field, at some check during the run or at its end, held two separate
//!    broken branches ahead of a split point, each longer than `min_branch_length`
//!    ([`find_split`]). The crack that split is the trace up to `min_branch_length` behind the
//!    split point: after it the tracked tip is on one branch, whose turn would otherwise be read as
//!    a swing or a long "period". `asymmetric` ("after oscillations") when that crack oscillated,
//!    after the transient, for at least `asymmetric_min_periods` periods, and then its λ, A,
//!    periods and onset are the oscillation's; `symmetric` ("from a straight crack") otherwise,
//!    with no λ and the amplitude of that crack's final window.
//! 2. `arrested` when the tip is gone (the seed healed) or the mean speed over the final window is
//!    below `v_arrest` (a crack that stops, retracts, or never starts).
//! 3. `oscillatory` when an oscillation of at least `min_periods` periods ran on to the end of the
//!    run (its last crossing within a wavelength of the end).
//! 4. `inconclusive` when the final window saw less than `min_window_distance` of propagation
//!    (too short to tell a straight crack from an oscillating one).
//! 5. `straight` when the amplitude over the final window is below `amp_threshold` (after
//!    oscillations that died out, if the trace had them: the reason says so).
//! 6. `inconclusive` otherwise (half a period, a single kink, a slow wander, or an oscillation
//!    too short).
//!
//! v_steady is always the mean speed over the final window (of the trace before the split, for a
//! split). The reason gives the sequence of regimes where there is one ("oscillations from x 290
//! to 385 (…), then a tip-split: …"); `settled` and `stretch` in the result say where the
//! transient ended and which stretch the numbers were measured over.

use crate::model::observing::ClassifyConfig;
use crate::numerics::grid::Grid;
use crate::observers::analysis::{analyze_trace, TraceAnalysis};
use crate::observers::observe::{Observer, ObserverError, Schedule, TipSample, View};
use crate::observers::result::{RunResult, Split, SplitEvent, Status, Stretch};

pub use crate::observers::outcome::{Outcome, SplitKind, UnknownName};

/// The classifier's version, stored with each class (`classifier` in `result.json`): raised
/// whenever the same trace can be classified differently, so that a store can tell which of its
/// results an older classifier decided (`pfrac sweep reclassify` brings them up to date). 4: a
/// split from a straight crack reports that crack's numbers (no λ, A over its final window), not
/// those of an oscillation too short to count; 3: the
/// oscillation's mean path is a moving average from the start (one over `min_window_distance`,
/// then one over the wavelength found), so a drifting crack's oscillation is read over its whole
/// stretch; 2: the class reads the whole run after its start-up transient; a stored null: a
/// classifier that read the final window only.
pub const CLASSIFIER_VERSION: u32 = 4;

/// A run of broken nodes (φ < ½) in one column: rows lo..=hi.
#[derive(Clone, Copy, Debug)]
struct Band {
    lo: usize,
    hi: usize,
}

/// Looks for tip splitting in a φ field (SPEC §7): broken material (φ < ½) is sliced into bands
/// per node column and bands of neighbouring columns that touch (8-connectivity) are joined into
/// connected cracks. A crack has split where it goes from one band in a column to two or more in
/// each of the next columns over at least `min_branch_length` along x (so the shorter branch is at
/// least that long), and the branches do not join up again (an intact island inside a wide band is
/// not a split). A branch that died out short of the minimum length is not a split. `shift` is the treadmill's, for the lab frame.
pub fn find_split(grid: &Grid, phi: &[f64], shift: u64, min_branch_length: f64) -> Option<Split> {
    let (nx, ny) = (grid.nx, grid.ny);
    let mut bands: Vec<Vec<Band>> = Vec::with_capacity(nx);
    for i in 0..nx {
        let mut col = Vec::new();
        let mut j = 0;
        while j < ny {
            if phi[grid.idx(i, j)] < 0.5 {
                let lo = j;
                while j + 1 < ny && phi[grid.idx(i, j + 1)] < 0.5 {
                    j += 1;
                }
                col.push(Band { lo, hi: j });
            }
            j += 1;
        }
        bands.push(col);
    }
    // Union–find over all bands; bands of neighbouring columns join when their rows touch.
    let offsets: Vec<usize> = bands
        .iter()
        .scan(0, |acc, c| {
            let o = *acc;
            *acc += c.len();
            Some(o)
        })
        .collect();
    let total: usize = bands.iter().map(|c| c.len()).sum();
    let mut parent: Vec<usize> = (0..total).collect();
    fn root(p: &mut [usize], mut a: usize) -> usize {
        while p[a] != a {
            p[a] = p[p[a]];
            a = p[a];
        }
        a
    }
    for i in 1..nx {
        for (ka, a) in bands[i - 1].iter().enumerate() {
            for (kb, b) in bands[i].iter().enumerate() {
                if a.lo <= b.hi + 1 && b.lo <= a.hi + 1 {
                    let (ra, rb) = (
                        root(&mut parent, offsets[i - 1] + ka),
                        root(&mut parent, offsets[i] + kb),
                    );
                    if ra != rb {
                        parent[ra.max(rb)] = ra.min(rb);
                    }
                }
            }
        }
    }
    let comp: Vec<usize> = (0..total).map(|a| root(&mut parent, a)).collect();
    // Per crack (component): the number of its bands in each column.
    let mut best: Option<Split> = None;
    let mut comps: Vec<usize> = comp.clone();
    comps.sort_unstable();
    comps.dedup();
    let min_cols = (min_branch_length / grid.h).ceil().max(1.0) as usize;
    for &c in &comps {
        let count: Vec<usize> = (0..nx)
            .map(|i| {
                (0..bands[i].len())
                    .filter(|&k| comp[offsets[i] + k] == c)
                    .count()
            })
            .collect();
        let mut i = 1;
        while i < nx {
            if count[i] >= 2 && count[i - 1] == 1 {
                let a = i;
                let mut b = i;
                while b + 1 < nx && count[b + 1] >= 2 {
                    b += 1;
                }
                // One band after the range: joined up again (an island) when two or more of
                // the range's last bands touch it; otherwise a branch ended there.
                let rejoins = b + 1 < nx && count[b + 1] == 1 && {
                    let next: Vec<Band> = (0..bands[b + 1].len())
                        .filter(|&k| comp[offsets[b + 1] + k] == c)
                        .map(|k| bands[b + 1][k])
                        .collect();
                    let n = next[0];
                    (0..bands[b].len())
                        .filter(|&k| comp[offsets[b] + k] == c)
                        .filter(|&k| {
                            let m = bands[b][k];
                            m.lo <= n.hi + 1 && n.lo <= m.hi + 1
                        })
                        .count()
                        >= 2
                };
                let cols = b - a + 1;
                if !rejoins && cols >= min_cols {
                    let k = (0..bands[a - 1].len())
                        .find(|&k| comp[offsets[a - 1] + k] == c)
                        .expect("one band of this crack");
                    let band = bands[a - 1][k];
                    let s = Split {
                        x: grid.x(a - 1) + shift as f64 * grid.h,
                        y: 0.5 * (grid.y(band.lo) + grid.y(band.hi)),
                        branch_length: cols as f64 * grid.h,
                        branches: count[a],
                    };
                    if best.is_none_or(|p| s.x > p.x) {
                        best = Some(s);
                    }
                }
                i = b + 1;
            } else {
                i += 1;
            }
        }
    }
    best
}

/// The class of a run and why, with the trace analysis it was decided on and the stretch of the
/// run its numbers were measured over.
#[derive(Clone, Debug, PartialEq)]
pub struct Classification {
    pub outcome: Outcome,
    pub split_kind: Option<SplitKind>,
    pub reason: String,
    pub trace: TraceAnalysis,
    pub stretch: Option<Stretch>,
}

/// The final window of a trace, as a stretch.
fn window_stretch(tips: &[TipSample], trace: &TraceAnalysis) -> Option<Stretch> {
    let mut w = tips
        .iter()
        .filter(|s| s.t >= trace.window_start && s.x_tip.is_finite());
    let p = w.next()?;
    let q = w.next_back().unwrap_or(p);
    Some(Stretch {
        t_from: p.t,
        t_to: q.t,
        x_from: p.x_tip,
        x_to: q.x_tip,
    })
}

/// The oscillation of a trace in words: where it ran, its periods, λ and A.
fn oscillation_words(trace: &TraceAnalysis) -> String {
    let Some(o) = trace.oscillation else {
        return String::new();
    };
    format!(
        "oscillations from x {:.1} to {:.1} ({:.1} periods, λ {}, A {:.2})",
        o.x_from,
        o.x_to,
        trace.periods.unwrap_or(0.0),
        trace
            .wavelength
            .map_or("–".to_string(), |l| format!("{l:.1}")),
        trace.amplitude.unwrap_or(0.0)
    )
}

/// Classifies a completed run from its tip trace and the split (if one was found, with the time
/// it was first seen). Pure: the rules are in the module docs.
pub fn classify(
    cfg: &ClassifyConfig,
    tips: &[TipSample],
    split: Option<(f64, Split)>,
) -> Classification {
    let trace = analyze_trace(tips, cfg);
    if let Some((t_split, s)) = split {
        // The single crack ends before the split point: there the band already widens into the
        // branches and the tracked tip has begun to follow one of them, and the split is first
        // seen later still (the check's schedule, and branches long enough to count). So the
        // crack before the split is the trace up to `min_branch_length` behind the split point.
        let x_end = s.x - cfg.min_branch_length;
        let before: Vec<TipSample> = tips
            .iter()
            .copied()
            .take_while(|p| p.t < t_split && (p.x_tip < x_end || p.x_tip.is_nan()))
            .collect();
        let pre = analyze_trace(&before, cfg);
        let oscillated = pre.oscillation.is_some()
            && pre.periods.is_some_and(|p| p >= cfg.asymmetric_min_periods);
        let kind = if oscillated {
            SplitKind::Asymmetric
        } else {
            SplitKind::Symmetric
        };
        // Measure the crack that split, not the branch the tracker followed after it; a split so
        // early that nothing came before it keeps the whole run's trace.
        let (trace, stretch) = if pre.v_steady.is_some() {
            let stretch = if oscillated {
                pre.oscillation
            } else {
                window_stretch(&before, &pre)
            };
            let crack = if oscillated {
                pre
            } else {
                // From a straight crack: its numbers are the straight crack's (SPEC §7), so an
                // oscillation too short to count leaves no λ, and A is the final window's.
                TraceAnalysis {
                    oscillation: None,
                    amplitude: pre.window_amplitude,
                    wavelength: None,
                    periods: None,
                    onset_distance: None,
                    v_onset: None,
                    ..pre
                }
            };
            let trace = TraceAnalysis {
                distance: trace.distance,
                tip_lost: trace.tip_lost,
                ..crack
            };
            (trace, stretch)
        } else {
            let stretch = window_stretch(tips, &trace);
            (trace, stretch)
        };
        let at = format!(
            "{} branches at x = {:.1} (t = {:.1}), shortest {:.1} ≥ min_branch_length {}",
            s.branches, s.x, t_split, s.branch_length, cfg.min_branch_length,
        );
        let reason = if oscillated {
            format!(
                "{}, then a tip-split: {at}; after oscillations",
                oscillation_words(&trace)
            )
        } else {
            format!("{at}; from a straight crack")
        };
        return Classification {
            outcome: Outcome::TipSplit,
            split_kind: Some(kind),
            reason,
            trace,
            stretch,
        };
    }
    let window = window_stretch(tips, &trace);
    let decided = |outcome, reason: String, trace: &TraceAnalysis, stretch| Classification {
        outcome,
        split_kind: None,
        reason,
        trace: trace.clone(),
        stretch,
    };
    if trace.tip_lost {
        let why = "no broken material left (healed)".to_string();
        return decided(Outcome::Arrested, why, &trace, None);
    }
    let Some(v) = trace.v_steady else {
        let why = "too few tip samples in the final window".to_string();
        return decided(Outcome::Inconclusive, why, &trace, window);
    };
    if v < cfg.v_arrest {
        let why = format!("v_steady = {v:.3} < v_arrest = {}", cfg.v_arrest);
        return decided(Outcome::Arrested, why, &trace, window);
    }
    let periods = trace.periods.unwrap_or(0.0);
    // An oscillation runs on to the end when its last crossing is within a wavelength of it.
    let x_last = tips
        .iter()
        .map(|s| s.x_tip)
        .filter(|x| x.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    let to_end = trace
        .oscillation
        .filter(|o| x_last - o.x_to <= (o.x_to - o.x_from) / periods.max(0.5));
    if let Some(o) = to_end.filter(|_| periods >= cfg.min_periods) {
        let why = format!(
            "amplitude {:.3} ≥ {} over {periods:.1} ≥ {} periods, from x {:.1} to the end",
            trace.amplitude.unwrap_or(0.0),
            cfg.amp_threshold,
            cfg.min_periods,
            o.x_from
        );
        return decided(Outcome::Oscillatory, why, &trace, Some(o));
    }
    // An oscillation that died out before the end is not the regime the run ended in: the
    // numbers are the final window's, and the reason tells what came before.
    let (trace, earlier) = match trace.oscillation {
        Some(_) if to_end.is_none() => {
            let words = oscillation_words(&trace);
            let last = TraceAnalysis {
                amplitude: trace.window_amplitude,
                wavelength: None,
                periods: Some(0.0),
                onset_distance: None,
                v_onset: None,
                ..trace
            };
            (last, format!("{words}, then "))
        }
        _ => (trace, String::new()),
    };
    if trace.window_distance < cfg.min_window_distance {
        let why = format!(
            "{earlier}the final window saw {:.1} ξ of propagation < min_window_distance = {}",
            trace.window_distance, cfg.min_window_distance
        );
        return decided(Outcome::Inconclusive, why, &trace, window);
    }
    let amp = trace.window_amplitude.unwrap_or(0.0);
    if amp < cfg.amp_threshold {
        let why = format!(
            "{earlier}{}amplitude {amp:.3} < amp_threshold = {} over the final window",
            if earlier.is_empty() { "" } else { "straight: " },
            cfg.amp_threshold
        );
        return decided(Outcome::Straight, why, &trace, window);
    }
    // `periods` counts the oscillation found anywhere; after one that died out, the final window
    // holds none of its own.
    let why = if earlier.is_empty() {
        format!(
            "amplitude {amp:.3} ≥ {} over the final window but only {periods:.1} < {} periods",
            cfg.amp_threshold, cfg.min_periods
        )
    } else {
        format!(
            "{earlier}amplitude {amp:.3} ≥ {} over the final window with no oscillation of {} \
             periods running to the end",
            cfg.amp_threshold, cfg.min_periods
        )
    };
    let stretch = to_end.or(window);
    decided(Outcome::Inconclusive, why, &trace, stretch)
}

/// Looks for a split in the φ field every `observe.split_every` and at the end; fills `split`,
/// and ends the run `observe.stop_after_split` after it first saw one (0: never).
pub struct SplitObserver {
    every: f64,
    min_branch_length: f64,
    stop_after: f64,
    first: Option<SplitEvent>,
}

impl SplitObserver {
    pub fn new(every: f64, min_branch_length: f64, stop_after: f64) -> Self {
        SplitObserver {
            every,
            min_branch_length,
            stop_after,
            first: None,
        }
    }
    fn look(&mut self, state: &crate::numerics::state::State) {
        if self.first.is_none() {
            if let Some(at) = find_split(
                &state.grid,
                &state.f.phi,
                state.shift,
                self.min_branch_length,
            ) {
                self.first = Some(SplitEvent { t: state.t, at });
            }
        }
    }
}

impl Observer for SplitObserver {
    fn name(&self) -> &'static str {
        "split"
    }
    fn schedule(&self) -> Schedule {
        Schedule::Time(self.every)
    }
    fn save(&self, w: &mut crate::checkpoint::Writer) {
        w.str(&serde_json::to_string(&self.first).expect("a split event serialises"));
    }
    fn load(
        &mut self,
        r: &mut crate::checkpoint::Reader<'_>,
    ) -> Result<(), crate::checkpoint::CheckpointError> {
        self.first = serde_json::from_str(&r.str()?)
            .map_err(|_| crate::checkpoint::CheckpointError::Corrupt)?;
        Ok(())
    }
    fn observe(&mut self, view: &View<'_>) -> Result<(), ObserverError> {
        self.look(view.state);
        Ok(())
    }
    fn stop(&self, view: &View<'_>) -> Option<String> {
        let first = self.first.as_ref().filter(|_| self.stop_after > 0.0)?;
        (view.state.t >= first.t + self.stop_after).then(|| {
            format!(
                "tip-split seen at t = {:.1} (x = {:.1}); stopped observe.stop_after_split = {} later",
                first.t, first.at.x, self.stop_after
            )
        })
    }
    fn finish(&mut self, view: &View<'_>, result: &mut RunResult) -> Result<(), ObserverError> {
        self.look(view.state);
        result.observables.split = self.first;
        Ok(())
    }
}

/// Runs at the end only: the trace analysis and the class, from the tip log and the split that
/// [`SplitObserver`] recorded (it must come before this one). A run that did not complete gets
/// its measurements but no class: failures are not outcomes.
pub struct ClassifyObserver {
    cfg: ClassifyConfig,
}

impl ClassifyObserver {
    pub fn new(cfg: ClassifyConfig) -> Self {
        ClassifyObserver { cfg }
    }
}

impl Observer for ClassifyObserver {
    fn name(&self) -> &'static str {
        "classify"
    }
    fn schedule(&self) -> Schedule {
        Schedule::Steps(0)
    }
    fn observe(&mut self, _view: &View<'_>) -> Result<(), ObserverError> {
        Ok(())
    }
    fn finish(&mut self, view: &View<'_>, result: &mut RunResult) -> Result<(), ObserverError> {
        classify_result(&self.cfg, view.tips, result);
        Ok(())
    }
}

/// Writes the trace measurements and the class of `result` from its tip log and the split it
/// records, with thresholds `cfg` (stored in the result too). What a run does at its end, and
/// what `pfrac sweep reclassify` does again from a stored result and tip series: the split itself
/// was found in the φ field during the run and is kept as recorded.
pub fn classify_result(cfg: &ClassifyConfig, tips: &[TipSample], result: &mut RunResult) {
    let split = result.observables.split.map(|e| (e.t, e.at));
    let c = classify(cfg, tips, split);
    let o = &mut result.observables;
    o.v_steady = c.trace.v_steady;
    o.v_onset = c.trace.v_onset;
    o.wavelength = c.trace.wavelength;
    o.amplitude = c.trace.amplitude;
    o.periods = c.trace.periods;
    o.distance = c.trace.distance;
    o.onset_distance = c.trace.onset_distance;
    o.classify = Some(cfg.clone());
    o.settled = c.trace.settled;
    o.stretch = c.stretch;
    o.classifier = Some(CLASSIFIER_VERSION);
    match result.status {
        Status::Completed => {
            o.outcome = Some(c.outcome);
            o.split_kind = c.split_kind;
            o.outcome_reason = Some(c.reason);
        }
        Status::Diverged | Status::Interrupted => {
            o.outcome = None;
            o.split_kind = None;
            o.outcome_reason = Some(format!("no class: the run {}", result.status.as_str()));
        }
    }
}

#[cfg(test)]
mod tests;
