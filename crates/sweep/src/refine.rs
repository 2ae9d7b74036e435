//! Refinement: the columns, classes, brackets and waves of a campaign with a `[refine]` table
//! ([`crate::campaign::Refine`]), all derived from the stored jobs alone.
//!
//! - A **column** is one combination of the other axes; its samples are its jobs along the refine
//!   axis.
//! - A **class** is the outcome with the split kind (`straight`, `oscillatory`, `arrested`,
//!   `tip-split (symmetric)`, `tip-split (asymmetric)`, ...). `inconclusive`, a completed run the
//!   classifier gave no outcome (`unclassified`), `diverged`, and `failed` (out of retries) are
//!   **not classes**, and each keeps its own name: it is never counted as either neighbour's class.
//! - A **bracket** is a pair of neighbouring samples whose labels differ. A sample without a class
//!   therefore splits the bracket it falls in into two sub-brackets, one on each side of it, and
//!   both are refined like any other: refinement locates where the classifier (or the run) stops
//!   giving a class, from both sides. A bracket with a non-class end is **unresolved**: it says
//!   where a class ends, not which class follows. A bracket with two class ends at most `tol` wide
//!   is **resolved**; one still wider is **open**.
//! - A **wave** is computed only when no job of the campaign can still run (none pending, running,
//!   interrupted, on Slurm, or failed with retries left). Every open bracket gets one interior point
//!   (bisection); while that leaves fewer points than `width` (the slots that will run them), more
//!   points go one at a time to the bracket whose sub-brackets would stay widest (k-section: k
//!   points cut a bracket into k + 1 equal parts), never more than bring it to `tol`. Ties go to
//!   the first column in run order, then the lower bracket. Points are rounded to 12 significant
//!   digits, like a range axis, so a point equals the same point of a uniform grid.
//!
//! The next wave is a function of the stored classes, `tol` and `width` only: a resume after a
//! SIGKILL (the wave's jobs are stored in one transaction, or not at all) and a Slurm `collect`
//! derive the same one, and a finer `tol` later adds only points the coarser one did not have.

use crate::campaign::{round_sig, Campaign, CampaignError};
use crate::job::{resolve, toml_to_json, Expansion, Job, JobKey};
use crate::store::{JobStatus, RefineRow};
use pfrac_solver::{Outcome, SplitKind};
use serde_json::{Map, Value};
use std::collections::HashMap;

/// What a sample shows along the refine axis.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Class {
    /// An outcome with its split kind: `tip-split (asymmetric)`. Never `inconclusive`.
    Outcome(Outcome, Option<SplitKind>),
    /// Not a class: `inconclusive`, `unclassified`, `diverged` or `failed`.
    NoClass(&'static str),
}

impl Class {
    /// The class of a job, or `None` while it can still run (pending, running, interrupted, or
    /// failed fewer than `max_failures` times).
    pub fn of(
        status: JobStatus,
        outcome: Option<Outcome>,
        split_kind: Option<SplitKind>,
        failures: i64,
        max_failures: u32,
    ) -> Option<Class> {
        match status {
            JobStatus::Completed => Some(match outcome {
                Some(Outcome::Inconclusive) => Class::NoClass(Outcome::Inconclusive.as_str()),
                None => Class::NoClass("unclassified"),
                Some(o) => Class::Outcome(o, split_kind),
            }),
            JobStatus::Diverged => Some(Class::NoClass("diverged")),
            JobStatus::Failed if failures >= max_failures as i64 => Some(Class::NoClass("failed")),
            JobStatus::Failed
            | JobStatus::Pending
            | JobStatus::Running
            | JobStatus::Interrupted => None,
        }
    }

    pub fn is_class(&self) -> bool {
        matches!(self, Class::Outcome(..))
    }
}

/// The label: `tip-split (asymmetric)`, `straight`, `diverged`.
impl std::fmt::Display for Class {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Class::Outcome(o, Some(k)) => write!(f, "{o} ({k})"),
            Class::Outcome(o, None) => write!(f, "{o}"),
            Class::NoClass(s) => f.write_str(s),
        }
    }
}

/// One job of a column.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Its value on the refine axis.
    pub x: f64,
    /// `None` while it can still run.
    pub class: Option<Class>,
    pub key: String,
    pub wave: u32,
    /// W/Γ0 and Γ0/μξ of its scene: where it sits in the phase diagram.
    pub plane: (f64, f64),
}

/// One combination of the other axes, with its samples in order along the refine axis.
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    /// Its axis values without the refine axis, as `params_json` holds them.
    pub settings: Map<String, Value>,
    pub material: String,
    pub samples: Vec<Sample>,
    /// Of its jobs, those that took a result stored by another campaign instead of running.
    pub reused: usize,
}

