//! The grid of validation images (`val_grid.png`), like the paper's spatial-constraint
//! figure: one column per validation sample, a row of predictions for each of two ablations
//! (GarmNet (S.C.) on top, GarmNet below, when both ran), and the ground truth at the bottom,
//! all redrawn from the `/val/image` PNGs and the `/val/sample` messages of each run's last
//! logged epoch.
//!
//! Drawing: the PNG is scaled (triangle filter) so its longer side is [`CELL_PX`]; boxes and
//! landmark points, given in pixels of the logged PNG (origin at the top-left corner, `y`
//! down), are multiplied by the same scale. Predicted boxes are drawn in the ablation's
//! colour, ground-truth boxes in black; landmarks are dots coloured by landmark class. Boxes
//! and dots are clipped to their own image: each cell's shapes are drawn into a buffer the
//! size of its scaled image, so a predicted box that leaves the image never reaches the
//! neighbouring cells. Each dot gets its landmark's short key (`LSO`:
//! `garm_taxonomy::landmark_key`) where `garm_layout::place_labels` finds room that
//! overlaps no other key and no dot and stays on its image; the footer's legend maps each
//! key and colour to the landmark's name, for every class the grid shows.

use image::imageops::FilterType;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use garm_eval::iou;
use garm_runlog::BoxPx;
use garm_taxonomy::Taxonomy;

use crate::ablation::Ablation;
use crate::error::ReportError;
use crate::plot::encode_png;
use crate::plot::font;
use crate::plot::style::{LABEL_PX, TICK_PX, ablation_color, anchored, landmark_color};
use crate::plot::text::CrispText;
use crate::runs::{RunSummary, VisualSample};

/// The longer side of a scaled image, pixels.
pub const CELL_PX: u32 = 220;
const LABEL_W: u32 = 170;
const HEADER_H: u32 = 34;
const CAPTION_H: u32 = 24;
const PAD: u32 = 10;
const FOOTER_H: u32 = 50;
/// A legend entry's width (a dot and `RSO right-sleeve-outer` at [`TICK_PX`]) and height.
const LEGEND_W: u32 = 200;
const LEGEND_H: u32 = 18;
/// Dot radius and the font of the keys beside the dots, pixels.
const DOT_R: i32 = 4;
const KEY_PX: u32 = 11;
/// The narrowest picture, so that the footer's two lines fit.
const MIN_W: u32 = 760;

/// What a row of the grid shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowKind {
    /// The predictions of a run of this ablation.
    Prediction(Ablation),
    /// The ground truth.
    GroundTruth,
}

/// One row: its kind, the run it comes from, its epoch and one cell per grid column.
#[derive(Debug, Clone, PartialEq)]
pub struct GridRow<'a> {
    /// What the row shows.
    pub kind: RowKind,
    /// The run's name.
    pub run: &'a str,
    /// The epoch of the samples.
    pub epoch: u32,
    /// The sample of each column; `None` when the run did not log that id.
    pub cells: Vec<Option<&'a VisualSample>>,
}

/// The layout of the grid: column ids and rows.
#[derive(Debug, Clone, PartialEq)]
pub struct ValGrid<'a> {
    /// Sample ids, one per column.
    pub ids: Vec<&'a str>,
    /// The rows, top to bottom.
    pub rows: Vec<GridRow<'a>>,
    /// The classes the samples name (the top row's run's; a report's runs share theirs).
    pub taxonomy: &'a Taxonomy,
}

