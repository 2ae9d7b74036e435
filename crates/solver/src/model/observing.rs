//! What a scene asks of the observers: `[observe]`, their schedules and switches, and
//! `[classify]`, the thresholds of the trace analysis and the classifier.

use crate::model::error::SceneError;
use serde::{Deserialize, Serialize};

/// The default of [`ObserveConfig::band_margin`] (ξ).
pub const DEFAULT_BAND_MARGIN: f64 = 3.0;

fn is_default_band_margin(v: &f64) -> bool {
    *v == DEFAULT_BAND_MARGIN
}

/// Schedules and switches of the observers (`[observe]` in a scene file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserveConfig {
    /// Steps between tip measurements (also the treadmill's cadence).
    pub tip_every: u32,
    /// Window (ξ/c_s) of the backward difference that smooths v = dx_tip/dt.
    pub v_window: f64,
    /// Time (ξ/c_s) between looks for tip splitting in the φ field; 0 looks only at the end.
    pub split_every: f64,
    /// Time (ξ/c_s) a run goes on after the split check first sees a tip-split, then it ends
    /// (completed, the reason says why); 0 runs on to t_end. The class and the measurements of a
    /// split run come from the crack before the split, so the rest of the run only grows the
    /// branches. Scenes stored before the key existed ran on: they read as 0
    /// ([`crate::Scene::upgrade_canonical`]).
    pub stop_after_split: f64,
    /// Distance (ξ) from the top or bottom edge at which broken material (φ < ½) ends the run
    /// (completed, the reason says where): a crack that reaches a grip has cut the strip, and
    /// what follows is the grip's, not the crack's (SVK runs that go on fail there).
    /// 0 runs on. Scenes stored before the key existed ran on: they read as 0.
    pub stop_at_grip: f64,
    /// Distance (ξ) from the fine band's edge (`fine_band`, graded rows only) at which broken
    /// material (φ < ½: the crack, a branch) ends the run (completed, the reason names the
    /// band), so that no crack runs on into cells coarser than h. Range (0, 100]. Left out of
    /// the canonical form at its default.
    #[serde(skip_serializing_if = "is_default_band_margin")]
    pub band_margin: f64,
    /// Time (ξ/c_s) between samples of ℓ over the final window; 0 switches ℓ off.
    pub ell_every: f64,
    /// Half-side (ξ) of the square around the tip where the nonlinear region of ℓ is sought.
    pub ell_radius: f64,
    /// Radius (ξ) around the tip within which the nonlinear region must start.
    pub ell_seed_radius: f64,
    /// Least φ of material counted as intact for ℓ (SPEC §3: ½).
    pub ell_phi_min: f64,
}

impl Default for ObserveConfig {
    fn default() -> Self {
        ObserveConfig {
            tip_every: 10,
            v_window: 2.0,
            split_every: 5.0,
            stop_after_split: 20.0,
            stop_at_grip: 1.0,
            band_margin: DEFAULT_BAND_MARGIN,
            ell_every: 2.0,
            ell_radius: 50.0,
            ell_seed_radius: 2.0,
            ell_phi_min: 0.5,
        }
    }
}

impl ObserveConfig {
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn validate(&self) -> Result<(), SceneError> {
        if !(self.band_margin > 0.0 && self.band_margin <= 100.0) {
            return Err(crate::model::error::range_error(
                "observe.band_margin",
                self.band_margin,
                "0 < band_margin ≤ 100 (ξ)",
            ));
        }
        if !(self.tip_every >= 1 && self.tip_every <= 100_000) {
            return Err(crate::model::error::range_error(
                "observe.tip_every",
                self.tip_every,
                "1 ≤ tip_every ≤ 100000 (steps)",
            ));
        }
        if !(self.v_window > 0.0 && self.v_window <= 1000.0) {
            return Err(crate::model::error::range_error(
                "observe.v_window",
                self.v_window,
                "0 < v_window ≤ 1000 (ξ/c_s)",
            ));
        }
        for (key, v) in [
            ("observe.split_every", self.split_every),
            ("observe.stop_after_split", self.stop_after_split),
            ("observe.stop_at_grip", self.stop_at_grip),
            ("observe.ell_every", self.ell_every),
        ] {
            if !(0.0..=1e6).contains(&v) {
                return Err(crate::model::error::range_error(
                    key,
                    v,
                    "0 ≤ value ≤ 1e6 (ξ/c_s; 0 = off)",
                ));
            }
        }
        if !(self.ell_radius > 0.0 && self.ell_radius <= 1e4) {
            return Err(crate::model::error::range_error(
                "observe.ell_radius",
                self.ell_radius,
                "0 < ell_radius ≤ 1e4 (ξ)",
            ));
        }
        if !(self.ell_seed_radius > 0.0 && self.ell_seed_radius <= self.ell_radius) {
            return Err(crate::model::error::range_error(
                "observe.ell_seed_radius",
                self.ell_seed_radius,
                "0 < ell_seed_radius ≤ ell_radius (ξ)",
            ));
        }
        if !(self.ell_phi_min >= 0.5 && self.ell_phi_min < 1.0) {
            return Err(crate::model::error::range_error(
                "observe.ell_phi_min",
                self.ell_phi_min,
                "0.5 ≤ ell_phi_min < 1",
            ));
        }
        Ok(())
    }
}

