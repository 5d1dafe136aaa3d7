//! The paper's appendix table: landmark AP per landmark class for the four ablations, mean
//! AP first, rows in the paper's order, ours (mean ± sample std over seeds; in the 11-point
//! table also scored as the original code) beside the paper's.

use polars::prelude::*;

use garm_runlog::ValMetrics;
use garm_taxonomy::{PAPER_LANDMARK_ROWS, Taxonomy};

use crate::ablation::Ablation;
use crate::error::ReportError;
use crate::paper::{PAPER_APPENDIX, PAPER_MEAN_AP_PCT};
use crate::runs::{RunSummary, runs_of};
use crate::stats::{Spread, fixed1, round_to, spread_cell};
use crate::table::{Align, TextTable, csv_bytes, frame};

/// Which AP interpolation a table shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    /// 11-point interpolation (Pascal VOC 2007, the paper's era): `ap_11pt`, `map_11pt`.
    ElevenPoint,
    /// All-point interpolation (VOC 2010 onwards): `ap_all`, `map_all`.
    AllPoint,
}

impl Interpolation {
    /// The per-landmark AP of `m` for this interpolation.
    pub fn ap(self, m: &ValMetrics, landmark: &str) -> Option<f64> {
        match self {
            Self::ElevenPoint => m.ap_11pt.get(landmark).copied(),
            Self::AllPoint => m.ap_all.get(landmark).copied(),
        }
    }

    /// The mean AP of `m` for this interpolation.
    pub fn map(self, m: &ValMetrics) -> f64 {
        match self {
            Self::ElevenPoint => m.map_11pt,
            Self::AllPoint => m.map_all,
        }
    }

    /// Human-readable name.
    pub fn describe(self) -> &'static str {
        match self {
            Self::ElevenPoint => "11-point interpolated AP (VOC 2007)",
            Self::AllPoint => "all-point interpolated AP (VOC 2010)",
        }
    }

    /// Whether the table has the columns scored as the original code: the 11-point one only
    /// (the original code has a single, 11-threshold interpolation).
    pub fn has_original(self) -> bool {
        self == Self::ElevenPoint
    }

    /// The CSV file name of the appendix table.
    pub fn csv_name(self) -> &'static str {
        match self {
            Self::ElevenPoint => "appendix.csv",
            Self::AllPoint => "appendix_all_point.csv",
        }
    }
}

/// One row of the appendix table.
#[derive(Debug, Clone, PartialEq)]
pub struct AppendixRow {
    /// The landmark name, or `None` for the mean AP row.
    pub landmark: Option<String>,
    /// The row label (`mean AP`, `garm_taxonomy::PAPER_LANDMARK_ROWS`' label for CTU's
    /// classes, the class name for another taxonomy's).
    pub label: String,
    /// Our AP per ablation ([`Ablation::index`]), fraction: over the runs whose last epoch has
    /// the class; `None` when no run has it (no ground truth of the class in our validation
    /// set, or no run of the ablation).
    pub ours: [Option<Spread>; 4],
    /// Our AP scored as the original code per ablation, fraction, over the runs whose last
    /// epoch has it (`ValMetrics::original`: `map` for the mean row, `ap` for a landmark);
    /// `None` without such runs, and always in the all-point table.
    pub original: [Option<Spread>; 4],
    /// The paper's AP, percent, per ablation; `None` for a class the paper has not (another
    /// taxonomy's).
    pub paper_pct: Option<[f64; 4]>,
}

/// The appendix table: the mean AP row, then one row per landmark class: CTU's 27 in the
/// paper's order, or another taxonomy's in id order.
#[derive(Debug, Clone, PartialEq)]
pub struct Appendix {
    /// The interpolation of our AP values.
    pub interpolation: Interpolation,
    /// The rows.
    pub rows: Vec<AppendixRow>,
    /// Number of runs with a finished epoch per ablation.
    pub runs: [usize; 4],
}

