//! Assembling the whole report in memory from run summaries: tables, plots, `index.md` and
//! `index.html`, as a map from file name to bytes. Nothing here touches the file system, so
//! the same summaries always give the same bytes.

use std::collections::BTreeMap;

use crate::ablation::Ablation;
use crate::appendix::{Appendix, Interpolation, appendix, appendix_markdown};
use crate::ceiling::{CEILING_NOTE, Ceilings};
use crate::claims::{CLAIMS_RULE, Claims, claims};
use crate::decoding::{DecodingTable, decoding_table};
use crate::departures::departure_blocks;
use crate::document::{Block, to_html, to_markdown};
use crate::error::ReportError;
use crate::plot::balance::ClassBalancePlot;
use crate::plot::bars::{LandmarkApPlot, Table1Plot};
use crate::plot::curves::{EpochMetric, EpochPlot, LossPlot};
use crate::plot::grid::{ValGrid, render_val_grid};
use crate::plot::real::{RealFigure, render_real_figure};
use crate::plot::{Plot, render_png, render_svg};
use crate::real::{RealSection, real_section};
use crate::runs::{RunSummary, runs_of};
use crate::stats::pct1;
use crate::table::{Align, TextTable};
use crate::table1::{TABLE1_NOTE, Table1, table1};
use crate::unseen::{unseen_note, unseen_table};

/// Options of a report.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportOptions {
    /// Write into an existing, non-empty output folder, overwriting the report's files.
    pub force: bool,
    /// Most validation samples (columns) in `val_grid.png`.
    pub grid_samples: usize,
}

impl Default for ReportOptions {
    /// No overwriting; six grid columns.
    fn default() -> Self {
        Self {
            force: false,
            grid_samples: 6,
        }
    }
}

/// Every file of a report, by name, plus the built tables and the warnings.
#[derive(Debug, Clone)]
pub struct Report {
    /// File name (no folders) -> content.
    pub files: BTreeMap<&'static str, Vec<u8>>,
    /// Table 1.
    pub table1: Table1,
    /// The appendix table, 11-point AP.
    pub appendix: Appendix,
    /// The appendix table, all-point AP.
    pub appendix_all_point: Appendix,
    /// The paper's claims judged on the ordinary runs.
    pub claims: Claims,
    /// Problems that degraded the report, each naming its run.
    pub warnings: Vec<String>,
}

/// The names of every file a report consists of, sorted.
pub const REPORT_FILES: [&str; 28] = [
    "appendix.csv",
    "appendix.md",
    "appendix_all_point.csv",
    "claims.csv",
    "claims.md",
    "class_balance.png",
    "class_balance.svg",
    "index.html",
    "index.md",
    "landmark_ap.png",
    "landmark_ap.svg",
    "loss.png",
    "loss.svg",
    "real_photos.csv",
    "real_photos.png",
    "table1.csv",
    "table1.md",
    "table1.png",
    "table1.svg",
    "val_clsloc.png",
    "val_clsloc.svg",
    "val_clsloc_original.png",
    "val_clsloc_original.svg",
    "val_grid.png",
    "val_map.png",
    "val_map.svg",
    "val_map_original.png",
    "val_map_original.svg",
];

fn add_plot<P: Plot>(
    files: &mut BTreeMap<&'static str, Vec<u8>>,
    plot: &P,
    png: &'static str,
    svg: &'static str,
) -> Result<(), ReportError> {
    files.insert(png, render_png(plot)?);
    files.insert(svg, render_svg(plot)?.into_bytes());
    Ok(())
}

