//! `append_resume` keeps the epochs up to the checkpoint and continues the same log.

use garm_runlog::{RunLog, RunLogWriter, RunMeta};

use crate::common::*;

fn resumer() -> RunMeta {
    RunMeta {
        threads: 4,
        start_time_unix_ns: 1_800_000_000_000_000_000,
        ..meta()
    }
}

#[test]
fn resume_drops_later_epochs_and_continues_the_log() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut w = create(&path);
    // An augmented run's second attachment must survive the copy.
    w.attach_json("augment.json", b"{\"hue_sigma\":0.0}")
        .unwrap();
    for epoch in 1..=3 {
        log_epoch(&mut w, epoch, 0.0);
    }
    w.finish().unwrap();
    let before = RunLog::read(&path).unwrap();
    let kept_last_time = before
        .messages
        .iter()
        .filter(|m| m.epoch.is_none_or(|e| e <= 2))
        .map(|m| m.log_time_ns)
        .max()
        .unwrap();
    // Epoch 3: 4 losses + 1 metrics + 2 x 3 image messages.
    let epoch3 = STEPS_PER_EPOCH as usize + 1 + 2 * 3;

    let (mut w, report) =
        RunLogWriter::append_resume(&path, 2, &resumer(), CONFIG_JSON, &config_kv()).unwrap();
    assert_eq!(report.dropped_messages, epoch3);
    assert_eq!(report.kept_messages, before.messages.len() - epoch3);
    assert!(!report.input_truncated);
    assert_eq!(w.last_log_time_ns(), kept_last_time);
    log_epoch(&mut w, 3, 100.0);
    w.finish().unwrap();
    assert!(!dir.path().join("run.mcap.partial").exists());

    let after = RunLog::read(&path).unwrap();
    assert!(!after.truncated);
    assert!(after.warnings.is_empty(), "{:?}", after.warnings);
    let names: Vec<_> = after.metadata.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["config", "run", "resume"]);
    assert_eq!(after.run_meta().unwrap(), meta());
    let resume = after.metadata("resume").unwrap();
    assert_eq!(resume["keep_through_epoch"], "2");
    assert_eq!(resume["dropped_messages"], epoch3.to_string());
    assert_eq!(resume["threads"], "4");
    assert_eq!(after.attachments.len(), 2);
    assert_eq!(after.augment_json(), Some("{\"hue_sigma\":0.0}"));

    // Epochs 1-2 from the old log, epoch 3 only from the resumed process (salt 100).
    let epochs: Vec<u32> = after.val_metrics.iter().map(|m| m.epoch).collect();
    assert_eq!(epochs, [1, 2, 3]);
    let third: Vec<_> = after.train_loss.iter().filter(|l| l.epoch == 3).collect();
    assert_eq!(third.len() as u64, STEPS_PER_EPOCH);
    assert!(third.iter().all(|l| l.terms["landmark_cls"] == 101.0));
    let image_epochs: Vec<u32> = after.val_images.iter().map(|i| i.epoch).collect();
    assert_eq!(image_epochs, [1, 1, 2, 2, 3, 3]);
    assert_eq!(after.val_annotations.len(), 6);
    assert_strictly_increasing(&after);
    // The resumed file is still a valid MCAP for the strict reader.
    let strict = strict_messages(&std::fs::read(&path).unwrap());
    assert_eq!(strict.len(), after.messages.len());
}

#[test]
fn resume_after_a_kill_drops_the_unfinished_epoch() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut w = create(&path);
    log_epoch(&mut w, 1, 0.0);
    // Half of epoch 2 reaches the disk (a mid-epoch flush), then the process dies.
    log_train_steps(&mut w, 2, 0.0);
    w.flush().unwrap();
    let killed = std::fs::read(&path).unwrap();
    w.finish().unwrap();
    std::fs::write(&path, &killed).unwrap();
    let cut = RunLog::read(&path).unwrap();
    assert!(cut.truncated);
    assert_eq!(cut.train_loss.len() as u64, 2 * STEPS_PER_EPOCH);

    let (mut w, report) =
        RunLogWriter::append_resume(&path, 1, &resumer(), CONFIG_JSON, &config_kv()).unwrap();
    assert!(report.input_truncated);
    assert_eq!(report.dropped_messages as u64, STEPS_PER_EPOCH);
    log_epoch(&mut w, 2, 0.0);
    w.finish().unwrap();

    let after = RunLog::read(&path).unwrap();
    assert!(!after.truncated);
    let steps: Vec<u64> = after.train_loss.iter().map(|l| l.step).collect();
    let expected: Vec<u64> = (0..2 * STEPS_PER_EPOCH).collect();
    assert_eq!(steps, expected, "no duplicated steps of epoch 2");
    assert_eq!(after.epochs_done(), Some(2));
    assert_strictly_increasing(&after);
}
