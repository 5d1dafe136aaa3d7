//! The paper's appendix table: landmark AP per landmark class for the four ablations, mean
//! AP first, rows in the paper's order, ours (mean ± sample std over seeds) beside the
//! paper's.

use polars::prelude::*;

use garm_runlog::ValMetrics;
use garm_taxonomy::PAPER_LANDMARK_ROWS;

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
    pub landmark: Option<&'static str>,
    /// The row label (`mean AP`, or `garm_taxonomy::PAPER_LANDMARK_ROWS`' label).
    pub label: &'static str,
    /// Our AP per ablation ([`Ablation::index`]), fraction: over the runs whose last epoch has
    /// the class; `None` when no run has it (no ground truth of the class in our validation
    /// set, or no run of the ablation).
    pub ours: [Option<Spread>; 4],
    /// The paper's AP, percent, per ablation.
    pub paper_pct: [f64; 4],
}

/// The appendix table: the mean AP row, then 27 landmark rows in the paper's order.
#[derive(Debug, Clone, PartialEq)]
pub struct Appendix {
    /// The interpolation of our AP values.
    pub interpolation: Interpolation,
    /// The rows.
    pub rows: Vec<AppendixRow>,
    /// Number of runs with a finished epoch per ablation.
    pub runs: [usize; 4],
}

