//! Reads a checkpoint and prints how many nodes of the φ field sit below each of a few levels of
//! 1 − φ, and how wide (in rows, in ξ) those bands are per column, on average over the columns
//! that have any: how much of the φ sub-steps' active band is the profile's far tail.
//!
//! `cargo run --release -p pfrac-solver --example phi_band -- runs/x/checkpoint.pfck`

use pfrac_solver::observers::observe::{Observer, ObserverError, Schedule, View};
use pfrac_solver::observers::result::RunResult;

struct Band;

impl Observer for Band {
    fn name(&self) -> &'static str {
        "phi-band"
    }
    fn schedule(&self) -> Schedule {
        Schedule::Steps(u64::MAX)
    }
    fn observe(&mut self, _: &View<'_>) -> Result<(), ObserverError> {
        Ok(())
    }
    fn finish(&mut self, v: &View<'_>, _: &mut RunResult) -> Result<(), ObserverError> {
        let g = v.state.grid;
        let phi = &v.state.f.phi;
        let levels = [1e-9, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 0.5, 1.0];
        println!(
            "grid {} × {} nodes, h {}, t {:.1}",
            g.nx, g.ny, g.h, v.state.t
        );
        for lv in levels {
            let (mut n, mut cols, mut span) = (0usize, 0usize, 0usize);
            for i in 0..g.nx {
                let col = &phi[i * g.ny..(i + 1) * g.ny];
                // 1 − φ > lv, i.e. φ < 1 − lv; for lv = 1: φ = 0 exactly
                let hit = |p: f64| if lv >= 1.0 { p == 0.0 } else { p < 1.0 - lv };
                let c = col.iter().filter(|&&p| hit(p)).count();
                if c > 0 {
                    n += c;
                    cols += 1;
                    let lo = col.iter().position(|&p| hit(p)).unwrap();
                    let hi = col.iter().rposition(|&p| hit(p)).unwrap();
                    span += hi - lo + 1;
                }
            }
            println!(
                "1-φ > {lv:>7.0e}: {n:>9} nodes in {cols:>5} columns, mean span {:.1} rows",
                span as f64 / cols.max(1) as f64
            );
        }
        Ok(())
    }
}

fn main() {
    let path = std::env::args().nth(1).expect("usage: phi_band CHECKPOINT");
    let file = std::fs::read(&path).expect("read the checkpoint");
    pfrac_solver::peek(&file, vec![Box::new(Band)]).expect("a checkpoint of this pfrac");
}
