//! The phase diagram of a campaign as data (Fig. 4 of the paper): one panel per material, one
//! point per job in the W/Γ0 – Γ0/μξ plane with its class. Drawing it is the CLI's job.
//!
//! Every point carries the resolution it was run at (h, dt_factor, lx, ly), so that two runs of
//! the same physical point at different resolutions can be told apart and compared
//! ([`PhysicalPoint`]).

use crate::store::{JobStatus, QueryRow};
use pfrac_solver::{Outcome, SplitKind};
use serde_json::Value;

/// What a point of the diagram shows. Outcomes (SPEC §7) apart from failures of the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PointClass {
    Straight,
    Oscillatory,
    /// A tip-split from a straight crack (symmetric), or of no recorded kind.
    TipSplit,
    /// A tip-split after oscillations ([`SplitKind::Asymmetric`]): told apart in Fig. 4.
    TipSplitAsymmetric,
    Arrested,
    Inconclusive,
    /// Completed, but the classifier gave no outcome (null).
    Unclassified,
    /// Blew up (deterministic).
    Diverged,
    /// Failed as a computation, out of retries (or waiting for one).
    Failed,
    /// Pending, running or interrupted: no result yet.
    NotRun,
}

impl PointClass {
    pub const ALL: [PointClass; 10] = [
        PointClass::Straight,
        PointClass::Oscillatory,
        PointClass::TipSplit,
        PointClass::TipSplitAsymmetric,
        PointClass::Arrested,
        PointClass::Inconclusive,
        PointClass::Unclassified,
        PointClass::Diverged,
        PointClass::Failed,
        PointClass::NotRun,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            PointClass::Straight => "straight",
            PointClass::Oscillatory => "oscillatory",
            PointClass::TipSplit => "tip-split",
            PointClass::TipSplitAsymmetric => "tip-split after oscillations",
            PointClass::Arrested => "arrested",
            PointClass::Inconclusive => "inconclusive",
            PointClass::Unclassified => "unclassified",
            PointClass::Diverged => "diverged",
            PointClass::Failed => "failed",
            PointClass::NotRun => "not run",
        }
    }

    /// From a job's status and its result's outcome and split kind.
    pub fn of(status: JobStatus, outcome: Option<Outcome>, kind: Option<SplitKind>) -> PointClass {
        match status {
            JobStatus::Completed => match outcome {
                Some(Outcome::Straight) => PointClass::Straight,
                Some(Outcome::Oscillatory) => PointClass::Oscillatory,
                Some(Outcome::TipSplit) if kind == Some(SplitKind::Asymmetric) => {
                    PointClass::TipSplitAsymmetric
                }
                Some(Outcome::TipSplit) => PointClass::TipSplit,
                Some(Outcome::Arrested) => PointClass::Arrested,
                Some(Outcome::Inconclusive) => PointClass::Inconclusive,
                None => PointClass::Unclassified,
            },
            JobStatus::Diverged => PointClass::Diverged,
            JobStatus::Failed => PointClass::Failed,
            JobStatus::Pending | JobStatus::Running | JobStatus::Interrupted => PointClass::NotRun,
        }
    }
}

/// The numerical resolution a point was run at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resolution {
    pub h: f64,
    pub dt_factor: f64,
    pub lx: f64,
    pub ly: f64,
}

/// A point's physics without its resolution: two points with equal `PhysicalPoint`s are the same
/// experiment at two resolutions.
#[derive(Clone, Debug, PartialEq)]
pub struct PhysicalPoint {
    pub material: String,
    pub w_over_gamma0: f64,
    pub gamma0_over_mu_xi: f64,
    pub beta: f64,
}

/// One job in the diagram.
#[derive(Clone, Debug, PartialEq)]
pub struct DiagramPoint {
    pub job: String,
    pub physical: PhysicalPoint,
    pub class: PointClass,
    /// Symmetric or asymmetric for tip-split points.
    pub split_kind: Option<SplitKind>,
    pub resolution: Resolution,
}

/// The points of one material.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    pub material: String,
    pub points: Vec<DiagramPoint>,
}

/// A campaign's phase diagram.
#[derive(Clone, Debug, PartialEq)]
pub struct PhaseDiagram {
    pub campaign: String,
    pub panels: Vec<Panel>,
}