impl<'a> ValGrid<'a> {
    /// Picks the runs and samples: the first run (in `runs` order) with samples of `sc` and of
    /// `base`; when one of them is missing, the first two ablations (in [`Ablation::ALL`]
    /// order) that have such a run. Columns: the first `max_samples` ids of the top row's
    /// run, sorted. The ground-truth row comes from the top row's run.
    pub fn choose(runs: &'a [RunSummary], max_samples: usize) -> Self {
        let with_samples = |a: Ablation| {
            runs.iter()
                .find(|r| r.ablation == a && !r.samples.is_empty())
        };
        let chosen: Vec<&RunSummary> =
            match (with_samples(Ablation::Sc), with_samples(Ablation::Base)) {
                (Some(sc), Some(base)) => vec![sc, base],
                _ => Ablation::ALL
                    .into_iter()
                    .filter_map(with_samples)
                    .take(2)
                    .collect(),
            };
        let Some(first) = chosen.first() else {
            return Self {
                ids: Vec::new(),
                rows: Vec::new(),
                taxonomy: Taxonomy::ctu_ref(),
            };
        };
        let ids: Vec<&str> = first
            .samples
            .iter()
            .take(max_samples)
            .map(|s| s.sample.id.as_str())
            .collect();
        let cells = |run: &'a RunSummary| -> Vec<Option<&'a VisualSample>> {
            ids.iter()
                .map(|id| run.samples.iter().find(|s| s.sample.id == *id))
                .collect()
        };
        let epoch = |run: &RunSummary| run.samples.first().map_or(0, |s| s.sample.epoch);
        let mut rows: Vec<GridRow<'a>> = chosen
            .iter()
            .map(|run| GridRow {
                kind: RowKind::Prediction(run.ablation),
                run: &run.name,
                epoch: epoch(run),
                cells: cells(run),
            })
            .collect();
        rows.push(GridRow {
            kind: RowKind::GroundTruth,
            run: &first.name,
            epoch: epoch(first),
            cells: cells(first),
        });
        Self {
            ids,
            rows,
            taxonomy: &first.taxonomy,
        }
    }

    /// Width and height of the picture, pixels.
    pub fn size(&self) -> (u32, u32) {
        let cols = self.ids.len().max(1) as u32;
        let rows = self.rows.len().max(1) as u32;
        let w = (LABEL_W + cols * (CELL_PX + PAD) + PAD).max(MIN_W);
        (
            w,
            HEADER_H + rows * (CELL_PX + CAPTION_H + PAD) + FOOTER_H + legend_h(self, w),
        )
    }

    /// The landmark ids (1-based) of every predicted and ground-truth landmark the grid
    /// shows, ascending: the legend's entries.
    pub fn legend_classes(&self) -> Vec<usize> {
        let mut ids: Vec<usize> = self
            .rows
            .iter()
            .flat_map(|row| {
                row.cells.iter().flatten().flat_map(move |vs| {
                    let landmarks = match row.kind {
                        RowKind::Prediction(_) => vs
                            .sample
                            .pred
                            .landmarks
                            .iter()
                            .map(|l| l.class.as_str())
                            .collect::<Vec<_>>(),
                        RowKind::GroundTruth => vs
                            .sample
                            .gt
                            .landmarks
                            .iter()
                            .map(|l| l.class.as_str())
                            .collect(),
                    };
                    landmarks
                        .into_iter()
                        .filter_map(|name| self.taxonomy.landmark_id(name))
                })
            })
            .collect();
        ids.sort_unstable();
        ids.dedup();
        ids
    }
}

/// The legend's height in a `width`-px picture: a gap below the footer's lines, then its
/// rows; nothing without landmarks.
fn legend_h(grid: &ValGrid<'_>, width: u32) -> u32 {
    let rows = grid.legend_classes().len().div_ceil(legend_columns(width)) as u32;
    if rows == 0 { 0 } else { 8 + rows * LEGEND_H }
}

/// Legend entries a row of a `width`-px picture holds.
fn legend_columns(width: u32) -> usize {
    ((width - 2 * PAD) / LEGEND_W).max(1) as usize
}

/// Top-left corner of cell (`row`, `col`), pixels.
fn cell_origin(row: usize, col: usize) -> (u32, u32) {
    (
        LABEL_W + col as u32 * (CELL_PX + PAD),
        HEADER_H + row as u32 * (CELL_PX + CAPTION_H + PAD),
    )
}

/// The scale from logged-image pixels to cell pixels and the scaled size.
fn cell_scale(width_px: u32, height_px: u32) -> (f64, u32, u32) {
    let longer = width_px.max(height_px).max(1);
    let s = f64::from(CELL_PX) / f64::from(longer);
    let w = ((f64::from(width_px) * s).round() as u32).clamp(1, CELL_PX);
    let h = ((f64::from(height_px) * s).round() as u32).clamp(1, CELL_PX);
    (s, w, h)
}

