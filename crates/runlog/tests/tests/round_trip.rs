//! Write every topic, read it back with this crate and with the mcap crate's strict reader.

use std::collections::BTreeMap;

use garm_runlog::{
    ClassCounts, CountStage, ImageAnnotations, OverlayStyle, PointsAnnotationType, RunLog,
    RunLogError, TOPICS, Time,
};

use garm_runlog::schema::ATTACHMENT_AUGMENT;

use crate::common::*;

#[test]
fn every_topic_metadata_and_attachment_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut w = create(&path);
    let before = ClassCounts {
        stage: CountStage::BeforeBalance,
        counts: BTreeMap::from([("pants".into(), 10), ("towel".into(), 3)]),
    };
    let after = ClassCounts {
        stage: CountStage::AfterBalance,
        counts: BTreeMap::from([("pants".into(), 10), ("towel".into(), 18)]),
    };
    w.log_class_counts(&before).unwrap();
    w.log_class_counts(&after).unwrap();
    let augment = br#"{"noise_sigma":10.0,"hue_mode":"hsv","hue_sigma":0.0}"#;
    w.attach_json(ATTACHMENT_AUGMENT, augment).unwrap();
    log_epoch(&mut w, 1, 0.0);
    log_epoch(&mut w, 2, 0.0);
    w.finish().unwrap();

    let log = RunLog::read(&path).unwrap();
    assert!(!log.truncated, "{:?}", log.stop_reason);
    assert!(log.warnings.is_empty(), "{:?}", log.warnings);

    assert_eq!(log.config(), Some(&config_kv()));
    assert_eq!(log.run_meta().unwrap(), meta());
    let attachment = log.attachment("config.json").unwrap();
    assert_eq!(attachment.media_type, "application/json");
    assert_eq!(log.config_json(), Some(CONFIG_JSON));
    assert_eq!(log.augment_json().map(str::as_bytes), Some(&augment[..]));
    assert_eq!(
        log.attachment(ATTACHMENT_AUGMENT).unwrap().media_type,
        "application/json"
    );

    assert_eq!(log.class_counts, [before, after]);
    let expected_losses: Vec<_> = (1..=2)
        .flat_map(|epoch| {
            let first = u64::from(epoch - 1) * STEPS_PER_EPOCH;
            (first..first + STEPS_PER_EPOCH).map(move |step| train_loss(epoch, step, 0.0))
        })
        .collect();
    assert_eq!(log.train_loss, expected_losses);
    assert_eq!(log.val_metrics, [val_metrics(1), val_metrics(2)]);
    assert_eq!(log.epochs_done(), Some(2));
    assert_eq!(log.final_metrics(), Some(&val_metrics(2)));

    let samples: Vec<_> = (1..=2)
        .flat_map(|e| IMAGE_IDS.iter().map(move |id| sample(e, id)))
        .collect();
    assert_eq!(log.val_samples, samples);

    // Images: the PNG bytes survive the base64 round trip, and each image got the epoch and
    // id of its sample.
    assert_eq!(log.val_images.len(), 4);
    for (i, image) in log.val_images.iter().enumerate() {
        let epoch = 1 + i as u32 / 2;
        let k = i % 2;
        assert_eq!((image.epoch, image.id.as_str()), (epoch, IMAGE_IDS[k]));
        assert_eq!(image.format, "png");
        assert_eq!(image.data, fake_png(epoch as u8 * 10 + k as u8));
    }
    assert_eq!(log.val_annotations.len(), 4);
    for (a, s) in log.val_annotations.iter().zip(&samples) {
        assert_eq!((a.epoch, &a.id), (s.epoch, &s.id));
        let boxes: Vec<_> = a.annotations.points.iter().map(|p| p.kind).collect();
        assert_eq!(boxes[..2], [PointsAnnotationType::LineLoop; 2]);
        let stamp = a.annotations.points[0].timestamp;
        let expected = ImageAnnotations::for_sample(s, stamp, &OverlayStyle::default());
        assert_eq!(a.annotations, expected);
    }
    assert_strictly_increasing(&log);
}

