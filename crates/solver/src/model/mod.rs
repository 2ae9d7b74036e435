//! The model: what is being solved, independent of how — the material laws, the phase field's
//! functions, the scene a user writes (with its choice of element, grips and quadrature, what it
//! asks of the observers, and why it may be refused) and the numbers derived from it ([`setup`]).
//! Depends on nothing else in the crate but the leaves ([`crate::tensor`], the lanes the laws'
//! vectorised forms are written in).

pub mod discretisation;
pub mod error;
pub mod expansion;
pub mod grading;
pub mod material;
pub mod observing;
pub mod phasefield;
pub mod scene;
pub mod setup;
pub mod upgrade;
