//! `pfrac bench`: cell updates per second of the real stepping loop on a running crack, one JSON
//! line per material (or scene, graded and uniform paired) and thread count, with the arithmetic
//! bound from the lane throughputs measured in the same process and the STREAM-triad bandwidth
//! (80 bytes per cell step: one pass reading and writing 5 f64 fields).

use crate::BadInput;
use clap::Args;
use pfrac_solver::model::discretisation::Element;
use pfrac_solver::model::material::MaterialKind;
use pfrac_solver::model::scene::{parse_set_value, set_key};
use pfrac_solver::numerics::stepper::{bound_seconds, throughput, Throughput, NH_OPS};
use pfrac_solver::simulation::{Control, Simulation};
use pfrac_solver::{Scene, Setup};
use rayon::prelude::*;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Args)]
pub struct BenchArgs {
    /// A scene file to step (its box, law and numerics, `--set` on top) instead of the built-in
    /// box; `--material`, `--nx` and `--ny` do not apply to it.
    #[arg(long, value_name = "FILE")]
    scene: Option<PathBuf>,
    /// With a graded `--scene` (h_far > h): also step it on uniform rows (h_far = 0), after the
    /// same warm-up, the two alternating repeat by repeat; prints a line of their ratios.
    #[arg(long, requires = "scene", conflicts_with = "pair_set")]
    pair_uniform: bool,
    /// With a `--scene`: also step it with these settings on top (repeatable, as `--set`), after
    /// the same warm-up, the two alternating repeat by repeat; prints a line of the ratios
    /// set/base (e.g. `--pair-set phi_tail=1e-9`).
    #[arg(long, requires = "scene", value_name = "KEY=VALUE")]
    pair_set: Vec<String>,
    /// Materials to measure (repeatable); all four by default.
    #[arg(long = "material")]
    materials: Vec<String>,
    /// Thread counts to measure (repeatable); 1 and 2 by default.
    #[arg(long = "threads")]
    threads: Vec<usize>,
    /// Nodes along x (built-in box; 400 by default).
    #[arg(long)]
    nx: Option<usize>,
    /// Nodes along y (built-in box; 400 by default).
    #[arg(long)]
    ny: Option<usize>,
    /// Steps per timed repeat.
    #[arg(long, default_value_t = 50)]
    steps: u64,
    /// Timed repeats; the median is reported.
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Simulated time (ξ/c_s) before timing, so that the crack is running.
    #[arg(long, default_value_t = 8.0)]
    warmup: f64,
    /// Extra scene settings, as in `pfrac run --set` (built-in box: W/Γ0 = 2.5, NH, h = 0.25
    /// otherwise).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Skip the STREAM-triad measurement.
    #[arg(long)]
    no_stream: bool,
    /// Skip the lane-throughput measurement and the arithmetic bound it gives.
    #[arg(long)]
    no_peak: bool,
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

/// One scene a bench steps, with its label in the JSON lines ("graded" and "uniform" in a
/// `--pair-uniform` run, "base" and "set" with `--pair-set`, else none) and the t_end its file
/// asks for (the extrapolation's).
struct Variant {
    label: Option<&'static str>,
    scene: Scene,
    t_end: f64,
}

/// A scene from TOML `text` with a far t_end and `sets` on top, then the bench's own settings:
/// the box of `nodes` (nx, ny) at the scene's h where given, h_far = 0 where `uniform`, and no
/// stop after a split. It is validated once, after all of them, so a `--set` key is checked
/// against the box that runs.
fn bench_scene(
    text: &str,
    sets: &[String],
    nodes: Option<(usize, usize)>,
    uniform: bool,
) -> Result<Variant, BadInput> {
    let bad = |e: pfrac_solver::SceneError| BadInput(e.to_string());
    let mut table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| BadInput(e.message().to_string()))?;
    let number = |t: &toml::Table, key: &str, default: f64| match t.get(key) {
        Some(toml::Value::Float(x)) => *x,
        Some(toml::Value::Integer(i)) => *i as f64,
        _ => default,
    };
    let base = Scene::default();
    // The file's t_end is what the extrapolation aims at; the bench steps on past it, unless a
    // `--set t_end` asks for a stop.
    let t_end = number(&table, "t_end", base.t_end);
    table.insert("t_end".into(), 1e5.into());
    for s in sets {
        let (k, v) = s
            .split_once('=')
            .ok_or_else(|| BadInput(format!("--set {s}: expected KEY=VALUE")))?;
        set_key(&mut table, k.trim(), parse_set_value(v.trim())).map_err(bad)?;
    }
    if let Some((nx, ny)) = nodes {
        let h = number(&table, "h", base.h);
        table.insert("lx".into(), ((nx - 1) as f64 * h).into());
        table.insert("ly".into(), ((ny - 1) as f64 * h).into());
    }
    if uniform {
        table.insert("h_far".into(), 0.0.into());
    }
    // A bench steps on whatever the crack does: a split must not end it.
    set_key(&mut table, "observe.stop_after_split", 0.0.into()).map_err(bad)?;
    let scene = Scene::from_table(table).map_err(bad)?;
    Ok(Variant {
        label: None,
        scene,
        t_end,
    })
}