impl Column {
    /// The column's identity: its settings as JSON text.
    pub fn id(&self) -> String {
        Value::Object(self.settings.clone()).to_string()
    }

    /// `material=neo-hookean e_c=0.05`.
    pub fn label(&self) -> String {
        if self.settings.is_empty() {
            return "(one column)".into();
        }
        self.settings
            .iter()
            .map(|(k, v)| match v {
                Value::String(s) => format!("{k}={s}"),
                other => format!("{k}={other}"),
            })
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// Jobs that can still run.
    pub fn unfinished(&self) -> usize {
        self.samples.iter().filter(|s| s.class.is_none()).count()
    }

    /// The brackets between neighbouring finished samples whose labels differ, in order along the
    /// axis. A sample that can still run is passed over.
    pub fn brackets(&self) -> Vec<Bracket> {
        let done: Vec<(&Sample, &Class)> = self
            .samples
            .iter()
            .filter_map(|s| s.class.as_ref().map(|c| (s, c)))
            .collect();
        done.windows(2)
            .filter(|w| w[0].1 != w[1].1)
            .map(|w| Bracket {
                lo: w[0].0.x,
                hi: w[1].0.x,
                below: w[0].1.clone(),
                above: w[1].1.clone(),
                lo_key: w[0].0.key.clone(),
                hi_key: w[1].0.key.clone(),
                lo_plane: w[0].0.plane,
                hi_plane: w[1].0.plane,
            })
            .collect()
    }
}

/// Where a bracket stands against `tol`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BracketState {
    /// Two classes, at most `tol` apart: a boundary located.
    Resolved,
    /// Still wider than `tol`: the next wave cuts it.
    Open,
    /// An end is not a class (inconclusive, unclassified, diverged, failed).
    Unresolved,
}

impl BracketState {
    pub fn as_str(self) -> &'static str {
        match self {
            BracketState::Resolved => "resolved",
            BracketState::Open => "open",
            BracketState::Unresolved => "unresolved",
        }
    }
}

/// Two neighbouring samples of a column with different labels.
#[derive(Clone, Debug, PartialEq)]
pub struct Bracket {
    pub lo: f64,
    pub hi: f64,
    /// The label at `lo` and at `hi`.
    pub below: Class,
    pub above: Class,
    /// The jobs at its ends.
    pub lo_key: String,
    pub hi_key: String,
    /// Its ends in the phase diagram's plane (W/Γ0, Γ0/μξ).
    pub lo_plane: (f64, f64),
    pub hi_plane: (f64, f64),
}

impl Bracket {
    pub fn width(&self) -> f64 {
        self.hi - self.lo
    }

    /// Wider than `tol` (with room for the rounding of its ends).
    pub fn is_open(&self, tol: f64) -> bool {
        self.width() > tol * (1.0 + 1e-9)
    }

    /// An unresolved bracket stays unresolved however narrow; a wide one between two classes is
    /// open.
    pub fn state(&self, tol: f64) -> BracketState {
        if !(self.below.is_class() && self.above.is_class()) {
            BracketState::Unresolved
        } else if self.is_open(tol) {
            BracketState::Open
        } else {
            BracketState::Resolved
        }
    }
}

/// The columns of a campaign along `axis` from its stored jobs ([`crate::Store::refine_state`]),
/// in run order, each column's samples sorted along the axis. Jobs without a number on the axis
/// are left out.
pub fn columns(axis: &str, rows: &[RefineRow], max_failures: u32) -> Vec<Column> {
    let mut out: Vec<Column> = Vec::new();
    let mut at: HashMap<String, usize> = HashMap::new();
    for r in rows {
        let Value::Object(mut settings) = r.params.clone() else {
            continue;
        };
        let Some(x) = settings.remove(axis).and_then(|v| v.as_f64()) else {
            continue;
        };
        let id = Value::Object(settings.clone()).to_string();
        let i = *at.entry(id).or_insert_with(|| {
            out.push(Column {
                settings,
                material: r.material.clone(),
                samples: Vec::new(),
                reused: 0,
            });
            out.len() - 1
        });
        let c = &mut out[i];
        c.reused += r.reused as usize;
        c.samples.push(Sample {
            x,
            class: Class::of(r.status, r.outcome, r.split_kind, r.failures, max_failures),
            key: r.key.clone(),
            wave: r.wave,
            plane: (r.w_over_gamma0, r.gamma0_over_mu_xi),
        });
    }
    for c in &mut out {
        c.samples.sort_by(|a, b| a.x.total_cmp(&b.x));
    }
    out
}

