//! Drawing a sample for `garm-data show`: landmarks (one colour per landmark class,
//! with their names), the garment box and the class label, with small primitives
//! (lines, discs, rectangles, text in an embedded 5x7 bitmap font) for reuse.

use image::{Rgb, RgbImage};

/// Glyph width and height of the embedded font, in font pixels.
pub const GLYPH_W: u32 = 5;
/// Glyph height of the embedded font, in font pixels.
pub const GLYPH_H: u32 = 7;

/// The embedded 5x7 font, drawn by hand: letters in both cases, digits and
/// ` #%()+,-./:=_`, sorted by character. Each row is 5 bits, the most significant
/// bit leftmost. Other characters are drawn as a box (the `?` entry).
#[rustfmt::skip]
const FONT: &[(char, [u8; 7])] = &[
    (' ', [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000]),
    ('#', [0b01010, 0b01010, 0b11111, 0b01010, 0b11111, 0b01010, 0b01010]),
    ('%', [0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011]),
    ('(', [0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010]),
    (')', [0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000]),
    ('+', [0b00000, 0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0b00000]),
    (',', [0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b00100, 0b01000]),
    ('-', [0b00000, 0b00000, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000]),
    ('.', [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100]),
    ('/', [0b00000, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b00000]),
    ('0', [0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110]),
    ('1', [0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110]),
    ('2', [0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111]),
    ('3', [0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110]),
    ('4', [0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010]),
    ('5', [0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110]),
    ('6', [0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110]),
    ('7', [0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000]),
    ('8', [0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110]),
    ('9', [0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100]),
    (':', [0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b01100, 0b00000]),
    ('=', [0b00000, 0b00000, 0b11111, 0b00000, 0b11111, 0b00000, 0b00000]),
    ('?', [0b11111, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b11111]),
    ('A', [0b01110, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001]),
    ('B', [0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110]),
    ('C', [0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110]),
    ('D', [0b11100, 0b10010, 0b10001, 0b10001, 0b10001, 0b10010, 0b11100]),
    ('E', [0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111]),
    ('F', [0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000]),
    ('G', [0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111]),
    ('H', [0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001]),
    ('I', [0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110]),
    ('J', [0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100]),
    ('K', [0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001]),
    ('L', [0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111]),
    ('M', [0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001]),
    ('N', [0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001]),
    ('O', [0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110]),
    ('P', [0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000]),
    ('Q', [0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101]),
    ('R', [0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001]),
    ('S', [0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110]),
    ('T', [0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100]),
    ('U', [0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110]),
    ('V', [0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100]),
    ('W', [0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010]),
    ('X', [0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001]),
    ('Y', [0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100, 0b00100]),
    ('Z', [0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111]),
    ('_', [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b11111]),
    ('a', [0b00000, 0b00000, 0b01110, 0b00001, 0b01111, 0b10001, 0b01111]),
    ('b', [0b10000, 0b10000, 0b11110, 0b10001, 0b10001, 0b10001, 0b11110]),
    ('c', [0b00000, 0b00000, 0b01110, 0b10000, 0b10000, 0b10001, 0b01110]),
    ('d', [0b00001, 0b00001, 0b01111, 0b10001, 0b10001, 0b10001, 0b01111]),
    ('e', [0b00000, 0b00000, 0b01110, 0b10001, 0b11111, 0b10000, 0b01110]),
    ('f', [0b00110, 0b01001, 0b01000, 0b11100, 0b01000, 0b01000, 0b01000]),
    ('g', [0b00000, 0b01111, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110]),
    ('h', [0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001]),
    ('i', [0b00100, 0b00000, 0b01100, 0b00100, 0b00100, 0b00100, 0b01110]),
    ('j', [0b00010, 0b00000, 0b00110, 0b00010, 0b00010, 0b10010, 0b01100]),
    ('k', [0b10000, 0b10000, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010]),
    ('l', [0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110]),
    ('m', [0b00000, 0b00000, 0b11010, 0b10101, 0b10101, 0b10001, 0b10001]),
    ('n', [0b00000, 0b00000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001]),
    ('o', [0b00000, 0b00000, 0b01110, 0b10001, 0b10001, 0b10001, 0b01110]),
    ('p', [0b00000, 0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000]),
    ('q', [0b00000, 0b01111, 0b10001, 0b10001, 0b01111, 0b00001, 0b00001]),
    ('r', [0b00000, 0b00000, 0b10110, 0b11001, 0b10000, 0b10000, 0b10000]),
    ('s', [0b00000, 0b00000, 0b01111, 0b10000, 0b01110, 0b00001, 0b11110]),
    ('t', [0b01000, 0b01000, 0b11100, 0b01000, 0b01000, 0b01001, 0b00110]),
    ('u', [0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b10011, 0b01101]),
    ('v', [0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100]),
    ('w', [0b00000, 0b00000, 0b10001, 0b10001, 0b10101, 0b10101, 0b01010]),
    ('x', [0b00000, 0b00000, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001]),
    ('y', [0b00000, 0b10001, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110]),
    ('z', [0b00000, 0b00000, 0b11111, 0b00010, 0b00100, 0b01000, 0b11111]),
];

