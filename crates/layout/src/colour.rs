//! One colour per landmark class, the same in every overlay: the PNGs, the Foxglove
//! annotations and the report's grid, so that one legend reads them all.

/// The colour of landmark class `landmark_id` (1-based, as `garm_taxonomy` numbers
/// them), RGB: hues a golden-ratio turn apart (`id x 0.618...` of the wheel), so that
/// neighbouring ids, which are often neighbouring landmarks (`right-sleeve-inner`,
/// `right-sleeve-outer`), get far-apart hues; saturation 0.85, value 1.0 for even ids and
/// 0.85 for odd ones.
pub fn landmark_rgb(landmark_id: usize) -> [u8; 3] {
    let h = (landmark_id as f32 * 0.618_034).fract();
    let v = if landmark_id.is_multiple_of(2) {
        1.0
    } else {
        0.85
    };
    hsv(h, 0.85, v).map(|u| u.round() as u8)
}

/// The colour of landmark class `landmark_id` of `taxonomy`: the class's own `colour`
/// when the taxonomy gives one, else [`landmark_rgb`] of the id.
pub fn class_rgb(taxonomy: &garm_taxonomy::Taxonomy, landmark_id: usize) -> [u8; 3] {
    landmark_id
        .checked_sub(1)
        .and_then(|i| taxonomy.landmarks.get(i))
        .and_then(|l| l.colour)
        .unwrap_or_else(|| landmark_rgb(landmark_id))
}

/// HSV (each in `[0, 1]`, hue wrapping) to RGB in 0-255 units.
pub fn hsv(h: f32, s: f32, v: f32) -> [f32; 3] {
    let h6 = (h - h.floor()) * 6.0;
    let c = v * s;
    let x = c * (1.0 - ((h6 % 2.0) - 1.0).abs());
    let m = v - c;
    let (r, g, b) = match h6 as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    [(r + m) * 255.0, (g + m) * 255.0, (b + m) * 255.0]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A taxonomy's own colour wins; a class without one gets the id's hue.
    #[test]
    fn a_class_colour_comes_from_the_taxonomy_first() {
        let mut t = garm_taxonomy::Taxonomy::ctu();
        t.landmarks[1].colour = Some([1, 2, 3]);
        assert_eq!(class_rgb(&t, 2), [1, 2, 3]);
        assert_eq!(class_rgb(&t, 1), landmark_rgb(1));
        assert_eq!(class_rgb(&t, 0), landmark_rgb(0), "background: the id's");
    }

    /// By hand: id 1 has hue 0.618 (x 6 = 3.708, the blue-cyan sextant 3), value 0.85:
    /// c = 0.7225, x = c (1 - |3.708 mod 2 - 1|) = 0.7225 x 0.292 = 0.211, m = 0.1275;
    /// (r, g, b) = (m, x + m, c + m) = (0.1275, 0.3385, 0.85) x 255 = (33, 86, 217).
    #[test]
    fn a_colour_by_hand_and_27_distinct() {
        let [r, g, b] = landmark_rgb(1);
        assert_eq!(r, 33);
        assert!((85..=87).contains(&g), "{g}");
        assert_eq!(b, 217);
        let mut all: Vec<[u8; 3]> = (1..=27).map(landmark_rgb).collect();
        all.sort();
        all.dedup();
        assert_eq!(all.len(), 27);
    }
}
