//! The local executor: the runs on this machine, `--jobs` at a time.

use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};

use super::TrainJob;
use crate::{Ctx, exec};

/// Runs the jobs, `ctx.jobs` at a time. With one job at a time the run prints its progress
/// bar; with several, each gets `cores / jobs` threads, runs quietly and writes its epoch
/// lines to `RUN.train.log` beside the run folder. Threads change no result (the training
/// curve is the same whatever the thread count), only the wall time.
pub fn run_train_jobs(ctx: &Ctx, jobs: Vec<TrainJob>) -> Result<()> {
    if ctx.jobs <= 1 || jobs.len() <= 1 {
        for job in jobs {
            let t = Instant::now();
            println!("== {}", job.stage);
            exec(ctx, "garm", &job.args)?;
            println!(
                "== {}: done in {:.1} s",
                job.stage,
                t.elapsed().as_secs_f64()
            );
        }
        return Ok(());
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = (cores / ctx.jobs).max(1);
    let queue = std::sync::Mutex::new(std::collections::VecDeque::from(jobs));
    let failed = std::sync::Mutex::new(Vec::<String>::new());
    std::thread::scope(|scope| {
        for _ in 0..ctx.jobs {
            scope.spawn(|| {
                loop {
                    let Some(job) = queue.lock().expect("queue").pop_front() else {
                        return;
                    };
                    if !failed.lock().expect("failures").is_empty() {
                        return;
                    }
                    let log_path = job.run.with_extension("train.log");
                    let mut args = vec!["--threads".to_string(), threads.to_string()];
                    args.extend(job.args.iter().cloned());
                    args.push("--quiet".into());
                    println!(
                        "== {} ({threads} threads, log {})",
                        job.stage,
                        log_path.display()
                    );
                    let t = Instant::now();
                    let result = std::fs::File::create(&log_path)
                        .with_context(|| format!("cannot create {}", log_path.display()))
                        .and_then(|log| {
                            let err = log.try_clone()?;
                            Command::new(ctx.bin.join("garm"))
                                .args(&args)
                                .current_dir(&ctx.root)
                                .stdout(log)
                                .stderr(err)
                                .status()
                                .context("cannot run garm")
                        });
                    match result {
                        Ok(status) if status.success() => println!(
                            "== {}: done in {:.1} s",
                            job.stage,
                            t.elapsed().as_secs_f64()
                        ),
                        Ok(status) => failed.lock().expect("failures").push(format!(
                            "{} failed ({status}), see {}",
                            job.stage,
                            log_path.display()
                        )),
                        Err(e) => failed
                            .lock()
                            .expect("failures")
                            .push(format!("{}: {e:#}", job.stage)),
                    }
                }
            });
        }
    });
    let failed = failed.into_inner().expect("failures");
    if !failed.is_empty() {
        bail!("{}", failed.join("; "));
    }
    Ok(())
}
