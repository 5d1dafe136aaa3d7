//! End-to-end tests of the model crate: shapes, weight loading, a tiny training run with
//! its run log, resumption and refusals. One test binary (it links burn once).

mod cli;
mod common;
mod robotlog;
mod shapes;
mod training;
mod weights;
