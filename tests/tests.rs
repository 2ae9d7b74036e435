mod checkpoint;
mod classify;
mod common;
mod observe;
mod refine;
mod slurm;
mod solver;
mod sweep;
