//! One test of a claim: a comparison of two models (or one model against a threshold)
//! on one measure, and its verdict.

use super::*;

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
