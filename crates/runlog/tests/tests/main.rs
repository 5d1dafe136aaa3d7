//! End-to-end tests of the run-log crate: write, read back, cut, recover, resume.

mod common;
mod resume;
mod robot_damage;
mod round_trip;
mod truncation;
