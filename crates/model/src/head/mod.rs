//! The two heads on the trunk: the landmark detector (local perception) and the garment
//! localizer (global perception).

pub mod landmarks;
pub mod localizer;
