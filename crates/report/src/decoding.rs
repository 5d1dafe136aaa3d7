//! The appendix's decoding table: each model's landmark mAP and duplicates per image with
//! every cell decoded (the paper's decoding, what Table 1, the appendix and the claims
//! score) beside the same predictions decoded one point per landmark class (`garm predict
//! --decode per-class`), so that a user can choose a decoding for a robot.

use crate::ablation::Ablation;
use crate::runs::{RunSummary, runs_of};
use crate::stats::{Spread, count_cell, spread_cell};
use crate::table::{Align, TextTable};

/// One model's row: means ± sd over its runs' last finished epochs.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodingRow {
    /// The model.
    pub ablation: Ablation,
    /// VOC mAP 11-point, every cell decoded (fraction).
    pub map_all_cells: Option<Spread>,
    /// Duplicates per image, every cell decoded.
    pub duplicates_all_cells: Option<Spread>,
    /// VOC mAP 11-point, one point per landmark class (fraction); over the runs that log it.
    pub map_per_class: Option<Spread>,
    /// Duplicates per image, one point per landmark class; over the runs that log it.
    pub duplicates_per_class: Option<Spread>,
}

/// The table: one row per model with a finished run, in [`Ablation::ALL`] order.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodingTable {
    /// The rows.
    pub rows: Vec<DecodingRow>,
}

/// Builds the table from the last finished epoch of every ordinary run.
pub fn decoding_table(runs: &[RunSummary]) -> DecodingTable {
    let rows = Ablation::ALL
        .into_iter()
        .filter_map(|a| {
            let finals: Vec<_> = runs_of(runs, a)
                .filter_map(RunSummary::final_metrics)
                .collect();
            if finals.is_empty() {
                return None;
            }
            let of = |f: &dyn Fn(&garm_runlog::ValMetrics) -> Option<f64>| {
                Spread::of(&finals.iter().filter_map(|m| f(m)).collect::<Vec<_>>())
            };
            Some(DecodingRow {
                ablation: a,
                map_all_cells: of(&|m| Some(m.map_11pt)),
                duplicates_all_cells: of(&|m| m.duplicates_per_image),
                map_per_class: of(&|m| m.per_class.as_ref().map(|p| p.map_11pt)),
                duplicates_per_class: of(&|m| m.per_class.as_ref().map(|p| p.duplicates_per_image)),
            })
        })
        .collect();
    DecodingTable { rows }
}

impl DecodingTable {
    /// The table as formatted cells: model, then mAP and duplicates under each decoding.
    pub fn text_table(&self) -> TextTable {
        let header = [
            "model",
            "mAP 11-pt, every cell (%)",
            "duplicates per image, every cell",
            "mAP 11-pt, one per class (%)",
            "duplicates per image, one per class",
        ]
        .map(str::to_owned)
        .to_vec();
        let mut align = vec![Align::Left];
        align.extend([Align::Right; 4]);
        let rows = self
            .rows
            .iter()
            .map(|r| {
                vec![
                    r.ablation.paper_name().to_owned(),
                    spread_cell(r.map_all_cells),
                    count_cell(r.duplicates_all_cells),
                    spread_cell(r.map_per_class),
                    count_cell(r.duplicates_per_class),
                ]
            })
            .collect();
        TextTable {
            header,
            align,
            rows,
        }
    }

    /// What the table shows, printed under it.
    pub fn note(&self) -> String {
        let missing = self.rows.iter().any(|r| r.map_per_class.is_none());
        format!(
            "Pascal VOC, from the last finished epoch of each run (mean ± sd over seeds). Every \
             cell: the paper's decoding, each anchor cell whose class argmax is a landmark \
             above the score threshold, duplicates included; what Table 1, the appendix and \
             the claims score. One per class: the same predictions with, per image and \
             landmark class, at most as many points as the predicted garment can have (one; \
             two for each fold line), the best-scoring, as `garm predict --decode per-class` \
             keeps them for a robot that grasps them. Duplicates per image: the points of a \
             class beyond max(1, its ground-truth points), summed over classes (so a fold \
             line's two predicted ends count one where the image shows one end). The 11-point \
             AP rewards recall among the top-ranked points, so dropping a duplicate that \
             happened to match costs AP; a robot needs the one point.{}",
            if missing {
                " `-`: the logs predate the per-class scoring of validation."
            } else {
                ""
            }
        )
    }

    /// `## Decoding` for `appendix.md`.
    pub fn markdown(&self) -> String {
        format!(
            "\n## Decoding: every cell or one point per landmark class\n\n{}\n{}\n",
            self.text_table().to_markdown(),
            self.note()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{metrics, run_with_epochs};

    /// Two GarmNet seeds, one with the per-class metrics and one without, and one GarmNet-B
    /// run with them: GarmNet's per-class cells come from the one run that has them, its
    /// every-cell cells from both (mAP 0.30 and 0.20: mean 25.0 %, sd sqrt(0.005) = 7.1 %).
    #[test]
    fn per_class_cells_use_the_runs_that_log_them() {
        let with = |m: garm_runlog::ValMetrics, map: f64, dup: f64| garm_runlog::ValMetrics {
            per_class: Some(garm_runlog::PerClassMetrics {
                map_11pt: map,
                map_all: map,
                duplicates_per_image: dup,
            }),
            duplicates_per_image: Some(14.0),
            ..m
        };
        let runs = vec![
            run_with_epochs(
                "base-s0",
                Ablation::Base,
                0,
                &[with(metrics(3, 0.0, 0.1, 0.30), 0.28, 0.1)],
            ),
            run_with_epochs("base-s1", Ablation::Base, 1, &[metrics(3, 0.0, 0.1, 0.20)]),
            run_with_epochs(
                "bridge-s0",
                Ablation::Bridge,
                0,
                &[with(metrics(3, 0.0, 0.1, 0.25), 0.22, 0.25)],
            ),
        ];
        let t = decoding_table(&runs);
        assert_eq!(t.rows.len(), 2, "no sc or ad run: no row");
        let text = t.text_table();
        assert_eq!(
            text.rows[0],
            ["GarmNet", "25.0 ± 7.1", "14.00", "28.0", "0.10"]
        );
        assert_eq!(text.rows[1], ["GarmNet-B", "25.0", "14.00", "22.0", "0.25"]);
        assert!(!t.note().contains("predate"));
        let old = decoding_table(&runs[1..2]);
        assert_eq!(old.text_table().rows[0][3], "-");
        assert!(old.note().contains("predate"));
    }
}
