//! The wavelength curves of a campaign as data (Fig. 2 of the paper): per material, the
//! oscillating runs' λ/ξ and ℓ/ξ against Γ0/μξ, and the line λ/ξ = α + β Γ0/μξ fitted to them
//! by least squares with standard errors (nalgebra). Drawing them is the CLI's job.
//!
//! A run counts when it completed, has a wavelength, and is `oscillatory` or an `asymmetric`
//! tip-split (whose wavelength is that of the oscillations before the split). Straight runs can
//! carry a wavelength of swings below the amplitude threshold; they are left out.

use crate::diagram::{material_order, num, text};
use crate::store::QueryRow;
use pfrac_solver::{Outcome, SplitKind};

/// The paper's intercept, λ → αξ as Γ0/μξ → 0: α = 13 ± 1 for NH and SVK (SPEC §8).
pub const PAPER_ALPHA: (f64, f64) = (13.0, 1.0);

/// One oscillating run.
#[derive(Clone, Debug, PartialEq)]
pub struct WavePoint {
    pub job: String,
    pub gamma0_over_mu_xi: f64,
    pub w_over_gamma0: f64,
    /// λ/ξ.
    pub wavelength: f64,
    /// ℓ/ξ at r ≥ 0.5 (null when its region was not local to the tip).
    pub ell_05: Option<f64>,
    /// Half peak-to-peak of y_tip, ξ.
    pub amplitude: Option<f64>,
    /// Oscillatory, or a tip-split after oscillations.
    pub outcome: Outcome,
    pub h: f64,
}

/// The least-squares line λ/ξ = α + β Γ0/μξ through a material's points, with the standard
/// errors of α and β: the square roots of the diagonal of s² (XᵀX)⁻¹, where X has the rows
/// (1, Γ0/μξ) and s² = Σ residual² / (n − 2) is the residual variance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineFit {
    /// λ/ξ at Γ0/μξ → 0.
    pub alpha: f64,
    /// dλ/ξ per unit Γ0/μξ.
    pub beta: f64,
    /// None with two points: a line through two points has no residual to estimate it from.
    pub alpha_err: Option<f64>,
    pub beta_err: Option<f64>,
    /// Points it was fitted to (at least two distinct Γ0/μξ).
    pub n: usize,
}

impl LineFit {
    /// Least squares through the points (Γ0/μξ, λ/ξ); None unless two distinct Γ0/μξ are
    /// present.
    pub fn through(points: &[(f64, f64)]) -> Option<LineFit> {
        use nalgebra::{DMatrix, DVector};
        let mut g: Vec<f64> = points.iter().map(|p| p.0).collect();
        g.sort_by(f64::total_cmp);
        g.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * b.abs().max(1.0));
        if g.len() < 2 {
            return None;
        }
        let n = points.len();
        let x = DMatrix::from_fn(n, 2, |i, j| if j == 0 { 1.0 } else { points[i].0 });
        let y = DVector::from_iterator(n, points.iter().map(|p| p.1));
        let xt = x.transpose();
        let inv = (&xt * &x).try_inverse()?;
        let coef = &inv * (&xt * &y);
        let residual = &y - &x * &coef;
        let err = |k: usize| {
            (n > 2).then(|| (residual.norm_squared() / (n - 2) as f64 * inv[(k, k)]).sqrt())
        };
        Some(LineFit {
            alpha: coef[0],
            beta: coef[1],
            alpha_err: err(0),
            beta_err: err(1),
            n,
        })
    }
}

/// One material's points, in order of Γ0/μξ.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub material: String,
    pub points: Vec<WavePoint>,
    /// None below two distinct values of Γ0/μξ.
    pub fit: Option<LineFit>,
}

/// A campaign's wavelength curves, and how many of its jobs were not oscillating.
#[derive(Clone, Debug, PartialEq)]
pub struct WavelengthCurves {
    pub campaign: String,
    pub series: Vec<Series>,
    /// Jobs left out (not oscillating, no wavelength, or no result yet).
    pub left_out: usize,
}