/// Builds the appendix table from the final epoch's `/val/metrics` of every run, whose
/// classes are `taxonomy`'s. The paper's column is filled for CTU's classes only: another
/// taxonomy's mean AP is not the paper's measure either.
pub fn appendix(
    runs: &[RunSummary],
    interpolation: Interpolation,
    taxonomy: &Taxonomy,
) -> Appendix {
    let finals: [Vec<&ValMetrics>; 4] = Ablation::ALL.map(|a| {
        runs_of(runs, a)
            .filter_map(RunSummary::final_metrics)
            .collect()
    });
    // The original protocol's value of one row (`None`: its mean AP) of each ablation.
    let original = |landmark: Option<&str>| -> [Option<Spread>; 4] {
        std::array::from_fn(|i| {
            if !interpolation.has_original() {
                return None;
            }
            let v: Vec<f64> = finals[i]
                .iter()
                .filter_map(|m| m.original.as_ref())
                .filter_map(|o| match landmark {
                    None => Some(o.map),
                    Some(name) => o.ap.get(name).copied(),
                })
                .collect();
            Spread::of(&v)
        })
    };
    let ctu = taxonomy.is_ctu();
    let rows_of_taxonomy: Vec<(String, String, Option<[f64; 4]>)> = if ctu {
        PAPER_LANDMARK_ROWS
            .iter()
            .zip(&PAPER_APPENDIX)
            .map(|((name, label), paper)| {
                debug_assert_eq!(*name, paper.landmark);
                (name.to_string(), label.to_string(), Some(paper.ap_pct))
            })
            .collect()
    } else {
        taxonomy
            .landmark_names()
            .into_iter()
            .map(|n| (n.to_string(), n.to_string(), None))
            .collect()
    };
    let mut rows = Vec::with_capacity(1 + rows_of_taxonomy.len());
    rows.push(AppendixRow {
        landmark: None,
        label: "mean AP".to_string(),
        ours: std::array::from_fn(|i| {
            let v: Vec<f64> = finals[i].iter().map(|m| interpolation.map(m)).collect();
            Spread::of(&v)
        }),
        original: original(None),
        paper_pct: ctu.then_some(PAPER_MEAN_AP_PCT),
    });
    for (name, label, paper_pct) in rows_of_taxonomy {
        rows.push(AppendixRow {
            ours: std::array::from_fn(|i| {
                let v: Vec<f64> = finals[i]
                    .iter()
                    .filter_map(|m| interpolation.ap(m, &name))
                    .collect();
                Spread::of(&v)
            }),
            original: original(Some(&name)),
            landmark: Some(name),
            label,
            paper_pct,
        });
    }
    Appendix {
        interpolation,
        rows,
        runs: finals.map(|f| f.len()),
    }
}

impl Appendix {
    /// The row of `landmark`, or the mean row for `None`.
    pub fn row(&self, landmark: Option<&str>) -> Option<&AppendixRow> {
        self.rows.iter().find(|r| r.landmark.as_deref() == landmark)
    }

    /// The table as formatted cells (percent, one decimal, `-` for no value): per ablation
    /// ours, (11-point table only) ours scored as the original code, the paper's.
    pub fn text_table(&self) -> TextTable {
        let with_original = self.interpolation.has_original();
        let mut header = vec!["landmark".to_owned()];
        let mut align = vec![Align::Left];
        for a in Ablation::ALL {
            header.push(format!("{}, ours", a.paper_name()));
            align.push(Align::Right);
            if with_original {
                header.push(format!("{}, scored as the original code", a.paper_name()));
                align.push(Align::Right);
            }
            header.push(format!("{}, paper", a.paper_name()));
            align.push(Align::Right);
        }
        let rows = self
            .rows
            .iter()
            .map(|r| {
                let mut cells = vec![r.label.clone()];
                for a in Ablation::ALL {
                    cells.push(spread_cell(r.ours[a.index()]));
                    if with_original {
                        cells.push(spread_cell(r.original[a.index()]));
                    }
                    cells.push(r.paper_pct.map_or("-".to_owned(), |p| fixed1(p[a.index()])));
                }
                cells
            })
            .collect();
        TextTable {
            header,
            align,
            rows,
        }
    }

