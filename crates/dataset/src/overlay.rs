//! Overlays a person can read: landmark points sized to the image, short labels placed
//! where they overlap neither each other nor any point and stay on the image, and a
//! legend below the image mapping colours and keys to landmark names, with the garment's
//! class, score and box in one caption.
//!
//! The key of a landmark is its class id (`garm_taxonomy::landmark_name`), the same on
//! every image, so that one legend reads them all.

use image::{Rgb, RgbImage};

use crate::draw::{draw_rect, draw_text, fill_disc, fill_rect, landmark_colour, text_size};
use crate::sample::LandmarkPoint;

/// What is written beside each point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Labels {
    /// Nothing: points only (the legend still maps colours to names).
    None,
    /// The landmark's key, its class id (`12`), explained in the legend.
    #[default]
    Short,
    /// The landmark's full name (`left-sleeve-outer`).
    Full,
}

/// A label's box on the canvas, pixels: top-left corner and size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LabelBox {
    /// Left edge.
    pub x: i64,
    /// Top edge.
    pub y: i64,
    /// Width.
    pub w: u32,
    /// Height.
    pub h: u32,
}

impl LabelBox {
    /// Whether the two boxes share a pixel.
    pub fn overlaps(&self, o: &LabelBox) -> bool {
        self.x < o.x + o.w as i64
            && o.x < self.x + self.w as i64
            && self.y < o.y + o.h as i64
            && o.y < self.y + self.h as i64
    }

    /// Whether the box lies wholly inside a `width` x `height` canvas.
    pub fn inside(&self, width: u32, height: u32) -> bool {
        self.x >= 0
            && self.y >= 0
            && self.x + self.w as i64 <= width as i64
            && self.y + self.h as i64 <= height as i64
    }

    /// Whether the box comes within `r` pixels of the point `c` (the box of the disc).
    fn touches_disc(&self, c: [f32; 2], r: f32) -> bool {
        let disc = LabelBox {
            x: (c[0] - r).floor() as i64,
            y: (c[1] - r).floor() as i64,
            w: (2.0 * r).ceil() as u32 + 1,
            h: (2.0 * r).ceil() as u32 + 1,
        };
        self.overlaps(&disc)
    }
}

/// Radius of a landmark's disc on a `width` x `height` image: 0.8 % of the shorter side,
/// at least 1.5 px and at most 12 px, so that at 128 px a point covers a few pixels of
/// the garment and on a 1280 x 1024 photo it is still seen.
pub fn point_radius_px(width: u32, height: u32) -> f32 {
    (width.min(height) as f32 * 0.008).clamp(1.5, 12.0)
}

/// Font scale of labels and legend: 1 up to 599 px on the shorter side, then one more
/// per 300 px ([`crate::draw::scale_for`]'s rule).
pub fn font_scale(width: u32, height: u32) -> u32 {
    (width.min(height) / 300).max(1)
}

/// Places one label of size `sizes[i]` beside each point `points[i]` (disc radius
/// `radius`) on a `canvas` (width, height): the first of eight positions around the
/// point (right, left, above, below, then the diagonals), at the disc's edge and then
/// twice as far, whose box stays on the canvas, overlaps no label placed before and
/// covers no point's disc. `None` where no position fits (the legend still names the
/// class). Points are labelled in the order given.
pub fn place_labels(
    points: &[[f32; 2]],
    sizes: &[(u32, u32)],
    radius: f32,
    canvas: (u32, u32),
) -> Vec<Option<LabelBox>> {
    let mut placed: Vec<LabelBox> = Vec::new();
    points
        .iter()
        .zip(sizes)
        .map(|(&c, &(w, h))| {
            let found = candidates(c, (w, h), radius).find(|b| {
                b.inside(canvas.0, canvas.1)
                    && !placed.iter().any(|p| p.overlaps(b))
                    && !points.iter().any(|&o| b.touches_disc(o, radius))
            });
            placed.extend(found);
            found
        })
        .collect()
}

