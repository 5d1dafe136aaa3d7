//! Class balancing by repetition: per-class repeat factors, computed from a class
//! histogram (`auto`, `sqrt`) or parsed from `pants=1,polo=2,...`.

use garm_taxonomy::N_GARMENTS;

/// The repeat factors of the original GarmNet code, in class-id order
/// (`pants, polo, hoody, tshirt, tshirt-long, polo-long, towel, skirt, bluse`).
pub const ORIGINAL_FACTORS: [u32; N_GARMENTS] = garm_taxonomy::ORIGINAL_BALANCE_FACTORS;

/// The largest repeat factor accepted (explicit or `auto`): more copies of one
/// sample than this add no information and only fill the disk.
pub const MAX_FACTOR: u32 = 100;

/// Errors of [`parse_factors`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BalanceError {
    /// The text lists no factor at all.
    #[error("no repeat factors given (expected e.g. \"pants=1,polo=2\")")]
    Empty,
    /// An entry is not of the form `class=factor`.
    #[error("repeat factor entry \"{entry}\" is not of the form class=factor")]
    Malformed {
        /// The offending entry.
        entry: String,
    },
    /// The class name is not one of the bundle's garment classes.
    #[error("unknown garment class \"{name}\" in repeat factors (known: {known})")]
    UnknownClass {
        /// The unknown name.
        name: String,
        /// The known names, comma separated.
        known: String,
    },
    /// The factor is not a whole number >= 0.
    #[error("repeat factor \"{value}\" of class {class} is not a whole number >= 0")]
    BadFactor {
        /// The class.
        class: String,
        /// The text given as factor.
        value: String,
    },
    /// The factor is above [`MAX_FACTOR`].
    #[error("repeat factor {value} of class {class} is too large (allowed 0..={max})")]
    TooLarge {
        /// The class.
        class: String,
        /// The factor given.
        value: u64,
        /// [`MAX_FACTOR`].
        max: u32,
    },
    /// A class is listed twice.
    #[error("garment class {class} is listed twice in repeat factors")]
    Duplicate {
        /// The class.
        class: String,
    },
}

/// Repeat factors that make the classes as even as whole repeats allow: class `c`
/// with `n_c > 0` samples gets `max(1, round(n_max / n_c))`, the whole number that
/// brings `f * n_c` closest to the largest class count `n_max` (ties round half
/// up). A class with no sample gets 1 (repeating nothing changes nothing, and 1 is
/// the neutral factor for explicit lists too). `counts` is in class-id order.
pub fn auto_factors(counts: &[usize]) -> Vec<u32> {
    rounded_factors(counts, std::convert::identity)
}

/// Repeat factors that even the classes out halfway, on a log scale: class `c` with
/// `n_c > 0` samples gets `max(1, round(sqrt(n_max / n_c)))`, so its share of the
/// training set moves from `n_c / n_max` of the largest class's to about the square root
/// of that (a class 8 times rarer than the largest is repeated 3 times, not 8). A class
/// with no sample gets 1, as in [`auto_factors`]. `counts` is in class-id order.
pub fn sqrt_factors(counts: &[usize]) -> Vec<u32> {
    rounded_factors(counts, f64::sqrt)
}

/// `max(1, round(shape(n_max / n_c)))` per class, 1 for an empty class.
fn rounded_factors(counts: &[usize], shape: impl Fn(f64) -> f64) -> Vec<u32> {
    let max = counts.iter().copied().max().unwrap_or(0);
    counts
        .iter()
        .map(|&n| {
            if n == 0 {
                1
            } else {
                (shape(max as f64 / n as f64).round() as u32).max(1)
            }
        })
        .collect()
}

