//! The run directory: `scene.toml` (the scene as run, every default filled in), `tip.csv` (the tip
//! log with a header) and `result.json`, each written to a temporary file and renamed into place.

use crate::model::scene::Scene;
use crate::observers::observe::TipSample;
use crate::observers::result::RunResult;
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

/// Reads a tip log back from its CSV text (the inverse of [`tip_csv`]), with `csv` and serde:
/// columns are found by the header's names, so a log written before a column was added reads
/// with that column at zero ([`TipSample`]'s serde defaults); `t`, `x_tip`, `y_tip` and `v` must
/// be there. The writer stays [`tip_csv`]'s own: csv's serde writes floats in their shortest
/// form (`1e-13`) where a run's log holds Rust's (`0.0000000000001`), and every stored log and
/// the bit-identity checks compare those bytes.
pub fn parse_tip_csv(text: &str) -> Result<Vec<TipSample>, String> {
    if text.trim().is_empty() {
        return Err("an empty tip log".into());
    }
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let head = r.headers().map_err(|e| e.to_string())?.clone();
    for need in ["t", "x_tip", "y_tip", "v"] {
        if !head.iter().any(|h| h == need) {
            return Err(format!("the tip log has no `{need}` column"));
        }
    }
    r.deserialize::<TipSample>()
        .map(|row| {
            row.map_err(|e| {
                let line = e.position().map_or(0, |p| p.line());
                match e.kind() {
                    csv::ErrorKind::Deserialize { err, .. } => {
                        let name = err
                            .field()
                            .and_then(|i| head.get(i as usize))
                            .unwrap_or("a field");
                        format!("line {line}: `{name}` is not a number")
                    }
                    _ => format!("line {line}: {e}"),
                }
            })
        })
        .collect()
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

impl crate::observers::observe::Observer for TipStream {
    fn name(&self) -> &'static str {
        "tip-stream"
    }
    fn schedule(&self) -> crate::observers::observe::Schedule {
        crate::observers::observe::Schedule::Steps(self.every)
    }
    fn observe(
        &mut self,
        view: &crate::observers::observe::View<'_>,
    ) -> Result<(), crate::observers::observe::ObserverError> {
        use crate::observers::observe::ObserverError;
        if self.file.is_none() {
            let mut f = std::fs::File::create(&self.path).map_err(ObserverError::io(&self.path))?;
            writeln!(f, "{}", TipSample::CSV_HEADER).map_err(ObserverError::io(&self.path))?;
            self.file = Some(std::io::BufWriter::new(f));
        }
        let f = self.file.as_mut().expect("opened above");
        for s in &view.tips[self.written..] {
            writeln!(f, "{}", s.csv_row()).map_err(ObserverError::io(&self.path))?;
        }
        self.written = view.tips.len();
        f.flush().map_err(ObserverError::io(&self.path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tip_log_reads_back_as_written() {
        let tips: Vec<TipSample> = (0..5)
            .map(|k| TipSample {
                t: 0.1 * k as f64 + 1e-13,
                x_tip: if k == 4 {
                    f64::NAN
                } else {
                    30.0 + 0.77 * k as f64
                },
                y_tip: -0.125 * k as f64,
                v: 0.9,
                shift: 3 * k,
                total: 1.0 / 3.0,
                min_j: 0.87,
                healed: k,
                ..Default::default()
            })
            .collect();
        let back = parse_tip_csv(&tip_csv(&tips)).unwrap();
        assert_eq!(back.len(), tips.len());
        for (a, b) in tips.iter().zip(&back) {
            assert_eq!(a.csv_row(), b.csv_row(), "bit for bit, NaN included");
        }
        // An older log without the last columns reads with them at zero; a bad number is named.
        let old = "t,x_tip,y_tip,v\n1,2,3,0.5\n";
        let o = parse_tip_csv(old).unwrap();
        assert_eq!((o[0].x_tip, o[0].healed), (2.0, 0));
        let e = parse_tip_csv("t,x_tip,y_tip,v\n1,x,3,0.5\n").unwrap_err();
        assert!(e.contains("line 2") && e.contains("x_tip"), "{e}");
        assert!(parse_tip_csv("t,y_tip,v\n").is_err());
    }
}
