//! The "Unseen garments (our extension)" table: runs whose `run` record has `split` =
//! `unseen-garments` were validated on garments never seen in training, so they are kept out
//! of Table 1 and the claims and summed up here, Table-1-like, mean ± sd over seeds.

use crate::ablation::Ablation;
use crate::runs::{RunSummary, runs_of};
use crate::stats::{Spread, count_cell, spread_cell};
use crate::table::{Align, TextTable};

/// The table of the unseen-garment runs `runs` (callers pass only those): one row per
/// ablation with a finished epoch, from each run's last finished epoch.
pub fn unseen_table(runs: &[RunSummary]) -> TextTable {
    let rows = Ablation::ALL
        .into_iter()
        .filter_map(|a| {
            let finals: Vec<&garm_runlog::ValMetrics> = runs_of(runs, a)
                .filter_map(RunSummary::final_metrics)
                .collect();
            if finals.is_empty() {
                return None;
            }
            let of = |f: &dyn Fn(&garm_runlog::ValMetrics) -> Option<f64>| {
                Spread::of(&finals.iter().filter_map(|m| f(m)).collect::<Vec<_>>())
            };
            let images = finals.iter().map(|m| m.images).min().unwrap_or(0);
            Some(vec![
                a.paper_name().to_owned(),
                finals.len().to_string(),
                images.to_string(),
                spread_cell(of(&|m| Some(m.classification_error))),
                spread_cell(of(&|m| Some(m.cls_loc_error))),
                spread_cell(of(&|m| Some(m.map_11pt))),
                count_cell(of(&|m| m.duplicates_per_image)),
            ])
        })
        .collect();
    TextTable {
        header: [
            "model",
            "runs",
            "val images",
            "classification error (%)",
            "classif.+local. error (%)",
            "mAP 11-pt (%)",
            "duplicates per image",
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
        rows,
    }
}

/// What the unseen-garment table is, printed under it.
pub fn unseen_note(runs: &[RunSummary]) -> String {
    let names: Vec<String> = runs.iter().map(|r| format!("`{}`", r.name)).collect();
    format!(
        "Runs validated on garments never seen in training (`run` record `split` = \
         `unseen-garments`: {}), last finished epoch, mean ± sample sd over seeds. The paper \
         has no such experiment; these runs are left out of Table 1, the appendix, the plots \
         and the claims. Rates and mAP in percent; duplicates per image: `-` where the logs \
         predate the measure.",
        names.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{metrics, run_with_epochs};

    #[test]
    fn one_row_per_ablation_that_ran_with_mean_and_sd() {
        // Two unseen base seeds: cls_loc 0.6 and 0.8 -> mean 70.0 %, sd sqrt(0.02) = 14.1 %;
        // duplicates 0.5 and 0.7 -> 0.60 ± 0.14. One ad run without duplicates -> "-".
        let mut b1 = metrics(3, 0.1, 0.6, 0.2);
        b1.duplicates_per_image = Some(0.5);
        let mut b2 = metrics(3, 0.1, 0.8, 0.2);
        b2.duplicates_per_image = Some(0.7);
        let runs = vec![
            run_with_epochs("base-u1", Ablation::Base, 1, &[b1]),
            run_with_epochs("base-u2", Ablation::Base, 2, &[b2]),
            run_with_epochs("ad-u1", Ablation::Ad, 1, &[metrics(3, 0.0, 0.3, 0.25)]),
        ];
        let t = unseen_table(&runs);
        assert_eq!(t.rows.len(), 2);
        assert_eq!(
            t.rows[0],
            [
                "GarmNet",
                "2",
                "10",
                "10.0 ± 0.0",
                "70.0 ± 14.1",
                "20.0 ± 0.0",
                "0.60 ± 0.14"
            ]
        );
        assert_eq!(
            t.rows[1],
            ["GarmNet-B (A.D.)", "1", "10", "0.0", "30.0", "25.0", "-"]
        );
    }
}