/// Copies the scaled PNG of `sample` (or a grey square without one) into `canvas` at `at`.
/// Returns a warning when the PNG does not decode.
fn blit(
    canvas: &mut [u8],
    canvas_w: u32,
    at: (u32, u32),
    vs: &VisualSample,
    run: &str,
) -> Option<String> {
    let (_, w, h) = cell_scale(vs.sample.width_px, vs.sample.height_px);
    let mut warning = None;
    let decoded = vs.png.as_ref().and_then(|png| {
        match image::load_from_memory_with_format(png, image::ImageFormat::Png) {
            Ok(img) => Some(img.to_rgb8()),
            Err(e) => {
                warning = Some(format!(
                    "run {run}: cannot decode /val/image {} of epoch {}: {e}",
                    vs.sample.id, vs.sample.epoch
                ));
                None
            }
        }
    });
    if vs.png.is_none() {
        warning = Some(format!(
            "run {run}: no /val/image for sample {} of epoch {}",
            vs.sample.id, vs.sample.epoch
        ));
    }
    let scaled = decoded.map(|img| image::imageops::resize(&img, w, h, FilterType::Triangle));
    for y in 0..h {
        for x in 0..w {
            let rgb = scaled
                .as_ref()
                .map_or([200, 200, 200], |img| img.get_pixel(x, y).0);
            let i = (((at.1 + y) * canvas_w + at.0 + x) * 3) as usize;
            canvas[i..i + 3].copy_from_slice(&rgb);
        }
    }
    warning
}

fn box_array(b: &BoxPx) -> [f64; 4] {
    [b.x_min, b.y_min, b.x_max, b.y_max]
}

/// Draws the grid as PNG bytes; warnings about missing or broken images go to `warnings`.
pub fn render_val_grid(
    grid: &ValGrid<'_>,
    warnings: &mut Vec<String>,
) -> Result<Vec<u8>, ReportError> {
    const NAME: &str = "val_grid";
    font::register()?;
    let (w, h) = grid.size();
    let mut rgb = vec![255u8; w as usize * h as usize * 3];
    for (r, row) in grid.rows.iter().enumerate() {
        for (c, cell) in row.cells.iter().enumerate() {
            if let Some(vs) = cell
                && let Some(warning) = blit(&mut rgb, w, cell_origin(r, c), vs, row.run)
                && row.kind != RowKind::GroundTruth
            {
                warnings.push(warning);
            }
        }
    }
    for (r, row) in grid.rows.iter().enumerate() {
        for (c, cell) in row.cells.iter().enumerate() {
            if let Some(vs) = cell {
                let at = cell_origin(r, c);
                draw_cell_shapes(&mut rgb, w, at, row.kind, vs, grid.taxonomy)?;
            }
        }
    }
    {
        let root = CrispText::with_buffer(&mut rgb, (w, h))?.into_drawing_area();
        draw_overlays(grid, &root).map_err(|e| ReportError::plot(NAME, e))?;
        root.present().map_err(|e| ReportError::plot(NAME, e))?;
    }
    encode_png(NAME, &rgb, w, h)
}

/// How far outside its image a shape's coordinates are clamped to (pixels): more than a
/// dot's radius plus a stroke, so clamping never changes a visible pixel, and drawing a box
/// a million pixels away costs no more than one at the edge.
const CLAMP_MARGIN: i32 = 16;

