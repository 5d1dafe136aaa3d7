//! Colours, font sizes and small drawing helpers shared by the plots.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::ablation::Ablation;
use crate::plot::DrawResult;
use crate::plot::font::FAMILY;

/// Font size of plot titles, pixels.
pub const TITLE_PX: u32 = 22;
/// Font size of axis descriptions and legends, pixels.
pub const LABEL_PX: u32 = 16;
/// Font size of tick labels and bar values, pixels.
pub const TICK_PX: u32 = 13;

/// The colour of an ablation in every plot, from the colour-blind-safe Okabe-Ito palette.
pub fn ablation_color(a: Ablation) -> RGBColor {
    match a {
        Ablation::Base => RGBColor(0, 114, 178),
        Ablation::Sc => RGBColor(230, 159, 0),
        Ablation::Bridge => RGBColor(0, 158, 115),
        Ablation::Ad => RGBColor(204, 121, 167),
    }
}

/// `c` mixed with white: `amount` 0 gives `c`, 1 white. Used for the paper's bars, so that
/// no plot depends on alpha blending.
pub fn lighten(c: RGBColor, amount: f64) -> RGBColor {
    let mix = |v: u8| (f64::from(v) + (255.0 - f64::from(v)) * amount).round() as u8;
    RGBColor(mix(c.0), mix(c.1), mix(c.2))
}

/// A text style of the plot font.
pub fn text(size_px: u32) -> TextStyle<'static> {
    TextStyle::from((FAMILY, size_px).into_font()).color(&BLACK)
}

/// A text style anchored at `h`/`v`.
pub fn anchored(size_px: u32, h: HPos, v: VPos) -> TextStyle<'static> {
    text(size_px).pos(Pos::new(h, v))
}

/// Writes `message` in the middle of `area` (for plots without data).
pub fn no_data<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, message: &str) -> DrawResult<DB> {
    let (w, h) = area.dim_in_pixel();
    area.draw(&Text::new(
        message.to_owned(),
        (w as i32 / 2, h as i32 / 2),
        anchored(LABEL_PX, HPos::Center, VPos::Center),
    ))
}

/// The colour of landmark class `landmark_id` (1-based) of `taxonomy`:
/// `garm_layout::class_rgb`, the colour every overlay of the workspace gives it.
pub fn landmark_color(taxonomy: &garm_taxonomy::Taxonomy, landmark_id: usize) -> RGBColor {
    let [r, g, b] = garm_layout::class_rgb(taxonomy, landmark_id);
    RGBColor(r, g, b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lighten_mixes_with_white() {
        assert_eq!(lighten(RGBColor(0, 100, 255), 0.0), RGBColor(0, 100, 255));
        // 0 + 255 * 0.5 = 127.5 -> 128; 100 + 155 * 0.5 = 177.5 -> 178.
        assert_eq!(lighten(RGBColor(0, 100, 255), 0.5), RGBColor(128, 178, 255));
        assert_eq!(lighten(RGBColor(0, 0, 0), 1.0), WHITE);
    }

    #[test]
    fn landmark_colours_are_distinct() {
        let colours: std::collections::BTreeSet<(u8, u8, u8)> = (1..=27)
            .map(|i| landmark_color(garm_taxonomy::Taxonomy::ctu_ref(), i).rgb())
            .collect();
        assert_eq!(colours.len(), 27);
    }
}