/// Parses `class=factor` entries separated by commas (spaces allowed), e.g.
/// `pants=1,polo=2,hoody=5`, into `(class, factor)` pairs in the order given; which
/// classes exist is the bundle's to say ([`resolve_factors`]). A factor of 0 drops
/// the class from the augmented set; factors above [`MAX_FACTOR`] are refused.
pub fn parse_factors(s: &str) -> Result<Vec<(String, u32)>, BalanceError> {
    let mut factors: Vec<(String, u32)> = Vec::new();
    for entry in s.split(',').map(str::trim).filter(|e| !e.is_empty()) {
        let Some((name, value)) = entry.split_once('=') else {
            return Err(BalanceError::Malformed {
                entry: entry.to_string(),
            });
        };
        let (name, value) = (name.trim(), value.trim());
        if factors.iter().any(|(n, _)| n == name) {
            return Err(BalanceError::Duplicate {
                class: name.to_string(),
            });
        }
        let factor: u64 = value.parse().map_err(|_| BalanceError::BadFactor {
            class: name.to_string(),
            value: value.to_string(),
        })?;
        if factor > u64::from(MAX_FACTOR) {
            return Err(BalanceError::TooLarge {
                class: name.to_string(),
                value: factor,
                max: MAX_FACTOR,
            });
        }
        factors.push((name.to_string(), factor as u32));
    }
    if factors.is_empty() {
        return Err(BalanceError::Empty);
    }
    Ok(factors)
}

/// The factor of every class of `classes` (the bundle's garment names, in id order):
/// the one `named` gives it, else 1; a name in `named` that is not a class is an error.
pub fn resolve_factors(
    named: &[(String, u32)],
    classes: &[&str],
) -> Result<Vec<u32>, BalanceError> {
    let mut factors = vec![1u32; classes.len()];
    for (name, factor) in named {
        let Some(id) = classes.iter().position(|c| c == name) else {
            return Err(BalanceError::UnknownClass {
                name: name.clone(),
                known: classes.join(", "),
            });
        };
        factors[id] = *factor;
    }
    Ok(factors)
}