    /// The table as a data frame: `landmark` (`mean` for the mean row), `label`, then per
    /// ablation id `ID_ap_pct`, `ID_ap_std_pct`, `ID_runs`, (11-point table only)
    /// `ID_original_ap_pct`, `ID_original_ap_std_pct`, `ID_original_runs`, then
    /// `ID_paper_ap_pct`; percent rounded to 3 decimals, empty cells for no value.
    pub fn data_frame(&self) -> Result<DataFrame, ReportError> {
        let table = self.interpolation.csv_name();
        let mut columns = vec![
            Column::new(
                "landmark".into(),
                self.rows
                    .iter()
                    .map(|r| r.landmark.as_deref().unwrap_or("mean"))
                    .collect::<Vec<_>>(),
            ),
            Column::new(
                "label".into(),
                self.rows
                    .iter()
                    .map(|r| r.label.as_str())
                    .collect::<Vec<_>>(),
            ),
        ];
        for a in Ablation::ALL {
            let i = a.index();
            let id = a.id();
            let mut spread_columns =
                |prefix: &str, pick: &dyn Fn(&AppendixRow) -> Option<Spread>| {
                    columns.push(Column::new(
                        format!("{id}_{prefix}ap_pct").into(),
                        self.rows
                            .iter()
                            .map(|r| pick(r).map(|s| round_to(100.0 * s.mean, 3)))
                            .collect::<Vec<_>>(),
                    ));
                    columns.push(Column::new(
                        format!("{id}_{prefix}ap_std_pct").into(),
                        self.rows
                            .iter()
                            .map(|r| pick(r).and_then(|s| s.std).map(|v| round_to(100.0 * v, 3)))
                            .collect::<Vec<_>>(),
                    ));
                    columns.push(Column::new(
                        format!("{id}_{prefix}runs").into(),
                        self.rows
                            .iter()
                            .map(|r| pick(r).map_or(0, |s| s.n as u32))
                            .collect::<Vec<_>>(),
                    ));
                };
            spread_columns("", &|r| r.ours[i]);
            if self.interpolation.has_original() {
                spread_columns("original_", &|r| r.original[i]);
            }
            columns.push(Column::new(
                format!("{id}_paper_ap_pct").into(),
                self.rows
                    .iter()
                    .map(|r| r.paper_pct.map(|p| p[i]))
                    .collect::<Vec<_>>(),
            ));
        }
        frame(columns, table)
    }

    /// The CSV file ([`Interpolation::csv_name`]).
    pub fn csv(&self) -> Result<Vec<u8>, ReportError> {
        csv_bytes(self.data_frame()?, self.interpolation.csv_name())
    }

    /// A note on what the numbers are, printed under the table.
    pub fn note(&self) -> String {
        format!(
            "Landmark {}, percent, from the last finished epoch of each run; runs per model: \
             {}. With several runs: mean ± sample standard deviation over the runs that have \
             the class. `-`: no ground truth of that landmark class in our validation set (AP \
             undefined). The mean AP row is the logged mAP (mean over the classes with ground \
             truth), averaged over runs. The paper does not say which interpolation it used; \
             the 11-point one was the Pascal VOC devkit's at the time. Row labels follow \
             the paper's order with its typos corrected (its 5th row, printed \"Left leg \
             inner\", is right-leg-outer by position). {}",
            self.interpolation.describe(),
            Ablation::ALL
                .iter()
                .map(|a| format!("{} {}", a.paper_name(), self.runs[a.index()]))
                .collect::<Vec<_>>()
                .join(", "),
            if self.interpolation.has_original() {
                ORIGINAL_NOTE
            } else {
                "The original code's scoring has a single interpolation (11 thresholds), so it \
                 is shown in the 11-point table only, not here."
            }
        )
    }
}

