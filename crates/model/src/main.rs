//! `garm`: train the GarmNet ablations, predict on images, export predictions for
//! `garm-eval`, list and recover runs, and benchmark the model.
//!
//! This file is the process around a command (allocator, thread pool, environment);
//! `cli.rs` is the command line, `commands/` one module per command.

mod cli;
mod commands;
mod runs;

use anyhow::{Context, Result, bail};
use clap::Parser;
use garm_model::backend;

use cli::{Cli, Command};

/// Large tensors are reused across training steps instead of being mapped and cleared by
/// the kernel every time (see `garm_kernels::alloc`).
#[global_allocator]
pub(crate) static ALLOC: garm_kernels::alloc::BlockCache =
    garm_kernels::alloc::BlockCache::new(garm_kernels::alloc::DEFAULT_BUDGET);

fn main() -> std::process::ExitCode {
    garm_io::run_main(|| memory_limits_from_env().and_then(|()| run(Cli::parse())))
}

/// `GARM_ALLOC_CACHE_MB` (freed large blocks the allocator keeps, default 3072) and
/// `GARM_CONV_KEEP_MB` (the largest im2col matrix a training convolution keeps for its
/// weight gradient, default 64; 0 rebuilds every one), both in MiB.
fn memory_limits_from_env() -> Result<()> {
    let mib = |name: &str| -> Result<Option<usize>> {
        match std::env::var(name) {
            Err(std::env::VarError::NotPresent) => Ok(None),
            Err(std::env::VarError::NotUnicode(_)) => bail!("{name} is not valid UTF-8"),
            Ok(v) => v
                .trim()
                .parse::<usize>()
                .ok()
                .filter(|mb| mb.checked_shl(20).is_some_and(|b| b >> 20 == *mb))
                .map(Some)
                .with_context(|| format!("{name}={v:?} is not a size in MiB (0 or more)")),
        }
    };
    if let Some(mb) = mib("GARM_ALLOC_CACHE_MB")? {
        ALLOC.set_budget(mb << 20);
    }
    if let Some(mb) = mib("GARM_CONV_KEEP_MB")? {
        garm_kernels::conv::keep::set_limit_bytes(mb << 20);
    }
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    let spin = spin_limit_from_env()?;
    if let Some(n) = cli.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n as usize)
            .build_global()
            .context("cannot set the thread count")?;
    }
    // The command runs on one of the pool's workers, not on the main thread: a parallel
    // kernel called from outside the pool is handed to a worker while the caller sleeps
    // until it is done (two thread switches per call, hundreds of calls per training
    // step); from a worker, the other workers steal parts of it and the caller computes
    // too. Meanwhile the other workers spin for work instead of sleeping between calls
    // (`garm_kernels::spin`). The work is cut by shape either way, so the results are the
    // same bits.
    garm_kernels::spin::with_spinning_workers(spin, || run_command(cli))
}

/// `GARM_SPIN_MS`: how long an idle worker spins for work before it sleeps for the rest
/// of the command (default 1000; 0 never spins).
fn spin_limit_from_env() -> Result<std::time::Duration> {
    match std::env::var("GARM_SPIN_MS") {
        Err(std::env::VarError::NotPresent) => Ok(garm_kernels::spin::DEFAULT_IDLE_LIMIT),
        Err(std::env::VarError::NotUnicode(_)) => bail!("GARM_SPIN_MS is not valid UTF-8"),
        Ok(v) => v
            .trim()
            .parse::<u64>()
            .map(std::time::Duration::from_millis)
            .with_context(|| format!("GARM_SPIN_MS={v:?} is not a number of milliseconds")),
    }
}

fn run_command(cli: Cli) -> Result<()> {
    let device = backend::select(&cli.backend)?;
    match cli.command {
        Command::Train(args) => commands::train::run(args, device),
        Command::Predict(args) => commands::predict::run(args, device),
        Command::Export(args) => commands::export::run(args, device),
        Command::Ceiling(args) => commands::ceiling::run(args),
        Command::Runs { command } => runs::run(command),
        Command::Bench(args) => commands::bench::run(args, device),
    }
}
