//! Hand-made run summaries for the unit tests of the table builders and plots.

use std::collections::BTreeMap;

use garm_runlog::{OriginalMetrics, ValMetrics};

use crate::ablation::Ablation;
use crate::runs::RunSummary;

/// Metrics of `epoch` with the given error rates and mAP, empty AP maps.
pub fn metrics(epoch: u32, classification_error: f64, cls_loc_error: f64, map: f64) -> ValMetrics {
    ValMetrics {
        epoch,
        classification_error,
        cls_loc_error,
        map_11pt: map,
        map_all: map + 0.01,
        ap_11pt: BTreeMap::new(),
        ap_all: BTreeMap::new(),
        pck: BTreeMap::new(),
        images: 10,
        duplicates_per_image: None,
        original: None,
        per_class: None,
    }
}

/// Metrics with per-landmark AP: `ap` gives (landmark, 11-point AP, all-point AP).
pub fn metrics_with_ap(
    epoch: u32,
    map_11pt: f64,
    map_all: f64,
    ap: &[(&str, f64, f64)],
) -> ValMetrics {
    ValMetrics {
        map_11pt,
        map_all,
        ap_11pt: ap.iter().map(|(k, v, _)| ((*k).to_owned(), *v)).collect(),
        ap_all: ap.iter().map(|(k, _, v)| ((*k).to_owned(), *v)).collect(),
        ..metrics(epoch, 0.0, 0.5, map_11pt)
    }
}

/// `m` with the original protocol's metrics: classif.+local. error `cls_loc_error`, mAP
/// `map` and per-landmark AP `ap`.
pub fn with_original(
    m: ValMetrics,
    cls_loc_error: f64,
    map: f64,
    ap: &[(&str, f64)],
) -> ValMetrics {
    ValMetrics {
        original: Some(OriginalMetrics {
            cls_loc_error,
            map,
            ap: ap.iter().map(|(k, v)| ((*k).to_owned(), *v)).collect(),
        }),
        ..m
    }
}

/// A run of `ablation` whose only messages are `epochs`.
pub fn run_with_epochs(
    name: &str,
    ablation: Ablation,
    seed: u64,
    epochs: &[ValMetrics],
) -> RunSummary {
    RunSummary {
        val_metrics: epochs.to_vec(),
        ..RunSummary::empty(name, ablation, seed)
    }
}
