//! `pfrac study convergence`: one scene at ladders of resolution — grid spacing h, time-step
//! factor, box size — each observable's error against the finest rung with the wall time it cost,
//! and the observed order between rungs. Writes `report.csv`, `report.md` and a work-precision
//! plot `work_precision.png` (error against wall time, log-log, one panel per observable of
//! [`PLOTTED`] with one curve per ladder). Each ladder is also written as a campaign file (`ladder-KEY.toml`) so that it can run
//! on the store with `pfrac sweep run`.

use crate::BadInput;
use clap::Args;
use pfrac_solver::{run, Outcome, RunOptions, RunResult, Scene};
use plotters::prelude::*;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct ConvergenceArgs {
    /// The scene file.
    scene: PathBuf,
    /// A ladder KEY=V1,V2,... (repeatable), coarsest first, finest last. KEY is h, dt_factor, or
    /// box (a factor on both lx and ly). Default: h=0.5,0.35,0.25,0.175 dt_factor=0.65,0.45,0.3
    /// box=0.5,0.75,1.
    #[arg(long = "ladder", value_name = "KEY=V1,V2,...")]
    ladders: Vec<String>,
    /// Override scene keys, as in `pfrac run --set`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Report directory.
    #[arg(long)]
    out: PathBuf,
    /// Threads per run.
    #[arg(long, default_value_t = 2)]
    threads: usize,
}

/// The observables compared across rungs (name, getter).
type Getter = fn(&RunResult) -> Option<f64>;
/// Observables near zero for a straight crack, compared by absolute error (in ξ), not relative.
const ABSOLUTE: [&str; 1] = ["amplitude"];

const OBSERVABLES: [(&str, Getter); 7] = [
    ("v_steady", |r| r.observables.v_steady),
    ("v_onset", |r| r.observables.v_onset),
    ("wavelength", |r| r.observables.wavelength),
    ("amplitude", |r| r.observables.amplitude),
    ("gamma_measured", |r| r.observables.gamma_measured),
    ("ell_05", |r| r.observables.ell_05),
    ("distance", |r| r.observables.distance),
];

/// The observables the work-precision plot draws, one panel each: the ones a study is read
/// for. The others stay in the tables.
const PLOTTED: [&str; 3] = ["v_steady", "gamma_measured", "ell_05"];

struct Rung {
    key: String,
    value: f64,
    result: RunResult,
}

fn parse_ladder(s: &str) -> Result<(String, Vec<f64>), BadInput> {
    let (k, vs) = s
        .split_once('=')
        .ok_or_else(|| BadInput(format!("--ladder {s}: expected KEY=V1,V2,...")))?;
    if !matches!(k, "h" | "dt_factor" | "box") {
        return Err(BadInput(format!(
            "--ladder {s}: KEY must be h, dt_factor or box"
        )));
    }
    let vals: Result<Vec<f64>, _> = vs.split(',').map(|v| v.trim().parse::<f64>()).collect();
    let vals = vals.map_err(|_| BadInput(format!("--ladder {s}: values must be numbers")))?;
    if vals.len() < 2 {
        return Err(BadInput(format!("--ladder {s}: at least two rungs")));
    }
    Ok((k.to_string(), vals))
}

/// The size of a rung's discretisation error scale: h, dt_factor, or 1/box.
fn resolution(key: &str, v: f64) -> f64 {
    if key == "box" {
        1.0 / v
    } else {
        v
    }
}

pub fn main(a: ConvergenceArgs) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(&a.scene)
        .map_err(|e| BadInput(format!("{}: {e}", a.scene.display())))?;
    let base = Scene::from_toml_with_sets(&text, &a.sets)
        .map_err(|e| BadInput(format!("{}: {e}", a.scene.display())))?;
    let ladders: Vec<(String, Vec<f64>)> = if a.ladders.is_empty() {
        vec![
            ("h".into(), vec![0.5, 0.35, 0.25, 0.175]),
            ("dt_factor".into(), vec![0.65, 0.45, 0.3]),
            ("box".into(), vec![0.5, 0.75, 1.0]),
        ]
    } else {
        a.ladders
            .iter()
            .map(|s| parse_ladder(s))
            .collect::<Result<_, _>>()?
    };
    std::fs::create_dir_all(&a.out)?;
    let mut rungs: Vec<Rung> = Vec::new();
    for (key, values) in &ladders {
        write_campaign(&a, &base, key, values)?;
        for &v in values {
            let mut scene = base.clone();
            match key.as_str() {
                "h" => scene.h = v,
                "dt_factor" => scene.dt_factor = v,
                _ => {
                    // The start-up transient grows with the box (waves cross it), so a larger
                    // box also runs longer; a smaller one keeps the base t_end, which the
                    // classifier's final window needs.
                    scene.lx = base.lx * v;
                    scene.ly = base.ly * v;
                    scene.t_end = base.t_end * v.max(1.0);
                }
            }
            scene
                .validate()
                .map_err(|e| BadInput(format!("{key} = {v}: {e}")))?;
            let out = run(
                &scene,
                RunOptions {
                    threads: Some(a.threads),
                    ..Default::default()
                },
                vec![],
            )
            .map_err(|e| BadInput(format!("{key} = {v}: {e}")))?;
            eprintln!(
                "{key} = {v}: {} {} in {:.1} s, v_steady = {:?}",
                out.result.status.as_str(),
                out.result.observables.outcome.map_or("-", Outcome::as_str),
                out.result.wall_seconds,
                out.result.observables.v_steady
            );
            rungs.push(Rung {
                key: key.clone(),
                value: v,
                result: out.result,
            });
        }
    }
    report(&a, &rungs)?;
    Ok(ExitCode::SUCCESS)
}

