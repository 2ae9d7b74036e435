//! The `results` row of a finished job: the result.json fields kept as columns beside the
//! whole result.json, and the insert that the local runner and Slurm's `collect` share.

use super::NOW;
use pfrac_solver::RunResult;
use serde_json::Value;

pub(crate) enum Col {
    Text,
    Real,
    Int,
}

/// The result.json fields that `results` keeps as columns (besides `status` and `result_json`).
pub(crate) const RESULT_COLUMNS: [(&str, Col); 22] = [
    ("outcome", Col::Text),
    ("split_kind", Col::Text),
    ("outcome_reason", Col::Text),
    ("reason", Col::Text),
    ("v_steady", Col::Real),
    ("v_onset", Col::Real),
    ("onset_distance", Col::Real),
    ("wavelength", Col::Real),
    ("amplitude", Col::Real),
    ("periods", Col::Real),
    ("ell_05", Col::Real),
    ("ell_03", Col::Real),
    ("gamma_measured", Col::Real),
    ("distance", Col::Real),
    ("steps", Col::Int),
    ("cells", Col::Int),
    ("wall_seconds", Col::Real),
    ("eps0", Col::Real),
    ("x_tip", Col::Real),
    ("y_tip", Col::Real),
    ("t_final", Col::Real),
    ("min_j", Col::Real),
];

/// Binds the [`RESULT_COLUMNS`] of `v` (a serialised result.json) in order, null where absent.
pub(crate) fn bind_result_columns<'q>(
    mut q: sqlx::query::Query<'q, sqlx::Sqlite, sqlx::sqlite::SqliteArguments<'q>>,
    v: &Value,
) -> sqlx::query::Query<'q, sqlx::Sqlite, sqlx::sqlite::SqliteArguments<'q>> {
    for (c, kind) in RESULT_COLUMNS {
        let x = v.get(c);
        q = match kind {
            Col::Text => q.bind(x.and_then(Value::as_str).map(str::to_string)),
            Col::Real => q.bind(x.and_then(Value::as_f64)),
            Col::Int => q.bind(x.and_then(Value::as_i64)),
        };
    }
    q
}

/// The result row and the tip series of a finished job (inside the caller's transaction). Used by
/// the local runner ([`Store::finish`]) and by `collect` for Slurm tasks, so both store the same.
pub(crate) async fn insert_result(
    tx: &mut sqlx::Transaction<'_, sqlx::Sqlite>,
    job_id: i64,
    result: &RunResult,
    tips_csv: &str,
    host: &str,
    threads: usize,
) -> Result<(), sqlx::Error> {
    // Columns are read from result.json as serialised, not from the struct, so fields the solver
    // adds or retypes later cannot break the store: they are in result_json.
    let v = serde_json::to_value(result).expect("a result serialises");
    let sql = format!(
        "INSERT INTO results (job_id, status, host, threads, result_json, {}, finished_at) \
         VALUES (?, ?, ?, ?, ?, {}, {NOW})",
        RESULT_COLUMNS.map(|(c, _)| c).join(", "),
        RESULT_COLUMNS.map(|_| "?").join(", "),
    );
    let q = sqlx::query(&sql)
        .bind(job_id)
        .bind(result.status.as_str())
        .bind(host)
        .bind(threads as i64)
        .bind(v.to_string());
    bind_result_columns(q, &v).execute(&mut **tx).await?;
    sqlx::query("INSERT INTO tip_series (job_id, csv) VALUES (?, ?)")
        .bind(job_id)
        .bind(tips_csv)
        .execute(&mut **tx)
        .await?;
    Ok(())
}
