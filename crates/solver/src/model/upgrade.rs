//! The scene defaults that changed, in one table ([`CHANGED_DEFAULTS`]): what a stored scene of an
//! earlier pfrac meant, which scenes hold the key, the version and store migration of the change,
//! and how a campaign file keeps the old value. The canonical form's upgrade
//! ([`crate::Scene::upgrade_canonical`]), the laws a key's identity depends on
//! ([`crate::Scene::canonical_json`]), the store's rewrite of old scenes and its refusal hints, and
//! the changelog text ([`changelog`]) all read it, so a changed default is written down once.

use crate::model::material::MaterialKind;
use serde_json::{Map, Value};

/// Which scenes' canonical forms hold a key: the others leave it out, since they never read it,
/// so their identities do not depend on it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Holders {
    /// Every scene.
    All,
    /// Scenes of this law.
    Law(MaterialKind),
    /// Scenes of this law on the Q1 element (`element` left out of the form, its default).
    LawOnQ1(MaterialKind),
}

impl Holders {
    /// Whether a canonical form (a JSON object) is of a scene that holds the key.
    pub fn hold(self, form: &Map<String, Value>) -> bool {
        let law = |k: MaterialKind| form.get("material").and_then(Value::as_str) == Some(k.name());
        match self {
            Holders::All => true,
            Holders::Law(k) => law(k),
            Holders::LawOnQ1(k) => {
                law(k) && form.get("element").is_none_or(|e| e.as_str() == Some("q1"))
            }
        }
    }

    /// The scenes, in words, for hints: "" for all, else the law and a space ("SVK ").
    fn words(self) -> String {
        let law = |k: MaterialKind| match k {
            MaterialKind::SaintVenantKirchhoff => "SVK",
            MaterialKind::NeoHookean => "neo-Hookean",
            other => other.name(),
        };
        match self {
            Holders::All => String::new(),
            Holders::Law(k) => format!("{} ", law(k)),
            Holders::LawOnQ1(k) => format!("{} Q1 ", law(k)),
        }
    }
}

/// One changed default of a scene key.
#[derive(Clone, Copy, Debug)]
pub struct ChangedDefault {
    /// The key, dotted for a table's (`observe.stop_after_split`).
    pub key: &'static str,
    /// The value that the scenes of before meant, as JSON text in the canonical form's spelling
    /// (`"sliding"`, `0.0`).
    pub old: &'static str,
    /// The default since the change, as JSON text.
    pub new: &'static str,
    /// Which scenes hold the key.
    pub holders: Holders,
    /// The pfrac version whose default `new` is.
    pub version: &'static str,
    /// The store migration that asks [`crate::Scene::upgrade_canonical`] to run over a store's
    /// scenes, where the key is one that stored forms of before left out (and so read as `old`,
    /// never as the default). `None` where stored forms always held the key, with its value.
    pub migration: Option<u32>,
    /// What the scenes of before did, after "its stored jobs" ("ran with sliding grips").
    pub meant: &'static str,
    /// What to add to a campaign file to keep the old value, after "add".
    pub cure: &'static str,
}

