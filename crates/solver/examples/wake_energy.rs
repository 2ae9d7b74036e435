//! Where the energy behind the tip sits: elastic and kinetic energy per unit length of crack,
//! column by column, binned by distance behind the tip, every `EVERY` time units (issue 8's
//! energy budget). Usage: `wake_energy EVERY BIN [--set key=value ...]`; the scene is built from
//! the sets alone (defaults elsewhere). Prints one block per look, each bin as a fraction of
//! W (the energy per unit length of the pre-strained strip); then the kinetic energy of the
//! grid-scale part of the velocity, and the elastic and kinetic energy inside the broken band
//! (nodes and cells with φ < ½), where the mass floor makes waves slower than c_s. With
//! `WAKE_DUMP=PATH` each look also writes the node velocities, φ and displacements to `PATH.T` (from t ≥
//! `WAKE_DUMP_FROM`, default 0). With `WAKE_SPECTRUM=STEP` each look prints the strongest
//! wavelengths along x of v_x and v_y, 5–70 ξ behind and ahead of the tip (every STEP-th row).
//! With `WAKE_COLS=PATH` each look appends t, the shift and every column's mean v_y over the upper
//! half-strip to PATH.
//! With `PRESCRIBE_V=v` the crack is not free: φ is frozen (`freeze_phi`) and set before every
//! step to a band of broken material whose tip moves at v (after a ramp of `PRESCRIBE_RAMP` time
//! units, default 20) from the seed's tip along y = `seed_offset`: φ = 0 within `PRESCRIBE_CORE` ξ
//! (default 0.5) of that half-line, and outside it the 1D profile of a band at rest, dφ/ds =
//! √(1 − g(φ))/ξ. Such a crack takes whatever reaches it; its wake says what the strip keeps behind
//! a tip that moves smoothly, set against a free tip at the same v (issue 8).
use pfrac_solver::model::material::Material;
use pfrac_solver::model::phasefield::{g, BandProfile};
use pfrac_solver::observers::observe::{Observer, ObserverError, Schedule, View};
use pfrac_solver::simulation::{Control, Simulation};
use pfrac_solver::Mat2;
use pfrac_solver::{run, RunOptions, RunResult, Scene, Setup};

struct Wake {
    every: f64,
    bin: f64,
}

fn column_energy<M: Material>(m: &M, v: &View<'_>) -> Vec<[f64; 5]> {
    let s = v.state;
    let gr = s.grid;
    let h = gr.h;
    (0..gr.nx)
        .map(|i| {
            // Kinetic energy, and the part of it in the grid-scale velocity (v minus the mean of
            // its 3 × 3 neighbourhood), reported in the third column.
            let (mut kin, mut rough, mut kin_band) = (0.0, 0.0, 0.0);
            let vel = |i: usize, j: usize| {
                let a = gr.idx(i, j);
                (s.f.px[a] / s.f.mass[a], s.f.py[a] / s.f.mass[a])
            };
            for j in 0..gr.ny {
                let a = gr.idx(i, j);
                let k = 0.5 * (s.f.px[a].powi(2) + s.f.py[a].powi(2)) / s.f.mass[a];
                kin += k;
                if s.f.phi[a] < 0.5 {
                    kin_band += k;
                }
                if i > 0 && i + 1 < gr.nx && j > 0 && j + 1 < gr.ny {
                    let (mut mx, mut my) = (0.0, 0.0);
                    for di in 0..3 {
                        for dj in 0..3 {
                            let (x, y) = vel(i + di - 1, j + dj - 1);
                            mx += x / 9.0;
                            my += y / 9.0;
                        }
                    }
                    let (x, y) = vel(i, j);
                    rough += 0.5 * s.f.mass[a] * ((x - mx).powi(2) + (y - my).powi(2));
                }
            }
            let (mut el, mut el_band) = (0.0, 0.0);
            if i + 1 < gr.nx {
                for j in 0..gr.ny - 1 {
                    let c = [
                        gr.idx(i, j),
                        gr.idx(i + 1, j),
                        gr.idx(i, j + 1),
                        gr.idx(i + 1, j + 1),
                    ];
                    let dx = |f: &[f64]| 0.5 * ((f[c[1]] - f[c[0]]) + (f[c[3]] - f[c[2]])) / h;
                    let dy = |f: &[f64]| 0.5 * ((f[c[2]] - f[c[0]]) + (f[c[3]] - f[c[1]])) / h;
                    let hm = Mat2::new(dx(&s.f.ux), dy(&s.f.ux), dx(&s.f.uy), dy(&s.f.uy));
                    let phi = 0.25 * c.iter().map(|&k| s.f.phi[k]).sum::<f64>();
                    let e = g(phi.clamp(0.0, 1.0)) * m.energy(hm) * h * h;
                    el += e;
                    if phi < 0.5 {
                        el_band += e;
                    }
                }
            }
            [el, kin, rough, el_band, kin_band].map(|x| x / h)
        })
        .collect()
}

