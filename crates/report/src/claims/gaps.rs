//! How much of each gap between ours and the paper's numbers the scoring explains.

use super::*;

/// One of the paper's numbers beside ours scored by Pascal VOC and as the original code:
/// how much of the gap between ours and the paper's the scoring explains.
#[derive(Debug, Clone, PartialEq)]
pub struct ProtocolGap {
    /// The ablation.
    pub ablation: Ablation,
    /// The Pascal VOC measure ([`Measure::ClsLocError`] or [`Measure::Map11pt`]).
    pub measure: Measure,
    /// The paper's value, percent.
    pub paper_pct: f64,
    /// Ours scored by Pascal VOC.
    pub voc: Option<Estimate>,
    /// Ours scored as the original code.
    pub original: Option<Estimate>,
}

/// A mean as printed: percent rounded to one decimal.
pub(super) fn printed_pct(e: &Estimate) -> f64 {
    (1000.0 * e.mean).round() / 10.0
}

impl ProtocolGap {
    /// The measure's name in prose.
    fn what(&self) -> &'static str {
        match self.measure {
            Measure::Map11pt => "landmark mAP",
            _ => "classif.+local. error",
        }
    }

    /// Pascal VOC's name in prose, with the interpolation for the mAP.
    fn voc_name(&self) -> &'static str {
        match self.measure {
            Measure::Map11pt => "Pascal VOC (11-point)",
            _ => "Pascal VOC",
        }
    }

    /// The gaps to the paper in points, (Pascal VOC, original), from the printed values
    /// (so that the sentence's arithmetic is that of its numbers); `None` where ours is
    /// missing.
    pub fn gaps_points(&self) -> (Option<f64>, Option<f64>) {
        let gap = |e: &Option<Estimate>| e.as_ref().map(|e| printed_pct(e) - self.paper_pct);
        (gap(&self.voc), gap(&self.original))
    }

    /// The sentence of the Claims section, e.g. "Scored as the original code, GarmNet's
    /// classif.+local. error is 60.0 % against the paper's 56.7 %; scored by Pascal VOC it is
    /// 70.0 %. ..."; `None` when the ablation did not run.
    pub fn sentence(&self) -> Option<String> {
        let voc = self.voc.as_ref()?;
        let name = self.ablation.paper_name();
        let (what, paper) = (self.what(), fixed1(self.paper_pct));
        let points = |v: f64| fixed1(v.abs());
        let side = |gap: f64| if gap < 0.0 { "below" } else { "above" };
        let Some(original) = &self.original else {
            return Some(format!(
                "Scored by {}, {name}'s {what} is {} % against the paper's {paper} %; its \
                 logs predate the original protocol's metrics, so how much of that gap is the \
                 scoring is not known.",
                self.voc_name(),
                fixed1(printed_pct(voc)),
            ));
        };
        let (Some(gv), Some(go)) = self.gaps_points() else {
            return None;
        };
        let mut text = format!(
            "Scored as the original code, {name}'s {what} is {} % against the paper's {paper} %; \
             scored by {} it is {} %.",
            fixed1(printed_pct(original)),
            self.voc_name(),
            fixed1(printed_pct(voc)),
        );
        // Rounded to the printed tenth, so that 0.1-point noise of the rounding is not read
        // as an explained part.
        let (gv_abs, go_abs) = ((gv.abs() * 10.0).round(), (go.abs() * 10.0).round());
        let flipped = gv_abs > 0.0 && go_abs > 0.0 && (gv < 0.0) != (go < 0.0);
        if go_abs == 0.0 && gv_abs == 0.0 {
            text.push_str(" Both scorings give the paper's number.");
        } else if flipped {
            text.push_str(&format!(
                " The scoring moves ours from {} points {} the paper's to {} points {}; those \
                 {} points are the model's or the data's.",
                points(gv),
                side(gv),
                points(go),
                side(go),
                points(go)
            ));
        } else if go_abs == 0.0 {
            text.push_str(&format!(
                " The scoring explains the whole gap of {} points between ours scored by \
                 Pascal VOC and the paper's.",
                points(gv)
            ));
        } else if go_abs < gv_abs {
            text.push_str(&format!(
                " Of the {} points between ours scored by Pascal VOC and the paper's, the \
                 scoring explains {}; the remaining {} points (ours {} the paper's) are the \
                 model's or the data's.",
                points(gv),
                fixed1((gv_abs - go_abs) / 10.0),
                points(go),
                side(go)
            ));
        } else {
            text.push_str(&format!(
                " The scoring does not explain the gap: scored as the original code ours is \
                 {} points {} the paper's, no closer than the {} points of Pascal VOC, so the \
                 gap is the model's or the data's.",
                points(go),
                side(go),
                points(gv)
            ));
        }
        Some(text)
    }
}

/// The gaps of `runs` to the paper's Table 1 and mean AP row, for the ablations that ran.
pub fn protocol_gaps(runs: &[RunSummary]) -> Vec<ProtocolGap> {
    let gap = |ablation, measure, original, paper_pct| ProtocolGap {
        ablation,
        measure,
        paper_pct,
        voc: estimate(runs, ablation, measure),
        original: estimate(runs, ablation, original),
    };
    let cls_loc = Ablation::ALL.into_iter().filter_map(|a| {
        paper_table1(a).map(|p| {
            gap(
                a,
                Measure::ClsLocError,
                Measure::ClsLocErrorOriginal,
                p.cls_loc_error_pct,
            )
        })
    });
    let map = Ablation::ALL.into_iter().map(|a| {
        gap(
            a,
            Measure::Map11pt,
            Measure::MapOriginal,
            PAPER_MEAN_AP_PCT[a.index()],
        )
    });
    cls_loc.chain(map).filter(|g| g.voc.is_some()).collect()
}
