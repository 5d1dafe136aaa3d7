//! The error type of the dataset library: one variant per problem, with the file it
//! concerns as a structured field (messages put the path last).

use std::path::PathBuf;

/// Everything that can go wrong while reading or writing CTU trees and bundles.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// A file-system operation failed.
    #[error("cannot {action} {path}")]
    Io {
        /// What was attempted (`read`, `create directory`, `rename to ...`).
        action: String,
        /// The path concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A YAML annotation is not valid YAML or lacks a required key.
    #[error("malformed annotation {path}")]
    Yaml {
        /// The annotation file.
        path: PathBuf,
        /// The parser's message (line, column, missing field).
        #[source]
        source: serde_norway::Error,
    },
    /// A `node_names` entry is not a one-element list.
    #[error("node_names entry {index} has {len} elements instead of 1 in {path}")]
    BadNodeName {
        /// Index of the entry.
        index: usize,
        /// Number of elements it has.
        len: usize,
        /// The annotation file.
        path: PathBuf,
    },
    /// A landmark name that no known spelling maps onto.
    #[error("unknown landmark name {name:?} in {path}")]
    UnknownLandmark {
        /// The name as written in the file.
        name: String,
        /// The annotation file.
        path: PathBuf,
    },
    /// A garment type that is not one of the nine classes.
    #[error("unknown garment type {name:?} in {path}")]
    UnknownGarment {
        /// The type as written in the file.
        name: String,
        /// The annotation file.
        path: PathBuf,
    },
    /// A categorical field (`shape`, `facing`, `split`) with a value outside its set.
    #[error("invalid {field} {value:?} in {path}")]
    InvalidValue {
        /// The field name.
        field: &'static str,
        /// The value found.
        value: String,
        /// The file it was found in.
        path: PathBuf,
    },
    /// `node_names` and `poly_c` have different lengths.
    #[error("node_names has {names} entries but poly_c has {points} points in {path}")]
    LengthMismatch {
        /// Number of names.
        names: usize,
        /// Number of points.
        points: usize,
        /// The annotation file.
        path: PathBuf,
    },
    /// An annotation without any landmark point.
    #[error("annotation has no landmark points in {path}")]
    NoPoints {
        /// The annotation file.
        path: PathBuf,
    },
    /// A coordinate that is NaN or infinite.
    #[error("non-finite coordinate ({x_px}, {y_px}) at vertex {index} in {path}")]
    NonFinite {
        /// Vertex index in `poly_c`.
        index: usize,
        /// Horizontal coordinate as read.
        x_px: f64,
        /// Vertical coordinate as read.
        y_px: f64,
        /// The annotation file.
        path: PathBuf,
    },
    /// A coordinate outside `[0, width] x [0, height]` of the colour image.
    #[error(
        "vertex {index} at ({x_px}, {y_px}) lies outside the {width_px}x{height_px} image in {path}"
    )]
    OutOfImage {
        /// Vertex index in `poly_c`.
        index: usize,
        /// Horizontal coordinate.
        x_px: f64,
        /// Vertical coordinate.
        y_px: f64,
        /// Image width in pixels.
        width_px: u32,
        /// Image height in pixels.
        height_px: u32,
        /// The annotation file.
        path: PathBuf,
    },
    /// The colour image an annotation refers to does not exist.
    #[error("missing colour image {image} referenced by {path}")]
    MissingImage {
        /// The image path that was looked for.
        image: PathBuf,
        /// The annotation file.
        path: PathBuf,
    },
    /// An image could not be decoded or encoded.
    #[error("cannot {action} image {path}")]
    Image {
        /// `decode`, `read the header of`, `encode`.
        action: &'static str,
        /// The image file.
        path: PathBuf,
        /// The codec's error.
        #[source]
        source: image::ImageError,
    },
    /// Two annotations with the same sample id.
    #[error("duplicate sample id {id} (first in {first}) in {path}")]
    DuplicateId {
        /// The sample id.
        id: String,
        /// The file that used the id first.
        first: PathBuf,
        /// The file that repeats it.
        path: PathBuf,
    },
    /// A directory without any `cloA*.yaml` annotation.
    #[error("no cloA*.yaml annotations found in {path}")]
    NoAnnotations {
        /// The directory searched.
        path: PathBuf,
    },
    /// Every annotation was skipped as invalid.
    #[error("no valid sample ({skipped} skipped) in {path}")]
    NoValidSamples {
        /// Number of skipped files.
        skipped: usize,
        /// The directory imported.
        path: PathBuf,
    },
    /// An output exists and `--force` was not given.
    #[error("refusing to overwrite (pass --force) {path}")]
    OutputExists {
        /// The existing output.
        path: PathBuf,
    },
    /// `--force` was given but the existing output is not an output of the kind the command
    /// writes (a symlink never is: neither it nor its target is replaced).
    #[error(
        "refusing to replace with --force what is not {wanted} or an empty folder ({reason}) {path}"
    )]
    NotReplaceable {
        /// What it is instead, or what it holds that the writer does not write.
        reason: String,
        /// The kind the command writes ([`crate::bundle::OutputKind::describe`]).
        wanted: &'static str,
        /// The existing output.
        path: PathBuf,
    },
    /// The output would overwrite or sit inside the input.
    #[error("output must not be the input or contain it: {output} vs {input}")]
    OutputOverlapsInput {
        /// The output path.
        output: PathBuf,
        /// The input path.
        input: PathBuf,
    },
    /// A Parquet file could not be read or written, or lacks a column.
    #[error("cannot {action} parquet {path}")]
    Parquet {
        /// `read`, `write`, `read column "id" of`.
        action: String,
        /// The Parquet file.
        path: PathBuf,
        /// The polars error.
        #[source]
        source: polars::error::PolarsError,
    },
    /// A JSON file could not be read or written.
    #[error("cannot {action} json {path}")]
    Json {
        /// `read`, `write`.
        action: &'static str,
        /// The JSON file.
        path: PathBuf,
        /// The serde error.
        #[source]
        source: serde_json::Error,
    },
    /// A bundle whose tables are inconsistent.
    #[error("invalid bundle: {reason} in {path}")]
    InvalidBundle {
        /// What is wrong.
        reason: String,
        /// The bundle file or directory.
        path: PathBuf,
    },
    /// A bundle without `split.parquet` where one is needed.
    #[error("bundle has no split (run `garm-data split` first) {path}")]
    NoSplit {
        /// The bundle directory.
        path: PathBuf,
    },
    /// A bundle whose samples name no garment instance (e.g. the real CTU set).
    #[error("bundle has no garment_instance (import a synthetic tree with wardrobe.json) {path}")]
    NoGarmentInstances {
        /// The bundle directory.
        path: PathBuf,
    },
    /// A `wardrobe.json` that does not fit the CTU tree it lies in.
    #[error("invalid wardrobe: {reason} in {path}")]
    InvalidWardrobe {
        /// What is wrong.
        reason: String,
        /// The `wardrobe.json` file.
        path: PathBuf,
    },
    /// A sample id that the bundle does not contain.
    #[error("no sample with id {id:?} in {path}")]
    UnknownId {
        /// The requested id.
        id: String,
        /// The bundle directory.
        path: PathBuf,
    },
    /// A split request that cannot be met.
    #[error("cannot split {samples} samples: {reason}")]
    BadSplit {
        /// Number of samples in the bundle.
        samples: usize,
        /// Why.
        reason: String,
    },
    /// A COCO keypoints file (or its flip pairs) that the import cannot take: the reason
    /// names the annotation, image or category.
    #[error("invalid coco file: {reason} in {path}")]
    InvalidCoco {
        /// What is wrong, and where in the file.
        reason: String,
        /// The file.
        path: PathBuf,
    },
    /// A staged output could not be created, committed or checked (see `garm-io`).
    #[error(transparent)]
    Output(#[from] garm_io::IoError),
    /// A bundle's `taxonomy.json` (or a taxonomy given on the command line) cannot be
    /// read or breaks a rule.
    #[error(transparent)]
    Taxonomy(#[from] garm_taxonomy::TaxonomyError),
    /// A third-party reader panicked on damaged input; the panic was caught.
    #[error("cannot {action} (the reader panicked: {message}) {path}")]
    ReaderPanic {
        /// What was being read, e.g. `read parquet`.
        action: &'static str,
        /// The panic's message.
        message: String,
        /// The damaged file.
        path: PathBuf,
    },
    /// A sample that an export format cannot hold (more points of a landmark than it has
    /// keypoint slots, a landmark its garment's keypoints do not include).
    #[error("cannot export sample {id}: {reason} in {path}")]
    Unexportable {
        /// The sample id.
        id: String,
        /// Why.
        reason: String,
        /// The bundle's manifest.
        path: PathBuf,
    },
    /// Invalid parameters of an operation (size 0, negative sigma, ...).
    #[error("invalid {what}: {reason}")]
    InvalidParameter {
        /// The parameter.
        what: &'static str,
        /// Why it is invalid.
        reason: String,
    },
}

impl DataError {
    /// Shorthand for [`DataError::Io`].
    pub fn io(action: impl Into<String>, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        DataError::Io {
            action: action.into(),
            path: path.into(),
            source,
        }
    }

    /// Shorthand for [`DataError::Parquet`].
    pub fn parquet(
        action: impl Into<String>,
        path: impl Into<PathBuf>,
        source: polars::error::PolarsError,
    ) -> Self {
        DataError::Parquet {
            action: action.into(),
            path: path.into(),
            source,
        }
    }
}