/// Draws the box and landmark dots of `vs` (the prediction of a prediction row, the ground
/// truth of the ground-truth row) into the scaled image at `at` of `canvas`, clipped to that
/// image: the image's pixels are copied into a buffer of its own size, drawn on there in
/// image coordinates (the bitmap backend drops pixels outside its buffer) and copied back.
fn draw_cell_shapes(
    canvas: &mut [u8],
    canvas_w: u32,
    at: (u32, u32),
    kind: RowKind,
    vs: &VisualSample,
    taxonomy: &Taxonomy,
) -> Result<(), ReportError> {
    let (s, w, h) = cell_scale(vs.sample.width_px, vs.sample.height_px);
    let row_bytes = w as usize * 3;
    let offset = |y: u32| ((at.1 + y) as usize * canvas_w as usize + at.0 as usize) * 3;
    let mut tile = vec![0u8; row_bytes * h as usize];
    for y in 0..h {
        let i = offset(y);
        tile[y as usize * row_bytes..][..row_bytes].copy_from_slice(&canvas[i..i + row_bytes]);
    }
    {
        let root = CrispText::with_buffer(&mut tile, (w, h))?.into_drawing_area();
        let point = |x_px: f64, y_px: f64| {
            let clamp = |v: f64, side: u32| {
                (v * s).round().clamp(
                    -f64::from(CLAMP_MARGIN),
                    f64::from(side) + f64::from(CLAMP_MARGIN),
                ) as i32
            };
            (clamp(x_px, w), clamp(y_px, h))
        };
        let corners = |b: &BoxPx| [point(b.x_min, b.y_min), point(b.x_max, b.y_max)];
        // (position, class) of each dot: the prediction's landmarks, best score first, or
        // the ground truth's in their order.
        let (box_px, color, dots): (&BoxPx, RGBColor, Vec<Dot<'_>>) = match kind {
            RowKind::Prediction(a) => {
                let p = &vs.sample.pred;
                let mut order: Vec<&garm_runlog::PredLandmark> = p.landmarks.iter().collect();
                order.sort_by(|a, b| b.score.total_cmp(&a.score));
                let dots = order
                    .iter()
                    .map(|l| (point(l.x_px, l.y_px), l.class.as_str()))
                    .collect();
                (&p.box_px, ablation_color(a), dots)
            }
            RowKind::GroundTruth => {
                let g = &vs.sample.gt;
                let dots = g
                    .landmarks
                    .iter()
                    .map(|l| (point(l.x_px, l.y_px), l.class.as_str()))
                    .collect();
                (&g.box_px, BLACK, dots)
            }
        };
        root.draw(&Rectangle::new(corners(box_px), color.stroke_width(2)))
            .and_then(|()| {
                dots.iter()
                    .try_for_each(|&(at, class)| draw_dot(&root, at, class, taxonomy))
            })
            .and_then(|()| draw_keys(&root, &dots, (w, h)))
            .and_then(|()| root.present())
            .map_err(|e| ReportError::plot("val_grid", e))?;
    }
    for y in 0..h {
        let i = offset(y);
        canvas[i..i + row_bytes].copy_from_slice(&tile[y as usize * row_bytes..][..row_bytes]);
    }
    Ok(())
}

pub(super) type Root<'b> = DrawingArea<CrispText<'b>, plotters::coord::Shift>;
/// A landmark dot of a cell: its position in the cell's pixels and its class name.
type Dot<'s> = ((i32, i32), &'s str);
pub(super) type BitmapResult<'b> =
    Result<(), DrawingAreaErrorKind<<CrispText<'b> as DrawingBackend>::ErrorType>>;

/// A row's title (the model's name in its colour) and, under it, its subtitle, left-aligned
/// at `x`, centred on `y_mid` (the validation grid's and the real photos' rows).
pub(super) fn draw_row_title<'b>(
    root: &Root<'b>,
    title: &str,
    color: RGBColor,
    subtitle: String,
    (x, y_mid): (i32, i32),
) -> BitmapResult<'b> {
    root.draw(&Text::new(
        title.to_owned(),
        (x, y_mid - 12),
        TextStyle {
            color: color.to_backend_color(),
            ..anchored(LABEL_PX, HPos::Left, VPos::Center)
        },
    ))?;
    root.draw(&Text::new(
        subtitle,
        (x, y_mid + 12),
        anchored(TICK_PX, HPos::Left, VPos::Center),
    ))
}

