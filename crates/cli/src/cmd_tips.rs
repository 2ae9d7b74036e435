//! `pfrac tips`: one stored job's tip series, or a run directory's tip.csv (of a run still going
//! too), as CSV, as the trace picture of `pfrac run --snapshots` (v(d), and the crack path
//! y_tip(x_tip)) and/or as the trace analysis.

use crate::campaign::{store_error, DEFAULT_DB};
use crate::BadInput;
use clap::Args;
use pfrac_solver::model::observing::ClassifyConfig;
use pfrac_solver::observers::analysis::analyze_trace;
use pfrac_solver::output::parse_tip_csv;
use pfrac_solver::Scene;
use pfrac_sweep::Store;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// A finished job's tip series from the store: t, x_tip, y_tip, v, shift and the energy budget at
/// every logged step. With neither --csv nor --png the CSV goes to stdout. Given a `pfrac run`
/// directory (or a tip.csv) instead of a key, its series as far as it has been written: the trace
/// of a run still going (`pfrac tips runs/a --png trace.png`).
#[derive(Args)]
pub struct TipsArgs {
    /// The job: its key, or a prefix of it that only one job has (`pfrac query` shows 12
    /// characters); or a run directory, or a tip.csv file.
    job: String,
    #[arg(long, default_value = DEFAULT_DB)]
    db: PathBuf,
    /// Write the series to this file as CSV (`-`: stdout).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Draw v(d)/c_s and y_tip(x_tip) into this PNG.
    #[arg(long)]
    png: Option<PathBuf>,
    /// Print the trace analysis (SPEC §6) of the series read as one JSON line: v_steady over its
    /// final window, and the oscillation (amplitude, wavelength, periods, onset) wherever it ran
    /// after the start-up transient: is a running run oscillating yet? The thresholds are the run
    /// directory's scene.toml [classify], or the defaults.
    #[arg(long)]
    analyse: bool,
    /// Only the samples with x_tip > X (ξ), for every output: the trace after a kick or a swing.
    #[arg(long, value_name = "X")]
    after_x: Option<f64>,
}

pub fn main(a: TipsArgs) -> anyhow::Result<ExitCode> {
    let given = PathBuf::from(&a.job);
    // A run directory's own scene.toml holds the thresholds `--analyse` uses.
    let run_dir = given.is_dir().then(|| given.clone());
    let file = if given.is_dir() {
        Some(given.join("tip.csv"))
    } else if given.is_file() {
        Some(given)
    } else if a.job.contains(std::path::MAIN_SEPARATOR) || a.job.ends_with(".csv") {
        // Keys are hex: this was meant as a path.
        return Err(BadInput(format!("{}: no such run directory or file", a.job)).into());
    } else {
        None
    };
    // What the messages name: the file read, or the store's job.
    let (what, csv) = match file {
        Some(f) => {
            let mut csv = std::fs::read_to_string(&f)
                .map_err(|e| BadInput(format!("{}: {e}", f.display())))?;
            // A running run may be halfway through a line: keep the whole ones.
            csv.truncate(csv.rfind('\n').map_or(0, |i| i + 1));
            (f.display().to_string(), Some(csv))
        }
        None => {
            let (key, csv) = from_store(&a)?;
            (format!("job {key}"), csv)
        }
    };
    let Some(mut csv) = csv else {
        return Err(BadInput(format!(
            "{what} has no tip series: it has not finished (`pfrac peek {} --db {}` classifies it \
             from its checkpoint, `--tips FILE` gives its trace so far)",
            a.job,
            a.db.display()
        ))
        .into());
    };
    // Parsed once, for whatever needs the samples; with --after-x the CSV is written back from
    // the samples kept (csv_row gives the rows the run wrote, bit for bit).
    let tips = if a.png.is_some() || a.analyse || a.after_x.is_some() {
        let mut tips = parse_tip_csv(&csv).map_err(|e| anyhow::anyhow!("{what}: {e}"))?;
        if let Some(x) = a.after_x {
            tips.retain(|s| s.x_tip > x);
            csv = pfrac_solver::output::tip_csv(&tips);
        }
        tips
    } else {
        Vec::new()
    };
    match &a.csv {
        Some(p) if p.as_os_str() != "-" => std::fs::write(p, &csv)?,
        Some(_) => std::io::stdout().lock().write_all(csv.as_bytes())?,
        None if a.png.is_none() && !a.analyse => {
            std::io::stdout().lock().write_all(csv.as_bytes())?
        }
        None => {}
    }
    if let Some(p) = &a.png {
        crate::snapshot::trace_plot(&tips, p).map_err(|e| anyhow::anyhow!(e))?;
        eprintln!(
            "{}: the trace of {what} ({} samples)",
            p.display(),
            tips.len()
        );
    }
    if a.analyse {
        let cfg = match &run_dir {
            Some(d) if d.join("scene.toml").is_file() => {
                let text = std::fs::read_to_string(d.join("scene.toml"))?;
                Scene::from_toml_with_sets(&text, &[])
                    .map_err(|e| BadInput(format!("{}: {e}", d.join("scene.toml").display())))?
                    .classify
            }
            _ => ClassifyConfig::default(),
        };
        let trace = analyze_trace(&tips, &cfg);
        println!("{}", serde_json::to_string(&trace)?);
    }
    Ok(ExitCode::SUCCESS)
}

/// The tip series of job `a.job` in the store `a.db`: (its key, the CSV if it has finished).
fn from_store(a: &TipsArgs) -> anyhow::Result<(String, Option<String>)> {
    let rt = tokio::runtime::Runtime::new()?;
    let got = rt.block_on(async {
        let store = Store::open_read(&a.db).await.map_err(store_error)?;
        let r = async {
            let key = crate::campaign::job_key(&store, &a.db, &a.job).await?;
            let csv = store.tip_csv(&key).await.map_err(store_error)?;
            anyhow::Ok((key, csv))
        }
        .await;
        store.close().await;
        r
    })?;
    Ok(got)
}
