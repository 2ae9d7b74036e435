//! The run directory: `scene.toml` (the scene as run, every default filled in), `tip.csv` (the tip
//! log with a header) and `result.json`, each written to a temporary file and renamed into place.

use crate::observe::TipSample;
use crate::result::RunResult;
use crate::scene::Scene;
use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically (temporary file in the same folder, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// The tip log as CSV text.
pub fn tip_csv(tips: &[TipSample]) -> String {
    let mut s = String::with_capacity(tips.len() * 160 + 128);
    s.push_str(TipSample::CSV_HEADER);
    s.push('\n');
    for t in tips {
        s.push_str(&t.csv_row());
        s.push('\n');
    }
    s
}

/// Writes the three files of a run; `result.json` last, so its presence means the run is complete.
pub fn write_run_dir(
    dir: &Path,
    scene: &Scene,
    result: &RunResult,
    tips: &[TipSample],
) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    write_atomic(&dir.join("scene.toml"), scene.to_toml().as_bytes())?;
    write_atomic(&dir.join("tip.csv"), tip_csv(tips).as_bytes())?;
    let json = serde_json::to_string_pretty(result).expect("result serialises");
    write_atomic(&dir.join("result.json"), json.as_bytes())
}
