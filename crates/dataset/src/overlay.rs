//! Overlays a person can read: landmark points sized to the image, short labels placed
//! where they overlap neither each other nor any point and stay on the image, and a
//! legend below the image mapping colours and keys to landmark names, with the garment's
//! class, score and box in one caption.
//!
//! The key of a landmark is the initials of its name (`garm_taxonomy::landmark_key`:
//! `LSO` for `left-sleeve-outer`), the same on every image and in the Foxglove
//! annotations, so that one legend reads them all. Placement is `garm_layout`'s.

use garm_taxonomy::Taxonomy;
use image::{Rgb, RgbImage};

use crate::draw::{draw_rect, draw_text, fill_disc, fill_rect, landmark_colour, text_size};
use crate::sample::LandmarkPoint;

pub use garm_layout::{LabelBox, Labels, place_labels, point_radius_px};

/// Font scale of labels and legend: 1 up to 599 px on the shorter side, then one more
/// per 300 px ([`crate::draw::scale_for`]'s rule).
pub fn font_scale(width: u32, height: u32) -> u32 {
    (width.min(height) / 300).max(1)
}

/// The overlay: the image with the garment box (yellow), each landmark as a disc in its
/// class colour with a black rim and its label, and below the image a legend strip: the
/// `caption` (garment class, score, box) on its first line, then one entry per landmark
/// class present (its disc, key and name). Returns a new image as wide as the image (or
/// the widest legend entry) and taller by the legend. Names and colours are those of
/// `taxonomy`.
pub fn draw_overlay(
    image: &RgbImage,
    landmarks: &[LandmarkPoint],
    taxonomy: &Taxonomy,
    box_px: [f32; 4],
    caption: &str,
    labels: Labels,
) -> RgbImage {
    let (w, h) = image.dimensions();
    let s = font_scale(w, h);
    let r = point_radius_px(w, h);
    let mut picture = image.clone();
    draw_rect(&mut picture, box_px, Rgb([255, 220, 0]), (r / 2.0).max(1.0));
    draw_points_and_labels(&mut picture, landmarks, taxonomy, r, s, labels);
    with_legend(&picture, landmarks, taxonomy, caption, s)
}

fn draw_points_and_labels(
    img: &mut RgbImage,
    landmarks: &[LandmarkPoint],
    taxonomy: &Taxonomy,
    r: f32,
    s: u32,
    labels: Labels,
) {
    let black = Rgb([0, 0, 0]);
    let points: Vec<[f32; 2]> = landmarks.iter().map(|p| [p.x_px, p.y_px]).collect();
    if labels != Labels::None {
        let texts: Vec<String> = landmarks
            .iter()
            .map(|p| {
                let name = taxonomy.landmark_name(p.landmark_id).unwrap_or("?");
                labels
                    .text(&garm_taxonomy::landmark_key(name), name)
                    .to_string()
            })
            .collect();
        // Each label's box is its text grown by the background margin (`s` each side).
        let sizes: Vec<(u32, u32)> = texts
            .iter()
            .map(|t| {
                let (tw, th) = text_size(t, s);
                (tw + 2 * s, th + 2 * s)
            })
            .collect();
        let boxes = place_labels(&points, &sizes, r, img.dimensions(), &[]);
        for ((b, text), p) in boxes.iter().zip(&texts).zip(landmarks) {
            if let Some(b) = b {
                let colour = landmark_colour(taxonomy, p.landmark_id);
                fill_rect(img, b.x, b.y, b.w, b.h, Rgb([20, 20, 20]));
                draw_text(img, b.x + s as i64, b.y + s as i64, text, s, colour, None);
            }
        }
    }
    let rim = (r / 3.0).max(1.0);
    for (c, p) in points.iter().zip(landmarks) {
        fill_disc(img, *c, r + rim, black);
        fill_disc(img, *c, r, landmark_colour(taxonomy, p.landmark_id));
    }
}

