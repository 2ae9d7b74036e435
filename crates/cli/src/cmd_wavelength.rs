//! `pfrac wavelength`: the wavelength curves of a stored campaign (Fig. 2 of the paper): (a) λ/ξ
//! against Γ0/μξ with the fitted line λ/ξ = α + β Γ0/μξ per material and the paper's α = 13 ± 1,
//! (b) ℓ/ξ against Γ0/μξ, (c) λ/ξ against ℓ/ξ. SVK circles, NH squares, TNH diamonds, as in the
//! paper. Prints every point, and each line's α and β with their standard errors (`--fit`: as
//! text or one JSON object per material).

use crate::campaign::{campaign_name, read_rows, DEFAULT_DB};
use crate::figure::{self, DrawResult, Figure};
use clap::{Args, ValueEnum};
use pfrac_sweep::{LineFit, Series, WavelengthCurves, PAPER_ALPHA};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;

/// The oscillating runs of a campaign (outcome oscillatory, or a tip-split after oscillations),
/// their wavelength λ and nonlinear length ℓ (r ≥ 0.5) against Γ0/μξ, per material. Runs that
/// are straight, split from a straight crack, or have too few periods for a λ are left out and
/// counted. A campaign for it: sweeps/paper/fig2a-nh.toml.
///
/// The fit (`--fit`), per material: λ/ξ = α + β·Γ0/μξ by least squares over the material's
/// oscillating runs, with λ in ξ and Γ0/μξ = 2.8663·e_c dimensionless, so α is in ξ (the
/// wavelength as Γ0/μξ → 0; the paper has α = 13 ± 1 for NH and SVK) and β in ξ per unit
/// Γ0/μξ (the paper has β_SVK > β_NH). alpha_err and beta_err are standard errors: the square
/// roots of the diagonal of s²·(XᵀX)⁻¹, X the rows (1, Γ0/μξ), s² the residual sum of squares
/// over n − 2. n is the number of runs the line is fitted to (every oscillating run of the
/// material that has a λ). With n = 2 the line has no error bars (null); with fewer than two
/// distinct Γ0/μξ there is no line (alpha and beta null).
///
///   pfrac wavelength --db results/paper.db --campaign fig4-nh --fit --format json
///   {"material":"neo-hookean","alpha":…,"alpha_err":…,"beta":…,"beta_err":…,"n":…}
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct WavelengthArgs {
    #[arg(long, default_value = DEFAULT_DB)]
    db: PathBuf,
    /// The campaign (a name or its file); give it again for more (`--campaign fig4-nh
    /// --campaign fig4-svk`: both laws in one figure and one fit each). A job two of them share
    /// counts once.
    #[arg(long, required = true)]
    campaign: Vec<String>,
    /// The figure: a .svg or .png file (needed unless --fit).
    #[arg(long, required_unless_present = "fit")]
    out: Option<PathBuf>,
    /// Print each material's fit λ/ξ = α + β·Γ0/μξ with standard errors on stdout.
    #[arg(long)]
    fit: bool,
    /// How --fit prints: text, or json (one object per material and line: material, alpha,
    /// alpha_err, beta, beta_err, n).
    #[arg(long, value_enum, default_value = "text", requires = "fit")]
    format: FitFormat,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum FitFormat {
    Text,
    Json,
}

pub fn main(a: WavelengthArgs) -> anyhow::Result<ExitCode> {
    let names = a
        .campaign
        .iter()
        .map(|c| campaign_name(c))
        .collect::<anyhow::Result<Vec<_>>>()?;
    if let Some(out) = &a.out {
        figure::check_out(out)?;
    }
    let mut seen = std::collections::HashSet::new();
    let mut rows = Vec::new();
    for n in &names {
        for r in read_rows(&a.db, Some(n))? {
            let job = r
                .iter()
                .find(|(k, _)| k == "job")
                .map(|(_, v)| v.to_string());
            if seen.insert(job.unwrap_or_default()) {
                rows.push(r);
            }
        }
    }
    let name = names.join(" + ");
    let curves = WavelengthCurves::from_rows(&name, &rows);
    if let Some(out) = &a.out {
        figure::write(&Curves(&curves), out)?;
    }
    let opt = |v: Option<f64>| v.map_or("null".into(), |v| format!("{v:.2}"));
    for s in &curves.series {
        for p in &s.points {
            eprintln!(
                "{} Γ0/μξ={:.4} W/Γ0={} h={}: λ={:.2} ℓ0.5={} A={} ({})",
                s.material,
                p.gamma0_over_mu_xi,
                p.w_over_gamma0,
                p.h,
                p.wavelength,
                opt(p.ell_05),
                opt(p.amplitude),
                p.outcome
            );
        }
        let line = fit_text(s);
        match (a.fit, a.format) {
            (true, FitFormat::Json) => {
                println!("{}", fit_json(s));
                eprintln!("{line}");
            }
            (true, FitFormat::Text) => println!("{line}"),
            (false, _) => eprintln!("{line}"),
        }
    }
    let n: usize = curves.series.iter().map(|s| s.points.len()).sum();
    eprintln!(
        "{}{} oscillating runs, {} jobs left out (not oscillating, no λ, or not run)",
        a.out
            .as_ref()
            .map_or(String::new(), |o| format!("{}: ", o.display())),
        n,
        curves.left_out
    );
    if n == 0 {
        eprintln!("warning: {name} has no oscillating run with a wavelength yet");
    }
    Ok(ExitCode::SUCCESS)
}

/// A material's fit as one line of text, saying why a line or its error bars are missing.
fn fit_text(s: &Series) -> String {
    let pm = |v: f64, e: Option<f64>| match e {
        Some(e) => format!("{v:.2} ± {e:.2}"),
        None => format!("{v:.2}"),
    };
    match s.fit {
        Some(f @ LineFit { n, .. }) => format!(
            "{}: λ/ξ = ({}) + ({}) Γ0/μξ over {n} points{} (the paper: α = {} ± {})",
            s.material,
            pm(f.alpha, f.alpha_err),
            pm(f.beta, f.beta_err),
            if f.alpha_err.is_none() {
                ", no error bars (fewer than three points)"
            } else {
                ""
            },
            PAPER_ALPHA.0,
            PAPER_ALPHA.1
        ),
        None => format!(
            "{}: no line ({} points, fewer than two values of Γ0/μξ)",
            s.material,
            s.points.len()
        ),
    }
}

/// A material's fit as the JSON object `--fit --format json` prints; alpha and beta null where
/// there is no line, the errors null where there are fewer than three points.
fn fit_json(s: &Series) -> serde_json::Value {
    let f = s.fit;
    json!({
        "material": s.material,
        "alpha": f.map(|f| f.alpha),
        "alpha_err": f.and_then(|f| f.alpha_err),
        "beta": f.map(|f| f.beta),
        "beta_err": f.and_then(|f| f.beta_err),
        "n": f.map_or(s.points.len(), |f| f.n),
    })
}

const PANEL: (u32, u32) = (460, 440);
const R: i32 = 6;

struct Curves<'a>(&'a WavelengthCurves);

