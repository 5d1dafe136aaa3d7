//! The report's plots, drawn with plotters onto any backend: PNG (bitmap backend into memory,
//! with our own text rasteriser [`text::CrispText`], encoded by the `image` crate) and SVG.
//! Text uses the embedded DejaVu Sans ([`font`]), so the PNG bytes do not depend on the fonts
//! of the machine.

pub mod balance;
pub mod bars;
pub mod curves;
pub mod font;
pub mod grid;
pub mod real;
pub mod style;
pub mod text;
pub mod ticks;

use image::ImageEncoder;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::ReportError;

/// A result of drawing on backend `DB`.
pub type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A plot that can be drawn on any plotters backend.
pub trait Plot {
    /// The file stem (`loss` for `loss.png` and `loss.svg`).
    fn name(&self) -> &'static str;
    /// Width and height in pixels.
    fn size(&self) -> (u32, u32);
    /// Draws the whole plot on `root`, which covers [`Self::size`].
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// Draws `plot` into an RGB buffer and encodes it as PNG.
pub fn render_png<P: Plot>(plot: &P) -> Result<Vec<u8>, ReportError> {
    font::register()?;
    let (w, h) = plot.size();
    let mut rgb = vec![255u8; w as usize * h as usize * 3];
    {
        let root = text::CrispText::with_buffer(&mut rgb, (w, h))?.into_drawing_area();
        plot.draw(&root)
            .and_then(|()| root.present())
            .map_err(|e| ReportError::plot(plot.name(), e))?;
    }
    encode_png(plot.name(), &rgb, w, h)
}

/// Draws `plot` as an SVG document.
pub fn render_svg<P: Plot>(plot: &P) -> Result<String, ReportError> {
    font::register()?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, plot.size()).into_drawing_area();
        plot.draw(&root)
            .and_then(|()| root.present())
            .map_err(|e| ReportError::plot(plot.name(), e))?;
    }
    Ok(svg)
}

/// Encodes an RGB buffer as PNG with fixed settings (so equal pixels give equal bytes).
pub fn encode_png(plot: &'static str, rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>, ReportError> {
    let mut png = Vec::new();
    PngEncoder::new_with_quality(&mut png, CompressionType::Best, FilterType::Adaptive)
        .write_image(rgb, w, h, image::ExtendedColorType::Rgb8)
        .map_err(|source| ReportError::Png { plot, source })?;
    Ok(png)
}
