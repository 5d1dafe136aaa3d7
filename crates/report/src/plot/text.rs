//! A bitmap backend with correct glyph placement: plotters 0.3.7's `ab_glyph` text drawing
//! ignores each glyph's left bearing and truncates the pen position to whole pixels, which
//! leaves visible gaps inside words ("Righ t"). [`CrispText`] wraps `BitMapBackend`, passes
//! every shape through, and lays out and rasterises text itself with `ab_glyph` from the
//! embedded font: sub-pixel pen positions, kerning, bearings, anchors and the four
//! rotations plotters uses.
//!
//! Text box: width = the sum of advances and kerning; height = ascent - descent; the baseline
//! is `ascent` below the top of the box.

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};
use plotters::backend::{BitMapBackend, DrawingBackend};
use plotters::style::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
};

use crate::error::ReportError;
use crate::plot::font::{FONT_FILE, FONT_TTF};

/// `BitMapBackend` with its own text rendering.
pub struct CrispText<'a> {
    inner: BitMapBackend<'a>,
    font: FontRef<'static>,
}

impl<'a> CrispText<'a> {
    /// Draws into `rgb` (`w * h * 3` bytes).
    pub fn with_buffer(rgb: &'a mut [u8], size: (u32, u32)) -> Result<Self, ReportError> {
        let font =
            FontRef::try_from_slice(FONT_TTF).map_err(|_| ReportError::Font { name: FONT_FILE })?;
        Ok(Self {
            inner: BitMapBackend::with_buffer(rgb, size),
            font,
        })
    }

    /// Width and height of `text` at `size_px`, in pixels (rounded up).
    fn measure(&self, text: &str, size_px: f64) -> (u32, u32) {
        let font = self.font.as_scaled(PxScale::from(size_px as f32));
        let mut width = 0.0f32;
        let mut prev = None;
        for c in text.chars() {
            let id = font.glyph_id(c);
            if let Some(p) = prev {
                width += font.kern(p, id);
            }
            width += font.h_advance(id);
            prev = Some(id);
        }
        (
            width.ceil().max(0.0) as u32,
            (font.ascent() - font.descent()).ceil().max(0.0) as u32,
        )
    }
}

type Error = <BitMapBackend<'static> as DrawingBackend>::ErrorType;

