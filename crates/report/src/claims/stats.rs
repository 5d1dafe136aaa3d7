//! The statistics of the verdicts: estimates over seeds, their standard errors (seed
//! spread and the binomial error of a rate on a fixed validation set), and the verdict
//! rules.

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
