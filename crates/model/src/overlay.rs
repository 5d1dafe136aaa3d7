//! Overlay pictures of predictions (`garm predict --overlay`), drawn with the dataset
//! crate's readable overlay (`garm_data::overlay`): points sized to the image, short
//! labels that never overlap, a legend and one caption with the garment's class, score
//! and box.

use garm_data::LandmarkPoint;
use garm_data::overlay::draw_overlay;
use garm_layout::Labels;
use garm_taxonomy::Taxonomy;
use image::RgbImage;

use crate::decode::Prediction;

/// The image with the predicted landmarks, box and, below it, the legend and caption,
/// classes named and coloured as `taxonomy` (the run's) names them.
pub fn draw_prediction(
    image: &RgbImage,
    p: &Prediction,
    taxonomy: &Taxonomy,
    labels: Labels,
) -> RgbImage {
    let points: Vec<LandmarkPoint> = p
        .landmarks
        .iter()
        .map(|l| LandmarkPoint {
            landmark_id: l.class_id,
            x_px: l.x_px,
            y_px: l.y_px,
            visibility: None,
        })
        .collect();
    draw_overlay(
        image,
        &points,
        taxonomy,
        p.box_px,
        &caption(p, taxonomy),
        labels,
    )
}

/// `pants 0.93, box 12,30 - 101,118 px, 9 landmarks`.
pub fn caption(p: &Prediction, taxonomy: &Taxonomy) -> String {
    let [x1, y1, x2, y2] = p.box_px.map(|v| v.round() as i64);
    let n = p.landmarks.len();
    format!(
        "{} {:.2}, box {x1},{y1} - {x2},{y2} px, {n} landmark{}",
        taxonomy.garment_name(p.garment_id).unwrap_or("?"),
        p.garment_score,
        if n == 1 { "" } else { "s" }
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_caption_names_class_score_box_and_count() {
        let p = Prediction {
            garment_id: garm_taxonomy::garment_id("pants").unwrap(),
            garment_score: 0.931,
            box_px: [12.4, 29.6, 101.0, 118.2],
            landmarks: Vec::new(),
            anchors: Vec::new(),
        };
        assert_eq!(
            caption(&p, Taxonomy::ctu_ref()),
            "pants 0.93, box 12,30 - 101,118 px, 0 landmarks"
        );
    }
}
