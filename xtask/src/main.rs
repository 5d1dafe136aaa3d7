//! `cargo xtask`: the command line of the pipeline in the `xtask` library.

use anyhow::Result;
use clap::{Parser, Subcommand};
use xtask::bench::{self, BenchArgs};
use xtask::{
    Pipeline, augment, build_binaries, cargo_build_bins, ceiling, context, import, release_dir,
    report, reproduce, split, synth, train, workspace_root,
};

/// Workspace automation for GarmNet.
#[derive(Parser, Debug)]
#[command(about)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Run every stage: synth (or import of --data), split, augment, ceiling, train x4 x
    /// seeds, real photos (each trained run predicts --real-photos into RUN/real/), report.
    Reproduce(Pipeline),
    /// Make the synthetic CTU dataset of the profile.
    Synth(Pipeline),
    /// Import the CTU tree (synthetic or --data) into a bundle.
    Import(Pipeline),
    /// Split the bundle into train and validation.
    Split(Pipeline),
    /// Make the balanced, noise-augmented bundle for the `ad` ablation.
    Augment(Pipeline),
    /// The detector's ceiling of the profile and of the paper (OUT/ceiling.json).
    Ceiling(Pipeline),
    /// Train the four ablations (x --seeds).
    Train(Pipeline),
    /// Every trained run predicts the real photos (--real-photos; default: the three real
    /// CTU photos of crates/dataset/tests/data/ctu) into RUN/real/; runs without weights
    /// are skipped.
    RealPhotos(Pipeline),
    /// Regenerate the report from the run logs.
    Report(Pipeline),
    /// Speed: `garm bench` against the PyTorch reference, as a Markdown table.
    Bench(BenchArgs),
    /// On a machine with a GPU: build with the wgpu backend, run the GPU tests, and print
    /// `garm bench --backend wgpu` for ResNet-50 at 224 and the quick model.
    GpuCheck,
    /// Check that `--features garm-model/wgpu` changes the features of no crate outside
    /// burn's stack (so the GPU build after the default one does not recompile polars and
    /// most of the graph); exits 1 and names the crates when it does.
    Features,
    /// Check the dependency rules of ARCHITECTURE.md against `cargo metadata`: each
    /// crate depends only on lower layers, eval/runlog/report never reach burn, kernels
    /// never the model or the data, xtask links no workspace crate; exits 1 naming each
    /// broken rule; then that ARCHITECTURE.md has a heading per crate and names no module
    /// that is gone.
    Layers {
        /// First regenerate ARCHITECTURE.md's layer table (between its markers).
        #[arg(long)]
        write: bool,
    },
}

fn main() {
    if let Err(err) = run() {
        eprintln!("error: {err}");
        for cause in err.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(1);
    }
}

fn run() -> Result<()> {
    let cli = Cli::parse();
    let (p, stage): (Pipeline, fn(&xtask::Ctx) -> Result<()>) = match cli.command {
        Cmd::Reproduce(p) => (p, |c| reproduce(c).map(drop)),
        Cmd::Synth(p) => (p, synth),
        Cmd::Import(p) => (p, import),
        Cmd::Split(p) => (p, split),
        Cmd::Augment(p) => (p, augment),
        Cmd::Ceiling(p) => (p, ceiling),
        Cmd::Train(p) => (p, train),
        Cmd::RealPhotos(p) => (p, xtask::real::real_photos),
        Cmd::Report(p) => (p, report),
        Cmd::Bench(args) => return run_bench(&args),
        Cmd::GpuCheck => return xtask::gpu::gpu_check(&workspace_root()),
        Cmd::Features => return xtask::features::check(&workspace_root()),
        Cmd::Layers { write } => return xtask::architecture::check(&workspace_root(), write),
    };
    let ctx = context(&p)?;
    build_binaries(&ctx)?;
    stage(&ctx)
}

fn run_bench(args: &BenchArgs) -> Result<()> {
    let root = workspace_root();
    let bin = match &args.bin_dir {
        Some(dir) => dir.clone(),
        None => {
            cargo_build_bins(&root)?;
            release_dir(&root)
        }
    };
    bench::bench(args, &root, &bin)
}