/// Builds the report of `all_runs` (sorted as [`crate::runs::sort_runs`] does) and the
/// runs folder's detector `ceiling`, if any; `warnings` are the loader's, to which the report
/// adds its own.
///
/// Runs on unseen garments ([`RunSummary::is_unseen`]) appear in the runs table, the
/// departures and their own section only; every table, plot and claim about the paper uses
/// the other runs.
pub fn build_report(
    all_runs: &[RunSummary],
    ceiling: Option<&Ceilings>,
    mut warnings: Vec<String>,
    options: &ReportOptions,
) -> Result<Report, ReportError> {
    let (unseen, ordinary): (Vec<RunSummary>, Vec<RunSummary>) =
        all_runs.iter().cloned().partition(RunSummary::is_unseen);
    let runs = ordinary.as_slice();
    for a in Ablation::ALL {
        if runs_of(runs, a).next().is_none() {
            warnings.push(format!(
                "no run of {} ({}) in the logs",
                a.paper_name(),
                a.id()
            ));
        }
    }
    let taxonomy = crate::runs::common_taxonomy(all_runs)?;
    if !taxonomy.is_ctu() {
        warnings.push(format!(
            "the runs trained on the classes of taxonomy {:?} ({} garment and {} landmark \
             classes), not CTU's: the paper's columns are its CTU figures, for reference \
             only, and the appendix lists this taxonomy's landmarks without them",
            taxonomy.name,
            taxonomy.n_garments(),
            taxonomy.n_landmarks()
        ));
    }
    let t1 = table1(runs);
    let ap11 = appendix(runs, Interpolation::ElevenPoint, &taxonomy);
    let ap_all = appendix(runs, Interpolation::AllPoint, &taxonomy);
    let judged = claims(runs);
    let mut files: BTreeMap<&'static str, Vec<u8>> = BTreeMap::new();
    files.insert("table1.md", t1.markdown().into_bytes());
    files.insert("table1.csv", t1.csv()?);
    files.insert("claims.md", judged.markdown().into_bytes());
    files.insert("claims.csv", judged.csv()?);
    let decoding = decoding_table(runs);
    let mut appendix_md = appendix_markdown(&ap11, &ap_all);
    appendix_md.push_str(&decoding.markdown());
    if let Some(c) = ceiling {
        appendix_md.push_str(&format!(
            "\n## Detector ceiling\n\n{}\n{CEILING_NOTE}\n",
            c.text_table().to_markdown()
        ));
    }
    files.insert("appendix.md", appendix_md.into_bytes());
    files.insert("appendix.csv", ap11.csv()?);
    files.insert("appendix_all_point.csv", ap_all.csv()?);

    add_plot(
        &mut files,
        &LossPlot::from_runs(runs),
        "loss.png",
        "loss.svg",
    )?;
    for metric in EpochMetric::ALL {
        let (png, svg) = epoch_plot_files(metric);
        add_plot(&mut files, &EpochPlot::from_runs(runs, metric), png, svg)?;
    }
    add_plot(
        &mut files,
        &Table1Plot::from_table(&t1),
        "table1.png",
        "table1.svg",
    )?;
    add_plot(
        &mut files,
        &LandmarkApPlot::from_appendix(&ap11),
        "landmark_ap.png",
        "landmark_ap.svg",
    )?;
    add_plot(
        &mut files,
        &ClassBalancePlot::from_runs(runs),
        "class_balance.png",
        "class_balance.svg",
    )?;
    let grid = ValGrid::choose(runs, options.grid_samples);
    files.insert("val_grid.png", render_val_grid(&grid, &mut warnings)?);
    let real = real_section(runs);
    let real_figure = RealFigure::choose(runs);
    files.insert("real_photos.csv", real.csv()?);
    files.insert(
        "real_photos.png",
        render_real_figure(&real_figure, &mut warnings)?,
    );

    let blocks = index_blocks(&Index {
        all_runs,
        unseen: &unseen,
        t1: &t1,
        claims: &judged,
        ap11: &ap11,
        ap_all: &ap_all,
        decoding: &decoding,
        ceiling,
        grid: &grid,
        real: &real,
        real_figure: &real_figure,
        original_curves: any_original(runs),
        warnings: &warnings,
    });
    files.insert("index.md", to_markdown(&blocks).into_bytes());
    let pngs: BTreeMap<&'static str, Vec<u8>> = files
        .iter()
        .filter(|(k, _)| k.ends_with(".png"))
        .map(|(k, v)| (*k, v.clone()))
        .collect();
    files.insert("index.html", to_html(TITLE, &blocks, &pngs).into_bytes());
    debug_assert!(files.keys().copied().eq(REPORT_FILES));
    Ok(Report {
        files,
        table1: t1,
        appendix: ap11,
        appendix_all_point: ap_all,
        claims: judged,
        warnings,
    })
}

