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
//!
//! A `[refine]` table names one more numeric axis that the campaign does not fill as a grid but
//! refines to the class boundaries along it ([`Refine`], [`crate::refine`]):
//!
//! ```toml
//! [refine]
//! axis = "w_over_gamma0"
//! from = 1.0
//! to = 6.0
//! start = 6      # initial points, ends included
//! tol = 0.05     # stop when every boundary's bracket is at most this wide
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

/// One swept key and its values, in the order the file gives them. A paired axis
/// (`"e_c+lx+ly" = [[0.005, 150, 150], [0.1, 300, 300]]`) moves several keys together: each of
/// its values is a list with one entry per key.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// A scene key, possibly dotted (`observe.tip_every`), or [`GAMMA0_AXIS`]; or such keys
    /// joined by `+`.
    pub key: String,
    pub values: Vec<toml::Value>,
}

impl Axis {
    /// The scene keys this axis sets.
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.key.split('+').map(str::trim)
    }

    /// The (key, value) settings of its `i`-th value.
    pub fn settings(&self, i: usize) -> Vec<(String, toml::Value)> {
        let v = &self.values[i];
        match v {
            toml::Value::Array(a) if self.key.contains('+') => self
                .keys()
                .zip(a.iter())
                .map(|(k, x)| (k.to_string(), x.clone()))
                .collect(),
            _ => vec![(self.key.clone(), v.clone())],
        }
    }
}

/// The `[refine]` table: the axis a campaign refines along, instead of filling it as a grid. Each
/// combination of the other axes (a column) starts with `start` evenly spaced points from `from` to
/// `to` (the values `{ from, to, count = start }` gives as an axis, so they are the very jobs of
/// a uniform campaign over the same scene); then every bracket between neighbours of different
/// classes is cut until it is at most `tol` wide (see [`crate::refine`]).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Refine {
    /// A numeric scene key (possibly dotted) or [`GAMMA0_AXIS`]; not one of the `[axes]`.
    pub axis: String,
    pub from: f64,
    pub to: f64,
    /// Initial points per column, both ends included (≥ 2).
    pub start: usize,
    /// The widest bracket left standing; only it may change between registrations of a
    /// campaign (a finer `tol` runs only the new points).
    pub tol: f64,
}

impl Refine {
    /// The `start` points of every column.
    pub fn start_values(&self) -> Vec<toml::Value> {
        range_values(&Range {
            from: self.from,
            to: self.to,
            count: self.start,
            scale: None,
        })
        .expect("validated on parsing")
    }

