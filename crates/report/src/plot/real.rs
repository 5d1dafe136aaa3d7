//! `real_photos.png`: the runs' overlays of the real photos beside their ground truth, one
//! column per photo, the ground truth on top and below it one run per ablation (the first
//! seed that predicted the photos), each cell the overlay PNG the run wrote
//! (`RUN/real/overlays/ID.png`, `ID.gt.png`: `garm predict --overlay`, with its legend),
//! copied pixel for pixel, or scaled down to [`MAX_CELL_W`] when wider.

use image::RgbImage;
use image::imageops::FilterType;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use crate::ablation::Ablation;
use crate::error::ReportError;
use crate::plot::encode_png;
use crate::plot::font;
use crate::plot::grid::{BitmapResult, Root, draw_row_title};
use crate::plot::style::{LABEL_PX, TICK_PX, ablation_color, anchored};
use crate::plot::text::CrispText;
use crate::real::predicted_runs;
use crate::runs::RunSummary;

/// The widest cell, pixels; wider overlays are scaled down to it.
pub const MAX_CELL_W: u32 = 480;
/// A missing overlay's grey cell, pixels.
const MISSING: (u32, u32) = (320, 256);
const LABEL_W: u32 = 170;
const HEADER_H: u32 = 34;
const PAD: u32 = 10;
/// The smallest picture (and the picture when no run predicted the photos), like the
/// other plots'.
const MIN_SIZE: (u32, u32) = (760, 300);

/// One row of the figure.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureRow<'a> {
    /// The ablation whose run this is; `None` for the ground truth.
    pub ablation: Option<Ablation>,
    /// The run the overlays come from.
    pub run: &'a str,
    /// One overlay PNG per column, `None` when the run wrote none.
    pub cells: Vec<Option<&'a [u8]>>,
}

/// The figure's photos (columns) and rows.
#[derive(Debug, Clone, PartialEq)]
pub struct RealFigure<'a> {
    /// Photo ids, sorted.
    pub ids: Vec<String>,
    /// The ground truth first, then one run per ablation, in [`Ablation::ALL`] order.
    pub rows: Vec<FigureRow<'a>>,
}

impl<'a> RealFigure<'a> {
    /// The ground truth (from the first run that has each photo's) and the first run of
    /// each ablation that predicted the photos.
    pub fn choose(runs: &'a [RunSummary]) -> Self {
        let chosen: Vec<(Ablation, &RunSummary)> = Ablation::ALL
            .into_iter()
            .filter_map(|a| predicted_runs(runs, a).next().map(|r| (a, r)))
            .collect();
        let mut ids: Vec<String> = chosen
            .iter()
            .flat_map(|(_, r)| r.real.iter().flat_map(|p| p.overlays.keys().cloned()))
            .collect();
        ids.sort();
        ids.dedup();
        if chosen.is_empty() {
            return RealFigure {
                ids,
                rows: Vec::new(),
            };
        }
        let truth_cells = ids
            .iter()
            .map(|id| {
                chosen.iter().find_map(|(_, r)| {
                    r.real
                        .as_ref()
                        .and_then(|p| p.overlays.get(id))
                        .and_then(|o| o.ground_truth.as_deref())
                })
            })
            .collect();
        let mut rows = vec![FigureRow {
            ablation: None,
            run: chosen[0].1.name.as_str(),
            cells: truth_cells,
        }];
        for (a, r) in &chosen {
            let overlays = r.real.as_ref().map(|p| &p.overlays);
            rows.push(FigureRow {
                ablation: Some(*a),
                run: r.name.as_str(),
                cells: ids
                    .iter()
                    .map(|id| {
                        overlays
                            .and_then(|o| o.get(id))
                            .and_then(|o| o.prediction.as_deref())
                    })
                    .collect(),
            });
        }
        RealFigure { ids, rows }
    }

    /// The caption of the figure in the index.
    pub fn caption(&self) -> String {
        let names: Vec<String> = self
            .rows
            .iter()
            .map(|r| match r.ablation {
                Some(a) => format!("{} (run `{}`)", a.paper_name(), r.run),
                None => "the ground truth".to_owned(),
            })
            .collect();
        format!(
            "The real photos, top to bottom: {} (each overlay as the run drew it: box, \
             landmarks by class key, legend and caption below the photo)",
            names.join(", ")
        )
    }
}

/// A decoded cell, scaled down to [`MAX_CELL_W`] when wider; `None` (and a warning for a
/// prediction) when the PNG is missing or does not decode.
fn decode(png: Option<&[u8]>, what: &str, warnings: &mut Vec<String>) -> Option<RgbImage> {
    let Some(bytes) = png else {
        warnings.push(format!("{what}: no overlay"));
        return None;
    };
    match image::load_from_memory_with_format(bytes, image::ImageFormat::Png) {
        Ok(img) => {
            let img = img.to_rgb8();
            let (w, h) = img.dimensions();
            if w <= MAX_CELL_W {
                return Some(img);
            }
            let scaled_h =
                ((f64::from(h) * f64::from(MAX_CELL_W) / f64::from(w)).round() as u32).max(1);
            Some(image::imageops::resize(
                &img,
                MAX_CELL_W,
                scaled_h,
                FilterType::Triangle,
            ))
        }
        Err(e) => {
            warnings.push(format!("{what}: cannot decode its overlay: {e}"));
            None
        }
    }
}

