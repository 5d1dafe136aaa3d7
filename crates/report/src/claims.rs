//! The paper's conclusions judged against our runs (`claims.md`, `claims.csv`, the "Claims"
//! section of the index): each claim with the paper's numbers, ours as mean ± sd over seeds,
//! and a verdict by the rule of [`CLAIMS_RULE`], computed by the pure functions below; claims
//! on the classif.+local. error or the mAP are judged under both scorings (Pascal VOC and the
//! original code's, [`Protocol`]), and [`ProtocolGap`] says how much of each gap to the
//! paper's numbers the scoring explains.

use polars::prelude::*;

use garm_runlog::ValMetrics;

use crate::ablation::Ablation;
use crate::error::ReportError;
use crate::paper::{PAPER_MEAN_AP_PCT, paper_table1};
use crate::runs::{RunSummary, runs_of};
use crate::stats::{Spread, fixed1, round_to};
use crate::table::{Align, TextTable, csv_bytes, frame};

/// How many standard errors a difference must exceed to count.
pub const K_SIGMA: f64 = 2.0;

/// The classification error at or below which we call classification solved (claim d).
pub const SOLVED_MAX_ERROR: f64 = 0.02;

/// The outcome of a test or a claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Verdict {
    /// The data support the claim beyond the noise.
    Holds,
    /// The difference is smaller than the noise (or, for "about", both readings fit).
    WithinNoise,
    /// No runs, or no noise estimate (fewer than 2 seeds where only the seed spread counts).
    NotTestable,
    /// The data contradict the claim beyond the noise.
    DoesNotHold,
}

impl Verdict {
    /// The verdict as printed.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Holds => "holds",
            Self::WithinNoise => "within noise",
            Self::NotTestable => "not testable",
            Self::DoesNotHold => "does not hold",
        }
    }
}

/// "A lower than B" from `d = mean_A - mean_B` and its standard error: holds if `d < 0` and
/// `|d| > K σ`, does not hold if `d > 0` and `|d| > K σ`, within noise otherwise.
pub fn lower_verdict(d: f64, sigma: f64) -> Verdict {
    if d.abs() > K_SIGMA * sigma {
        if d < 0.0 {
            Verdict::Holds
        } else {
            Verdict::DoesNotHold
        }
    } else {
        Verdict::WithinNoise
    }
}

/// "A differs from B by about `target`": holds if `d` is within `K σ` of `target` and more
/// than `K σ` from 0 (the paper's change, and distinguishable from none); does not hold if
/// `d` is more than `K σ` from `target`; within noise if it is within `K σ` of both.
pub fn about_verdict(d: f64, target: f64, sigma: f64) -> Verdict {
    let margin = K_SIGMA * sigma;
    if (d - target).abs() > margin {
        Verdict::DoesNotHold
    } else if d.abs() > margin {
        Verdict::Holds
    } else {
        Verdict::WithinNoise
    }
}

/// "At most `threshold`" for an estimate `mean` with standard error `sigma`: holds if
/// `mean + K σ <= threshold`, does not hold if `mean - K σ > threshold`, within noise
/// otherwise.
pub fn at_most_verdict(mean: f64, sigma: f64, threshold: f64) -> Verdict {
    if mean + K_SIGMA * sigma <= threshold {
        Verdict::Holds
    } else if mean - K_SIGMA * sigma > threshold {
        Verdict::DoesNotHold
    } else {
        Verdict::WithinNoise
    }
}

/// The verdict of a claim made of several tests: does not hold if any test does not hold;
/// otherwise not testable if any is; otherwise within noise if any is; holds if all hold.
/// No tests: not testable.
pub fn combine(verdicts: &[Verdict]) -> Verdict {
    verdicts
        .iter()
        .copied()
        .max()
        .unwrap_or(Verdict::NotTestable)
}

/// One ablation's value of one measure over its runs' last finished epochs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Mean over the runs, as logged (a fraction for rates and mAP).
    pub mean: f64,
    /// Sample standard deviation over the runs (divisor n - 1); `None` for one run.
    pub sd: Option<f64>,
    /// Number of runs (seeds).
    pub runs: usize,
    /// Validation images: the smallest `images` of the runs (the binomial term's `N`).
    pub images: u32,
}

impl Estimate {
    /// Variance of the mean over seeds, `sd² / n`; 0 with one run.
    pub fn seed_variance(&self) -> f64 {
        self.sd.map_or(0.0, |sd| sd * sd / self.runs as f64)
    }

    /// Binomial variance of a rate measured on a fixed set of `images`: `p (1 - p) / N`
    /// with `p` the mean rate.
    pub fn binomial_variance(&self) -> f64 {
        self.mean * (1.0 - self.mean) / f64::from(self.images.max(1))
    }
}

/// Standard error of an error rate: `sqrt(sd²/n + p(1-p)/N)`.
pub fn sigma_rate(e: &Estimate) -> f64 {
    (e.seed_variance() + e.binomial_variance()).sqrt()
}

/// Standard error of the difference of two error rates:
/// `sqrt(sd_A²/n_A + sd_B²/n_B + p_A(1-p_A)/N_A + p_B(1-p_B)/N_B)`.
pub fn sigma_rate_difference(a: &Estimate, b: &Estimate) -> f64 {
    (a.seed_variance() + b.seed_variance() + a.binomial_variance() + b.binomial_variance()).sqrt()
}

/// Standard error of the difference of two seed means with no sampling model (mAP,
/// duplicates): `sqrt(sd_A²/n_A + sd_B²/n_B)`; `None` when either side has a single run.
pub fn sigma_seed_difference(a: &Estimate, b: &Estimate) -> Option<f64> {
    (a.sd.is_some() && b.sd.is_some()).then(|| (a.seed_variance() + b.seed_variance()).sqrt())
}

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
    fn difference_unit(self) -> &'static str {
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

/// What one test compares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Comparison {
    /// `a` lower than `b`.
    Lower(Ablation, Ablation),
    /// `a - b` about the given difference (as logged, e.g. -0.021).
    About(Ablation, Ablation, f64),
    /// `a` at most the given value.
    AtMost(Ablation, f64),
}

