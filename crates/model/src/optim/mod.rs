//! Optimizers that burn does not ship.

pub mod adadelta;
