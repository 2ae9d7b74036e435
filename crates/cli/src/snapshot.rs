//! Pictures of a run: snapshots of g(φ)e/e_c (Fig. 1a,b), log₁₀(g(φ)e/e_c) (Fig. 3a), φ, and the
//! nonlinear region r ≥ 0.5 (Fig. S1), each a PNG with axes in ξ (lab frame) and a colour bar; and
//! a movie in the co-moving frame (the treadmill keeps the tip at the box centre, as in the
//! paper's Supplemental Movies): PNG frames plus an animated GIF. Both are observers of the solver,
//! passed to `pfrac run` as extras on request.

use crate::font::ensure_font;
use pfrac_solver::observers::ell::{cell_maps, CellMaps};
use pfrac_solver::observers::observe::{Observer, ObserverError, Schedule, TipSample, View};
use pfrac_solver::RunResult;
use plotters::element::BitMapElement;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// What a picture shows. Stable names, as `--movie-field` takes them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// g(φ) e(H)/e_c, the stored strain energy over the threshold, 0 to 2.
    Energy,
    /// log₁₀ of it, −3 to 1.
    LogEnergy,
    /// The phase field, 0 (broken) to 1.
    Phi,
    /// Intact material with r ≥ 0.5 (and 0.3 ≤ r < 0.5), broken material apart.
    Nonlinear,
    /// J = det F at the cell centre, 0 to 1.5: where cells are crushed or inverted.
    Jacobian,
}

impl Field {
    pub const ALL: [Field; 5] = [
        Field::Energy,
        Field::LogEnergy,
        Field::Phi,
        Field::Nonlinear,
        Field::Jacobian,
    ];
    pub fn as_str(self) -> &'static str {
        match self {
            Field::Energy => "e",
            Field::LogEnergy => "log-e",
            Field::Phi => "phi",
            Field::Nonlinear => "r",
            Field::Jacobian => "j",
        }
    }
    pub fn parse(s: &str) -> Option<Field> {
        Field::ALL.into_iter().find(|f| f.as_str() == s)
    }
    fn label(self) -> &'static str {
        match self {
            Field::Energy => "g(φ) e / e_c",
            Field::LogEnergy => "log₁₀(g(φ) e / e_c)",
            Field::Phi => "φ",
            Field::Nonlinear => "r = |∂e_nl/∂H| / |∂e_le/∂H|",
            Field::Jacobian => "J = det F (cell centre)",
        }
    }
    fn range(self) -> (f64, f64) {
        match self {
            Field::Energy => (0.0, 2.0),
            Field::LogEnergy => (-3.0, 1.0),
            Field::Phi => (0.0, 1.0),
            Field::Nonlinear => (0.0, 1.0),
            Field::Jacobian => (0.0, 1.5),
        }
    }
}

/// Viridis (plotters' colormap) at t in [0, 1], clamped; a non-finite t is its low end.
fn viridis(t: f64) -> RGBColor {
    ViridisRGB.get_color(if t.is_finite() { t } else { 0.0 })
}

const BROKEN: RGBColor = RGBColor(40, 40, 40);
const R_HIGH: RGBColor = RGBColor(215, 25, 28);
const R_MID: RGBColor = RGBColor(253, 174, 97);
const R_LOW: RGBColor = RGBColor(225, 225, 225);

fn colour(field: Field, maps: &CellMaps, id: usize) -> RGBColor {
    let (lo, hi) = field.range();
    let scale = |v: f64| viridis((v - lo) / (hi - lo));
    match field {
        Field::Energy => scale(maps.e_over_ec[id]),
        Field::LogEnergy => scale(maps.e_over_ec[id].max(1e-12).log10()),
        Field::Phi => scale(maps.phi[id]),
        Field::Jacobian => scale(maps.j[id]),
        Field::Nonlinear => {
            let r = maps.r[id];
            if !r.is_finite() {
                BROKEN
            } else if r >= 0.5 {
                R_HIGH
            } else if r >= 0.3 {
                R_MID
            } else {
                R_LOW
            }
        }
    }
}

