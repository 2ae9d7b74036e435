mod checkpoint;
mod common;
mod observe;
mod slurm;
mod solver;
mod sweep;
