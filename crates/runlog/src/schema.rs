//! Topics, schema names and the JSON Schema documents stored in the MCAP schema records.
//!
//! The `foxglove.*` documents follow Foxglove's published JSON schemas (field names, types,
//! `required`, `contentEncoding: base64` for image data); the optional provenance fields
//! Foxglove added later (`message_id`, `lineage`) are left out because we never set them.

use std::sync::LazyLock;

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::{Value, json};

use crate::foxglove::{CompressedImage, ImageAnnotations};
use crate::messages::{ClassCounts, TrainLoss, ValMetrics, ValSample};

/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";
/// Schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// Topic of [`TrainLoss`].
pub const TOPIC_TRAIN_LOSS: &str = "/train/loss";
/// Topic of [`ValMetrics`].
pub const TOPIC_VAL_METRICS: &str = "/val/metrics";
/// Topic of [`ValSample`].
pub const TOPIC_VAL_SAMPLE: &str = "/val/sample";
/// Topic of the validation images ([`CompressedImage`]).
pub const TOPIC_VAL_IMAGE: &str = "/val/image";
/// Topic of the validation overlays ([`ImageAnnotations`]).
pub const TOPIC_VAL_ANNOTATIONS: &str = "/val/annotations";
/// Topic of [`ClassCounts`].
pub const TOPIC_CLASS_COUNTS: &str = "/data/class_counts";

/// Name of the metadata record holding every hyperparameter.
pub const METADATA_CONFIG: &str = "config";
/// Name of the metadata record describing the run ([`crate::RunMeta`]).
pub const METADATA_RUN: &str = "run";
/// Name of the metadata record added by each resume.
pub const METADATA_RESUME: &str = "resume";
/// Name of the attachment holding the config file.
pub const ATTACHMENT_CONFIG: &str = "config.json";
/// Media type of the config attachment.
pub const CONFIG_MEDIA_TYPE: &str = "application/json";
/// Name of the attachment holding the `augment.json` of the augmented bundle a run trained
/// on (absent for runs on plain bundles).
pub const ATTACHMENT_AUGMENT: &str = "augment.json";
/// Name of the attachment holding the taxonomy (`garm_taxonomy::Taxonomy` as JSON) of the
/// bundle a run trained on: the classes its names are from. Logs written before runs
/// recorded it are CTU runs.
pub const ATTACHMENT_TAXONOMY: &str = "taxonomy.json";

/// A message type with its own topic and schema.
pub trait Topic: Serialize + DeserializeOwned {
    /// The topic, e.g. `/train/loss`.
    const TOPIC: &'static str;
    /// The schema name, e.g. `garm.TrainLoss`.
    const SCHEMA_NAME: &'static str;
    /// The JSON Schema document, as stored in the schema record.
    fn schema_json() -> &'static str;
}

/// One row of [`TOPICS`].
#[derive(Debug, Clone, Copy)]
pub struct TopicInfo {
    /// The topic.
    pub topic: &'static str,
    /// The schema name.
    pub schema_name: &'static str,
    /// The JSON Schema document.
    pub schema_json: fn() -> &'static str,
}

const fn info<T: Topic>() -> TopicInfo {
    TopicInfo {
        topic: T::TOPIC,
        schema_name: T::SCHEMA_NAME,
        schema_json: T::schema_json,
    }
}

/// Every topic of a run log, in the order the writer registers their channels.
pub const TOPICS: [TopicInfo; 6] = [
    info::<TrainLoss>(),
    info::<ValMetrics>(),
    info::<ValSample>(),
    info::<CompressedImage>(),
    info::<ImageAnnotations>(),
    info::<ClassCounts>(),
];

macro_rules! topic {
    ($ty:ty, $topic:expr, $name:literal, $build:expr) => {
        impl Topic for $ty {
            const TOPIC: &'static str = $topic;
            const SCHEMA_NAME: &'static str = $name;
            fn schema_json() -> &'static str {
                static DOC: LazyLock<String> = LazyLock::new(|| {
                    let mut doc: Value = $build;
                    doc["title"] = json!($name);
                    serde_json::to_string_pretty(&doc).expect("a json value always serialises")
                });
                &DOC
            }
        }
    };
}

