//! `pfrac material uniaxial`: the nominal stress P_xx under uniaxial tension with the lateral
//! stress free, as CSV (Fig. 1d of the paper).

use crate::BadInput;
use clap::{Args, Subcommand};
use pfrac_solver::model::material::{uniaxial_stress, MaterialKind};
use std::process::ExitCode;

#[derive(Subcommand)]
pub enum MaterialCmd {
    /// Print `strain,stress` (P_xx/μ with P_yy = 0) from 0 to --max-strain.
    Uniaxial(UniaxialArgs),
}

#[derive(Args)]
pub struct UniaxialArgs {
    /// linear, neo-hookean, saint-venant-kirchhoff or truncated-neo-hookean (nh, svk, tnh).
    #[arg(long)]
    material: String,
    /// Largest nominal strain ε = H_xx.
    #[arg(long, default_value_t = 0.5)]
    max_strain: f64,
    /// Number of points, including ε = 0.
    #[arg(long, default_value_t = 51)]
    points: usize,
}

pub fn main(cmd: MaterialCmd) -> anyhow::Result<ExitCode> {
    let MaterialCmd::Uniaxial(a) = cmd;
    let kind = MaterialKind::parse(&a.material).ok_or_else(|| {
        BadInput(format!(
            "--material {}: unknown; allowed: linear, neo-hookean, saint-venant-kirchhoff, truncated-neo-hookean",
            a.material
        ))
    })?;
    if !(a.max_strain > 0.0 && a.max_strain <= 2.0) {
        return Err(BadInput(format!(
            "--max-strain {}: allowed 0 < max-strain ≤ 2",
            a.max_strain
        ))
        .into());
    }
    if a.points < 2 || a.points > 1_000_000 {
        return Err(BadInput(format!(
            "--points {}: allowed 2 ≤ points ≤ 1000000",
            a.points
        ))
        .into());
    }
    println!("strain,stress");
    for k in 0..a.points {
        let e = a.max_strain * k as f64 / (a.points - 1) as f64;
        match uniaxial_stress(kind, e) {
            Some(s) => println!("{e},{s}"),
            None => println!("{e},"),
        }
    }
    Ok(ExitCode::SUCCESS)
}