fn glyph(c: char) -> [u8; 7] {
    match FONT.binary_search_by(|(k, _)| k.cmp(&c)) {
        Ok(i) => FONT[i].1,
        Err(_) => FONT[FONT.binary_search_by(|(k, _)| k.cmp(&'?')).unwrap_or(0)].1,
    }
}

/// The colour of a landmark class id of `taxonomy`, the same in every overlay
/// (`garm_layout::class_rgb`).
pub fn landmark_colour(taxonomy: &garm_taxonomy::Taxonomy, landmark_id: usize) -> Rgb<u8> {
    Rgb(garm_layout::class_rgb(taxonomy, landmark_id))
}

fn put(img: &mut RgbImage, x: i64, y: i64, colour: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, colour);
    }
}

/// Fills the disc of radius `r` (pixels) around `c` (continuous pixel coordinates):
/// every pixel whose centre lies within `r` of `c`.
pub fn fill_disc(img: &mut RgbImage, c: [f32; 2], r: f32, colour: Rgb<u8>) {
    let (x0, x1) = (
        (c[0] - r - 1.0).floor() as i64,
        (c[0] + r + 1.0).ceil() as i64,
    );
    let (y0, y1) = (
        (c[1] - r - 1.0).floor() as i64,
        (c[1] + r + 1.0).ceil() as i64,
    );
    for y in y0..=y1 {
        for x in x0..=x1 {
            let dx = x as f32 + 0.5 - c[0];
            let dy = y as f32 + 0.5 - c[1];
            if dx * dx + dy * dy <= r * r {
                put(img, x, y, colour);
            }
        }
    }
}

/// Draws a line of the given thickness (pixels) from `a` to `b`.
pub fn draw_line(img: &mut RgbImage, a: [f32; 2], b: [f32; 2], colour: Rgb<u8>, thickness: f32) {
    let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let steps = (len * 2.0).ceil().max(1.0) as usize;
    let r = (thickness * 0.5).max(0.5);
    for k in 0..=steps {
        let t = k as f32 / steps as f32;
        let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
        fill_disc(img, p, r, colour);
    }
}

/// Draws the outline of the box `[x1, y1, x2, y2]`.
pub fn draw_rect(img: &mut RgbImage, box_px: [f32; 4], colour: Rgb<u8>, thickness: f32) {
    let [x1, y1, x2, y2] = box_px;
    for (a, b) in [
        ([x1, y1], [x2, y1]),
        ([x2, y1], [x2, y2]),
        ([x2, y2], [x1, y2]),
        ([x1, y2], [x1, y1]),
    ] {
        draw_line(img, a, b, colour, thickness);
    }
}

/// Fills the axis-aligned rectangle of pixels `[x, x + w) x [y, y + h)`.
pub fn fill_rect(img: &mut RgbImage, x: i64, y: i64, w: u32, h: u32, colour: Rgb<u8>) {
    for yy in y..y + h as i64 {
        for xx in x..x + w as i64 {
            put(img, xx, yy, colour);
        }
    }
}