topic!(TrainLoss, TOPIC_TRAIN_LOSS, "garm.TrainLoss", train_loss());
topic!(
    ValMetrics,
    TOPIC_VAL_METRICS,
    "garm.ValMetrics",
    val_metrics()
);
topic!(ValSample, TOPIC_VAL_SAMPLE, "garm.ValSample", val_sample());
topic!(
    CompressedImage,
    TOPIC_VAL_IMAGE,
    "foxglove.CompressedImage",
    compressed_image()
);
topic!(
    ImageAnnotations,
    TOPIC_VAL_ANNOTATIONS,
    "foxglove.ImageAnnotations",
    image_annotations()
);
topic!(
    ClassCounts,
    TOPIC_CLASS_COUNTS,
    "garm.ClassCounts",
    class_counts()
);

fn object(description: &str, properties: Value) -> Value {
    let required: Vec<&String> = properties
        .as_object()
        .expect("properties is an object")
        .keys()
        .collect();
    json!({
        "type": "object",
        "description": description,
        "properties": properties,
        "required": required,
    })
}

fn titled(title: &str, mut schema: Value) -> Value {
    schema["title"] = json!(title);
    schema
}

fn number(description: &str) -> Value {
    json!({ "type": "number", "description": description })
}

fn integer(description: &str) -> Value {
    json!({ "type": "integer", "minimum": 0, "description": description })
}

fn string(description: &str) -> Value {
    json!({ "type": "string", "description": description })
}

fn number_map(description: &str) -> Value {
    json!({
        "type": "object",
        "additionalProperties": { "type": "number" },
        "description": description,
    })
}

fn array(items: Value, description: &str) -> Value {
    json!({ "type": "array", "items": items, "description": description })
}

fn train_loss() -> Value {
    object(
        "Training loss of one optimisation step",
        json!({
            "epoch": integer("Epoch, numbered from 1"),
            "step": integer("Global optimisation step, from 0"),
            "total": number("Total (weighted) loss"),
            "terms": number_map("Unweighted loss terms by name"),
            "learning_rate": number("Learning rate of the step"),
            "images_per_sec": number("Training throughput, images per second"),
        }),
    )
}

fn val_metrics() -> Value {
    let mut doc = object(
        "Validation metrics after one epoch; errors, AP and PCK are fractions in [0, 1]",
        json!({
            "epoch": integer("Epoch just finished, numbered from 1"),
            "classification_error": number("Share of images with the wrong garment class"),
            "cls_loc_error": number("Share with the wrong class or a box IoU below 0.5"),
            "map_11pt": number("Mean landmark AP, 11-point interpolation"),
            "map_all": number("Mean landmark AP, all-point interpolation"),
            "ap_11pt": number_map("AP per landmark name, 11-point interpolation"),
            "ap_all": number_map("AP per landmark name, all-point interpolation"),
            "pck": number_map("Percentage of correct keypoints by threshold"),
            "images": integer("Number of validation images"),
        }),
    );
    // Optional: logs written before it existed lack it, so it is not in `required`.
    doc["properties"]["duplicates_per_image"] = json!({
        "type": "number",
        "minimum": 0,
        "description": "Duplicate landmark predictions per validation image: per image and \
                        landmark class, the predictions beyond max(1, ground-truth landmarks \
                        of the class), summed, divided by the images (optional)",
    });
    doc["properties"]["original"] = object(
        "The same predictions scored as the GarmNet authors' code scored the paper's \
         tables (optional)",
        json!({
            "cls_loc_error": number("Classification+localization error, xywh boxes read as corners"),
            "map": number("Anchor-ranked landmark mAP over all landmark classes"),
            "ap": number_map("AP per landmark name"),
        }),
    );
    doc["properties"]["per_class"] = object(
        "The same predictions decoded one point per landmark class (at most as many as the \
         predicted garment can have), scored by Pascal VOC (optional)",
        json!({
            "map_11pt": number("Mean landmark AP, 11-point interpolation"),
            "map_all": number("Mean landmark AP, all-point interpolation"),
            "duplicates_per_image": number("Duplicate landmark predictions per validation image"),
        }),
    );
    doc
}