impl DrawingBackend for CrispText<'_> {
    type ErrorType = Error;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Error>> {
        self.inner.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Error>> {
        self.inner.present()
    }

    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Error>> {
        self.inner.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Error>> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Error>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Error>> {
        self.inner.draw_path(path, style)
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Error>> {
        self.inner.draw_circle(center, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Error>> {
        self.inner.fill_polygon(vert, style)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Error>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn estimate_text_size<TStyle: BackendTextStyle>(
        &self,
        text: &str,
        style: &TStyle,
    ) -> Result<(u32, u32), DrawingErrorKind<Error>> {
        Ok(self.measure(text, style.size()))
    }

    fn draw_text<TStyle: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &TStyle,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Error>> {
        let color = style.color();
        if color.alpha == 0.0 || text.is_empty() {
            return Ok(());
        }
        let size_px = style.size();
        let (width, height) = self.measure(text, size_px);
        let (width, height) = (width as i32, height as i32);
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0,
            HPos::Right => -width,
            HPos::Center => -width / 2,
        };
        let dy = match anchor.v_pos {
            VPos::Top => 0,
            VPos::Center => -height / 2,
            VPos::Bottom => -height,
        };
        let transform = style.transform();
        let scale = PxScale::from(size_px as f32);
        let font = self.font.as_scaled(scale);
        let ascent = font.ascent();
        // Coverage of every pixel of the unrotated text box, summed over glyphs (glyph boxes
        // may overlap by a pixel), then drawn once.
        let mut coverage: std::collections::BTreeMap<(i32, i32), f32> = Default::default();
        let mut caret = 0.0f32;
        let mut prev = None;
        for c in text.chars() {
            let id = font.glyph_id(c);
            if let Some(p) = prev {
                caret += font.kern(p, id);
            }
            prev = Some(id);
            let glyph = id.with_scale_and_position(scale, point(caret, ascent));
            caret += font.h_advance(id);
            if let Some(outlined) = self.font.outline_glyph(glyph) {
                let bounds = outlined.px_bounds();
                let (x0, y0) = (bounds.min.x as i32, bounds.min.y as i32);
                outlined.draw(|x, y, c| {
                    *coverage.entry((x0 + x as i32, y0 + y as i32)).or_default() += c;
                });
            }
        }
        for ((x, y), c) in coverage {
            let c = c.min(1.0);
            if c <= 0.0 {
                continue;
            }
            let (x, y) = transform.transform(x + dx, y + dy);
            self.inner.draw_pixel(
                (pos.0 + x, pos.1 + y),
                BackendColor {
                    alpha: color.alpha * f64::from(c),
                    rgb: color.rgb,
                },
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::*;
    use plotters::style::FontTransform;
    use plotters::style::text_anchor::Pos;

    /// The inked bounding box (x0, y0, x1, y1) of `text` drawn at `at` with `pos` and
    /// `transform` on a 200 x 200 canvas.
    fn ink_box(
        text: &str,
        at: (i32, i32),
        pos: Pos,
        transform: FontTransform,
    ) -> (u32, u32, u32, u32) {
        let (w, h) = (200u32, 200u32);
        let mut rgb = vec![255u8; (w * h * 3) as usize];
        {
            let root = CrispText::with_buffer(&mut rgb, (w, h))
                .unwrap()
                .into_drawing_area();
            let style = TextStyle::from(("sans-serif", 20).into_font())
                .color(&BLACK)
                .pos(pos)
                .transform(transform);
            root.draw(&Text::new(text.to_owned(), at, style)).unwrap();
            root.present().unwrap();
        }
        let inked: Vec<(u32, u32)> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| rgb[((y * w + x) * 3) as usize] < 128)
            .collect();
        let xs = inked.iter().map(|p| p.0);
        let ys = inked.iter().map(|p| p.1);
        (
            xs.clone().min().unwrap(),
            ys.clone().min().unwrap(),
            xs.max().unwrap(),
            ys.max().unwrap(),
        )
    }

    #[test]
    fn anchors_place_the_text_box() {
        let centre = Pos::new(HPos::Center, VPos::Center);
        let (x0, y0, x1, y1) = ink_box("Right", (100, 100), centre, FontTransform::None);
        // Centred on (100, 100) within 3 px (ink is inside the box; bearings are small).
        assert!(((x0 + x1) as i32 / 2 - 100).abs() <= 3, "{x0}..{x1}");
        assert!(((y0 + y1) as i32 / 2 - 100).abs() <= 4, "{y0}..{y1}");
        let left = Pos::new(HPos::Left, VPos::Top);
        let (lx0, ly0, _, _) = ink_box("Right", (20, 30), left, FontTransform::None);
        assert!(
            (20..=23).contains(&lx0) && (30..=35).contains(&ly0),
            "{lx0} {ly0}"
        );
        let right = Pos::new(HPos::Right, VPos::Top);
        let (_, _, rx1, _) = ink_box("Right", (150, 30), right, FontTransform::None);
        assert!((147..=150).contains(&rx1), "{rx1}");
    }

    #[test]
    fn rotated_text_is_vertical() {
        let centre = Pos::new(HPos::Center, VPos::Center);
        let (x0, y0, x1, y1) = ink_box("Right", (100, 100), centre, FontTransform::Rotate270);
        assert!(y1 - y0 > 2 * (x1 - x0), "{x0},{y0} {x1},{y1}");
    }

    #[test]
    fn measure_matches_font_metrics() {
        let mut rgb = vec![255u8; 3];
        let backend = CrispText::with_buffer(&mut rgb, (1, 1)).unwrap();
        let (w, h) = backend.measure("", 16.0);
        assert_eq!(w, 0);
        // DejaVu Sans: ascent - descent = 1.164 em (2384 units of 2048 in hhea);
        // ab_glyph scales so that ascent - descent = the pixel size: 16 px.
        assert_eq!(h, 16);
        let (w2, _) = backend.measure("ii", 16.0);
        let (w1, _) = backend.measure("i", 16.0);
        assert!(w2 > w1);
    }
}