/// The points of the next wave: (column index, value on the axis), column by column, each
/// column's points in order. Empty when no bracket is open, or when the open ones cannot be cut
/// any finer in 12 significant digits. Call it only when no job can still run (see the module).
pub fn plan(columns: &[Column], tol: f64, width: usize) -> Vec<(usize, f64)> {
    struct Open {
        column: usize,
        lo: f64,
        w: f64,
        k: usize,
        k_max: usize,
    }
    let mut open: Vec<Open> = Vec::new();
    for (ci, c) in columns.iter().enumerate() {
        for b in c.brackets().iter().filter(|b| b.is_open(tol)) {
            let w = b.width();
            // The fewest points that leave every sub-bracket at most tol wide.
            let k_max = (((w / tol) * (1.0 - 1e-9)).ceil() as usize)
                .saturating_sub(1)
                .max(1);
            open.push(Open {
                column: ci,
                lo: b.lo,
                w,
                k: 1,
                k_max,
            });
        }
    }
    let mut spare = width.saturating_sub(open.len());
    while spare > 0 {
        let best = open
            .iter_mut()
            .filter(|o| o.k < o.k_max)
            .fold(None::<&mut Open>, |best, o| match best {
                Some(b) if b.w / (b.k + 1) as f64 >= o.w / (o.k + 1) as f64 => Some(b),
                _ => Some(o),
            });
        let Some(b) = best else { break };
        b.k += 1;
        spare -= 1;
    }
    let mut out: Vec<(usize, f64)> = Vec::new();
    for o in &open {
        let have = &columns[o.column].samples;
        for i in 1..=o.k {
            let x = round_sig(o.lo + o.w * i as f64 / (o.k + 1) as f64, 12);
            let taken =
                have.iter().any(|s| s.x == x) || out.iter().any(|&(c, y)| c == o.column && y == x);
            if !taken {
                out.push((o.column, x));
            }
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    out
}

/// The number the next wave gets: one more than the last stored.
pub fn next_wave_number(columns: &[Column]) -> u32 {
    columns
        .iter()
        .flat_map(|c| &c.samples)
        .map(|s| s.wave)
        .max()
        .map_or(0, |w| w + 1)
}

/// The settings of the other axes that each column of the file resolves its jobs from, by the
/// column's identity ([`Column::id`]).
pub type FileColumns = HashMap<String, Vec<(String, toml::Value)>>;

/// The file's columns, taken from its expansion, whose jobs hold their settings in axis order.
pub fn file_columns(campaign: &Campaign, expansion: &Expansion) -> FileColumns {
    let Some(r) = &campaign.refine else {
        return HashMap::new();
    };
    let mut out = HashMap::new();
    for j in &expansion.jobs {
        let point: Vec<(String, toml::Value)> = j
            .point
            .iter()
            .filter(|(k, _)| *k != r.axis)
            .cloned()
            .collect();
        out.entry(column_id(&point)).or_insert(point);
    }
    out
}

fn column_id(point: &[(String, toml::Value)]) -> String {
    let m: Map<String, Value> = point
        .iter()
        .map(|(k, v)| (k.clone(), toml_to_json(v)))
        .collect();
    Value::Object(m).to_string()
}

/// The job of the point `x` of the column whose other settings are `point`, in wave `wave`.
pub fn job_at(
    campaign: &Campaign,
    point: &[(String, toml::Value)],
    x: f64,
    wave: u32,
) -> Result<Job, CampaignError> {
    let axis = &campaign
        .refine
        .as_ref()
        .expect("a campaign that refines")
        .axis;
    let mut point = point.to_vec();
    point.push((axis.clone(), toml::Value::Float(x)));
    let scene = resolve(campaign, &point)?;
    Ok(Job {
        key: JobKey::of(&scene),
        ordinal: 0,
        point,
        scene,
        wave,
    })
}

/// Every job a campaign that refines holds: the expansion's, then the stored points of its
/// waves, resolved again through the file as it is now. A stored point whose column the file no
/// longer has is left out, and so is one whose scene the file now resolves differently: the store
/// then finds stored jobs that the file does not name and refuses the edit, as for any campaign.
pub fn all_jobs(
    campaign: &Campaign,
    expanded: Vec<Job>,
    cols: &FileColumns,
    refined: &[(Value, u32)],
) -> Result<Vec<Job>, CampaignError> {
    let Some(r) = &campaign.refine else {
        return Ok(expanded);
    };
    let mut jobs = expanded;
    let mut seen: std::collections::HashSet<JobKey> = jobs.iter().map(|j| j.key.clone()).collect();
    for (params, wave) in refined {
        let Value::Object(mut settings) = params.clone() else {
            continue;
        };
        let Some(x) = settings.remove(&r.axis).and_then(|v| v.as_f64()) else {
            continue;
        };
        let Some(point) = cols.get(&Value::Object(settings).to_string()) else {
            continue;
        };
        let j = job_at(campaign, point, x, *wave)?;
        if seen.insert(j.key.clone()) {
            jobs.push(j);
        }
    }
    Ok(jobs)
}

/// One record per bracket of each column (what `pfrac boundaries` prints): the column's settings
/// (`material`, `e_c`, ...), then `axis`, `below`, `above`, `lo`, `hi`, `width`, `state`
/// (resolved, open, unresolved against `tol`), `runs` (the column's jobs) and `reused` (of those,
/// the ones that took another campaign's result).
pub fn boundary_rows(axis: &str, tol: f64, columns: &[Column]) -> Vec<crate::QueryRow> {
    let mut out = Vec::new();
    for c in columns {
        for b in c.brackets() {
            let mut row: crate::QueryRow = c
                .settings
                .iter()
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect();
            row.extend([
                ("axis".to_string(), Value::from(axis)),
                ("below".into(), Value::from(b.below.to_string())),
                ("above".into(), Value::from(b.above.to_string())),
                ("lo".into(), Value::from(b.lo)),
                ("hi".into(), Value::from(b.hi)),
                ("width".into(), Value::from(round_sig(b.width(), 12))),
                ("state".into(), Value::from(b.state(tol).as_str())),
                ("runs".into(), Value::from(c.samples.len())),
                ("reused".into(), Value::from(c.reused)),
            ]);
            out.push(row);
        }
    }
    out
}

/// The jobs of the next wave of a campaign from its stored state, or why there is none.
pub enum Next {
    /// Jobs of the campaign can still run: the wave they belong to is not over.
    Unfinished(usize),
    /// No bracket is open: the campaign is done at this `tol`.
    Done,
    Wave {
        number: u32,
        jobs: Vec<Job>,
        /// Open brackets it cuts.
        brackets: usize,
    },
}

/// What comes next for `campaign` given its stored jobs `rows`, for `width` slots.
pub fn next(
    campaign: &Campaign,
    file: &FileColumns,
    rows: &[RefineRow],
    max_failures: u32,
    width: usize,
) -> Result<Next, CampaignError> {
    let Some(r) = &campaign.refine else {
        return Ok(Next::Done);
    };
    let cols = columns(&r.axis, rows, max_failures);
    let unfinished: usize = cols.iter().map(Column::unfinished).sum();
    if unfinished > 0 {
        return Ok(Next::Unfinished(unfinished));
    }
    let points = plan(&cols, r.tol, width);
    if points.is_empty() {
        return Ok(Next::Done);
    }
    let brackets = cols
        .iter()
        .flat_map(|c| c.brackets())
        .filter(|b| b.is_open(r.tol))
        .count();
    let number = next_wave_number(&cols);
    let mut jobs = Vec::with_capacity(points.len());
    for (ci, x) in points {
        // Every stored column is one of the file's: registration refused the file otherwise.
        let Some(point) = file.get(&cols[ci].id()) else {
            continue;
        };
        jobs.push(job_at(campaign, point, x, number)?);
    }
    Ok(Next::Wave {
        number,
        jobs,
        brackets,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn column(samples: &[(f64, Option<&str>)]) -> Column {
        Column {
            settings: Map::new(),
            material: "neo-hookean".into(),
            samples: samples
                .iter()
                .map(|&(x, c)| Sample {
                    x,
                    class: c.map(|c| match c {
                        "diverged" => Class::NoClass("diverged"),
                        "failed" => Class::NoClass("failed"),
                        o => Class::of(JobStatus::Completed, Some(o.parse().unwrap()), None, 0, 1)
                            .unwrap(),
                    }),
                    key: format!("k{x}"),
                    wave: 0,
                    plane: (x, 0.2),
                })
                .collect(),
            reused: 0,
        }
    }

    #[test]
    fn classes_keep_split_kinds_and_failures_apart() {
        use JobStatus::*;
        let c = |st, o, k, f| Class::of(st, o, k, f, 3);
        let split = Some(Outcome::TipSplit);
        assert_eq!(
            c(Completed, split, Some(SplitKind::Asymmetric), 0)
                .unwrap()
                .to_string(),
            "tip-split (asymmetric)"
        );
        assert_ne!(
            c(Completed, split, Some(SplitKind::Asymmetric), 0),
            c(Completed, split, Some(SplitKind::Symmetric), 0)
        );
        assert_eq!(
            c(Completed, Some(Outcome::Inconclusive), None, 0),
            Some(Class::NoClass("inconclusive"))
        );
        assert_eq!(
            c(Completed, None, None, 0),
            Some(Class::NoClass("unclassified"))
        );
        assert_eq!(c(Diverged, None, None, 0), Some(Class::NoClass("diverged")));
        assert_eq!(
            c(Failed, None, None, 2),
            None,
            "retries left: it can still run"
        );
        assert_eq!(c(Failed, None, None, 3), Some(Class::NoClass("failed")));
        assert_eq!(c(Interrupted, None, None, 0), None);
    }

    #[test]
    fn bisection_when_brackets_outnumber_slots() {
        let cols = vec![
            column(&[
                (1.0, Some("straight")),
                (2.0, Some("tip-split")),
                (3.0, Some("tip-split")),
            ]),
            column(&[
                (1.0, Some("arrested")),
                (2.0, Some("straight")),
                (3.0, Some("oscillatory")),
            ]),
        ];
        let p = plan(&cols, 0.1, 2);
        assert_eq!(
            p,
            vec![(0, 1.5), (1, 1.5), (1, 2.5)],
            "every open bracket is cut once"
        );
    }

    #[test]
    fn k_section_fills_the_slots_and_stops_at_tol() {
        let cols = vec![column(&[(1.0, Some("straight")), (2.0, Some("tip-split"))])];
        let p = plan(&cols, 0.01, 4);
        assert_eq!(p, vec![(0, 1.2), (0, 1.4), (0, 1.6), (0, 1.8)]);
        // Two brackets, five slots: the wider gets more points.
        let cols = vec![column(&[
            (0.0, Some("arrested")),
            (3.0, Some("straight")),
            (4.0, Some("oscillatory")),
        ])];
        let p = plan(&cols, 0.01, 5);
        assert_eq!(p, vec![(0, 0.6), (0, 1.2), (0, 1.8), (0, 2.4), (0, 3.5)]);
        // Never more points than bring a bracket to tol: 0.35 wide at tol 0.1 needs 3.
        let cols = vec![column(&[(1.0, Some("arrested")), (1.35, Some("straight"))])];
        assert_eq!(plan(&cols, 0.1, 16).len(), 3);
        // At tol, nothing more.
        let cols = vec![column(&[(1.0, Some("arrested")), (1.1, Some("straight"))])];
        assert!(plan(&cols, 0.1, 16).is_empty());
    }

    #[test]
    fn a_point_without_a_class_splits_its_bracket_and_is_never_a_neighbours_class() {
        let c = column(&[
            (1.0, Some("straight")),
            (2.0, Some("inconclusive")),
            (3.0, Some("tip-split")),
            (4.0, Some("tip-split")),
        ]);
        let b = c.brackets();
        assert_eq!(b.len(), 2);
        assert_eq!(
            (b[0].below.to_string(), b[0].above.to_string()),
            ("straight".into(), "inconclusive".into())
        );
        assert_eq!(
            (b[1].below.to_string(), b[1].above.to_string()),
            ("inconclusive".into(), "tip-split".into())
        );
        assert!(b.iter().all(|b| b.state(0.1) == BracketState::Unresolved));
        // Both sides are cut.
        assert_eq!(plan(&[c], 0.1, 1), vec![(0, 1.5), (0, 2.5)]);
        // Two inconclusive neighbours are one label: no bracket between them.
        let c = column(&[(1.0, Some("inconclusive")), (2.0, Some("inconclusive"))]);
        assert!(c.brackets().is_empty());
        // Samples that can still run are passed over.
        let c = column(&[
            (1.0, Some("straight")),
            (1.5, None),
            (2.0, Some("tip-split")),
        ]);
        assert_eq!(c.brackets().len(), 1);
        assert_eq!(c.unfinished(), 1);
    }

    #[test]
    fn the_plan_is_a_function_of_the_samples_alone() {
        let a = vec![column(&[(1.0, Some("straight")), (6.0, Some("tip-split"))])];
        let mut b = a.clone();
        b[0].samples.reverse();
        b[0].samples.sort_by(|x, y| x.x.total_cmp(&y.x));
        assert_eq!(plan(&a, 0.05, 3), plan(&b, 0.05, 3));
        // Points are rounded to 12 digits: the grid's 1 + 5/3 is the same number either way.
        let p = plan(&a, 0.05, 2);
        assert_eq!(p[0].1, round_sig(1.0 + 5.0 / 3.0, 12));
    }
}