impl Figure for Curves<'_> {
    fn size(&self) -> (u32, u32) {
        (3 * PANEL.0, PANEL.1 + 36)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>
    where
        DB::ErrorType: 'static,
    {
        draw(self.0, root)
    }
}

/// The colour of a material's points and line.
fn colour(material: &str) -> RGBColor {
    match material {
        "saint-venant-kirchhoff" => RGBColor(214, 39, 40),
        "neo-hookean" => RGBColor(31, 119, 180),
        "truncated-neo-hookean" => RGBColor(44, 160, 44),
        _ => RGBColor(127, 127, 127),
    }
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws `pts` with the material's marker (SVK circles, NH squares, TNH diamonds, others
/// triangles), labelled with the material for the legend when `label`.
fn markers<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    material: &str,
    pts: Vec<(f64, f64)>,
    label: bool,
) -> DrawResult<DB>
where
    DB::ErrorType: 'static,
{
    let c = colour(material);
    let r = R;
    let name = material.to_string();
    macro_rules! series {
        ($mk:expr) => {{
            let s = chart.draw_series(pts.into_iter().map(|p| EmptyElement::at(p) + $mk))?;
            if label {
                s.label(name)
                    .legend(move |(x, y)| EmptyElement::at((x, y)) + $mk);
            }
        }};
    }
    match material {
        "saint-venant-kirchhoff" => series!(Circle::new((0, 0), r, c.filled())),
        "neo-hookean" => series!(Rectangle::new([(-r, -r), (r, r)], c.filled())),
        "truncated-neo-hookean" => series!(Polygon::new(
            vec![(0, -r - 1), (r + 1, 0), (0, r + 1), (-r - 1, 0)],
            c.filled()
        )),
        _ => series!(Polygon::new(
            vec![(-r, r - 1), (r, r - 1), (0, -r)],
            c.filled()
        )),
    }
    Ok(())
}

