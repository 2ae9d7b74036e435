//! `pfrac bench`: cell updates per second of the real stepping loop on a running crack, one JSON
//! line per material and thread count, with the machine's STREAM-triad bandwidth measured in the
//! same run for the bound (80 bytes per cell step: one pass reading and writing 5 f64 fields).

use crate::BadInput;
use clap::Args;
use pfrac_solver::model::material::MaterialKind;
use pfrac_solver::simulation::{Control, Simulation};
use pfrac_solver::{Scene, Setup};
use rayon::prelude::*;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Args)]
pub struct BenchArgs {
    /// Materials to measure (repeatable); all four by default.
    #[arg(long = "material")]
    materials: Vec<String>,
    /// Thread counts to measure (repeatable); 1 and 2 by default.
    #[arg(long = "threads")]
    threads: Vec<usize>,
    /// Nodes along x.
    #[arg(long, default_value_t = 400)]
    nx: usize,
    /// Nodes along y.
    #[arg(long, default_value_t = 400)]
    ny: usize,
    /// Steps per timed repeat.
    #[arg(long, default_value_t = 50)]
    steps: u64,
    /// Timed repeats; the median is reported.
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Simulated time (ξ/c_s) before timing, so that the crack is running.
    #[arg(long, default_value_t = 8.0)]
    warmup: f64,
    /// Extra scene settings, as in `pfrac run --set` (W/Γ0 = 2.5, NH, h = 0.25 otherwise).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Skip the STREAM-triad measurement.
    #[arg(long)]
    no_stream: bool,
}

/// STREAM triad a = b + s·c over 3 × 160 MB arrays with `threads` threads: GB/s (best of 5,
/// counting 24 bytes per element as STREAM does).
fn stream_triad(threads: usize) -> f64 {
    let n = 20_000_000;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| {
        let mut a = vec![0.0f64; n];
        let b = vec![1.0f64; n];
        let c = vec![2.0f64; n];
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t = Instant::now();
            a.par_chunks_mut(1 << 16)
                .zip(b.par_chunks(1 << 16).zip(c.par_chunks(1 << 16)))
                .for_each(|(a, (b, c))| {
                    for ((a, b), c) in a.iter_mut().zip(b).zip(c) {
                        *a = b + 3.0 * c;
                    }
                });
            best = best.min(t.elapsed().as_secs_f64());
        }
        std::hint::black_box(&a);
        24.0 * n as f64 / best / 1e9
    })
}

pub fn main(a: BenchArgs) -> anyhow::Result<ExitCode> {
    let kinds: Vec<MaterialKind> = if a.materials.is_empty() {
        MaterialKind::ALL.to_vec()
    } else {
        a.materials
            .iter()
            .map(|m| {
                MaterialKind::parse(m).ok_or_else(|| BadInput(format!("--material {m}: unknown")))
            })
            .collect::<Result<_, _>>()?
    };
    let threads = if a.threads.is_empty() {
        vec![1, 2]
    } else {
        a.threads.clone()
    };
    if a.nx < 17 || a.ny < 17 {
        return Err(BadInput("--nx and --ny must be at least 17".into()).into());
    }
    for kind in kinds {
        for &t in &threads {
            let mut sets = vec![
                format!("material=\"{}\"", kind.name()),
                "w_over_gamma0=2.5".to_string(),
                format!("t_end={}", 1e5),
            ];
            sets.extend(a.sets.iter().cloned());
            let mut scene =
                Scene::from_toml_with_sets("", &sets).map_err(|e| BadInput(e.to_string()))?;
            scene.lx = (a.nx - 1) as f64 * scene.h;
            scene.ly = (a.ny - 1) as f64 * scene.h;
            // A bench steps on whatever the crack does: a split must not end it.
            scene.observe.stop_after_split = 0.0;
            scene.validate().map_err(|e| BadInput(e.to_string()))?;
            let setup = Setup::new(&scene).map_err(|e| BadInput(e.to_string()))?;
            let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build()?;
            let line = pool.install(|| {
                pfrac_solver::with_material!(scene.law(), |m| {
                    let observers = pfrac_solver::observers::builtin_observers(&scene);
                    let mut sim = Simulation::new(m, scene.clone(), setup.clone(), observers);
                    while sim.state.t < a.warmup && sim.step() == Control::Continue {}
                    let mut times = Vec::new();
                    let tip0 = sim.tips.last().map(|s| s.x_tip);
                    let t_sim0 = sim.state.t;
                    for _ in 0..a.repeats {
                        let t0 = Instant::now();
                        for _ in 0..a.steps {
                            if sim.step() == Control::Stop {
                                // The steps that follow would do nothing: no figure from them.
                                let t = sim.state.t;
                                let why =
                                    sim.finish().result.reason.unwrap_or_else(|| "t_end".into());
                                anyhow::bail!(
                                    "the run stopped at t = {t:.1} ({why}): fewer --steps or \
                                     --repeats, or a calmer --set"
                                );
                            }
                        }
                        times.push(t0.elapsed().as_secs_f64());
                    }
                    let wall: f64 = times.iter().sum();
                    let advance = sim
                        .tips
                        .last()
                        .map(|s| s.x_tip)
                        .zip(tip0)
                        .map(|(b, a)| b - a);
                    times.sort_by(f64::total_cmp);
                    let secs = times[times.len() / 2];
                    let cells = sim.state.grid.cells() as f64;
                    let (quiet, blocks) = sim.stepper.quiet_blocks();
                    anyhow::Ok(serde_json::json!({
                        "material": kind.name(),
                        "threads": t,
                        "nx": a.nx,
                        "ny": a.ny,
                        "steps": a.steps,
                        "seconds": secs,
                        "mcells_per_s": cells * a.steps as f64 / secs / 1e6,
                        "n_sub": sim.stepper.p.n_sub,
                        "dt": sim.stepper.p.dt,
                        "tip_x": sim.tips.last().map(|s| s.x_tip),
                        "isa": format!("{:?}", sim.stepper.isa()),
                        // "expanded" only where it acts (NH on Q1: `quadrature`).
                        "quadrature": sim.stepper.p.quadrature,
                        // Simulated time and crack advance per wall second over the timed steps.
                        "sim_time_per_s": (sim.state.t - t_sim0) / wall,
                        "wall_s_per_xi": advance.filter(|d| *d > 0.0).map(|d| wall / d),
                        "peak_rss_mib": peak_rss_mib(),
                        // Node blocks whose φ work the last main pass skipped (exactly).
                        "quiet_share": quiet as f64 / blocks as f64,
                    }))
                })
            })?;
            println!("{line}");
        }
    }
    // After the runs, so that the peak memory of a run does not include the STREAM arrays.
    if !a.no_stream {
        for &t in &threads {
            let gbs = stream_triad(t);
            println!(
                "{}",
                serde_json::json!({"stream_triad_gb_s": gbs, "threads": t, "bound_mcells_per_s": gbs * 1e3 / 80.0})
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The process's peak resident memory (VmHWM) in MiB, where /proc has it.
fn peak_rss_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}