impl PhaseDiagram {
    /// From the store's rows ([`crate::store::Store::rows`]). Panels in the paper's order (SVK, then
    /// NH), then any other material by name.
    pub fn from_rows(campaign: &str, rows: &[QueryRow]) -> PhaseDiagram {
        let mut panels: Vec<Panel> = Vec::new();
        for r in rows {
            let material = text(r, "material").unwrap_or_default();
            let status = text(r, "job_status")
                .and_then(|s| JobStatus::parse(&s))
                .unwrap_or(JobStatus::Pending);
            // A name this build does not know reads as no outcome: the point is unclassified.
            let outcome = text(r, "outcome").and_then(|o| o.parse().ok());
            let split_kind = text(r, "split_kind").and_then(|k| k.parse().ok());
            let point = DiagramPoint {
                job: text(r, "job").unwrap_or_default(),
                physical: PhysicalPoint {
                    material: material.clone(),
                    w_over_gamma0: num(r, "w_over_gamma0"),
                    gamma0_over_mu_xi: num(r, "gamma0_over_mu_xi"),
                    beta: num(r, "beta"),
                },
                class: PointClass::of(status, outcome, split_kind),
                split_kind,
                resolution: Resolution {
                    h: num(r, "h"),
                    dt_factor: num(r, "dt_factor"),
                    lx: num(r, "lx"),
                    ly: num(r, "ly"),
                },
            };
            match panels.iter_mut().find(|p| p.material == material) {
                Some(p) => p.points.push(point),
                None => panels.push(Panel {
                    material,
                    points: vec![point],
                }),
            }
        }
        panels.sort_by(|a, b| material_order(&a.material, &b.material));
        PhaseDiagram {
            campaign: campaign.into(),
            panels,
        }
    }

    /// Counts of each class over all panels.
    pub fn counts(&self) -> Vec<(PointClass, usize)> {
        PointClass::ALL
            .into_iter()
            .map(|c| {
                (
                    c,
                    self.panels
                        .iter()
                        .flat_map(|p| &p.points)
                        .filter(|q| q.class == c)
                        .count(),
                )
            })
            .filter(|(_, n)| *n > 0)
            .collect()
    }
}

/// One physical point of a panel that was run at more than one resolution with different classes.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassChange {
    pub physical: PhysicalPoint,
    /// Every run of the point, finest resolution first, with its class.
    pub runs: Vec<(Resolution, PointClass)>,
}

impl Resolution {
    /// Orders resolutions finest first: smaller h, then smaller dt_factor, then the larger box.
    pub fn finer_first(a: &Resolution, b: &Resolution) -> std::cmp::Ordering {
        a.h.total_cmp(&b.h)
            .then(a.dt_factor.total_cmp(&b.dt_factor))
            .then((b.lx * b.ly).total_cmp(&(a.lx * a.ly)))
    }
}

impl PhysicalPoint {
    /// The same experiment: same material and β, and W/Γ0 and Γ0/μξ equal to 1e-9 (relative).
    pub fn same(&self, o: &PhysicalPoint) -> bool {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()) || a == b;
        self.material == o.material
            && close(self.w_over_gamma0, o.w_over_gamma0)
            && close(self.gamma0_over_mu_xi, o.gamma0_over_mu_xi)
            && close(self.beta, o.beta)
    }
}

impl Panel {
    /// The panel's points grouped by physical point (first appearance order), each group finest
    /// resolution first.
    pub fn by_physical_point(&self) -> Vec<Vec<&DiagramPoint>> {
        let mut groups: Vec<Vec<&DiagramPoint>> = Vec::new();
        for p in &self.points {
            match groups.iter_mut().find(|g| g[0].physical.same(&p.physical)) {
                Some(g) => g.push(p),
                None => groups.push(vec![p]),
            }
        }
        for g in &mut groups {
            g.sort_by(|a, b| Resolution::finer_first(&a.resolution, &b.resolution));
        }
        groups
    }

    /// Physical points whose class differs between the resolutions they were run at. Points that
    /// have not run yet (or failed as computations) have no class to compare and are left out.
    pub fn class_changes(&self) -> Vec<ClassChange> {
        self.by_physical_point()
            .into_iter()
            .filter_map(|g| {
                let runs: Vec<(Resolution, PointClass)> = g
                    .iter()
                    .filter(|p| !matches!(p.class, PointClass::NotRun | PointClass::Failed))
                    .map(|p| (p.resolution, p.class))
                    .collect();
                let changed = runs.iter().any(|(_, c)| *c != runs[0].1);
                changed.then(|| ClassChange {
                    physical: g[0].physical.clone(),
                    runs,
                })
            })
            .collect()
    }
}