/// `picture` above a white legend strip: `caption`, then `key name` entries in columns.
fn with_legend(
    picture: &RgbImage,
    landmarks: &[LandmarkPoint],
    taxonomy: &Taxonomy,
    caption: &str,
    s: u32,
) -> RgbImage {
    let mut classes: Vec<usize> = landmarks.iter().map(|p| p.landmark_id).collect();
    classes.sort_unstable();
    classes.dedup();
    let entries: Vec<String> = classes
        .iter()
        .map(|&id| {
            let name = taxonomy.landmark_name(id).unwrap_or("?");
            format!("{} {name}", garm_taxonomy::landmark_key(name))
        })
        .collect();
    let line_h = (crate::draw::GLYPH_H + 4) * s;
    let swatch = line_h; // the disc's cell, before the text
    let entry_w = entries
        .iter()
        .map(|e| swatch + text_size(e, s).0 + 4 * s)
        .max()
        .unwrap_or(0);
    let width = picture
        .width()
        .max(entry_w)
        .max(text_size(caption, s).0 + 4 * s);
    let columns = (width / entry_w.max(1)).max(1) as usize;
    let rows = entries.len().div_ceil(columns) as u32;
    let legend_h = line_h * (1 + rows) + 2 * s;
    let mut out = RgbImage::from_pixel(width, picture.height() + legend_h, Rgb([255, 255, 255]));
    image::imageops::replace(&mut out, picture, 0, 0);
    let top = picture.height() as i64 + s as i64;
    let black = Rgb([0, 0, 0]);
    draw_text(
        &mut out,
        2 * s as i64,
        top + s as i64,
        caption,
        s,
        black,
        None,
    );
    for (k, (entry, &id)) in entries.iter().zip(&classes).enumerate() {
        let col = (k % columns) as i64;
        let row = (k / columns) as i64 + 1;
        let x = col * entry_w as i64 + 2 * s as i64;
        let y = top + row * line_h as i64;
        let c = [
            x as f32 + swatch as f32 / 2.0,
            y as f32 + (crate::draw::GLYPH_H * s) as f32 / 2.0,
        ];
        let r = (crate::draw::GLYPH_H * s) as f32 / 2.0;
        fill_disc(&mut out, c, r + 1.0, black);
        fill_disc(&mut out, c, r, landmark_colour(taxonomy, id));
        draw_text(&mut out, x + swatch as i64, y, entry, s, black, None);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The overlay keeps the image on top, adds a legend strip below it with the
    /// caption and one entry per class, and draws each point in its class colour.
    #[test]
    fn the_overlay_has_the_image_above_a_legend() {
        let img = RgbImage::from_pixel(128, 128, Rgb([128, 128, 128]));
        let pts = [
            LandmarkPoint {
                landmark_id: 1,
                x_px: 30.5,
                y_px: 40.5,
                visibility: None,
            },
            LandmarkPoint {
                landmark_id: 26,
                x_px: 90.5,
                y_px: 100.5,
                visibility: None,
            },
        ];
        let ctu = Taxonomy::ctu();
        let out = draw_overlay(
            &img,
            &pts,
            &ctu,
            [20.0, 30.0, 110.0, 120.0],
            "pants 0.93",
            Labels::Short,
        );
        assert!(out.width() >= 128, "never narrower than the image");
        assert!(out.height() > 128, "a legend below");
        for p in &pts {
            assert_eq!(
                *out.get_pixel(p.x_px as u32, p.y_px as u32),
                landmark_colour(&ctu, p.landmark_id)
            );
        }
        // The legend strip is white where nothing is written (its right end).
        assert_eq!(
            *out.get_pixel(out.width() - 1, out.height() - 1),
            Rgb([255, 255, 255])
        );
        // With no labels, the picture part differs from the short-labelled one only by
        // the labels: fewer changed pixels.
        let none = draw_overlay(
            &img,
            &pts,
            &ctu,
            [20.0, 30.0, 110.0, 120.0],
            "pants 0.93",
            Labels::None,
        );
        let changed = |o: &RgbImage| {
            (0..128)
                .flat_map(|x| (0..128).map(move |y| (x, y)))
                .filter(|&(x, y)| *o.get_pixel(x, y) != Rgb([128, 128, 128]))
                .count()
        };
        assert!(changed(&out) > changed(&none));
    }
}