/// The ladder as a campaign file over the store: the base scene inline, one axis.
fn write_campaign(
    a: &ConvergenceArgs,
    base: &Scene,
    key: &str,
    values: &[f64],
) -> anyhow::Result<()> {
    let scene: toml::Table = toml::from_str(&base.to_toml())?;
    let name = format!(
        "convergence-{}-{key}",
        a.scene
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("scene")
    );
    let mut axes = toml::Table::new();
    if key == "box" {
        // The box ladder is a paired axis: lx, ly and t_end move together (as in the study).
        axes.insert(
            "lx+ly+t_end".into(),
            values
                .iter()
                .map(|v| {
                    toml::Value::Array(vec![
                        toml::Value::Float(base.lx * v),
                        toml::Value::Float(base.ly * v),
                        toml::Value::Float(base.t_end * v.max(1.0)),
                    ])
                })
                .collect::<Vec<_>>()
                .into(),
        );
    } else {
        axes.insert(
            key.into(),
            values
                .iter()
                .map(|v| toml::Value::Float(*v))
                .collect::<Vec<_>>()
                .into(),
        );
    }
    let mut c = toml::Table::new();
    c.insert("name".into(), name.into());
    c.insert("scene".into(), scene.into());
    c.insert("axes".into(), axes.into());
    std::fs::write(
        a.out.join(format!("ladder-{key}.toml")),
        toml::to_string(&c)?,
    )?;
    Ok(())
}

fn report(a: &ConvergenceArgs, rungs: &[Rung]) -> anyhow::Result<()> {
    let mut csv = String::from("ladder,value,status,outcome,wall_seconds");
    for (n, _) in OBSERVABLES {
        csv.push_str(&format!(",{n},{n}_error,{n}_order"));
    }
    csv.push('\n');
    let mut md = String::new();
    // (observable, ladder) → [(wall, error)]
    let mut curves: Vec<Curve> = Vec::new();
    // (ladder, observable) → [(resolution, error)], for the fitted order.
    type Fit<'a> = (&'a str, &'a str, Vec<(f64, f64)>);
    let mut fits: Vec<Fit> = Vec::new();
    let keys: Vec<&str> = {
        let mut k: Vec<&str> = rungs.iter().map(|r| r.key.as_str()).collect();
        k.dedup();
        k
    };
    for key in keys {
        let ladder: Vec<&Rung> = rungs.iter().filter(|r| r.key == key).collect();
        // The reference is the finest rung that completed (a diverged finest rung has nothing to
        // compare against).
        let fi = ladder
            .iter()
            .rposition(|r| r.result.status.as_str() == "completed")
            .unwrap_or(ladder.len() - 1);
        let finest = ladder[fi];
        md.push_str(&format!(
            "### Ladder `{key}` (reference: {key} = {})\n\n| {key} | status | outcome | wall (s) |",
            finest.value
        ));
        for (n, _) in OBSERVABLES {
            md.push_str(&format!(" {n} | error | order |"));
        }
        md.push_str("\n|---|---|---|---|");
        md.push_str(&"---|---|---|".repeat(OBSERVABLES.len()));
        md.push('\n');
        for (i, r) in ladder.iter().enumerate() {
            let res = &r.result;
            let outcome = res.observables.outcome.map_or("-", Outcome::as_str);
            let same_class = res.observables.outcome == finest.result.observables.outcome;
            csv.push_str(&format!(
                "{key},{},{},{},{}",
                r.value,
                res.status.as_str(),
                outcome,
                res.wall_seconds
            ));
            md.push_str(&format!(
                "| {} | {} | {}{} | {:.1} |",
                r.value,
                res.status.as_str(),
                outcome,
                if same_class { "" } else { " (differs)" },
                res.wall_seconds
            ));
            for (n, get) in OBSERVABLES {
                let v = get(res);
                let fine = get(&finest.result);
                let error = |x: f64, f: f64| {
                    if ABSOLUTE.contains(&n) {
                        (x - f).abs()
                    } else {
                        (x - f).abs() / f.abs().max(1e-12)
                    }
                };
                let err = match (v, fine) {
                    (Some(x), Some(f)) if i < fi => Some(error(x, f)),
                    _ => None,
                };
                // Observed order from this rung and the next finer one (both against the reference).
                let order = match (err, ladder.get(i + 1)) {
                    (Some(e1), Some(next)) if i + 1 < fi => {
                        let e2 = match (get(&next.result), fine) {
                            (Some(x), Some(f)) => Some(error(x, f)),
                            _ => None,
                        };
                        e2.filter(|e2| *e2 > 0.0 && e1 > 0.0).map(|e2| {
                            (e1 / e2).ln()
                                / (resolution(key, r.value) / resolution(key, next.value)).ln()
                        })
                    }
                    _ => None,
                };
                let f = |x: Option<f64>| x.map(|x| format!("{x:.4}")).unwrap_or_else(|| "-".into());
                csv.push_str(&format!(",{},{},{}", f(v), f(err), f(order)));
                md.push_str(&format!(" {} | {} | {} |", f(v), f(err), f(order)));
                if let Some(e) = err.filter(|e| *e > 0.0) {
                    match curves.iter_mut().find(|(o, k, _)| *o == n && *k == key) {
                        Some((_, _, pts)) => pts.push((res.wall_seconds, e)),
                        None => curves.push((
                            n.to_string(),
                            key.to_string(),
                            vec![(res.wall_seconds, e)],
                        )),
                    }
                    let r = resolution(key, r.value);
                    match fits.iter_mut().find(|(k, o, _)| *k == key && *o == n) {
                        Some((_, _, pts)) => pts.push((r, e)),
                        None => fits.push((key, n, vec![(r, e)])),
                    }
                }
            }
            csv.push('\n');
            md.push('\n');
        }
        md.push('\n');
    }
    md.push_str(
        "### Fitted orders\n\n| ladder | observable | rungs | fitted order |\n|---|---|---|---|\n",
    );
    for (key, n, pts) in &fits {
        let order = fitted_order(pts)
            .map(|p| format!("{p:.2}"))
            .unwrap_or_else(|| "-".into());
        md.push_str(&format!("| {key} | {n} | {} | {order} |\n", pts.len()));
    }
    md.push_str("\nErrors are relative, |x − x_ref|/|x_ref| (amplitude: absolute, in ξ), against the finest completed rung; the order is log(e_i/e_{i+1})/log(r_i/r_{i+1}) with r = h, dt_factor or 1/box; the fitted order is the least-squares slope of log e against log r over the rungs with an error. The box ladder also scales t_end by the box factor where it is above 1.\n");
    std::fs::write(a.out.join("report.csv"), csv)?;
    std::fs::write(a.out.join("report.md"), md)?;
    plot(&a.out.join("work_precision.png"), &curves).map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    eprintln!(
        "wrote {}/report.md, report.csv, work_precision.png",
        a.out.display()
    );
    Ok(())
}