const TITLE: &str = "GarmNet reproduction report";

/// The PNG and SVG files of the per-epoch plot of `metric`.
fn epoch_plot_files(metric: EpochMetric) -> (&'static str, &'static str) {
    match metric {
        EpochMetric::Map11pt => ("val_map.png", "val_map.svg"),
        EpochMetric::ClsLocError => ("val_clsloc.png", "val_clsloc.svg"),
        EpochMetric::MapOriginal => ("val_map_original.png", "val_map_original.svg"),
        EpochMetric::ClsLocErrorOriginal => ("val_clsloc_original.png", "val_clsloc_original.svg"),
    }
}

/// Whether some run logs the original protocol's metrics in some epoch.
fn any_original(runs: &[RunSummary]) -> bool {
    runs.iter()
        .flat_map(|r| &r.val_metrics)
        .any(|m| m.original.is_some())
}

fn runs_table(runs: &[RunSummary]) -> TextTable {
    TextTable {
        header: [
            "run",
            "model",
            "seed",
            "split",
            "epochs",
            "val images",
            "loss messages",
            "classif. error (%)",
            "classif.+local. error (%)",
            "mAP 11-pt (%)",
            "duplicates per image",
            "log",
        ]
        .map(String::from)
        .to_vec(),
        align: vec![
            Align::Left,
            Align::Left,
            Align::Right,
            Align::Left,
            Align::Right,
            Align::Right,
            Align::Right,
            Align::Right,
            Align::Right,
            Align::Right,
            Align::Right,
            Align::Left,
        ],
        rows: runs
            .iter()
            .map(|r| {
                let m = r.final_metrics();
                let or_dash = |f: &dyn Fn(&garm_runlog::ValMetrics) -> String| {
                    m.map_or_else(|| "-".to_owned(), f)
                };
                vec![
                    format!("`{}`", r.name),
                    r.ablation.paper_name().to_owned(),
                    r.seed.to_string(),
                    r.split.clone().unwrap_or_else(|| "-".to_owned()),
                    r.epochs_done().to_string(),
                    or_dash(&|m| m.images.to_string()),
                    r.train_loss.len().to_string(),
                    or_dash(&|m| pct1(m.classification_error)),
                    or_dash(&|m| pct1(m.cls_loc_error)),
                    or_dash(&|m| pct1(m.map_11pt)),
                    or_dash(&|m| {
                        m.duplicates_per_image
                            .map_or_else(|| "-".to_owned(), |d| format!("{d:.2}"))
                    }),
                    if r.truncated { "cut short" } else { "complete" }.to_owned(),
                ]
            })
            .collect(),
    }
}

fn grid_caption(grid: &ValGrid<'_>) -> String {
    let names: Vec<String> = grid
        .rows
        .iter()
        .map(|r| match r.kind {
            crate::plot::grid::RowKind::Prediction(a) => {
                format!("{} (run `{}`, epoch {})", a.paper_name(), r.run, r.epoch)
            }
            crate::plot::grid::RowKind::GroundTruth => "the ground truth".to_owned(),
        })
        .collect();
    if names.is_empty() {
        "Validation images: none were logged".to_owned()
    } else {
        format!(
            "Validation images of the last logged epoch, top to bottom: {}",
            names.join(", ")
        )
    }
}

/// Everything the index page shows.
struct Index<'a> {
    /// Every run, unseen-garment ones included.
    all_runs: &'a [RunSummary],
    /// The unseen-garment runs.
    unseen: &'a [RunSummary],
    t1: &'a Table1,
    claims: &'a Claims,
    ap11: &'a Appendix,
    ap_all: &'a Appendix,
    decoding: &'a DecodingTable,
    ceiling: Option<&'a Ceilings>,
    grid: &'a ValGrid<'a>,
    /// The ordinary runs on the real photos.
    real: &'a RealSection<'a>,
    /// Their overlays beside the ground truth.
    real_figure: &'a RealFigure<'a>,
    /// Whether some ordinary run logs the original protocol's metrics (its curves have data).
    original_curves: bool,
    warnings: &'a [String],
}

