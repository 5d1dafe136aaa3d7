//! The tick marks of every numeric plot axis: "nice" steps of 1, 2 or 5 x 10^k, each tick
//! labelled with exactly as many decimals as the step needs, so that the labels are distinct
//! and each one is its tick's true value (no rounded labels such as "0, 0, 1, 2, 2").
//! [`Ticks::axis`] makes a plotters axis that draws and labels exactly these ticks.

use std::ops::Range;

use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;

/// The mantissas of the steps, smallest first.
const MANTISSAS: [i64; 3] = [1, 2, 5];

/// The most decimals a step may have (the smallest step is `10^-MAX_DECIMALS`).
pub const MAX_DECIMALS: i32 = 12;

/// Ticks `index * mantissa * 10^exponent` for `index` in `first..=last`: evenly spaced,
/// covering an axis range, each printed with [`Ticks::decimals`] decimals.
#[derive(Debug, Clone, PartialEq)]
pub struct Ticks {
    mantissa: i64,
    exponent: i32,
    first: i64,
    last: i64,
}

impl Ticks {
    /// At most `max_ticks` (at least 2) ticks whose first is at or below `lo` and whose last
    /// is at or above `hi`, with the smallest step of 1, 2 or 5 x 10^k that allows it (and
    /// at least `10^-MAX_DECIMALS`). A range of (almost) no width is widened around its
    /// value; non-finite bounds count as 0 and 1, bounds beyond ±10^15 as ±10^15.
    pub fn covering(lo: f64, hi: f64, max_ticks: usize) -> Ticks {
        Self::search(lo, hi, max_ticks, -MAX_DECIMALS)
    }

    /// [`Ticks::covering`] for an axis of whole numbers (steps, epochs, image counts): the
    /// step is at least 1, so every tick is a whole number printed without decimals.
    pub fn whole_covering(lo: f64, hi: f64, max_ticks: usize) -> Ticks {
        Self::search(lo, hi, max_ticks, 0)
    }

    fn search(lo: f64, hi: f64, max_ticks: usize, min_exponent: i32) -> Ticks {
        let max_ticks = max_ticks.max(2) as i64;
        // Far beyond any value the plots show; keeps every tick index within i64.
        const LIMIT: f64 = 1e15;
        let (mut lo, mut hi) = (
            if lo.is_finite() {
                lo.clamp(-LIMIT, LIMIT)
            } else {
                0.0
            },
            if hi.is_finite() {
                hi.clamp(-LIMIT, LIMIT)
            } else {
                1.0
            },
        );
        if lo > hi {
            std::mem::swap(&mut lo, &mut hi);
        }
        // A range narrower than a billionth of its magnitude (or empty: a constant series)
        // is widened by a tenth of its magnitude (or 1 at 0) on either side.
        let magnitude = lo.abs().max(hi.abs());
        if hi - lo <= magnitude * 1e-9 {
            let half = if magnitude > 0.0 {
                magnitude / 10.0
            } else {
                1.0
            };
            let mid = lo / 2.0 + hi / 2.0;
            lo = mid - half;
            hi = mid + half;
        }
        let raw = (hi - lo) / (max_ticks - 1) as f64;
        let mut exponent = (raw.log10().floor() as i32 - 1).max(min_exponent);
        loop {
            for mantissa in MANTISSAS {
                let mut t = Ticks {
                    mantissa,
                    exponent,
                    first: 0,
                    last: 0,
                };
                let step = t.step();
                // lo / step may round either way (0.3 / 0.1 = 2.9999999999999996): start
                // from it, then move to the last tick at or below lo, exactly.
                t.first = (lo / step).floor() as i64;
                while t.value_of(t.first + 1) <= lo {
                    t.first += 1;
                }
                while t.value_of(t.first) > lo {
                    t.first -= 1;
                }
                t.last = ((hi / step).ceil() as i64).max(t.first + 1);
                while t.last - 1 > t.first && t.value_of(t.last - 1) >= hi {
                    t.last -= 1;
                }
                while t.value_of(t.last) < hi {
                    t.last += 1;
                }
                if t.last - t.first < max_ticks {
                    return t;
                }
            }
            exponent += 1;
        }
    }

    /// The step between two ticks.
    pub fn step(&self) -> f64 {
        self.value_of(1)
    }

    /// Decimals of every label: those of the step (0 for steps of 1 and above).
    pub fn decimals(&self) -> usize {
        (-self.exponent).max(0) as usize
    }

    /// The value of tick `index`: `index * mantissa` times or divided by an exact power of
    /// ten, so it is the double nearest to the decimal its label prints.
    fn value_of(&self, index: i64) -> f64 {
        let units = (index * self.mantissa) as f64;
        if self.exponent >= 0 {
            units * 10f64.powi(self.exponent)
        } else {
            units / 10f64.powi(-self.exponent)
        }
    }