/// The thresholds of the trace analysis and the classifier (`[classify]` in a scene). Each has a
/// default and a unit; all are stored with the result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClassifyConfig {
    /// The final window, as a fraction of the run's time: v_steady, Γ and ℓ are taken over its
    /// last `window_fraction`, and so is the amplitude that tells a straight crack from an
    /// inconclusive one. The oscillation (its amplitude, λ, periods and onset) is sought over the
    /// whole run after the start-up transient, not only here. Range (0, 1].
    pub window_fraction: f64,
    /// Mean speed over the final window below which the crack is `arrested` (c_s).
    pub v_arrest: f64,
    /// Least propagation over the final window to decide between straight and oscillatory (ξ).
    /// The default is twice the smallest wavelength of the paper (α ξ, α = 13).
    pub min_window_distance: f64,
    /// Oscillation amplitude (half peak-to-peak of the detrended y_tip) above which a crack is not
    /// straight (ξ). Must stay well above h/2, where a straight tip locks between node rows.
    pub amp_threshold: f64,
    /// Half-width of the hysteresis band of a crossing of the mean path, as a fraction of
    /// amp_threshold: noise smaller than this is not a period.
    pub hysteresis_fraction: f64,
    /// Least number of periods of y_tip(x_tip) for `oscillatory` (SPEC §7: ≥ 2).
    pub min_periods: f64,
    /// Least number of periods for the wavelength to be reported at all (else null).
    pub min_periods_wavelength: f64,
    /// The chain of crossings that makes an oscillation breaks where one half-period differs from
    /// the median by more than this factor (either way); the onset is at the chain's start.
    pub gap_factor: f64,
    /// Least length of each branch of a split, measured along x from the split point (ξ).
    pub min_branch_length: f64,
    /// Least periods before a split for it to count as `asymmetric` (after oscillations). The
    /// default 2 is `min_periods`, SPEC §7's "several periods": a single swing of a drifting path
    /// (λ 50–90, A just above amp_threshold) is a wander, not the instability.
    pub asymmetric_min_periods: f64,
}

impl Default for ClassifyConfig {
    fn default() -> Self {
        ClassifyConfig {
            window_fraction: 0.25,
            v_arrest: 0.05,
            min_window_distance: 26.0,
            amp_threshold: 0.5,
            hysteresis_fraction: 0.5,
            min_periods: 2.0,
            min_periods_wavelength: 1.0,
            gap_factor: 1.6,
            min_branch_length: 5.0,
            asymmetric_min_periods: 2.0,
        }
    }
}

impl ClassifyConfig {
    pub fn validate(&self) -> Result<(), SceneError> {
        use crate::model::error::range_error;
        let checks: [(&'static str, f64, bool, &str); 10] = [
            (
                "classify.window_fraction",
                self.window_fraction,
                self.window_fraction > 0.0 && self.window_fraction <= 1.0,
                "0 < window_fraction ≤ 1",
            ),
            (
                "classify.v_arrest",
                self.v_arrest,
                self.v_arrest >= 0.0 && self.v_arrest < 1.0,
                "0 ≤ v_arrest < 1 (c_s)",
            ),
            (
                "classify.min_window_distance",
                self.min_window_distance,
                self.min_window_distance >= 0.0 && self.min_window_distance.is_finite(),
                "min_window_distance ≥ 0 (ξ)",
            ),
            (
                "classify.amp_threshold",
                self.amp_threshold,
                self.amp_threshold > 0.0 && self.amp_threshold.is_finite(),
                "amp_threshold > 0 (ξ)",
            ),
            (
                "classify.hysteresis_fraction",
                self.hysteresis_fraction,
                self.hysteresis_fraction > 0.0 && self.hysteresis_fraction <= 1.0,
                "0 < hysteresis_fraction ≤ 1",
            ),
            (
                "classify.min_periods",
                self.min_periods,
                self.min_periods >= 0.5 && self.min_periods <= 1000.0,
                "0.5 ≤ min_periods ≤ 1000",
            ),
            (
                "classify.min_periods_wavelength",
                self.min_periods_wavelength,
                self.min_periods_wavelength >= 0.5 && self.min_periods_wavelength <= 1000.0,
                "0.5 ≤ min_periods_wavelength ≤ 1000",
            ),
            (
                "classify.gap_factor",
                self.gap_factor,
                self.gap_factor > 1.0 && self.gap_factor <= 10.0,
                "1 < gap_factor ≤ 10",
            ),
            (
                "classify.min_branch_length",
                self.min_branch_length,
                self.min_branch_length > 0.0 && self.min_branch_length.is_finite(),
                "min_branch_length > 0 (ξ)",
            ),
            (
                "classify.asymmetric_min_periods",
                self.asymmetric_min_periods,
                self.asymmetric_min_periods >= 0.0 && self.asymmetric_min_periods <= 1000.0,
                "0 ≤ asymmetric_min_periods ≤ 1000",
            ),
        ];
        for (key, v, ok, allowed) in checks {
            if !ok {
                return Err(range_error(key, v, allowed));
            }
        }
        Ok(())
    }
}
