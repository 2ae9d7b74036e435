//! The manifest of one array: what each array index runs, written by `submit` and read by
//! `pfrac worker` (the nodes never open the store).

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// `format` of a manifest file.
pub const MANIFEST_FORMAT: &str = "pfrac-slurm-manifest";

/// What the tasks of one array run: written by `submit`, read by `pfrac worker`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format: String,
    pub version: u32,
    pub campaign: String,
    /// Where results and checkpoints go (absolute).
    pub results_dir: PathBuf,
    /// Wall seconds between checkpoints of a running task.
    pub checkpoint_every_seconds: f64,
    pub tasks: Vec<ManifestTask>,
}

/// One array index.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestTask {
    pub index: u32,
    pub key: String,
    pub label: String,
    /// The canonical scene exactly as hashed into `key`.
    pub scene_json: String,
}