/// Least-squares slope of log(error) against log(resolution), from at least two points.
fn fitted_order(pts: &[(f64, f64)]) -> Option<f64> {
    if pts.len() < 2 {
        return None;
    }
    let (xs, ys): (Vec<f64>, Vec<f64>) = pts.iter().map(|(r, e)| (r.ln(), e.ln())).unzip();
    let n = xs.len() as f64;
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// One curve of the plot: observable, ladder, (wall seconds, error) per rung.
type Curve = (String, String, Vec<(f64, f64)>);

/// The colour of a ladder's curve, the same in every panel.
fn ladder_color(key: &str) -> RGBColor {
    match key {
        "h" => RGBColor(31, 119, 180),
        "dt_factor" => RGBColor(214, 39, 40),
        _ => RGBColor(44, 160, 44),
    }
}

fn plot(path: &std::path::Path, curves: &[Curve]) -> Result<(), Box<dyn std::error::Error>> {
    crate::font::ensure_font();
    let root = BitMapBackend::new(path, (1500, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let (title, body) = root.split_vertically(40);
    title.titled(
        "Error against wall time, one curve per ladder",
        ("sans-serif", 24),
    )?;
    let panels = body.split_evenly((1, PLOTTED.len()));
    for (panel, name) in panels.iter().zip(PLOTTED) {
        let mine: Vec<&Curve> = curves.iter().filter(|(o, _, _)| o == name).collect();
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for (x, y) in mine.iter().flat_map(|(_, _, p)| p.iter()) {
            x0 = x0.min(*x);
            x1 = x1.max(*x);
            y0 = y0.min(*y);
            y1 = y1.max(*y);
        }
        if mine.is_empty() {
            (x0, x1, y0, y1) = (1.0, 10.0, 1e-3, 1.0);
        }
        let mut chart = ChartBuilder::on(panel)
            .caption(name, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(
                (x0 / 1.5..x1 * 1.5).log_scale(),
                (y0 / 2.0..y1 * 2.0).log_scale(),
            )?;
        chart
            .configure_mesh()
            .x_desc("wall time (s)")
            .y_desc("relative error against the finest rung")
            .label_style(("sans-serif", 14))
            .draw()?;
        for (_, key, pts) in mine {
            let color = ladder_color(key);
            let mut pts = pts.clone();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
                .label(key.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            chart.draw_series(pts.iter().map(|p| Circle::new(*p, 4, color.filled())))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()?;
    }
    root.present()?;
    Ok(())
}
