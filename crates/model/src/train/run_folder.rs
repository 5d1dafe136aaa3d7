//! The run folder: a fresh one gets its `config.json`, its `taxonomy.json` and the run
//! log's header (metadata, the taxonomy, class counts, the augmentation), a resumed one its weights and optimizer back and the
//! log reopened after its last epoch; then a checkpoint after every epoch and the final
//! weights. A fresh folder is removed again until its first checkpoint exists.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use burn::optim::ModuleOptimizer;
use garm_data::bundle::Bundle;
use garm_data::sample::Split;
use garm_runlog::{ClassCounts, CountStage, RunLogWriter, RunMeta};

use super::checkpoint::{self, LoopState};
use super::config::TrainConfig;
use super::messages::class_counts;
use super::trainer::{TrainError, TrainOptions};
use crate::batch::InputSample;
use crate::model::GarmNet;

/// An open run: its log, where the loop stands, and (until the first checkpoint) the
/// guard that removes a fresh folder again.
pub(super) struct RunFolder {
    /// The run folder.
    pub out: PathBuf,
    /// The run log, open for appending.
    pub writer: RunLogWriter,
    /// Epochs done and optimizer steps taken.
    pub state: LoopState,
    fresh: Option<FreshRun>,
}

/// The run's metadata record.
fn run_meta(
    options: &TrainOptions,
    config: &TrainConfig,
    bundle: &Bundle,
) -> Result<RunMeta, TrainError> {
    let data_tables = super::preflight::data_tables(bundle)?;
    Ok(RunMeta {
        ablation: options.ablation.id().to_string(),
        seed: config.seed,
        git_commit: git_commit(),
        start_time_unix_ns: garm_runlog::now_unix_ns(),
        backend: crate::backend::describe(&options.device),
        threads: rayon::current_num_threads() as u32,
        extra: {
            let mut extra =
                BTreeMap::from([("data".to_string(), options.data.display().to_string())]);
            // How the validation set was drawn (`random`, `stratified`, `unseen-garments`):
            // the report keeps unseen-garment runs apart from the paper's random split.
            if let Some(kind) = bundle.split_kind() {
                extra.insert("split".to_string(), kind.as_str().to_string());
            }
            // What the data was, not only where: resume refuses a bundle re-imported or
            // re-split under the same path.
            extra.insert(super::preflight::DATA_TABLES_KEY.to_string(), data_tables);
            extra
        },
    })
}

/// The class counts of a fresh run's log: training and validation samples, and for an
/// augmented bundle the training photos before balancing and the copies after it, with
/// the exact augmentation attached (so that the report can say how it departs from the
/// paper's without the bundle at hand).
fn log_data_header(
    writer: &mut RunLogWriter,
    bundle: &Bundle,
    train_samples: &[InputSample],
    val_samples: &[InputSample],
) -> Result<(), TrainError> {
    let taxonomy = &bundle.taxonomy;
    writer.log_class_counts(&class_counts(train_samples, CountStage::Train, taxonomy))?;
    writer.log_class_counts(&class_counts(val_samples, CountStage::Val, taxonomy))?;
    if bundle.is_augmented() {
        let path = bundle.dir.join(garm_data::bundle::AUGMENT_FILE);
        let augment_json = garm_io::read::read_bounded(&path, garm_io::read::METADATA_LIMIT_BYTES)
            .map_err(|source| TrainError::Io { source, path })?;
        writer.attach_json(garm_runlog::schema::ATTACHMENT_AUGMENT, &augment_json)?;
        let mut before: BTreeMap<String, u32> = taxonomy
            .garment_names()
            .iter()
            .map(|n| (n.to_string(), 0))
            .collect();
        let mut seen = std::collections::BTreeSet::new();
        for r in bundle.samples_in(Split::Train)? {
            if seen.insert(r.source_id.clone().unwrap_or_else(|| r.id.clone())) {
                *before
                    .get_mut(r.garment_name(taxonomy))
                    .expect("known class") += 1;
            }
        }
        writer.log_class_counts(&ClassCounts {
            stage: CountStage::BeforeBalance,
            counts: before,
        })?;
        writer.log_class_counts(&class_counts(
            train_samples,
            CountStage::AfterBalance,
            taxonomy,
        ))?;
    }
    Ok(())
}