/// Every changed default, oldest first. The four of pfrac 0.1.0 changed while its version stayed,
/// so its store migrations tell them apart.
pub const CHANGED_DEFAULTS: &[ChangedDefault] = &[
    ChangedDefault {
        key: "grips",
        old: "\"sliding\"",
        new: "\"clamped\"",
        holders: Holders::All,
        version: "0.1.0",
        migration: Some(4),
        meant: "ran with sliding grips",
        cure: "grips = \"sliding\" to the file's scene",
    },
    ChangedDefault {
        key: "observe.stop_after_split",
        old: "0.0",
        new: "20.0",
        holders: Holders::All,
        version: "0.1.0",
        migration: Some(5),
        meant: "ran on to t_end after a split",
        cure: "stop_after_split = 0 under the scene's [observe] ([scene.observe] in the campaign \
               file)",
    },
    ChangedDefault {
        key: "observe.stop_at_grip",
        old: "0.0",
        new: "1.0",
        holders: Holders::All,
        version: "0.1.0",
        migration: Some(6),
        meant: "ran on after a crack reached a grip",
        cure: "stop_at_grip = 0 under the scene's [observe] ([scene.observe] in the campaign file)",
    },
    ChangedDefault {
        key: "svk_j_barrier",
        old: "0.0",
        new: "0.6",
        holders: Holders::Law(MaterialKind::SaintVenantKirchhoff),
        version: "0.1.0",
        migration: Some(7),
        meant: "ran the bare law, with no compression barrier",
        cure: "svk_j_barrier = 0 to the file's scene",
    },
    ChangedDefault {
        key: "quadrature",
        old: "\"gauss\"",
        new: "\"expanded\"",
        holders: Holders::LawOnQ1(MaterialKind::NeoHookean),
        version: "0.2.0",
        migration: Some(9),
        meant: "took the Gauss points in every cell",
        cure: "quadrature = \"gauss\" to the file's scene",
    },
    ChangedDefault {
        key: "t_end",
        old: "100.0",
        new: "200.0",
        holders: Holders::All,
        version: "0.2.0",
        migration: None,
        meant: "ended at t_end = 100",
        cure: "t_end = 100 to the file's scene",
    },
    ChangedDefault {
        key: "phi_tail",
        old: "1e-9",
        new: "1e-6",
        holders: Holders::All,
        version: "0.3.0",
        migration: Some(10),
        meant: "ran the φ sub-steps on every node with 1 − φ ≥ 10⁻⁹",
        cure: "phi_tail = 1e-9 to the file's scene",
    },
    ChangedDefault {
        key: "classify.asymmetric_min_periods",
        old: "1.0",
        new: "2.0",
        holders: Holders::All,
        version: "0.4.0",
        migration: None,
        meant: "called a split after a single period of oscillation asymmetric",
        cure: "asymmetric_min_periods = 1 under the scene's [classify] ([scene.classify] in the \
               campaign file)",
    },
    ChangedDefault {
        key: "tnh_inversion",
        old: "\"mirror\"",
        new: "\"signed\"",
        holders: Holders::Law(MaterialKind::TruncatedNeoHookean),
        version: "0.6.0",
        migration: Some(11),
        meant: "counted an inverted cell as its mirror image",
        cure: "tnh_inversion = \"mirror\" to the file's scene",
    },
];

impl ChangedDefault {
    /// The key's last part, as it appears in a canonical form (`stop_after_split`).
    pub fn leaf(&self) -> &'static str {
        self.key.rsplit('.').next().unwrap_or(self.key)
    }

    /// The old value as JSON.
    pub fn old_value(&self) -> Value {
        serde_json::from_str(self.old).expect("the table's values are JSON")
    }

    /// The table that holds the key in a canonical form (the form itself for a top-level key).
    fn table<'a>(&self, form: &'a Map<String, Value>) -> Option<&'a Map<String, Value>> {
        let mut t = form;
        for p in self.parents() {
            t = t.get(p)?.as_object()?;
        }
        Some(t)
    }

    /// The tables above the key (none for a top-level key).
    fn parents(&self) -> impl Iterator<Item = &'static str> {
        let parents = self.key.rsplit_once('.').map_or("", |(p, _)| p);
        parents.split('.').filter(|p| !p.is_empty())
    }

    /// The key's value in a canonical form, where it is there.
    pub fn value_in<'a>(&self, form: &'a Map<String, Value>) -> Option<&'a Value> {
        self.table(form)?.get(self.leaf())
    }

    /// Where stored forms of before had the key, and when the default changed: "before pfrac
    /// 0.2.0", or "before store migration 0004 of pfrac 0.1.0" for a change within a version.
    pub fn before(&self) -> String {
        match self.migration {
            Some(m) if self.version == FIRST_VERSION => {
                format!("before store migration {m:04} of pfrac {FIRST_VERSION}")
            }
            _ => format!("before pfrac {}", self.version),
        }
    }

    /// The line that tells a user resuming a campaign stored before the change how to keep it.
    pub fn hint(&self) -> String {
        let w = self.holders.words();
        format!(
            "its stored {w}jobs {}, as every {w}run did {}, and the file now means {} = {}: add {} \
             to resume them",
            self.meant,
            self.before(),
            self.key,
            toml_text(self.new),
            self.cure
        )
    }

    /// The `LIKE` patterns that find a stored canonical form holding the old value (either the
    /// key's last in its table or not: `0.0` must not match `0.05`).
    pub fn old_patterns(&self) -> [String; 2] {
        let leaf = self.leaf();
        [
            format!("%\"{leaf}\":{},%", self.old),
            format!("%\"{leaf}\":{}}}%", self.old),
        ]
    }
}