fn draw_overlays<'b>(grid: &ValGrid<'_>, root: &Root<'b>) -> BitmapResult<'b> {
    if grid.rows.is_empty() {
        let (w, h) = grid.size();
        return root.draw(&Text::new(
            "no /val/sample messages in the run logs".to_owned(),
            (w as i32 / 2, h as i32 / 2),
            anchored(LABEL_PX, HPos::Center, VPos::Center),
        ));
    }
    for (c, id) in grid.ids.iter().enumerate() {
        let (x, _) = cell_origin(0, c);
        root.draw(&Text::new(
            (*id).to_owned(),
            ((x + CELL_PX / 2) as i32, (HEADER_H / 2) as i32),
            anchored(LABEL_PX, HPos::Center, VPos::Center),
        ))?;
    }
    for (r, row) in grid.rows.iter().enumerate() {
        let (_, y) = cell_origin(r, 0);
        let y_mid = (y + CELL_PX / 2) as i32;
        let (title, color) = match row.kind {
            RowKind::Prediction(a) => (a.paper_name(), ablation_color(a)),
            RowKind::GroundTruth => ("ground truth", BLACK),
        };
        let subtitle = format!("run {}, epoch {}", row.run, row.epoch);
        draw_row_title(root, title, color, subtitle, (PAD as i32, y_mid))?;
        for (c, cell) in row.cells.iter().enumerate() {
            let at = cell_origin(r, c);
            let caption_at = (
                (at.0 + CELL_PX / 2) as i32,
                (at.1 + CELL_PX + CAPTION_H / 2) as i32,
            );
            let Some(vs) = cell else {
                root.draw(&Text::new(
                    "not logged".to_owned(),
                    caption_at,
                    anchored(TICK_PX, HPos::Center, VPos::Center),
                ))?;
                continue;
            };
            let caption = match row.kind {
                RowKind::Prediction(_) => {
                    let p = &vs.sample.pred;
                    let overlap = iou(box_array(&p.box_px), box_array(&vs.sample.gt.box_px));
                    format!("{} {:.2}, box IoU {:.2}", p.class, p.score, overlap)
                }
                RowKind::GroundTruth => {
                    let g = &vs.sample.gt;
                    let n = g.landmarks.len();
                    format!("{}, {n} landmark{}", g.class, if n == 1 { "" } else { "s" })
                }
            };
            root.draw(&Text::new(
                caption,
                caption_at,
                anchored(TICK_PX, HPos::Center, VPos::Center),
            ))?;
        }
    }
    let (w, h) = grid.size();
    let classes = grid.legend_classes();
    let columns = legend_columns(w);
    let footer_top = h - FOOTER_H - legend_h(grid, w);
    let lines = [
        "boxes: the prediction in the model's colour, the ground truth in black",
        "dots: landmarks, coloured and keyed by landmark class; captions: class, its score, box IoU",
    ];
    for (i, line) in lines.into_iter().enumerate() {
        root.draw(&Text::new(
            line.to_owned(),
            (PAD as i32, (footer_top + 14 + 20 * i as u32) as i32),
            anchored(TICK_PX, HPos::Left, VPos::Center),
        ))?;
    }
    for (k, &id) in classes.iter().enumerate() {
        let name = grid.taxonomy.landmark_name(id).unwrap_or("?");
        let x = (PAD + (k % columns) as u32 * LEGEND_W) as i32;
        let y = (footer_top + FOOTER_H + 8 + (k / columns) as u32 * LEGEND_H) as i32 - 4;
        draw_dot(root, (x + DOT_R + 1, y), name, grid.taxonomy)?;
        root.draw(&Text::new(
            format!("{} {name}", garm_taxonomy::landmark_key(name)),
            (x + 2 * DOT_R + 6, y),
            anchored(TICK_PX, HPos::Left, VPos::Center),
        ))?;
    }
    Ok(())
}

/// Writes each dot's key beside it where `garm_layout::place_labels` finds room in the
/// `size` (width, height) image: white on a dark box, in the dot's colour's place order
/// (`dots` comes best first). A key that fits nowhere is left out; the legend names it.
fn draw_keys<'b>(
    root: &Root<'b>,
    dots: &[((i32, i32), &str)],
    size: (u32, u32),
) -> BitmapResult<'b> {
    let style = anchored(KEY_PX, HPos::Left, VPos::Top);
    let keys: Vec<String> = dots
        .iter()
        .map(|(_, c)| garm_taxonomy::landmark_key(c))
        .collect();
    let mut sizes = Vec::with_capacity(keys.len());
    for k in &keys {
        let (tw, th) = root.estimate_text_size(k, &style)?;
        sizes.push((tw + 2, th + 2));
    }
    let centres: Vec<[f32; 2]> = dots
        .iter()
        .map(|((x, y), _)| [*x as f32, *y as f32])
        .collect();
    let boxes = garm_layout::place_labels(&centres, &sizes, (DOT_R + 1) as f32, size, &[]);
    for (b, key) in boxes.iter().zip(keys) {
        if let Some(b) = b {
            let (x, y) = (b.x as i32, b.y as i32);
            root.draw(&Rectangle::new(
                [(x, y), (x + b.w as i32, y + b.h as i32)],
                RGBColor(25, 25, 25).filled(),
            ))?;
            root.draw(&Text::new(
                key,
                (x + 1, y + 1),
                TextStyle {
                    color: WHITE.to_backend_color(),
                    ..style.clone()
                },
            ))?;
        }
    }
    Ok(())
}

