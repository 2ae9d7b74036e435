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

/// Streams the tip log to `tip.csv` while a run goes on, so a long run can be watched (and a
/// killed one leaves its trajectory); [`write_run_dir`] rewrites the file whole at the end.
pub struct TipStream {
    path: std::path::PathBuf,
    file: Option<std::io::BufWriter<std::fs::File>>,
    written: usize,
    every: u64,
}

impl TipStream {
    /// Appends new rows every `every` steps.
    pub fn new(path: &Path, every: u64) -> Self {
        TipStream {
            path: path.to_path_buf(),
            file: None,
            written: 0,
            every: every.max(1),
        }
    }
}

impl crate::observe::Observer for TipStream {
    fn name(&self) -> &'static str {
        "tip-stream"
    }
    fn schedule(&self) -> crate::observe::Schedule {
        crate::observe::Schedule::Steps(self.every)
    }
    fn observe(&mut self, view: &crate::observe::View<'_>) -> Result<(), String> {
        if self.file.is_none() {
            let mut f = std::fs::File::create(&self.path)
                .map_err(|e| format!("{}: {e}", self.path.display()))?;
            writeln!(f, "{}", TipSample::CSV_HEADER).map_err(|e| e.to_string())?;
            self.file = Some(std::io::BufWriter::new(f));
        }
        let f = self.file.as_mut().expect("opened above");
        for s in &view.tips[self.written..] {
            writeln!(f, "{}", s.csv_row()).map_err(|e| e.to_string())?;
        }
        self.written = view.tips.len();
        f.flush().map_err(|e| e.to_string())
    }
}
