//! The error type of the evaluation crate: every failure names the file and, where
//! there is one, the image id.

use std::path::PathBuf;

/// Everything that can go wrong while reading, checking or scoring an [`crate::EvalSet`].
///
/// `file` fields hold the path of the offending JSON file, or a label such as
/// `<predictions>` when the set did not come from a file.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The file could not be read.
    #[error("cannot read {}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file is larger than any input of its kind can be ([`crate::read::MAX_INPUT_BYTES`]).
    #[error("refusing to read more than {limit_bytes} bytes (an endless or wrong input?) {}", path.display())]
    TooLarge {
        /// The limit.
        limit_bytes: u64,
        /// The file.
        path: PathBuf,
    },
    /// The file is not valid JSON of the expected shape.
    #[error("malformed json in {file}")]
    Json {
        /// The file.
        file: String,
        /// The parser's error (with line and column).
        #[source]
        source: serde_json::Error,
    },
    /// An image has an empty id.
    #[error("image number {index} has an empty id in {file}")]
    EmptyId {
        /// Position of the image in the file (0-based).
        index: usize,
        /// The file.
        file: String,
    },
    /// Two images share an id.
    #[error("duplicate image id \"{id}\" in {file}")]
    DuplicateImage {
        /// The repeated id.
        id: String,
        /// The file.
        file: String,
    },
    /// The file's taxonomy breaks a rule.
    #[error("invalid taxonomy ({reason}) in {file}")]
    BadTaxonomy {
        /// The rule broken.
        reason: String,
        /// The file.
        file: String,
    },
    /// Predictions name other classes than their ground truth.
    #[error("the predictions' classes are not the ground truth's: {reason}; {file}")]
    TaxonomyMismatch {
        /// The first class that differs.
        reason: String,
        /// The prediction file.
        file: String,
    },
    /// A garment class that is not in the set's taxonomy.
    #[error("unknown garment class \"{class}\" in image \"{id}\" in {file}")]
    UnknownGarmentClass {
        /// The class as written.
        class: String,
        /// The image id.
        id: String,
        /// The file.
        file: String,
    },
    /// A landmark class that is not in the set's taxonomy.
    #[error("unknown landmark class \"{class}\" in image \"{id}\" in {file}")]
    UnknownLandmarkClass {
        /// The class as written.
        class: String,
        /// The image id.
        id: String,
        /// The file.
        file: String,
    },
    /// A coordinate or score is NaN or infinite.
    #[error("{what} is not a finite number in image \"{id}\" in {file}")]
    NonFinite {
        /// Which number, e.g. `garment box` or `landmark 2 (crotch) x`.
        what: String,
        /// The image id.
        id: String,
        /// The file.
        file: String,
    },
    /// A garment box with `x2 < x1` or `y2 < y1`.
    #[error("garment box {box_px:?} has x2 < x1 or y2 < y1 in image \"{id}\" in {file}")]
    InvertedBox {
        /// The box as written, `[x1, y1, x2, y2]`.
        box_px: [f64; 4],
        /// The image id.
        id: String,
        /// The file.
        file: String,
    },
    /// An image's frame (`width_px`, `height_px`) is implausible or half given.
    #[error("image frame {frame} in image \"{id}\" in {file}")]
    BadFrame {
        /// What is wrong with it.
        frame: String,
        /// The image id.
        id: String,
        /// The file.
        file: String,
    },
    /// A coordinate or score outside its plausible range.
    #[error(
        "{what} is {value}, outside the plausible range [{}, {}] in image \"{id}\" in {file}",
        allowed.0,
        allowed.1
    )]
    Implausible {
        /// Which value.
        what: String,
        /// The value.
        value: f64,
        /// The accepted `(min, max)`.
        allowed: (f64, f64),
        /// The image id.
        id: String,
        /// The file.
        file: String,
    },
    /// A ground-truth landmark written twice.
    #[error(
        "ground-truth landmark {class} at ({x}, {y}) is written twice in image \"{id}\" in {file}"
    )]
    DuplicateLandmark {
        /// Its class.
        class: String,
        /// Its x, pixels.
        x: f64,
        /// Its y, pixels.
        y: f64,
        /// The image id.
        id: String,
        /// The file.
        file: String,
    },
    /// A prediction in another frame than its ground truth.
    #[error(
        "predictions are in a {} x {} px frame but the ground truth is in {} x {} px in image \"{id}\" in {file}",
        prediction.0, prediction.1, ground_truth.0, ground_truth.1
    )]
    FrameMismatch {
        /// The prediction's `(width_px, height_px)`.
        prediction: (f64, f64),
        /// The ground truth's.
        ground_truth: (f64, f64),
        /// The image id.
        id: String,
        /// The file.
        file: String,
    },
    /// A ground-truth image without a garment.
    #[error("ground-truth image \"{id}\" has no garment in {file}")]
    MissingGtGarment {
        /// The image id.
        id: String,
        /// The file.
        file: String,
    },
    /// A predicted landmark without a score (scores rank the predictions for AP).
    #[error("predicted landmark {index} ({class}) has no score in image \"{id}\" in {file}")]
    MissingLandmarkScore {
        /// Position of the landmark in the image's list (0-based).
        index: usize,
        /// Its class.
        class: String,
        /// The image id.
        id: String,
        /// The file.
        file: String,
    },
    /// A prediction for an image that the ground truth does not have.
    #[error("prediction for image \"{id}\" which is not in the ground truth in {file}")]
    ImageNotInGt {
        /// The image id.
        id: String,
        /// The prediction file.
        file: String,
    },
    /// The ground truth has no images, so no error rate is defined.
    #[error("the ground truth has no images in {file}")]
    EmptyGroundTruth {
        /// The file.
        file: String,
    },
    /// A per-anchor prediction file ([`crate::original::AnchorSet`]) that cannot be scored.
    #[error("{reason} in image \"{id}\" in {file}")]
    BadAnchors {
        /// The image id (empty for the grid).
        id: String,
        /// What is wrong.
        reason: String,
        /// The file.
        file: String,
    },
    /// An [`crate::EvalConfig`] value that makes no sense.
    #[error("invalid evaluation config: {reason}")]
    InvalidConfig {
        /// What is wrong.
        reason: String,
    },
    /// A landmark class to leave out of PCK ([`crate::pck::PckRule::exclude`]) that the
    /// ground truth's taxonomy does not have.
    #[error(
        "pck cannot leave out {name:?}: no landmark class of taxonomy {taxonomy:?} has that name"
    )]
    UnknownPckClass {
        /// The name given.
        name: String,
        /// The ground truth's taxonomy.
        taxonomy: String,
    },
}
