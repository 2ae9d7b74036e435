mod checkpoint;
mod common;
mod observe;
mod solver;
