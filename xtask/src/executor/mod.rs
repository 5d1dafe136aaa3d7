//! Where the training runs of a grid go: this machine, `--jobs` at a time (`local.rs`), or
//! a Slurm cluster, one job-array task per run and the report as a dependent job
//! (`slurm.rs`). Nothing else in the workspace knows about either: the stages before
//! training run here in both cases, and every run writes the same run folder.

pub mod local;
pub mod slurm;

use std::path::PathBuf;

use clap::{Args, ValueEnum};

/// The executor a reproduction trains with (`--executor`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum ExecutorKind {
    /// This machine, `--jobs` runs at a time.
    #[default]
    Local,
    /// A Slurm cluster: `sbatch` a job array of the runs and a dependent report job.
    Slurm,
}

/// The executor options of `cargo xtask reproduce` and `cargo xtask train`.
#[derive(Args, Debug, Clone)]
pub struct ExecutorArgs {
    /// Where the training runs go: `local` (this machine) or `slurm` (one task of a Slurm
    /// job array per run, submitted with sbatch from a login node; the run folders and
    /// the report land in --out, which must be on a filesystem the nodes share).
    #[arg(long, value_enum, default_value = "local")]
    pub executor: ExecutorKind,
    /// Slurm partition of the jobs (sbatch --partition); default: the cluster's.
    #[arg(long)]
    pub partition: Option<String>,
    /// Time limit of each training task (sbatch --time, e.g. 02:00:00).
    #[arg(long)]
    pub time: Option<String>,
    /// CPU cores of each training task (sbatch --cpus-per-task); the run uses them all.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub cpus_per_task: u32,
    /// Generic resources of each training task (sbatch --gres, e.g. gpu:1 for
    /// --backend wgpu or cuda).
    #[arg(long)]
    pub gres: Option<String>,
    /// One more sbatch argument for every job, as written (repeatable: --sbatch-arg
    /// --account=lab --sbatch-arg --qos=short).
    #[arg(long = "sbatch-arg", value_name = "ARG", allow_hyphen_values = true)]
    pub sbatch_args: Vec<String>,
    /// Write the batch scripts under OUT/.slurm and print the sbatch commands, without
    /// submitting anything.
    #[arg(long)]
    pub dry_run: bool,
    /// Block until the report job has ended, then exit with the grid's status (which
    /// task failed, and its log).
    #[arg(long)]
    pub wait: bool,
    /// Seconds between two looks at the queue with --wait.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=3600))]
    pub poll_secs: u64,
}

impl Default for ExecutorArgs {
    /// The command line's defaults: local, 2 cores a task, a look at the queue every 10 s.
    fn default() -> Self {
        ExecutorArgs {
            executor: ExecutorKind::Local,
            partition: None,
            time: None,
            cpus_per_task: 2,
            gres: None,
            sbatch_args: Vec::new(),
            dry_run: false,
            wait: false,
            poll_secs: 10,
        }
    }
}

impl ExecutorArgs {
    /// Options given that only the Slurm executor reads are refused with `local`.
    pub fn check(&self) -> anyhow::Result<()> {
        if self.executor == ExecutorKind::Local {
            let slurm_only = [
                ("--partition", self.partition.is_some()),
                ("--time", self.time.is_some()),
                ("--gres", self.gres.is_some()),
                ("--sbatch-arg", !self.sbatch_args.is_empty()),
                ("--dry-run", self.dry_run),
                ("--wait", self.wait),
            ];
            if let Some((flag, _)) = slurm_only.iter().find(|(_, given)| *given) {
                anyhow::bail!("{flag} is an option of --executor slurm");
            }
        }
        Ok(())
    }
}

/// One training run the `train` stage still has to do.
#[derive(Debug, Clone)]
pub struct TrainJob {
    /// The stage name (`train-base-s0`).
    pub stage: String,
    /// The run folder.
    pub run: PathBuf,
    /// `garm`'s arguments, `--resume` included when the run continues.
    pub args: Vec<String>,
}