pub fn main(a: BenchArgs) -> anyhow::Result<ExitCode> {
    let threads = if a.threads.is_empty() {
        vec![1, 2]
    } else {
        a.threads.clone()
    };
    let groups: Vec<Vec<Variant>> = if let Some(path) = &a.scene {
        if !a.materials.is_empty() || a.nx.is_some() || a.ny.is_some() {
            return Err(BadInput(
                "--material, --nx and --ny are for the built-in box, not a --scene".into(),
            )
            .into());
        }
        let text = std::fs::read_to_string(path)
            .map_err(|e| BadInput(format!("{}: {e}", path.display())))?;
        let at = |e: BadInput| BadInput(format!("{}: {}", path.display(), e.0));
        let mut first = bench_scene(&text, &a.sets, None, false).map_err(at)?;
        if !a.pair_set.is_empty() {
            let sets: Vec<String> = a.sets.iter().chain(&a.pair_set).cloned().collect();
            let mut set = bench_scene(&text, &sets, None, false).map_err(at)?;
            first.label = Some("base");
            set.label = Some("set");
            vec![vec![first, set]]
        } else if !a.pair_uniform {
            vec![vec![first]]
        } else if !first.scene.graded() {
            return Err(BadInput(format!(
                "--pair-uniform: {} is not graded (h_far ≤ h); set h_far, fine_band and grading",
                path.display()
            ))
            .into());
        } else {
            let mut uniform = bench_scene(&text, &a.sets, None, true).map_err(at)?;
            first.label = Some("graded");
            uniform.label = Some("uniform");
            vec![vec![first, uniform]]
        }
    } else {
        let (nx, ny) = (a.nx.unwrap_or(400), a.ny.unwrap_or(400));
        if nx < 17 || ny < 17 {
            return Err(BadInput("--nx and --ny must be at least 17".into()).into());
        }
        let kinds: Vec<MaterialKind> = if a.materials.is_empty() {
            MaterialKind::ALL.to_vec()
        } else {
            a.materials
                .iter()
                .map(|m| {
                    MaterialKind::parse(m)
                        .ok_or_else(|| BadInput(format!("--material {m}: unknown")))
                })
                .collect::<Result<_, _>>()?
        };
        let mut groups = Vec::new();
        for kind in kinds {
            let mut sets = vec![
                format!("material=\"{}\"", kind.name()),
                "w_over_gamma0=2.5".to_string(),
            ];
            sets.extend(a.sets.iter().cloned());
            groups.push(vec![bench_scene("", &sets, Some((nx, ny)), false)?]);
        }
        groups
    };
    // Before the runs: it needs no memory, and the runs' lines report their share of the bound.
    let mut peaks = Vec::new();
    if !a.no_peak {
        for &t in &threads {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build()?;
            let each = pool.broadcast(|_| throughput());
            let sum = |f: fn(&Throughput) -> f64| each.iter().map(f).sum::<f64>();
            let tp = Throughput {
                add: sum(|t| t.add),
                mul: sum(|t| t.mul),
                add_mul: sum(|t| t.add_mul),
                div: sum(|t| t.div),
                sqrt: sum(|t| t.sqrt),
            };
            println!(
                "{}",
                serde_json::json!({"lane_ops_per_s": tp, "threads": t, "lanes": 4})
            );
            peaks.push((t, tp));
        }
    }
    for group in &groups {
        for &t in &threads {
            let peak = peaks.iter().find(|(n, _)| *n == t).map(|(_, p)| p);
            let lines = bench_group(group, t, &a, peak)?;
            for l in &lines {
                println!("{l}");
            }
            if let [g, u] = &lines[..] {
                // The second variant over the first: uniform/graded, set/base.
                let pair = format!(
                    "{}/{}",
                    u["variant"].as_str().unwrap_or("?"),
                    g["variant"].as_str().unwrap_or("?")
                );
                let ratio = |k: &str| match (u[k].as_f64(), g[k].as_f64()) {
                    (Some(u), Some(g)) => serde_json::json!(u / g),
                    _ => serde_json::Value::Null,
                };
                println!(
                    "{}",
                    serde_json::json!({
                        "pair": pair,
                        "threads": t,
                        "cells": ratio("cells"),
                        "wall_s_per_time": ratio("wall_s_per_time"),
                        "wall_s_per_xi": ratio("wall_s_per_xi"),
                    })
                );
            }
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

/// Steps every scene of `group` (one law) on `t` threads: each warmed up to `--warmup`, then
/// `--repeats` rounds in which each takes `--steps` steps in turn, so that a pair sees the same
/// machine. One JSON line per scene.
fn bench_group(
    group: &[Variant],
    t: usize,
    a: &BenchArgs,
    peak: Option<&Throughput>,
) -> anyhow::Result<Vec<serde_json::Value>> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build()?;
    let law = group[0].scene.law();
    pool.install(|| {
        pfrac_solver::with_material!(law, |m| {
            let mut sims = Vec::new();
            for v in group {
                let setup = Setup::new(&v.scene).map_err(|e| BadInput(e.to_string()))?;
                let observers = pfrac_solver::observers::builtin_observers(&v.scene);
                let mut sim = Simulation::new(m, v.scene.clone(), setup, observers);
                while sim.state.t < a.warmup && sim.step() == Control::Continue {}
                sims.push(sim);
            }
            let start: Vec<_> = sims
                .iter()
                .map(|s| (s.tips.last().map(|s| s.x_tip), s.state.t))
                .collect();
            let mut times = vec![Vec::new(); sims.len()];
            let mut stopped = None;
            'rounds: for _ in 0..a.repeats {
                for (i, (sim, times)) in sims.iter_mut().zip(&mut times).enumerate() {
                    let t0 = Instant::now();
                    for _ in 0..a.steps {
                        if sim.step() == Control::Stop {
                            stopped = Some(i);
                            break 'rounds;
                        }
                    }
                    times.push(t0.elapsed().as_secs_f64());
                }
            }
            if let Some(i) = stopped {
                // The steps that follow would do nothing: no figure from them.
                let sim = sims.swap_remove(i);
                let t = sim.state.t;
                let why = sim.finish().result.reason.unwrap_or_else(|| "t_end".into());
                anyhow::bail!(
                    "the run stopped at t = {t:.1} ({why}): fewer --steps or --repeats, or a \
                     calmer --set"
                );
            }
            let mut lines = Vec::new();
            for ((sim, mut times), (v, (tip0, t_sim0))) in
                sims.iter().zip(times).zip(group.iter().zip(start))
            {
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
                let wall_per_time = wall / (sim.state.t - t_sim0);
                let mcells = cells * a.steps as f64 / secs / 1e6;
                let census = sim.stepper.census(&sim.state);
                // The operation table is NH's on Q1.
                let ops = (v.scene.material == MaterialKind::NeoHookean
                    && v.scene.element == Element::Q1)
                    .then(|| census.ops(&NH_OPS));
                let bound = ops
                    .zip(peak)
                    .map(|(ops, tp)| cells / bound_seconds(&ops, tp) / 1e6);
                lines.push(serde_json::json!({
                    "variant": v.label,
                    "material": v.scene.material.name(),
                    "threads": t,
                    "nx": sim.state.grid.nx,
                    "ny": sim.state.grid.ny,
                    "cells": cells,
                    "steps": a.steps,
                    "seconds": secs,
                    "mcells_per_s": mcells,
                    "n_sub": sim.stepper.p.n_sub,
                    "dt": sim.stepper.p.dt,
                    "tip_x": sim.tips.last().map(|s| s.x_tip),
                    "isa": format!("{:?}", sim.stepper.isa()),
                    // "expanded" only where it acts (NH on Q1: `quadrature`).
                    "quadrature": sim.stepper.p.quadrature,
                    // Simulated time and crack advance per wall second over the timed steps.
                    "sim_time_per_s": 1.0 / wall_per_time,
                    "wall_s_per_time": wall_per_time,
                    "wall_s_per_xi": advance.filter(|d| *d > 0.0).map(|d| wall / d),
                    // At the measured rate, from t = 0 to the scene file's t_end: an extrapolation.
                    "t_end": v.t_end,
                    "wall_s_to_t_end": wall_per_time * v.t_end,
                    "peak_rss_mib": peak_rss_mib(),
                    // Node blocks whose φ work the last main pass skipped (exactly).
                    "quiet_share": quiet as f64 / blocks as f64,
                    // Node blocks a φ sub-step updates, over all node blocks.
                    "sub_share": census.sub_blocks / (census.node_quiet + census.node_active),
                    "census": census,
                    "lane_ops_per_cell_step": ops.map(|o| o * (1.0 / cells)),
                    "bound_mcells_per_s": bound,
                    "share_of_bound": bound.map(|b| mcells / b),
                }));
            }
            anyhow::Ok(lines)
        })
    })
}

/// The process's peak resident memory (VmHWM) in MiB, where /proc has it.
fn peak_rss_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}
