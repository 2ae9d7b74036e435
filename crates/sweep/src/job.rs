//! Jobs: the cartesian product of a campaign's axes, each point patched into the base scene
//! through the same code as `pfrac run --set` and validated like a hand-written run
//! (`Scene::from_table` + `Setup::new`); and the job's identity, a blake3 hash of the canonical
//! resolved scene and the solver's version. A campaign that refines ([`crate::refine`]) expands to
//! the `start` points of each column, its refine axis turning fastest.

use crate::campaign::{Axis, Campaign, CampaignError, GAMMA0_AXIS};
use pfrac_solver::model::scene::set_key;
use pfrac_solver::{results_version, Scene, Setup};
use std::collections::HashMap;
use std::fmt;

/// A job's identity: blake3 of the scene's [`results_version`] (the version of what a canonical scene
/// computes, which a changed default leaves alone), a newline and `Scene::canonical_json()`, in
/// hex. The store keeps that version as the job's `solver_version`.
/// Writing `3e6` or `3000000`, or keys in another order, gives the same key.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct JobKey(pub String);

impl JobKey {
    pub fn of(scene: &Scene) -> JobKey {
        JobKey::of_canonical(&scene.canonical_json(), results_version(scene))
    }

    pub fn of_canonical(canonical_json: &str, solver_version: &str) -> JobKey {
        let mut h = blake3::Hasher::new();
        h.update(solver_version.as_bytes());
        h.update(b"\n");
        h.update(canonical_json.as_bytes());
        JobKey(h.finalize().to_hex().to_string())
    }

    /// The first 12 hex digits, enough to tell jobs apart in a listing.
    pub fn short(&self) -> &str {
        &self.0[..12.min(self.0.len())]
    }
}

impl fmt::Display for JobKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// One point of a campaign: its axis values (in axis order), the resolved scene and its key.
#[derive(Clone, Debug)]
pub struct Job {
    pub key: JobKey,
    /// Position in the expansion: the order jobs are run in.
    pub ordinal: usize,
    pub point: Vec<(String, toml::Value)>,
    pub scene: Scene,
    /// The refinement wave that placed it: 0 for the points the campaign file expands to.
    pub wave: u32,
}

impl Job {
    /// `w_over_gamma0=1.5 e_c=0.02 material=neo-hookean`.
    pub fn label(&self) -> String {
        label(&self.point)
    }

    /// The axis values as a JSON object (what the store keeps as `params_json`).
    pub fn point_json(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        for (k, v) in &self.point {
            m.insert(k.clone(), toml_to_json(v));
        }
        serde_json::Value::Object(m)
    }
}

/// The point of a job as `key=value` words.
pub fn label(point: &[(String, toml::Value)]) -> String {
    let words: Vec<String> = point
        .iter()
        .map(|(k, v)| format!("{k}={}", value_text(v)))
        .collect();
    if words.is_empty() {
        "(the base scene)".into()
    } else {
        words.join(" ")
    }
}

/// A TOML value as a user writes it, strings without quotes.
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// TOML to JSON (dates become strings).
pub fn toml_to_json(v: &toml::Value) -> serde_json::Value {
    match v {
        toml::Value::String(s) => serde_json::Value::String(s.clone()),
        toml::Value::Integer(i) => serde_json::Value::from(*i),
        toml::Value::Float(f) => serde_json::Number::from_f64(*f)
            .map(serde_json::Value::Number)
            .unwrap_or(serde_json::Value::Null),
        toml::Value::Boolean(b) => serde_json::Value::Bool(*b),
        toml::Value::Datetime(d) => serde_json::Value::String(d.to_string()),
        toml::Value::Array(a) => serde_json::Value::Array(a.iter().map(toml_to_json).collect()),
        toml::Value::Table(t) => serde_json::Value::Object(
            t.iter()
                .map(|(k, v)| (k.clone(), toml_to_json(v)))
                .collect(),
        ),
    }
}

/// What expanding a campaign gave.
#[derive(Debug)]
pub struct Expansion {
    /// One job per distinct key, in expansion order (the last axis varies fastest).
    pub jobs: Vec<Job>,
    /// Points that resolved to the same scene as an earlier one: (this point, the earlier point).
    pub duplicates: Vec<(String, String)>,
}