/// What a picture needs besides the maps.
#[derive(Clone, Copy)]
pub struct Frame<'a> {
    pub maps: &'a CellMaps,
    /// Lab-frame x of the left edge, ξ.
    pub x0: f64,
    pub lx: f64,
    pub ly: f64,
    pub t: f64,
    pub x_tip: f64,
    pub v: f64,
    /// The part drawn, (x from, x to, y from, y to) in the lab frame; `None` draws the box.
    pub window: Option<(f64, f64, f64, f64)>,
}

/// The tip close-up of the snapshots, in ξ: from this far behind the tip to this far ahead, and
/// this far either side of it (about the field of view of the paper's Figs. 1a,b and 3a).
const TIP_WINDOW: (f64, f64, f64) = (90.0, 30.0, 30.0);

impl Frame<'_> {
    /// The frame cut to the window around the tip (clipped to the box); `None` if no tip.
    fn tip_window(&self, y_tip: f64) -> Option<Self> {
        if !self.x_tip.is_finite() || !y_tip.is_finite() {
            return None;
        }
        let (back, ahead, side) = TIP_WINDOW;
        let (bx0, bx1) = (self.x0, self.x0 + self.lx);
        let (by0, by1) = (-0.5 * self.ly, 0.5 * self.ly);
        let w = (
            (self.x_tip - back).max(bx0),
            (self.x_tip + ahead).min(bx1),
            (y_tip - side).max(by0),
            (y_tip + side).min(by1),
        );
        let inside = w.1 - w.0 < self.lx || w.3 - w.2 < self.ly;
        inside.then_some(Frame {
            window: Some(w),
            ..*self
        })
    }
}

/// A picture's error as an observer's, for `map_err`.
fn drawing(path: &Path) -> impl FnOnce(String) -> ObserverError + '_ {
    move |why| ObserverError::Render {
        path: path.to_path_buf(),
        why,
    }
}

fn draw_err<E: std::fmt::Display>(e: E) -> String {
    format!("drawing: {e}")
}

/// Renders one field of a frame to a PNG.
pub fn render(field: Field, fr: &Frame<'_>, path: &Path) -> Result<(), String> {
    ensure_font();
    let (x0, x1, y0, y1) = fr
        .window
        .unwrap_or((fr.x0, fr.x0 + fr.lx, -0.5 * fr.ly, 0.5 * fr.ly));
    let aspect = (y1 - y0) / (x1 - x0);
    let pw = (900.0f64).min(650.0 / aspect).round();
    let ph = (pw * aspect).round().max(60.0);
    let (w, h) = ((pw + 230.0) as u32, (ph + 110.0) as u32);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let (left, right) = root.split_horizontally(w - 120);
    let title = format!(
        "{}   t = {:.1} ξ/c_s,  x_tip = {:.1} ξ,  v = {:.3} c_s",
        field.label(),
        fr.t,
        fr.x_tip,
        fr.v
    );
    let mut chart = ChartBuilder::on(&left)
        .caption(title, ("sans-serif", 17))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x / ξ")
        .y_desc("y / ξ")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(draw_err)?;
    let (pw, ph) = chart.plotting_area().dim_in_pixel();
    let m = fr.maps;
    let mut buf = vec![0u8; (pw * ph * 3) as usize];
    // The cell under each pixel centre: the pixels are square in ξ, so graded rows are
    // resampled, each pixel row taking the cell row its centre lies in.
    let (cw, chh) = (fr.lx / m.cells_x as f64, fr.ly / m.cells_y as f64);
    for py in 0..ph {
        let y = y1 - (py as f64 + 0.5) * (y1 - y0) / ph as f64;
        let r = match &m.rows_y {
            None => (((y + 0.5 * fr.ly) / chh).floor().max(0.0) as usize).min(m.cells_y - 1),
            Some(ys) => ys
                .partition_point(|&v| v <= y)
                .saturating_sub(1)
                .min(m.cells_y - 1),
        };
        for px in 0..pw {
            let x = x0 + (px as f64 + 0.5) * (x1 - x0) / pw as f64;
            let c = (((x - fr.x0) / cw).floor().max(0.0) as usize).min(m.cells_x - 1);
            let col = colour(field, m, c * m.cells_y + r);
            let k = ((py * pw + px) * 3) as usize;
            buf[k] = col.0;
            buf[k + 1] = col.1;
            buf[k + 2] = col.2;
        }
    }
    let img = BitMapElement::with_owned_buffer((x0, y1), (pw, ph), buf)
        .ok_or_else(|| "bitmap size".to_string())?;
    chart.draw_series(std::iter::once(img)).map_err(draw_err)?;
    colour_bar(field, &right)?;
    root.present().map_err(draw_err)?;
    Ok(())
}

