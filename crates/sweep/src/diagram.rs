//! The phase diagram of a campaign as data (Fig. 4 of the paper): one panel per material, one
//! point per job in the W/Γ0 – Γ0/μξ plane with its class. Drawing it is the CLI's job.
//!
//! Every point carries the resolution it was run at (h, dt_factor, lx, ly), so that two runs of
//! the same physical point at different resolutions can be told apart and compared
//! ([`PhysicalPoint`]).

use crate::store::{JobStatus, QueryRow};
use serde_json::Value;

/// What a point of the diagram shows. Outcomes (SPEC §7) apart from failures of the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PointClass {
    Straight,
    Oscillatory,
    TipSplit,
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
    pub const ALL: [PointClass; 9] = [
        PointClass::Straight,
        PointClass::Oscillatory,
        PointClass::TipSplit,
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
            PointClass::Arrested => "arrested",
            PointClass::Inconclusive => "inconclusive",
            PointClass::Unclassified => "unclassified",
            PointClass::Diverged => "diverged",
            PointClass::Failed => "failed",
            PointClass::NotRun => "not run",
        }
    }

    /// From a job's status and its result's outcome.
    pub fn of(status: JobStatus, outcome: Option<&str>) -> PointClass {
        match status {
            JobStatus::Completed => match outcome {
                Some("straight") => PointClass::Straight,
                Some("oscillatory") => PointClass::Oscillatory,
                Some("tip-split") => PointClass::TipSplit,
                Some("arrested") => PointClass::Arrested,
                Some("inconclusive") => PointClass::Inconclusive,
                Some(_) | None => PointClass::Unclassified,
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
    /// `symmetric` or `asymmetric` for tip-split points.
    pub split_kind: Option<String>,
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
        let get = |r: &QueryRow, k: &str| r.iter().find(|(c, _)| c == k).map(|(_, v)| v.clone());
        let num = |r: &QueryRow, k: &str| get(r, k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
        let text = |r: &QueryRow, k: &str| get(r, k).and_then(|v| v.as_str().map(String::from));
        let mut panels: Vec<Panel> = Vec::new();
        for r in rows {
            let material = text(r, "material").unwrap_or_default();
            let status = text(r, "job_status")
                .and_then(|s| JobStatus::parse(&s))
                .unwrap_or(JobStatus::Pending);
            let outcome = text(r, "outcome");
            let point = DiagramPoint {
                job: text(r, "job").unwrap_or_default(),
                physical: PhysicalPoint {
                    material: material.clone(),
                    w_over_gamma0: num(r, "w_over_gamma0"),
                    gamma0_over_mu_xi: num(r, "gamma0_over_mu_xi"),
                    beta: num(r, "beta"),
                },
                class: PointClass::of(status, outcome.as_deref()),
                split_kind: text(r, "split_kind"),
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
        let rank = |m: &str| match m {
            "saint-venant-kirchhoff" => 0,
            "neo-hookean" => 1,
            _ => 2,
        };
        panels.sort_by(|a, b| {
            rank(&a.material)
                .cmp(&rank(&b.material))
                .then_with(|| a.material.cmp(&b.material))
        });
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

/// The value of a JSON row cell, for callers that build rows by hand.
pub fn cell<'a>(row: &'a QueryRow, key: &str) -> Option<&'a Value> {
    row.iter().find(|(k, _)| k == key).map(|(_, v)| v)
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
    }
}