/// Draws the figure as PNG bytes; warnings about missing or broken overlays of the chosen
/// runs go to `warnings`.
pub fn render_real_figure(
    figure: &RealFigure<'_>,
    warnings: &mut Vec<String>,
) -> Result<Vec<u8>, ReportError> {
    const NAME: &str = "real_photos";
    font::register()?;
    if figure.rows.is_empty() {
        let (w, h) = MIN_SIZE;
        let mut rgb = vec![255u8; w as usize * h as usize * 3];
        {
            let root = CrispText::with_buffer(&mut rgb, (w, h))?.into_drawing_area();
            root.draw(&Text::new(
                "no run has real-photo predictions".to_owned(),
                (w as i32 / 2, h as i32 / 2),
                anchored(LABEL_PX, HPos::Center, VPos::Center),
            ))
            .and_then(|()| root.present())
            .map_err(|e| ReportError::plot(NAME, e))?;
        }
        return encode_png(NAME, &rgb, w, h);
    }
    let cells: Vec<Vec<Option<RgbImage>>> = figure
        .rows
        .iter()
        .map(|row| {
            row.cells
                .iter()
                .zip(&figure.ids)
                .map(|(png, id)| {
                    let what = match row.ablation {
                        Some(_) => format!("run {}: real photo {id}", row.run),
                        None => format!("run {}: ground truth of real photo {id}", row.run),
                    };
                    decode(*png, &what, warnings)
                })
                .collect()
        })
        .collect();
    let size = |c: &Option<RgbImage>| c.as_ref().map_or(MISSING, RgbImage::dimensions);
    let col_w: Vec<u32> = (0..figure.ids.len())
        .map(|c| {
            cells
                .iter()
                .map(|row| size(&row[c]).0)
                .max()
                .unwrap_or(MISSING.0)
        })
        .collect();
    let row_h: Vec<u32> = cells
        .iter()
        .map(|row| row.iter().map(|c| size(c).1).max().unwrap_or(MISSING.1))
        .collect();
    let x0: Vec<u32> = col_w
        .iter()
        .scan(LABEL_W, |x, w| {
            let at = *x;
            *x += w + PAD;
            Some(at)
        })
        .collect();
    let y0: Vec<u32> = row_h
        .iter()
        .scan(HEADER_H, |y, h| {
            let at = *y;
            *y += h + PAD;
            Some(at)
        })
        .collect();
    let w = (LABEL_W + col_w.iter().map(|w| w + PAD).sum::<u32>()).max(MIN_SIZE.0);
    let h = (HEADER_H + row_h.iter().map(|h| h + PAD).sum::<u32>()).max(MIN_SIZE.1);
    let mut rgb = vec![255u8; w as usize * h as usize * 3];
    for (r, row) in cells.iter().enumerate() {
        for (c, cell) in row.iter().enumerate() {
            let (cw, ch) = size(cell);
            for y in 0..ch {
                for x in 0..cw {
                    let px = cell
                        .as_ref()
                        .map_or([200, 200, 200], |img| img.get_pixel(x, y).0);
                    let i = (((y0[r] + y) * w + x0[c] + x) * 3) as usize;
                    rgb[i..i + 3].copy_from_slice(&px);
                }
            }
        }
    }
    {
        let root = CrispText::with_buffer(&mut rgb, (w, h))?.into_drawing_area();
        draw_labels(figure, &cells, &x0, &y0, &col_w, &row_h, &root)
            .and_then(|()| root.present())
            .map_err(|e| ReportError::plot(NAME, e))?;
    }
    encode_png(NAME, &rgb, w, h)
}

/// The photo ids above the columns, each row's title on its left, and "no overlay" on the
/// grey cells.
fn draw_labels<'b>(
    figure: &RealFigure<'_>,
    cells: &[Vec<Option<RgbImage>>],
    x0: &[u32],
    y0: &[u32],
    col_w: &[u32],
    row_h: &[u32],
    root: &Root<'b>,
) -> BitmapResult<'b> {
    for (c, id) in figure.ids.iter().enumerate() {
        root.draw(&Text::new(
            id.clone(),
            ((x0[c] + col_w[c] / 2) as i32, (HEADER_H / 2) as i32),
            anchored(LABEL_PX, HPos::Center, VPos::Center),
        ))?;
    }
    for (r, row) in figure.rows.iter().enumerate() {
        let y_mid = (y0[r] + row_h[r] / 2) as i32;
        let (title, color) = match row.ablation {
            Some(a) => (a.paper_name(), ablation_color(a)),
            None => ("ground truth", BLACK),
        };
        draw_row_title(
            root,
            title,
            color,
            format!("run {}", row.run),
            (PAD as i32, y_mid),
        )?;
        for (c, cell) in cells[r].iter().enumerate() {
            if cell.is_none() {
                root.draw(&Text::new(
                    "no overlay".to_owned(),
                    (
                        (x0[c] + MISSING.0 / 2) as i32,
                        (y0[r] + MISSING.1 / 2) as i32,
                    ),
                    anchored(TICK_PX, HPos::Center, VPos::Center),
                ))?;
            }
        }
    }
    Ok(())
}