fn colour_bar<DB: DrawingBackend>(
    field: Field,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    match field {
        Field::Nonlinear => {
            let items = [
                (R_HIGH, "r ≥ 0.5"),
                (R_MID, "0.3 ≤ r < 0.5"),
                (R_LOW, "r < 0.3"),
                (BROKEN, "φ < ½"),
            ];
            for (k, (c, label)) in items.iter().enumerate() {
                let y = 60 + 28 * k as i32;
                area.draw(&Rectangle::new([(4, y), (22, y + 18)], c.filled()))
                    .map_err(draw_err)?;
                area.draw(&Text::new(*label, (26, y + 2), ("sans-serif", 13)))
                    .map_err(draw_err)?;
            }
            Ok(())
        }
        Field::Energy | Field::LogEnergy | Field::Phi | Field::Jacobian => {
            let (lo, hi) = field.range();
            let mut bar = ChartBuilder::on(area)
                .margin_top(45)
                .margin_bottom(52)
                .margin_left(8)
                .margin_right(8)
                .set_label_area_size(LabelAreaPosition::Right, 45)
                .build_cartesian_2d(0.0..1.0, lo..hi)
                .map_err(draw_err)?;
            bar.configure_mesh()
                .disable_mesh()
                .disable_x_axis()
                .y_labels(6)
                .label_style(("sans-serif", 13))
                .draw()
                .map_err(draw_err)?;
            let n = 200;
            bar.draw_series((0..n).map(|k| {
                let a = lo + (hi - lo) * k as f64 / n as f64;
                let b = lo + (hi - lo) * (k + 1) as f64 / n as f64;
                Rectangle::new(
                    [(0.0, a), (1.0, b)],
                    viridis((k as f64 + 0.5) / n as f64).filled(),
                )
            }))
            .map_err(draw_err)?;
            Ok(())
        }
    }
}

fn frame_of<'a>(view: &View<'_>, maps: &'a CellMaps) -> Frame<'a> {
    let st = view.state;
    let last = view.tips.last();
    Frame {
        maps,
        x0: st.lab_x(0.0),
        lx: st.grid.lx(),
        ly: st.grid.ly(),
        t: st.t,
        x_tip: last.map(|s| s.x_tip).unwrap_or(f64::NAN),
        v: last.map(|s| s.v).unwrap_or(f64::NAN),
        window: None,
    }
}

fn maps_of(view: &View<'_>) -> CellMaps {
    let mut m = cell_maps(view.scene.law(), view.scene.e_c, view.state);
    // Stored energy: the broken band holds none of its (large) e(H).
    for (e, phi) in m.e_over_ec.iter_mut().zip(&m.phi) {
        *e *= pfrac_solver::model::phasefield::g(phi.clamp(0.0, 1.0));
    }
    m
}

