//! The paper's conclusions judged against our runs (`claims.md`, `claims.csv`, the "Claims"
//! section of the index): each claim with the paper's numbers, ours as mean ± sd over seeds,
//! and a verdict by the rule of [`CLAIMS_RULE`], computed by the pure functions below.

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

/// A number a claim is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measure {
    /// Classification error (a rate: binomial term applies).
    ClassificationError,
    /// Classification + localization error (a rate).
    ClsLocError,
    /// Landmark mAP, 11-point (no binomial term).
    Map11pt,
    /// Duplicate landmarks per image (no binomial term).
    DuplicatesPerImage,
}

impl Measure {
    /// The logged value, if the message has it.
    pub fn value(self, m: &ValMetrics) -> Option<f64> {
        match self {
            Self::ClassificationError => Some(m.classification_error),
            Self::ClsLocError => Some(m.cls_loc_error),
            Self::Map11pt => Some(m.map_11pt),
            Self::DuplicatesPerImage => m.duplicates_per_image,
        }
    }

    /// Whether the binomial standard error of a fixed validation set applies.
    pub fn is_rate(self) -> bool {
        matches!(self, Self::ClassificationError | Self::ClsLocError)
    }

    /// The column name in `claims.csv` (the `ValMetrics` field).
    pub fn id(self) -> &'static str {
        match self {
            Self::ClassificationError => "classification_error",
            Self::ClsLocError => "cls_loc_error",
            Self::Map11pt => "map_11pt",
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
/// not log the measure (`duplicates_per_image` is absent from logs that predate it).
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
    /// [`combine`] of the tests' verdicts.
    pub verdict: Verdict,
}

/// Every claim, in order a to d.
#[derive(Debug, Clone, PartialEq)]
pub struct Claims {
    /// The claims.
    pub claims: Vec<Claim>,
}

fn claim(id: &'static str, statement: &'static str, paper: String, tests: Vec<Test>) -> Claim {
    let verdict = combine(&tests.iter().map(|t| t.verdict).collect::<Vec<_>>());
    Claim {
        id,
        statement,
        paper,
        tests,
        verdict,
    }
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
                vec![test(Lower(Bridge, Base), ClsLocError)],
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
paper's era.";

impl Claims {
    /// The claim table: claim, the paper, ours, verdict.
    pub fn text_table(&self) -> TextTable {
        TextTable {
            header: [
                "claim",
                "the paper (paraphrased, its numbers)",
                "ours (mean ± sd over seeds) and the test",
                "verdict",
            ]
            .map(String::from)
            .to_vec(),
            align: vec![Align::Left; 4],
            rows: self
                .claims
                .iter()
                .map(|c| {
                    let ours = if c.tests.is_empty() {
                        "no runs".to_owned()
                    } else if c.tests.len() == 1 {
                        c.tests[0].describe()
                    } else {
                        c.tests
                            .iter()
                            .map(|t| format!("{}: {}", t.describe(), t.verdict.as_str()))
                            .collect::<Vec<_>>()
                            .join("; ")
                    };
                    vec![
                        format!("({}) {}", c.id, c.statement),
                        c.paper.clone(),
                        ours,
                        format!("**{}**", c.verdict.as_str()),
                    ]
                })
                .collect(),
        }
    }

    /// `claims.md`: a title, the table and the rule.
    pub fn markdown(&self) -> String {
        format!(
            "# Claims of the paper, tested against our runs\n\n{}\n{}\n",
            self.text_table().to_markdown(),
            CLAIMS_RULE
        )
    }

    /// One row per test: `claim`, `test`, `measure`, `unit`, then `a`, `a_mean`, `a_sd`,
    /// `a_runs`, `b`, `b_mean`, `b_sd`, `b_runs` (ablation ids; `b_*` empty for a threshold),
    /// `difference` (`a - b`, or `a - threshold`), `reference` (what the difference is
    /// compared with: 0, or the paper's change), `sigma`, `test_verdict`, `claim_verdict`;
    /// values in `unit` (percent or per image), rounded to 3 decimals.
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
                str_col("claim_verdict", &|c, _| Some(c.verdict.as_str().to_owned())),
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
        assert_eq!(c.claims[2].tests.len(), 3);
        assert!(
            c.claims[2]
                .tests
                .iter()
                .all(|t| t.verdict == Verdict::Holds)
        );
        // (d) ad 0.01 with sd 0 over 2 runs: σ = sqrt(0.0099/300) = 0.005745, mean + 2σ =
        //   0.0215 > 0.02 -> within noise; the others are 0 -> hold. Combined: within noise.
        let d: Vec<Verdict> = c.claims[3].tests.iter().map(|t| t.verdict).collect();
        use Verdict::*;
        assert_eq!(d, [Holds, Holds, Holds, WithinNoise]);
        assert_eq!(c.claims[3].verdict, WithinNoise);

        let text = c.text_table();
        assert_eq!(text.rows[0][3], "**holds**");
        assert!(
            text.rows[0][2].starts_with(
                "GarmNet-B 31.0 ± 1.4 % (2 runs) vs GarmNet 52.0 ± 2.8 % (2 runs): \
                 difference -21.0 points, 2σ 9.0"
            ),
            "{}",
            text.rows[0][2]
        );
        let csv = String::from_utf8(c.csv().unwrap()).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        // Header + 1 + 2 + 3 + 4 tests.
        assert_eq!(lines.len(), 11);
        assert_eq!(
            lines[0],
            "claim,test,measure,unit,a,a_mean,a_sd,a_runs,b,b_mean,b_sd,b_runs,difference,\
             reference,sigma,test_verdict,claim_verdict"
        );
        // Duplicates in per-image units; reference 0; sigma 0.1.
        assert!(
            lines[3].starts_with("b,GarmNet (S.C.) < GarmNet,duplicates_per_image,per image,sc,0.100,0.000,2,base,1.100,0.141,2,-1.000,0.000,0.100,holds,holds"),
            "{}",
            lines[3]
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

    #[test]
    fn paper_change_of_the_spatial_constraint_is_minus_2_1_points() {
        // 35.7 - 37.8 = -2.1 points.
        assert!((paper_sc_map_change() + 0.021).abs() < 1e-12);
    }
}
