//! A log cut at any byte (SIGKILL) still yields every flushed epoch; `recover` repairs it.

use std::path::Path;

use garm_runlog::{RunLog, RunLogError, recover};

use crate::common::*;

struct Written {
    /// The finished file: 3 flushed epochs, then half of epoch 4 and `finish`.
    bytes: Vec<u8>,
    /// File size after `create` (index 0) and after the flush of epoch k (index k).
    flushed: Vec<usize>,
    /// The file as it was on disk before epoch 4 reached it (as a SIGKILL would leave it).
    killed: Vec<u8>,
}

fn write_three_and_a_half_epochs(path: &Path) -> Written {
    let size = || std::fs::metadata(path).unwrap().len() as usize;
    let mut w = create(path);
    let mut flushed = vec![size()];
    for epoch in 1..=3 {
        log_epoch(&mut w, epoch, 0.0);
        flushed.push(size());
    }
    log_train_steps(&mut w, 4, 0.0);
    w.log_val_image(&sample(4, IMAGE_IDS[0]), &fake_png(40))
        .unwrap();
    let killed = std::fs::read(path).unwrap();
    w.finish().unwrap();
    Written {
        bytes: std::fs::read(path).unwrap(),
        flushed,
        killed,
    }
}

/// The messages of `log` identified by log time and payload.
fn fingerprint(log: &RunLog) -> Vec<(u64, Vec<u8>)> {
    log.messages
        .iter()
        .map(|m| (m.log_time_ns, m.data.clone()))
        .collect()
}

#[test]
fn a_log_killed_mid_epoch_reads_back_the_flushed_epochs() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let written = write_three_and_a_half_epochs(&path);
    assert_eq!(written.killed.len(), written.flushed[3]);
    let log = RunLog::from_bytes(&written.killed).unwrap();
    assert!(log.truncated);
    assert!(log.stop_reason.is_some());
    assert_eq!(log.epochs_done(), Some(3));
    assert_eq!(log.train_loss.len() as u64, 3 * STEPS_PER_EPOCH);
    assert_eq!(log.val_images.len(), 3 * IMAGE_IDS.len());
    assert_eq!(log.run_meta().unwrap(), meta());
}

#[test]
fn every_cut_yields_the_epochs_flushed_before_it_and_never_fails() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let written = write_three_and_a_half_epochs(&path);
    let full = RunLog::from_bytes(&written.bytes).unwrap();
    assert!(!full.truncated);
    assert_eq!(full.train_loss.len() as u64, 4 * STEPS_PER_EPOCH);
    let full_messages = fingerprint(&full);

    let len = written.bytes.len();
    // Every 17th byte of the data written before epoch 4, every 89th byte after it (the
    // epoch-4 chunk and the summary), plus every flush boundary and its neighbours.
    let dense_end = written.flushed[3] + 500;
    let mut cuts: Vec<usize> = (0..=len)
        .filter(|c| (c % 17 == 0 && *c <= dense_end) || c % 89 == 0)
        .collect();
    for &f in &written.flushed {
        cuts.extend([f - 1, f, f + 1]);
    }
    cuts.push(len);
    for cut in cuts {
        let log = RunLog::from_bytes(&written.bytes[..cut])
            .unwrap_or_else(|e| panic!("cut at {cut}: {e}"));
        assert_eq!(log.truncated, cut < len, "cut at {cut}");
        // The epochs whose flush reached the disk before the cut.
        let flushed_epochs = written.flushed.iter().filter(|&&f| f <= cut).count();
        if flushed_epochs >= 1 {
            assert_eq!(log.config(), Some(&config_kv()), "cut at {cut}");
            assert_eq!(log.config_json(), Some(CONFIG_JSON), "cut at {cut}");
        }
        let epochs = flushed_epochs.saturating_sub(1) as u32;
        assert!(log.epochs_done().unwrap_or(0) >= epochs, "cut at {cut}");
        let count = |e: u32| log.train_loss.iter().filter(|l| l.epoch == e).count() as u64;
        for e in 1..=epochs {
            assert_eq!(count(e), STEPS_PER_EPOCH, "epoch {e}, cut at {cut}");
            let images = log.val_images.iter().filter(|i| i.epoch == e).count();
            assert_eq!(images, IMAGE_IDS.len(), "epoch {e}, cut at {cut}");
        }
        // What is read is exactly a prefix of the complete log, never garbage.
        let got = fingerprint(&log);
        assert_eq!(got[..], full_messages[..got.len()], "cut at {cut}");
        assert!(log.warnings.is_empty(), "cut at {cut}: {:?}", log.warnings);
    }
}