    fn check(&self) -> Result<(), String> {
        if self.axis.contains('+') {
            return Err("refines one key, not a paired axis".into());
        }
        if !(self.from.is_finite() && self.to.is_finite() && self.from < self.to) {
            return Err(format!(
                "from = {} and to = {}: need finite values with from < to",
                self.from, self.to
            ));
        }
        if self.start < 2 {
            return Err("start must be at least 2 (both ends)".into());
        }
        if !(self.tol > 0.0 && self.tol.is_finite()) {
            return Err(format!("tol = {}: must be > 0", self.tol));
        }
        Ok(())
    }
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
    /// `results_dir`: where Slurm workers write their result files and checkpoints (relative to
    /// the campaign file); `None` means `<db>.results/<name>/`. Not part of the jobs' identity.
    pub results_dir: Option<PathBuf>,
    /// `[refine]`: the axis refined to the class boundaries, if any.
    pub refine: Option<Refine>,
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
    #[serde(default)]
    results_dir: Option<String>,
    #[serde(default)]
    refine: Option<toml::Value>,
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
            let keys = key.split('+').map(str::trim).collect::<Vec<_>>();
            if keys.len() > 1 {
                if keys.iter().any(|k| k.is_empty()) {
                    return Err(aerr("a paired axis is KEY+KEY+…, with no empty key".into()));
                }
                for v in &values {
                    match v {
                        toml::Value::Array(a) if a.len() == keys.len() => {}
                        other => {
                            return Err(aerr(format!(
                                "a paired axis of {} keys needs lists of {} values, not {other}",
                                keys.len(),
                                keys.len()
                            )))
                        }
                    }
                }
            }
            axes.push(Axis { key, values });
        }
        let swept: Vec<&str> = axes.iter().flat_map(|a| a.keys()).collect();
        for (i, k) in swept.iter().enumerate() {
            if swept[..i].contains(k) {
                return Err(CampaignError::Axis {
                    path: path.to_path_buf(),
                    axis: k.to_string(),
                    message: "is swept by two axes".into(),
                });
            }
        }
        let refine = match file.refine {
            None => None,
            Some(v) => {
                let name = v
                    .get("axis")
                    .and_then(toml::Value::as_str)
                    .unwrap_or("[refine]")
                    .to_string();
                let rerr = |message: String| CampaignError::Axis {
                    path: path.to_path_buf(),
                    axis: name.clone(),
                    message: format!("[refine]: {message}"),
                };
                let r: Refine = v
                    .try_into()
                    .map_err(|e: toml::de::Error| rerr(one_line(&e)))?;
                r.check().map_err(rerr)?;
                let stands_in = |a: &str, b: &str| {
                    (a == GAMMA0_AXIS && b == "e_c") || (a == "e_c" && b == GAMMA0_AXIS)
                };
                if swept.iter().any(|k| *k == r.axis || stands_in(k, &r.axis)) {
                    return Err(rerr(
                        "is also one of the [axes]; refine an axis the grid does not fill".into(),
                    ));
                }
                Some(r)
            }
        };
        if swept.contains(&GAMMA0_AXIS) && swept.contains(&"e_c") {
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
            results_dir: file
                .results_dir
                .map(|d| path.parent().unwrap_or(Path::new(".")).join(d)),
            refine,
        })
    }

    /// Number of points the file expands to (before duplicates are merged): the cartesian product,
    /// times the `start` points of each column where the campaign refines.
    pub fn size(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product::<usize>()
            * self.refine.as_ref().map_or(1, |r| r.start)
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
    fn paired_axis_needs_lists_of_its_width() {
        let c = parse("name = \"x\"\n[axes]\n\"lx+ly\" = [[40, 20], [80, 40]]\n").unwrap();
        assert_eq!(c.axes[0].keys().collect::<Vec<_>>(), vec!["lx", "ly"]);
        assert_eq!(c.axes[0].settings(1)[1].0, "ly");
        let e = parse("name = \"x\"\n[axes]\n\"lx+ly\" = [[40, 20], [80]]\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("lists of 2"), "{e}");
        let e = parse("name = \"x\"\n[axes]\n\"lx+ly\" = [[40, 20]]\nlx = [3]\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("two axes"), "{e}");
    }

    #[test]
    fn refine_table_is_parsed_and_checked() {
        let c = parse(
            "name = \"x\"\n[axes]\ne_c = [0.1, 0.2]\n[refine]\naxis = \"w_over_gamma0\"\n\
             from = 1.0\nto = 6.0\nstart = 6\ntol = 0.05\n",
        )
        .unwrap();
        let r = c.refine.as_ref().unwrap();
        let v: Vec<f64> = r
            .start_values()
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect();
        assert_eq!(v, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(c.size(), 12);
        for (bad, says) in [
            (
                "axis = \"e_c\"\nfrom = 0.1\nto = 0.2\nstart = 3\ntol = 0.01",
                "also one of the [axes]",
            ),
            (
                "axis = \"gamma0_over_mu_xi\"\nfrom = 0.1\nto = 0.2\nstart = 3\ntol = 0.01",
                "also one",
            ),
            (
                "axis = \"w_over_gamma0\"\nfrom = 2\nto = 1\nstart = 3\ntol = 0.1",
                "from < to",
            ),
            (
                "axis = \"w_over_gamma0\"\nfrom = 1\nto = 2\nstart = 1\ntol = 0.1",
                "start",
            ),
            (
                "axis = \"w_over_gamma0\"\nfrom = 1\nto = 2\nstart = 3\ntol = 0",
                "tol",
            ),
            (
                "axis = \"w_over_gamma0\"\nfrom = 1\nto = 2\nstart = 3",
                "tol",
            ),
        ] {
            let e = parse(&format!(
                "name = \"x\"\n[axes]\ne_c = [0.1]\n[refine]\n{bad}\n"
            ))
            .unwrap_err()
            .to_string();
            assert!(e.contains(says) && e.contains("[refine]"), "{bad}: {e}");
        }
    }

    #[test]
    fn syntax_error_names_the_line() {
        let e = parse("name = \"x\"\n[axes\n").unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
    }
}