/// The value of a JSON row cell, for callers that build rows by hand.
pub fn cell<'a>(row: &'a QueryRow, key: &str) -> Option<&'a Value> {
    row.iter().find(|(k, _)| k == key).map(|(_, v)| v)
}

/// A numeric cell; NaN where it is missing or null.
pub(crate) fn num(row: &QueryRow, key: &str) -> f64 {
    cell(row, key).and_then(Value::as_f64).unwrap_or(f64::NAN)
}

/// A text cell; None where it is missing or null.
pub(crate) fn text(row: &QueryRow, key: &str) -> Option<String> {
    cell(row, key).and_then(Value::as_str).map(String::from)
}

/// The paper's order of materials in figures (SVK, then NH), then any other by name.
pub(crate) fn material_order(a: &str, b: &str) -> std::cmp::Ordering {
    let rank = |m: &str| match m {
        "saint-venant-kirchhoff" => 0,
        "neo-hookean" => 1,
        _ => 2,
    };
    rank(a).cmp(&rank(b)).then_with(|| a.cmp(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn classes_and_panel_order() {
        let row = |m: &str, st: &str, o: Option<&str>| -> QueryRow {
            vec![
                ("job".into(), json!("k")),
                ("material".into(), json!(m)),
                ("job_status".into(), json!(st)),
                ("outcome".into(), json!(o)),
                ("w_over_gamma0".into(), json!(2.0)),
                ("gamma0_over_mu_xi".into(), json!(0.28)),
                ("h".into(), json!(0.25)),
            ]
        };
        let d = PhaseDiagram::from_rows(
            "c",
            &[
                row("neo-hookean", "completed", Some("straight")),
                row("saint-venant-kirchhoff", "completed", None),
                row("neo-hookean", "diverged", None),
                row("neo-hookean", "pending", None),
            ],
        );
        assert_eq!(d.panels[0].material, "saint-venant-kirchhoff");
        assert_eq!(d.panels[0].points[0].class, PointClass::Unclassified);
        let nh: Vec<_> = d.panels[1].points.iter().map(|p| p.class).collect();
        assert_eq!(
            nh,
            vec![
                PointClass::Straight,
                PointClass::Diverged,
                PointClass::NotRun
            ]
        );
        assert_eq!(d.panels[1].points[0].resolution.h, 0.25);
        // A split after oscillations is its own class in the figure; a symmetric one, or one of
        // no recorded kind, is a tip-split.
        let split = |kind: Option<&str>| {
            let mut r = row("neo-hookean", "completed", Some("tip-split"));
            r.push(("split_kind".into(), json!(kind)));
            PhaseDiagram::from_rows("c", &[r]).panels[0].points[0].class
        };
        assert_eq!(split(Some("asymmetric")), PointClass::TipSplitAsymmetric);
        assert_eq!(split(Some("symmetric")), PointClass::TipSplit);
        assert_eq!(split(None), PointClass::TipSplit);
    }

    fn point(w: f64, h: f64, class: PointClass) -> DiagramPoint {
        DiagramPoint {
            job: format!("{w}-{h}"),
            physical: PhysicalPoint {
                material: "neo-hookean".into(),
                w_over_gamma0: w,
                gamma0_over_mu_xi: 0.2866,
                beta: 0.3,
            },
            class,
            split_kind: None,
            resolution: Resolution {
                h,
                dt_factor: 0.4,
                lx: 40.0,
                ly: 20.0,
            },
        }
    }

    #[test]
    fn class_changes_between_resolutions() {
        use PointClass::*;
        let panel = Panel {
            material: "neo-hookean".into(),
            points: vec![
                point(2.0, 0.25, Straight),
                point(2.0, 0.125, Straight),
                point(3.0, 0.25, Straight),
                point(3.0, 0.125, Oscillatory),
                point(3.0, 0.175, NotRun),
                point(4.0, 0.25, TipSplit),
            ],
        };
        let groups = panel.by_physical_point();
        assert_eq!(groups.len(), 3);
        // Finest first inside a group.
        let hs: Vec<f64> = groups[1].iter().map(|p| p.resolution.h).collect();
        assert_eq!(hs, vec![0.125, 0.175, 0.25]);
        let ch = panel.class_changes();
        assert_eq!(ch.len(), 1, "only W/Γ0 = 3 changed class: {ch:?}");
        assert_eq!(ch[0].physical.w_over_gamma0, 3.0);
        assert_eq!(
            ch[0]
                .runs
                .iter()
                .map(|(r, c)| (r.h, *c))
                .collect::<Vec<_>>(),
            vec![(0.125, Oscillatory), (0.25, Straight)]
        );
    }
}
