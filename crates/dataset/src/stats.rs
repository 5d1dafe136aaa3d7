//! `garm-data stats`: sample counts of a bundle per class and shape (and per
//! split when the bundle has one), and garment instances per class when the
//! bundle names them, as polars tables.

use std::collections::{BTreeMap, BTreeSet};

use polars::prelude::*;

use crate::bundle::Bundle;
use crate::error::DataError;
use crate::sample::{Shape, Split};

/// One row per garment class of the bundle's taxonomy (class-id order) plus a `total` row;
/// columns `garment`, `flat`, `wrinkled`, `folded`, `unknown` (when a sample's shape is:
/// COCO imports), `total`, and `train`, `val` when the bundle has a split.
pub fn class_table(bundle: &Bundle) -> Result<DataFrame, DataError> {
    let n_garments = bundle.taxonomy.n_garments();
    let n_rows = n_garments + 1;
    // Flat, wrinkled, folded, unknown (a COCO import's; its column only when there are some).
    let mut shape_counts = vec![[0u32; 4]; n_rows];
    let mut split_counts = vec![[0u32; 2]; n_rows];
    for s in &bundle.samples {
        let shape = Shape::ALL.iter().position(|x| *x == s.shape).unwrap_or(3);
        for row in [s.garment_id, n_garments] {
            shape_counts[row][shape] += 1;
            match bundle.split_of(&s.id) {
                Some(Split::Train) => split_counts[row][0] += 1,
                Some(Split::Val) => split_counts[row][1] += 1,
                None => {}
            }
        }
    }
    let mut names: Vec<&str> = bundle.taxonomy.garment_names();
    names.push("total");
    let col = |f: &dyn Fn(usize) -> u32| -> Vec<u32> { (0..n_rows).map(f).collect() };
    let mut columns = vec![
        Column::new("garment".into(), names),
        Column::new("flat".into(), col(&|r| shape_counts[r][0])),
        Column::new("wrinkled".into(), col(&|r| shape_counts[r][1])),
        Column::new("folded".into(), col(&|r| shape_counts[r][2])),
    ];
    if shape_counts[n_garments][3] > 0 {
        columns.push(Column::new("unknown".into(), col(&|r| shape_counts[r][3])));
    }
    columns.push(Column::new(
        "total".into(),
        col(&|r| shape_counts[r].iter().sum()),
    ));
    if bundle.split.is_some() {
        columns.push(Column::new("train".into(), col(&|r| split_counts[r][0])));
        columns.push(Column::new("val".into(), col(&|r| split_counts[r][1])));
    }
    DataFrame::new(n_rows, columns).map_err(|e| DataError::parquet("tabulate", &bundle.dir, e))
}

/// Garment instances per class, `None` when no sample names its instance: one
/// row per class plus `total`; columns `garment`, `garments` (distinct
/// instances), `photos_per_garment` (samples / garments, 0 without garments),
/// and with a split `train_garments`, `val_garments` (instances with samples on
/// that side; an unseen-garments split has no instance on both).
pub fn garment_table(bundle: &Bundle) -> Result<Option<DataFrame>, DataError> {
    if !bundle.has_garment_instances() {
        return Ok(None);
    }
    let n_garments = bundle.taxonomy.n_garments();
    let n_rows = n_garments + 1;
    // Per row: all instances, those with training samples, those with validation ones.
    let mut instances: Vec<[BTreeSet<&str>; 3]> = vec![Default::default(); n_rows];
    let mut photos = vec![0u32; n_rows];
    for s in &bundle.samples {
        let Some(g) = s.garment_instance.as_deref() else {
            continue;
        };
        for row in [s.garment_id, n_garments] {
            photos[row] += 1;
            instances[row][0].insert(g);
            match bundle.split_of(&s.id) {
                Some(Split::Train) => instances[row][1].insert(g),
                Some(Split::Val) => instances[row][2].insert(g),
                None => false,
            };
        }
    }
    let mut names: Vec<&str> = bundle.taxonomy.garment_names();
    names.push("total");
    let count = |k: usize| -> Vec<u32> { instances.iter().map(|i| i[k].len() as u32).collect() };
    let per: Vec<f64> = photos
        .iter()
        .zip(&instances)
        .map(|(&p, i)| {
            if i[0].is_empty() {
                0.0
            } else {
                p as f64 / i[0].len() as f64
            }
        })
        .collect();
    let mut columns = vec![
        Column::new("garment".into(), names),
        Column::new("garments".into(), count(0)),
        Column::new("photos_per_garment".into(), per),
    ];
    if bundle.split.is_some() {
        columns.push(Column::new("train_garments".into(), count(1)));
        columns.push(Column::new("val_garments".into(), count(2)));
    }
    DataFrame::new(n_rows, columns)
        .map(Some)
        .map_err(|e| DataError::parquet("tabulate", &bundle.dir, e))
}

