//! The bundle's Parquet tables: the manifest, the landmarks and the split, as
//! [`SampleRecord`]s and back.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::Path;

use garm_taxonomy::Taxonomy;
use polars::prelude::*;

use super::format::{IMAGES_DIR, LANDMARKS_FILE, MANIFEST_FILE};
use crate::error::DataError;
use crate::sample::{Facing, LandmarkPoint, SampleRecord, Shape, Split};

/// Writes `manifest.parquet` and `landmarks.parquet` of `samples` into `dir`
/// (rows in the order given; callers pass samples sorted by id). With
/// `augmented`, the manifest gets the `source_id`, `copy` and `flipped` columns. The
/// name columns (`garment`, `landmark`) come from `taxonomy`.
pub fn write_tables(
    dir: &Path,
    samples: &[SampleRecord],
    augmented: bool,
    taxonomy: &Taxonomy,
) -> Result<(), DataError> {
    let manifest_path = dir.join(MANIFEST_FILE);
    let mut manifest = manifest_frame(samples, augmented, taxonomy)
        .map_err(|e| DataError::parquet("build", &manifest_path, e))?;
    write_parquet(&manifest_path, &mut manifest)?;
    let landmarks_path = dir.join(LANDMARKS_FILE);
    let mut landmarks = landmarks_frame(samples, taxonomy)
        .map_err(|e| DataError::parquet("build", &landmarks_path, e))?;
    write_parquet(&landmarks_path, &mut landmarks)
}

/// Writes a split (`id`, `split`, sorted by id) to `path`, through a temporary
/// file renamed into place.
pub fn write_split(path: &Path, split: &BTreeMap<String, Split>) -> Result<(), DataError> {
    let ids: Vec<&str> = split.keys().map(String::as_str).collect();
    let names: Vec<&str> = split.values().map(|s| s.as_str()).collect();
    let mut df =
        df!("id" => ids, "split" => names).map_err(|e| DataError::parquet("build", path, e))?;
    let staged = garm_io::Staged::file(path, true, &[])?;
    write_parquet(staged.path(), &mut df)?;
    staged.commit()?;
    Ok(())
}

/// Reads a split file.
pub fn read_split(path: &Path) -> Result<BTreeMap<String, Split>, DataError> {
    let df = read_parquet(path)?;
    let ids = str_column(&df, "id", path)?;
    let names = str_column(&df, "split", path)?;
    let mut map = BTreeMap::new();
    for (id, name) in ids.into_iter().zip(names) {
        let split = Split::parse(&name).ok_or_else(|| DataError::InvalidValue {
            field: "split",
            value: name.clone(),
            path: path.to_path_buf(),
        })?;
        if map.insert(id.clone(), split).is_some() {
            return Err(DataError::InvalidBundle {
                reason: format!("id {id} listed twice"),
                path: path.to_path_buf(),
            });
        }
    }
    Ok(map)
}

