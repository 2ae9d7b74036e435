//! A campaign file: a name, a base scene (a file beside it or an inline `[scene]` table) and axes
//! whose cartesian product is the set of jobs. Parsing and validation live here; the expansion into
//! jobs is in [`crate::job`].
//!
//! ```toml
//! name = "demo"
//! scene = "base.toml"
//! [axes]
//! w_over_gamma0 = [1.5, 2.0, 2.5]
//! e_c = { from = 0.02, to = 0.1, count = 3 }
//! material = ["neo-hookean", "saint-venant-kirchhoff"]
//! ```

use serde::Deserialize;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The axis that stands in for `e_c`: Γ0/μξ = 2.86630 e_c (SPEC §1).
pub const GAMMA0_AXIS: &str = "gamma0_over_mu_xi";

/// Why a campaign file was refused. Every variant names the file and, where there is one, the key.
#[derive(Debug, Error)]
pub enum CampaignError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: axis `{axis}`: {message}")]
    Axis {
        path: PathBuf,
        axis: String,
        message: String,
    },
    #[error("{path}: job {point}: {message}")]
    Job {
        path: PathBuf,
        point: String,
        message: String,
    },
}

/// One swept key and its values, in the order the file gives them.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// A scene key, possibly dotted (`observe.tip_every`), or [`GAMMA0_AXIS`].
    pub key: String,
    pub values: Vec<toml::Value>,
}

/// A parsed campaign file.
#[derive(Clone, Debug, PartialEq)]
pub struct Campaign {
    pub name: String,
    /// The base scene as a TOML table (before the axes patch it).
    pub base: toml::Table,
    pub axes: Vec<Axis>,
    /// Where it was read from (for messages and the store).
    pub path: PathBuf,
    /// The file text as read.
    pub text: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CampaignFile {
    name: String,
    #[serde(default)]
    description: Option<String>,
    scene: Option<toml::Value>,
    #[serde(default)]
    axes: toml::Table,
}

/// `{ from, to, count }` (linear, ends included) or with `scale = "log"` (geometric).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Range {
    from: f64,
    to: f64,
    count: usize,
    #[serde(default)]
    scale: Option<String>,
}

