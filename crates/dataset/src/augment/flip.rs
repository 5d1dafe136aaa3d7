//! Horizontal flip of an image and of its landmarks: `x_px -> W - x_px` in
//! continuous pixel coordinates, and left/right landmark classes swapped to their
//! twins in the bundle's taxonomy.

use garm_taxonomy::Taxonomy;
use image::RgbImage;

use crate::sample::LandmarkPoint;

/// The image mirrored left-right.
pub fn flip_horizontal(img: &RgbImage) -> RgbImage {
    image::imageops::flip_horizontal(img)
}

/// Landmarks of an image of width `width_px` after a left-right flip: coordinates
/// mirrored (`x -> width_px - x`, `y` kept) and classes swapped
/// to their twins in `taxonomy` (`left-sleeve-outer` <-> `right-sleeve-outer`,
/// `top-left` <-> `top-right`, ...). Vertex order is kept.
pub fn flip_landmarks(
    points: &[LandmarkPoint],
    width_px: u32,
    taxonomy: &Taxonomy,
) -> Vec<LandmarkPoint> {
    points
        .iter()
        .map(|p| LandmarkPoint {
            landmark_id: taxonomy.mirrored_landmark_id(p.landmark_id),
            x_px: width_px as f32 - p.x_px,
            y_px: p.y_px,
            visibility: p.visibility,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use garm_taxonomy::landmark_id;

    fn lm(name: &str, x_px: f32, y_px: f32) -> LandmarkPoint {
        LandmarkPoint {
            landmark_id: landmark_id(name).unwrap(),
            x_px,
            y_px,
            visibility: None,
        }
    }

    #[test]
    fn coordinates_mirror_exactly_and_sides_swap() {
        // Width 224: x = 10.25 -> 213.75, x = 0 -> 224, y unchanged.
        let pts = [
            lm("left-sleeve-outer", 10.25, 30.0),
            lm("top-right", 0.0, 5.5),
            lm("crotch", 112.0, 100.0),
            lm("fold_1", 50.0, 60.0),
        ];
        let f = flip_landmarks(&pts, 224, &Taxonomy::ctu());
        assert_eq!(f[0], lm("right-sleeve-outer", 213.75, 30.0));
        assert_eq!(f[1], lm("top-left", 224.0, 5.5));
        assert_eq!(f[2], lm("crotch", 112.0, 100.0));
        assert_eq!(f[3], lm("fold_1", 174.0, 60.0));
    }

    /// Another taxonomy's twins are its own: `l_corner` <-> `r_corner`; `tag` stays.
    #[test]
    fn twins_come_from_the_taxonomy() {
        let mut t = Taxonomy::ctu();
        t.name = "towels".into();
        t.landmarks = vec![
            garm_taxonomy::LandmarkClass {
                twin: Some("r_corner".into()),
                ..garm_taxonomy::LandmarkClass::new("l_corner")
            },
            garm_taxonomy::LandmarkClass {
                twin: Some("l_corner".into()),
                ..garm_taxonomy::LandmarkClass::new("r_corner")
            },
            garm_taxonomy::LandmarkClass::new("tag"),
        ];
        let pts = [1, 2, 3].map(|landmark_id| LandmarkPoint {
            landmark_id,
            x_px: 1.0,
            y_px: 0.0,
            visibility: None,
        });
        let ids: Vec<usize> = flip_landmarks(&pts, 4, &t)
            .iter()
            .map(|p| p.landmark_id)
            .collect();
        assert_eq!(ids, [2, 1, 3]);
    }

    #[test]
    fn flipping_twice_is_the_identity() {
        let img = RgbImage::from_fn(7, 3, |x, y| image::Rgb([x as u8, y as u8, (x * y) as u8]));
        let once = flip_horizontal(&img);
        assert_ne!(once, img);
        // Pixel (0, y) goes to (6, y).
        assert_eq!(once.get_pixel(6, 2), img.get_pixel(0, 2));
        assert_eq!(flip_horizontal(&once), img);
        let pts: Vec<LandmarkPoint> = (1..=garm_taxonomy::N_LANDMARKS)
            .map(|id| LandmarkPoint {
                landmark_id: id,
                x_px: id as f32 * 7.125,
                y_px: 3.0,
                visibility: None,
            })
            .collect();
        let ctu = Taxonomy::ctu();
        assert_eq!(
            flip_landmarks(&flip_landmarks(&pts, 224, &ctu), 224, &ctu),
            pts
        );
    }

    #[test]
    fn a_pixel_centre_landmark_follows_its_pixel() {
        // A landmark at the centre of pixel (1, 0) of a 7-wide image (x = 1.5) must
        // land on the centre of the pixel it moves to, (5, 0): x = 5.5 = 7 - 1.5.
        let f = flip_landmarks(&[lm("crotch", 1.5, 0.5)], 7, &Taxonomy::ctu());
        assert_eq!(f[0].x_px, 5.5);
    }
}
