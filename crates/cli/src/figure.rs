//! What the store's figures (`diagram`, `wavelength`) share: their arguments, the output file's
//! format by its extension (.svg or .png), writing a figure to it with the embedded font, and axis
//! ranges.

use crate::campaign::{campaign_name, read_rows, DEFAULT_DB};
use crate::BadInput;
use clap::Args;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The arguments every figure of a stored campaign takes.
#[derive(Args)]
pub struct CampaignFigure {
    #[arg(long, default_value = DEFAULT_DB)]
    pub db: PathBuf,
    /// The campaign (a name or its file).
    #[arg(long)]
    pub campaign: String,
    /// Output file: .svg or .png.
    #[arg(long)]
    pub out: PathBuf,
}

impl CampaignFigure {
    /// The campaign's name and its rows, after checking the output file's extension.
    pub fn rows(&self) -> anyhow::Result<(String, Vec<pfrac_sweep::QueryRow>)> {
        let name = campaign_name(&self.campaign)?;
        check_out(&self.out)?;
        let rows = read_rows(&self.db, Some(&name))?;
        Ok((name, rows))
    }
}

pub type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A figure that can be drawn on any plotters backend.
pub trait Figure {
    /// Pixel size.
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>
    where
        DB::ErrorType: 'static;
}

/// Checks that `out` names a .svg or .png file (a user error otherwise).
pub fn check_out(out: &Path) -> anyhow::Result<()> {
    let ext = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("svg") | Some("png")) {
        return Err(BadInput(format!(
            "--out {}: expected a .svg or .png file",
            out.display()
        ))
        .into());
    }
    Ok(())
}

/// Draws `fig` into `out`, PNG or SVG by the extension.
pub fn write(fig: &impl Figure, out: &Path) -> anyhow::Result<()> {
    crate::font::ensure_font();
    let size = fig.size();
    let is_png = out
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if is_png {
        let root = BitMapBackend::new(out, size).into_drawing_area();
        fig.draw(&root)?;
        root.present()?;
    } else {
        let root = SVGBackend::new(out, size).into_drawing_area();
        fig.draw(&root)?;
        root.present()?;
    }
    Ok(())
}

/// The data range with a margin; a single value gets `pad` on each side. Never below 0.
pub fn padded(vals: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = vals
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 0.0 {
        ((lo - pad).max(0.0), hi + pad)
    } else {
        ((lo - 0.08 * span).max(0.0), hi + 0.08 * span)
    }
}