fn index_blocks(ix: &Index<'_>) -> Vec<Block> {
    let mut blocks = intro_blocks(ix.all_runs);
    blocks.extend(table1_blocks(ix));
    blocks.extend(claims_blocks(ix.claims));
    blocks.extend(appendix_blocks(ix));
    if !ix.unseen.is_empty() {
        blocks.extend(unseen_blocks(ix.unseen));
    }
    blocks.extend(
        ix.real
            .blocks(img("real_photos.png", &ix.real_figure.caption(), false)),
    );
    blocks.extend(curve_blocks(ix.original_curves));
    blocks.extend(data_blocks(ix.grid));
    blocks.extend(definition_blocks());
    blocks.extend(file_blocks());
    if !ix.warnings.is_empty() {
        blocks.push(Block::Heading(2, "Warnings".to_owned()));
        blocks.push(Block::List(ix.warnings.to_vec()));
    }
    blocks
}

/// A figure of the report: `file` (PNG, and SVG beside it when `svg`) with its caption.
fn img(file: &'static str, caption: &str, svg: bool) -> Block {
    Block::Image {
        file,
        caption: caption.to_owned(),
        svg,
    }
}

/// The title, what the report reads and the departures from the paper.
fn intro_blocks(all_runs: &[RunSummary]) -> Vec<Block> {
    use Block::*;
    let mut blocks = vec![
        Heading(1, TITLE.to_owned()),
        Para(format!(
            "Generated by `garm-report` from {} run logs (`run.mcap`, one per training run); \
             it reads nothing else. The paper is Gomes, Luo and Teixeira, \"GarmNet: Improving \
             Global with Local Perception for Robotic Laundry Folding\" (TAROS 2019); its \
             numbers come from the CTU Color and Depth Image Dataset of Spread Garments \
             (300 validation images).",
            all_runs.len()
        )),
        Para(
            "Data: unless the runs' configuration says otherwise, these runs were trained \
             and validated on the synthetic CTU-like dataset that `garm-data synth` makes, with \
             a model and schedule much smaller than the paper's: compare the trends between \
             ablations with the paper's, not the values."
                .to_owned(),
        ),
    ];
    let departures = departure_blocks(all_runs);
    if !departures.is_empty() {
        blocks.push(Heading(
            2,
            "How this reproduction departs from the paper".to_owned(),
        ));
        blocks.extend(departures);
    }
    blocks
}

/// The runs and Table 1, as a table and as bars.
fn table1_blocks(ix: &Index<'_>) -> Vec<Block> {
    use Block::*;
    let Index {
        all_runs,
        unseen,
        t1,
        ..
    } = *ix;
    let mut blocks = vec![
        Heading(2, "Runs".to_owned()),
        Table(runs_table(all_runs)),
        Heading(
            2,
            "Table 1: garment classification and localization".to_owned(),
        ),
        Table(t1.text_table()),
        Para(TABLE1_NOTE.to_owned()),
    ];
    if !unseen.is_empty() {
        blocks.push(Para(format!(
            "The {} run{} on unseen garments (`split` = `unseen-garments`) {} left out of \
             this table, the appendix, the plots and the claims; see \"Unseen garments (our \
             extension)\" below.",
            unseen.len(),
            if unseen.len() == 1 { "" } else { "s" },
            if unseen.len() == 1 { "is" } else { "are" },
        )));
    }
    blocks.push(img(
        "table1.png",
        "Table 1 as bars: ours (solid) beside the paper (pale)",
        true,
    ));
    blocks
}

/// The paper's claims judged, and the gaps to its numbers.
fn claims_blocks(claims: &Claims) -> Vec<Block> {
    use Block::*;
    let mut blocks = vec![
        Heading(2, "Claims of the paper".to_owned()),
        Table(claims.text_table()),
        Para(CLAIMS_RULE.to_owned()),
        Heading(3, "Gaps to the paper and the scoring".to_owned()),
        Para(claims.gaps_lead()),
    ];
    let gap_sentences = claims.gap_sentences();
    if !gap_sentences.is_empty() {
        blocks.push(List(gap_sentences));
    }
    blocks
}

