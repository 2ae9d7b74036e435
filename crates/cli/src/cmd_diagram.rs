//! `pfrac diagram`: the stability phase diagram of a stored campaign (Fig. 4), W/Γ0 across and
//! Γ0/μξ up, one panel per material: straight diamonds, oscillatory circles, tip-split squares
//! (open, with a green dot, for a split after oscillations), arrested, inconclusive and
//! unclassified marked apart, failures in red. For a campaign that refines, each bracket of a
//! boundary is a band over the points between its two ends, crossed by a bar at its middle: grey
//! and black when resolved, orange while still wider than tol, red with a `?` when unresolved (an
//! end is no class). SVG or PNG by the file's extension. The font (DejaVu Sans,
//! crates/cli/assets/, see [`crate::font`]) is compiled in, so no system fonts are needed.

use crate::figure::{self, padded, CampaignFigure, DrawResult, Figure};
use clap::Args;
use pfrac_sweep::refine::{BracketState, Column};
use pfrac_sweep::{PhaseDiagram, PointClass};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::process::ExitCode;

#[derive(Args)]
pub struct DiagramArgs {
    #[command(flatten)]
    fig: CampaignFigure,
    /// Ring the points whose class differs between the resolutions (h, dt_factor, box) they were
    /// run at, and list them. Where a point ran at several resolutions the finest is drawn either way.
    #[arg(long)]
    mark_changes: bool,
}

pub fn main(a: DiagramArgs) -> anyhow::Result<ExitCode> {
    let (name, rows) = a.fig.rows()?;
    let diagram = PhaseDiagram::from_rows(&name, &rows);
    let (tol, columns) = match crate::cmd_boundaries::refined_columns(&a.fig.db, &name)? {
        Some((tol, c)) => (tol, c),
        None => (f64::INFINITY, Vec::new()),
    };
    figure::write(
        &Diagram {
            d: &diagram,
            mark_changes: a.mark_changes,
            columns: &columns,
            tol,
        },
        &a.fig.out,
    )?;
    let mut n = [0usize; 3];
    for b in columns.iter().flat_map(|c| c.brackets()) {
        n[b.state(tol) as usize] += 1;
    }
    if !columns.is_empty() {
        eprintln!(
            "{}: brackets drawn as bands: {} resolved, {} open, {} unresolved",
            a.fig.out.display(),
            n[BracketState::Resolved as usize],
            n[BracketState::Open as usize],
            n[BracketState::Unresolved as usize]
        );
    }
    if a.mark_changes {
        for panel in &diagram.panels {
            for c in panel.class_changes() {
                let runs: Vec<String> = c
                    .runs
                    .iter()
                    .map(|(r, k)| {
                        format!(
                            "{} at h={} dt_factor={} {}×{}",
                            k.as_str(),
                            r.h,
                            r.dt_factor,
                            r.lx,
                            r.ly
                        )
                    })
                    .collect();
                eprintln!(
                    "class changed: {} W/Γ0={} Γ0/μξ={:.4}: {}",
                    panel.material,
                    c.physical.w_over_gamma0,
                    c.physical.gamma0_over_mu_xi,
                    runs.join("; ")
                );
            }
        }
    }
    let counts: Vec<String> = diagram
        .counts()
        .iter()
        .map(|(c, n)| format!("{} {n}", c.as_str()))
        .collect();
    eprintln!(
        "{}: {} panels, {} points ({})",
        a.fig.out.display(),
        diagram.panels.len(),
        rows.len(),
        counts.join(", ")
    );
    Ok(ExitCode::SUCCESS)
}

/// Pixel size of one panel.
const PANEL: (u32, u32) = (520, 480);

/// The diagram, whether to ring the points whose class changed with the resolution, and the
/// columns of a campaign that refines (none otherwise) with its tol.
struct Diagram<'a> {
    d: &'a PhaseDiagram,
    mark_changes: bool,
    columns: &'a [Column],
    tol: f64,
}

impl Figure for Diagram<'_> {
    fn size(&self) -> (u32, u32) {
        let width = PANEL.0 * self.d.panels.len().max(1) as u32;
        (width, PANEL.1 + 32 + legend_height(&self.d.counts(), width))
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>
    where
        DB::ErrorType: 'static,
    {
        draw(self, root)
    }
}

const R: i32 = 6;
const BLUE: RGBColor = RGBColor(31, 119, 180);
const GREEN: RGBColor = RGBColor(44, 160, 44);
const PURPLE: RGBColor = RGBColor(148, 103, 189);
const GREY: RGBColor = RGBColor(127, 127, 127);
const ORANGE: RGBColor = RGBColor(230, 120, 0);
const RED: RGBColor = RGBColor(214, 39, 40);