fn max_of(vals: impl Iterator<Item = f64>, floor: f64) -> f64 {
    vals.filter(|v| v.is_finite()).fold(floor, f64::max)
}

fn draw<DB: DrawingBackend>(c: &WavelengthCurves, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!(
            "{}: oscillation wavelength and nonlinear length",
            c.campaign
        ),
        ("sans-serif", 22),
    )?;
    let pts = || c.series.iter().flat_map(|s| &s.points);
    let g_max = 1.12 * max_of(pts().map(|p| p.gamma0_over_mu_xi), 0.1);
    let l_max = 1.15 * max_of(pts().map(|p| p.wavelength), PAPER_ALPHA.0 + PAPER_ALPHA.1);
    let e_max = 1.15 * max_of(pts().filter_map(|p| p.ell_05), 1.0);
    let areas = root.split_evenly((1, 3));
    let panels: [(&str, &str, &str, f64, f64); 3] = [
        ("(a) λ/ξ vs Γ₀/μξ", "Γ₀/μξ", "λ/ξ", g_max, l_max),
        ("(b) ℓ/ξ vs Γ₀/μξ", "Γ₀/μξ", "ℓ/ξ (r ≥ 0.5)", g_max, e_max),
        ("(c) λ/ξ vs ℓ/ξ", "ℓ/ξ (r ≥ 0.5)", "λ/ξ", e_max, l_max),
    ];
    for (k, ((caption, xd, yd, x1, y1), area)) in panels.into_iter().zip(areas.iter()).enumerate() {
        let mut chart = ChartBuilder::on(area)
            .caption(caption, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(48)
            .build_cartesian_2d(0.0..x1, 0.0..y1)?;
        chart
            .configure_mesh()
            .x_desc(xd)
            .y_desc(yd)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for s in &c.series {
            let xy: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter_map(|p| match k {
                    0 => Some((p.gamma0_over_mu_xi, p.wavelength)),
                    1 => p.ell_05.map(|e| (p.gamma0_over_mu_xi, e)),
                    _ => p.ell_05.map(|e| (e, p.wavelength)),
                })
                .collect();
            if k == 0 {
                fit_line(&mut chart, s, x1)?;
            }
            markers(&mut chart, &s.material, xy, k == 0)?;
        }
        if k == 0 {
            // The paper's intercept: λ → (13 ± 1) ξ as Γ0/μξ → 0.
            let (a, da) = PAPER_ALPHA;
            let w = 0.012 * x1;
            chart
                .draw_series([
                    PathElement::new(vec![(0.0, a - da), (0.0, a + da)], BLACK.stroke_width(3)),
                    PathElement::new(vec![(0.0, a), (w, a)], BLACK.stroke_width(2)),
                ])?
                .label("paper: α = 13 ± 1")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y - 6), (x, y + 6)], BLACK.stroke_width(3))
                });
            if !c.series.is_empty() {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::LowerRight)
                    .background_style(WHITE.mix(0.85))
                    .border_style(RGBColor(200, 200, 200))
                    .label_font(("sans-serif", 13))
                    .draw()?;
            } else {
                area.draw(&Text::new(
                    "no oscillating runs yet",
                    (80, 80),
                    ("sans-serif", 16).into_font(),
                ))?;
            }
        }
    }
    Ok(())
}

/// The fitted line of a material, from Γ0/μξ = 0 to the panel's edge.
fn fit_line<DB: DrawingBackend>(chart: &mut Chart<'_, DB>, s: &Series, x1: f64) -> DrawResult<DB>
where
    DB::ErrorType: 'static,
{
    if let Some(f) = s.fit {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(0.0, f.alpha), (x1, f.alpha + f.beta * x1)],
            colour(&s.material).mix(0.7).stroke_width(2),
        )))?;
    }
    Ok(())
}
