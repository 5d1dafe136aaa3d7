//! Table 1 of the paper: classification error and classification+localization error of each
//! ablation's last finished epoch, ours (mean ± sample std over seeds; the latter scored both
//! by Pascal VOC and as the original code) beside the paper's.

use garm_runlog::ValMetrics;
use polars::prelude::*;

use crate::ablation::Ablation;
use crate::error::ReportError;
use crate::paper::{PaperTable1Row, paper_table1};
use crate::runs::{RunSummary, runs_of};
use crate::stats::{Spread, fixed1, round_to, spread_cell};
use crate::table::{Align, TextTable, csv_bytes, frame};

/// One row of Table 1.
#[derive(Debug, Clone, PartialEq)]
pub struct Table1Row {
    /// The ablation.
    pub ablation: Ablation,
    /// Seeds of the runs the row averages (runs with at least one finished epoch), in run order.
    pub seeds: Vec<u64>,
    /// Classification error of the last finished epoch, fraction; `None` without runs.
    pub classification_error: Option<Spread>,
    /// Classification + localization error of the last finished epoch, fraction (Pascal VOC:
    /// IoU of the boxes as corners).
    pub cls_loc_error: Option<Spread>,
    /// The same error scored as the original code (`ValMetrics::original`), fraction, over
    /// the runs whose last finished epoch has it; `None` when none has (older logs).
    pub cls_loc_error_original: Option<Spread>,
    /// The paper's row; `None` for `sc`, which the paper's Table 1 does not have.
    pub paper: Option<PaperTable1Row>,
}

/// Table 1: one row per ablation, in the order of [`Ablation::ALL`].
///
/// The paper's table has rows for GarmNet, GarmNet-B and GarmNet-B (A.D.) only; ours adds
/// GarmNet (S.C.) with empty paper cells, so that every ablation that ran is shown.
#[derive(Debug, Clone, PartialEq)]
pub struct Table1 {
    /// The rows.
    pub rows: Vec<Table1Row>,
}

/// Builds Table 1 from the final epoch's `/val/metrics` of every run. Runs without a
/// finished epoch are skipped.
pub fn table1(runs: &[RunSummary]) -> Table1 {
    let rows = Ablation::ALL
        .into_iter()
        .map(|ablation| {
            let finals: Vec<(u64, &ValMetrics)> = runs_of(runs, ablation)
                .filter_map(|r| r.final_metrics().map(|m| (r.seed, m)))
                .collect();
            let of = |f: &dyn Fn(&ValMetrics) -> Option<f64>| {
                Spread::of(&finals.iter().filter_map(|(_, m)| f(m)).collect::<Vec<_>>())
            };
            Table1Row {
                ablation,
                seeds: finals.iter().map(|f| f.0).collect(),
                classification_error: of(&|m| Some(m.classification_error)),
                cls_loc_error: of(&|m| Some(m.cls_loc_error)),
                cls_loc_error_original: of(&|m| m.original.as_ref().map(|o| o.cls_loc_error)),
                paper: paper_table1(ablation).copied(),
            }
        })
        .collect();
    Table1 { rows }
}

fn paper_cell(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_owned(), fixed1)
}

/// The cell of a spread over `n_of` of the row's `runs` runs: [`spread_cell`], followed by
/// `(n of runs runs)` when some runs lack the value (logs that predate it).
fn partial_spread_cell(spread: Option<Spread>, runs: usize) -> String {
    match spread {
        Some(s) if s.n < runs => format!("{} ({} of {runs} runs)", spread_cell(spread), s.n),
        _ => spread_cell(spread),
    }
}

impl Table1 {
    /// The row of `ablation`.
    pub fn row(&self, ablation: Ablation) -> &Table1Row {
        &self.rows[ablation.index()]
    }

    /// Whether any row averages several runs (the plots then draw error bars).
    pub fn has_several_seeds(&self) -> bool {
        self.rows.iter().any(|r| r.seeds.len() > 1)
    }