/// Snapshots of every field every `every` (ξ/c_s) and at the end, in `dir`:
/// `{field}_{k:04}.png` and `{field}_final.png`, each with a close-up of the tip
/// (`{field}_tip_{k:04}.png`, [`TIP_WINDOW`]) where the box is larger than that. The count k
/// goes into the checkpoint, as the movie's does, so a resumed run numbers on instead of
/// overwriting the snapshots taken before it was killed.
pub struct SnapshotObserver {
    every: f64,
    dir: PathBuf,
    count: usize,
}

impl SnapshotObserver {
    pub fn new(every: f64, dir: PathBuf) -> Self {
        SnapshotObserver {
            every,
            dir,
            count: 0,
        }
    }
    fn shoot(&mut self, view: &View<'_>, tag: &str) -> Result<(), ObserverError> {
        std::fs::create_dir_all(&self.dir).map_err(ObserverError::io(&self.dir))?;
        let maps = maps_of(view);
        let fr = frame_of(view, &maps);
        let close = fr.tip_window(view.tips.last().map_or(f64::NAN, |s| s.y_tip));
        for f in Field::ALL {
            let p = self.dir.join(format!("{}_{tag}.png", f.as_str()));
            render(f, &fr, &p).map_err(drawing(&p))?;
            if let Some(c) = &close {
                let p = self.dir.join(format!("{}_tip_{tag}.png", f.as_str()));
                render(f, c, &p).map_err(drawing(&p))?;
            }
        }
        Ok(())
    }
}

impl Observer for SnapshotObserver {
    fn name(&self) -> &'static str {
        "snapshot"
    }
    fn schedule(&self) -> Schedule {
        Schedule::Time(self.every)
    }
    fn observe(&mut self, view: &View<'_>) -> Result<(), ObserverError> {
        let tag = format!("{:04}", self.count);
        self.count += 1;
        self.shoot(view, &tag)
    }
    fn save(&self, w: &mut pfrac_solver::checkpoint::Writer) {
        w.u64(self.count as u64);
    }
    fn load(
        &mut self,
        r: &mut pfrac_solver::checkpoint::Reader<'_>,
    ) -> Result<(), pfrac_solver::checkpoint::CheckpointError> {
        // A checkpoint written before the count was saved holds nothing here (its seal has
        // already been checked): such a run numbers from 0 again, as it did then, rather than
        // being thrown away.
        if let Ok(count) = r.u64() {
            self.count = count as usize;
        }
        Ok(())
    }
    fn finish(&mut self, view: &View<'_>, _r: &mut RunResult) -> Result<(), ObserverError> {
        self.shoot(view, "final")?;
        let p = self.dir.join("trace.png");
        crate::snapshot::trace_plot(view.tips, &p).map_err(drawing(&p))
    }
}