/// The appendix: AP per landmark class under both interpolations, the two decodings and
/// the detector's ceiling.
fn appendix_blocks(ix: &Index<'_>) -> Vec<Block> {
    use Block::*;
    let Index {
        ap11,
        ap_all,
        decoding,
        ceiling,
        ..
    } = *ix;
    let mut blocks = vec![
        Heading(2, "Appendix: landmark AP per class".to_owned()),
        Heading(3, ap11.interpolation.describe().to_owned()),
        Table(ap11.text_table()),
        Para(ap11.note()),
        img(
            "landmark_ap.png",
            "Per-landmark AP (11-point) of the four models, ours and the paper's",
            true,
        ),
        Heading(3, ap_all.interpolation.describe().to_owned()),
        Table(ap_all.text_table()),
        Para(ap_all.note()),
        Heading(
            3,
            "Decoding: every cell or one point per landmark class".to_owned(),
        ),
        Table(decoding.text_table()),
        Para(decoding.note()),
    ];
    if let Some(c) = ceiling {
        blocks.extend([
            Heading(3, "Detector ceiling".to_owned()),
            Table(c.text_table()),
            Para(CEILING_NOTE.to_owned()),
        ]);
    }
    blocks
}

/// Our extension: the runs validated on garments never seen in training.
fn unseen_blocks(unseen: &[RunSummary]) -> Vec<Block> {
    use Block::*;
    vec![
        Heading(2, "Unseen garments (our extension)".to_owned()),
        Table(unseen_table(unseen)),
        Para(unseen_note(unseen)),
    ]
}

/// The training and validation curves, also scored as the original code when some log
/// has those metrics.
fn curve_blocks(original_curves: bool) -> Vec<Block> {
    use Block::*;
    let mut blocks = vec![
        Heading(2, "Training and validation curves".to_owned()),
        img(
            "loss.png",
            "Training loss (total, weighted sum of the terms) per global step",
            true,
        ),
        img(
            "val_map.png",
            "Validation landmark mAP (11-point, Pascal VOC) per epoch; dashed: the paper's final value",
            true,
        ),
        img(
            "val_clsloc.png",
            "Validation classification+localization error (Pascal VOC) per epoch; dashed: the paper's final value",
            true,
        ),
    ];
    if original_curves {
        blocks.extend([
            img(
                "val_map_original.png",
                "Validation landmark mAP scored as the original code per epoch (runs whose logs \
                 have it); dashed: the paper's final value, scored the same way",
                true,
            ),
            img(
                "val_clsloc_original.png",
                "Validation classification+localization error scored as the original code per \
                 epoch (runs whose logs have it); dashed: the paper's final value, scored the \
                 same way",
                true,
            ),
        ]);
    } else {
        blocks.push(Para(
            "The same curves scored as the original code (`val_map_original.png`, \
             `val_clsloc_original.png`) are empty: no run log has the original protocol's \
             metrics (the logs predate them)."
                .to_owned(),
        ));
    }
    blocks
}

/// The class balance of the A.D. run and the grid of validation images.
fn data_blocks(grid: &ValGrid<'_>) -> Vec<Block> {
    use Block::*;
    vec![
        Heading(2, "Class balance".to_owned()),
        img(
            "class_balance.png",
            "Training images per garment class before and after the balancing of the A.D. run",
            true,
        ),
        Heading(2, "Validation images".to_owned()),
        img("val_grid.png", &grid_caption(grid), false),
    ]
}