    /// The tick values, ascending.
    pub fn values(&self) -> Vec<f64> {
        (self.first..=self.last).map(|i| self.value_of(i)).collect()
    }

    /// The axis range from the first to the last tick.
    pub fn range(&self) -> Range<f64> {
        self.value_of(self.first)..self.value_of(self.last)
    }

    /// The label of a value on this axis: [`Ticks::decimals`] decimals, `-0` printed as `0`.
    pub fn label(&self, v: f64) -> String {
        let s = format!("{v:.*}", self.decimals());
        if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
            s[1..].to_owned()
        } else {
            s
        }
    }

    /// The label of every tick, ascending.
    pub fn labels(&self) -> Vec<String> {
        self.values().into_iter().map(|v| self.label(v)).collect()
    }

    /// A plotters axis over [`Ticks::range`] whose only key points are these ticks, each
    /// labelled [`Ticks::label`] (plotters' mesh labels an axis with its `format_ext`).
    pub fn axis(&self) -> TickedAxis {
        TickedAxis {
            ticks: self.clone(),
        }
    }
}

/// A linear `f64` axis whose key points and labels are those of a [`Ticks`].
#[derive(Debug, Clone, PartialEq)]
pub struct TickedAxis {
    ticks: Ticks,
}

impl TickedAxis {
    /// The ticks of the axis.
    pub fn ticks(&self) -> &Ticks {
        &self.ticks
    }
}

impl Ranged for TickedAxis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        RangedCoordf64::from(self.ticks.range()).map(value, limit)
    }

    /// The ticks as bold points (labelled, with mesh lines); none for a hint that allows
    /// light points (plotters asks for the light mesh lines with such a hint).
    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.values()
        }
    }

    fn range(&self) -> Range<f64> {
        self.ticks.range()
    }
}

impl ValueFormatter<f64> for TickedAxis {
    /// Without the ticks (plotters calls [`ValueFormatter::format_ext`]): shortest form.
    fn format(value: &f64) -> String {
        value.to_string()
    }