/// v(d)/c_s (Fig. 1c) and y_tip(x_tip) of a run, one PNG.
pub fn trace_plot(tips: &[TipSample], path: &Path) -> Result<(), String> {
    ensure_font();
    let curve = pfrac_solver::observers::analysis::velocity_curve(tips);
    let path_xy: Vec<(f64, f64)> = tips
        .iter()
        .filter(|s| s.x_tip.is_finite())
        .map(|s| (s.x_tip, s.y_tip))
        .collect();
    if curve.len() < 2 {
        return Ok(());
    }
    let root = BitMapBackend::new(path, (900, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let (top, bottom) = root.split_vertically(350);
    let d_max = curve.iter().map(|p| p.0).fold(1.0, f64::max);
    // Up to c_s, or past it where the crack outruns c_s (SVK's shear speed stiffens under
    // tension: its cracks reach 1.0–1.05 c_s, which a fixed 0..1 axis cut off).
    // The fold starts at 1, so this is 1 unless the crack went faster (then the next 0.05 up).
    let v_top = (curve.iter().map(|p| p.1).fold(1.0, f64::max) * 20.0).ceil() / 20.0;
    let mut c = ChartBuilder::on(&top)
        .caption("v(d) / c_s", ("sans-serif", 17))
        .margin(12)
        .x_label_area_size(38)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..d_max, 0.0..v_top)
        .map_err(draw_err)?;
    c.configure_mesh()
        .x_desc("d / ξ")
        .y_desc("v / c_s")
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(draw_err)?;
    c.draw_series(LineSeries::new(curve, &BLUE))
        .map_err(draw_err)?;
    let (xa, xb) = (
        path_xy[0].0,
        path_xy[path_xy.len() - 1].0.max(path_xy[0].0 + 1.0),
    );
    let ymax = path_xy.iter().map(|p| p.1.abs()).fold(1.0, f64::max) * 1.2;
    let mut c = ChartBuilder::on(&bottom)
        .caption("crack path y_tip(x_tip)", ("sans-serif", 17))
        .margin(12)
        .x_label_area_size(38)
        .y_label_area_size(50)
        .build_cartesian_2d(xa..xb, -ymax..ymax)
        .map_err(draw_err)?;
    c.configure_mesh()
        .x_desc("x_tip / ξ")
        .y_desc("y_tip / ξ")
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(draw_err)?;
    c.draw_series(LineSeries::new(path_xy, &RED))
        .map_err(draw_err)?;
    root.present().map_err(draw_err)?;
    Ok(())
}

/// A movie of one field in the co-moving frame: a PNG frame every `every` (ξ/c_s) in
/// `dir/frame_{k:05}.png`, k counting from 0, and at the end `dir/movie.gif` from them (10 frames
/// per second). The count goes into the checkpoint, so a resumed run numbers on from where the
/// checkpoint was taken and its GIF holds the whole run.
pub struct MovieObserver {
    every: f64,
    field: Field,
    dir: PathBuf,
    frames: u64,
}

impl MovieObserver {
    pub fn new(every: f64, field: Field, dir: PathBuf) -> Self {
        MovieObserver {
            every,
            field,
            dir,
            frames: 0,
        }
    }
    fn frame_path(&self, k: u64) -> PathBuf {
        self.dir.join(format!("frame_{k:05}.png"))
    }
}

impl Observer for MovieObserver {
    fn name(&self) -> &'static str {
        "movie"
    }
    fn schedule(&self) -> Schedule {
        Schedule::Time(self.every)
    }
    fn observe(&mut self, view: &View<'_>) -> Result<(), ObserverError> {
        std::fs::create_dir_all(&self.dir).map_err(ObserverError::io(&self.dir))?;
        let maps = maps_of(view);
        let p = self.frame_path(self.frames);
        render(self.field, &frame_of(view, &maps), &p).map_err(drawing(&p))?;
        self.frames += 1;
        Ok(())
    }
    fn save(&self, w: &mut pfrac_solver::checkpoint::Writer) {
        w.u64(self.frames);
    }
    fn load(
        &mut self,
        r: &mut pfrac_solver::checkpoint::Reader<'_>,
    ) -> Result<(), pfrac_solver::checkpoint::CheckpointError> {
        self.frames = r.u64()?;
        Ok(())
    }
    fn finish(&mut self, _view: &View<'_>, _r: &mut RunResult) -> Result<(), ObserverError> {
        if self.frames == 0 {
            return Ok(());
        }
        let frames: Vec<PathBuf> = (0..self.frames).map(|k| self.frame_path(k)).collect();
        let p = self.dir.join("movie.gif");
        write_gif(&frames, &p, 1).map_err(drawing(&p))
    }
}

/// The `frame_K.png` files of a movie directory with their K, in the order of K.
pub fn movie_frames(dir: &Path) -> Vec<(u64, PathBuf)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut frames: Vec<(u64, PathBuf)> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter_map(|p| {
            let k = p
                .file_name()?
                .to_str()?
                .strip_prefix("frame_")?
                .strip_suffix(".png")?
                .parse()
                .ok()?;
            Some((k, p))
        })
        .collect();
    frames.sort();
    frames
}

