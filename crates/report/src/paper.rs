//! The numbers the GarmNet paper reports (Gomes, Luo, Teixeira, TAROS 2019), copied by hand
//! from its Table 1 and its appendix table, in percent, for the report to print beside ours.
//!
//! # Row mapping of the appendix table
//!
//! The paper's appendix lists 27 landmark rows plus "mean AP". Its labels carry typos; the
//! rows map onto our landmark names by position, in the order of
//! [`garm_taxonomy::PAPER_LANDMARK_ROWS`]:
//!
//! * the 5th row is printed "Left leg inner" a second time; by position (after "Right leg
//!   inner", before "Top right") it is **right-leg-outer**;
//! * "Right sleave inner/outer" are right-sleeve-inner/outer;
//! * "Left sleave inner" (10th row) comes before "Left selave outer" (11th row), so the
//!   10th row is **left-sleeve-inner** and the 11th **left-sleeve-outer** (the reverse of the
//!   order of `garm_taxonomy::LANDMARK_NAMES`).
//!
//! [`PAPER_APPENDIX`] keeps the label exactly as printed next to our landmark name so that the
//! mapping can be checked against the paper line by line.

use crate::ablation::Ablation;

/// Table 1 of the paper: classification error and classification+localization error, in
/// percent, for the ablations the table has (`sc` is not in it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperTable1Row {
    /// The ablation.
    pub ablation: Ablation,
    /// Classification error, percent.
    pub classification_error_pct: f64,
    /// Classification + localization error, percent.
    pub cls_loc_error_pct: f64,
}

/// The rows of the paper's Table 1.
pub const PAPER_TABLE1: [PaperTable1Row; 3] = [
    PaperTable1Row {
        ablation: Ablation::Base,
        classification_error_pct: 0.0,
        cls_loc_error_pct: 56.7,
    },
    PaperTable1Row {
        ablation: Ablation::Bridge,
        classification_error_pct: 0.0,
        cls_loc_error_pct: 32.0,
    },
    PaperTable1Row {
        ablation: Ablation::Ad,
        classification_error_pct: 0.0,
        cls_loc_error_pct: 17.8,
    },
];

/// The paper's Table 1 row of `ablation`, if the table has one.
pub fn paper_table1(ablation: Ablation) -> Option<&'static PaperTable1Row> {
    PAPER_TABLE1.iter().find(|r| r.ablation == ablation)
}

/// The "mean AP" row of the paper's appendix, percent, indexed by [`Ablation::index`]
/// (GarmNet, GarmNet (S.C.), GarmNet-B, GarmNet-B (A.D.)). The text gives 36.2 for A.D.;
/// the table 36.1, which we use.
pub const PAPER_MEAN_AP_PCT: [f64; 4] = [37.8, 35.7, 34.5, 36.1];

/// One landmark row of the paper's appendix table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperApRow {
    /// Our landmark name (`garm_taxonomy::LANDMARK_NAMES`).
    pub landmark: &'static str,
    /// The row label exactly as the paper prints it, typos included.
    pub printed_label: &'static str,
    /// AP in percent, indexed by [`Ablation::index`].
    pub ap_pct: [f64; 4],
}

const fn row(landmark: &'static str, printed_label: &'static str, ap_pct: [f64; 4]) -> PaperApRow {
    PaperApRow {
        landmark,
        printed_label,
        ap_pct,
    }
}

/// The 27 landmark rows of the paper's appendix table, in the paper's order (= the order of
/// `garm_taxonomy::PAPER_LANDMARK_ROWS`).
pub const PAPER_APPENDIX: [PaperApRow; 27] = [
    row("left-leg-outer", "Left leg outer", [38.5, 33.7, 33.0, 38.2]),
    row("left-leg-inner", "Left leg inner", [47.6, 39.5, 0.0, 44.1]),
    row("crotch", "Crotch", [46.4, 42.5, 43.7, 34.3]),
    row(
        "right-leg-inner",
        "Right leg inner",
        [46.0, 42.6, 50.5, 39.9],
    ),
    // Printed "Left leg inner" again; right-leg-outer by position.
    row(
        "right-leg-outer",
        "Left leg inner",
        [45.3, 41.4, 43.7, 40.9],
    ),
    row("top-right", "Top right", [62.1, 54.7, 50.5, 55.7]),
    row("top-left", "Top left", [57.3, 58.4, 47.8, 50.0]),
    row(
        "right-sleeve-inner",
        "Right sleave inner",
        [44.3, 38.7, 60.2, 37.3],
    ),
    row(
        "right-sleeve-outer",
        "Right sleave outer",
        [38.2, 30.4, 53.6, 42.2],
    ),
    row(
        "left-sleeve-inner",
        "Left sleave inner",
        [43.9, 41.5, 46.5, 48.3],
    ),
    row(
        "left-sleeve-outer",
        "Left selave outer",
        [34.5, 30.7, 46.0, 35.7],
    ),
    row("hood-right", "Hood right", [0.0, 54.5, 46.4, 0.0]),
    row("hood-top", "Hood top", [0.0, 0.0, 42.5, 40.9]),
    row("hood-left", "Hood left", [56.4, 30.9, 0.0, 0.0]),
    row("bottom-left", "Bottom left", [38.8, 38.2, 34.5, 40.7]),
    row("bottom-middle", "Bottom middle", [0.0, 0.0, 0.0, 43.9]),
    row("bottom-right", "Bottom right", [38.6, 37.1, 40.0, 39.9]),
    row("right-armpit", "Right armpit", [46.1, 41.7, 44.7, 50.7]),
    row("right-shoulder", "Right shoulder", [44.0, 39.7, 47.1, 60.2]),
    row("neckline-right", "Neckline right", [44.5, 32.2, 45.0, 36.1]),
    row("collar-right", "Collar right", [44.1, 38.7, 47.2, 48.7]),
    row("collar-left", "Collar left", [55.3, 48.4, 51.9, 60.2]),
    row("neckline-left", "Neckline left", [34.3, 33.8, 35.6, 36.1]),
    row("left-shoulder", "Left shoulder", [44.4, 39.1, 46.7, 48.7]),
    row("left-armpit", "Left armpit", [43.3, 38.8, 39.0, 37.4]),
    row("fold_1", "Fold 1", [27.5, 26.4, 27.5, 25.2]),
    row("fold_2", "Fold 2", [0.0, 0.0, 0.0, 0.0]),
];

