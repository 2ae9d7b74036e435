//! The classifier run again over a campaign's stored results, from each finished job's tip series
//! and the split its run recorded: what keeps a store in step with a changed classifier (or with
//! other thresholds) without rerunning the physics. A result stores the version of the classifier
//! that decided it (`classifier`, [`CLASSIFIER_VERSION`]); those of an older one are brought up to
//! date with the rest.

use crate::store::{Store, StoreError};
use pfrac_solver::model::observing::ClassifyConfig;
use pfrac_solver::model::scene::{parse_set_value, set_key};
use pfrac_solver::observers::classify::{classify_result, CLASSIFIER_VERSION};
use pfrac_solver::output::parse_tip_csv;
use pfrac_solver::{Observables, RunResult};
use serde_json::Value;

/// What one job's class and measurements were and are now.
#[derive(Clone, Debug, PartialEq)]
pub struct Change {
    pub job_key: String,
    /// The job's axis values, as stored (`{"e_c":0.05}`).
    pub params: Value,
    pub before: Observables,
    pub after: Observables,
}

/// The observables but the thresholds and the record of how they were read (the classifier's
/// version, the transient's end, the stretch measured): what a change of class or measurement is
/// judged on.
fn decided(o: &Observables) -> Observables {
    Observables {
        classify: None,
        classifier: None,
        settled: None,
        stretch: None,
        ..o.clone()
    }
}

/// What a reclassification did.
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// Finished jobs looked at.
    pub examined: usize,
    /// Those an older classifier had decided (a stored `classifier` below [`CLASSIFIER_VERSION`],
    /// or none): classified by this one now, changed or not (written unless a dry run).
    pub outdated: usize,
    /// Those whose class or measurements changed (written unless a dry run).
    pub changed: Vec<Change>,
    /// Jobs left as they were because their stored result or tip series did not read back.
    pub unreadable: Vec<(String, String)>,
}

/// Why a reclassification was refused before anything was read.
#[derive(Debug, thiserror::Error)]
pub enum ReclassifyError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("{0}")]
    BadSet(String),
}

/// The thresholds `--set classify.KEY=VALUE` overrides, applied to `base`.
/// `classify.min_branch_length` is refused: it decided which split the run recorded from its φ
/// field, which the store does not keep.
pub fn override_config(
    base: &ClassifyConfig,
    sets: &[String],
) -> Result<ClassifyConfig, ReclassifyError> {
    if sets.is_empty() {
        return Ok(base.clone());
    }
    let bad = |m: String| ReclassifyError::BadSet(m);
    let mut table = match toml::Value::try_from(base) {
        Ok(toml::Value::Table(t)) => t,
        _ => unreachable!("a classify config serialises to a table"),
    };
    for s in sets {
        let (k, v) = s
            .split_once('=')
            .ok_or_else(|| bad(format!("--set {s}: expected classify.KEY=VALUE")))?;
        let key = k.trim().strip_prefix("classify.").ok_or_else(|| {
            bad(format!(
                "--set {s}: only the classifier's thresholds (classify.KEY) can change without a rerun"
            ))
        })?;
        if key == "min_branch_length" {
            return Err(bad(format!(
                "--set {s}: min_branch_length chose the split the run recorded from its φ field, \
                 which the store does not keep; rerun the campaign to change it"
            )));
        }
        set_key(&mut table, key, parse_set_value(v.trim())).map_err(|e| bad(e.to_string()))?;
    }
    let cfg: ClassifyConfig = toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| bad(format!("--set: {}", e.message())))?;
    cfg.validate().map_err(|e| bad(e.to_string()))?;
    Ok(cfg)
}

/// Classifies every finished job of `campaign` again, each with the thresholds stored in its
/// result (the defaults where none are) overridden by `sets`, and writes the results whose
/// class or measurements changed — their columns and result_json, in one transaction — unless
/// `dry_run`. Jobs still running, pending or failed have no result and are not touched.
pub async fn reclassify(
    store: &Store,
    campaign: &str,
    sets: &[String],
    dry_run: bool,
) -> Result<Report, ReclassifyError> {
    let c = store.campaign(campaign).await?;
    override_config(&ClassifyConfig::default(), sets)?;
    let mut report = Report::default();
    store
        .rewrite_results(c.id, |stored| {
            let key = stored.key;
            report.examined += 1;
            let mut result: RunResult = match serde_json::from_str(&stored.result_json) {
                Ok(x) => x,
                Err(e) => {
                    report.unreadable.push((key, format!("result.json: {e}")));
                    return Ok(None);
                }
            };
            let tips = match stored.tips_csv.map(|t| parse_tip_csv(&t)) {
                Some(Ok(t)) => t,
                Some(Err(e)) => {
                    report.unreadable.push((key, format!("tip series: {e}")));
                    return Ok(None);
                }
                None => {
                    report.unreadable.push((key, "no tip series".into()));
                    return Ok(None);
                }
            };
            if result
                .observables
                .classifier
                .is_none_or(|v| v < CLASSIFIER_VERSION)
            {
                report.outdated += 1;
            }
            let base = result.observables.classify.clone().unwrap_or_default();
            let cfg = override_config(&base, sets)?;
            let before = result.observables.clone();
            classify_result(&cfg, &tips, &mut result);
            let after = result.observables.clone();
            if before == after {
                return Ok(None);
            }
            if decided(&before) != decided(&after) {
                report.changed.push(Change {
                    job_key: key,
                    params: serde_json::from_str(&stored.params_json).unwrap_or(Value::Null),
                    before,
                    after,
                });
            }
            Ok::<_, ReclassifyError>((!dry_run).then_some(result))
        })
        .await?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    /// A stored result is compared with the one classified again, field by field, so result_json
    /// must read back to the same bits. serde_json's default float parser can miss by one ulp
    /// (a real store's v_steady 0.9320271695256331 read back as …332, and every job looked
    /// changed); the workspace turns on its `float_roundtrip`.
    #[test]
    fn stored_floats_read_back_bit_for_bit() {
        let mut x = 0.9320271695256331f64;
        for _ in 0..20_000 {
            let s = serde_json::to_string(&x).unwrap();
            let back: f64 = serde_json::from_str(&s).unwrap();
            assert_eq!(back.to_bits(), x.to_bits(), "{s}");
            x = x * 1.000_123_7 + 1.3e-7;
        }
    }
}