/// Patches one point into the base scene, validates it and computes its key.
pub fn resolve(
    campaign: &Campaign,
    point: &[(String, toml::Value)],
) -> Result<Scene, CampaignError> {
    let jerr = |message: String| CampaignError::Job {
        path: campaign.path.clone(),
        point: label(point),
        message,
    };
    let mut table = campaign.base.clone();
    for (key, value) in point {
        if key == GAMMA0_AXIS {
            let g = match value {
                toml::Value::Float(f) => *f,
                toml::Value::Integer(i) => *i as f64,
                other => {
                    return Err(jerr(format!(
                        "{GAMMA0_AXIS} must be a number, not {}",
                        other.type_str()
                    )))
                }
            };
            // Γ0/μξ = 2.86630·e_c (SPEC §1): the axis stands in for e_c.
            let e_c = g / pfrac_solver::model::phasefield::gamma0(1.0);
            set_key(&mut table, "e_c", toml::Value::Float(e_c)).map_err(|e| jerr(e.to_string()))?;
        } else {
            set_key(&mut table, key, value.clone()).map_err(|e| jerr(e.to_string()))?;
        }
    }
    let scene = Scene::from_table(table).map_err(|e| jerr(e.to_string()))?;
    Setup::new(&scene).map_err(|e| jerr(e.to_string()))?;
    Ok(scene)
}