/// The paper's AP (percent) of `landmark` for `ablation`.
pub fn paper_ap_pct(landmark: &str, ablation: Ablation) -> Option<f64> {
    PAPER_APPENDIX
        .iter()
        .find(|r| r.landmark == landmark)
        .map(|r| r.ap_pct[ablation.index()])
}

#[cfg(test)]
mod tests {
    use super::*;
    use garm_taxonomy::PAPER_LANDMARK_ROWS;

    #[test]
    fn appendix_has_27_rows_in_the_taxonomy_row_order() {
        assert_eq!(PAPER_APPENDIX.len(), 27);
        for (paper, (name, _label)) in PAPER_APPENDIX.iter().zip(PAPER_LANDMARK_ROWS) {
            assert_eq!(paper.landmark, name);
        }
    }

    #[test]
    fn typo_rows_map_by_position() {
        assert_eq!(PAPER_APPENDIX[4].printed_label, "Left leg inner");
        assert_eq!(PAPER_APPENDIX[4].landmark, "right-leg-outer");
        assert_eq!(PAPER_APPENDIX[9].landmark, "left-sleeve-inner");
        assert_eq!(PAPER_APPENDIX[10].printed_label, "Left selave outer");
        assert_eq!(PAPER_APPENDIX[10].landmark, "left-sleeve-outer");
    }

    #[test]
    fn mean_ap_and_spot_values_match_the_paper() {
        assert_eq!(PAPER_MEAN_AP_PCT, [37.8, 35.7, 34.5, 36.1]);
        assert_eq!(paper_ap_pct("crotch", Ablation::Ad), Some(34.3));
        assert_eq!(paper_ap_pct("collar-left", Ablation::Bridge), Some(51.9));
        assert_eq!(paper_ap_pct("fold_1", Ablation::Sc), Some(26.4));
        assert_eq!(paper_ap_pct("no-such-landmark", Ablation::Base), None);
    }

    #[test]
    fn column_sums_match_the_printed_rows() {
        // Column sums of the 27 printed rows (numpy: a.sum(0)) are 1021.4, 953.6, 1023.6 and
        // 1035.3; the plain means 37.83, 35.32, 37.91 and 38.34. Only the base model's mean
        // matches the printed "mean AP" (37.8); the others (35.7, 34.5, 36.1) do not, and the
        // paper does not say why. We print the paper's mean as printed.
        let expected_sums = [1021.4, 953.6, 1023.6, 1035.3];
        for (i, expected) in expected_sums.into_iter().enumerate() {
            let sum: f64 = PAPER_APPENDIX.iter().map(|r| r.ap_pct[i]).sum();
            assert!((sum - expected).abs() < 1e-9, "column {i}: sum {sum}");
        }
        assert!((1021.4_f64 / 27.0 - PAPER_MEAN_AP_PCT[0]).abs() < 0.05);
        assert!((1023.6_f64 / 27.0 - PAPER_MEAN_AP_PCT[2]).abs() > 3.0);
    }

    #[test]
    fn table1_has_base_bridge_ad_with_the_printed_values() {
        assert!(paper_table1(Ablation::Sc).is_none());
        assert_eq!(
            paper_table1(Ablation::Base).unwrap().cls_loc_error_pct,
            56.7
        );
        assert_eq!(
            paper_table1(Ablation::Bridge).unwrap().cls_loc_error_pct,
            32.0
        );
        assert_eq!(paper_table1(Ablation::Ad).unwrap().cls_loc_error_pct, 17.8);
        assert!(
            PAPER_TABLE1
                .iter()
                .all(|r| r.classification_error_pct == 0.0)
        );
    }
}
