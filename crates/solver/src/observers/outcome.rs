//! The names of the classes (SPEC §7): [`Outcome`] and [`SplitKind`], held as enums everywhere
//! and written as their stable kebab-case strings only at the edges (result.json, the store, the
//! command line). The classifier decides them; the result record holds them.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// What a run became (SPEC §7). Stable kebab-case strings: result.json and the store's `outcome`
/// column hold [`Outcome::as_str`], which `Display` writes and `FromStr` reads. Ordered as listed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    Arrested,
    Straight,
    Oscillatory,
    TipSplit,
    Inconclusive,
}

impl Outcome {
    pub const ALL: [Outcome; 5] = [
        Outcome::Arrested,
        Outcome::Straight,
        Outcome::Oscillatory,
        Outcome::TipSplit,
        Outcome::Inconclusive,
    ];
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Arrested => "arrested",
            Outcome::Straight => "straight",
            Outcome::Oscillatory => "oscillatory",
            Outcome::TipSplit => "tip-split",
            Outcome::Inconclusive => "inconclusive",
        }
    }
    pub fn parse(s: &str) -> Option<Outcome> {
        Outcome::ALL.into_iter().find(|o| o.as_str() == s)
    }
}

/// How a tip split: from a straight crack or after oscillations (Fig. 4, Movies S1–S2). Stored and
/// written as [`SplitKind::as_str`], like [`Outcome`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SplitKind {
    Symmetric,
    Asymmetric,
}

impl SplitKind {
    pub fn as_str(self) -> &'static str {
        match self {
            SplitKind::Symmetric => "symmetric",
            SplitKind::Asymmetric => "asymmetric",
        }
    }
    pub fn parse(s: &str) -> Option<SplitKind> {
        match s {
            "symmetric" => Some(SplitKind::Symmetric),
            "asymmetric" => Some(SplitKind::Asymmetric),
            _ => None,
        }
    }
}

/// A string that is not one of an enum's names, and the names it could have been.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} `{got}` (one of {})", expected.join(", "))]
pub struct UnknownName {
    pub what: &'static str,
    pub got: String,
    pub expected: Vec<&'static str>,
}

impl fmt::Display for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Outcome {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Outcome::parse(s).ok_or_else(|| UnknownName {
            what: "outcome",
            got: s.to_string(),
            expected: Outcome::ALL.map(Outcome::as_str).to_vec(),
        })
    }
}

impl fmt::Display for SplitKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for SplitKind {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SplitKind::parse(s).ok_or_else(|| UnknownName {
            what: "split kind",
            got: s.to_string(),
            expected: vec![
                SplitKind::Symmetric.as_str(),
                SplitKind::Asymmetric.as_str(),
            ],
        })
    }
}
