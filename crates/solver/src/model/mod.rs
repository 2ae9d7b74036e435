//! The model: what is being solved, independent of how — the material laws, the phase field's
//! functions, the scene a user writes (with its choice of element, grips and quadrature and what
//! it asks of the observers) and the numbers derived from it. Depends on nothing else in the
//! crate but the lanes the laws' vectorised forms are written in.

pub mod discretisation;
pub mod material;
pub mod phasefield;
pub mod scene;
pub mod setup;