/// One test of a claim.
#[derive(Debug, Clone, PartialEq)]
pub struct Test {
    /// What is compared.
    pub comparison: Comparison,
    /// On which measure.
    pub measure: Measure,
    /// The estimate of the first ablation.
    pub a: Option<Estimate>,
    /// The estimate of the second ablation (none for [`Comparison::AtMost`]).
    pub b: Option<Estimate>,
    /// `mean_a - mean_b`, or `mean_a - threshold` for [`Comparison::AtMost`].
    pub difference: Option<f64>,
    /// The standard error the difference is judged with.
    pub sigma: Option<f64>,
    /// The outcome.
    pub verdict: Verdict,
    /// Why `a` and `b` have no estimate, when they have none ([`missing_reason`]).
    pub missing: [Option<&'static str>; 2],
}

/// Why `ablation` has no estimate of a measure: no run with a finished epoch, or runs that do
/// not log the measure (`duplicates_per_image` and `original` are absent from logs that
/// predate them).
pub fn missing_reason(runs: &[RunSummary], ablation: Ablation) -> &'static str {
    if runs_of(runs, ablation).any(|r| r.final_metrics().is_some()) {
        "not in its logs (they predate the measure)"
    } else {
        "no runs"
    }
}

impl Test {
    /// Runs the test on `runs`.
    pub fn run(runs: &[RunSummary], comparison: Comparison, measure: Measure) -> Test {
        let est = |a| estimate(runs, a, measure);
        let (a, b, difference, sigma, verdict) = match comparison {
            Comparison::Lower(x, y) | Comparison::About(x, y, _) => {
                let (a, b) = (est(x), est(y));
                let (difference, sigma) = match (a, b) {
                    (Some(a), Some(b)) => (
                        Some(a.mean - b.mean),
                        if measure.is_rate() {
                            Some(sigma_rate_difference(&a, &b))
                        } else {
                            sigma_seed_difference(&a, &b)
                        },
                    ),
                    _ => (None, None),
                };
                let verdict = match (difference, sigma, comparison) {
                    (Some(d), Some(s), Comparison::About(_, _, target)) => {
                        about_verdict(d, target, s)
                    }
                    (Some(d), Some(s), _) => lower_verdict(d, s),
                    _ => Verdict::NotTestable,
                };
                (a, b, difference, sigma, verdict)
            }
            Comparison::AtMost(x, threshold) => {
                let a = est(x);
                // Only rates have this test; without a binomial model there is no σ for one run.
                let sigma = a.and_then(|a| {
                    if measure.is_rate() {
                        Some(sigma_rate(&a))
                    } else {
                        a.sd.map(|_| a.seed_variance().sqrt())
                    }
                });
                let verdict = match (a, sigma) {
                    (Some(a), Some(s)) => at_most_verdict(a.mean, s, threshold),
                    _ => Verdict::NotTestable,
                };
                (a, None, a.map(|a| a.mean - threshold), sigma, verdict)
            }
        };
        let (x, y) = match comparison {
            Comparison::Lower(x, y) | Comparison::About(x, y, _) => (x, Some(y)),
            Comparison::AtMost(x, _) => (x, None),
        };
        let missing = [
            a.is_none().then(|| missing_reason(runs, x)),
            y.filter(|_| b.is_none()).map(|y| missing_reason(runs, y)),
        ];
        Test {
            comparison,
            measure,
            a,
            b,
            difference,
            sigma,
            verdict,
            missing,
        }
    }

    /// The ablations compared (the second is `None` for a threshold).
    pub fn ablations(&self) -> (Ablation, Option<Ablation>) {
        match self.comparison {
            Comparison::Lower(a, b) | Comparison::About(a, b, _) => (a, Some(b)),
            Comparison::AtMost(a, _) => (a, None),
        }
    }

    /// Short label, e.g. `GarmNet-B < GarmNet`.
    pub fn label(&self) -> String {
        let m = self.measure;
        match self.comparison {
            Comparison::Lower(a, b) => format!("{} < {}", a.paper_name(), b.paper_name()),
            Comparison::About(a, b, t) => format!(
                "{} - {} ≈ {} {}",
                a.paper_name(),
                b.paper_name(),
                m.format(t),
                m.difference_unit()
            ),
            Comparison::AtMost(a, t) => {
                format!("{} ≤ {} {}", a.paper_name(), m.format(t), m.unit())
            }
        }
    }

    /// Our numbers and the test, as one line of text.
    pub fn describe(&self) -> String {
        let m = self.measure;
        let value = |a: Ablation, e: &Option<Estimate>, missing: Option<&str>| match e {
            None => format!("{}: {}", a.paper_name(), missing.unwrap_or("no runs")),
            Some(e) => {
                let runs = if e.runs == 1 {
                    "1 run".to_owned()
                } else {
                    format!("{} runs", e.runs)
                };
                match e.sd {
                    Some(sd) => format!(
                        "{} {} ± {} {} ({runs})",
                        a.paper_name(),
                        m.format(e.mean),
                        m.format(sd),
                        m.unit()
                    ),
                    None => format!(
                        "{} {} {} ({runs})",
                        a.paper_name(),
                        m.format(e.mean),
                        m.unit()
                    ),
                }
            }
        };
        let (x, y) = self.ablations();
        let mut text = value(x, &self.a, self.missing[0]);
        if let Some(y) = y {
            text.push_str(&format!(" vs {}", value(y, &self.b, self.missing[1])));
        }
        match (self.difference, self.sigma) {
            // A threshold: the verdict compares mean ± 2σ with it.
            (Some(_), Some(s)) if matches!(self.comparison, Comparison::AtMost(..)) => {
                text.push_str(&format!(", 2σ {}", m.format(K_SIGMA * s)));
            }
            (Some(d), Some(s)) => text.push_str(&format!(
                ": difference {} {}, 2σ {}",
                m.format(d),
                m.difference_unit(),
                m.format(K_SIGMA * s)
            )),
            (Some(_), None) => {
                text.push_str(": no seed spread (fewer than 2 runs), no noise estimate")
            }
            _ => {}
        }
        text
    }
}

/// One conclusion of the paper with its tests.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    /// `a` to `d`.
    pub id: &'static str,
    /// The claim in short.
    pub statement: &'static str,
    /// What the paper says, paraphrased, with its numbers.
    pub paper: String,
    /// The tests.
    pub tests: Vec<Test>,
    /// [`combine`] of the verdicts of the tests under Pascal VOC scoring (and those alike
    /// under both scorings).
    pub verdict: Verdict,
    /// [`combine`] of the verdicts of the tests scored as the original code (and those
    /// alike under both scorings); equal to `verdict` when no test depends on the scoring.
    pub verdict_original: Verdict,
}

impl Claim {
    /// Whether some test depends on the scoring (cls+loc error, mAP).
    pub fn depends_on_protocol(&self) -> bool {
        self.tests
            .iter()
            .any(|t| t.measure.protocol() != Protocol::Either)
    }

    /// The verdict under `protocol` ([`Protocol::Voc`] or [`Protocol::Original`]).
    pub fn verdict_under(&self, protocol: Protocol) -> Verdict {
        match protocol {
            Protocol::Original => self.verdict_original,
            _ => self.verdict,
        }
    }