/// A value of the table as a scene file writes it: strings quoted, whole numbers without `.0`.
fn toml_text(json: &str) -> &str {
    json.strip_suffix(".0").unwrap_or(json)
}

/// The first released version: its defaults changed without a bump, so its changes are told
/// apart by the store migration that carried them.
const FIRST_VERSION: &str = "0.1.0";

/// A canonical form written by an earlier pfrac, brought to this one's: every key that a stored
/// form of before left out gets the value it meant ([`ChangedDefault::old`]), in the scenes that
/// hold it. Whether anything was added.
pub fn upgrade_form(form: &mut Map<String, Value>) -> bool {
    let mut changed = false;
    for c in CHANGED_DEFAULTS.iter().filter(|c| c.migration.is_some()) {
        if !c.holders.hold(form) {
            continue;
        }
        let mut t = Some(&mut *form);
        for p in c.parents() {
            t = t.and_then(|t| t.get_mut(p)).and_then(Value::as_object_mut);
        }
        // A form without the key's table is no form of this pfrac's: left as it is.
        let Some(t) = t else { continue };
        if !t.contains_key(c.leaf()) {
            t.insert(c.leaf().to_string(), c.old_value());
            changed = true;
        }
    }
    changed
}

/// Leaves out of a canonical form the keys that its scene does not hold ([`Holders`]).
pub fn drop_unheld(form: &mut Map<String, Value>) {
    for c in CHANGED_DEFAULTS {
        if c.holders != Holders::All && !c.key.contains('.') && !c.holders.hold(form) {
            form.remove(c.key);
        }
    }
}