fn box_px(description: &str) -> Value {
    object(
        description,
        json!({
            "x_min": number("Left edge, pixels"),
            "y_min": number("Top edge, pixels"),
            "x_max": number("Right edge, pixels"),
            "y_max": number("Bottom edge, pixels"),
        }),
    )
}

fn val_sample() -> Value {
    let gt_landmark = object(
        "Ground-truth landmark",
        json!({
            "class": string("Landmark name"),
            "x_px": number("Horizontal coordinate, pixels"),
            "y_px": number("Vertical coordinate, pixels"),
        }),
    );
    let pred_landmark = object(
        "Predicted landmark",
        json!({
            "class": string("Landmark name"),
            "x_px": number("Horizontal coordinate, pixels"),
            "y_px": number("Vertical coordinate, pixels"),
            "score": number("Class confidence in [0, 1]"),
        }),
    );
    object(
        "Ground truth and prediction of one validation image, in pixels of the logged image",
        json!({
            "epoch": integer("Epoch after which the prediction was made, numbered from 1"),
            "id": string("Sample id; the frame_id of the matching /val/image"),
            "width_px": integer("Width of the logged image, pixels"),
            "height_px": integer("Height of the logged image, pixels"),
            "gt": object("Ground truth", json!({
                "class": string("Garment class name"),
                "box_px": box_px("Garment box, pixels"),
                "landmarks": array(gt_landmark, "Annotated landmarks"),
            })),
            "pred": object("Prediction", json!({
                "class": string("Predicted garment class name"),
                "score": number("Probability of the predicted class"),
                "box_px": box_px("Predicted garment box, pixels"),
                "landmarks": array(pred_landmark, "Decoded landmarks"),
            })),
        }),
    )
}

fn class_counts() -> Value {
    let mut stage = string("Pipeline stage counted");
    stage["enum"] = json!(["before_balance", "after_balance", "train", "val"]);
    object(
        "Images per garment class at one stage of the data pipeline",
        json!({
            "stage": stage,
            "counts": {
                "type": "object",
                "additionalProperties": { "type": "integer", "minimum": 0 },
                "description": "Images per garment class name",
            },
        }),
    )
}

fn time(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "properties": {
            "sec": { "type": "integer", "minimum": 0 },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 },
        },
        "description": description,
    })
}

fn color(description: &str) -> Value {
    titled(
        "foxglove.Color",
        object(
            description,
            json!({
                "r": number("Red value between 0 and 1"),
                "g": number("Green value between 0 and 1"),
                "b": number("Blue value between 0 and 1"),
                "a": number("Alpha value between 0 and 1"),
            }),
        ),
    )
}

fn point2(description: &str) -> Value {
    titled(
        "foxglove.Point2",
        object(
            description,
            json!({
                "x": number("x coordinate position"),
                "y": number("y coordinate position"),
            }),
        ),
    )
}

fn key_values() -> Value {
    let pair = titled(
        "foxglove.KeyValuePair",
        object(
            "A key with its associated value",
            json!({ "key": string("Key"), "value": string("Value") }),
        ),
    );
    array(
        pair,
        "Additional user-provided metadata associated with the annotation. Keys must be unique.",
    )
}

