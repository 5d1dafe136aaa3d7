//! `garm-data split`: a seeded train/validation split of a bundle's samples.
//!
//! The split is a pure function of the *set* of (id, class) pairs and the seed:
//! ids are sorted before shuffling with `ChaCha8Rng::seed_from_u64(seed)`, so the
//! order in which samples were found on disk does not matter.
//!
//! * Plain: shuffle all ids, the first `val` become validation samples (the paper
//!   takes 300 random validation images).
//! * Stratified: each class gets a share of `val` proportional to its size
//!   (largest remainders, ties to the lower class id), at least one sample for
//!   every class with two or more samples, and never all of a class's samples
//!   (as long as `val` leaves room for that); then each class's sorted ids are
//!   shuffled and its first share go to validation.

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use crate::bundle::{self, Bundle};
use crate::error::DataError;
use crate::sample::Split;

/// Splits a bundle and writes `BUNDLE/split.parquet`; refuses to replace an
/// existing split without `force` and refuses augmented bundles (their split
/// comes from `augment`).
pub fn split_bundle(
    dir: &std::path::Path,
    val: usize,
    seed: u64,
    stratify: bool,
    force: bool,
) -> Result<BTreeMap<String, Split>, DataError> {
    let path = dir.join(bundle::SPLIT_FILE);
    if path.exists() && !force {
        return Err(DataError::OutputExists { path });
    }
    let b = Bundle::open(dir)?;
    if b.is_augmented() {
        return Err(DataError::InvalidParameter {
            what: "bundle",
            reason: format!(
                "{} is augmented and carries the split it was made with",
                dir.display()
            ),
        });
    }
    let items: Vec<(String, usize)> = b
        .samples
        .iter()
        .map(|s| (s.id.clone(), s.garment_id))
        .collect();
    let map = split_ids(&items, val, seed, stratify)?;
    bundle::write_split(&path, &map)?;
    Ok(map)
}