    /// The table as formatted cells (percent, one decimal).
    pub fn text_table(&self) -> TextTable {
        TextTable {
            header: [
                "model",
                "runs",
                "classification error, ours (%)",
                "classification error, paper (%)",
                "classif.+local. error, ours (%)",
                ORIGINAL_HEADER,
                "classif.+local. error, paper (%)",
            ]
            .map(String::from)
            .to_vec(),
            align: vec![
                Align::Left,
                Align::Right,
                Align::Right,
                Align::Right,
                Align::Right,
                Align::Right,
                Align::Right,
            ],
            rows: self
                .rows
                .iter()
                .map(|r| {
                    vec![
                        r.ablation.paper_name().to_owned(),
                        r.seeds.len().to_string(),
                        spread_cell(r.classification_error),
                        paper_cell(r.paper.map(|p| p.classification_error_pct)),
                        spread_cell(r.cls_loc_error),
                        partial_spread_cell(r.cls_loc_error_original, r.seeds.len()),
                        paper_cell(r.paper.map(|p| p.cls_loc_error_pct)),
                    ]
                })
                .collect(),
        }
    }

    /// The table as a data frame, percent rounded to 3 decimals; the std columns are empty for
    /// fewer than two runs, the paper columns for `sc`, the original columns for runs whose
    /// logs predate the original protocol's metrics.
    pub fn data_frame(&self) -> Result<DataFrame, ReportError> {
        let pct = |s: Option<Spread>| s.map(|s| round_to(100.0 * s.mean, 3));
        let std = |s: Option<Spread>| s.and_then(|s| s.std).map(|v| round_to(100.0 * v, 3));
        let r = &self.rows;
        frame(
            vec![
                Column::new(
                    "ablation".into(),
                    r.iter().map(|r| r.ablation.id()).collect::<Vec<_>>(),
                ),
                Column::new(
                    "model".into(),
                    r.iter()
                        .map(|r| r.ablation.paper_name())
                        .collect::<Vec<_>>(),
                ),
                Column::new(
                    "runs".into(),
                    r.iter().map(|r| r.seeds.len() as u32).collect::<Vec<_>>(),
                ),
                Column::new(
                    "classification_error_pct".into(),
                    r.iter()
                        .map(|r| pct(r.classification_error))
                        .collect::<Vec<_>>(),
                ),
                Column::new(
                    "classification_error_std_pct".into(),
                    r.iter()
                        .map(|r| std(r.classification_error))
                        .collect::<Vec<_>>(),
                ),
                Column::new(
                    "paper_classification_error_pct".into(),
                    r.iter()
                        .map(|r| r.paper.map(|p| p.classification_error_pct))
                        .collect::<Vec<_>>(),
                ),
                Column::new(
                    "cls_loc_error_pct".into(),
                    r.iter().map(|r| pct(r.cls_loc_error)).collect::<Vec<_>>(),
                ),
                Column::new(
                    "cls_loc_error_std_pct".into(),
                    r.iter().map(|r| std(r.cls_loc_error)).collect::<Vec<_>>(),
                ),
                Column::new(
                    "cls_loc_error_original_pct".into(),
                    r.iter()
                        .map(|r| pct(r.cls_loc_error_original))
                        .collect::<Vec<_>>(),
                ),
                Column::new(
                    "cls_loc_error_original_std_pct".into(),
                    r.iter()
                        .map(|r| std(r.cls_loc_error_original))
                        .collect::<Vec<_>>(),
                ),
                Column::new(
                    "paper_cls_loc_error_pct".into(),
                    r.iter()
                        .map(|r| r.paper.map(|p| p.cls_loc_error_pct))
                        .collect::<Vec<_>>(),
                ),
            ],
            "table1.csv",
        )
    }

    /// `table1.csv`.
    pub fn csv(&self) -> Result<Vec<u8>, ReportError> {
        csv_bytes(self.data_frame()?, "table1.csv")
    }

    /// `table1.md`: a title, the table and what its numbers are.
    pub fn markdown(&self) -> String {
        format!(
            "# Table 1: garment classification and classification+localization error\n\n{}\n{}\n",
            self.text_table().to_markdown(),
            TABLE1_NOTE
        )
    }
}

/// The header of the column scored as the original code.
pub const ORIGINAL_HEADER: &str = "classif.+local. error, ours scored as the original code (%)";

