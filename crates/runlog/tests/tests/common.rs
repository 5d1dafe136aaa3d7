//! Fixtures shared by the tests: a run description, messages, and a writer of whole epochs.

use std::collections::BTreeMap;
use std::path::Path;

use garm_runlog::{
    BoxPx, GroundTruth, GtLandmark, PredLandmark, Prediction, RunLog, RunLogWriter, RunMeta,
    TrainLoss, ValMetrics, ValSample,
};

pub const CONFIG_JSON: &str = r#"{"trunk": "resnet18", "epochs": 3, "lr": 1.0}"#;
pub const STEPS_PER_EPOCH: u64 = 4;
pub const IMAGE_IDS: [&str; 2] = ["cloA00023", "cloF00107"];

pub fn meta() -> RunMeta {
    RunMeta {
        ablation: "bridge".into(),
        seed: 42,
        git_commit: Some("0123abcd".into()),
        start_time_unix_ns: 1_700_000_000_000_000_000,
        backend: "flex".into(),
        threads: 2,
        extra: BTreeMap::from([("bundle".into(), "data/synth".into())]),
    }
}

pub fn config_kv() -> BTreeMap<String, String> {
    BTreeMap::from([
        ("trunk".into(), "resnet18".into()),
        ("epochs".into(), "3".into()),
        ("lr".into(), "1.0".into()),
    ])
}

pub fn create(path: &Path) -> RunLogWriter {
    RunLogWriter::create(path, &meta(), CONFIG_JSON, &config_kv()).unwrap()
}

/// Bytes that start like a PNG and contain every byte value, so base64 padding and the
/// characters `+` and `/` are all exercised. `salt` makes images distinct.
pub fn fake_png(salt: u8) -> Vec<u8> {
    let mut bytes = vec![0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
    bytes.extend((0..=255u8).map(|b| b.wrapping_add(salt)));
    bytes.push(salt);
    bytes
}

pub fn train_loss(epoch: u32, step: u64, salt: f64) -> TrainLoss {
    TrainLoss {
        epoch,
        step,
        total: 3.0 / (step as f64 + 1.0) + salt,
        terms: BTreeMap::from([
            ("landmark_cls".into(), 1.0 + salt),
            ("landmark_offset".into(), 0.5),
            ("garment_cls".into(), 0.25),
            ("garment_box".into(), 0.125),
        ]),
        learning_rate: 1.0,
        images_per_sec: 27.8,
    }
}

pub fn val_metrics(epoch: u32) -> ValMetrics {
    let e = f64::from(epoch);
    ValMetrics {
        epoch,
        classification_error: 0.5 / e,
        cls_loc_error: 0.6 / e,
        map_11pt: 0.1 * e,
        map_all: 0.11 * e,
        ap_11pt: BTreeMap::from([("crotch".into(), 0.2 * e), ("top-left".into(), 0.1)]),
        ap_all: BTreeMap::from([("crotch".into(), 0.21 * e), ("top-left".into(), 0.1)]),
        pck: BTreeMap::from([("0.05".into(), 0.3), ("0.1".into(), 0.6)]),
        images: 20,
        duplicates_per_image: Some(0.05 * e),
        original: None,
        per_class: None,
    }
}

pub fn sample(epoch: u32, id: &str) -> ValSample {
    let e = f64::from(epoch);
    ValSample {
        epoch,
        id: id.into(),
        width_px: 224,
        height_px: 224,
        gt: GroundTruth {
            class: "pants".into(),
            box_px: BoxPx {
                x_min: 20.0,
                y_min: 30.0,
                x_max: 200.0,
                y_max: 210.0,
            },
            landmarks: vec![GtLandmark {
                class: "crotch".into(),
                x_px: 110.0,
                y_px: 120.0,
            }],
        },
        pred: Prediction {
            class: "skirt".into(),
            score: 0.5 + 0.1 * e,
            box_px: BoxPx {
                x_min: 22.0,
                y_min: 28.0,
                x_max: 190.0 + e,
                y_max: 205.0,
            },
            landmarks: vec![PredLandmark {
                class: "crotch".into(),
                x_px: 111.0 + e,
                y_px: 119.0,
                score: 0.8,
            }],
        },
    }
}

/// Logs the training losses of `epoch` (steps continue from earlier epochs), `salt` shifts
/// the loss values so rewritten epochs can be told apart.
pub fn log_train_steps(w: &mut RunLogWriter, epoch: u32, salt: f64) {
    let first = u64::from(epoch - 1) * STEPS_PER_EPOCH;
    for step in first..first + STEPS_PER_EPOCH {
        w.log_train_loss(&train_loss(epoch, step, salt)).unwrap();
    }
}

/// Logs a whole epoch (losses, metrics, two validation images) and flushes.
pub fn log_epoch(w: &mut RunLogWriter, epoch: u32, salt: f64) {
    log_train_steps(w, epoch, salt);
    w.log_val_metrics(&val_metrics(epoch)).unwrap();
    for (i, id) in IMAGE_IDS.iter().enumerate() {
        w.log_val_image(&sample(epoch, id), &fake_png(epoch as u8 * 10 + i as u8))
            .unwrap();
    }
    w.flush().unwrap();
}

/// Asserts that log times strictly increase in file order.
pub fn assert_strictly_increasing(log: &RunLog) {
    for pair in log.messages.windows(2) {
        assert!(
            pair[0].log_time_ns < pair[1].log_time_ns,
            "log time {} on {} is not before {} on {}",
            pair[0].log_time_ns,
            pair[0].channel.topic,
            pair[1].log_time_ns,
            pair[1].channel.topic
        );
    }
}

/// Reads `bytes` with the mcap crate's strict reader (CRCs checked, end magic required) and
/// returns `(topic, schema name, schema encoding, message encoding, log time)` per message.
pub fn strict_messages(bytes: &[u8]) -> Vec<(String, String, String, String, u64)> {
    let options = mcap::read::Options::ValidateChunkCrcs.into();
    mcap::MessageStream::new_with_options(bytes, options)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            let schema = m
                .channel
                .schema
                .as_ref()
                .expect("every channel has a schema");
            (
                m.channel.topic.clone(),
                schema.name.clone(),
                schema.encoding.clone(),
                m.channel.message_encoding.clone(),
                m.log_time,
            )
        })
        .collect()
}