/// The label positions tried around the point `c`, nearest first.
fn candidates(c: [f32; 2], (w, h): (u32, u32), radius: f32) -> impl Iterator<Item = LabelBox> {
    let (wf, hf) = (w as f32, h as f32);
    [1.0f32, 2.0].into_iter().flat_map(move |k| {
        let gap = k * (radius + 2.0);
        let right = c[0] + gap;
        let left = c[0] - gap - wf;
        let mid_x = c[0] - wf / 2.0;
        let mid_y = c[1] - hf / 2.0;
        let above = c[1] - gap - hf;
        let below = c[1] + gap;
        [
            (right, mid_y),
            (left, mid_y),
            (mid_x, above),
            (mid_x, below),
            (right, above),
            (left, above),
            (right, below),
            (left, below),
        ]
        .map(|(x, y)| LabelBox {
            x: x.round() as i64,
            y: y.round() as i64,
            w,
            h,
        })
    })
}

/// The text of a landmark's label.
fn label_text(landmark_id: usize, labels: Labels) -> String {
    match labels {
        Labels::None => String::new(),
        Labels::Short => landmark_id.to_string(),
        Labels::Full => garm_taxonomy::landmark_name(landmark_id)
            .unwrap_or("?")
            .to_string(),
    }
}

/// The overlay: the image with the garment box (yellow), each landmark as a disc in its
/// class colour with a black rim and its label, and below the image a legend strip: the
/// `caption` (garment class, score, box) on its first line, then one entry per landmark
/// class present (its disc, key and name). Returns a new image as wide as the image (or
/// the widest legend entry) and taller by the legend.
pub fn draw_overlay(
    image: &RgbImage,
    landmarks: &[LandmarkPoint],
    box_px: [f32; 4],
    caption: &str,
    labels: Labels,
) -> RgbImage {
    let (w, h) = image.dimensions();
    let s = font_scale(w, h);
    let r = point_radius_px(w, h);
    let mut picture = image.clone();
    draw_rect(&mut picture, box_px, Rgb([255, 220, 0]), (r / 2.0).max(1.0));
    draw_points_and_labels(&mut picture, landmarks, r, s, labels);
    with_legend(&picture, landmarks, caption, s)
}

fn draw_points_and_labels(
    img: &mut RgbImage,
    landmarks: &[LandmarkPoint],
    r: f32,
    s: u32,
    labels: Labels,
) {
    let black = Rgb([0, 0, 0]);
    let points: Vec<[f32; 2]> = landmarks.iter().map(|p| [p.x_px, p.y_px]).collect();
    if labels != Labels::None {
        let texts: Vec<String> = landmarks
            .iter()
            .map(|p| label_text(p.landmark_id, labels))
            .collect();
        // Each label's box is its text grown by the background margin (`s` each side).
        let sizes: Vec<(u32, u32)> = texts
            .iter()
            .map(|t| {
                let (tw, th) = text_size(t, s);
                (tw + 2 * s, th + 2 * s)
            })
            .collect();
        let boxes = place_labels(&points, &sizes, r, img.dimensions());
        for ((b, text), p) in boxes.iter().zip(&texts).zip(landmarks) {
            if let Some(b) = b {
                let colour = landmark_colour(p.landmark_id);
                fill_rect(img, b.x, b.y, b.w, b.h, Rgb([20, 20, 20]));
                draw_text(img, b.x + s as i64, b.y + s as i64, text, s, colour, None);
            }
        }
    }
    let rim = (r / 3.0).max(1.0);
    for (c, p) in points.iter().zip(landmarks) {
        fill_disc(img, *c, r + rim, black);
        fill_disc(img, *c, r, landmark_colour(p.landmark_id));
    }
}