impl WavelengthCurves {
    /// From the store's rows ([`crate::store::Store::rows`]), materials in the paper's order.
    pub fn from_rows(campaign: &str, rows: &[QueryRow]) -> WavelengthCurves {
        let mut series: Vec<Series> = Vec::new();
        let mut left_out = 0;
        for r in rows {
            let outcome: Option<Outcome> = text(r, "outcome").and_then(|o| o.parse().ok());
            let counts = text(r, "job_status").as_deref() == Some("completed")
                && match outcome {
                    Some(Outcome::Oscillatory) => true,
                    Some(Outcome::TipSplit) => {
                        text(r, "split_kind").and_then(|k| k.parse().ok())
                            == Some(SplitKind::Asymmetric)
                    }
                    _ => false,
                };
            let wavelength = num(r, "wavelength");
            let Some(outcome) = outcome.filter(|_| counts && wavelength.is_finite()) else {
                left_out += 1;
                continue;
            };
            let finite = |v: f64| v.is_finite().then_some(v);
            let material = text(r, "material").unwrap_or_default();
            let p = WavePoint {
                job: text(r, "job").unwrap_or_default(),
                gamma0_over_mu_xi: num(r, "gamma0_over_mu_xi"),
                w_over_gamma0: num(r, "w_over_gamma0"),
                wavelength,
                ell_05: finite(num(r, "ell_05")),
                amplitude: finite(num(r, "amplitude")),
                outcome,
                h: num(r, "h"),
            };
            match series.iter_mut().find(|s| s.material == material) {
                Some(s) => s.points.push(p),
                None => series.push(Series {
                    material,
                    points: vec![p],
                    fit: None,
                }),
            }
        }
        for s in &mut series {
            s.points
                .sort_by(|a, b| a.gamma0_over_mu_xi.total_cmp(&b.gamma0_over_mu_xi));
            let xy: Vec<(f64, f64)> = s
                .points
                .iter()
                .map(|p| (p.gamma0_over_mu_xi, p.wavelength))
                .collect();
            s.fit = LineFit::through(&xy);
        }
        series.sort_by(|a, b| material_order(&a.material, &b.material));
        WavelengthCurves {
            campaign: campaign.into(),
            series,
            left_out,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{json, Value};

    fn row(material: &str, g: f64, outcome: &str, split: Option<&str>, lambda: Value) -> QueryRow {
        vec![
            ("job".into(), json!(format!("{material}-{g}-{outcome}"))),
            ("material".into(), json!(material)),
            ("job_status".into(), json!("completed")),
            ("outcome".into(), json!(outcome)),
            ("split_kind".into(), json!(split)),
            ("gamma0_over_mu_xi".into(), json!(g)),
            ("w_over_gamma0".into(), json!(4.0)),
            ("wavelength".into(), lambda),
            ("ell_05".into(), json!(g * 30.0)),
            ("amplitude".into(), json!(1.0)),
            ("h".into(), json!(0.125)),
        ]
    }

    #[test]
    fn oscillating_runs_only_and_the_line_through_them() {
        // λ = 13 + 14 Γ0/μξ exactly at three points; a straight run with a λ, a symmetric split
        // and an oscillatory run without λ are left out.
        let rows = vec![
            row(
                "neo-hookean",
                0.573,
                "oscillatory",
                None,
                json!(13.0 + 14.0 * 0.573),
            ),
            row(
                "neo-hookean",
                0.143,
                "oscillatory",
                None,
                json!(13.0 + 14.0 * 0.143),
            ),
            row(
                "neo-hookean",
                0.287,
                "tip-split",
                Some("asymmetric"),
                json!(13.0 + 14.0 * 0.287),
            ),
            row("neo-hookean", 0.2, "straight", None, json!(40.0)),
            row(
                "neo-hookean",
                0.3,
                "tip-split",
                Some("symmetric"),
                json!(99.0),
            ),
            row("neo-hookean", 0.4, "oscillatory", None, Value::Null),
            row(
                "saint-venant-kirchhoff",
                0.057,
                "oscillatory",
                None,
                json!(15.0),
            ),
        ];
        let c = WavelengthCurves::from_rows("c", &rows);
        assert_eq!(c.left_out, 3);
        assert_eq!(c.series[0].material, "saint-venant-kirchhoff");
        assert_eq!(c.series[0].fit, None, "one point has no line");
        let nh = &c.series[1];
        let g: Vec<f64> = nh.points.iter().map(|p| p.gamma0_over_mu_xi).collect();
        assert_eq!(g, vec![0.143, 0.287, 0.573]);
        let f = nh.fit.expect("a line through three points");
        assert_eq!(f.n, 3);
        assert!((f.alpha - 13.0).abs() < 1e-9, "{f:?}");
        assert!((f.beta - 14.0).abs() < 1e-9, "{f:?}");
        assert!(
            f.alpha_err.unwrap() < 1e-9,
            "an exact line has no scatter: {f:?}"
        );
    }

    #[test]
    fn least_squares_with_standard_errors() {
        // Expected values from the closed form (β = Sxy/Sxx, α = ȳ − βx̄, s² = RSS/(n−2),
        // se(β)² = s²/Sxx, se(α)² = s²(1/n + x̄²/Sxx)) in exact rational arithmetic.
        let pts = [
            (0.0143, 13.4),
            (0.0573, 14.9),
            (0.1433, 15.2),
            (0.2866, 17.8),
            (0.5733, 20.9),
        ];
        let f = LineFit::through(&pts).expect("five points");
        assert_eq!(f.n, 5);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9 * b.abs();
        assert!(close(f.alpha, 13.658242178830182), "{f:?}");
        assert!(close(f.beta, 12.94081606424366), "{f:?}");
        assert!(close(f.alpha_err.unwrap(), 0.3295171694792999), "{f:?}");
        assert!(close(f.beta_err.unwrap(), 1.1173796149740811), "{f:?}");
    }

    #[test]
    fn two_points_have_a_line_without_error_bars() {
        let f = LineFit::through(&[(0.1, 14.0), (0.3, 18.0)]).expect("two distinct points");
        assert!(
            (f.alpha - 12.0).abs() < 1e-12 && (f.beta - 20.0).abs() < 1e-12,
            "{f:?}"
        );
        assert_eq!((f.alpha_err, f.beta_err, f.n), (None, None, 2));
        assert_eq!(LineFit::through(&[(0.1, 14.0)]), None);
        assert_eq!(LineFit::through(&[]), None);
    }

    #[test]
    fn repeated_gamma0_has_no_slope() {
        let rows = vec![
            row("neo-hookean", 0.287, "oscillatory", None, json!(16.0)),
            row("neo-hookean", 0.287, "oscillatory", None, json!(17.0)),
        ];
        let c = WavelengthCurves::from_rows("c", &rows);
        assert_eq!(c.series[0].points.len(), 2);
        assert_eq!(c.series[0].fit, None);
    }
}
