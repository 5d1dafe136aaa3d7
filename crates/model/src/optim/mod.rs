//! Optimizers that burn does not ship, or ships slower.

pub mod adadelta;
pub mod adam;
