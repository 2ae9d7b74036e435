//! How wide the breaking front is at the tip, against the grid (issue 8: is the tip resolved at
//! every h?). Along the node row nearest y_tip, every `EVERY` time units from `FROM` on: the
//! distance between the φ = 0.1 and φ = 0.9 crossings ahead of the broken band, in ξ and in
//! cells, and the largest undegraded strain energy e/e_c of the intact cells within 2 ξ of the tip.
//! Usage: `tip_front EVERY FROM [--set key=value ...]` (scene from the sets alone).
use pfrac_solver::observers::ell::cell_maps;
use pfrac_solver::observers::observe::{Observer, ObserverError, Schedule, View};
use pfrac_solver::{run, RunOptions, Scene};

use std::sync::{Arc, Mutex};

/// (front width in ξ, peak e/e_c) of every look, shared with `main` for the summary.
type Looks = Arc<Mutex<Vec<(f64, f64)>>>;

struct Front {
    every: f64,
    from: f64,
    looks: Looks,
}

/// The x where the row's φ first rises through `level` at or right of node column `i0`.
fn crossing(
    phi: impl Fn(usize) -> f64,
    x: impl Fn(usize) -> f64,
    i0: usize,
    n: usize,
    level: f64,
) -> Option<f64> {
    (i0..n - 1).find_map(|i| {
        let (a, b) = (phi(i), phi(i + 1));
        (a < level && b >= level).then(|| x(i) + (level - a) / (b - a) * (x(i + 1) - x(i)))
    })
}

/// The largest e/e_c (undegraded) of the intact cells (φ ≥ ½) within 2 ξ of the tip.
fn peak_energy(v: &View<'_>, xt: f64, yt: f64) -> f64 {
    let s = v.state;
    let gr = s.grid;
    let maps = cell_maps(v.scene.law(), v.scene.e_c, s);
    let mut best: f64 = 0.0;
    for c in 0..maps.cells_x {
        for r in 0..maps.cells_y {
            let (x, y) = (gr.x(c) + 0.5 * gr.h, gr.y(r) + 0.5 * gr.h);
            let k = c * maps.cells_y + r;
            if (x - xt).hypot(y - yt) <= 2.0 && maps.phi[k] >= 0.5 {
                best = best.max(maps.e_over_ec[k]);
            }
        }
    }
    best
}

impl Observer for Front {
    fn name(&self) -> &'static str {
        "front"
    }
    fn schedule(&self) -> Schedule {
        Schedule::Time(self.every)
    }
    fn observe(&mut self, v: &View<'_>) -> Result<(), ObserverError> {
        let s = v.state;
        let Some(tip) = v.tips.last() else {
            return Ok(());
        };
        if s.t < self.from {
            return Ok(());
        }
        let gr = s.grid;
        let xt = tip.x_tip - s.shift as f64 * gr.h;
        let jt = ((tip.y_tip - gr.y(0)) / gr.h).round() as usize;
        let phi = |i: usize| s.f.phi[gr.idx(i, jt)];
        let x = |i: usize| gr.x(i);
        // Start a few cells behind the tip, where the row is broken.
        let i0 = ((xt - 1.0 - gr.x(0)) / gr.h).floor().max(0.0) as usize;
        let (Some(a), Some(b)) = (
            crossing(phi, x, i0, gr.nx, 0.1),
            crossing(phi, x, i0, gr.nx, 0.9),
        ) else {
            return Ok(());
        };
        let peak = peak_energy(v, xt, tip.y_tip);
        println!(
            "t {:7.1}  v {:.3}  front 0.1→0.9: {:.3} ξ = {:.2} cells   max e/e_c within 2 ξ (φ ≥ ½ cells): {:.1}",
            s.t,
            tip.v,
            b - a,
            (b - a) / gr.h,
            peak
        );
        self.looks.lock().unwrap().push((b - a, peak));
        Ok(())
    }
}

fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (
        m,
        (x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

fn main() {
    let mut args = std::env::args().skip(1);
    let every: f64 = args.next().expect("EVERY").parse().expect("EVERY");
    let from: f64 = args.next().expect("FROM").parse().expect("FROM");
    let sets: Vec<String> = args.filter(|a| a != "--set").collect();
    let scene = Scene::from_toml_with_sets("", &sets).expect("scene");
    let h = scene.h;
    let looks = Looks::default();
    let front = Front {
        every,
        from,
        looks: looks.clone(),
    };
    let out = run(&scene, RunOptions::default(), vec![Box::new(front)]).expect("run");
    let looks = looks.lock().unwrap();
    let w: Vec<f64> = looks.iter().map(|l| l.0).collect();
    let p: Vec<f64> = looks.iter().map(|l| l.1).collect();
    if !w.is_empty() {
        let (wm, ws) = mean_sd(&w);
        let (pm, ps) = mean_sd(&p);
        println!(
            "h {h}: {} looks, front 0.1→0.9 = {wm:.3} ± {ws:.3} ξ = {:.2} cells, peak e/e_c {pm:.1} ± {ps:.1}; v_steady {:?}",
            w.len(),
            wm / h,
            out.result.observables.v_steady
        );
    }
}