fn draw_dot<'b>(
    root: &Root<'b>,
    at: (i32, i32),
    class: &str,
    taxonomy: &Taxonomy,
) -> BitmapResult<'b> {
    let color = taxonomy
        .landmark_id(class)
        .map_or(RGBColor(128, 128, 128), |id| landmark_color(taxonomy, id));
    root.draw(&Circle::new(at, DOT_R, color.filled()))?;
    root.draw(&Circle::new(at, DOT_R, BLACK.stroke_width(1)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use garm_runlog::{GroundTruth, Prediction, ValSample};

    fn sample(id: &str, epoch: u32) -> VisualSample {
        let b = BoxPx {
            x_min: 1.0,
            y_min: 2.0,
            x_max: 10.0,
            y_max: 12.0,
        };
        VisualSample {
            sample: ValSample {
                epoch,
                id: id.to_owned(),
                width_px: 16,
                height_px: 8,
                gt: GroundTruth {
                    class: "pants".into(),
                    box_px: b,
                    landmarks: vec![],
                },
                pred: Prediction {
                    class: "pants".into(),
                    score: 0.5,
                    box_px: b,
                    landmarks: vec![],
                },
            },
            png: None,
        }
    }

    fn run(name: &str, a: Ablation, ids: &[&str]) -> RunSummary {
        RunSummary {
            samples: ids.iter().map(|id| sample(id, 3)).collect(),
            ..RunSummary::empty(name, a, 1)
        }
    }

    /// The legend lists each landmark class the grid shows once, predictions and ground
    /// truth together, ascending by id; each row of it (3 entries in the narrowest
    /// picture: (760 - 2 x 10) / 200) adds [`LEGEND_H`] to the height.
    #[test]
    fn the_legend_names_every_class_shown_once() {
        let mut with = sample("a", 3);
        let pl = |class: &str| garm_runlog::PredLandmark {
            class: class.into(),
            x_px: 4.0,
            y_px: 4.0,
            score: 0.9,
        };
        let gl = |class: &str| garm_runlog::GtLandmark {
            class: class.into(),
            x_px: 5.0,
            y_px: 5.0,
        };
        with.sample.pred.landmarks = vec![pl("left-sleeve-outer"), pl("crotch"), pl("crotch")];
        with.sample.gt.landmarks = vec![gl("crotch"), gl("fold_1"), gl("hood-top")];
        let runs = [RunSummary {
            samples: vec![with],
            ..RunSummary::empty("base", Ablation::Base, 1)
        }];
        let grid = ValGrid::choose(&runs, 5);
        let id = |n| garm_taxonomy::landmark_id(n).unwrap();
        let mut expected = vec![
            id("left-sleeve-outer"),
            id("crotch"),
            id("fold_1"),
            id("hood-top"),
        ];
        expected.sort();
        assert_eq!(grid.legend_classes(), expected);
        let bare_runs = [run("base", Ablation::Base, &["a"])];
        let bare = ValGrid::choose(&bare_runs, 5);
        assert!(bare.legend_classes().is_empty());
        // 4 entries, 3 a row: two rows, below an 8-px gap.
        assert_eq!(grid.size().1, bare.size().1 + 8 + 2 * LEGEND_H);
        assert_eq!(grid.size().0, bare.size().0);
    }

    #[test]
    fn sc_on_top_of_base_then_ground_truth() {
        let runs = [
            run("base", Ablation::Base, &["a", "b", "c"]),
            run("sc", Ablation::Sc, &["a", "c"]),
            run("ad", Ablation::Ad, &["a"]),
        ];
        let grid = ValGrid::choose(&runs, 5);
        let kinds: Vec<RowKind> = grid.rows.iter().map(|r| r.kind).collect();
        assert_eq!(
            kinds,
            [
                RowKind::Prediction(Ablation::Sc),
                RowKind::Prediction(Ablation::Base),
                RowKind::GroundTruth
            ]
        );
        // Columns from the top row's run (sc): a, c; base has both.
        assert_eq!(grid.ids, ["a", "c"]);
        assert!(grid.rows[1].cells.iter().all(Option::is_some));
        assert_eq!(grid.rows[2].run, "sc");
        assert_eq!(grid.rows[0].epoch, 3);
    }

    #[test]
    fn falls_back_to_the_ablations_that_logged_samples() {
        let runs = [
            run("bridge", Ablation::Bridge, &["a", "b", "c"]),
            run("base", Ablation::Base, &["b"]),
        ];
        let grid = ValGrid::choose(&runs, 2);
        assert_eq!(grid.rows[0].kind, RowKind::Prediction(Ablation::Base));
        assert_eq!(grid.rows[1].kind, RowKind::Prediction(Ablation::Bridge));
        assert_eq!(grid.ids, ["b"]);
        let empty = ValGrid::choose(&[], 2);
        assert!(empty.rows.is_empty());
    }

    #[test]
    fn scale_fits_the_longer_side() {
        // 16 x 8 -> scale 220 / 16 = 13.75; 220 x 110.
        assert_eq!(cell_scale(16, 8), (13.75, 220, 110));
    }

    /// The pixels of the scaled image of cell (`row`, `col`) of a rendered grid of 16 x 8
    /// samples (220 x 110 pixels each).
    fn tile_pixels(img: &image::RgbImage, row: usize, col: usize) -> Vec<[u8; 3]> {
        let (x0, y0) = cell_origin(row, col);
        let mut out = Vec::new();
        for y in y0..y0 + 110 {
            for x in x0..x0 + 220 {
                out.push(img.get_pixel(x, y).0);
            }
        }
        out
    }

    #[test]
    fn shapes_outside_the_image_do_not_reach_the_neighbouring_cells() {
        // Two columns (a, b) of 16 x 8 samples, scale 13.75, each image 220 x 110 pixels.
        // Column 0 starts at x = 170, column 1 at x = 170 + 230 = 400. Run sc's prediction
        // for `a` once with a box inside its image and once with x 10..40, y 2..40 (scaled
        // 137.5..550 and 27.5..550: unclipped it crossed column 1 at x 400..550 and the
        // ground-truth row below) and a landmark at (30, 20) (scaled 412, 275: inside
        // column 1 / the row below). The neighbouring cells must be pixel-identical.
        let render = |far: bool| {
            let mut run = run("sc", Ablation::Sc, &["a", "b"]);
            if far {
                let p = &mut run.samples[0].sample.pred;
                p.box_px = BoxPx {
                    x_min: 10.0,
                    y_min: 2.0,
                    x_max: 40.0,
                    y_max: 40.0,
                };
                p.landmarks.push(garm_runlog::PredLandmark {
                    class: "crotch".into(),
                    x_px: 30.0,
                    y_px: 20.0,
                    score: 0.9,
                });
            }
            let runs = [run];
            let grid = ValGrid::choose(&runs, 2);
            let png = render_val_grid(&grid, &mut Vec::new()).unwrap();
            image::load_from_memory(&png).unwrap().to_rgb8()
        };
        let (near, far) = (render(false), render(true));
        // Rows: 0 = sc predictions, 1 = ground truth.
        assert!(tile_pixels(&near, 0, 1) == tile_pixels(&far, 0, 1));
        assert!(tile_pixels(&near, 1, 0) == tile_pixels(&far, 1, 0));
        assert!(tile_pixels(&near, 1, 1) == tile_pixels(&far, 1, 1));
        // The gap between the columns (x 390..399) is untouched too.
        let (x0, y0) = cell_origin(0, 0);
        for x in x0 + 220..x0 + 230 {
            for y in y0..y0 + 110 {
                assert_eq!(far.get_pixel(x, y).0, [255, 255, 255], "({x}, {y})");
            }
        }
        // The visible part of the box is drawn: its top edge (y = 2 * 13.75 = 27.5 -> 28)
        // crosses x = x0 + 180 inside cell (0, 0) in sc's colour.
        let sc = ablation_color(Ablation::Sc);
        let on_edge = (26..31).any(|dy| far.get_pixel(x0 + 180, y0 + dy).0 == [sc.0, sc.1, sc.2]);
        assert!(on_edge);
    }

    #[test]
    fn missing_images_are_grey_and_warned_about() {
        let runs = [run("sc", Ablation::Sc, &["a"])];
        let grid = ValGrid::choose(&runs, 2);
        let mut warnings = Vec::new();
        let png = render_val_grid(&grid, &mut warnings).unwrap();
        assert_eq!(warnings, ["run sc: no /val/image for sample a of epoch 3"]);
        let img = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), grid.size());
        // Centre of the first cell's image area (220 x 110 from the cell origin), away from
        // the box outline: the grey of a missing image.
        let (x, y) = cell_origin(0, 0);
        assert_eq!(img.get_pixel(x + 200, y + 100).0, [200, 200, 200]);
    }
}