/// What the columns scored as the original code are, printed under the 11-point table.
pub const ORIGINAL_NOTE: &str = "Scored as the original code: the same predictions scored as \
the GarmNet authors' evaluation code scored them (`garm-eval`'s original protocol), which the \
paper's numbers come from, so these are the columns to compare with the paper's. It ranks each \
image's anchors by confidence with no score threshold, counts an anchor as a hit when its \
predicted offset (not its position) overlaps that of a ground-truth anchor of its class, \
takes at 11 precision thresholds the largest recall (precision and recall swapped) and \
averages over all 27 landmark classes, a class without ground truth counting as 0; its mean \
AP row is that average, averaged over runs, its landmark rows the AP of each class. `-` in \
these columns: the logs predate the original protocol's metrics.";

/// `appendix.md`: both interpolations, 11-point first.
pub fn appendix_markdown(eleven: &Appendix, all_point: &Appendix) -> String {
    format!(
        "# Appendix: landmark AP per landmark class\n\n## {}\n\n{}\n{}\n\n## {}\n\n{}\n{}\n",
        eleven.interpolation.describe(),
        eleven.text_table().to_markdown(),
        eleven.note(),
        all_point.interpolation.describe(),
        all_point.text_table().to_markdown(),
        all_point.note(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{metrics, metrics_with_ap, run_with_epochs};

    fn runs() -> Vec<RunSummary> {
        vec![
            // Two sc seeds: crotch 11-pt AP 0.4 and 0.6 -> mean 0.5, std sqrt(0.02) = 0.1414.
            run_with_epochs(
                "sc-1",
                Ablation::Sc,
                1,
                &[
                    metrics(1, 0.0, 0.9, 0.0),
                    metrics_with_ap(
                        2,
                        0.3,
                        0.31,
                        &[("crotch", 0.4, 0.45), ("fold_1", 0.2, 0.25)],
                    ),
                ],
            ),
            run_with_epochs(
                "sc-2",
                Ablation::Sc,
                2,
                &[metrics_with_ap(2, 0.5, 0.52, &[("crotch", 0.6, 0.65)])],
            ),
            run_with_epochs(
                "base",
                Ablation::Base,
                1,
                &[metrics_with_ap(3, 0.25, 0.26, &[("top-left", 0.125, 0.13)])],
            ),
        ]
    }

    #[test]
    fn rows_are_mean_then_paper_order() {
        let t = appendix(&runs(), Interpolation::ElevenPoint, Taxonomy::ctu_ref());
        assert_eq!(t.rows.len(), 28);
        assert_eq!(t.rows[0].label, "mean AP");
        assert_eq!(t.rows[0].paper_pct, Some([37.8, 35.7, 34.5, 36.1]));
        assert_eq!(t.rows[5].landmark.as_deref(), Some("right-leg-outer"));
        assert_eq!(t.rows[5].label, "Right leg outer");
        assert_eq!(t.rows[10].landmark.as_deref(), Some("left-sleeve-inner"));
        assert_eq!(t.runs, [1, 2, 0, 0]);
    }

    /// Another taxonomy's rows are its classes in id order, by name, without the paper.
    #[test]
    fn another_taxonomy_gets_its_classes_and_no_paper_column() {
        let mut towels = Taxonomy::ctu();
        towels.name = "towels".into();
        towels.landmarks.truncate(3);
        towels.landmarks.iter_mut().for_each(|l| l.twin = None);
        let t = appendix(&runs(), Interpolation::ElevenPoint, &towels);
        let labels: Vec<&str> = t.rows.iter().map(|r| r.label.as_str()).collect();
        assert_eq!(
            labels,
            ["mean AP", "left-leg-outer", "left-leg-inner", "crotch"]
        );
        assert!(t.rows.iter().all(|r| r.paper_pct.is_none()));
        let table = t.text_table();
        assert!(
            table.rows[3].last().is_some_and(|c| c == "-"),
            "{:?}",
            table.rows[3]
        );
    }

    #[test]
    fn values_are_means_over_seeds_and_absent_classes_are_dashes() {
        let t = appendix(&runs(), Interpolation::ElevenPoint, Taxonomy::ctu_ref());
        let crotch = t.row(Some("crotch")).unwrap();
        let sc = crotch.ours[Ablation::Sc.index()].unwrap();
        assert!((sc.mean - 0.5).abs() < 1e-12);
        // deviations -0.1, +0.1: variance 0.02 / 1; std 0.141421...
        assert!((sc.std.unwrap() - 0.02_f64.sqrt()).abs() < 1e-12);
        // fold_1 only in seed 1: n = 1, no std.
        let fold = t.row(Some("fold_1")).unwrap().ours[Ablation::Sc.index()].unwrap();
        assert_eq!((fold.mean, fold.std, fold.n), (0.2, None, 1));
        assert_eq!(crotch.ours[Ablation::Base.index()], None);
        // mean AP row: sc seeds 0.3 and 0.5 -> 0.4; base 0.25.
        let mean = t.row(None).unwrap();
        assert!((mean.ours[Ablation::Sc.index()].unwrap().mean - 0.4).abs() < 1e-12);
        assert_eq!(mean.ours[Ablation::Base.index()].unwrap().mean, 0.25);
        let text = t.text_table();
        // landmark + 4 x (ours, scored as the original code, paper).
        assert_eq!(text.header.len(), 13);
        assert_eq!(text.header[2], "GarmNet, scored as the original code");
        // These logs predate the original protocol: "-" in its columns.
        assert_eq!(
            text.rows[0][1..7],
            ["25.0", "-", "37.8", "40.0 ± 14.1", "-", "35.7"]
        );
        let crotch_cells = &text.rows[3];
        assert_eq!(crotch_cells[0], "Crotch");
        assert_eq!(
            crotch_cells[1..7],
            ["-", "-", "46.4", "50.0 ± 14.1", "-", "42.5"]
        );
    }

    #[test]
    fn all_point_uses_the_other_maps() {
        let t = appendix(&runs(), Interpolation::AllPoint, Taxonomy::ctu_ref());
        let base = t.row(Some("top-left")).unwrap().ours[Ablation::Base.index()].unwrap();
        assert_eq!(base.mean, 0.13);
        assert_eq!(t.row(None).unwrap().ours[0].unwrap().mean, 0.26);
        // No columns scored as the original code: landmark + 4 x (ours, paper).
        assert_eq!(t.text_table().header.len(), 9);
        assert!(t.note().contains("shown in the 11-point table only"));
    }

    fn runs_with_original() -> Vec<RunSummary> {
        use crate::test_data::with_original;
        let sc = |seed, map, crotch| {
            run_with_epochs(
                &format!("sc-{seed}"),
                Ablation::Sc,
                seed,
                &[with_original(
                    metrics_with_ap(2, 0.3, 0.31, &[("crotch", 0.4, 0.45)]),
                    0.1,
                    map,
                    &[("crotch", crotch), ("hood-top", 0.0)],
                )],
            )
        };
        vec![
            sc(1, 0.2, 0.1),
            sc(2, 0.3, 0.0),
            // A log that predates the original protocol.
            run_with_epochs(
                "base",
                Ablation::Base,
                1,
                &[metrics_with_ap(3, 0.25, 0.26, &[("top-left", 0.125, 0.13)])],
            ),
        ]
    }

    #[test]
    fn the_mean_row_and_landmarks_scored_as_the_original_code() {
        // sc original mAP 0.2 and 0.3: mean 0.25; deviations ∓0.05; variance 0.005 / 1;
        // std 0.070711 -> "25.0 ± 7.1". Crotch 0.1 and 0.0: "5.0 ± 7.1". Hood top (no
        // ground truth, 0 in the original's AP) 0.0 and 0.0: "0.0 ± 0.0", where ours is "-".
        let t = appendix(
            &runs_with_original(),
            Interpolation::ElevenPoint,
            Taxonomy::ctu_ref(),
        );
        let mean = t.row(None).unwrap().original[Ablation::Sc.index()].unwrap();
        assert!((mean.mean - 0.25).abs() < 1e-12);
        assert!((mean.std.unwrap() - 0.005_f64.sqrt()).abs() < 1e-12);
        assert_eq!(t.row(None).unwrap().original[Ablation::Base.index()], None);
        let text = t.text_table();
        // Columns 4..7: GarmNet (S.C.) ours, scored as the original code, paper.
        assert_eq!(text.rows[0][4..7], ["30.0 ± 0.0", "25.0 ± 7.1", "35.7"]);
        assert_eq!(text.rows[0][1..4], ["25.0", "-", "37.8"]);
        assert_eq!(text.rows[3][4..7], ["40.0 ± 0.0", "5.0 ± 7.1", "42.5"]);
        let hood_top = text.rows.iter().find(|r| r[0] == "Hood top").unwrap();
        assert_eq!(hood_top[4..7], ["-", "0.0 ± 0.0", "0.0"]);
        let csv = String::from_utf8(t.csv().unwrap()).unwrap();
        let mean_line = csv.lines().nth(1).unwrap();
        assert_eq!(
            mean_line,
            "mean,mean AP,25.000,,1,,,0,37.800,30.000,0.000,2,25.000,7.071,2,35.700,,,0,,,0,\
             34.500,,,0,,,0,36.100"
        );
        assert!(t.note().contains(ORIGINAL_NOTE));
        // The all-point table ignores the original protocol.
        let all = appendix(
            &runs_with_original(),
            Interpolation::AllPoint,
            Taxonomy::ctu_ref(),
        );
        assert!(all.rows.iter().all(|r| r.original == [None; 4]));
    }

    #[test]
    fn csv_has_four_ablations_and_paper_columns() {
        let csv = String::from_utf8(
            appendix(&runs(), Interpolation::ElevenPoint, Taxonomy::ctu_ref())
                .csv()
                .unwrap(),
        )
        .unwrap();
        let header = csv.lines().next().unwrap();
        assert!(header.starts_with(
            "landmark,label,base_ap_pct,base_ap_std_pct,base_runs,base_original_ap_pct,\
             base_original_ap_std_pct,base_original_runs,base_paper_ap_pct,sc_ap_pct"
        ));
        assert!(header.ends_with(
            "ad_ap_pct,ad_ap_std_pct,ad_runs,ad_original_ap_pct,ad_original_ap_std_pct,\
             ad_original_runs,ad_paper_ap_pct"
        ));
        assert_eq!(csv.lines().count(), 29);
        let crotch = csv.lines().find(|l| l.starts_with("crotch,")).unwrap();
        assert_eq!(
            crotch,
            "crotch,Crotch,,,0,,,0,46.400,50.000,14.142,2,,,0,42.500,,,0,,,0,43.700,,,0,,,0,\
             34.300"
        );
        // The all-point file keeps its four columns per ablation.
        let all = String::from_utf8(
            appendix(&runs(), Interpolation::AllPoint, Taxonomy::ctu_ref())
                .csv()
                .unwrap(),
        )
        .unwrap();
        assert!(all.lines().next().unwrap().starts_with(
            "landmark,label,base_ap_pct,base_ap_std_pct,base_runs,base_paper_ap_pct,sc_ap_pct"
        ));
    }
}