/// Binds `$mk` to the marker maker of a class (a closure from a point, in data or pixel
/// coordinates, to an element with its shape in pixels) and runs `$body` with it. A macro, because
/// each shape is its own type in plotters. Straight: diamonds, oscillatory: circles, tip-split:
/// squares (Fig. 4), open with a green dot when it came after oscillations; arrested: grey
/// triangles; inconclusive: open orange triangles; unclassified: open circles; diverged: red
/// crosses; failed: red plus signs; not run: small grey dots. Matched in full, so a new class
/// cannot be left undrawn.
macro_rules! with_marker {
    ($class:expr, $mk:ident => $body:block) => {{
        let r = R;
        match $class {
            PointClass::Straight => {
                let $mk = |at| {
                    EmptyElement::at(at)
                        + Polygon::new(
                            vec![(0, -r - 1), (r + 1, 0), (0, r + 1), (-r - 1, 0)],
                            BLUE.filled(),
                        )
                };
                $body
            }
            PointClass::Oscillatory => {
                let $mk = |at| EmptyElement::at(at) + Circle::new((0, 0), r, GREEN.filled());
                $body
            }
            PointClass::TipSplit => {
                let $mk =
                    |at| EmptyElement::at(at) + Rectangle::new([(-r, -r), (r, r)], PURPLE.filled());
                $body
            }
            PointClass::TipSplitAsymmetric => {
                let $mk = |at| {
                    EmptyElement::at(at)
                        + Rectangle::new([(-r, -r), (r, r)], PURPLE.stroke_width(2))
                        + Circle::new((0, 0), r / 2, GREEN.filled())
                };
                $body
            }
            PointClass::Arrested => {
                let $mk = |at| {
                    EmptyElement::at(at)
                        + Polygon::new(vec![(-r, -r + 1), (r, -r + 1), (0, r)], GREY.filled())
                };
                $body
            }
            PointClass::Inconclusive => {
                let $mk = |at| {
                    EmptyElement::at(at)
                        + PathElement::new(
                            vec![(-r, r - 1), (r, r - 1), (0, -r), (-r, r - 1)],
                            ORANGE.stroke_width(2),
                        )
                };
                $body
            }
            PointClass::Unclassified => {
                let $mk = |at| EmptyElement::at(at) + Circle::new((0, 0), r, BLACK.stroke_width(1));
                $body
            }
            PointClass::Diverged => {
                let $mk = |at| EmptyElement::at(at) + Cross::new((0, 0), r, RED.stroke_width(3));
                $body
            }
            PointClass::Failed => {
                let $mk = |at| {
                    EmptyElement::at(at)
                        + PathElement::new(vec![(-r, 0), (r, 0)], RED.stroke_width(3))
                        + PathElement::new(vec![(0, -r), (0, r)], RED.stroke_width(3))
                };
                $body
            }
            PointClass::NotRun => {
                let $mk = |at| EmptyElement::at(at) + Circle::new((0, 0), 2, GREY.filled());
                $body
            }
        }
    }};
}

/// Height of one row of the legend strip under the panels.
const LEGEND_ROW: u32 = 28;

fn legend_label(class: PointClass, n: usize) -> String {
    format!("{} ({n})", class.as_str())
}

/// Marker positions of the legend items in a strip `width` pixels wide (text at about 8 px per
/// character at 14 px).
fn legend_layout(counts: &[(PointClass, usize)], width: u32) -> Vec<(i32, i32)> {
    let mut out = Vec::new();
    let (mut x, mut row) = (24i32, 0i32);
    for (c, n) in counts {
        let item = 12 + 8 * legend_label(*c, *n).chars().count() as i32 + 24;
        if x > 24 && x + item > width as i32 - 8 {
            x = 24;
            row += 1;
        }
        out.push((x, 14 + row * LEGEND_ROW as i32));
        x += item;
    }
    out
}

fn legend_height(counts: &[(PointClass, usize)], width: u32) -> u32 {
    let rows = legend_layout(counts, width)
        .last()
        .map(|(_, y)| 1 + (*y as u32 - 14) / LEGEND_ROW)
        .unwrap_or(1);
    rows * LEGEND_ROW + 8
}

