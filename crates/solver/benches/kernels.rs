//! Kernel benchmarks of the stepping loop (divan): a full step on a running crack for each law, the
//! mechanics alone (φ frozen, no sub-steps), and the tip finder. For profiling the parts; the
//! end-to-end figure is `pfrac bench`.
//!
//! `cargo bench -p pfrac-solver --bench kernels` (PFRAC_ISA=avx2|baseline forces a path).

use pfrac_solver::material::{Linear, Material, NeoHookean, SaintVenantKirchhoff};
use pfrac_solver::simulation::Simulation;
use pfrac_solver::tip::find_tip;
use pfrac_solver::{Scene, Setup};

fn main() {
    divan::main();
}

/// An n × n node box with W/Γ0 = 2.5 (h = 0.25), stepped until the crack runs.
fn running<M: Material>(m: M, n: usize) -> Simulation<M> {
    let sets = [
        format!("material=\"{}\"", M::NAME),
        "w_over_gamma0=2.5".to_string(),
        "t_end=100000".to_string(),
    ];
    let mut scene = Scene::from_toml_with_sets("", &sets).unwrap();
    scene.lx = (n - 1) as f64 * scene.h;
    scene.ly = (n - 1) as f64 * scene.h;
    let setup = Setup::new(&scene).unwrap();
    let mut sim = Simulation::new(m, scene, setup, Vec::new());
    while sim.state.t < 3.0 {
        sim.step();
    }
    sim
}

fn step<M: Material>(b: divan::Bencher, m: M, n: usize, frozen: bool) {
    let mut sim = running(m, n);
    if frozen {
        sim.stepper.p.freeze_phi = true;
        sim.stepper.p.n_sub = 1;
    }
    b.counter(divan::counter::ItemsCount::new(sim.state.grid.cells()))
        .bench_local(|| sim.stepper.step(&mut sim.state));
}

/// One full step (cells + nodes + the φ sub-steps on the active band); counts cells.
#[divan::bench(args = [250, 500])]
fn step_neo_hookean(b: divan::Bencher, n: usize) {
    step(b, NeoHookean, n, false);
}

#[divan::bench(args = [250, 500])]
fn step_linear(b: divan::Bencher, n: usize) {
    step(b, Linear, n, false);
}

#[divan::bench(args = [250])]
fn step_saint_venant_kirchhoff(b: divan::Bencher, n: usize) {
    step(b, SaintVenantKirchhoff::default(), n, false);
}

/// The main pass alone: φ frozen, so no D_q, no residual and no sub-steps.
#[divan::bench(args = [250, 500])]
fn mechanics_neo_hookean(b: divan::Bencher, n: usize) {
    step(b, NeoHookean, n, true);
}

/// The tip finder on a running crack (the driver calls it every `tip_every` steps).
#[divan::bench(args = [250, 500])]
fn tip(b: divan::Bencher, n: usize) {
    let sim = running(NeoHookean, n);
    let (grid, phi) = (sim.state.grid, sim.state.f.phi.clone());
    b.bench_local(|| find_tip(&grid, &phi));
}
