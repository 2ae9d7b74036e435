//! `pfrac boundaries`: the class boundaries a stored campaign located, one record per bracket of
//! each column (see `pfrac_sweep::refine`), as a table, CSV or JSON; and the brackets as the
//! diagram draws them.

use crate::campaign::{campaign_name, store_error, DEFAULT_DB};
use crate::cmd_query::{write_rows, Format};
use crate::BadInput;
use clap::Args;
use pfrac_sweep::refine::{self, Column};
use pfrac_sweep::Store;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The class boundaries a campaign located: one record per bracket of each column.
///
/// A column is one combination of the campaign's other axes. Each record has the column's scene keys (material, e_c, ...), axis, below (the class at the
/// lower end), above, lo and hi (the bracket), width, state, runs (the column's jobs) and reused
/// (of those, the ones that took another campaign's stored result).
///
/// A class is the outcome with its split kind: "tip-split (asymmetric)". inconclusive,
/// unclassified, diverged and failed are no class and keep their names: such a point splits the
/// bracket it falls in, so it is never shown as a neighbour's class. state: resolved (two
/// classes at most tol apart), open (wider than tol: the campaign has waves to go), unresolved
/// (an end is no class). The axis and tol are the campaign's [refine] table; for a campaign
/// without one, --axis (default w_over_gamma0) and --tol (default: none, no bracket is open).
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct BoundariesArgs {
    #[arg(long, default_value = DEFAULT_DB)]
    db: PathBuf,
    /// The campaign (a name or its file).
    #[arg(long)]
    campaign: String,
    #[arg(long, value_enum, default_value = "table")]
    format: Format,
    /// The axis along which a campaign without [refine] is read.
    #[arg(long)]
    axis: Option<String>,
    /// The bracket width that counts as located, for a campaign without [refine].
    #[arg(long)]
    tol: Option<f64>,
}

/// A stored campaign's columns along its axis: (axis, tol, columns).
pub fn read_columns(
    db: &Path,
    campaign: &str,
    axis: Option<&str>,
    tol: Option<f64>,
) -> anyhow::Result<(String, f64, Vec<Column>)> {
    let rt = tokio::runtime::Runtime::new()?;
    rt.block_on(async {
        let store = Store::open_read(db).await.map_err(store_error)?;
        let c = store.campaign(campaign).await.map_err(store_error)?;
        let spec = store.spec(c.id).await.map_err(store_error)?;
        let rows = store.refine_state(c.id).await.map_err(store_error)?;
        store.close().await;
        let r = &spec["refine"];
        let axis = match (axis, r["axis"].as_str()) {
            (Some(a), Some(b)) if a != b => {
                return Err(BadInput(format!("--axis {a}: campaign {campaign} refines {b}")).into())
            }
            (_, Some(b)) => b.to_string(),
            (Some(a), None) => a.to_string(),
            (None, None) => "w_over_gamma0".to_string(),
        };
        let tol = tol.or(r["tol"].as_f64()).unwrap_or(f64::INFINITY);
        // A failed job counts as failed here however many retries it has left.
        Ok((axis.clone(), tol, refine::columns(&axis, &rows, 0)))
    })
}

/// The tol and columns of a stored campaign that refines; `None` for one without [refine].
pub fn refined_columns(db: &Path, campaign: &str) -> anyhow::Result<Option<(f64, Vec<Column>)>> {
    let (_, tol, columns) = read_columns(db, campaign, None, None)?;
    Ok(tol.is_finite().then_some((tol, columns)))
}

pub fn main(a: BoundariesArgs) -> anyhow::Result<ExitCode> {
    if let Some(t) = a.tol.filter(|t| t.is_nan() || *t <= 0.0) {
        return Err(BadInput(format!("--tol {t}: must be > 0")).into());
    }
    let name = campaign_name(&a.campaign)?;
    let (axis, tol, columns) = read_columns(&a.db, &name, a.axis.as_deref(), a.tol)?;
    if columns.is_empty() {
        return Err(BadInput(format!(
            "campaign {name} has no jobs with a number on the axis {axis}"
        ))
        .into());
    }
    let rows = refine::boundary_rows(&axis, tol, &columns);
    for c in &columns {
        if c.brackets().is_empty() {
            let class = c
                .samples
                .iter()
                .find_map(|s| s.class.as_ref().map(|k| k.to_string()))
                .unwrap_or_else(|| "no results yet".into());
            eprintln!(
                "{}: no boundary along {axis} ({class} at all {} finished of {} jobs)",
                c.label(),
                c.samples.iter().filter(|s| s.class.is_some()).count(),
                c.samples.len()
            );
        }
    }
    let cols = pfrac_sweep::query::columns(&rows);
    write_rows(&rows, a.format, &cols)?;
    Ok(ExitCode::SUCCESS)
}