/// The changed defaults as changelog text: a `## version` heading for each version, newest first,
/// and a line for each change, saying what stored scenes meant and what carries them over.
pub fn changelog() -> String {
    let mut versions: Vec<&str> = CHANGED_DEFAULTS.iter().map(|c| c.version).collect();
    versions.dedup();
    let mut out = String::new();
    for v in versions.into_iter().rev() {
        out.push_str(&format!("## {v}\n\n"));
        for c in CHANGED_DEFAULTS.iter().filter(|c| c.version == v) {
            let whose = match c.holders {
                Holders::All => String::new(),
                h => format!(" ({}scenes only)", h.words()),
            };
            let carried = match c.migration {
                Some(m) => format!(
                    "Stored scenes left the key out and meant {}: store migration {m:04} writes \
                     that into them and re-keys their jobs, and a checkpoint or Slurm manifest \
                     without it reads the same.",
                    toml_text(c.old)
                ),
                None => format!(
                    "Stored scenes hold the key with its value; a campaign file that left it out \
                     now means {} (add {} to resume a campaign stored before).",
                    toml_text(c.new),
                    c.cure
                ),
            };
            out.push_str(&format!(
                "- `{}`{whose}: default {} (was {}). {carried}\n",
                c.key,
                toml_text(c.new),
                toml_text(c.old)
            ));
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scene;

    #[test]
    fn every_new_value_is_the_default_and_every_old_one_a_valid_value() {
        let now: Value = serde_json::from_str(&Scene::default().canonical_json()).unwrap();
        let now = now.as_object().unwrap();
        for c in CHANGED_DEFAULTS {
            if c.holders == Holders::All {
                let v = c
                    .value_in(now)
                    .unwrap_or_else(|| panic!("{}: not in the form", c.key));
                let new: Value = serde_json::from_str(c.new).unwrap();
                assert_eq!(v, &new, "{}", c.key);
            }
            // The old value sets through `--set`, and gives a valid scene.
            let set = format!("{}={}", c.key, c.old.replace(".0", ""));
            let mut sets = vec![set];
            match c.holders {
                Holders::Law(k) | Holders::LawOnQ1(k) => {
                    sets.push(format!("material=\"{}\"", k.name()))
                }
                Holders::All => {}
            }
            let s =
                Scene::from_toml_with_sets("", &sets).unwrap_or_else(|e| panic!("{}: {e}", c.key));
            let form: Value = serde_json::from_str(&s.canonical_json()).unwrap();
            assert_eq!(
                c.value_in(form.as_object().unwrap()),
                Some(&c.old_value()),
                "{}",
                c.key
            );
        }
    }

    #[test]
    fn the_versions_and_migrations_are_in_order() {
        let crate_version = env!("CARGO_PKG_VERSION");
        for w in CHANGED_DEFAULTS.windows(2) {
            assert!(
                w[0].version <= w[1].version,
                "{} after {}",
                w[1].key,
                w[0].key
            );
            if let (Some(a), Some(b)) = (w[0].migration, w[1].migration) {
                assert!(a < b, "{}: migration {b} after {a}", w[1].key);
            }
        }
        // A changed default bumps the version, as a change in what a scene computes does
        // (`crate::results_version`): the newest default is at most this build's, and this
        // build's version has its section in the changelog.
        assert!(CHANGED_DEFAULTS.last().unwrap().version <= crate_version);
        let file =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../CHANGELOG.md"))
                .expect("CHANGELOG.md");
        assert!(
            file.contains(&format!("\n## {crate_version}\n")),
            "CHANGELOG.md has no section ## {crate_version}"
        );
    }

    #[test]
    fn the_hints_and_the_changelog_name_the_key_its_values_and_the_version() {
        let grips = &CHANGED_DEFAULTS[0];
        assert_eq!(
            grips.hint(),
            "its stored jobs ran with sliding grips, as every run did before store migration \
             0004 of pfrac 0.1.0, and the file now means grips = \"clamped\": add grips = \
             \"sliding\" to the file's scene to resume them"
        );
        let q = CHANGED_DEFAULTS
            .iter()
            .find(|c| c.key == "quadrature")
            .unwrap();
        assert!(q
            .hint()
            .starts_with("its stored neo-Hookean Q1 jobs took the Gauss points"));
        assert!(q.hint().contains("before pfrac 0.2.0"), "{}", q.hint());
        let log = changelog();
        let heading = |v: &str| log.find(&format!("## {v}\n")).unwrap();
        let (v6, v4, v3, v2, v1) = (
            heading("0.6.0"),
            heading("0.4.0"),
            heading("0.3.0"),
            heading("0.2.0"),
            heading("0.1.0"),
        );
        assert!(
            v6 < v4 && v4 < v3 && v3 < v2 && v2 < v1,
            "newest first: {log}"
        );
        for c in CHANGED_DEFAULTS {
            let line = log
                .lines()
                .find(|l| l.starts_with(&format!("- `{}`", c.key)))
                .unwrap_or_else(|| panic!("{}: no line in\n{log}", c.key));
            let (new, old) = (toml_text(c.new), toml_text(c.old));
            assert!(
                line.contains(&format!("default {new} (was {old})")),
                "{line}"
            );
            let section = match c.version {
                "0.6.0" => &log[v6..v4],
                "0.4.0" => &log[v4..v3],
                "0.3.0" => &log[v3..v2],
                "0.2.0" => &log[v2..v1],
                _ => &log[v1..],
            };
            assert!(section.contains(line), "{}: under the wrong version", c.key);
        }
        assert!(log.contains("store migration 0009 writes"), "{log}");
    }

    #[test]
    fn the_patterns_end_at_the_value_so_zero_is_not_a_small_number() {
        let c = CHANGED_DEFAULTS
            .iter()
            .find(|c| c.key == "observe.stop_after_split")
            .unwrap();
        assert_eq!(
            c.old_patterns(),
            [
                "%\"stop_after_split\":0.0,%".to_string(),
                "%\"stop_after_split\":0.0}%".to_string()
            ]
        );
    }
}
