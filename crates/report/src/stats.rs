//! Mean and spread of one number over the seeds of an ablation, and the fixed number formats
//! every table uses (so that the same logs always give the same bytes).

/// Mean and sample standard deviation of a value over `n` runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// Arithmetic mean.
    pub mean: f64,
    /// Sample standard deviation (divisor `n - 1`); `None` when `n < 2`.
    pub std: Option<f64>,
    /// Number of runs the value comes from (at least 1).
    pub n: usize,
}

impl Spread {
    /// The spread of `values`, summed in the order given; `None` when `values` is empty.
    pub fn of(values: &[f64]) -> Option<Spread> {
        let n = values.len();
        if n == 0 {
            return None;
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let std = (n >= 2).then(|| {
            let ss: f64 = values.iter().map(|v| (v - mean) * (v - mean)).sum();
            (ss / (n - 1) as f64).sqrt()
        });
        Some(Spread { mean, std, n })
    }

    /// The same spread with mean and deviation multiplied by `factor` (e.g. 100 for percent).
    pub fn scaled(self, factor: f64) -> Spread {
        Spread {
            mean: self.mean * factor,
            std: self.std.map(|s| s * factor),
            n: self.n,
        }
    }
}

/// A number with one decimal, `-0.0` printed as `0.0`.
pub fn fixed1(v: f64) -> String {
    let s = format!("{v:.1}");
    if s == "-0.0" { "0.0".to_owned() } else { s }
}

/// A fraction in `[0, 1]` as a percentage with one decimal (`0.5667` -> `56.7`).
pub fn pct1(fraction: f64) -> String {
    fixed1(100.0 * fraction)
}

/// A spread of fractions as the percentage cell of a table: `56.7` for one run,
/// `56.7 ± 2.1` for several, `-` for none.
pub fn spread_cell(spread: Option<Spread>) -> String {
    match spread.map(|s| s.scaled(100.0)) {
        None => "-".to_owned(),
        Some(Spread {
            mean, std: None, ..
        }) => fixed1(mean),
        Some(Spread {
            mean,
            std: Some(std),
            ..
        }) => format!("{} ± {}", fixed1(mean), fixed1(std)),
    }
}

/// A spread of a per-image count: `0.12` for one run, `0.12 ± 0.03` for several, `-` for none.
pub fn count_cell(spread: Option<Spread>) -> String {
    let two = |v: f64| {
        let s = format!("{v:.2}");
        if s == "-0.00" { "0.00".to_owned() } else { s }
    };
    match spread {
        None => "-".to_owned(),
        Some(Spread {
            mean, std: None, ..
        }) => two(mean),
        Some(Spread {
            mean,
            std: Some(std),
            ..
        }) => format!("{} ± {}", two(mean), two(std)),
    }
}

/// Rounds to `decimals` decimals, for the CSV files (whose text then never depends on the
/// last bits of a float).
pub fn round_to(v: f64, decimals: i32) -> f64 {
    let scale = 10f64.powi(decimals);
    let r = (v * scale).round() / scale;
    if r == 0.0 { 0.0 } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_of_three_values() {
        // values 0.1, 0.2, 0.6: mean 0.9 / 3 = 0.3; squared deviations 0.04 + 0.01 + 0.09 =
        // 0.14; sample variance 0.14 / 2 = 0.07; std sqrt(0.07) = 0.264575...
        let s = Spread::of(&[0.1, 0.2, 0.6]).unwrap();
        assert!((s.mean - 0.3).abs() < 1e-12);
        assert!((s.std.unwrap() - 0.07_f64.sqrt()).abs() < 1e-12);
        assert_eq!(s.n, 3);
        assert_eq!(spread_cell(Some(s)), "30.0 ± 26.5");
    }

    #[test]
    fn one_value_has_no_std_and_none_is_a_dash() {
        let s = Spread::of(&[0.567]).unwrap();
        assert_eq!(s.std, None);
        assert_eq!(spread_cell(Some(s)), "56.7");
        assert_eq!(Spread::of(&[]), None);
        assert_eq!(spread_cell(None), "-");
    }

    #[test]
    fn formats_are_fixed() {
        assert_eq!(fixed1(-0.04), "0.0");
        assert_eq!(pct1(0.178), "17.8");
        assert_eq!(pct1(1.0), "100.0");
        assert_eq!(round_to(56.666_666, 3), 56.667);
        assert_eq!(round_to(-0.000_1, 3).to_string(), "0");
    }
}
