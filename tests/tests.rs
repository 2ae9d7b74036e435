mod checkpoint;
mod common;
mod solver;
