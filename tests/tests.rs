mod observe;
mod solver;
