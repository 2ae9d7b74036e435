//! `pfrac query`: one row per job with its parameters and observables, as an aligned table, CSV or
//! a JSON array of objects keyed by the scene keys and the `result.json` fields.

use crate::campaign::{campaign_name, read_rows, DEFAULT_DB};
use crate::BadInput;
use clap::{Args, ValueEnum};
use pfrac_sweep::query::{self, Filter};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Clone, Copy, ValueEnum)]
pub enum Format {
    Table,
    Csv,
    Json,
}

/// Rows: campaign, job (key), job_status, attempts, failures, host, started_at, finished_at,
/// last_error; every scene key (nested ones dotted: observe.tip_every); gamma0_over_mu_xi; every
/// result.json field of a finished job (status, reason, steps, ..., outcome, v_steady, ...).
/// A scene key that result.json also has (dt, schema_version) is named scene.<key>.
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct QueryArgs {
    #[arg(long, default_value = DEFAULT_DB)]
    db: PathBuf,
    /// Only this campaign (a name or a campaign file).
    #[arg(long)]
    campaign: Option<String>,
    /// A condition on any column: KEY=VALUE, KEY!=VALUE, KEY<VALUE, KEY<=VALUE, KEY>VALUE,
    /// KEY>=VALUE (repeatable; all must hold). VALUE null matches a missing value.
    #[arg(long = "where", value_name = "COND")]
    conditions: Vec<String>,
    #[arg(long, value_enum, default_value = "table")]
    format: Format,
}

pub fn main(a: QueryArgs) -> anyhow::Result<ExitCode> {
    let filters = a
        .conditions
        .iter()
        .map(|c| Filter::parse(c))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| BadInput(e.to_string()))?;
    let campaign = a.campaign.as_deref().map(campaign_name).transpose()?;
    let rows = read_rows(&a.db, campaign.as_deref())?;
    let rows = query::apply(rows, &filters).map_err(|e| BadInput(e.to_string()))?;
    let cols = query::table_columns(&rows);
    write_rows(&rows, a.format, &cols)?;
    Ok(ExitCode::SUCCESS)
}

/// Writes rows to stdout as JSON (an array of objects), CSV (every column any row has) or an
/// aligned table of `table_cols` (job keys cut to 12 digits, long decimals to 5).
pub fn write_rows(
    rows: &[pfrac_sweep::QueryRow],
    format: Format,
    table_cols: &[String],
) -> anyhow::Result<()> {
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    match format {
        Format::Json => {
            let arr: Vec<serde_json::Value> = rows
                .iter()
                .map(|r| {
                    serde_json::Value::Object(
                        r.iter().filter(|(k, _)| k != "params").cloned().collect(),
                    )
                })
                .collect();
            serde_json::to_writer_pretty(&mut out, &arr)?;
            writeln!(out)?;
        }
        Format::Csv => {
            let cols = query::columns(rows);
            writeln!(
                out,
                "{}",
                cols.iter()
                    .map(|c| csv_field(c))
                    .collect::<Vec<_>>()
                    .join(",")
            )?;
            for r in rows {
                let cells: Vec<String> = cols
                    .iter()
                    .map(|c| csv_field(&query::cell_text(r, c)))
                    .collect();
                writeln!(out, "{}", cells.join(","))?;
            }
        }
        Format::Table => {
            let cols = table_cols;
            let cells: Vec<Vec<String>> = rows
                .iter()
                .map(|r| {
                    cols.iter()
                        .map(|c| {
                            let t = query::cell_text(r, c);
                            if c == "job" {
                                t.chars().take(12).collect()
                            } else {
                                short_number(&t)
                            }
                        })
                        .collect()
                })
                .collect();
            let widths: Vec<usize> = cols
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    cells
                        .iter()
                        .map(|r| r[i].chars().count())
                        .chain([c.chars().count()])
                        .max()
                        .unwrap_or(0)
                })
                .collect();
            let line = |v: &[String]| {
                v.iter()
                    .zip(&widths)
                    .map(|(s, w)| format!("{s:<w$}"))
                    .collect::<Vec<_>>()
                    .join("  ")
                    .trim_end()
                    .to_string()
            };
            writeln!(out, "{}", line(cols))?;
            for r in &cells {
                writeln!(out, "{}", line(r))?;
            }
            if rows.is_empty() {
                writeln!(out, "(no rows)")?;
            }
        }
    }
    out.flush()?;
    Ok(())
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A long decimal shortened to 5 significant digits for the table; other text as it is.
fn short_number(s: &str) -> String {
    match s.parse::<f64>() {
        Ok(x) if s.len() > 8 && x.is_finite() && s.contains('.') => {
            let r = pfrac_sweep::campaign::round_sig(x, 5);
            format!("{r}")
        }
        _ => s.to_string(),
    }
}