/// What Table 1's numbers are, printed under it.
pub const TABLE1_NOTE: &str = "Errors in percent of the validation images, from the last \
finished epoch of each run. Classification error: wrong garment class. Classif.+local. error, \
ours: wrong class or garment box IoU < 0.5, the IoU of the predicted and ground-truth boxes as \
Pascal VOC computes it. Scored as the original code: the same predictions scored as the \
GarmNet authors' evaluation code scored them (`garm-eval`'s original protocol): it stores \
each garment box as [x, y, w, h] and hands it to an IoU written for corners, so it takes \
(x, y) and (w, h) for the two corners, and a garment whose box starts further right than it \
is wide (or lower than it is tall) is never localized. The paper's numbers were scored that \
way, so the column to compare with the paper's is the one scored as the original code; the \
classification error is the same under both scorings. `-` in that column: the logs predate \
the original protocol's metrics (\"n of m runs\": only n of the runs have them). With several \
runs (seeds) per model: mean ± sample standard deviation; `runs` counts them. The paper's \
Table 1 has no GarmNet (S.C.) row.";

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{metrics, run_with_epochs};

    #[test]
    fn one_run_per_ablation_gives_its_final_epoch() {
        let runs = vec![run_with_epochs(
            "b",
            Ablation::Base,
            1,
            &[metrics(1, 0.5, 0.9, 0.1), metrics(2, 0.25, 0.6, 0.2)],
        )];
        let t = table1(&runs);
        assert_eq!(t.rows.len(), 4);
        let base = t.row(Ablation::Base);
        assert_eq!(base.seeds, vec![1]);
        // The last epoch (2), not the first and not a mean over epochs.
        assert_eq!(base.classification_error.unwrap().mean, 0.25);
        assert_eq!(base.cls_loc_error.unwrap().mean, 0.6);
        assert_eq!(base.cls_loc_error.unwrap().std, None);
        assert_eq!(t.row(Ablation::Sc).cls_loc_error, None);
        assert!(!t.has_several_seeds());
        let text = t.text_table();
        // A log without `original` (older logs): "-" in the column scored as the original code.
        assert_eq!(base.cls_loc_error_original, None);
        assert_eq!(
            text.rows[0],
            ["GarmNet", "1", "25.0", "0.0", "60.0", "-", "56.7"]
        );
        assert_eq!(
            text.rows[1],
            ["GarmNet (S.C.)", "0", "-", "-", "-", "-", "-"]
        );
        assert_eq!(text.rows[3][0], "GarmNet-B (A.D.)");
        assert_eq!(text.rows[3][6], "17.8");
        assert_eq!(text.header[5], ORIGINAL_HEADER);
    }

    #[test]
    fn three_seeds_give_mean_and_sample_std() {
        // cls_loc errors 0.30, 0.40, 0.50: mean 0.40; deviations -0.1, 0, 0.1; sample
        // variance (0.01 + 0 + 0.01) / 2 = 0.01; std 0.1 -> "40.0 ± 10.0".
        // classification errors 0, 0, 0.03: mean 0.01; deviations -0.01, -0.01, 0.02;
        // variance (0.0001 + 0.0001 + 0.0004) / 2 = 0.0003; std 0.017320... -> "1.0 ± 1.7".
        let runs: Vec<RunSummary> = [(3, 0.0, 0.30), (1, 0.0, 0.40), (2, 0.03, 0.50)]
            .into_iter()
            .map(|(seed, cls, cls_loc)| {
                run_with_epochs(
                    &format!("ad-{seed}"),
                    Ablation::Ad,
                    seed,
                    &[metrics(4, cls, cls_loc, 0.3)],
                )
            })
            .collect();
        let t = table1(&runs);
        let ad = t.row(Ablation::Ad);
        assert_eq!(ad.seeds, vec![3, 1, 2]);
        let cl = ad.cls_loc_error.unwrap();
        assert!((cl.mean - 0.4).abs() < 1e-12);
        assert!((cl.std.unwrap() - 0.1).abs() < 1e-12);
        assert!((ad.classification_error.unwrap().std.unwrap() - 0.0003_f64.sqrt()).abs() < 1e-12);
        assert!(t.has_several_seeds());
        let text = t.text_table();
        assert_eq!(text.rows[3][1], "3");
        assert_eq!(text.rows[3][2], "1.0 ± 1.7");
        assert_eq!(text.rows[3][4], "40.0 ± 10.0");
        let csv = String::from_utf8(t.csv().unwrap()).unwrap();
        let ad_line = csv.lines().find(|l| l.starts_with("ad,")).unwrap();
        assert_eq!(
            ad_line,
            "ad,GarmNet-B (A.D.),3,1.000,1.732,0.000,40.000,10.000,,,17.800"
        );
    }

    #[test]
    fn the_original_column_is_the_mean_over_the_runs_that_have_it() {
        use crate::test_data::with_original;
        // Base seeds 1 and 2 scored as the original code: 0.30 and 0.34 -> mean 0.32;
        // deviations -0.02, +0.02; sample variance 0.0008 / 1; std 0.028284 -> "32.0 ± 2.8".
        // Seed 3 predates the field: it counts in `runs` (3) but not in the original column.
        let run = |seed, m| run_with_epochs(&format!("base-{seed}"), Ablation::Base, seed, &[m]);
        let runs = vec![
            run(1, with_original(metrics(2, 0.0, 0.60, 0.3), 0.30, 0.2, &[])),
            run(2, with_original(metrics(2, 0.0, 0.62, 0.3), 0.34, 0.2, &[])),
            run(3, metrics(2, 0.0, 0.64, 0.3)),
            // One bridge run with it: 0.125 -> "12.5", no std.
            run_with_epochs(
                "bridge-1",
                Ablation::Bridge,
                1,
                &[with_original(metrics(2, 0.0, 0.4, 0.3), 0.125, 0.2, &[])],
            ),
        ];
        let t = table1(&runs);
        let base = t.row(Ablation::Base);
        let o = base.cls_loc_error_original.unwrap();
        assert_eq!(o.n, 2);
        assert!((o.mean - 0.32).abs() < 1e-12);
        assert!((o.std.unwrap() - 0.0008_f64.sqrt()).abs() < 1e-12);
        // Ours (VOC) still over all three: 0.60, 0.62, 0.64 -> 62.0 ± 2.0.
        let text = t.text_table();
        assert_eq!(
            text.rows[0][4..],
            ["62.0 ± 2.0", "32.0 ± 2.8 (2 of 3 runs)", "56.7"]
        );
        assert_eq!(text.rows[2][4..], ["40.0", "12.5", "32.0"]);
        let csv = String::from_utf8(t.csv().unwrap()).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines[1],
            "base,GarmNet,3,0.000,0.000,0.000,62.000,2.000,32.000,2.828,56.700"
        );
        assert_eq!(
            lines[3],
            "bridge,GarmNet-B,1,0.000,,0.000,40.000,,12.500,,32.000"
        );
        // The note tells which column to compare with the paper's.
        assert!(TABLE1_NOTE.contains(
            "the column to compare with the paper's is the one scored as the original code"
        ));
        assert!(t.markdown().contains(ORIGINAL_HEADER));
    }

    #[test]
    fn runs_without_finished_epochs_are_left_out() {
        let runs = vec![
            run_with_epochs("a", Ablation::Bridge, 1, &[]),
            run_with_epochs("b", Ablation::Bridge, 2, &[metrics(1, 0.1, 0.2, 0.3)]),
        ];
        let row = &table1(&runs).rows[Ablation::Bridge.index()];
        assert_eq!(row.seeds, vec![2]);
        assert_eq!(row.cls_loc_error.unwrap().n, 1);
    }

    #[test]
    fn csv_header_names_units() {
        let csv = String::from_utf8(table1(&[]).csv().unwrap()).unwrap();
        assert_eq!(
            csv.lines().next().unwrap(),
            "ablation,model,runs,classification_error_pct,classification_error_std_pct,\
             paper_classification_error_pct,cls_loc_error_pct,cls_loc_error_std_pct,\
             cls_loc_error_original_pct,cls_loc_error_original_std_pct,paper_cls_loc_error_pct"
        );
        assert_eq!(csv.lines().nth(2).unwrap(), "sc,GarmNet (S.C.),0,,,,,,,,");
    }
}