/// One row per CTU group with its shape counts.
pub fn group_table(bundle: &Bundle) -> Result<DataFrame, DataError> {
    // Flat, wrinkled, folded, unknown (counted in `total` only: a COCO import's `coco` group).
    let mut counts: BTreeMap<&str, [u32; 4]> = BTreeMap::new();
    for s in &bundle.samples {
        let shape = Shape::ALL.iter().position(|x| *x == s.shape).unwrap_or(3);
        counts.entry(s.group.as_str()).or_default()[shape] += 1;
    }
    let groups: Vec<&str> = counts.keys().copied().collect();
    let shape_col = |k: usize| -> Vec<u32> { counts.values().map(|c| c[k]).collect() };
    df!(
        "group" => groups,
        "flat" => shape_col(0),
        "wrinkled" => shape_col(1),
        "folded" => shape_col(2),
        "total" => counts.values().map(|c| c.iter().sum()).collect::<Vec<u32>>(),
    )
    .map_err(|e| DataError::parquet("tabulate", &bundle.dir, e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bundle::{BundleKind, BundleMeta, FORMAT_VERSION};
    use crate::sample::{Facing, LandmarkPoint, SampleRecord};

    fn sample(id: &str, garment_id: usize, shape: Shape) -> SampleRecord {
        SampleRecord {
            id: id.into(),
            group: shape.ctu_group().into(),
            shape,
            facing: Facing::Front,
            garment_id,
            image: format!("images/{id}.png"),
            source_image: String::new(),
            source_width_px: 10,
            source_height_px: 10,
            box_px: [1.0, 1.0, 1.0, 1.0],
            landmarks: vec![LandmarkPoint {
                landmark_id: 1,
                x_px: 1.0,
                y_px: 1.0,
                visibility: None,
            }],
            source_id: None,
            copy: None,
            flipped: None,
            garment_instance: None,
        }
    }

    fn u32s(df: &DataFrame, name: &str) -> Vec<u32> {
        df.column(name)
            .unwrap()
            .u32()
            .unwrap()
            .into_no_null_iter()
            .collect()
    }

    #[test]
    fn counts_per_class_shape_and_split() {
        let samples = vec![
            sample("a", 0, Shape::Flat),
            sample("b", 0, Shape::Folded),
            sample("c", 8, Shape::Wrinkled),
        ];
        let mut bundle = Bundle {
            dir: "/b".into(),
            meta: BundleMeta {
                format_version: FORMAT_VERSION,
                kind: BundleKind::Imported,
                image_size_px: 8,
                samples: 3,
                tables: Default::default(),
            },
            samples,
            split: None,
            split_info: None,
            taxonomy: garm_taxonomy::Taxonomy::ctu(),
        };
        let t = class_table(&bundle).unwrap();
        assert_eq!(t.height(), 10);
        assert_eq!(t.width(), 5);
        assert_eq!(u32s(&t, "total"), vec![2, 0, 0, 0, 0, 0, 0, 0, 1, 3]);
        assert_eq!(u32s(&t, "folded"), vec![1, 0, 0, 0, 0, 0, 0, 0, 0, 1]);

        bundle.split = Some(
            [("a", Split::Val), ("b", Split::Train), ("c", Split::Train)]
                .into_iter()
                .map(|(id, s)| (id.to_string(), s))
                .collect(),
        );
        let t = class_table(&bundle).unwrap();
        assert_eq!(u32s(&t, "val"), vec![1, 0, 0, 0, 0, 0, 0, 0, 0, 1]);
        assert_eq!(u32s(&t, "train"), vec![1, 0, 0, 0, 0, 0, 0, 0, 1, 2]);

        assert!(garment_table(&bundle).unwrap().is_none(), "no instances");
        bundle.samples[0].garment_instance = Some("pants-01".into());
        bundle.samples[1].garment_instance = Some("pants-02".into());
        bundle.samples[2].garment_instance = Some("bluse-01".into());
        let t = garment_table(&bundle).unwrap().unwrap();
        assert_eq!(u32s(&t, "garments"), vec![2, 0, 0, 0, 0, 0, 0, 0, 1, 3]);
        // a (pants-01) is val, b (pants-02) and c (bluse-01) train.
        assert_eq!(u32s(&t, "val_garments"), vec![1, 0, 0, 0, 0, 0, 0, 0, 0, 1]);
        assert_eq!(
            u32s(&t, "train_garments"),
            vec![1, 0, 0, 0, 0, 0, 0, 0, 1, 2]
        );

        let g = group_table(&bundle).unwrap();
        assert_eq!(u32s(&g, "total"), vec![2, 1]);
        let groups: Vec<&str> = g
            .column("group")
            .unwrap()
            .str()
            .unwrap()
            .iter()
            .flatten()
            .collect();
        assert_eq!(groups, vec!["FlatAndWrinkled", "Folded"]);
    }
}