/// `picture` above a white legend strip: `caption`, then `key name` entries in columns.
fn with_legend(picture: &RgbImage, landmarks: &[LandmarkPoint], caption: &str, s: u32) -> RgbImage {
    let mut classes: Vec<usize> = landmarks.iter().map(|p| p.landmark_id).collect();
    classes.sort_unstable();
    classes.dedup();
    let entries: Vec<String> = classes
        .iter()
        .map(|&id| format!("{id} {}", garm_taxonomy::landmark_name(id).unwrap_or("?")))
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
        fill_disc(&mut out, c, r, landmark_colour(id));
        draw_text(&mut out, x + swatch as i64, y, entry, s, black, None);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(state: &mut u64) -> f32 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*state >> 40) as f32 / (1u64 << 24) as f32
    }

    /// A crowded case: 30 points in a 128-px image, key labels of one or two digits. No
    /// two placed labels overlap, each lies on the canvas and covers no point, and most
    /// points get one (the rest are named by the legend only).
    #[test]
    fn crowded_labels_never_overlap_and_stay_on_the_image() {
        let mut seed = 7;
        let points: Vec<[f32; 2]> = (0..30)
            .map(|_| [20.0 + 88.0 * lcg(&mut seed), 20.0 + 88.0 * lcg(&mut seed)])
            .collect();
        let sizes: Vec<(u32, u32)> = (0..30)
            .map(|i| {
                let (w, h) = text_size(&(i % 27 + 1).to_string(), 1);
                (w + 2, h + 2)
            })
            .collect();
        let r = point_radius_px(128, 128);
        let boxes = place_labels(&points, &sizes, r, (128, 128));
        let placed: Vec<LabelBox> = boxes.iter().flatten().copied().collect();
        for (i, a) in placed.iter().enumerate() {
            assert!(a.inside(128, 128), "{a:?}");
            for b in &placed[i + 1..] {
                assert!(!a.overlaps(b), "{a:?} {b:?}");
            }
            for &p in &points {
                assert!(!a.touches_disc(p, r), "{a:?} covers the point {p:?}");
            }
        }
        assert!(placed.len() >= 15, "only {} of 30 placed", placed.len());
    }

    /// By hand: a 9 x 9 label beside a point at (50, 50), radius 3: first to the right at
    /// gap 3 + 2 = 5, so x = 55 and y = 50 - 4.5 = 45.5, rounded to 46. Against the right
    /// edge it goes left: x = 95 - 5 - 9 = 81.
    #[test]
    fn a_label_goes_right_of_its_point_unless_the_edge_is_there() {
        let b = place_labels(&[[50.0, 50.0]], &[(9, 9)], 3.0, (100, 100));
        assert_eq!(
            b,
            vec![Some(LabelBox {
                x: 55,
                y: 46,
                w: 9,
                h: 9
            })]
        );
        let b = place_labels(&[[95.0, 50.0]], &[(9, 9)], 3.0, (100, 100));
        assert_eq!(b[0].unwrap().x, 81);
    }

    #[test]
    fn points_are_sized_to_the_image() {
        assert_eq!(point_radius_px(128, 128), 1.5);
        // 0.8 % of 1024 = 8.192.
        assert!((point_radius_px(1280, 1024) - 8.192).abs() < 1e-4);
        assert_eq!(point_radius_px(8000, 6000), 12.0);
    }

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
            },
            LandmarkPoint {
                landmark_id: 26,
                x_px: 90.5,
                y_px: 100.5,
            },
        ];
        let out = draw_overlay(
            &img,
            &pts,
            [20.0, 30.0, 110.0, 120.0],
            "pants 0.93",
            Labels::Short,
        );
        assert!(out.width() >= 128, "never narrower than the image");
        assert!(out.height() > 128, "a legend below");
        for p in &pts {
            assert_eq!(
                *out.get_pixel(p.x_px as u32, p.y_px as u32),
                landmark_colour(p.landmark_id)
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