#[test]
fn recover_turns_a_cut_log_into_a_complete_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let written = write_three_and_a_half_epochs(&path);
    // Mid epoch 4 (lost), inside the summary section (all data kept), and at the end.
    let cuts = [
        written.flushed[3] + (written.bytes.len() - written.flushed[3]) / 3,
        written.bytes.len() - 40,
        written.bytes.len(),
    ];
    for (i, cut) in cuts.into_iter().enumerate() {
        let input = dir.path().join(format!("cut{i}.mcap"));
        let output = dir.path().join(format!("fixed{i}.mcap"));
        std::fs::write(&input, &written.bytes[..cut]).unwrap();
        let cut_log = RunLog::read(&input).unwrap();

        let report = recover(&input, &output).unwrap();
        assert_eq!(report.input_truncated, cut < written.bytes.len());
        assert_eq!(report.messages, cut_log.messages.len());
        assert_eq!(report.epochs_done, Some(3));

        let bytes = std::fs::read(&output).unwrap();
        let strict = strict_messages(&bytes);
        assert_eq!(strict.len(), cut_log.messages.len());
        assert!(mcap::Summary::read(&bytes).unwrap().is_some());
        let fixed = RunLog::from_bytes(&bytes).unwrap();
        assert!(!fixed.truncated, "{:?}", fixed.stop_reason);
        assert_eq!(fingerprint(&fixed), fingerprint(&cut_log));
        assert_eq!(fixed.metadata, cut_log.metadata);
        assert_eq!(fixed.attachments, cut_log.attachments);
        assert_eq!(fixed.val_images, cut_log.val_images);
        assert!(!dir.path().join(format!("fixed{i}.mcap.partial")).exists());
    }
    let exists = recover(&path, &dir.path().join("fixed0.mcap")).unwrap_err();
    assert!(
        matches!(exists, RunLogError::OutputExists { .. }),
        "{exists}"
    );
}

#[test]
fn recover_refuses_empty_and_headerless_files_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("run.mcap");
    let written = write_three_and_a_half_epochs(&full);
    let cases: [(&str, &[u8], &str); 3] = [
        ("empty.mcap", &[], "nothing to recover: the file is empty"),
        (
            "magic.mcap",
            mcap::MAGIC,
            "nothing to recover: the file has no mcap header record",
        ),
        (
            "cut-header.mcap",
            &written.bytes[..mcap::MAGIC.len() + 5],
            "nothing to recover: the file has no mcap header record",
        ),
    ];
    for (name, bytes, want) in cases {
        let input = dir.path().join(name);
        std::fs::write(&input, bytes).unwrap();
        let output = dir.path().join(format!("fixed-{name}"));
        let err = recover(&input, &output).unwrap_err();
        assert!(
            matches!(err, RunLogError::NothingToRecover { .. }),
            "{name}: {err}"
        );
        assert_eq!(err.to_string(), format!("{want} {}", input.display()));
        assert!(!output.exists(), "{name}: an output was written");
        assert!(!dir.path().join(format!("fixed-{name}.partial")).exists());
    }
    // The first complete header is enough: a log cut just after it recovers (empty).
    assert!(
        RunLog::from_bytes(&written.bytes[..written.flushed[0]])
            .unwrap()
            .has_header
    );
}

/// Seeded truncations and byte flips of a valid log: each read gives the documented
/// recovery (every record of the intact, CRC-checked chunks, `truncated` set when reading
/// stopped early) or the clean `not an mcap file` error, never a panic or a hang; and a
/// flip never yields a message that the intact log does not have.
#[test]
fn damaged_logs_read_back_cleanly_never_panic() {
    use rand::{Rng, SeedableRng};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let written = write_three_and_a_half_epochs(&path);
    let intact = fingerprint(&RunLog::from_bytes(&written.bytes).unwrap());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x3ca9);
    let start = std::time::Instant::now();
    for case in 0..40 {
        let mut bytes = written.bytes.clone();
        let what = if case % 2 == 0 {
            let cut = rng.random_range(0..bytes.len());
            bytes.truncate(cut);
            format!("cut at {cut}")
        } else {
            let at = rng.random_range(0..bytes.len());
            let mask = rng.random_range(1..=255u8);
            bytes[at] ^= mask;
            format!("byte {at} xor {mask:#04x}")
        };
        let read = std::panic::catch_unwind(|| RunLog::from_bytes(&bytes));
        match read {
            Err(_) => panic!("case {case} ({what}): the reader panicked"),
            Ok(Err(e)) => assert!(
                matches!(e, RunLogError::NotMcap { .. }),
                "case {case} ({what}): {e}"
            ),
            Ok(Ok(log)) => {
                for m in fingerprint(&log) {
                    assert!(
                        intact.contains(&m),
                        "case {case} ({what}): a message not in the intact log at {}",
                        m.0
                    );
                }
                if case % 2 == 0 {
                    assert!(
                        log.truncated,
                        "case {case} ({what}): a cut log reads as complete"
                    );
                }
            }
        }
        assert!(
            start.elapsed().as_secs() < 20,
            "case {case} ({what}): reading takes too long"
        );
    }
}
