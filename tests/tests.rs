mod checkpoint;
mod common;
mod observe;
mod solver;
mod sweep;