/// The node rows of the upper half-strip kept 1 ξ clear of the crack line and of the grip, where
/// the wake's spectra are taken.
fn upper_rows(gr: pfrac_solver::numerics::grid::Grid) -> impl Iterator<Item = usize> {
    (0..gr.ny).filter(move |&j| {
        let y = gr.y(j);
        y > 1.0 && y < 0.5 * gr.ly() - 1.0
    })
}

/// The wavelengths (ξ) that carry the most power along x of the node velocities v_x and v_y over
/// `lo..hi` ξ from the tip (every `step`-th node row of the upper half-strip, 1 ξ clear of the
/// crack line and the grip; each row's mean removed, a Hann window, a plain DFT at λ = L/m), each
/// with its share of the power: the treadmill's stripes show as one sharp line in v_x.
fn spectrum(v: &View<'_>, x_tip: f64, lo: f64, hi: f64, step: usize) -> [Vec<(f64, f64)>; 2] {
    let s = v.state;
    let gr = s.grid;
    let cols: Vec<usize> = (0..gr.nx)
        .filter(|&i| (lo..=hi).contains(&(gr.x(i) - x_tip)))
        .collect();
    let n = cols.len();
    let len = (n.max(2) - 1) as f64 * gr.h;
    let mut power = [vec![0.0; n / 2 + 1], vec![0.0; n / 2 + 1]];
    let hann: Vec<f64> = (0..n)
        .map(|k| 0.5 - 0.5 * (std::f64::consts::TAU * k as f64 / (n.max(2) - 1) as f64).cos())
        .collect();
    for j in upper_rows(gr).filter(|j| j % step.max(1) == 0) {
        for (c, pw) in power.iter_mut().enumerate() {
            let vel: Vec<f64> = cols
                .iter()
                .map(|&i| {
                    let a = gr.idx(i, j);
                    [s.f.px[a], s.f.py[a]][c] / s.f.mass[a]
                })
                .collect();
            let mean = vel.iter().sum::<f64>() / n as f64;
            for (m, p) in pw.iter_mut().enumerate().skip(1) {
                let k = std::f64::consts::TAU * m as f64 / len;
                let (mut re, mut im) = (0.0, 0.0);
                for (q, (&i, &u)) in cols.iter().zip(&vel).enumerate() {
                    let w = (u - mean) * hann[q];
                    let ph = k * gr.x(i);
                    re += w * ph.cos();
                    im -= w * ph.sin();
                }
                *p += re * re + im * im;
            }
        }
    }
    power.map(|pw| {
        let total: f64 = pw.iter().sum();
        let mut lines: Vec<(f64, f64)> = pw
            .iter()
            .enumerate()
            .skip(1)
            .map(|(m, &p)| (len / m as f64, 100.0 * p / total.max(f64::MIN_POSITIVE)))
            .collect();
        lines.sort_by(|a, b| b.1.total_cmp(&a.1));
        lines.truncate(5);
        lines
    })
}