/// Size in pixels of `text` drawn at `scale` (one font pixel = `scale` pixels, one
/// font pixel of spacing between glyphs).
pub fn text_size(text: &str, scale: u32) -> (u32, u32) {
    let n = text.chars().count() as u32;
    let w = if n == 0 { 0 } else { n * (GLYPH_W + 1) - 1 };
    (w * scale, GLYPH_H * scale)
}

/// Draws `text` with its top-left corner at `(x, y)`; with a `background`, first
/// fills the text box grown by `scale` pixels. Returns the drawn width in pixels.
pub fn draw_text(
    img: &mut RgbImage,
    x: i64,
    y: i64,
    text: &str,
    scale: u32,
    colour: Rgb<u8>,
    background: Option<Rgb<u8>>,
) -> u32 {
    let (w, h) = text_size(text, scale);
    if let Some(bg) = background {
        let s = scale as i64;
        fill_rect(img, x - s, y - s, w + 2 * scale, h + 2 * scale, bg);
    }
    for (i, c) in text.chars().enumerate() {
        let rows = glyph(c);
        let gx = x + (i as u32 * (GLYPH_W + 1) * scale) as i64;
        for (ry, bits) in rows.iter().enumerate() {
            for rx in 0..GLYPH_W {
                if bits >> (GLYPH_W - 1 - rx) & 1 == 1 {
                    fill_rect(
                        img,
                        gx + (rx * scale) as i64,
                        y + (ry as u32 * scale) as i64,
                        scale,
                        scale,
                        colour,
                    );
                }
            }
        }
    }
    w
}

/// Line and font scale for an image: 1 up to ~450 px on the short side, then one
/// more per 300 px.
pub fn scale_for(img: &RgbImage) -> u32 {
    (img.width().min(img.height()) / 300).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn landmark_colours_are_distinct() {
        let ctu = garm_taxonomy::Taxonomy::ctu();
        let colours: Vec<Rgb<u8>> = (1..=27).map(|id| landmark_colour(&ctu, id)).collect();
        for i in 0..27 {
            for j in i + 1..27 {
                assert_ne!(colours[i], colours[j], "ids {} and {}", i + 1, j + 1);
            }
        }
    }

    #[test]
    fn text_uses_the_font_bitmap() {
        // "-" is a full middle row: at scale 1 from (2, 2), row 3 (y = 5) x = 2..=6.
        let mut img = RgbImage::new(10, 10);
        let w = draw_text(&mut img, 2, 2, "-", 1, Rgb([255, 255, 255]), None);
        assert_eq!(w, 5);
        for x in 2..7 {
            assert_eq!(img.get_pixel(x, 5).0, [255, 255, 255]);
        }
        assert_eq!(img.get_pixel(4, 4).0, [0, 0, 0]);
        assert_eq!(text_size("ab", 2), (22, 14));
        // Every glyph row fits in 5 bits and the table is sorted for binary search.
        assert!(FONT.iter().all(|(_, rows)| rows.iter().all(|r| *r < 32)));
        assert!(FONT.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn both_cases_have_their_own_glyphs() {
        // Every ASCII letter is in the table (not the `?` box), and each upper-case
        // letter differs from its lower-case one: the short keys (`LSO`) read as keys.
        let unknown = glyph('?');
        for c in ('a'..='z').chain('A'..='Z') {
            assert_ne!(glyph(c), unknown, "{c}");
        }
        for c in 'a'..='z' {
            assert_ne!(glyph(c), glyph(c.to_ascii_uppercase()), "{c}");
        }
        // `L` is a left column and a full bottom row: at scale 1 from (0, 0), x = 0 is lit
        // on rows 0..=6 and row 6 on x = 0..=4, nothing else.
        let mut img = RgbImage::new(6, 8);
        draw_text(&mut img, 0, 0, "L", 1, Rgb([255, 255, 255]), None);
        let lit: usize = img.pixels().filter(|p| p.0 == [255, 255, 255]).count();
        assert_eq!(lit, 7 + 4);
        assert_eq!(img.get_pixel(4, 6).0, [255, 255, 255]);
        assert_eq!(img.get_pixel(1, 5).0, [0, 0, 0]);
    }
}
