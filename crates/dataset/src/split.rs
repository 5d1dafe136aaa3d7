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
//! * Unseen garments: whole physical garments (the manifest's
//!   `garment_instance`) go to validation, so no garment is on both sides. The
//!   sorted garment names are shuffled; in that order a garment is moved to
//!   validation unless it is the last training garment of its class (every class
//!   keeps at least one garment for training, so a class with a single garment
//!   never goes to validation), until the validation count reaches `val`. The
//!   final count is therefore the first one `>= val`: at least `val` and less
//!   than `val` plus the photos of the last garment moved. A request that whole
//!   garments cannot meet is an error, and so is a bundle without garment
//!   instances (the real CTU set). Not combinable with stratification (the CLI
//!   refuses `--stratify --unseen-garments`); the classes stay represented in
//!   training by the one-garment-per-class rule.
//!
//! Every split also writes `split.json` ([`SplitInfo`]: kind, seed, final
//! validation count) next to `split.parquet`.

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use crate::bundle::{self, Bundle};
pub use crate::bundle::{SplitInfo, SplitKind};
use crate::error::DataError;
use crate::sample::Split;

/// Splits a bundle (random or stratified); see [`split_bundle_as`].
pub fn split_bundle(
    dir: &std::path::Path,
    val: usize,
    seed: u64,
    stratify: bool,
    force: bool,
) -> Result<BTreeMap<String, Split>, DataError> {
    let kind = if stratify {
        SplitKind::Stratified
    } else {
        SplitKind::Random
    };
    split_bundle_as(dir, val, seed, kind, force)
}

/// Splits a bundle and writes `BUNDLE/split.parquet` and `BUNDLE/split.json`
/// (each through a temporary file renamed into place); refuses to replace an
/// existing split without `force`, refuses `val` = 0 or `val` >= the sample
/// count and refuses augmented bundles (their split comes from `augment`).
pub fn split_bundle_as(
    dir: &std::path::Path,
    val: usize,
    seed: u64,
    kind: SplitKind,
    force: bool,
) -> Result<BTreeMap<String, Split>, DataError> {
    let path = dir.join(bundle::SPLIT_FILE);
    if path.exists() && !force {
        return Err(DataError::OutputExists { path });
    }
    // The old split (if any) is not read: `--force` must be able to replace a
    // damaged one.
    let b = Bundle::open_without_split(dir)?;
    if val == 0 {
        // A split without validation samples would be accepted by nothing
        // downstream (augment, training); say so now.
        return Err(DataError::BadSplit {
            samples: b.samples.len(),
            reason: format!(
                "--val must be at least 1 and below {} (the sample count), got 0",
                b.samples.len()
            ),
        });
    }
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
    let map = match kind {
        SplitKind::Random => split_ids(&items, val, seed, false)?,
        SplitKind::Stratified => split_ids(&items, val, seed, true)?,
        SplitKind::UnseenGarments => {
            if !b.has_garment_instances() {
                return Err(DataError::NoGarmentInstances {
                    path: b.dir.clone(),
                });
            }
            let mut garments = Vec::with_capacity(b.samples.len());
            for s in &b.samples {
                let instance =
                    s.garment_instance
                        .clone()
                        .ok_or_else(|| DataError::InvalidBundle {
                            reason: format!("sample {} has no garment_instance", s.id),
                            path: dir.join(bundle::MANIFEST_FILE),
                        })?;
                garments.push((s.id.clone(), s.garment_id, instance));
            }
            split_garments(&garments, val, seed)?
        }
    };
    // No stale split.json can describe the new split.parquet, even if writing
    // the new one fails.
    let info_path = dir.join(bundle::SPLIT_INFO_FILE);
    if info_path.exists() {
        std::fs::remove_file(&info_path).map_err(|e| DataError::io("remove", &info_path, e))?;
    }
    let info = SplitInfo {
        kind,
        seed,
        val_count: map.values().filter(|s| **s == Split::Val).count(),
        table: None,
    };
    bundle::write_split_files(dir, &map, info)?;
    Ok(map)
}