    /// The tests that count under `protocol`.
    pub fn tests_under(&self, protocol: Protocol) -> impl Iterator<Item = &Test> {
        self.tests
            .iter()
            .filter(move |t| t.measure.protocol().counts_for(protocol))
    }
}

/// Every claim, in order a to d, and the gaps to the paper's numbers under both scorings.
#[derive(Debug, Clone, PartialEq)]
pub struct Claims {
    /// The claims.
    pub claims: Vec<Claim>,
    /// The paper's classif.+local. errors (GarmNet, GarmNet-B, GarmNet-B (A.D.)) and mean
    /// APs (all four), each beside ours under both scorings, for the ablations that ran.
    pub gaps: Vec<ProtocolGap>,
}

fn claim(id: &'static str, statement: &'static str, paper: String, tests: Vec<Test>) -> Claim {
    let under = |p: Protocol| {
        combine(
            &tests
                .iter()
                .filter(|t| t.measure.protocol().counts_for(p))
                .map(|t| t.verdict)
                .collect::<Vec<_>>(),
        )
    };
    Claim {
        id,
        statement,
        paper,
        verdict: under(Protocol::Voc),
        verdict_original: under(Protocol::Original),
        tests,
    }
}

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
fn printed_pct(e: &Estimate) -> f64 {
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

fn paper_cls_loc(a: Ablation) -> f64 {
    paper_table1(a).map_or(f64::NAN, |r| r.cls_loc_error_pct)
}

/// The paper's mean-AP change from GarmNet to GarmNet (S.C.), as a fraction (-0.021).
pub fn paper_sc_map_change() -> f64 {
    (PAPER_MEAN_AP_PCT[Ablation::Sc.index()] - PAPER_MEAN_AP_PCT[Ablation::Base.index()]) / 100.0
}

/// Judges the paper's four conclusions on `runs` (the ordinary runs: callers leave out the
/// unseen-garment ones).
pub fn claims(runs: &[RunSummary]) -> Claims {
    use Ablation::*;
    use Comparison::*;
    use Measure::*;
    let test = |c, m| Test::run(runs, c, m);
    let sc_change = paper_sc_map_change();
    Claims {
        claims: vec![
            claim(
                "a",
                "the bridge lowers the classif.+local. error (GarmNet-B < GarmNet)",
                format!(
                    "Feeding the landmark class map into the garment localizer lowers the \
                     classif.+local. error from {} % (GarmNet) to {} % (GarmNet-B), Table 1.",
                    fixed1(paper_cls_loc(Base)),
                    fixed1(paper_cls_loc(Bridge))
                ),
                vec![
                    test(Lower(Bridge, Base), ClsLocError),
                    test(Lower(Bridge, Base), ClsLocErrorOriginal),
                ],
            ),
            claim(
                "b",
                "the spatial constraint costs about 2 points of mAP while removing duplicate \
                 landmarks",
                format!(
                    "With the spatial constraint the mean AP goes from {} % to {} % \
                     ({} points, appendix), and duplicate landmark detections disappear (the \
                     spatial-constraint figure; no number given).",
                    fixed1(PAPER_MEAN_AP_PCT[Base.index()]),
                    fixed1(PAPER_MEAN_AP_PCT[Sc.index()]),
                    fixed1(100.0 * sc_change)
                ),
                vec![
                    test(About(Sc, Base, sc_change), Map11pt),
                    test(Lower(Sc, Base), DuplicatesPerImage),
                    test(About(Sc, Base, sc_change), MapOriginal),
                ],
            ),
            claim(
                "c",
                "augmented data gives the best classif.+local. error (GarmNet-B (A.D.) below \
                 each other model)",
                format!(
                    "GarmNet-B trained on the class-balanced, augmented data has the lowest \
                     classif.+local. error, {} % (Table 1; the paper has no GarmNet (S.C.) \
                     value).",
                    fixed1(paper_cls_loc(Ad))
                ),
                vec![
                    test(Lower(Ad, Base), ClsLocError),
                    test(Lower(Ad, Sc), ClsLocError),
                    test(Lower(Ad, Bridge), ClsLocError),
                    test(Lower(Ad, Base), ClsLocErrorOriginal),
                    test(Lower(Ad, Sc), ClsLocErrorOriginal),
                    test(Lower(Ad, Bridge), ClsLocErrorOriginal),
                ],
            ),
            claim(
                "d",
                "classification is solved (every model's classification error at most 2 %)",
                "Every model of Table 1 has 0.0 % classification error; the localization, not \
                 the class, is what remains hard."
                    .to_owned(),
                Ablation::ALL
                    .into_iter()
                    .filter(|a| runs_of(runs, *a).any(|r| r.final_metrics().is_some()))
                    .map(|a| test(AtMost(a, SOLVED_MAX_ERROR), ClassificationError))
                    .collect(),
            ),
        ],
        gaps: protocol_gaps(runs),
    }
}

/// How the verdicts are reached, printed with the claims.
pub const CLAIMS_RULE: &str = "How the verdicts are reached. Ours are the last finished \
epoch of each ordinary run (not the unseen-garment runs), as mean ± sample sd over the seeds \
(n runs). For \"A lower than B\" on an error rate: d = mean_A - mean_B and σ_d = sqrt(sd_A²/n_A \
+ sd_B²/n_B + p_A(1 - p_A)/N_A + p_B(1 - p_B)/N_B), p the mean rate and N the validation images \
(the binomial standard error of a rate on a fixed validation set; with one run the seed term \
is 0). mAP and duplicates per image have no binomial term: σ_d = sqrt(sd_A²/n_A + sd_B²/n_B) \
from the seed spreads alone, so they are not testable with fewer than 2 runs on either side. \
holds: d < 0 and |d| > 2σ_d; does not hold: d > 0 and |d| > 2σ_d; within noise otherwise. \
\"About -2.1 points\" (mAP of GarmNet (S.C.) minus GarmNet, the paper's change): holds if \
|d + 2.1 points| <= 2σ_d and |d| > 2σ_d (the paper's change and distinguishable from none), \
does not hold if |d + 2.1 points| > 2σ_d, within noise if both fit. \"At most 2 %\" \
(classification error of each model that ran): σ = sqrt(sd²/n + p(1 - p)/N); holds if mean + \
2σ <= 2 %, does not hold if mean - 2σ > 2 %, within noise otherwise. A claim with several \
tests does not hold if any test does not hold, else is not testable if any test is, else is \
within noise if any test is, and holds when all hold. Mean AP is the 11-point mean AP of the \
paper's era. Claims on the classif.+local. error or the mAP are judged twice, each with its \
own verdict: scored by Pascal VOC (ours) and scored as the original code (the GarmNet authors' \
evaluation, which scored the paper's numbers: [x, y, w, h] garment boxes read as corners by \
its IoU, and an mAP over confidence-ranked anchors comparing offsets, with precision and recall \
swapped, over all 27 landmark classes; its mAP has no binomial term either, and its rate is \
judged like ours). The classification error and the duplicates per image are the same under \
both scorings, so their tests count for both verdicts. A test is not testable where the logs \
predate the original protocol's metrics.";

impl Claims {
    /// The claim table: claim, scoring, the paper, ours, verdict; one row per scoring for
    /// claims that depend on it (Pascal VOC first, then as the original code), one row for
    /// the others.
    pub fn text_table(&self) -> TextTable {
        let mut rows = Vec::new();
        for c in &self.claims {
            let protocols: &[Protocol] = if c.depends_on_protocol() {
                &[Protocol::Voc, Protocol::Original]
            } else {
                &[Protocol::Either]
            };
            for (k, &p) in protocols.iter().enumerate() {
                let tests: Vec<&Test> = c.tests_under(p).collect();
                let ours = if tests.is_empty() {
                    "no runs".to_owned()
                } else if tests.len() == 1 {
                    tests[0].describe()
                } else {
                    tests
                        .iter()
                        .map(|t| format!("{}: {}", t.describe(), t.verdict.as_str()))
                        .collect::<Vec<_>>()
                        .join("; ")
                };
                let (claim, paper) = if k == 0 {
                    (format!("({}) {}", c.id, c.statement), c.paper.clone())
                } else {
                    (format!("({})", c.id), "as above".to_owned())
                };
                rows.push(vec![
                    claim,
                    p.label().to_owned(),
                    paper,
                    ours,
                    format!("**{}**", c.verdict_under(p).as_str()),
                ]);
            }
        }
        TextTable {
            header: [
                "claim",
                "scoring",
                "the paper (paraphrased, its numbers)",
                "ours (mean ± sd over seeds) and the test",
                "verdict",
            ]
            .map(String::from)
            .to_vec(),
            align: vec![Align::Left; 5],
            rows,
        }
    }

    /// Whether some run logs the original protocol's metrics (some gap has them).
    pub fn has_original(&self) -> bool {
        self.gaps.iter().any(|g| g.original.is_some())
    }

    /// The paragraph that leads the gaps to the paper (or says they cannot be split).
    pub fn gaps_lead(&self) -> String {
        if self.gaps.is_empty() {
            "No run has a finished epoch, so there is no gap to the paper to explain.".to_owned()
        } else if self.has_original() {
            "Which gaps to the paper the scoring explains. The paper's numbers were scored by \
             its authors' code, so ours scored as the original code are the ones to compare \
             with them; the part of the gap that remains is the model's or the data's \
             (whatever differs between our runs and the paper's training). Means over seeds \
             of the last finished epoch:"
                .to_owned()
        } else {
            "No run log has the original protocol's metrics (the logs predate them), so this \
             report cannot say which part of the gaps to the paper is the scoring (the paper's \
             numbers were scored by its authors' code) and which the model's or the data's."
                .to_owned()
        }
    }

    /// One sentence per gap to the paper ([`ProtocolGap::sentence`]); empty when no run logs
    /// the original protocol's metrics.
    pub fn gap_sentences(&self) -> Vec<String> {
        if !self.has_original() {
            return Vec::new();
        }
        self.gaps.iter().filter_map(ProtocolGap::sentence).collect()
    }

    /// `claims.md`: a title, the table, the rule and the gaps to the paper.
    pub fn markdown(&self) -> String {
        let mut gaps = format!(
            "## Gaps to the paper and the scoring\n\n{}\n",
            self.gaps_lead()
        );
        let sentences = self.gap_sentences();
        if !sentences.is_empty() {
            gaps.push('\n');
            for s in sentences {
                gaps.push_str(&format!("- {s}\n"));
            }
        }
        format!(
            "# Claims of the paper, tested against our runs\n\n{}\n{}\n\n{gaps}",
            self.text_table().to_markdown(),
            CLAIMS_RULE
        )
    }

    /// One row per test: `claim`, `test`, `measure`, `protocol` (`voc`, `original`, or
    /// `either` for measures alike under both), `unit`, then `a`, `a_mean`, `a_sd`, `a_runs`,
    /// `b`, `b_mean`, `b_sd`, `b_runs` (ablation ids; `b_*` empty for a threshold),
    /// `difference` (`a - b`, or `a - threshold`), `reference` (what the difference is
    /// compared with: 0, or the paper's change), `sigma`, `test_verdict`, then the claim's
    /// verdicts `claim_verdict_voc` and `claim_verdict_original`; values in `unit` (percent
    /// or per image), rounded to 3 decimals.
    pub fn data_frame(&self) -> Result<DataFrame, ReportError> {
        let rows: Vec<(&Claim, &Test)> = self
            .claims
            .iter()
            .flat_map(|c| c.tests.iter().map(move |t| (c, t)))
            .collect();
        let scaled = |t: &Test, v: Option<f64>| v.map(|v| round_to(v * t.measure.scale(), 3));
        let str_col = |name: &str, f: &dyn Fn(&Claim, &Test) -> Option<String>| {
            Column::new(
                name.into(),
                rows.iter().map(|(c, t)| f(c, t)).collect::<Vec<_>>(),
            )
        };
        let num_col = |name: &str, f: &dyn Fn(&Test) -> Option<f64>| {
            Column::new(
                name.into(),
                rows.iter()
                    .map(|(_, t)| scaled(t, f(t)))
                    .collect::<Vec<_>>(),
            )
        };
        let runs_col = |name: &str, f: &dyn Fn(&Test) -> Option<Estimate>| {
            Column::new(
                name.into(),
                rows.iter()
                    .map(|(_, t)| f(t).map(|e| e.runs as u32))
                    .collect::<Vec<_>>(),
            )
        };
        frame(
            vec![
                str_col("claim", &|c, _| Some(c.id.to_owned())),
                str_col("test", &|_, t| Some(t.label())),
                str_col("measure", &|_, t| Some(t.measure.id().to_owned())),
                str_col("protocol", &|_, t| {
                    Some(t.measure.protocol().id().to_owned())
                }),
                str_col("unit", &|_, t| Some(t.measure.unit().to_owned())),
                str_col("a", &|_, t| Some(t.ablations().0.id().to_owned())),
                num_col("a_mean", &|t| t.a.map(|e| e.mean)),
                num_col("a_sd", &|t| t.a.and_then(|e| e.sd)),
                runs_col("a_runs", &|t| t.a),
                str_col("b", &|_, t| t.ablations().1.map(|b| b.id().to_owned())),
                num_col("b_mean", &|t| t.b.map(|e| e.mean)),
                num_col("b_sd", &|t| t.b.and_then(|e| e.sd)),
                runs_col("b_runs", &|t| t.b),
                num_col("difference", &|t| t.difference),
                num_col("reference", &|t| match t.comparison {
                    Comparison::About(_, _, target) => Some(target),
                    _ => Some(0.0),
                }),
                num_col("sigma", &|t| t.sigma),
                str_col("test_verdict", &|_, t| Some(t.verdict.as_str().to_owned())),
                str_col("claim_verdict_voc", &|c, _| {
                    Some(c.verdict.as_str().to_owned())
                }),
                str_col("claim_verdict_original", &|c, _| {
                    Some(c.verdict_original.as_str().to_owned())
                }),
            ],
            "claims.csv",
        )
    }

    /// `claims.csv`.
    pub fn csv(&self) -> Result<Vec<u8>, ReportError> {
        csv_bytes(self.data_frame()?, "claims.csv")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{metrics, run_with_epochs};

    fn est(mean: f64, sd: Option<f64>, runs: usize, images: u32) -> Estimate {
        Estimate {
            mean,
            sd,
            runs,
            images,
        }
    }

    #[test]
    fn rate_difference_sigma_adds_seed_and_binomial_terms() {
        // A: p 0.3, sd 0.04, 4 runs, N 300 -> seed 0.0016/4 = 0.0004, binomial 0.21/300 = 0.0007.
        // B: p 0.5, sd 0.06, 4 runs, N 300 -> seed 0.0036/4 = 0.0009, binomial 0.25/300 = 0.000833...
        // Sum 0.0004 + 0.0007 + 0.0009 + 0.000833.. = 0.002833..; σ_d = 0.053229...
        let a = est(0.3, Some(0.04), 4, 300);
        let b = est(0.5, Some(0.06), 4, 300);
        let s = sigma_rate_difference(&a, &b);
        assert!((s * s - (0.0004 + 0.0007 + 0.0009 + 0.25 / 300.0)).abs() < 1e-15);
        // d = -0.2, 2σ = 0.106 -> holds; reversed d = +0.2 -> does not hold.
        assert_eq!(lower_verdict(a.mean - b.mean, s), Verdict::Holds);
        assert_eq!(lower_verdict(b.mean - a.mean, s), Verdict::DoesNotHold);
        // With one run each only the binomial terms count:
        // 0.21/300 + 0.25/300 = 0.46/300 = 0.0015333..., σ = 0.039158...
        let (a1, b1) = (est(0.3, None, 1, 300), est(0.5, None, 1, 300));
        let s1 = sigma_rate_difference(&a1, &b1);
        assert!((s1 * s1 - 0.46 / 300.0).abs() < 1e-15);
        // d = -0.02, 2σ = 0.078 -> within noise.
        assert_eq!(lower_verdict(-0.02, s1), Verdict::WithinNoise);
    }

    #[test]
    fn seed_only_sigma_needs_two_runs_on_both_sides() {
        // sd 0.02 over 2 runs and 0.01 over 4 runs: 0.0004/2 + 0.0001/4 = 0.000225, σ 0.015.
        let a = est(0.35, Some(0.02), 2, 300);
        let b = est(0.37, Some(0.01), 4, 300);
        assert!((sigma_seed_difference(&a, &b).unwrap() - 0.015).abs() < 1e-12);
        assert_eq!(sigma_seed_difference(&a, &est(0.37, None, 1, 300)), None);
    }

    #[test]
    fn lower_verdict_boundaries() {
        // |d| must exceed 2σ strictly: d = -0.1 with σ = 0.05 is exactly 2σ -> within noise.
        assert_eq!(lower_verdict(-0.1, 0.05), Verdict::WithinNoise);
        assert_eq!(lower_verdict(-0.1001, 0.05), Verdict::Holds);
        assert_eq!(lower_verdict(0.1001, 0.05), Verdict::DoesNotHold);
        assert_eq!(lower_verdict(0.0, 0.0), Verdict::WithinNoise);
    }

    #[test]
    fn about_verdict_needs_the_paper_change_and_a_real_change() {
        // target -0.021. σ = 0.005 (2σ = 0.01):
        // d = -0.025: |d - target| = 0.004 <= 0.01 and |d| = 0.025 > 0.01 -> holds.
        assert_eq!(about_verdict(-0.025, -0.021, 0.005), Verdict::Holds);
        // d = 0.0: |0.021| > 0.01 -> does not hold (no change where the paper has one).
        assert_eq!(about_verdict(0.0, -0.021, 0.005), Verdict::DoesNotHold);
        // d = -0.06: |-0.039| > 0.01 -> does not hold (a far larger drop).
        assert_eq!(about_verdict(-0.06, -0.021, 0.005), Verdict::DoesNotHold);
        // σ = 0.02 (2σ = 0.04), d = -0.01: within 0.04 of -0.021 and of 0 -> within noise.
        assert_eq!(about_verdict(-0.01, -0.021, 0.02), Verdict::WithinNoise);
    }

    #[test]
    fn at_most_verdict_uses_mean_plus_and_minus_two_sigma() {
        // p 0.01, one run, N 300: σ = sqrt(0.01 * 0.99 / 300) = sqrt(0.000033) = 0.0057446;
        // mean + 2σ = 0.02149 > 0.02 and mean - 2σ < 0.02 -> within noise.
        let e = est(0.01, None, 1, 300);
        let s = sigma_rate(&e);
        assert!((s * s - 0.0099 / 300.0).abs() < 1e-15);
        assert_eq!(at_most_verdict(e.mean, s, 0.02), Verdict::WithinNoise);
        // p 0: σ 0 -> 0 <= 0.02 -> holds.
        assert_eq!(
            at_most_verdict(0.0, sigma_rate(&est(0.0, None, 1, 300)), 0.02),
            Verdict::Holds
        );
        // p 0.1, N 300: σ = sqrt(0.09/300) = 0.01732; 0.1 - 0.0346 = 0.065 > 0.02 -> does not hold.
        let e = est(0.1, None, 1, 300);
        assert_eq!(
            at_most_verdict(e.mean, sigma_rate(&e), 0.02),
            Verdict::DoesNotHold
        );
    }

    #[test]
    fn combining_takes_the_worst_verdict() {
        use Verdict::*;
        assert_eq!(combine(&[Holds, Holds]), Holds);
        assert_eq!(combine(&[Holds, WithinNoise]), WithinNoise);
        assert_eq!(combine(&[WithinNoise, NotTestable]), NotTestable);
        assert_eq!(combine(&[NotTestable, DoesNotHold, Holds]), DoesNotHold);
        assert_eq!(combine(&[]), NotTestable);
    }

    fn run(
        name: &str,
        a: Ablation,
        seed: u64,
        cls: f64,
        cls_loc: f64,
        map: f64,
        dup: f64,
    ) -> RunSummary {
        let mut m = metrics(5, cls, cls_loc, map);
        m.images = 300;
        m.duplicates_per_image = Some(dup);
        run_with_epochs(name, a, seed, &[m])
    }

    #[test]
    fn claims_of_hand_made_runs() {
        // Two seeds per ablation; (classification error, cls_loc, map, duplicates):
        // base   (0, 0.50, 0.400, 1.0), (0, 0.54, 0.404, 1.2)
        // sc     (0, 0.52, 0.380, 0.1), (0, 0.52, 0.382, 0.1)
        // bridge (0, 0.30, 0.350, 1.0), (0, 0.32, 0.350, 1.0)
        // ad     (0.01, 0.20, 0.36, 1.0), (0.01, 0.20, 0.36, 1.0)
        let mut runs = Vec::new();
        for (a, rows) in [
            (
                Ablation::Base,
                [(0.0, 0.50, 0.400, 1.0), (0.0, 0.54, 0.404, 1.2)],
            ),
            (
                Ablation::Sc,
                [(0.0, 0.52, 0.380, 0.1), (0.0, 0.52, 0.382, 0.1)],
            ),
            (
                Ablation::Bridge,
                [(0.0, 0.30, 0.350, 1.0), (0.0, 0.32, 0.350, 1.0)],
            ),
            (
                Ablation::Ad,
                [(0.01, 0.20, 0.36, 1.0), (0.01, 0.20, 0.36, 1.0)],
            ),
        ] {
            for (seed, (cls, cl, map, dup)) in rows.into_iter().enumerate() {
                runs.push(run(
                    &format!("{a}-{seed}"),
                    a,
                    seed as u64,
                    cls,
                    cl,
                    map,
                    dup,
                ));
            }
        }
        let c = claims(&runs);
        let ids: Vec<&str> = c.claims.iter().map(|c| c.id).collect();
        assert_eq!(ids, ["a", "b", "c", "d"]);
        // (a) bridge 0.31 (sd 0.01414) vs base 0.52 (sd 0.02828): d = -0.21.
        //   σ² = 0.0002/2 + 0.0008/2 + 0.31*0.69/300 + 0.52*0.48/300
        //      = 0.0001 + 0.0004 + 0.000713 + 0.000832 = 0.002045, σ = 0.04522, 2σ = 0.0904
        //   -> holds.
        let a = &c.claims[0].tests[0];
        assert!((a.difference.unwrap() + 0.21).abs() < 1e-12);
        let var: f64 = 0.0001 + 0.0004 + 0.31 * 0.69 / 300.0 + 0.52 * 0.48 / 300.0;
        assert!((a.sigma.unwrap() - var.sqrt()).abs() < 1e-12);
        assert_eq!(c.claims[0].verdict, Verdict::Holds);
        // (b) mAP: sc 0.381 (sd 0.001414) - base 0.402 (sd 0.002828) = -0.021;
        //   σ² = 0.000002/2 + 0.000008/2 = 0.000005, σ = 0.002236, 2σ = 0.00447:
        //   |d - (-0.021)| = 0 <= 2σ and |d| = 0.021 > 2σ -> holds.
        let b_map = &c.claims[1].tests[0];
        assert!((b_map.difference.unwrap() + 0.021).abs() < 1e-12);
        assert_eq!(b_map.verdict, Verdict::Holds);
        //   duplicates: sc 0.1 (sd 0) - base 1.1 (sd 0.1414) = -1.0; σ² = 0 + 0.02/2 = 0.01,
        //   2σ = 0.2 -> holds.
        let b_dup = &c.claims[1].tests[1];
        assert!((b_dup.difference.unwrap() + 1.0).abs() < 1e-12);
        assert!((b_dup.sigma.unwrap() - 0.1).abs() < 1e-12);
        assert_eq!(c.claims[1].verdict, Verdict::Holds);
        // (c) ad 0.20 (sd 0) below base 0.52, sc 0.52, bridge 0.31: against bridge
        //   d = -0.11, σ² = 0 + 0.0001 + 0.2*0.8/300 + 0.31*0.69/300 = 0.0001 + 0.000533 + 0.000713
        //   = 0.001346, 2σ = 0.0734 -> holds; so all three hold.
        assert_eq!(c.claims[2].tests.len(), 6);
        assert!(
            c.claims[2]
                .tests_under(Protocol::Voc)
                .all(|t| t.verdict == Verdict::Holds)
        );
        // These logs predate the original protocol: its tests are not testable, and so are
        // the claims that depend on the scoring; (d) does not depend on it.
        assert!(c.claims[2].tests[3..].iter().all(
            |t| t.verdict == Verdict::NotTestable && t.measure.protocol() == Protocol::Original
        ));
        let originals: Vec<Verdict> = c.claims.iter().map(|c| c.verdict_original).collect();
        assert_eq!(
            originals,
            [NotTestable, NotTestable, NotTestable, WithinNoise]
        );
        assert!(
            c.claims[0].tests[1]
                .describe()
                .contains("not in its logs (they predate the measure)")
        );
        assert!(c.gap_sentences().is_empty());
        assert!(
            c.gaps_lead()
                .starts_with("No run log has the original protocol's metrics")
        );
        assert!(
            c.markdown()
                .contains("## Gaps to the paper and the scoring")
        );
        // (d) ad 0.01 with sd 0 over 2 runs: σ = sqrt(0.0099/300) = 0.005745, mean + 2σ =
        //   0.0215 > 0.02 -> within noise; the others are 0 -> hold. Combined: within noise.
        use Verdict::*;
        let d: Vec<Verdict> = c.claims[3].tests.iter().map(|t| t.verdict).collect();
        assert_eq!(d, [Holds, Holds, Holds, WithinNoise]);
        assert_eq!(c.claims[3].verdict, WithinNoise);

        let text = c.text_table();
        // Two rows (Pascal VOC, original) for (a), (b), (c); one for (d).
        assert_eq!(text.rows.len(), 7);
        assert_eq!(text.rows[0][1], "Pascal VOC");
        assert_eq!(text.rows[0][4], "**holds**");
        assert!(
            text.rows[0][3].starts_with(
                "GarmNet-B 31.0 ± 1.4 % (2 runs) vs GarmNet 52.0 ± 2.8 % (2 runs): \
                 difference -21.0 points, 2σ 9.0"
            ),
            "{}",
            text.rows[0][3]
        );
        assert_eq!(
            text.rows[1][..3],
            ["(a)", "as the original code", "as above"]
        );
        assert_eq!(text.rows[1][4], "**not testable**");
        assert_eq!(text.rows[6][1], "either (both score it alike)");
        let csv = String::from_utf8(c.csv().unwrap()).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        // Header + 2 + 3 + 6 + 4 tests.
        assert_eq!(lines.len(), 16);
        assert_eq!(
            lines[0],
            "claim,test,measure,protocol,unit,a,a_mean,a_sd,a_runs,b,b_mean,b_sd,b_runs,\
             difference,reference,sigma,test_verdict,claim_verdict_voc,claim_verdict_original"
        );
        // Duplicates in per-image units; reference 0; sigma 0.1; alike under both scorings.
        assert!(
            lines[4].starts_with("b,GarmNet (S.C.) < GarmNet,duplicates_per_image,either,per image,sc,0.100,0.000,2,base,1.100,0.141,2,-1.000,0.000,0.100,holds,holds,not testable"),
            "{}",
            lines[4]
        );
        // The original test of (a): no values, not testable.
        assert_eq!(
            lines[2],
            "a,GarmNet-B < GarmNet,cls_loc_error_original,original,%,bridge,,,,base,,,,,0.000,,\
             not testable,holds,not testable"
        );
    }

    #[test]
    fn one_seed_makes_map_and_duplicates_not_testable_but_rates_testable() {
        let runs = vec![
            run("base", Ablation::Base, 0, 0.0, 0.60, 0.40, 1.0),
            run("sc", Ablation::Sc, 0, 0.0, 0.60, 0.38, 0.0),
            run("bridge", Ablation::Bridge, 0, 0.0, 0.30, 0.35, 1.0),
        ];
        let c = claims(&runs);
        // (a) with binomial terms only: d = -0.3, σ² = 0.21/300 + 0.24/300 = 0.0015,
        //   2σ = 0.0775 -> holds.
        assert_eq!(c.claims[0].verdict, Verdict::Holds);
        assert_eq!(c.claims[1].tests[0].verdict, Verdict::NotTestable);
        assert_eq!(c.claims[1].tests[1].verdict, Verdict::NotTestable);
        assert!(
            c.claims[1].tests[0]
                .describe()
                .ends_with("no noise estimate")
        );
        // (c) no ad run -> not testable; (d) three ablations ran, all at 0 -> holds.
        assert_eq!(c.claims[2].verdict, Verdict::NotTestable);
        assert!(
            c.claims[2].tests[0]
                .describe()
                .starts_with("GarmNet-B (A.D.): no runs vs")
        );
        assert_eq!(c.claims[3].tests.len(), 3);
        // (d) a threshold test prints mean and 2σ: base p 0, σ 0.
        assert_eq!(
            c.claims[3].tests[0].describe(),
            "GarmNet 0.0 % (1 run), 2σ 0.0"
        );
        assert_eq!(c.claims[3].verdict, Verdict::Holds);
    }

    #[test]
    fn logs_without_duplicates_say_so() {
        // Two seeds each, but no duplicates_per_image in the logs (older logs).
        let runs: Vec<RunSummary> = [
            (Ablation::Base, 0),
            (Ablation::Base, 1),
            (Ablation::Sc, 0),
            (Ablation::Sc, 1),
        ]
        .into_iter()
        .map(|(a, seed)| {
            run_with_epochs(
                &format!("{a}-{seed}"),
                a,
                seed,
                &[metrics(1, 0.0, 0.5, 0.3)],
            )
        })
        .collect();
        let t = &claims(&runs).claims[1].tests[1];
        assert_eq!(t.verdict, Verdict::NotTestable);
        assert_eq!(
            t.describe(),
            "GarmNet (S.C.): not in its logs (they predate the measure) vs GarmNet: not in its \
             logs (they predate the measure)"
        );
    }

    /// Two seeds of every ablation with (cls_loc, original cls_loc, map, original map,
    /// duplicates) per seed; `ad` logs no original protocol.
    fn runs_with_original() -> Vec<RunSummary> {
        use crate::test_data::with_original;
        type Seed = (f64, f64, f64, f64, f64);
        let table: [(Ablation, [Seed; 2]); 4] = [
            (
                Ablation::Base,
                [
                    (0.70, 0.58, 0.400, 0.380, 1.0),
                    (0.74, 0.62, 0.404, 0.376, 1.0),
                ],
            ),
            (
                Ablation::Sc,
                [
                    (0.52, 0.65, 0.380, 0.357, 0.1),
                    (0.52, 0.65, 0.382, 0.357, 0.1),
                ],
            ),
            (
                Ablation::Bridge,
                [(0.30, 0.58, 0.35, 0.36, 1.0), (0.32, 0.60, 0.35, 0.36, 1.0)],
            ),
            (
                Ablation::Ad,
                [
                    (0.20, f64::NAN, 0.36, f64::NAN, 1.0),
                    (0.20, f64::NAN, 0.36, f64::NAN, 1.0),
                ],
            ),
        ];
        let mut runs = Vec::new();
        for (a, seeds) in table {
            for (seed, (cl, ocl, map, omap, dup)) in seeds.into_iter().enumerate() {
                let mut m = metrics(5, 0.0, cl, map);
                m.images = 300;
                m.duplicates_per_image = Some(dup);
                if !ocl.is_nan() {
                    m = with_original(m, ocl, omap, &[]);
                }
                runs.push(run_with_epochs(
                    &format!("{a}-{seed}"),
                    a,
                    seed as u64,
                    &[m],
                ));
            }
        }
        runs
    }

    #[test]
    fn claims_are_judged_under_both_scorings() {
        use Verdict::*;
        let c = claims(&runs_with_original());
        // (a) original: bridge 0.59 (sd 0.01414) vs base 0.60 (sd 0.02828): d = -0.01;
        //   σ² = 0.0002/2 + 0.0008/2 + 0.59*0.41/300 + 0.60*0.40/300
        //      = 0.0001 + 0.0004 + 0.00080633 + 0.0008 = 0.00210633, σ = 0.045895,
        //   2σ = 0.0918 > 0.01 -> within noise (σ 4.589 points). VOC: bridge 0.31 vs base 0.72, d = -0.41,
        //   σ² = 0.0001 + 0.0004 + 0.31*0.69/300 + 0.72*0.28/300 = 0.001885, 2σ = 0.087
        //   -> holds.
        let a = &c.claims[0];
        let orig = &a.tests[1];
        assert_eq!(orig.measure, Measure::ClsLocErrorOriginal);
        assert!((orig.difference.unwrap() + 0.01).abs() < 1e-12);
        let var: f64 = 0.0001 + 0.0004 + 0.59 * 0.41 / 300.0 + 0.60 * 0.40 / 300.0;
        assert!((orig.sigma.unwrap() - var.sqrt()).abs() < 1e-12);
        assert_eq!((a.verdict, a.verdict_original), (Holds, WithinNoise));
        // (b) original mAP: sc 0.357 (sd 0) - base 0.378 (sd 0.002828) = -0.021;
        //   σ² = 0 + 0.000008/2 = 0.000004, 2σ = 0.004: |d + 0.021| = 0 and |d| > 0.004
        //   -> holds; duplicates sc 0.1 vs base 1.0, both sd 0: σ 0, d -0.9 -> holds.
        let b = &c.claims[1];
        assert!((b.tests[2].difference.unwrap() + 0.021).abs() < 1e-12);
        assert!((b.tests[2].sigma.unwrap() - 0.002).abs() < 1e-12);
        assert_eq!((b.verdict, b.verdict_original), (Holds, Holds));
        // (c) original: ad logs none -> not testable; VOC holds.
        assert_eq!(
            (c.claims[2].verdict, c.claims[2].verdict_original),
            (Holds, NotTestable)
        );
        // (d) is the same under both.
        assert!(!c.claims[3].depends_on_protocol());
        assert_eq!(
            (c.claims[3].verdict, c.claims[3].verdict_original),
            (Holds, Holds)
        );
        let text = c.text_table();
        assert_eq!(
            text.rows[1],
            [
                "(a)",
                "as the original code",
                "as above",
                "GarmNet-B 59.0 ± 1.4 % (2 runs) vs GarmNet 60.0 ± 2.8 % (2 runs): difference \
                 -1.0 points, 2σ 9.2",
                "**within noise**"
            ]
        );
        // (b) under the original scoring: duplicates (alike) then the original mAP test.
        assert!(
            text.rows[3][3].starts_with("GarmNet (S.C.) 0.10 ± 0.00 per image"),
            "{}",
            text.rows[3][3]
        );
        assert!(
            text.rows[3][3]
                .contains("GarmNet (S.C.) 35.7 ± 0.0 % (2 runs) vs GarmNet 37.8 ± 0.3 %"),
            "{}",
            text.rows[3][3]
        );
        let csv = String::from_utf8(c.csv().unwrap()).unwrap();
        let row_a = csv.lines().nth(2).unwrap();
        assert!(
            row_a.starts_with(
                "a,GarmNet-B < GarmNet,cls_loc_error_original,original,%,bridge,59.000,1.414,2,\
                 base,60.000,2.828,2,-1.000,0.000,4.589,within noise,holds,within noise"
            ),
            "{row_a}"
        );
    }

    #[test]
    fn the_gaps_to_the_paper_say_what_the_scoring_explains() {
        let c = claims(&runs_with_original());
        assert!(c.has_original());
        assert!(
            c.gaps_lead()
                .starts_with("Which gaps to the paper the scoring explains.")
        );
        let s = c.gap_sentences();
        // Table 1 rows (GarmNet, GarmNet-B, GarmNet-B (A.D.)), then the mean AP of all four.
        assert_eq!(s.len(), 7);
        // GarmNet: VOC 72.0, original 60.0, paper 56.7: gaps 15.3 and 3.3 points; the
        // scoring explains 15.3 - 3.3 = 12.0.
        assert_eq!(
            s[0],
            "Scored as the original code, GarmNet's classif.+local. error is 60.0 % against \
             the paper's 56.7 %; scored by Pascal VOC it is 72.0 %. Of the 15.3 points between \
             ours scored by Pascal VOC and the paper's, the scoring explains 12.0; the \
             remaining 3.3 points (ours above the paper's) are the model's or the data's."
        );
        // GarmNet-B: VOC 31.0 (1.0 below 32.0), original 59.0 (27.0 above): the scoring
        // moves ours across the paper's number.
        assert_eq!(
            s[1],
            "Scored as the original code, GarmNet-B's classif.+local. error is 59.0 % against \
             the paper's 32.0 %; scored by Pascal VOC it is 31.0 %. The scoring moves ours \
             from 1.0 points below the paper's to 27.0 points above; those 27.0 points are the \
             model's or the data's."
        );
        // GarmNet-B (A.D.) logs no original protocol.
        assert_eq!(
            s[2],
            "Scored by Pascal VOC, GarmNet-B (A.D.)'s classif.+local. error is 20.0 % against \
             the paper's 17.8 %; its logs predate the original protocol's metrics, so how much \
             of that gap is the scoring is not known."
        );
        // GarmNet mAP: VOC 40.2, original 37.8 = the paper's 37.8.
        assert_eq!(
            s[3],
            "Scored as the original code, GarmNet's landmark mAP is 37.8 % against the \
             paper's 37.8 %; scored by Pascal VOC (11-point) it is 40.2 %. The scoring \
             explains the whole gap of 2.4 points between ours scored by Pascal VOC and the \
             paper's."
        );
        // GarmNet-B mAP: VOC 35.0 (0.5 above 34.5), original 36.0 (1.5 above): no closer.
        assert_eq!(
            s[5],
            "Scored as the original code, GarmNet-B's landmark mAP is 36.0 % against the \
             paper's 34.5 %; scored by Pascal VOC (11-point) it is 35.0 %. The scoring does not \
             explain the gap: scored as the original code ours is 1.5 points above the \
             paper's, no closer than the 0.5 points of Pascal VOC, so the gap is the model's or \
             the data's."
        );
        assert!(s[6].starts_with(
            "Scored by Pascal VOC (11-point), GarmNet-B (A.D.)'s landmark mAP is 36.0 %"
        ));
        let md = c.markdown();
        assert!(md.contains(&format!("- {}\n", s[0])), "{md}");
        // Only runs that ran get a sentence.
        let base_only: Vec<RunSummary> = runs_with_original()
            .into_iter()
            .filter(|r| r.ablation == Ablation::Base)
            .collect();
        assert_eq!(claims(&base_only).gap_sentences().len(), 2);
    }

    #[test]
    fn paper_change_of_the_spatial_constraint_is_minus_2_1_points() {
        // 35.7 - 37.8 = -2.1 points.
        assert!((paper_sc_map_change() + 0.021).abs() < 1e-12);
    }
}