pub(super) fn check_split_covers(
    split: &BTreeMap<String, Split>,
    samples: &[SampleRecord],
    path: &Path,
) -> Result<(), DataError> {
    if let Some(s) = samples.iter().find(|s| !split.contains_key(&s.id)) {
        return Err(DataError::InvalidBundle {
            reason: format!("sample {} has no split", s.id),
            path: path.to_path_buf(),
        });
    }
    if split.len() != samples.len() {
        let extra = split
            .keys()
            .find(|id| samples.binary_search_by(|s| s.id.as_str().cmp(id)).is_err());
        return Err(DataError::InvalidBundle {
            reason: format!(
                "split lists unknown id {}",
                extra.map_or("?", |s| s.as_str())
            ),
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

fn manifest_frame(
    samples: &[SampleRecord],
    augmented: bool,
    taxonomy: &Taxonomy,
) -> PolarsResult<DataFrame> {
    let strs = |f: &dyn Fn(&SampleRecord) -> &str| -> Vec<String> {
        samples.iter().map(|s| f(s).to_string()).collect()
    };
    let u32s = |f: &dyn Fn(&SampleRecord) -> u32| -> Vec<u32> { samples.iter().map(f).collect() };
    let f32s = |k: usize| -> Vec<f32> { samples.iter().map(|s| s.box_px[k]).collect() };
    let mut columns: Vec<Column> = vec![
        Column::new("id".into(), strs(&|s| &s.id)),
        Column::new("group".into(), strs(&|s| &s.group)),
        Column::new("shape".into(), strs(&|s| s.shape.as_str())),
        Column::new("facing".into(), strs(&|s| s.facing.as_str())),
        Column::new(
            "garment".into(),
            samples
                .iter()
                .map(|s| s.garment_name(taxonomy).to_string())
                .collect::<Vec<String>>(),
        ),
        Column::new("garment_id".into(), u32s(&|s| s.garment_id as u32)),
        Column::new("image".into(), strs(&|s| &s.image)),
        Column::new("source_image".into(), strs(&|s| &s.source_image)),
        Column::new("source_width_px".into(), u32s(&|s| s.source_width_px)),
        Column::new("source_height_px".into(), u32s(&|s| s.source_height_px)),
        Column::new("box_x1_px".into(), f32s(0)),
        Column::new("box_y1_px".into(), f32s(1)),
        Column::new("box_x2_px".into(), f32s(2)),
        Column::new("box_y2_px".into(), f32s(3)),
        Column::new(
            "garment_instance".into(),
            samples
                .iter()
                .map(|s| s.garment_instance.clone())
                .collect::<Vec<Option<String>>>(),
        ),
    ];
    if augmented {
        let source_ids: Vec<Option<String>> = samples.iter().map(|s| s.source_id.clone()).collect();
        let copies: Vec<Option<u32>> = samples.iter().map(|s| s.copy).collect();
        let flipped: Vec<Option<bool>> = samples.iter().map(|s| s.flipped).collect();
        columns.push(Column::new("source_id".into(), source_ids));
        columns.push(Column::new("copy".into(), copies));
        columns.push(Column::new("flipped".into(), flipped));
    }
    DataFrame::new(samples.len(), columns)
}

fn landmarks_frame(samples: &[SampleRecord], taxonomy: &Taxonomy) -> PolarsResult<DataFrame> {
    let n: usize = samples.iter().map(|s| s.landmarks.len()).sum();
    let mut ids = Vec::with_capacity(n);
    let mut index = Vec::with_capacity(n);
    let mut names = Vec::with_capacity(n);
    let mut landmark_ids = Vec::with_capacity(n);
    let mut xs = Vec::with_capacity(n);
    let mut ys = Vec::with_capacity(n);
    let mut visibility: Vec<Option<u32>> = Vec::with_capacity(n);
    for s in samples {
        for (i, p) in s.landmarks.iter().enumerate() {
            ids.push(s.id.as_str());
            index.push(i as u32);
            names.push(taxonomy.landmark_name(p.landmark_id).unwrap_or("unknown"));
            landmark_ids.push(p.landmark_id as u32);
            xs.push(p.x_px);
            ys.push(p.y_px);
            visibility.push(p.visibility.map(u32::from));
        }
    }
    let mut frame = df!(
        "id" => ids,
        "index" => index,
        "landmark" => names,
        "landmark_id" => landmark_ids,
        "x_px" => xs,
        "y_px" => ys,
    )?;
    // Only bundles with a visibility flag (COCO imports) get the column, so that CTU
    // bundles keep their tables byte for byte.
    if visibility.iter().any(Option::is_some) {
        frame.with_column(Column::new("visibility".into(), visibility))?;
    }
    Ok(frame)
}

/// Reads `manifest.parquet`; a `garment_id` outside `taxonomy` is an error naming it.
pub(super) fn read_manifest(
    path: &Path,
    augmented: bool,
    taxonomy: &Taxonomy,
) -> Result<Vec<SampleRecord>, DataError> {
    let df = read_parquet(path)?;
    let ids = str_column(&df, "id", path)?;
    let groups = str_column(&df, "group", path)?;
    let shapes = str_column(&df, "shape", path)?;
    let facings = str_column(&df, "facing", path)?;
    let garment_ids = u32_column(&df, "garment_id", path)?;
    let images = str_column(&df, "image", path)?;
    let source_images = str_column(&df, "source_image", path)?;
    let widths = u32_column(&df, "source_width_px", path)?;
    let heights = u32_column(&df, "source_height_px", path)?;
    let boxes = [
        f32_column(&df, "box_x1_px", path)?,
        f32_column(&df, "box_y1_px", path)?,
        f32_column(&df, "box_x2_px", path)?,
        f32_column(&df, "box_y2_px", path)?,
    ];
    let n = df.height();
    let instances = if df.column("garment_instance").is_ok() {
        opt_str_column(&df, "garment_instance", path)?
    } else {
        vec![None; n]
    };
    let (source_ids, copies, flipped) = if augmented {
        (
            opt_str_column(&df, "source_id", path)?,
            opt_u32_column(&df, "copy", path)?,
            opt_bool_column(&df, "flipped", path)?,
        )
    } else {
        (vec![None; n], vec![None; n], vec![None; n])
    };
    let mut samples = Vec::with_capacity(n);
    for i in 0..n {
        let invalid = |field: &'static str, value: &str| DataError::InvalidValue {
            field,
            value: value.to_string(),
            path: path.to_path_buf(),
        };
        let garment_id = garment_ids[i] as usize;
        if garment_id >= taxonomy.n_garments() {
            return Err(invalid("garment_id", &garment_id.to_string()));
        }
        // The image must lie in the bundle's own images/ folder: a manifest
        // naming `../x.png` or an absolute path would read outside the bundle.
        let image = Path::new(&images[i]);
        let inside = image.starts_with(IMAGES_DIR)
            && image
                .components()
                .all(|c| matches!(c, std::path::Component::Normal(_)));
        if !inside {
            return Err(invalid("image", &images[i]));
        }
        samples.push(SampleRecord {
            id: ids[i].clone(),
            group: groups[i].clone(),
            shape: Shape::parse(&shapes[i]).ok_or_else(|| invalid("shape", &shapes[i]))?,
            facing: Facing::parse(&facings[i]).ok_or_else(|| invalid("facing", &facings[i]))?,
            garment_id,
            image: images[i].clone(),
            source_image: source_images[i].clone(),
            source_width_px: widths[i],
            source_height_px: heights[i],
            box_px: [boxes[0][i], boxes[1][i], boxes[2][i], boxes[3][i]],
            landmarks: Vec::new(),
            source_id: source_ids[i].clone(),
            copy: copies[i],
            flipped: flipped[i],
            garment_instance: instances[i].clone(),
        });
    }
    samples.sort_by(|a, b| a.id.cmp(&b.id));
    if let Some(w) = samples.windows(2).find(|w| w[0].id == w[1].id) {
        return Err(DataError::InvalidBundle {
            reason: format!("id {} listed twice", w[0].id),
            path: path.to_path_buf(),
        });
    }
    Ok(samples)
}

/// Reads `landmarks.parquet` into `samples`; a `landmark_id` outside `taxonomy` is an
/// error naming it.
pub(super) fn attach_landmarks(
    path: &Path,
    samples: &mut [SampleRecord],
    taxonomy: &Taxonomy,
) -> Result<(), DataError> {
    let df = read_parquet(path)?;
    let ids = str_column(&df, "id", path)?;
    let index = u32_column(&df, "index", path)?;
    let landmark_ids = u32_column(&df, "landmark_id", path)?;
    let xs = f32_column(&df, "x_px", path)?;
    let ys = f32_column(&df, "y_px", path)?;
    let visibility = if df.column("visibility").is_ok() {
        opt_u32_column(&df, "visibility", path)?
    } else {
        vec![None; ids.len()]
    };
    let mut rows: Vec<usize> = (0..ids.len()).collect();
    rows.sort_by(|&a, &b| ids[a].cmp(&ids[b]).then(index[a].cmp(&index[b])));
    for &r in &rows {
        let pos = samples
            .binary_search_by(|s| s.id.as_str().cmp(&ids[r]))
            .map_err(|_| DataError::InvalidBundle {
                reason: format!("landmark row for unknown id {}", ids[r]),
                path: path.to_path_buf(),
            })?;
        let sample = &mut samples[pos];
        if index[r] as usize != sample.landmarks.len() {
            return Err(DataError::InvalidBundle {
                reason: format!("landmark indices of {} are not 0..n", ids[r]),
                path: path.to_path_buf(),
            });
        }
        let landmark_id = landmark_ids[r] as usize;
        if taxonomy.landmark_name(landmark_id).is_none() {
            return Err(DataError::InvalidValue {
                field: "landmark_id",
                value: landmark_id.to_string(),
                path: path.to_path_buf(),
            });
        }
        let flag = match visibility[r] {
            None => None,
            Some(v @ (1 | 2)) => Some(v as u8),
            Some(v) => {
                return Err(DataError::InvalidValue {
                    field: "visibility",
                    value: v.to_string(),
                    path: path.to_path_buf(),
                });
            }
        };
        sample.landmarks.push(LandmarkPoint {
            landmark_id,
            x_px: xs[r],
            y_px: ys[r],
            visibility: flag,
        });
    }
    if let Some(s) = samples.iter().find(|s| s.landmarks.is_empty()) {
        return Err(DataError::InvalidBundle {
            reason: format!("sample {} has no landmarks", s.id),
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

/// Reads a whole Parquet file. Damaged files give an error naming the file,
/// never a panic: polars' reader is run under `catch_unwind`, as some
/// corruptions (a flipped byte in a page header or in the footer's lengths)
/// make it panic instead of returning an error.
pub fn read_parquet(path: &Path) -> Result<DataFrame, DataError> {
    let file = File::open(path).map_err(|e| DataError::io("open", path, e))?;
    let read = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        ParquetReader::new(file).finish()
    }));
    match read {
        Ok(frame) => frame.map_err(|e| DataError::parquet("read", path, e)),
        Err(panic) => Err(DataError::ReaderPanic {
            action: "read parquet",
            message: panic_message(panic.as_ref()),
            path: path.to_path_buf(),
        }),
    }
}

/// The text of a caught panic's payload (`&str` or `String`), or a placeholder.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "no message".to_string()
    }
}

/// Writes a Parquet file (zstd, statistics on; the bytes depend only on the frame).
pub fn write_parquet(path: &Path, df: &mut DataFrame) -> Result<(), DataError> {
    let file = File::create(path).map_err(|e| DataError::io("create", path, e))?;
    ParquetWriter::new(file)
        .finish(df)
        .map_err(|e| DataError::parquet("write", path, e))?;
    Ok(())
}

fn column_error(name: &str, path: &Path, e: PolarsError) -> DataError {
    DataError::parquet(format!("read column {name:?} of"), path, e)
}

fn null_error(name: &str, path: &Path) -> DataError {
    DataError::InvalidBundle {
        reason: format!("null in column {name:?}"),
        path: path.to_path_buf(),
    }
}

fn opt_str_column(
    df: &DataFrame,
    name: &str,
    path: &Path,
) -> Result<Vec<Option<String>>, DataError> {
    let col = df.column(name).map_err(|e| column_error(name, path, e))?;
    // An all-null column may come back typed Null: read it as String.
    let col = if col.dtype() == &DataType::Null {
        col.cast(&DataType::String)
            .map_err(|e| column_error(name, path, e))?
    } else {
        col.clone()
    };
    let ca = col.str().map_err(|e| column_error(name, path, e))?;
    Ok(ca.iter().map(|v| v.map(str::to_string)).collect())
}

fn str_column(df: &DataFrame, name: &str, path: &Path) -> Result<Vec<String>, DataError> {
    opt_str_column(df, name, path)?
        .into_iter()
        .map(|v| v.ok_or_else(|| null_error(name, path)))
        .collect()
}

fn opt_u32_column(df: &DataFrame, name: &str, path: &Path) -> Result<Vec<Option<u32>>, DataError> {
    let col = df
        .column(name)
        .and_then(|c| c.cast(&DataType::UInt32))
        .map_err(|e| column_error(name, path, e))?;
    let ca = col.u32().map_err(|e| column_error(name, path, e))?;
    Ok(ca.iter().collect())
}

fn u32_column(df: &DataFrame, name: &str, path: &Path) -> Result<Vec<u32>, DataError> {
    opt_u32_column(df, name, path)?
        .into_iter()
        .map(|v| v.ok_or_else(|| null_error(name, path)))
        .collect()
}

fn f32_column(df: &DataFrame, name: &str, path: &Path) -> Result<Vec<f32>, DataError> {
    let col = df
        .column(name)
        .and_then(|c| c.cast(&DataType::Float32))
        .map_err(|e| column_error(name, path, e))?;
    let ca = col.f32().map_err(|e| column_error(name, path, e))?;
    ca.iter()
        .map(|v| v.ok_or_else(|| null_error(name, path)))
        .collect()
}

fn opt_bool_column(
    df: &DataFrame,
    name: &str,
    path: &Path,
) -> Result<Vec<Option<bool>>, DataError> {
    let col = df.column(name).map_err(|e| column_error(name, path, e))?;
    let ca = col.bool().map_err(|e| column_error(name, path, e))?;
    Ok(ca.iter().collect())
}