#[test]
fn the_file_is_a_valid_mcap_for_the_strict_reader() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut w = create(&path);
    log_epoch(&mut w, 1, 0.0);
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();

    let messages = strict_messages(&bytes);
    // 4 losses, 1 metrics message, 2 x (sample, image, annotations).
    assert_eq!(messages.len(), 4 + 1 + 2 * 3);
    for (topic, schema, schema_encoding, message_encoding, _) in &messages {
        let info = TOPICS.iter().find(|t| t.topic == topic).unwrap();
        assert_eq!(schema, info.schema_name);
        assert_eq!(schema_encoding, "jsonschema");
        assert_eq!(message_encoding, "json");
    }
    let times: Vec<u64> = messages.iter().map(|m| m.4).collect();
    assert!(times.windows(2).all(|w| w[0] < w[1]), "{times:?}");

    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    assert_eq!(summary.stats.as_ref().unwrap().message_count, 11);
    let mut topics: Vec<_> = summary.channels.values().map(|c| c.topic.clone()).collect();
    topics.sort();
    let mut expected: Vec<_> = TOPICS.iter().map(|t| t.topic.to_owned()).collect();
    expected.sort();
    assert_eq!(topics, expected);
    for channel in summary.channels.values() {
        let schema = channel.schema.as_ref().unwrap();
        let doc: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(doc["title"], schema.name.as_str(), "{}", channel.topic);
    }
    let metadata: Vec<_> = summary
        .metadata_indexes
        .iter()
        .map(|m| m.name.as_str())
        .collect();
    assert_eq!(metadata, ["config", "run"]);
    let attachments: Vec<_> = summary
        .attachment_indexes
        .iter()
        .map(|a| (a.name.as_str(), a.media_type.as_str()))
        .collect();
    assert_eq!(attachments, [("config.json", "application/json")]);
    let run = mcap::read::metadata(&bytes, &summary.metadata_indexes[1]).unwrap();
    assert_eq!(run.metadata["ablation"], "bridge");
    assert_eq!(run.metadata["git_commit"], "0123abcd");
}

#[test]
fn log_times_are_bumped_to_stay_strictly_increasing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut w = create(&path);
    let loss = train_loss(1, 0, 0.0);
    assert_eq!(w.log_at(100, &loss).unwrap(), 100);
    assert_eq!(w.log_at(100, &loss).unwrap(), 101);
    assert_eq!(w.log_at(50, &loss).unwrap(), 102);
    assert_eq!(w.log_at(1_000, &loss).unwrap(), 1_000);
    // log_val_image: sample at t, image and overlay stamped t but logged at t+1 and t+2.
    w.log_at(2_000, &sample(1, "cloA00001")).unwrap();
    w.log_val_image(&sample(1, "cloA00002"), &fake_png(0))
        .unwrap();
    let t = w.last_log_time_ns() - 2;
    w.finish().unwrap();
    let log = RunLog::read(&path).unwrap();
    let times: Vec<u64> = log.messages.iter().map(|m| m.log_time_ns).collect();
    assert_eq!(times[..5], [100, 101, 102, 1_000, 2_000]);
    assert_eq!(times[5..], [t, t + 1, t + 2]);
    assert_eq!(log.val_images[0].id, "cloA00002");
    let image_json: serde_json::Value = serde_json::from_slice(&log.messages[6].data).unwrap();
    let stamp = Time::from_unix_ns(t);
    assert_eq!(image_json["timestamp"]["sec"], stamp.sec);
    assert_eq!(image_json["timestamp"]["nsec"], stamp.nsec);
}

#[test]
fn create_refuses_an_existing_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    std::fs::write(&path, b"precious").unwrap();
    let err = garm_runlog::RunLogWriter::create(&path, &meta(), CONFIG_JSON, &config_kv())
        .err()
        .unwrap();
    assert!(matches!(err, RunLogError::OutputExists { .. }), "{err}");
    assert_eq!(std::fs::read(&path).unwrap(), b"precious");
}
