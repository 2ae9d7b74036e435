//! The classifier: which class a run falls in (SPEC §7), from its tip trace and its φ field, with
//! every threshold a named, stored parameter (`[classify]` in a scene, copied into `result.json`).
//!
//! A run's physical outcome is kept apart from its execution status: a diverged or interrupted run
//! gets no class. The rules, in order:
//! 1. `tip-split` when the φ field, at some check during the run or at its end, held two separate
//!    broken branches ahead of a split point, each longer than `min_branch_length`
//!    ([`find_split`]); `symmetric` when the trace before the split was straight, `asymmetric` when
//!    it oscillated. The trace measurements of a split run (v_steady, λ, amplitude, periods,
//!    onset) are those of the crack before the split, up to `min_branch_length` behind the split
//!    point: after it the tracked tip is on one branch, whose turn would otherwise be read as a
//!    swing or a long "period".
//! 2. `arrested` when the tip is gone (the seed healed) or the mean speed over the final window is
//!    below `v_arrest` (a crack that stops, retracts, or never starts).
//! 3. `inconclusive` when the final window saw less than `min_window_distance` of propagation
//!    (too short to tell a straight crack from an oscillating one).
//! 4. `straight` when the oscillation amplitude over the final window is below `amp_threshold`.
//! 5. `oscillatory` when it is above and the oscillation ran for at least `min_periods` periods;
//!    otherwise `inconclusive` (half a period, a single kink, or a slow wander).

use crate::model::observing::ClassifyConfig;
use crate::numerics::grid::Grid;
use crate::observers::analysis::{analyze_trace, TraceAnalysis};
use crate::observers::observe::{Observer, ObserverError, Schedule, TipSample, View};
use crate::observers::result::{RunResult, Split, SplitEvent, Status};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// What a run became (SPEC §7). Stable kebab-case strings: result.json and the store's `outcome`
/// column hold [`Outcome::as_str`], which `Display` writes and `FromStr` reads. Ordered as listed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    Arrested,
    Straight,
    Oscillatory,
    TipSplit,
    Inconclusive,
}

impl Outcome {
    pub const ALL: [Outcome; 5] = [
        Outcome::Arrested,
        Outcome::Straight,
        Outcome::Oscillatory,
        Outcome::TipSplit,
        Outcome::Inconclusive,
    ];
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Arrested => "arrested",
            Outcome::Straight => "straight",
            Outcome::Oscillatory => "oscillatory",
            Outcome::TipSplit => "tip-split",
            Outcome::Inconclusive => "inconclusive",
        }
    }
    pub fn parse(s: &str) -> Option<Outcome> {
        Outcome::ALL.into_iter().find(|o| o.as_str() == s)
    }
}

/// How a tip split: from a straight crack or after oscillations (Fig. 4, Movies S1–S2). Stored and
/// written as [`SplitKind::as_str`], like [`Outcome`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SplitKind {
    Symmetric,
    Asymmetric,
}

impl SplitKind {
    pub fn as_str(self) -> &'static str {
        match self {
            SplitKind::Symmetric => "symmetric",
            SplitKind::Asymmetric => "asymmetric",
        }
    }
    pub fn parse(s: &str) -> Option<SplitKind> {
        match s {
            "symmetric" => Some(SplitKind::Symmetric),
            "asymmetric" => Some(SplitKind::Asymmetric),
            _ => None,
        }
    }
}

/// A string that is not one of an enum's names, and the names it could have been.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} `{got}` (one of {})", expected.join(", "))]
pub struct UnknownName {
    pub what: &'static str,
    pub got: String,
    pub expected: Vec<&'static str>,
}

impl fmt::Display for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Outcome {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Outcome::parse(s).ok_or_else(|| UnknownName {
            what: "outcome",
            got: s.to_string(),
            expected: Outcome::ALL.map(Outcome::as_str).to_vec(),
        })
    }
}

impl fmt::Display for SplitKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for SplitKind {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SplitKind::parse(s).ok_or_else(|| UnknownName {
            what: "split kind",
            got: s.to_string(),
            expected: vec![
                SplitKind::Symmetric.as_str(),
                SplitKind::Asymmetric.as_str(),
            ],
        })
    }
}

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

/// The class of a run and why, with the trace analysis it was decided on.
#[derive(Clone, Debug, PartialEq)]
pub struct Classification {
    pub outcome: Outcome,
    pub split_kind: Option<SplitKind>,
    pub reason: String,
    pub trace: TraceAnalysis,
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
        let oscillated = pre.amplitude.is_some_and(|a| a >= cfg.amp_threshold)
            && pre.periods.is_some_and(|p| p >= cfg.asymmetric_min_periods);
        let kind = if oscillated {
            SplitKind::Asymmetric
        } else {
            SplitKind::Symmetric
        };
        // Measure the crack that split, not the branch the tracker followed after it; a split so
        // early that nothing came before it keeps the whole run's trace.
        let trace = if pre.v_steady.is_some() {
            TraceAnalysis {
                distance: trace.distance,
                tip_lost: trace.tip_lost,
                ..pre
            }
        } else {
            trace
        };
        return Classification {
            outcome: Outcome::TipSplit,
            split_kind: Some(kind),
            reason: format!(
                "{} branches at x = {:.1} (t = {:.1}), shortest {:.1} ≥ min_branch_length {}; {}",
                s.branches,
                s.x,
                t_split,
                s.branch_length,
                cfg.min_branch_length,
                if oscillated {
                    "after oscillations"
                } else {
                    "from a straight crack"
                }
            ),
            trace,
        };
    }
    let decided = |outcome, reason: String| Classification {
        outcome,
        split_kind: None,
        reason,
        trace: trace.clone(),
    };
    if trace.tip_lost {
        return decided(Outcome::Arrested, "no broken material left (healed)".into());
    }
    let Some(v) = trace.v_steady else {
        return decided(
            Outcome::Inconclusive,
            "too few tip samples in the final window".into(),
        );
    };
    if v < cfg.v_arrest {
        return decided(
            Outcome::Arrested,
            format!("v_steady = {v:.3} < v_arrest = {}", cfg.v_arrest),
        );
    }
    if trace.window_distance < cfg.min_window_distance {
        return decided(
            Outcome::Inconclusive,
            format!(
                "the final window saw {:.1} ξ of propagation < min_window_distance = {}",
                trace.window_distance, cfg.min_window_distance
            ),
        );
    }
    let amp = trace.amplitude.unwrap_or(0.0);
    if amp < cfg.amp_threshold {
        return decided(
            Outcome::Straight,
            format!("amplitude {amp:.3} < amp_threshold = {}", cfg.amp_threshold),
        );
    }
    let periods = trace.periods.unwrap_or(0.0);
    if periods >= cfg.min_periods {
        decided(
            Outcome::Oscillatory,
            format!(
                "amplitude {amp:.3} ≥ {} over {periods:.1} ≥ {} periods",
                cfg.amp_threshold, cfg.min_periods
            ),
        )
    } else {
        decided(
            Outcome::Inconclusive,
            format!(
                "amplitude {amp:.3} ≥ {} but only {periods:.1} < {} periods",
                cfg.amp_threshold, cfg.min_periods
            ),
        )
    }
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