impl Campaign {
    /// Reads and parses a campaign file; a `scene = "file"` is resolved relative to it.
    pub fn from_file(path: &Path) -> Result<Campaign, CampaignError> {
        let text = std::fs::read_to_string(path).map_err(|source| CampaignError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Campaign::from_toml(&text, path)
    }

    /// Parses campaign text; `path` names it in messages and anchors a relative `scene` file.
    pub fn from_toml(text: &str, path: &Path) -> Result<Campaign, CampaignError> {
        let perr = |message: String| CampaignError::Parse {
            path: path.to_path_buf(),
            message,
        };
        let file: CampaignFile = toml::from_str(text).map_err(|e| perr(one_line(&e)))?;
        let _ = file.description;
        if file.name.trim().is_empty() {
            return Err(perr("`name` must not be empty".into()));
        }
        let base = match file.scene {
            None => toml::Table::new(),
            Some(toml::Value::Table(t)) => t,
            Some(toml::Value::String(rel)) => {
                let scene_path = path.parent().unwrap_or(Path::new(".")).join(&rel);
                let s =
                    std::fs::read_to_string(&scene_path).map_err(|source| CampaignError::Io {
                        path: scene_path.clone(),
                        source,
                    })?;
                s.parse::<toml::Table>().map_err(|e| CampaignError::Parse {
                    path: scene_path.clone(),
                    message: one_line(&e),
                })?
            }
            Some(other) => {
                return Err(perr(format!(
                    "`scene` must be a file name or a [scene] table, not {}",
                    other.type_str()
                )))
            }
        };
        let mut axes = Vec::new();
        for (key, v) in file.axes {
            let aerr = |message: String| CampaignError::Axis {
                path: path.to_path_buf(),
                axis: key.clone(),
                message,
            };
            let values = match v {
                toml::Value::Array(a) => a,
                toml::Value::Table(t) => {
                    let r: Range = toml::Value::Table(t)
                        .try_into()
                        .map_err(|e: toml::de::Error| aerr(one_line(&e)))?;
                    range_values(&r).map_err(aerr)?
                }
                scalar => vec![scalar],
            };
            if values.is_empty() {
                return Err(aerr("has no values".into()));
            }
            axes.push(Axis { key, values });
        }
        if axes.iter().any(|a| a.key == GAMMA0_AXIS) && axes.iter().any(|a| a.key == "e_c") {
            return Err(CampaignError::Axis {
                path: path.to_path_buf(),
                axis: GAMMA0_AXIS.into(),
                message: "stands in for `e_c`; give one of the two, not both".into(),
            });
        }
        Ok(Campaign {
            name: file.name,
            base,
            axes,
            path: path.to_path_buf(),
            text: text.to_string(),
        })
    }

    /// Number of points of the cartesian product (before duplicates are merged).
    pub fn size(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }
}

fn range_values(r: &Range) -> Result<Vec<toml::Value>, String> {
    if r.count == 0 {
        return Err("count must be at least 1".into());
    }
    if !(r.from.is_finite() && r.to.is_finite()) {
        return Err("from and to must be finite".into());
    }
    let log = match r.scale.as_deref() {
        None | Some("linear") => false,
        Some("log") => true,
        Some(s) => return Err(format!("scale = \"{s}\": expected \"linear\" or \"log\"")),
    };
    if log && !(r.from > 0.0 && r.to > 0.0) {
        return Err("a log scale needs from > 0 and to > 0".into());
    }
    if r.count == 1 {
        return Ok(vec![toml::Value::Float(r.from)]);
    }
    let n = (r.count - 1) as f64;
    Ok((0..r.count)
        .map(|i| {
            let s = i as f64 / n;
            let x = if i == r.count - 1 {
                r.to
            } else if log {
                r.from * (r.to / r.from).powf(s)
            } else {
                r.from + (r.to - r.from) * s
            };
            // Round away the last bits of floating-point noise so 0.1 + 2·0.04 reads as 0.18.
            toml::Value::Float(round_sig(x, 12))
        })
        .collect())
}

/// `x` to `digits` significant digits.
pub fn round_sig(x: f64, digits: usize) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    format!("{:.*e}", digits - 1, x).parse().unwrap_or(x)
}

/// The last informative line of a toml error, with its position.
fn one_line(e: &dyn std::fmt::Display) -> String {
    let s = e.to_string();
    let mut lines = s.lines().map(str::trim).filter(|l| !l.is_empty());
    let head = lines.next().unwrap_or("").to_string();
    let tail = s
        .lines()
        .map(str::trim)
        .rfind(|l| !l.is_empty() && !l.starts_with('|') && !l.starts_with("-->"))
        .unwrap_or("")
        .to_string();
    if head.starts_with("TOML parse error") && tail != head {
        format!(
            "{} ({})",
            tail,
            head.trim_start_matches("TOML parse error ").trim()
        )
    } else {
        tail
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Campaign, CampaignError> {
        Campaign::from_toml(s, Path::new("test.toml"))
    }

    #[test]
    fn ranges_include_both_ends_without_float_noise() {
        let c = parse(
            "name = \"x\"\n[scene]\n[axes]\ne_c = { from = 0.02, to = 0.1, count = 3 }\n\
             w_over_gamma0 = { from = 1.0, to = 100.0, count = 3, scale = \"log\" }\n",
        )
        .unwrap();
        let e: Vec<f64> = c.axes[0]
            .values
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect();
        assert_eq!(e, vec![0.02, 0.06, 0.1]);
        let w: Vec<f64> = c.axes[1]
            .values
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect();
        assert_eq!(w, vec![1.0, 10.0, 100.0]);
        assert_eq!(c.size(), 9);
    }

    #[test]
    fn unknown_top_level_key_and_bad_range_are_named() {
        let e = parse("name = \"x\"\naxis = 3\n").unwrap_err().to_string();
        assert!(e.contains("axis"), "{e}");
        let e = parse("name = \"x\"\n[axes]\ne_c = { from = 1, to = 2 }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("e_c") && e.contains("count"), "{e}");
        let e = parse("name = \"x\"\n[axes]\ne_c = [0.1]\ngamma0_over_mu_xi = [0.2]\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("not both"), "{e}");
    }

    #[test]
    fn syntax_error_names_the_line() {
        let e = parse("name = \"x\"\n[axes\n").unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
    }
}
