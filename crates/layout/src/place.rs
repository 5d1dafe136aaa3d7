//! Point sizes and label placement: [`point_radius_px`] and [`place_labels`].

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

    /// The pixels a disc of radius `r` around `c` can touch: from `floor(c - r)`,
    /// `ceil(2 r) + 1` wide and high.
    pub fn disc(c: [f32; 2], r: f32) -> LabelBox {
        LabelBox {
            x: (c[0] - r).floor() as i64,
            y: (c[1] - r).floor() as i64,
            w: (2.0 * r).ceil() as u32 + 1,
            h: (2.0 * r).ceil() as u32 + 1,
        }
    }

    /// Whether the box comes within `r` pixels of the point `c` (the box of the disc).
    pub fn touches_disc(&self, c: [f32; 2], r: f32) -> bool {
        self.overlaps(&LabelBox::disc(c, r))
    }
}

/// Radius of a landmark's disc on a `width` x `height` image: 0.8 % of the shorter side,
/// at least 1.5 px and at most 12 px, so that at 128 px a point covers a few pixels of
/// the garment and on a 1280 x 1024 photo it is still seen.
pub fn point_radius_px(width: u32, height: u32) -> f32 {
    (width.min(height) as f32 * 0.008).clamp(1.5, 12.0)
}

/// Places one label of size `sizes[i]` beside each point `points[i]` (disc radius
/// `radius`) on a `canvas` (width, height): the first of eight positions around the
/// point (right, left, above, below, then the diagonals), at the disc's edge and then
/// twice as far, whose box stays on the canvas, overlaps no label placed before and no
/// box of `occupied` (a legend, a caption), and covers no point's disc. `None` where no
/// position fits (the legend still names the class). Points are labelled in the order
/// given, so put the ones that matter most first.
pub fn place_labels(
    points: &[[f32; 2]],
    sizes: &[(u32, u32)],
    radius: f32,
    canvas: (u32, u32),
    occupied: &[LabelBox],
) -> Vec<Option<LabelBox>> {
    let mut placed: Vec<LabelBox> = occupied.to_vec();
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

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(state: &mut u64) -> f32 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*state >> 40) as f32 / (1u64 << 24) as f32
    }

    /// A crowded case: 30 points in a 128-px image, labels of a one- or two-digit key
    /// (5 or 11 px wide, 9 high, as the PNG overlay's font draws them), and a legend box
    /// in the top-left corner. No two placed labels overlap, none covers the legend or a
    /// point, each lies on the canvas, and most points get one (the rest are named by
    /// the legend only).
    #[test]
    fn crowded_labels_never_overlap_and_stay_on_the_image() {
        let mut seed = 7;
        let points: Vec<[f32; 2]> = (0..30)
            .map(|_| [20.0 + 88.0 * lcg(&mut seed), 20.0 + 88.0 * lcg(&mut seed)])
            .collect();
        let sizes: Vec<(u32, u32)> = (0..30)
            .map(|i| (if i % 27 + 1 < 10 { 5 } else { 11 }, 9))
            .collect();
        let legend = LabelBox {
            x: 0,
            y: 0,
            w: 30,
            h: 12,
        };
        let r = point_radius_px(128, 128);
        let boxes = place_labels(&points, &sizes, r, (128, 128), &[legend]);
        let placed: Vec<LabelBox> = boxes.iter().flatten().copied().collect();
        for (i, a) in placed.iter().enumerate() {
            assert!(a.inside(128, 128), "{a:?}");
            assert!(!a.overlaps(&legend), "{a:?} covers the legend");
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
    /// edge it goes left: x = 95 - 5 - 9 = 81. With the right-hand spot occupied it goes
    /// left too: x = 50 - 5 - 9 = 36.
    #[test]
    fn a_label_goes_right_of_its_point_unless_something_is_there() {
        let b = place_labels(&[[50.0, 50.0]], &[(9, 9)], 3.0, (100, 100), &[]);
        let right = LabelBox {
            x: 55,
            y: 46,
            w: 9,
            h: 9,
        };
        assert_eq!(b, vec![Some(right)]);
        let b = place_labels(&[[95.0, 50.0]], &[(9, 9)], 3.0, (100, 100), &[]);
        assert_eq!(b[0].unwrap().x, 81);
        let b = place_labels(&[[50.0, 50.0]], &[(9, 9)], 3.0, (100, 100), &[right]);
        assert_eq!(b[0].unwrap().x, 36);
    }

    /// A label that fits nowhere (wider than the canvas) is left out, not clipped.
    #[test]
    fn a_label_that_fits_nowhere_is_left_out() {
        let b = place_labels(&[[10.0, 10.0]], &[(40, 5)], 1.5, (32, 32), &[]);
        assert_eq!(b, vec![None]);
    }

    #[test]
    fn points_are_sized_to_the_image() {
        assert_eq!(point_radius_px(128, 128), 1.5);
        // 0.8 % of 1024 = 8.192.
        assert!((point_radius_px(1280, 1024) - 8.192).abs() < 1e-4);
        assert_eq!(point_radius_px(8000, 6000), 12.0);
    }
}
