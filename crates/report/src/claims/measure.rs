//! What a claim measures, under which scoring, and its estimate over the runs.

use super::*;

/// The scoring a test's measure is computed with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    /// Pascal VOC, as the rest of `garm-eval` scores (ours).
    Voc,
    /// The GarmNet authors' evaluation code, which scored the paper's numbers
    /// (`ValMetrics::original`).
    Original,
    /// The same under both (classification error, duplicates per image).
    Either,
}

impl Protocol {
    /// The id in `claims.csv`.
    pub fn id(self) -> &'static str {
        match self {
            Self::Voc => "voc",
            Self::Original => "original",
            Self::Either => "either",
        }
    }

    /// The label of the claims table's "scoring" column.
    pub fn label(self) -> &'static str {
        match self {
            Self::Voc => "Pascal VOC",
            Self::Original => "as the original code",
            Self::Either => "either (both score it alike)",
        }
    }

    /// Whether a test under `self` counts for the verdict under `verdict_protocol`
    /// ([`Protocol::Voc`] or [`Protocol::Original`]).
    pub fn counts_for(self, verdict_protocol: Protocol) -> bool {
        self == Self::Either || self == verdict_protocol
    }
}

/// A number a claim is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measure {
    /// Classification error (a rate: binomial term applies).
    ClassificationError,
    /// Classification + localization error (a rate).
    ClsLocError,
    /// Classification + localization error scored as the original code (a rate).
    ClsLocErrorOriginal,
    /// Landmark mAP, 11-point (no binomial term).
    Map11pt,
    /// Landmark mAP scored as the original code, over all 27 classes (no binomial term).
    MapOriginal,
    /// Duplicate landmarks per image (no binomial term).
    DuplicatesPerImage,
}

impl Measure {
    /// The logged value, if the message has it.
    pub fn value(self, m: &ValMetrics) -> Option<f64> {
        match self {
            Self::ClassificationError => Some(m.classification_error),
            Self::ClsLocError => Some(m.cls_loc_error),
            Self::ClsLocErrorOriginal => m.original.as_ref().map(|o| o.cls_loc_error),
            Self::Map11pt => Some(m.map_11pt),
            Self::MapOriginal => m.original.as_ref().map(|o| o.map),
            Self::DuplicatesPerImage => m.duplicates_per_image,
        }
    }

    /// Whether the binomial standard error of a fixed validation set applies.
    pub fn is_rate(self) -> bool {
        matches!(
            self,
            Self::ClassificationError | Self::ClsLocError | Self::ClsLocErrorOriginal
        )
    }

    /// The scoring the measure is computed with.
    pub fn protocol(self) -> Protocol {
        match self {
            Self::ClsLocError | Self::Map11pt => Protocol::Voc,
            Self::ClsLocErrorOriginal | Self::MapOriginal => Protocol::Original,
            Self::ClassificationError | Self::DuplicatesPerImage => Protocol::Either,
        }
    }

    /// The column name in `claims.csv` (the `ValMetrics` field; `original.` ones with an
    /// `_original` suffix).
    pub fn id(self) -> &'static str {
        match self {
            Self::ClassificationError => "classification_error",
            Self::ClsLocError => "cls_loc_error",
            Self::ClsLocErrorOriginal => "cls_loc_error_original",
            Self::Map11pt => "map_11pt",
            Self::MapOriginal => "map_original",
            Self::DuplicatesPerImage => "duplicates_per_image",
        }
    }

    /// The unit values are printed in.
    pub fn unit(self) -> &'static str {
        match self {
            Self::DuplicatesPerImage => "per image",
            _ => "%",
        }
    }

    /// Factor from the logged value to the printed unit.
    pub fn scale(self) -> f64 {
        match self {
            Self::DuplicatesPerImage => 1.0,
            _ => 100.0,
        }
    }

    /// A logged value (or difference) in the printed unit, fixed decimals.
    pub fn format(self, v: f64) -> String {
        match self {
            Self::DuplicatesPerImage => {
                let s = format!("{v:.2}");
                if s == "-0.00" { "0.00".to_owned() } else { s }
            }
            _ => fixed1(100.0 * v),
        }
    }

    /// The unit of a difference (`points` for percentages).
    pub(super) fn difference_unit(self) -> &'static str {
        match self {
            Self::DuplicatesPerImage => "per image",
            _ => "points",
        }
    }
}

/// The estimate of `measure` for `ablation` over `runs` (the runs with a finished epoch and
/// the value; the `None` of older logs without `duplicates_per_image` are skipped).
pub fn estimate(runs: &[RunSummary], ablation: Ablation, measure: Measure) -> Option<Estimate> {
    let finals: Vec<(f64, u32)> = runs_of(runs, ablation)
        .filter_map(RunSummary::final_metrics)
        .filter_map(|m| measure.value(m).map(|v| (v, m.images)))
        .collect();
    let values: Vec<f64> = finals.iter().map(|f| f.0).collect();
    let spread = Spread::of(&values)?;
    Some(Estimate {
        mean: spread.mean,
        sd: spread.std,
        runs: spread.n,
        images: finals.iter().map(|f| f.1).min().unwrap_or(0),
    })
}