/// How every number is defined, and the frames of the logged points.
fn definition_blocks() -> Vec<Block> {
    use Block::*;
    vec![
        Heading(2, "Definitions and frames".to_owned()),
        List(vec![
            "Every number is taken from the `/val/metrics` message of a run's last finished \
             epoch, as the training loop computed it with `garm-eval`; the report recomputes \
             no metric. Rates and AP are printed in percent with one decimal."
                .to_owned(),
            "Classification error: share of validation images whose predicted garment class \
             is wrong."
                .to_owned(),
            "Classification+localization error: share of validation images with the wrong \
             class or a predicted garment box whose IoU with the ground-truth box is below 0.5."
                .to_owned(),
            "Scored as the original code (`original` in `/val/metrics`, `garm-eval`'s original \
             protocol): the same predictions scored as the GarmNet authors' evaluation code \
             scored the paper's numbers. Its classif.+local. error reads the garment boxes, \
             stored as [x, y, w, h], as corners in the IoU; its landmark mAP ranks each \
             image's anchors by confidence, compares predicted offsets (not positions) with \
             the ground truth's, swaps precision and recall in its 11-threshold interpolation \
             and averages over all 27 landmark classes, absent ones counting as 0. Its \
             classification error is plain accuracy, the same as ours. `-` where the logs \
             predate these metrics."
                .to_owned(),
            "Landmark AP (Pascal VOC style): every landmark is a fixed-size square (the anchor \
             size) centred on its point; predictions of a class, sorted by score, are true \
             positives when their square has IoU >= 0.5 with a not yet matched ground-truth \
             square of the class in the same image. 11-point AP (VOC 2007) and all-point AP \
             (VOC 2010) are both given. mAP: mean over the landmark classes with ground truth \
             in the validation set; classes without are shown as `-`."
                .to_owned(),
            "Duplicates per image (`garm-eval`): for each validation image and landmark \
             class, the predicted landmarks (those above the model's score threshold) beyond \
             max(1, ground-truth landmarks of that class in the image), summed over images \
             and classes and divided by the images; `-` for logs that predate the measure."
                .to_owned(),
            "Split: the `split` key of a run's `run` record; `unseen-garments` marks runs \
             validated on garments never seen in training, shown only in their own section."
                .to_owned(),
            "Several runs (seeds) of one model: mean ± sample standard deviation (divisor \
             n - 1) over the runs."
                .to_owned(),
            "Frames: boxes and landmarks of `/val/sample` are in pixels of the logged \
             validation PNG, origin at the top-left corner of the top-left pixel, x right, \
             y down; the image grid scales image and points by one factor."
                .to_owned(),
            "Ablations: `base` GarmNet; `sc` GarmNet (S.C.), with the spatial one-landmark-\
             per-class loss; `bridge` GarmNet-B, the landmark class map fed into the garment \
             localizer; `ad` GarmNet-B (A.D.), GarmNet-B trained on the class-balanced, \
             noise-augmented training set."
                .to_owned(),
        ]),
    ]
}