/// Assembles PNG frames (all of one size) into an animated GIF with one palette for the whole
/// movie (learnt from a sample of the frames) and, after the first frame, only the rectangle that
/// changed, its unchanged pixels transparent: small where little changes between frames (φ);
/// the e field's waves change nearly every pixel, and there it saves ~13% (78 against 90 MB for a
/// 150² movie of 301 frames). `shrink` > 1 scales every frame down by that factor.
pub fn write_gif(frames: &[PathBuf], out: &Path, shrink: u32) -> Result<(), String> {
    use gif::{DisposalMethod, Encoder, Frame as GifFrame, Repeat};
    const TRANSPARENT: u8 = 255;
    let load = |p: &PathBuf| -> Result<image::RgbaImage, String> {
        let img = image::open(p)
            .map_err(|e| format!("{}: {e}", p.display()))?
            .to_rgba8();
        Ok(if shrink > 1 {
            let (w, h) = img.dimensions();
            image::imageops::resize(
                &img,
                (w / shrink).max(1),
                (h / shrink).max(1),
                image::imageops::FilterType::Triangle,
            )
        } else {
            img
        })
    };
    let Some(first) = frames.first() else {
        return Err(format!("{}: no frames to assemble", out.display()));
    };
    let (w, h) = load(first)?.dimensions();
    let (Ok(w16), Ok(h16)) = (u16::try_from(w), u16::try_from(h)) else {
        return Err(format!("{w} × {h}: too large for a GIF"));
    };
    // The palette: 255 colours (the last index is the transparent one), learnt from up to 16
    // frames spread over the movie.
    let step = frames.len().div_ceil(16).max(1);
    let mut sample = Vec::new();
    for p in frames.iter().step_by(step) {
        sample.extend_from_slice(load(p)?.as_raw());
    }
    let quant = color_quant::NeuQuant::new(10, 255, &sample);
    let mut palette = quant.color_map_rgb();
    palette.extend_from_slice(&[0, 0, 0]);
    let mut lookup = std::collections::HashMap::<[u8; 4], u8>::new();
    let mut index = |px: &[u8]| -> u8 {
        let key = [px[0], px[1], px[2], px[3]];
        *lookup
            .entry(key)
            .or_insert_with(|| quant.index_of(px) as u8)
    };
    let file = std::fs::File::create(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut enc = Encoder::new(std::io::BufWriter::new(file), w16, h16, &palette)
        .map_err(|e| e.to_string())?;
    enc.set_repeat(Repeat::Infinite)
        .map_err(|e| e.to_string())?;
    let mut prev: Vec<u8> = Vec::new();
    for p in frames {
        let img = load(p)?;
        if img.dimensions() != (w, h) {
            return Err(format!(
                "{}: {} × {}, the movie's frames are {w} × {h}",
                p.display(),
                img.width(),
                img.height()
            ));
        }
        let cur: Vec<u8> = img.as_raw().chunks_exact(4).map(&mut index).collect();
        // The rectangle that changed since the previous frame (all of the first).
        let (mut x0, mut y0, mut x1, mut y1) = (w as usize, h as usize, 0, 0);
        if prev.is_empty() {
            (x0, y0, x1, y1) = (0, 0, w as usize, h as usize);
        } else {
            for (k, (a, b)) in cur.iter().zip(&prev).enumerate() {
                if a != b {
                    let (x, y) = (k % w as usize, k / w as usize);
                    (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
                }
            }
            if x1 == 0 {
                // Nothing changed: one transparent pixel keeps the frame's time.
                (x0, y0, x1, y1) = (0, 0, 1, 1);
            }
        }
        let mut pixels = Vec::with_capacity((x1 - x0) * (y1 - y0));
        for y in y0..y1 {
            for x in x0..x1 {
                let k = y * w as usize + x;
                let same = !prev.is_empty() && prev[k] == cur[k];
                pixels.push(if same { TRANSPARENT } else { cur[k] });
            }
        }
        let mut f = GifFrame::from_indexed_pixels(
            (x1 - x0) as u16,
            (y1 - y0) as u16,
            pixels,
            (!prev.is_empty()).then_some(TRANSPARENT),
        );
        f.left = x0 as u16;
        f.top = y0 as u16;
        f.delay = 10;
        f.dispose = DisposalMethod::Keep;
        enc.write_frame(&f).map_err(|e| e.to_string())?;
        prev = cur;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_runs_from_purple_to_yellow_and_clamps() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(254, 232, 37));
        assert_eq!(viridis(-1.0), viridis(0.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        assert_eq!(viridis(7.0), viridis(1.0));
        let mid = viridis(0.5);
        assert!(
            mid.1 > mid.0 && mid.2 > mid.0,
            "teal in the middle: {mid:?}"
        );
    }

    #[test]
    fn field_names_round_trip() {
        for f in Field::ALL {
            assert_eq!(Field::parse(f.as_str()), Some(f));
        }
        assert_eq!(Field::parse("rubber"), None);
    }

    #[test]
    fn renders_a_small_frame_to_png() {
        let (cx, cy) = (40, 20);
        let n = cx * cy;
        let maps = CellMaps {
            cells_x: cx,
            cells_y: cy,
            e_over_ec: (0..n).map(|k| (k % cx) as f64 / cx as f64).collect(),
            r: (0..n)
                .map(|k| if k % 3 == 0 { f64::NAN } else { 0.6 })
                .collect(),
            phi: vec![1.0; n],
            j: vec![1.0; n],
            rows_y: None,
        };
        let fr = Frame {
            maps: &maps,
            x0: 5.0,
            lx: 10.0,
            ly: 5.0,
            t: 1.0,
            x_tip: 8.0,
            v: 0.5,
            window: None,
        };
        // A close-up inside the box draws too.
        let close = Frame {
            window: Some((6.0, 9.0, -1.0, 1.0)),
            ..fr
        };
        let p = std::env::temp_dir().join(format!("pfrac-close-{}.png", std::process::id()));
        render(Field::Phi, &close, &p).unwrap();
        assert!(image::open(&p).is_ok());
        std::fs::remove_file(&p).ok();
        let dir = std::env::temp_dir().join(format!("pfrac-snap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut frames = Vec::new();
        for f in Field::ALL {
            let p = dir.join(format!("{}.png", f.as_str()));
            render(f, &fr, &p).unwrap();
            let img = image::open(&p).unwrap();
            assert!(img.width() > 300 && img.height() > 100);
            frames.push(p);
        }
        // The same picture twice: the second GIF frame is a one-pixel transparent patch.
        frames.push(frames[0].clone());
        write_gif(&frames, &dir.join("m.gif"), 1).unwrap();
        // Decoded and composited, every GIF frame is its PNG up to the palette's rounding.
        use image::AnimationDecoder;
        let file = std::io::BufReader::new(std::fs::File::open(dir.join("m.gif")).unwrap());
        let decoded = image::codecs::gif::GifDecoder::new(file)
            .unwrap()
            .into_frames()
            .collect_frames()
            .unwrap();
        assert_eq!(decoded.len(), frames.len());
        for (d, p) in decoded.iter().zip(&frames) {
            let want = image::open(p).unwrap().to_rgba8();
            let got = d.buffer();
            assert_eq!(got.dimensions(), want.dimensions());
            let diff: u64 = got
                .as_raw()
                .iter()
                .zip(want.as_raw())
                .map(|(a, b)| a.abs_diff(*b) as u64)
                .sum();
            let mean = diff as f64 / want.as_raw().len() as f64;
            assert!(mean < 4.0, "{}: mean channel error {mean}", p.display());
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