/// Splits `(id, garment_id)` pairs into `val` validation samples and the rest.
///
/// Errors if `val >= ids.len()` (no training sample would remain), if ids repeat,
/// or if `stratify` is asked with fewer validation samples than classes having
/// at least two samples.
pub fn split_ids(
    items: &[(String, usize)],
    val: usize,
    seed: u64,
    stratify: bool,
) -> Result<BTreeMap<String, Split>, DataError> {
    let mut sorted: Vec<(&str, usize)> = items.iter().map(|(id, c)| (id.as_str(), *c)).collect();
    sorted.sort();
    if let Some(w) = sorted.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(DataError::BadSplit {
            samples: items.len(),
            reason: format!("id {} appears twice", w[0].0),
        });
    }
    if val >= sorted.len() {
        return Err(DataError::BadSplit {
            samples: sorted.len(),
            reason: format!("--val {val} leaves no training sample"),
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out: BTreeMap<String, Split> = sorted
        .iter()
        .map(|(id, _)| (id.to_string(), Split::Train))
        .collect();
    if !stratify {
        let mut ids: Vec<&str> = sorted.iter().map(|(id, _)| *id).collect();
        ids.shuffle(&mut rng);
        for id in &ids[..val] {
            out.insert(id.to_string(), Split::Val);
        }
        return Ok(out);
    }
    let mut by_class: BTreeMap<usize, Vec<&str>> = BTreeMap::new();
    for (id, c) in &sorted {
        by_class.entry(*c).or_default().push(id);
    }
    let sizes: Vec<(usize, usize)> = by_class.iter().map(|(c, ids)| (*c, ids.len())).collect();
    let quotas = stratified_quotas(&sizes, val).map_err(|reason| DataError::BadSplit {
        samples: sorted.len(),
        reason,
    })?;
    for ((_, ids), quota) in by_class.iter_mut().zip(quotas) {
        ids.shuffle(&mut rng);
        for id in &ids[..quota] {
            out.insert(id.to_string(), Split::Val);
        }
    }
    Ok(out)
}

/// Validation quota per class for a stratified split: `sizes` are `(class, n)`
/// pairs in class order, the result is one quota per pair, summing to `val`.
pub fn stratified_quotas(sizes: &[(usize, usize)], val: usize) -> Result<Vec<usize>, String> {
    let total: usize = sizes.iter().map(|(_, n)| n).sum();
    let min: Vec<usize> = sizes.iter().map(|&(_, n)| usize::from(n >= 2)).collect();
    let need: usize = min.iter().sum();
    if val < need {
        return Err(format!(
            "--stratify needs --val >= {need} (one per class with at least 2 samples), got {val}"
        ));
    }
    // Keep one training sample per class if val allows it.
    let keep_one: usize = sizes.iter().map(|&(_, n)| n.saturating_sub(1)).sum();
    let cap: Vec<usize> = sizes
        .iter()
        .map(|&(_, n)| {
            if val <= keep_one {
                n.saturating_sub(1)
            } else {
                n
            }
        })
        .collect();
    let ideal: Vec<f64> = sizes
        .iter()
        .map(|&(_, n)| val as f64 * n as f64 / total as f64)
        .collect();
    let mut quota: Vec<usize> = ideal
        .iter()
        .zip(&min)
        .zip(&cap)
        .map(|((&x, &lo), &hi)| (x.floor() as usize).clamp(lo, hi.max(lo)))
        .collect();
    let order_by = |key: &dyn Fn(usize) -> f64| -> Vec<usize> {
        let mut idx: Vec<usize> = (0..sizes.len()).collect();
        // Larger key first; ties to the lower class (stable sort on class order).
        idx.sort_by(|&a, &b| key(b).total_cmp(&key(a)));
        idx
    };
    loop {
        let sum: usize = quota.iter().sum();
        if sum == val {
            return Ok(quota);
        }
        let progressed = if sum < val {
            // Add to the classes furthest below their ideal share.
            order_by(&|i| ideal[i] - quota[i] as f64)
                .into_iter()
                .find(|&i| quota[i] < cap[i])
                .map(|i| quota[i] += 1)
                .is_some()
        } else {
            // Take from the classes furthest above their ideal share.
            order_by(&|i| quota[i] as f64 - ideal[i])
                .into_iter()
                .find(|&i| quota[i] > min[i])
                .map(|i| quota[i] -= 1)
                .is_some()
        };
        if !progressed {
            return Err(format!("cannot allocate {val} validation samples"));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn items(counts: &[usize]) -> Vec<(String, usize)> {
        let mut out = Vec::new();
        for (c, &n) in counts.iter().enumerate() {
            for i in 0..n {
                out.push((format!("s{c}-{i:03}"), c));
            }
        }
        out
    }

    fn val_ids(split: &BTreeMap<String, Split>) -> Vec<&str> {
        split
            .iter()
            .filter(|(_, s)| **s == Split::Val)
            .map(|(id, _)| id.as_str())
            .collect()
    }

    #[test]
    fn plain_split_has_the_asked_sizes_and_covers_every_id_once() {
        let all = items(&[40, 30, 30]);
        let split = split_ids(&all, 25, 7, false).unwrap();
        assert_eq!(split.len(), 100);
        assert_eq!(val_ids(&split).len(), 25);
        assert_eq!(split.values().filter(|s| **s == Split::Train).count(), 75);
        for (id, _) in &all {
            assert!(split.contains_key(id));
        }
    }

    #[test]
    fn split_ignores_input_order_and_depends_on_the_seed() {
        let all = items(&[40, 30, 30]);
        let mut reversed = all.clone();
        reversed.reverse();
        reversed.swap(3, 50);
        for stratify in [false, true] {
            let a = split_ids(&all, 20, 1, stratify).unwrap();
            assert_eq!(a, split_ids(&reversed, 20, 1, stratify).unwrap());
            assert_ne!(a, split_ids(&all, 20, 2, stratify).unwrap());
        }
    }

    #[test]
    fn stratified_quotas_match_a_hand_computation() {
        // sizes 50, 30, 15, 4, 1 (total 100), val 10: ideal 5, 3, 1.5, 0.4, 0.1;
        // floors 5, 3, 1, 0, 0; class 3 has >= 2 samples so it gets at least 1:
        // 5, 3, 1, 1, 0 = 10. Class 4 (one sample) never loses its only sample.
        let sizes = [(0, 50), (1, 30), (2, 15), (3, 4), (4, 1)];
        assert_eq!(stratified_quotas(&sizes, 10).unwrap(), vec![5, 3, 1, 1, 0]);
        // val 12: ideal 6, 3.6, 1.8, 0.48, 0.12; floors 6, 3, 1, 0 -> min 1, 0 = 11;
        // one more to the largest remainder below the ideal: class 2 (1.8 - 1 = 0.8).
        assert_eq!(stratified_quotas(&sizes, 12).unwrap(), vec![6, 3, 2, 1, 0]);
        // val 2 with three classes of >= 2 samples is impossible.
        assert!(stratified_quotas(&[(0, 5), (1, 5), (2, 5)], 2).is_err());
    }

    #[test]
    fn stratification_keeps_every_class_with_two_samples_in_val_and_proportions() {
        let all = items(&[200, 100, 50, 20, 10, 5, 3, 2, 1]);
        let split = split_ids(&all, 39, 0, true).unwrap();
        let mut per_class = [0usize; 9];
        for id in val_ids(&split) {
            let c: usize = id[1..2].parse().unwrap();
            per_class[c] += 1;
        }
        // 391 samples, val 39: ideal 39 * n / 391 = 19.949, 9.974, 4.987, 1.995, 0.997,
        // 0.499, 0.299, 0.199, 0.0997; floors 19, 9, 4, 1 and the minimum of 1 for the
        // classes 4..=7 give 37; the two missing go to the largest shortfalls, class 3
        // (0.995) then class 2 (0.987). Class 8 keeps its single sample for training.
        assert_eq!(per_class, [19, 9, 5, 2, 1, 1, 1, 1, 0]);
    }

    #[test]
    fn impossible_requests_are_errors() {
        let all = items(&[3, 2]);
        let err = split_ids(&all, 5, 0, false).unwrap_err().to_string();
        assert!(err.contains("--val 5 leaves no training sample"), "{err}");
        let mut dup = all.clone();
        dup.push(("s0-000".into(), 1));
        assert!(split_ids(&dup, 1, 0, false).is_err());
        assert!(split_ids(&all, 1, 0, true).is_err());
        assert_eq!(val_ids(&split_ids(&all, 0, 0, false).unwrap()).len(), 0);
    }
}