/// Builds the appendix table from the final epoch's `/val/metrics` of every run.
pub fn appendix(runs: &[RunSummary], interpolation: Interpolation) -> Appendix {
    let finals: [Vec<&ValMetrics>; 4] = Ablation::ALL.map(|a| {
        runs_of(runs, a)
            .filter_map(RunSummary::final_metrics)
            .collect()
    });
    let mut rows = Vec::with_capacity(1 + PAPER_LANDMARK_ROWS.len());
    rows.push(AppendixRow {
        landmark: None,
        label: "mean AP",
        ours: std::array::from_fn(|i| {
            let v: Vec<f64> = finals[i].iter().map(|m| interpolation.map(m)).collect();
            Spread::of(&v)
        }),
        paper_pct: PAPER_MEAN_AP_PCT,
    });
    for ((name, label), paper) in PAPER_LANDMARK_ROWS.iter().zip(&PAPER_APPENDIX) {
        debug_assert_eq!(*name, paper.landmark);
        rows.push(AppendixRow {
            landmark: Some(name),
            label,
            ours: std::array::from_fn(|i| {
                let v: Vec<f64> = finals[i]
                    .iter()
                    .filter_map(|m| interpolation.ap(m, name))
                    .collect();
                Spread::of(&v)
            }),
            paper_pct: paper.ap_pct,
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
        self.rows.iter().find(|r| r.landmark == landmark)
    }

    /// The table as formatted cells (percent, one decimal, `-` for no value).
    pub fn text_table(&self) -> TextTable {
        let mut header = vec!["landmark".to_owned()];
        let mut align = vec![Align::Left];
        for a in Ablation::ALL {
            header.push(format!("{}, ours", a.paper_name()));
            header.push(format!("{}, paper", a.paper_name()));
            align.extend([Align::Right, Align::Right]);
        }
        let rows = self
            .rows
            .iter()
            .map(|r| {
                let mut cells = vec![r.label.to_owned()];
                for a in Ablation::ALL {
                    cells.push(spread_cell(r.ours[a.index()]));
                    cells.push(fixed1(r.paper_pct[a.index()]));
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
    /// ablation id `ID_ap_pct`, `ID_ap_std_pct`, `ID_runs`, `ID_paper_ap_pct`; percent
    /// rounded to 3 decimals, empty cells for no value.
    pub fn data_frame(&self) -> Result<DataFrame, ReportError> {
        let table = self.interpolation.csv_name();
        let mut columns = vec![
            Column::new(
                "landmark".into(),
                self.rows
                    .iter()
                    .map(|r| r.landmark.unwrap_or("mean"))
                    .collect::<Vec<_>>(),
            ),
            Column::new(
                "label".into(),
                self.rows.iter().map(|r| r.label).collect::<Vec<_>>(),
            ),
        ];
        for a in Ablation::ALL {
            let i = a.index();
            let id = a.id();
            let ours = |r: &AppendixRow| r.ours[i];
            columns.push(Column::new(
                format!("{id}_ap_pct").into(),
                self.rows
                    .iter()
                    .map(|r| ours(r).map(|s| round_to(100.0 * s.mean, 3)))
                    .collect::<Vec<_>>(),
            ));
            columns.push(Column::new(
                format!("{id}_ap_std_pct").into(),
                self.rows
                    .iter()
                    .map(|r| ours(r).and_then(|s| s.std).map(|v| round_to(100.0 * v, 3)))
                    .collect::<Vec<_>>(),
            ));
            columns.push(Column::new(
                format!("{id}_runs").into(),
                self.rows
                    .iter()
                    .map(|r| ours(r).map_or(0, |s| s.n as u32))
                    .collect::<Vec<_>>(),
            ));
            columns.push(Column::new(
                format!("{id}_paper_ap_pct").into(),
                self.rows.iter().map(|r| r.paper_pct[i]).collect::<Vec<_>>(),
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
             inner\", is right-leg-outer by position).",
            self.interpolation.describe(),
            Ablation::ALL
                .iter()
                .map(|a| format!("{} {}", a.paper_name(), self.runs[a.index()]))
                .collect::<Vec<_>>()
                .join(", ")
        )
    }
}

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
        let t = appendix(&runs(), Interpolation::ElevenPoint);
        assert_eq!(t.rows.len(), 28);
        assert_eq!(t.rows[0].label, "mean AP");
        assert_eq!(t.rows[0].paper_pct, [37.8, 35.7, 34.5, 36.1]);
        assert_eq!(t.rows[5].landmark, Some("right-leg-outer"));
        assert_eq!(t.rows[5].label, "Right leg outer");
        assert_eq!(t.rows[10].landmark, Some("left-sleeve-inner"));
        assert_eq!(t.runs, [1, 2, 0, 0]);
    }

    #[test]
    fn values_are_means_over_seeds_and_absent_classes_are_dashes() {
        let t = appendix(&runs(), Interpolation::ElevenPoint);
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
        assert_eq!(text.header.len(), 9);
        assert_eq!(text.rows[0][1..5], ["25.0", "37.8", "40.0 ± 14.1", "35.7"]);
        let crotch_cells = &text.rows[3];
        assert_eq!(crotch_cells[0], "Crotch");
        assert_eq!(crotch_cells[1..5], ["-", "46.4", "50.0 ± 14.1", "42.5"]);
    }

    #[test]
    fn all_point_uses_the_other_maps() {
        let t = appendix(&runs(), Interpolation::AllPoint);
        let base = t.row(Some("top-left")).unwrap().ours[Ablation::Base.index()].unwrap();
        assert_eq!(base.mean, 0.13);
        assert_eq!(t.row(None).unwrap().ours[0].unwrap().mean, 0.26);
    }

    #[test]
    fn csv_has_four_ablations_and_paper_columns() {
        let csv = String::from_utf8(appendix(&runs(), Interpolation::ElevenPoint).csv().unwrap())
            .unwrap();
        let header = csv.lines().next().unwrap();
        assert!(header.starts_with(
            "landmark,label,base_ap_pct,base_ap_std_pct,base_runs,base_paper_ap_pct,sc_ap_pct"
        ));
        assert!(header.ends_with("ad_ap_pct,ad_ap_std_pct,ad_runs,ad_paper_ap_pct"));
        assert_eq!(csv.lines().count(), 29);
        let crotch = csv.lines().find(|l| l.starts_with("crotch,")).unwrap();
        assert_eq!(
            crotch,
            "crotch,Crotch,,,0,46.400,50.000,14.142,2,42.500,,,0,43.700,,,0,34.300"
        );
    }
}