/// An object whose `required` list is given explicitly (Foxglove's order), for the
/// Foxglove types.
fn foxglove_object(title: &str, description: &str, properties: Value, required: &[&str]) -> Value {
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

fn compressed_image() -> Value {
    foxglove_object(
        "foxglove.CompressedImage",
        "A compressed image",
        json!({
            "timestamp": time("Timestamp of image"),
            "frame_id": string(
                "Frame of reference for the image. The origin of the frame is the optical center \
                 of the camera. +x points to the right in the image, +y points down, and +z \
                 points into the plane of the image."
            ),
            "data": {
                "type": "string",
                "contentEncoding": "base64",
                "description": "Compressed image data",
            },
            "format": string("Image format\n\nSupported values: `jpeg`, `png`, `webp`, `avif`"),
        }),
        &["timestamp", "frame_id", "data", "format"],
    )
}

fn image_annotations() -> Value {
    let annotation_type = json!({
        "title": "foxglove.PointsAnnotationType",
        "description": "Type of points annotation to draw",
        "oneOf": [
            { "title": "UNKNOWN", "const": 0, "description": "Unknown points annotation type" },
            { "title": "POINTS", "const": 1, "description": "Individual points: 0, 1, 2, ..." },
            { "title": "LINE_LOOP", "const": 2,
              "description": "Closed polygon: 0-1, 1-2, ..., (n-1)-n, n-0" },
            { "title": "LINE_STRIP", "const": 3,
              "description": "Connected line segments: 0-1, 1-2, ..., (n-1)-n" },
            { "title": "LINE_LIST", "const": 4,
              "description": "Individual line segments: 0-1, 2-3, 4-5, ..." },
        ],
    });
    let circle = foxglove_object(
        "foxglove.CircleAnnotation",
        "A circle annotation on a 2D image",
        json!({
            "timestamp": time("Timestamp of circle"),
            "position": point2(
                "Center of the circle in 2D image coordinates (pixels).\nThe coordinate uses the \
                 top-left corner of the top-left pixel of the image as the origin."
            ),
            "diameter": number("Circle diameter in pixels"),
            "thickness": number("Line thickness in pixels"),
            "fill_color": color("Fill color"),
            "outline_color": color("Outline color"),
            "metadata": key_values(),
        }),
        &[
            "timestamp",
            "position",
            "diameter",
            "thickness",
            "fill_color",
            "outline_color",
            "metadata",
        ],
    );
    let points = foxglove_object(
        "foxglove.PointsAnnotation",
        "An array of points on a 2D image",
        json!({
            "timestamp": time("Timestamp of annotation"),
            "type": annotation_type,
            "points": array(
                point2("A point representing a position in 2D space"),
                "Points in 2D image coordinates (pixels).\nThese coordinates use the top-left \
                 corner of the top-left pixel of the image as the origin."
            ),
            "outline_color": color("Outline color"),
            "outline_colors": array(
                color("A color in RGBA format"),
                "Per-point colors, if `type` is `POINTS`, or per-segment stroke colors, if \
                 `type` is `LINE_LIST`, `LINE_STRIP` or `LINE_LOOP`."
            ),
            "fill_color": color("Fill color"),
            "thickness": number("Stroke thickness in pixels"),
            "metadata": key_values(),
        }),
        &[
            "timestamp",
            "type",
            "points",
            "outline_color",
            "outline_colors",
            "fill_color",
            "thickness",
            "metadata",
        ],
    );
    let text = foxglove_object(
        "foxglove.TextAnnotation",
        "A text label on a 2D image",
        json!({
            "timestamp": time("Timestamp of annotation"),
            "position": point2(
                "Bottom-left origin of the text label in 2D image coordinates (pixels).\nThe \
                 coordinate uses the top-left corner of the top-left pixel of the image as the \
                 origin."
            ),
            "text": string("Text to display"),
            "font_size": number("Font size in pixels"),
            "text_color": color("Text color"),
            "background_color": color("Background fill color"),
            "metadata": key_values(),
        }),
        &[
            "timestamp",
            "position",
            "text",
            "font_size",
            "text_color",
            "background_color",
            "metadata",
        ],
    );
    foxglove_object(
        "foxglove.ImageAnnotations",
        "Array of annotations for a 2D image",
        json!({
            "circles": array(circle, "Circle annotations"),
            "points": array(points, "Points annotations"),
            "texts": array(text, "Text annotations"),
        }),
        &["circles", "points", "texts"],
    )
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use base64::Engine;

    use super::*;
    use crate::foxglove::{OverlayStyle, Time};
    use crate::messages::{BoxPx, CountStage, GroundTruth, GtLandmark, PredLandmark, Prediction};

    /// Checks `value` against the subset of JSON Schema our documents use; returns the first
    /// violation as `path: problem`.
    fn validate(schema: &Value, value: &Value, path: &str) -> Result<(), String> {
        if let Some(options) = schema.get("oneOf") {
            let matches = options
                .as_array()
                .unwrap()
                .iter()
                .filter(|o| o.get("const") == Some(value))
                .count();
            return if matches == 1 {
                Ok(())
            } else {
                Err(format!("{path}: {value} matches {matches} oneOf options"))
            };
        }
        if let Some(allowed) = schema.get("enum")
            && !allowed.as_array().unwrap().contains(value)
        {
            return Err(format!("{path}: {value} not in enum"));
        }
        let ty = schema["type"].as_str().ok_or(format!("{path}: no type"))?;
        let ok = match ty {
            "object" => value.is_object(),
            "array" => value.is_array(),
            "string" => value.is_string(),
            "number" => value.is_number(),
            "integer" => value.is_u64() || value.is_i64(),
            other => return Err(format!("{path}: unknown type {other}")),
        };
        if !ok {
            return Err(format!("{path}: {value} is not of type {ty}"));
        }
        if let Some(min) = schema.get("minimum")
            && value.as_f64().unwrap() < min.as_f64().unwrap()
        {
            return Err(format!("{path}: {value} below minimum"));
        }
        if let Some(max) = schema.get("maximum")
            && value.as_f64().unwrap() > max.as_f64().unwrap()
        {
            return Err(format!("{path}: {value} above maximum"));
        }
        if schema.get("contentEncoding") == Some(&json!("base64")) {
            base64::engine::general_purpose::STANDARD
                .decode(value.as_str().unwrap())
                .map_err(|e| format!("{path}: not base64: {e}"))?;
        }
        match ty {
            "object" => {
                let obj = value.as_object().unwrap();
                for key in schema
                    .get("required")
                    .and_then(Value::as_array)
                    .into_iter()
                    .flatten()
                {
                    let key = key.as_str().unwrap();
                    if !obj.contains_key(key) {
                        return Err(format!("{path}: missing required {key}"));
                    }
                }
                let props = schema.get("properties").and_then(Value::as_object);
                for (key, v) in obj {
                    let sub = format!("{path}.{key}");
                    match (
                        props.and_then(|p| p.get(key)),
                        schema.get("additionalProperties"),
                    ) {
                        (Some(s), _) => validate(s, v, &sub)?,
                        (None, Some(s)) => validate(s, v, &sub)?,
                        (None, None) => return Err(format!("{sub}: not in the schema")),
                    }
                }
            }
            "array" => {
                for (i, v) in value.as_array().unwrap().iter().enumerate() {
                    validate(&schema["items"], v, &format!("{path}[{i}]"))?;
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn check<T: Topic>(message: &T) {
        let schema: Value = serde_json::from_str(T::schema_json()).unwrap();
        assert_eq!(schema["title"], T::SCHEMA_NAME);
        let value = serde_json::to_value(message).unwrap();
        validate(&schema, &value, T::TOPIC).unwrap();
    }

    fn sample() -> ValSample {
        let b = BoxPx {
            x_min: 1.0,
            y_min: 2.0,
            x_max: 30.0,
            y_max: 40.0,
        };
        ValSample {
            epoch: 2,
            id: "cloA00023".into(),
            width_px: 224,
            height_px: 224,
            gt: GroundTruth {
                class: "pants".into(),
                box_px: b,
                landmarks: vec![GtLandmark {
                    class: "crotch".into(),
                    x_px: 5.0,
                    y_px: 6.0,
                }],
            },
            pred: Prediction {
                class: "pants".into(),
                score: 0.5,
                box_px: b,
                landmarks: vec![PredLandmark {
                    class: "crotch".into(),
                    x_px: 5.5,
                    y_px: 6.5,
                    score: 0.7,
                }],
            },
        }
    }

    #[test]
    fn every_message_type_validates_against_its_schema() {
        check(&TrainLoss {
            epoch: 1,
            step: 3,
            total: 1.5,
            terms: BTreeMap::from([("garment_cls".into(), 0.5)]),
            learning_rate: 1.0,
            images_per_sec: 12.0,
        });
        check(&ValMetrics {
            epoch: 1,
            classification_error: 0.1,
            cls_loc_error: 0.2,
            map_11pt: 0.3,
            map_all: 0.31,
            ap_11pt: BTreeMap::from([("crotch".into(), 0.3)]),
            ap_all: BTreeMap::from([("crotch".into(), 0.31)]),
            pck: BTreeMap::from([("0.1".into(), 0.6)]),
            images: 300,
            duplicates_per_image: Some(0.25),
            original: Some(crate::messages::OriginalMetrics {
                cls_loc_error: 0.43,
                map: 0.2,
                ap: BTreeMap::from([("crotch".into(), 0.25)]),
            }),
            per_class: Some(crate::messages::PerClassMetrics {
                map_11pt: 0.28,
                map_all: 0.27,
                duplicates_per_image: 0.1,
            }),
        });
        check(&sample());
        check(&ClassCounts {
            stage: CountStage::AfterBalance,
            counts: BTreeMap::from([("towel".into(), 12)]),
        });
        check(&CompressedImage {
            timestamp: Time {
                sec: 1_700_000_000,
                nsec: 999_999_999,
            },
            frame_id: "cloA00023".into(),
            data: vec![0, 1, 2, 255],
            format: "png".into(),
        });
        let t = Time { sec: 1, nsec: 0 };
        check(&ImageAnnotations::for_sample(
            &sample(),
            t,
            &OverlayStyle::default(),
        ));
    }

    #[test]
    fn duplicates_per_image_is_optional_in_schema_and_json() {
        let schema: Value = serde_json::from_str(ValMetrics::schema_json()).unwrap();
        let required = schema["required"].as_array().unwrap();
        assert!(required.contains(&json!("images")));
        assert!(!required.contains(&json!("duplicates_per_image")));
        assert_eq!(
            schema["properties"]["duplicates_per_image"]["type"],
            "number"
        );
        // An old message without the field reads as None and validates.
        let old = json!({"epoch": 1, "classification_error": 0.0, "cls_loc_error": 0.5,
                         "map_11pt": 0.3, "map_all": 0.3, "ap_11pt": {}, "ap_all": {},
                         "pck": {}, "images": 10});
        validate(&schema, &old, "old").unwrap();
        let m: ValMetrics = serde_json::from_value(old.clone()).unwrap();
        assert_eq!(m.duplicates_per_image, None);
        assert_eq!(m.per_class, None);
        assert!(!required.contains(&json!("per_class")));
        assert_eq!(m.original, None);
        assert!(!required.contains(&json!("original")));
        // None is left out when writing, so such a message serialises as it was read.
        assert_eq!(serde_json::to_value(&m).unwrap(), old);
        let mut new = old;
        new["duplicates_per_image"] = json!(0.5);
        validate(&schema, &new, "new").unwrap();
        let m: ValMetrics = serde_json::from_value(new).unwrap();
        assert_eq!(m.duplicates_per_image, Some(0.5));
    }

    #[test]
    fn validator_rejects_a_missing_field_and_a_wrong_type() {
        let schema: Value = serde_json::from_str(TrainLoss::schema_json()).unwrap();
        let good = json!({"epoch": 1, "step": 0, "total": 1.0, "terms": {},
                          "learning_rate": 1.0, "images_per_sec": 2.0});
        validate(&schema, &good, "x").unwrap();
        let mut missing = good.clone();
        missing.as_object_mut().unwrap().remove("total");
        assert!(
            validate(&schema, &missing, "x")
                .unwrap_err()
                .contains("total")
        );
        let mut wrong = good;
        wrong["epoch"] = json!(1.5);
        assert!(
            validate(&schema, &wrong, "x")
                .unwrap_err()
                .contains("epoch")
        );
    }

    #[test]
    fn topics_and_schema_names_are_the_documented_ones() {
        let pairs: Vec<(&str, &str)> = TOPICS.iter().map(|t| (t.topic, t.schema_name)).collect();
        assert_eq!(
            pairs,
            [
                ("/train/loss", "garm.TrainLoss"),
                ("/val/metrics", "garm.ValMetrics"),
                ("/val/sample", "garm.ValSample"),
                ("/val/image", "foxglove.CompressedImage"),
                ("/val/annotations", "foxglove.ImageAnnotations"),
                ("/data/class_counts", "garm.ClassCounts"),
            ]
        );
        let image: Value = serde_json::from_str(CompressedImage::schema_json()).unwrap();
        assert_eq!(image["properties"]["data"]["contentEncoding"], "base64");
    }
}
