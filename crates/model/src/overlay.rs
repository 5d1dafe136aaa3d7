//! Overlay pictures of predictions (`garm predict --overlay`), drawn with the dataset
//! crate's drawing code so that predictions and ground truth look alike.

use garm_data::LandmarkPoint;
use garm_taxonomy::GARMENT_NAMES;
use image::RgbImage;

use crate::decode::Prediction;

/// The image with the predicted landmarks (colour per class, names), box and class.
pub fn draw_prediction(image: &RgbImage, p: &Prediction) -> RgbImage {
    let points: Vec<LandmarkPoint> = p
        .landmarks
        .iter()
        .map(|l| LandmarkPoint {
            landmark_id: l.class_id,
            x_px: l.x_px,
            y_px: l.y_px,
        })
        .collect();
    let label = format!("{} {:.2}", GARMENT_NAMES[p.garment_id], p.garment_score);
    garm_data::draw::draw_sample(image, &points, p.box_px, &label)
}