fn draw<DB: DrawingBackend>(fig: &Diagram, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>
where
    DB::ErrorType: 'static,
{
    let (d, mark_changes) = (fig.d, fig.mark_changes);
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!("{}: stability phase diagram", d.campaign),
        ("sans-serif", 22),
    )?;
    if d.panels.is_empty() {
        root.draw(&Text::new(
            "no jobs",
            (40, 40),
            ("sans-serif", 18).into_font(),
        ))?;
        return Ok(());
    }
    let (w, h) = root.dim_in_pixel();
    let counts = d.counts();
    let (plots, strip) = root.split_vertically(h.saturating_sub(legend_height(&counts, w)));
    let all: Vec<_> = d.panels.iter().flat_map(|p| &p.points).collect();
    // W/Γ0 = 1 (the propagation threshold) and Γ0/μξ = 0 are always in view, as in Fig. 4.
    let (x0, x1) = padded(
        all.iter().map(|p| p.physical.w_over_gamma0).chain([1.0]),
        0.25,
    );
    let y_max = all
        .iter()
        .map(|p| p.physical.gamma0_over_mu_xi)
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let (y0, y1) = (0.0, if y_max > 0.0 { 1.12 * y_max } else { 1.0 });
    let areas = plots.split_evenly((1, d.panels.len()));
    for (i, (panel, area)) in d.panels.iter().zip(areas.iter()).enumerate() {
        let letter = (b'a' + (i as u8 % 26)) as char;
        let mut res: Vec<String> = panel
            .points
            .iter()
            .map(|p| {
                let r = p.resolution;
                format!("h={} Δt×{} {}×{}", r.h, r.dt_factor, r.lx, r.ly)
            })
            .collect();
        res.sort();
        res.dedup();
        let changes = panel.class_changes();
        let mut caption = if res.len() == 1 {
            format!("({letter}) {} [{}]", panel.material, res[0])
        } else {
            format!("({letter}) {} [{} resolutions]", panel.material, res.len())
        };
        if mark_changes && res.len() > 1 {
            caption.push_str(&format!(" {} ringed: class changed", changes.len()));
        }
        let brackets: Vec<_> = fig
            .columns
            .iter()
            .filter(|c| c.material == panel.material)
            .flat_map(|c| c.brackets())
            .collect();
        let unresolved = brackets
            .iter()
            .filter(|b| b.state(fig.tol) == BracketState::Unresolved)
            .count();
        if !brackets.is_empty() {
            caption.push_str(&format!(", {} brackets", brackets.len()));
            if unresolved > 0 {
                caption.push_str(&format!(" ({unresolved} unresolved: ?)"));
            }
        }
        let mut chart = ChartBuilder::on(area)
            .caption(caption, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc("W/Γ₀")
            .y_desc("Γ₀/μξ")
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(1.0, y0), (1.0, y1)],
            GREY.mix(0.6).stroke_width(1),
        )))?;
        // One marker per physical point: its finest run.
        let finest: Vec<_> = panel
            .by_physical_point()
            .into_iter()
            .map(|g| g[0])
            .collect();
        for (class, _) in &counts {
            let pts: Vec<(f64, f64)> = finest
                .iter()
                .filter(|p| p.class == *class)
                .map(|p| (p.physical.w_over_gamma0, p.physical.gamma0_over_mu_xi))
                .collect();
            with_marker!(*class, mk => {
                chart.draw_series(pts.into_iter().map(mk))?;
            });
        }
        // The brackets, as bands over the points between their two ends.
        for b in &brackets {
            let state = b.state(fig.tol);
            let colour = match state {
                BracketState::Resolved => BLACK.mix(0.22),
                BracketState::Open => ORANGE.mix(0.45),
                BracketState::Unresolved => RED.mix(0.45),
            };
            chart.draw_series(std::iter::once(PathElement::new(
                vec![b.lo_plane, b.hi_plane],
                colour.stroke_width(2 * R as u32 + 4),
            )))?;
            // A bar across the band at its middle: the boundary, visible however narrow.
            let mid = (
                0.5 * (b.lo_plane.0 + b.hi_plane.0),
                0.5 * (b.lo_plane.1 + b.hi_plane.1),
            );
            let across = if b.lo_plane.1 == b.hi_plane.1 {
                vec![(0, -R - 8), (0, R + 8)]
            } else {
                vec![(-R - 8, 0), (R + 8, 0)]
            };
            let bar = match state {
                BracketState::Resolved => BLACK.stroke_width(2),
                BracketState::Open => ORANGE.stroke_width(2),
                BracketState::Unresolved => RED.stroke_width(2),
            };
            chart.draw_series(std::iter::once(
                EmptyElement::at(mid) + PathElement::new(across, bar),
            ))?;
            if state == BracketState::Unresolved {
                chart.draw_series(std::iter::once(
                    EmptyElement::at(mid)
                        + Text::new(
                            "?",
                            (-4, -2 * R - 14),
                            ("sans-serif", 16).into_font().color(&RED),
                        ),
                ))?;
            }
        }
        if mark_changes {
            chart.draw_series(changes.iter().map(|c| {
                EmptyElement::at((c.physical.w_over_gamma0, c.physical.gamma0_over_mu_xi))
                    + Circle::new((0, 0), R + 5, BLACK.stroke_width(2))
            }))?;
        }
    }
    // The legend: every class that occurs, with its count, wrapped into rows.
    let (w, _) = strip.dim_in_pixel();
    for ((class, n), (x, y)) in counts.iter().zip(legend_layout(&counts, w)) {
        with_marker!(*class, mk => {
            strip.draw(&mk((x, y)))?;
        });
        strip.draw(&Text::new(
            legend_label(*class, *n),
            (x + 12, y - 8),
            ("sans-serif", 14).into_font(),
        ))?;
    }
    Ok(())
}