/// The files the report writes.
fn file_blocks() -> Vec<Block> {
    use Block::*;
    vec![
        Heading(2, "Files".to_owned()),
        List(vec![
            "`table1.md`, `table1.csv`: Table 1 (percent; CSV with std, scored as the \
             original code, and paper columns)."
                .to_owned(),
            "`claims.md`, `claims.csv`: the paper's claims with our numbers and verdicts under \
             both scorings, and the gaps to the paper (CSV: one row per test)."
                .to_owned(),
            "`appendix.md`, `appendix.csv`, `appendix_all_point.csv`: per-landmark AP, \
             11-point (with the columns scored as the original code) and all-point."
                .to_owned(),
            "`val_map_original.*`, `val_clsloc_original.*`: the validation curves scored as \
             the original code."
                .to_owned(),
            "`real_photos.csv`, `real_photos.png`: the real photos each run predicted \
             (CSV: one row per run and photo, the predicted class, its score, right or \
             wrong, the landmarks found and counted of PCK@0.1; PNG: the overlays the runs \
             drew beside the ground truth)."
                .to_owned(),
            "`*.png`, `*.svg`: the plots (`val_grid` and `real_photos` as PNG only); text \
             drawn with the embedded DejaVu Sans font."
                .to_owned(),
            "`index.md`, `index.html`: this page; the HTML embeds the PNG plots.".to_owned(),
        ]),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{metrics, run_with_epochs};

    #[test]
    fn report_of_hand_made_runs_has_every_file_and_is_deterministic() {
        let runs = vec![
            run_with_epochs("base-1", Ablation::Base, 1, &[metrics(1, 0.1, 0.5, 0.2)]),
            run_with_epochs("ad-1", Ablation::Ad, 1, &[metrics(1, 0.0, 0.25, 0.3)]),
        ];
        let a = build_report(&runs, None, vec![], &ReportOptions::default()).unwrap();
        let names: Vec<&str> = a.files.keys().copied().collect();
        assert_eq!(names, REPORT_FILES);
        assert!(
            a.warnings
                .contains(&"no run of GarmNet (S.C.) (sc) in the logs".to_owned())
        );
        let index = String::from_utf8(a.files["index.md"].clone()).unwrap();
        assert!(index.contains(
            "| `base-1` | GarmNet | 1 | - | 1 | 10 | 0 | 10.0 | 50.0 | 20.0 | - | complete |"
        ));
        assert!(index.contains("## Warnings"));
        // The HTML renders the run names' code spans, not their Markdown backticks.
        let html = String::from_utf8(a.files["index.html"].clone()).unwrap();
        assert!(html.contains("<td class=\"l\"><code>base-1</code></td>"));
        assert!(
            !html.contains('`'),
            "a Markdown backtick reached index.html"
        );
        // Nor any other Markdown markup outside code: the Claims verdicts are bold, and
        // what a browser shows must not be asterisks. The Markdown has them.
        assert!(
            index.contains("**"),
            "the test needs emphasis in the Markdown"
        );
        assert!(html.contains("<strong>"));
        let mut outside_code = String::new();
        for (i, piece) in html.split("<code>").enumerate() {
            outside_code.push_str(if i == 0 {
                piece
            } else {
                piece.split_once("</code>").map_or("", |(_, after)| after)
            });
        }
        for markup in ["**", "*", "](", "`", "![", "\n## ", "\n| "] {
            assert!(
                !outside_code.contains(markup),
                "Markdown markup {markup:?} reached index.html outside <code>"
            );
        }
        let b = build_report(&runs, None, vec![], &ReportOptions::default()).unwrap();
        assert_eq!(a.files, b.files);
        // No unseen runs, no ceiling, no departures: none of their sections.
        assert!(!index.contains("Unseen garments"));
        assert!(!index.contains("Detector ceiling"));
        assert!(!index.contains("departs from the paper"));
        assert!(index.contains("## Claims of the paper"));
        // Logs without the original protocol: its curves are written but not shown, and the
        // index says why.
        assert!(!index.contains("](val_map_original.png)"));
        assert!(index.contains(
            "(`val_map_original.png`, `val_clsloc_original.png`) are empty: no run log has the \
             original protocol's metrics"
        ));
        assert!(index.contains("No run log has the original protocol's metrics"));
    }

    #[test]
    fn the_original_protocol_reaches_table1_the_curves_and_the_claims() {
        use crate::test_data::with_original;
        // Base: VOC 0.5, original 0.6 (one run); ad predates the original protocol.
        let runs = vec![
            run_with_epochs(
                "base-1",
                Ablation::Base,
                1,
                &[with_original(metrics(1, 0.1, 0.5, 0.2), 0.6, 0.3, &[])],
            ),
            run_with_epochs("ad-1", Ablation::Ad, 1, &[metrics(1, 0.0, 0.25, 0.3)]),
        ];
        let r = build_report(&runs, None, vec![], &ReportOptions::default()).unwrap();
        let index = String::from_utf8(r.files["index.md"].clone()).unwrap();
        // Table 1: GarmNet 50.0 (VOC), 60.0 (original), 56.7 (paper); ad "-".
        assert!(
            index.contains("| GarmNet | 1 | 10.0 | 0.0 | 50.0 | 60.0 | 56.7 |"),
            "{index}"
        );
        assert!(index.contains("| GarmNet-B (A.D.) | 1 | 0.0 | 0.0 | 25.0 | - | 17.8 |"));
        for png in ["val_map_original.png", "val_clsloc_original.png"] {
            assert!(index.contains(&format!("]({png})")), "{png}");
        }
        // VOC 50.0 is 56.7 - 50.0 = 6.7 below the paper's, the original 60.0 is 3.3 above: the
        // scoring moves ours across the paper's number.
        assert!(
            index.contains(
                "Scored as the original code, GarmNet's classif.+local. error is 60.0 % against \
                 the paper's 56.7 %; scored by Pascal VOC it is 50.0 %. The scoring moves ours \
                 from 6.7 points below the paper's to 3.3 points above; those 3.3 points are \
                 the model's or the data's."
            ),
            "{index}"
        );
        let claims = String::from_utf8(r.files["claims.md"].clone()).unwrap();
        assert!(claims.contains("| (a) | as the original code | as above |"));
        // The original curves have the base run's point (epoch 1, 60 %).
        let curve = EpochPlot::from_runs(&runs, EpochMetric::ClsLocErrorOriginal);
        assert_eq!(curve.series.len(), 1);
        assert_eq!(curve.series[0].points, vec![(1, 60.0)]);
    }

    #[test]
    fn unseen_runs_stay_out_of_table1_and_the_claims() {
        // Ordinary base: cls_loc 0.5. Unseen base: cls_loc 0.9, in its own section only.
        let mut unseen = run_with_epochs("base-u", Ablation::Base, 2, &[metrics(1, 0.0, 0.9, 0.1)]);
        unseen.split = Some(crate::runs::UNSEEN_SPLIT.to_owned());
        let mut stratified =
            run_with_epochs("base-1", Ablation::Base, 1, &[metrics(1, 0.1, 0.5, 0.2)]);
        stratified.split = Some("stratified".to_owned());
        let runs = vec![stratified, unseen];
        let r = build_report(&runs, None, vec![], &ReportOptions::default()).unwrap();
        let base = r.table1.row(Ablation::Base);
        assert_eq!(base.seeds, vec![1]);
        assert_eq!(base.cls_loc_error.unwrap().mean, 0.5);
        let a = &r.claims.claims[0].tests[0];
        assert_eq!(a.b.unwrap().mean, 0.5);
        let index = String::from_utf8(r.files["index.md"].clone()).unwrap();
        assert!(index.contains("## Unseen garments (our extension)"));
        assert!(
            index.contains("| GarmNet | 1 | 10 | 0.0 | 90.0 | 10.0 | - |"),
            "{index}"
        );
        // Both runs are listed with their split.
        assert!(index.contains("| `base-u` | GarmNet | 2 | unseen-garments |"));
        assert!(index.contains("| `base-1` | GarmNet | 1 | stratified |"));
    }

    #[test]
    fn ceiling_and_departures_are_shown_when_present() {
        let mut run = run_with_epochs("base-1", Ablation::Base, 1, &[metrics(1, 0.1, 0.5, 0.2)]);
        run.departures = vec!["detector on conv3_x instead of conv4_x".to_owned()];
        let ceiling = Ceilings::from_json_str(
            r#"{"ceilings": [{"profile": "quick", "image_size_px": 128, "grid": 14,
               "stride_px": 8.65, "box_px": 14.86, "detector_map": "conv3", "images": 300,
               "map_11pt": 0.97, "map_all": 0.98, "classification_error": 0.0,
               "cls_loc_error": 0.0}]}"#,
            std::path::Path::new("ceiling.json"),
        )
        .unwrap();
        let r = build_report(&[run], Some(&ceiling), vec![], &ReportOptions::default()).unwrap();
        let index = String::from_utf8(r.files["index.md"].clone()).unwrap();
        assert!(index.contains(
            "## How this reproduction departs from the paper\n\nFrom the \
             `departures_from_paper` list of the runs' configuration (the same in every run):\n\n\
             - detector on conv3_x instead of conv4_x\n"
        ));
        assert!(index.contains("### Detector ceiling"));
        assert!(index.contains("| quick | 128 | 14 x 14 | 8.65 | 14.86 | `conv3` | 300 | 97.0 |"));
        let appendix = String::from_utf8(r.files["appendix.md"].clone()).unwrap();
        assert!(appendix.contains("## Detector ceiling"));
        let html = String::from_utf8(r.files["index.html"].clone()).unwrap();
        assert!(html.contains("<td class=\"l\"><code>conv3</code></td>"));
    }
}
