//! Queries over the store's rows: `--where` filters (`key=value`, `key!=value`, `key<value`,
//! `key<=value`, `key>value`, `key>=value`; all must hold) on any column a row has, scene key or
//! `result.json` field, and the column order of tables and CSV.

use crate::store::QueryRow;
use pfrac_solver::MaterialKind;
use serde_json::Value;
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum FilterError {
    #[error("--where {0}: expected KEY=VALUE, KEY!=VALUE, KEY<VALUE, KEY<=VALUE, KEY>VALUE or KEY>=VALUE")]
    Syntax(String),
    #[error("--where {expr}: no row has a column `{key}` (some columns: {known})")]
    UnknownKey {
        expr: String,
        key: String,
        known: String,
    },
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Op {
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
}

/// One `--where` condition.
#[derive(Clone, Debug, PartialEq)]
pub struct Filter {
    pub expr: String,
    key: String,
    op: Op,
    value: String,
}

impl Filter {
    pub fn parse(expr: &str) -> Result<Filter, FilterError> {
        // Two-character operators first, so `a<=1` is not read as `a<` `=1`.
        for (tok, op) in [
            ("!=", Op::Ne),
            ("<=", Op::Le),
            (">=", Op::Ge),
            ("==", Op::Eq),
            ("=", Op::Eq),
            ("<", Op::Lt),
            (">", Op::Gt),
        ] {
            if let Some((k, v)) = expr.split_once(tok) {
                let k = k.trim();
                if k.is_empty() {
                    return Err(FilterError::Syntax(expr.into()));
                }
                return Ok(Filter {
                    expr: expr.into(),
                    key: k.into(),
                    op,
                    value: v.trim().into(),
                });
            }
        }
        Err(FilterError::Syntax(expr.into()))
    }

    /// Whether a row passes. A missing column or null passes only `KEY=null` and `KEY!=x`.
    pub fn matches(&self, row: &QueryRow) -> bool {
        let cell = row.iter().find(|(k, _)| k == &self.key).map(|(_, v)| v);
        let want_null = self.value == "null";
        match cell {
            None | Some(Value::Null) => match self.op {
                Op::Eq => want_null,
                Op::Ne => !want_null,
                Op::Lt | Op::Le | Op::Gt | Op::Ge => false,
            },
            Some(v) => {
                if want_null {
                    return self.op == Op::Ne;
                }
                let ord = compare(&self.key, v, &self.value);
                match (self.op, ord) {
                    (_, None) => self.op == Op::Ne,
                    (Op::Eq, Some(o)) => o == std::cmp::Ordering::Equal,
                    (Op::Ne, Some(o)) => o != std::cmp::Ordering::Equal,
                    (Op::Lt, Some(o)) => o == std::cmp::Ordering::Less,
                    (Op::Le, Some(o)) => o != std::cmp::Ordering::Greater,
                    (Op::Gt, Some(o)) => o == std::cmp::Ordering::Greater,
                    (Op::Ge, Some(o)) => o != std::cmp::Ordering::Less,
                }
            }
        }
    }
}

/// Numbers compare as numbers (equal within 1e-9 relative, so 0.1 matches 0.1 + noise), material
/// names through their short forms (`nh`), everything else as text.
fn compare(key: &str, v: &Value, want: &str) -> Option<std::cmp::Ordering> {
    match v {
        Value::Number(n) => {
            let x = n.as_f64()?;
            let y: f64 = want.parse().ok()?;
            if (x - y).abs() <= 1e-9 * x.abs().max(y.abs()) {
                Some(std::cmp::Ordering::Equal)
            } else {
                x.partial_cmp(&y)
            }
        }
        Value::String(s) => {
            let want = if key == "material" || key.ends_with(".material") {
                MaterialKind::parse(want).map(|m| m.name()).unwrap_or(want)
            } else {
                want
            };
            Some(s.as_str().cmp(want))
        }
        Value::Bool(b) => want.parse::<bool>().ok().map(|w| b.cmp(&w)),
        other => Some(other.to_string().cmp(&want.to_string())),
    }
}

/// Keeps the rows that pass every filter; a filter on a column no row has is an error (a typo
/// should not silently return nothing).
pub fn apply(rows: Vec<QueryRow>, filters: &[Filter]) -> Result<Vec<QueryRow>, FilterError> {
    for f in filters {
        if !rows.is_empty() && !rows.iter().any(|r| r.iter().any(|(k, _)| k == &f.key)) {
            let known: Vec<&str> = rows[0].iter().map(|(k, _)| k.as_str()).take(12).collect();
            return Err(FilterError::UnknownKey {
                expr: f.expr.clone(),
                key: f.key.clone(),
                known: known.join(", ") + ", …",
            });
        }
    }
    Ok(rows
        .into_iter()
        .filter(|r| filters.iter().all(|f| f.matches(r)))
        .collect())
}

/// Every column that any row has, in first-seen order (rows of unfinished jobs lack the result
/// fields, so the union is taken). `params` (the axis values as an object) is left out: its
/// entries are columns already.
pub fn columns(rows: &[QueryRow]) -> Vec<String> {
    let mut cols: Vec<String> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for r in rows {
        for (k, _) in r {
            if k != "params" && seen.insert(k.clone()) {
                cols.push(k.clone());
            }
        }
    }
    cols
}

/// The short column set of `--format table`: identity, the axes of the campaign(s), the outcome
/// and the main observables.
pub fn table_columns(rows: &[QueryRow]) -> Vec<String> {
    let mut cols: Vec<String> = vec!["campaign".into(), "job".into(), "job_status".into()];
    for r in rows {
        if let Some((_, Value::Object(p))) = r.iter().find(|(k, _)| k == "params") {
            for k in p.keys() {
                if !cols.contains(k) {
                    cols.push(k.clone());
                }
            }
        }
    }
    for k in [
        "material",
        "w_over_gamma0",
        "gamma0_over_mu_xi",
        "outcome",
        "v_steady",
        "amplitude",
        "wavelength",
        "wall_seconds",
    ] {
        if !cols.iter().any(|c| c == k) {
            cols.push(k.into());
        }
    }
    cols
}

/// A cell as text: strings bare, numbers as JSON writes them, null empty.
pub fn cell_text(row: &QueryRow, col: &str) -> String {
    let v = row.iter().find(|(k, _)| k == col).map(|(_, v)| v);
    match v {
        None | Some(Value::Null) => String::new(),
        Some(Value::String(s)) => s.clone(),
        Some(other) => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn row(w: f64, m: &str, outcome: Option<&str>) -> QueryRow {
        vec![
            ("w_over_gamma0".into(), json!(w)),
            ("material".into(), json!(m)),
            ("outcome".into(), json!(outcome)),
        ]
    }

    #[test]
    fn filters_compare_numbers_materials_and_null() {
        let rows = vec![
            row(1.5, "neo-hookean", Some("straight")),
            row(2.5, "saint-venant-kirchhoff", None),
            row(3.5, "neo-hookean", Some("tip-split")),
        ];
        let f = |s: &str| Filter::parse(s).unwrap();
        assert_eq!(
            apply(rows.clone(), &[f("w_over_gamma0>=2.5")])
                .unwrap()
                .len(),
            2
        );
        assert_eq!(apply(rows.clone(), &[f("material=nh")]).unwrap().len(), 2);
        assert_eq!(apply(rows.clone(), &[f("outcome=null")]).unwrap().len(), 1);
        assert_eq!(
            apply(rows.clone(), &[f("outcome!=null"), f("w_over_gamma0<3")])
                .unwrap()
                .len(),
            1
        );
        assert_eq!(
            apply(rows.clone(), &[f("w_over_gamma0=1.5000000000001")])
                .unwrap()
                .len(),
            1
        );
        assert!(matches!(
            apply(rows, &[f("w_over_gamma=1")]),
            Err(FilterError::UnknownKey { .. })
        ));
        assert!(Filter::parse("novalue").is_err());
    }
}
