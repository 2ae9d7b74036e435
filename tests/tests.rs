mod solver;
mod sweep;