impl RunFolder {
    /// Opens the run of `options`: resumed from its checkpoint (`resume_state`; the
    /// weights and optimizer state are restored into `model` and `optim`) or created.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn open(
        options: &TrainOptions,
        config: &TrainConfig,
        bundle: &Bundle,
        train_samples: &[InputSample],
        val_samples: &[InputSample],
        resume_state: Option<LoopState>,
        model: &mut GarmNet,
        optim: ModuleOptimizer,
    ) -> Result<(RunFolder, ModuleOptimizer), TrainError> {
        let out = &options.out;
        let log_path = out.join("run.mcap");
        let config_json = serde_json::to_string_pretty(config).expect("config serialises");
        let meta = run_meta(options, config, bundle)?;
        match resume_state {
            Some(state) => {
                let optim = checkpoint::restore(out, model, optim)?;
                let (writer, _) = RunLogWriter::append_resume(
                    &log_path,
                    state.epochs_done as u32,
                    &meta,
                    &config_json,
                    &config.flatten(),
                )?;
                let run = RunFolder {
                    out: out.clone(),
                    writer,
                    state,
                    fresh: None,
                };
                Ok((run, optim))
            }
            None => {
                // `create_dir`, not `create_dir_all`: if another process made the folder
                // since the checks, this run stops here and deletes nothing of it.
                match std::fs::create_dir(out) {
                    Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                        return Err(super::preflight::refused(
                            "run folder was created by another process meanwhile; choose \
                             another --out",
                            out,
                        ));
                    }
                    result => result.map_err(|source| TrainError::Io {
                        source,
                        path: out.clone(),
                    })?,
                }
                let fresh = FreshRun::new(out);
                let path = out.join("config.json");
                std::fs::write(&path, &config_json)
                    .map_err(|source| TrainError::Io { source, path })?;
                let taxonomy_json = bundle.taxonomy.to_json();
                let path = out.join(super::TAXONOMY_FILE);
                std::fs::write(&path, &taxonomy_json)
                    .map_err(|source| TrainError::Io { source, path })?;
                let mut writer =
                    RunLogWriter::create(&log_path, &meta, &config_json, &config.flatten())?;
                writer.attach_json(
                    garm_runlog::schema::ATTACHMENT_TAXONOMY,
                    taxonomy_json.as_bytes(),
                )?;
                log_data_header(&mut writer, bundle, train_samples, val_samples)?;
                writer.flush()?;
                let state = LoopState {
                    epochs_done: 0,
                    global_step: 0,
                };
                let run = RunFolder {
                    out: out.clone(),
                    writer,
                    state,
                    fresh: Some(fresh),
                };
                Ok((run, optim))
            }
        }
    }

    /// After epoch `epochs_done`: the checkpoint, the log flushed, and a fresh folder
    /// kept from now on.
    pub(super) fn checkpoint(
        &mut self,
        epochs_done: usize,
        model: &GarmNet,
        optim: &ModuleOptimizer,
    ) -> Result<(), TrainError> {
        self.state.epochs_done = epochs_done;
        checkpoint::save(&self.out, model, optim, self.state)?;
        self.writer.flush()?;
        if let Some(run) = self.fresh.take() {
            run.keep();
        }
        Ok(())
    }

    /// Ends this invocation: the final weights (`model.bpk`) once all `epochs` are done,
    /// and the log closed.
    pub(super) fn finish(self, model: &GarmNet, epochs: usize) -> Result<LoopState, TrainError> {
        if self.state.epochs_done == epochs {
            checkpoint::save_model(model, &self.out.join("model.bpk"))?;
        }
        self.writer.finish()?;
        Ok(self.state)
    }
}

/// The commit of the working directory, when it is a git checkout.
fn git_commit() -> Option<String> {
    let out = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
}

/// A run folder created by this invocation: removed on drop (and on Ctrl-C) unless
/// [`FreshRun::keep`] was called once the first checkpoint exists.
struct FreshRun {
    path: PathBuf,
    keep: bool,
}

impl FreshRun {
    fn new(path: &Path) -> FreshRun {
        garm_io::interrupt::register(path);
        FreshRun {
            path: path.to_path_buf(),
            keep: false,
        }
    }

    fn keep(mut self) {
        self.keep = true;
        garm_io::interrupt::unregister(&self.path);
    }
}

impl Drop for FreshRun {
    fn drop(&mut self) {
        if !self.keep {
            let _ = std::fs::remove_dir_all(&self.path);
            garm_io::interrupt::unregister(&self.path);
        }
    }
}