    fn format_ext(&self, value: &f64) -> String {
        self.ticks.label(*value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every property the plots rely on, for the ticks of `lo..hi`.
    fn check(t: &Ticks, lo: f64, hi: f64, max_ticks: usize) {
        let values = t.values();
        let labels = t.labels();
        assert!(values.len() >= 2 && values.len() <= max_ticks, "{labels:?}");
        // Distinct labels.
        let distinct: std::collections::BTreeSet<&String> = labels.iter().collect();
        assert_eq!(distinct.len(), labels.len(), "{lo}..{hi}: {labels:?}");
        // Each label is exactly its tick's value.
        for (v, l) in values.iter().zip(&labels) {
            assert_eq!(l.parse::<f64>().unwrap(), *v, "{lo}..{hi}: {l} vs {v}");
        }
        // The ticks cover the range.
        assert!(
            values[0] <= lo && *values.last().unwrap() >= hi,
            "{lo}..{hi}: {labels:?}"
        );
        assert_eq!(t.range(), values[0]..*values.last().unwrap());
        // Evenly spaced by a step of 1, 2 or 5 x 10^k.
        let step = t.step();
        let mantissa = step / 10f64.powf(step.log10().floor());
        assert!(
            [1.0, 2.0, 5.0].iter().any(|m| (mantissa - m).abs() < 1e-9),
            "step {step}"
        );
        for w in values.windows(2) {
            assert!(((w[1] - w[0]) - step).abs() <= step * 1e-9, "{labels:?}");
        }
    }

    #[test]
    fn zero_to_five_steps_by_half_with_one_decimal() {
        // 0..5 with at most 11 ticks: the raw step 5 / 10 = 0.5 is nice, so 0, 0.5, ..., 5.0
        // (the old axis printed these with no decimals: 0, 1, 1, 2, 2, ...).
        let t = Ticks::covering(0.0, 5.0, 11);
        check(&t, 0.0, 5.0, 11);
        assert_eq!(t.labels()[..4], ["0.0", "0.5", "1.0", "1.5"]);
        assert_eq!(t.labels().len(), 11);
        // With at most 6 ticks: step 1, 0..5.
        let t = Ticks::covering(0.0, 5.0, 6);
        assert_eq!(t.labels(), ["0", "1", "2", "3", "4", "5"]);
    }

    #[test]
    fn zero_to_seven_tenths() {
        // 0.7 / 10 = 0.07 -> step 0.1 (0.05 would need 15 ticks): 0.0 .. 0.7, eight ticks.
        let t = Ticks::covering(0.0, 0.7, 11);
        check(&t, 0.0, 0.7, 11);
        assert_eq!(
            t.labels(),
            ["0.0", "0.1", "0.2", "0.3", "0.4", "0.5", "0.6", "0.7"]
        );
        // 0.3 is 3 / 10, the double that "0.3" parses to (not 3 * 0.1 = 0.30000000000000004).
        assert_eq!(t.values()[3], 0.3);
    }

    #[test]
    fn zero_to_one_hundred_by_tens() {
        let t = Ticks::covering(0.0, 100.0, 11);
        check(&t, 0.0, 100.0, 11);
        assert_eq!(t.labels()[10], "100");
        assert_eq!(t.step(), 10.0);
        assert_eq!(t.range(), 0.0..100.0);
    }

    #[test]
    fn an_odd_top_is_covered_by_the_next_tick() {
        // 0..37.8 with at most 9 ticks: 37.8 / 8 = 4.725 -> step 5, ticks 0..40.
        let t = Ticks::covering(0.0, 37.8, 9);
        check(&t, 0.0, 37.8, 9);
        assert_eq!(t.range(), 0.0..40.0);
        assert_eq!(t.decimals(), 0);
        // Table 1's classification panel: 1.3 x 3.7 % = 4.81 -> step 0.5, 0.0 .. 5.0.
        let t = Ticks::covering(0.0, 4.81, 11);
        check(&t, 0.0, 4.81, 11);
        assert_eq!(t.range(), 0.0..5.0);
        assert_eq!(t.labels()[1], "0.5");
    }

    #[test]
    fn tiny_and_empty_ranges_get_distinct_labels() {
        for (lo, hi) in [
            (0.0, 0.003),
            (0.001, 0.0012),
            (1000.0, 1000.001),
            (0.37, 0.37),
            (0.0, 0.0),
            (-2.5, -2.5),
            (5.0, 1.0),
            (-0.7, 0.2),
            (f64::NAN, f64::INFINITY),
        ] {
            let t = Ticks::covering(lo, hi, 8);
            let (lo, hi) = (lo.min(hi), lo.max(hi));
            let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
            check(&t, lo, hi, 8);
        }
        // 0.001..0.0012 steps by 0.00005: five decimals.
        let t = Ticks::covering(0.001, 0.0012, 8);
        assert_eq!(t.labels()[0], "0.00100");
        // Negative ticks print no "-0".
        let t = Ticks::covering(-0.7, 0.2, 11);
        assert!(t.labels().contains(&"0.0".to_owned()), "{:?}", t.labels());
        assert_eq!(t.label(-0.0001), "0.0");
    }

    #[test]
    fn the_axis_labels_and_draws_exactly_the_ticks() {
        let t = Ticks::covering(0.0, 4.81, 11);
        let axis = t.axis();
        assert_eq!(axis.range(), 0.0..5.0);
        // Bold key points (whatever their number asked) are the ticks; light ones none.
        assert_eq!(
            axis.key_points(plotters::coord::ranged1d::BoldPoints(3)),
            t.values()
        );
        assert_eq!(
            axis.key_points(plotters::coord::ranged1d::LightPoints::new(3, 30)),
            Vec::<f64>::new()
        );
        let labels: Vec<String> = t.values().iter().map(|v| axis.format_ext(v)).collect();
        assert_eq!(labels, t.labels());
        assert_eq!(labels[..3], ["0.0", "0.5", "1.0"]);
        // Linear: the middle of the range maps to the middle of the pixels.
        assert_eq!(axis.map(&2.5, (0, 100)), 50);
    }

    #[test]
    fn whole_number_axes_never_step_below_one() {
        // Epochs 1..3 with up to 20 ticks: step 1, not 0.1.
        let t = Ticks::whole_covering(1.0, 3.0, 20);
        check(&t, 1.0, 3.0, 20);
        assert_eq!(t.labels(), ["1", "2", "3"]);
        // Global steps 0..11: 11 / 9 = 1.2 -> step 2, 0..12.
        let t = Ticks::whole_covering(0.0, 11.0, 10);
        check(&t, 0.0, 11.0, 10);
        assert_eq!(t.labels(), ["0", "2", "4", "6", "8", "10", "12"]);
        // 0..1.15 (a histogram whose largest count is 1, times 1.15): step 1, 0..2.
        let t = Ticks::whole_covering(0.0, 1.15, 10);
        check(&t, 0.0, 1.15, 10);
        assert_eq!(t.labels(), ["0", "1", "2"]);
        let t = Ticks::whole_covering(0.0, 34_500.0, 10);
        check(&t, 0.0, 34_500.0, 10);
        assert_eq!(t.step(), 5000.0);
    }
}