impl Observer for Wake {
    fn name(&self) -> &'static str {
        "wake"
    }
    fn schedule(&self) -> Schedule {
        Schedule::Time(self.every)
    }
    fn observe(&mut self, v: &View<'_>) -> Result<(), ObserverError> {
        let Some(tip) = v.tips.last() else {
            return Ok(());
        };
        let s = v.state;
        let gr = s.grid;
        let cols = pfrac_solver::with_material!(v.scene.law(), |m| column_energy(&m, v));
        let w = pfrac_solver::with_material!(v.scene.law(), |m| {
            gr.ly() * m.energy(Mat2::new(0.0, 0.0, 0.0, v.setup.eps0))
        });
        let x_tip = tip.x_tip - s.shift as f64 * gr.h;
        let nb = (x_tip / self.bin).ceil() as usize + 2;
        let mut bins = vec![([0.0; 5], 0usize); nb];
        for (i, col) in cols.iter().enumerate() {
            let back = x_tip - gr.x(i);
            let b = ((back / self.bin).floor() + 1.0).max(0.0) as usize;
            if b < nb {
                for (sum, x) in bins[b].0.iter_mut().zip(col) {
                    *sum += x;
                }
                bins[b].1 += 1;
            }
        }
        println!(
            "t = {:.1} x_tip = {:.1} v = {:.3} W = {:.4}  (bins of {} ξ behind the tip: elastic/W kinetic/W grid-scale kinetic/W, band elastic/W band kinetic/W)",
            s.t, tip.x_tip, tip.v, w, self.bin
        );
        for (b, (sums, n)) in bins.iter().enumerate() {
            if *n == 0 {
                continue;
            }
            let nf = *n as f64;
            let f = sums.map(|x| x / nf / w);
            let lo = (b as f64 - 1.0) * self.bin;
            println!(
                "  {:>7.1}..{:>7.1}  {:.3} {:.3} {:.4} {:.4} {:.4}",
                lo,
                lo + self.bin,
                f[0],
                f[1],
                f[2],
                f[3],
                f[4]
            );
        }
        if let Ok(step) = std::env::var("WAKE_SPECTRUM") {
            let step = step.parse().unwrap_or(4);
            for (name, lo, hi) in [("behind", -70.0, -5.0), ("ahead", 5.0, 70.0)] {
                let [vx, vy] = spectrum(v, x_tip, lo, hi, step);
                let show = |l: &[(f64, f64)]| {
                    l.iter()
                        .map(|(lam, p)| format!("{lam:.3} ξ {p:.1}%"))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                println!(
                    "  spectrum {name} 5–70 ξ: v_x {}; v_y {}",
                    show(&vx),
                    show(&vy)
                );
            }
        }
        if let Ok(path) = std::env::var("WAKE_COLS") {
            // One line per look: t, the treadmill shift, then the mean v_y of the upper half-strip
            // (1 ξ clear of the crack line and the grip) of every node column, for ω–k spectra.
            use std::io::Write;
            let mut f = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&path)
                .map_err(ObserverError::io(path.as_ref()))?;
            let mut line = format!("{},{}", s.t, s.shift);
            let rows: Vec<usize> = upper_rows(gr).collect();
            for i in 0..gr.nx {
                let sum: f64 = rows
                    .iter()
                    .map(|&j| {
                        let a = gr.idx(i, j);
                        s.f.py[a] / s.f.mass[a]
                    })
                    .sum();
                line.push_str(&format!(",{}", sum / rows.len().max(1) as f64));
            }
            writeln!(f, "{line}").map_err(ObserverError::io(path.as_ref()))?;
        }
        let dump_from = std::env::var("WAKE_DUMP_FROM")
            .ok()
            .and_then(|t| t.parse::<f64>().ok())
            .unwrap_or(0.0);
        if let (Ok(path), true) = (std::env::var("WAKE_DUMP"), s.t >= dump_from) {
            use std::io::Write;
            let mut f = std::fs::File::create(format!("{path}.{:.1}", s.t)).unwrap();
            writeln!(f, "x_rel,y,vx,vy,phi,ux,uy").unwrap();
            for j in 0..gr.ny {
                for i in 0..gr.nx {
                    let a = gr.idx(i, j);
                    let m = s.f.mass[a];
                    writeln!(
                        f,
                        "{},{},{},{},{},{},{}",
                        gr.x(i) - x_tip,
                        gr.y(j),
                        s.f.px[a] / m,
                        s.f.py[a] / m,
                        s.f.phi[a],
                        s.f.ux[a],
                        s.f.uy[a]
                    )
                    .unwrap();
                }
            }
        }
        Ok(())
    }
}

fn env_f64(key: &str, default: f64) -> f64 {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The scene's crack with its phase field prescribed (`PRESCRIBE_V`, above), to t_end.
fn prescribed(mut scene: Scene, v: f64, wake: Box<dyn Observer>) -> RunResult {
    scene.freeze_phi = true;
    scene.validate().expect("scene");
    let setup = Setup::new(&scene).expect("setup");
    let (core, ramp) = (
        env_f64("PRESCRIBE_CORE", 0.5),
        env_f64("PRESCRIBE_RAMP", 20.0),
    );
    let band = BandProfile::new();
    let x0 = scene.seed_length * scene.lx;
    let yc = scene.seed_offset;
    pfrac_solver::with_material!(scene.law(), |m| {
        let mut sim = Simulation::new(m, scene.clone(), setup.clone(), vec![wake]);
        loop {
            let t = sim.state.t;
            let xp = x0
                + if t < ramp {
                    0.5 * v * t * t / ramp
                } else {
                    v * (t - 0.5 * ramp)
                };
            let st = &mut sim.state;
            let gr = st.grid;
            let xg = xp - st.shift as f64 * gr.h;
            for j in 0..gr.ny {
                let dy = gr.y(j) - yc;
                for i in 0..gr.nx {
                    let dx = gr.x(i) - xg;
                    let d = if dx < 0.0 { dy.abs() } else { dx.hypot(dy) };
                    // BandProfile::at is even in its argument: inside the core φ is 0.
                    st.f.phi[gr.idx(i, j)] = band.at((d - core).max(0.0));
                }
            }
            if sim.step() == Control::Stop {
                break;
            }
        }
        sim.finish().result
    })
}

fn main() {
    let mut args = std::env::args().skip(1);
    let every: f64 = args.next().expect("EVERY").parse().expect("EVERY");
    let bin: f64 = args.next().expect("BIN").parse().expect("BIN");
    let sets: Vec<String> = args.filter(|a| a != "--set").collect();
    let scene = Scene::from_toml_with_sets("", &sets).expect("scene");
    let wake = Box::new(Wake { every, bin });
    let result = match std::env::var("PRESCRIBE_V").map(|v| v.parse::<f64>()) {
        Ok(Ok(v)) => prescribed(scene, v, wake),
        _ => {
            run(&scene, RunOptions::default(), vec![wake])
                .expect("run")
                .result
        }
    };
    println!("{}", serde_json::to_string(&result).unwrap());
}
