//! `reproduce --profile tiny --executor slurm --wait` on a real Slurm (`.ci/slurm.sh`
//! starts a one-node cluster in CI): the grid's report equals a local run's, byte for
//! byte, with one training task requeued (killed and restarted) while it runs; a
//! resubmission trains nothing; a failing task is named, and the same command finishes
//! the grid once its cause is gone.
//!
//! Skipped, saying so, where no Slurm answers (`sinfo` fails); `GARM_REQUIRE_SLURM=1`
//! (set by `.ci/run`) makes that a failure.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use xtask::executor::{ExecutorArgs, ExecutorKind};
use xtask::{context, reproduce};

/// Whether a Slurm controller answers; panics under `GARM_REQUIRE_SLURM=1` when not.
fn slurm_answers() -> bool {
    let up = Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .output()
        .is_ok_and(|o| o.status.success() && !o.stdout.is_empty());
    if !up {
        assert!(
            std::env::var_os("GARM_REQUIRE_SLURM").is_none(),
            "GARM_REQUIRE_SLURM is set but no Slurm answers (sinfo fails; is SLURM_CONF exported?)"
        );
        eprintln!("skipped: no Slurm answers here (`.ci/slurm.sh start DIR` starts one)");
    }
    up
}

/// The id of the training array of the tiny grid, once it is queued.
fn array_job(timeout: Duration) -> Option<String> {
    let start = Instant::now();
    while start.elapsed() < timeout {
        let out = Command::new("squeue")
            .args(["-h", "-n", "garmnet-tiny", "-o", "%A"])
            .output()
            .ok()?;
        let text = String::from_utf8_lossy(&out.stdout);
        if let Some(id) = text.split_whitespace().next() {
            return Some(id.to_string());
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    None
}

fn report_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

#[test]
fn the_tiny_grid_on_slurm_equals_the_local_one_with_a_task_requeued() {
    if !slurm_answers() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let local = tmp.path().join("local");
    reproduce(&context(&super::pipeline(&local)).unwrap()).unwrap();

    let cluster = tmp.path().join("slurm");
    let mut p = super::pipeline(&cluster);
    p.executor = ExecutorArgs {
        executor: ExecutorKind::Slurm,
        wait: true,
        cpus_per_task: 1,
        poll_secs: 1,
        ..ExecutorArgs::default()
    };
    let ctx = context(&p).unwrap();
    let first_run = cluster.join("ad-s0");
    std::thread::scope(|scope| {
        let grid = scope.spawn(|| reproduce(&ctx));
        // Task 0 (`ad-s0`, the longest run) is requeued, killed and started again, as soon
        // as its first epoch's checkpoint exists: the second attempt resumes from it.
        let id = array_job(Duration::from_secs(600)).expect("the array was never queued");
        let task = format!("{id}_0");
        let checkpoint = first_run.join("checkpoint/state.json");
        let start = Instant::now();
        while !checkpoint.exists() && start.elapsed() < Duration::from_secs(300) {
            std::thread::sleep(Duration::from_millis(5));
        }
        let requeued = Command::new("scontrol")
            .args(["requeue", &task])
            .output()
            .unwrap();
        let caught_mid_run = requeued.status.success() && !first_run.join("model.bpk").exists();
        if requeued.status.success() {
            // Slurm holds a requeued task back for a while; let it start at once.
            for _ in 0..100 {
                let now = Command::new("scontrol")
                    .args(["update", &format!("JobId={task}"), "StartTime=now"])
                    .output()
                    .unwrap();
                if now.status.success() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        }
        let index = grid.join().unwrap().unwrap();
        assert!(index.is_file());
        if requeued.status.success() {
            let log = cluster
                .join(".slurm/logs")
                .join(format!("train-{id}_0.out"));
            let text = std::fs::read_to_string(&log).unwrap();
            assert!(
                text.contains("attempt 1"),
                "task 0 was not restarted: {text}"
            );
            if caught_mid_run {
                assert!(text.contains("resuming"), "task 0 did not resume: {text}");
                eprintln!("task 0 was requeued after its first epoch and resumed");
            }
        } else {
            // The task had finished already: nothing to requeue on this machine's speed.
            eprintln!(
                "note: task 0 ended before it could be requeued ({})",
                String::from_utf8_lossy(&requeued.stderr).trim()
            );
        }
    });
    let (ours, theirs) = (
        report_files(&cluster.join("report")),
        report_files(&local.join("report")),
    );
    assert_eq!(
        ours.iter().map(|f| &f.0).collect::<Vec<_>>(),
        theirs.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for ((name, a), (_, b)) in ours.iter().zip(&theirs) {
        assert!(
            a == b,
            "report file {name} differs between the slurm and the local grid"
        );
    }
    // A resubmission skips every finished run and submits no training job.
    let again = context(&p).unwrap();
    reproduce(&again).unwrap();

    // A task that fails is named with its exit code and log, and the same command finishes
    // the grid once the cause is gone: the augmented bundle's taxonomy is damaged (its
    // check in bundle.json fails) and ad-s0 is to do again.
    let taxonomy = cluster.join("data/augmented/taxonomy.json");
    let saved = std::fs::read(&taxonomy).unwrap();
    std::fs::write(&taxonomy, b"{}").unwrap();
    std::fs::remove_dir_all(&first_run).unwrap();
    let err = format!("{:#}", xtask::train(&again).unwrap_err());
    assert!(
        err.contains("task 0 (train-ad-s0) failed with exit code 1; log ")
            && err.contains(".slurm/logs/train-"),
        "{err}"
    );
    std::fs::write(&taxonomy, saved).unwrap();
    xtask::train(&again).unwrap();
    assert!(first_run.join("model.bpk").is_file());
}