/// The cartesian product of the axes (and, where the campaign refines, of the `start` points of its
/// refine axis, the last and fastest), validated, one job per distinct key.
pub fn expand(campaign: &Campaign) -> Result<Expansion, CampaignError> {
    let mut axes = campaign.axes.clone();
    if let Some(r) = &campaign.refine {
        axes.push(Axis {
            key: r.axis.clone(),
            values: r.start_values(),
        });
    }
    let axes = &axes;
    let total = campaign.size();
    let mut jobs: Vec<Job> = Vec::with_capacity(total);
    let mut seen: HashMap<JobKey, usize> = HashMap::with_capacity(total);
    let mut duplicates = Vec::new();
    let mut idx = vec![0usize; axes.len()];
    for _ in 0..total {
        let point: Vec<(String, toml::Value)> = axes
            .iter()
            .zip(&idx)
            .flat_map(|(a, &i)| a.settings(i))
            .collect();
        let scene = resolve(campaign, &point)?;
        let key = JobKey::of(&scene);
        match seen.get(&key) {
            Some(&j) => duplicates.push((label(&point), jobs[j].label())),
            None => {
                seen.insert(key.clone(), jobs.len());
                jobs.push(Job {
                    key,
                    ordinal: jobs.len(),
                    point,
                    scene,
                    wave: 0,
                });
            }
        }
        // Odometer: the last axis turns fastest.
        for d in (0..axes.len()).rev() {
            idx[d] += 1;
            if idx[d] < axes[d].values.len() {
                break;
            }
            idx[d] = 0;
        }
    }
    Ok(Expansion { jobs, duplicates })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn campaign(s: &str) -> Campaign {
        Campaign::from_toml(s, Path::new("t.toml")).unwrap()
    }

    #[test]
    fn product_order_and_count() {
        let c = campaign(
            "name = \"x\"\n[scene]\nlx = 20\nly = 10\nh = 0.5\n[axes]\n\
             w_over_gamma0 = [1.5, 2.0]\nmaterial = [\"nh\", \"svk\", \"linear\"]\n",
        );
        let e = expand(&c).unwrap();
        assert_eq!(e.jobs.len(), 6);
        assert!(e.duplicates.is_empty());
        // Axes are taken in key order (TOML tables are sorted); the last one turns fastest.
        assert_eq!(e.jobs[1].label(), "material=nh w_over_gamma0=2.0");
        let keys: std::collections::HashSet<_> = e.jobs.iter().map(|j| &j.key).collect();
        assert_eq!(keys.len(), 6);
    }

    #[test]
    fn number_spellings_key_order_and_aliases_give_one_key() {
        let a = campaign(
            "name = \"a\"\n[scene]\nt_end = 3e1\nlx = 20\nly = 10\nh = 0.5\nmaterial = \"nh\"\n",
        );
        let b = campaign(
            "name = \"b\"\n[scene]\nmaterial = \"neo-hookean\"\nh = 0.50\nly = 10.0\nlx = 20\nt_end = 30\n",
        );
        let ka = &expand(&a).unwrap().jobs[0].key;
        let kb = &expand(&b).unwrap().jobs[0].key;
        assert_eq!(ka, kb);
        assert_eq!(ka.0.len(), 64);
        // Spelling a default out changes nothing either.
        let c = campaign(&format!(
            "name = \"c\"\n[scene]\nt_end = 30\nlx = 20\nly = 10\nh = 0.5\nbeta = {:?}\n",
            Scene::default().beta
        ));
        assert_eq!(&expand(&c).unwrap().jobs[0].key, ka);
    }

    #[test]
    fn equal_points_are_merged_and_reported() {
        let c = campaign(
            "name = \"x\"\n[scene]\nlx = 20\nly = 10\nh = 0.5\n[axes]\nt_end = [30, 3e1, 40]\n",
        );
        let e = expand(&c).unwrap();
        assert_eq!(e.jobs.len(), 2);
        assert_eq!(e.duplicates.len(), 1);
    }

    #[test]
    fn gamma0_axis_stands_in_for_e_c() {
        let c = campaign(
            "name = \"x\"\n[scene]\nlx = 20\nly = 10\nh = 0.5\n[axes]\ngamma0_over_mu_xi = [0.2866]\n",
        );
        let e = expand(&c).unwrap();
        let s = &e.jobs[0].scene;
        assert!((s.gamma0() - 0.2866).abs() < 1e-12);
        assert!((s.e_c - 0.2866 / 2.86630).abs() < 1e-5);
    }

    #[test]
    fn dotted_axis_and_invalid_point_named() {
        let c = campaign(
            "name = \"x\"\n[scene]\nlx = 20\nly = 10\nh = 0.5\n[axes]\n\"observe.tip_every\" = [5, 10]\n",
        );
        let e = expand(&c).unwrap();
        assert_eq!(e.jobs[0].scene.observe.tip_every, 5);
        let c = campaign(
            "name = \"x\"\n[scene]\nlx = 20\nly = 10\nh = 0.5\n[axes]\ne_c = [0.1, 2.0]\n",
        );
        let err = expand(&c).unwrap_err().to_string();
        assert!(err.contains("e_c=2.0") && err.contains("e_c"), "{err}");
        let c = campaign("name = \"x\"\n[scene]\nlx = 20\nly = 10\nh = 0.5\n[axes]\nec = [0.1]\n");
        let err = expand(&c).unwrap_err().to_string();
        assert!(err.contains("ec"), "{err}");
    }

    #[test]
    fn paired_axis_moves_its_keys_together() {
        let c = campaign(
            "name = \"x\"\n[scene]\nh = 0.5\n[axes]\n\"e_c+lx+ly\" = [[0.05, 20, 10], [0.1, 40, 20]]\n\
             w_over_gamma0 = [1.5, 2.0]\n",
        );
        let e = expand(&c).unwrap();
        assert_eq!(e.jobs.len(), 4);
        assert_eq!(e.jobs[3].label(), "e_c=0.1 lx=40 ly=20 w_over_gamma0=2.0");
        assert_eq!((e.jobs[3].scene.lx, e.jobs[3].scene.ly), (40.0, 20.0));
        assert_eq!(e.jobs[3].point_json()["ly"], serde_json::json!(20));
    }

    #[test]
    fn solver_version_is_part_of_the_key() {
        let s = Scene::default();
        let a = JobKey::of_canonical(&s.canonical_json(), "0.1.0");
        let b = JobKey::of_canonical(&s.canonical_json(), "0.2.0");
        assert_ne!(a, b);
    }

    #[test]
    fn a_tnh_key_is_not_the_one_an_earlier_build_gave_it() {
        let nh = Scene::default();
        let old =
            |s: &Scene| JobKey::of_canonical(&s.canonical_json(), pfrac_solver::RESULTS_VERSION);
        assert_eq!(JobKey::of(&nh), old(&nh), "NH keeps its keys");
        let tnh = Scene {
            material: pfrac_solver::MaterialKind::TruncatedNeoHookean,
            ..Scene::default()
        };
        assert_ne!(
            JobKey::of(&tnh),
            old(&tnh),
            "TNH's law changed: its results run again"
        );
    }

    #[test]
    fn a_graded_key_is_not_the_one_an_earlier_build_gave_it() {
        let old =
            |s: &Scene| JobKey::of_canonical(&s.canonical_json(), pfrac_solver::RESULTS_VERSION);
        for material in [
            pfrac_solver::MaterialKind::NeoHookean,
            pfrac_solver::MaterialKind::SaintVenantKirchhoff,
        ] {
            let uniform = Scene {
                material,
                ..Scene::default()
            };
            assert_eq!(
                JobKey::of(&uniform),
                old(&uniform),
                "uniform rows keep their keys"
            );
            let graded = Scene {
                h_far: 1.0,
                ..uniform
            };
            assert!(graded.graded());
            assert_ne!(
                JobKey::of(&graded),
                old(&graded),
                "graded rows draw other noise since 0.5.0: their results run again"
            );
        }
    }
}