/// Splits `(id, garment_id, garment_instance)` triples by whole garment
/// instances (see the module documentation): at least `val` validation samples
/// (the first count `>= val` reached), every class keeping a training garment.
pub fn split_garments(
    items: &[(String, usize, String)],
    val: usize,
    seed: u64,
) -> Result<BTreeMap<String, Split>, DataError> {
    let samples = items.len();
    let bad = |reason: String| DataError::BadSplit { samples, reason };
    let mut sorted: Vec<(&str, usize, &str)> = items
        .iter()
        .map(|(id, c, g)| (id.as_str(), *c, g.as_str()))
        .collect();
    sorted.sort();
    if let Some(w) = sorted.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(bad(format!("id {} appears twice", w[0].0)));
    }
    if val >= samples {
        return Err(bad(format!("--val {val} leaves no training sample")));
    }
    // Garment instance -> (class, ids), in name order.
    let mut garments: BTreeMap<&str, (usize, Vec<&str>)> = BTreeMap::new();
    for &(id, class, garment) in &sorted {
        let entry = garments.entry(garment).or_insert((class, Vec::new()));
        if entry.0 != class {
            return Err(bad(format!(
                "garment {garment} has samples of classes {} and {class}",
                entry.0
            )));
        }
        entry.1.push(id);
    }
    let n_classes = garments.values().map(|(c, _)| c + 1).max().unwrap_or(0);
    let mut train_garments = vec![0usize; n_classes];
    for (class, _) in garments.values() {
        train_garments[*class] += 1;
    }
    let mut order: Vec<(&str, &(usize, Vec<&str>))> =
        garments.iter().map(|(g, v)| (*g, v)).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    let mut out: BTreeMap<String, Split> = sorted
        .iter()
        .map(|(id, _, _)| (id.to_string(), Split::Train))
        .collect();
    let mut val_count = 0;
    for (_, (class, ids)) in order {
        if val_count >= val {
            break;
        }
        if train_garments[*class] <= 1 {
            continue;
        }
        train_garments[*class] -= 1;
        val_count += ids.len();
        for id in ids {
            out.insert(id.to_string(), Split::Val);
        }
    }
    if val_count < val {
        return Err(bad(format!(
            "whole garments give at most {val_count} validation samples while every class \
             keeps a training garment, --val {val}"
        )));
    }
    Ok(out)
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
    use std::collections::BTreeSet;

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

    /// `garments[c]` garments of class `c`, garment `k` with `5 + k` photos.
    fn garment_items(garments: &[usize]) -> Vec<(String, usize, String)> {
        let mut out = Vec::new();
        for (c, &n) in garments.iter().enumerate() {
            for k in 0..n {
                for p in 0..5 + k {
                    out.push((format!("s{c}-{k}-{p:02}"), c, format!("g{c}-{k:02}")));
                }
            }
        }
        out
    }

    #[test]
    fn unseen_garments_split_whole_garments_and_keep_one_per_class_for_training() {
        let all = garment_items(&[4, 4, 3, 2, 1]);
        let garment_of: BTreeMap<&str, (usize, &str)> = all
            .iter()
            .map(|(id, c, g)| (id.as_str(), (*c, g.as_str())))
            .collect();
        for (val, seed) in [(20, 0), (40, 1), (1, 2), (45, 3)] {
            let split = split_garments(&all, val, seed).unwrap();
            assert_eq!(split.len(), all.len());
            let mut sides: BTreeMap<&str, BTreeSet<Split>> = BTreeMap::new();
            let mut train_garments: BTreeMap<usize, BTreeSet<&str>> = BTreeMap::new();
            for (id, s) in &split {
                let (c, g) = garment_of[id.as_str()];
                sides.entry(g).or_default().insert(*s);
                if *s == Split::Train {
                    train_garments.entry(c).or_default().insert(g);
                }
            }
            assert!(
                sides.values().all(|s| s.len() == 1),
                "val {val}: a garment is on both sides"
            );
            assert_eq!(
                train_garments.len(),
                5,
                "val {val}: a class lost all training garments"
            );
            // At least val, and the last garment moved (at most 8 photos) crossed it.
            let n_val = val_ids(&split).len();
            assert!(n_val >= val && n_val < val + 8, "val {val}: {n_val}");
            assert_eq!(split, split_garments(&all, val, seed).unwrap());
        }
        let a = split_garments(&all, 20, 0).unwrap();
        assert!((1..6).any(|seed| split_garments(&all, 20, seed).unwrap() != a));
        let mut shuffled = all.clone();
        shuffled.reverse();
        assert_eq!(split_garments(&shuffled, 20, 0).unwrap(), a);
    }

    #[test]
    fn unseen_garment_requests_that_whole_garments_cannot_meet_are_errors() {
        // Classes of 2 and 1 garments: only one garment of class 0 may go (5 or 6
        // photos), the single garment of class 1 never.
        let all = garment_items(&[2, 1]);
        let err = split_garments(&all, 7, 0).unwrap_err().to_string();
        assert!(err.contains("whole garments give at most"), "{err}");
        assert!(split_garments(&all, 5, 0).is_ok());
        let err = split_garments(&all, all.len(), 0).unwrap_err().to_string();
        assert!(err.contains("leaves no training sample"), "{err}");
        let mut mixed = all.clone();
        mixed.push(("s9".into(), 1, "g0-00".into()));
        let err = split_garments(&mixed, 1, 0).unwrap_err().to_string();
        assert!(
            err.contains("garment g0-00 has samples of classes 0 and 1"),
            "{err}"
        );
    }

    #[test]
    fn unseen_garments_refuse_a_bundle_without_instances_and_every_split_writes_split_json() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("bundle");
        crate::import::import_ctu(&crate::import::ImportConfig {
            ctu_dir: concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ctu").into(),
            out_dir: dir.clone(),
            size_px: 8,
            skip_invalid: false,
            force: false,
            progress: false,
        })
        .unwrap();
        let err = split_bundle_as(&dir, 1, 0, SplitKind::UnseenGarments, false).unwrap_err();
        assert!(matches!(err, DataError::NoGarmentInstances { .. }), "{err}");
        assert!(err.to_string().ends_with(dir.to_str().unwrap()), "{err}");
        assert!(!dir.join(bundle::SPLIT_FILE).exists());
        for (kind, stratify) in [(SplitKind::Random, false), (SplitKind::Stratified, true)] {
            split_bundle(&dir, 1, 4, stratify, true).unwrap();
            let b = Bundle::open(&dir).unwrap();
            assert_eq!(b.split_kind(), Some(kind));
            assert_eq!(
                b.split_info,
                Some(SplitInfo {
                    kind,
                    seed: 4,
                    val_count: 1,
                    table: Some(bundle::file_check(&dir.join(bundle::SPLIT_FILE)).unwrap()),
                })
            );
        }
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