/// Class counts after repeating each class `factors[c]` times.
pub fn balanced_counts(counts: &[usize], factors: &[u32]) -> Vec<usize> {
    counts
        .iter()
        .zip(factors)
        .map(|(&n, &f)| n * f as usize)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_factors_match_a_hand_computation() {
        // Largest class 200 (pants). 200/100 = 2; 200/40 = 5; 200/70 = 2.857 -> 3;
        // 200/65 = 3.08 -> 3; 200/45 = 4.44 -> 4; 200/33 = 6.06 -> 6;
        // 200/23 = 8.70 -> 9; 200/0 -> 1 (empty class); 200/180 = 1.11 -> 1.
        let counts = [200, 100, 40, 70, 65, 45, 33, 23, 0];
        assert_eq!(auto_factors(&counts), [1, 2, 5, 3, 3, 4, 6, 9, 1]);
        let counts = [10, 180, 200, 199, 101, 99, 150, 60, 201];
        // 201/10 = 20.1 -> 20; 201/180 = 1.12 -> 1; 201/101 = 1.99 -> 2;
        // 201/99 = 2.03 -> 2; 201/150 = 1.34 -> 1; 201/60 = 3.35 -> 3.
        assert_eq!(auto_factors(&counts), [20, 1, 1, 1, 2, 2, 1, 3, 1]);
        assert_eq!(auto_factors(&[0; 9]), [1; 9]);
        assert_eq!(auto_factors(&[]), Vec::<u32>::new());
    }

    #[test]
    fn sqrt_factors_match_a_hand_computation() {
        // The quick reproduction's training split (pants 1014 the largest):
        // polo sqrt(1014/508) = sqrt(1.996) = 1.41 -> 1; hoody sqrt(1014/204) = sqrt(4.97)
        // = 2.23 -> 2; tshirt sqrt(1014/338) = sqrt(3) = 1.73 -> 2; towel sqrt(1014/169) =
        // sqrt(6) = 2.45 -> 2; skirt and bluse sqrt(1014/127) = sqrt(7.98) = 2.83 -> 3.
        let counts = [1014, 508, 204, 338, 339, 204, 169, 127, 127];
        assert_eq!(sqrt_factors(&counts), [1, 1, 2, 2, 2, 2, 2, 3, 3]);
        // sqrt(100/4) = sqrt(25) = 5 exactly; sqrt(100/44) = 1.508 -> 2 (the
        // rounding point 1.5 is at 100/2.25 = 44.4); sqrt(100/45) = 1.49 -> 1; empty -> 1.
        assert_eq!(sqrt_factors(&[100, 4, 44, 45, 0]), [1, 5, 2, 1, 1]);
        // Never more than auto's: sqrt(r) <= r for r >= 1.
        let auto = auto_factors(&counts);
        assert!(sqrt_factors(&counts).iter().zip(&auto).all(|(s, a)| s <= a));
        assert_eq!(sqrt_factors(&[]), Vec::<u32>::new());
    }

    #[test]
    fn auto_factors_even_out_the_counts() {
        let counts = [200, 100, 40, 70, 65, 45, 33, 23, 7];
        let after = balanced_counts(&counts, &auto_factors(&counts));
        // Every class ends within half a repeat of the largest one: |f n - max| <= n/2.
        for c in 0..9 {
            assert!((after[c] as i64 - 200).unsigned_abs() as usize <= counts[c].div_ceil(2));
        }
    }

    /// `text` parsed and resolved against CTU's classes.
    fn ctu_factors(text: &str) -> Result<Vec<u32>, BalanceError> {
        resolve_factors(&parse_factors(text)?, &garm_taxonomy::GARMENT_NAMES)
    }

    #[test]
    fn explicit_factors_parse() {
        assert_eq!(
            ctu_factors(
                "pants=1,polo=2,hoody=5,tshirt=3,tshirt-long=3,polo-long=5,towel=6,skirt=8,bluse=8"
            )
            .unwrap(),
            ORIGINAL_FACTORS
        );
        // Missing classes default to 1, spaces are allowed, 0 drops a class.
        assert_eq!(
            ctu_factors(" skirt = 4 , towel=0 ").unwrap(),
            [1, 1, 1, 1, 1, 1, 0, 4, 1]
        );
        // Another taxonomy's classes are its own.
        let named = parse_factors("shorts=3").unwrap();
        assert_eq!(
            resolve_factors(&named, &["towel", "shorts"]).unwrap(),
            [1, 3]
        );
    }

    #[test]
    fn bad_factor_lists_are_rejected_with_the_culprit_named() {
        let e = ctu_factors("pants=1,blouse=2").unwrap_err();
        assert!(matches!(&e, BalanceError::UnknownClass { name, .. } if name == "blouse"));
        assert!(e.to_string().contains("\"blouse\""));
        let e = resolve_factors(&parse_factors("pants=2").unwrap(), &["towel", "shorts"]);
        assert_eq!(
            e.unwrap_err().to_string(),
            "unknown garment class \"pants\" in repeat factors (known: towel, shorts)"
        );
        assert!(matches!(
            parse_factors("pants"),
            Err(BalanceError::Malformed { .. })
        ));
        assert!(matches!(
            parse_factors("pants=-1"),
            Err(BalanceError::BadFactor { .. })
        ));
        assert!(matches!(
            parse_factors("pants=1.5"),
            Err(BalanceError::BadFactor { .. })
        ));
        assert!(matches!(
            parse_factors("polo=1,polo=2"),
            Err(BalanceError::Duplicate { .. })
        ));
        assert_eq!(parse_factors(" , "), Err(BalanceError::Empty));
    }

    #[test]
    fn factors_above_the_maximum_are_refused_with_the_range() {
        assert_eq!(ctu_factors("pants=100").unwrap()[0], MAX_FACTOR);
        let e = parse_factors("pants=1000000").unwrap_err();
        assert_eq!(
            e.to_string(),
            "repeat factor 1000000 of class pants is too large (allowed 0..=100)"
        );
    }
}
