//! Where things go on an overlay, and in which colour: a landmark's disc sized to the image, and label boxes
//! placed so that they overlap neither each other nor any point, nor anything already
//! drawn, and stay on the image. Pure geometry in pixels, no pixels drawn: the PNG
//! overlays (`garm_data::overlay`), the Foxglove `ImageAnnotations` of `garm predict
//! --mcap` (`garm_runlog::robot`) and the report's validation grid all place with it, so
//! that the three read the same way.

mod colour;
mod labels;
mod place;

pub use colour::{class_rgb, hsv, landmark_rgb};
pub use labels::Labels;
pub use place::{LabelBox, place_labels, point_radius_px};
