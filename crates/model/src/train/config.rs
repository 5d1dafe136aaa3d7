//! The training configuration (`configs/*.json`) and the four ablations of the paper.

use burn::prelude::*;
use serde::{Deserialize, Serialize};

pub use crate::augment::TrainAugment;
use crate::config::GarmNetConfig;
use crate::loss::LossWeights;
use crate::optim::adadelta::AdadeltaConfig;
use crate::optim::adam::FusedAdam;
use crate::train::limits::FieldViolation;

/// The paper's ablations (one definition for training and the report, in
/// `garm-taxonomy`).
pub use garm_taxonomy::Ablation;

/// The model switches of an ablation set on a model configuration.
pub fn apply_ablation(ablation: Ablation, model: GarmNetConfig) -> GarmNetConfig {
    model
        .with_bridge(ablation.has_bridge())
        .with_spatial_constraint(ablation.has_spatial_constraint())
}

/// The optimizer and its learning rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum OptimizerConfig {
    /// Adadelta (the paper: learning rate 1.0).
    Adadelta {
        /// Learning rate.
        learning_rate: f64,
        /// Decay of the running averages.
        rho: f64,
        /// Added inside the square roots.
        epsilon: f64,
    },
    /// Adam (burn's): converges in far fewer steps than Adadelta from random weights, which
    /// is what a CPU-sized run without ImageNet weights needs.
    Adam {
        /// Learning rate.
        learning_rate: f64,
        /// Decay of the first moment.
        beta_1: f32,
        /// Decay of the second moment.
        beta_2: f32,
        /// Added to the denominator.
        epsilon: f32,
    },
}

impl OptimizerConfig {
    /// The learning rate.
    pub fn learning_rate(&self) -> f64 {
        match self {
            OptimizerConfig::Adadelta { learning_rate, .. }
            | OptimizerConfig::Adam { learning_rate, .. } => *learning_rate,
        }
    }

    /// The whole-module optimizer.
    pub fn init(&self) -> burn::optim::ModuleOptimizer {
        match self {
            OptimizerConfig::Adadelta { rho, epsilon, .. } => AdadeltaConfig::new()
                .with_rho(*rho)
                .with_epsilon(*epsilon)
                .init(),
            OptimizerConfig::Adam {
                beta_1,
                beta_2,
                epsilon,
                ..
            } => FusedAdam {
                beta_1: *beta_1,
                beta_2: *beta_2,
                epsilon: *epsilon,
            }
            .init(),
        }
    }
}

/// How the learning rate moves over the run, as a function of the global step only (so a
/// resumed run takes the same steps as an uninterrupted one).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum LrSchedule {
    /// The optimizer's learning rate throughout (the paper).
    Constant,
    /// Cosine decay from the learning rate at step 0 to `final_fraction` of it at the last
    /// step: `lr_t = lr * (f + (1 - f) * (1 + cos(pi * t / T)) / 2)`, `T` the run's steps.
    Cosine {
        /// Share of the learning rate left at the end, in [0, 1].
        final_fraction: f64,
    },
}

impl LrSchedule {
    /// The learning rate of step `step` (from 0) of a run of `total_steps`.
    pub fn at(&self, base: f64, step: u64, total_steps: u64) -> f64 {
        match self {
            LrSchedule::Constant => base,
            LrSchedule::Cosine { final_fraction } => {
                let t = if total_steps <= 1 {
                    1.0
                } else {
                    (step.min(total_steps - 1) as f64) / ((total_steps - 1) as f64)
                };
                let f = *final_fraction;
                base * (f + (1.0 - f) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos()))
            }
        }
    }
}

/// Everything a training run needs besides the data; saved as `config.json` in every run.
#[derive(Config, Debug, PartialEq)]
pub struct TrainConfig {
    /// The network (the ablation switches `bridge` and `spatial_constraint` are set from
    /// the ablation when the run starts).
    pub model: GarmNetConfig,
    /// Images per step (the paper: 30).
    pub batch_size: usize,
    /// Passes over the training split (the paper: 40).
    pub epochs: usize,
    /// Optimizer and learning rate.
    pub optimizer: OptimizerConfig,
    /// Learning-rate schedule over the run (the paper: constant).
    #[config(default = "LrSchedule::Constant")]
    pub lr_schedule: LrSchedule,
    /// Weights of the loss terms.
    pub loss: LossWeights,
    /// Training-time augmentation of the training images (off when absent; not
    /// `garm-data augment`'s bundle-level `augment.json`).
    #[config(default = "TrainAugment::default()")]
    pub train_augment: TrainAugment,
    /// Seed of initialisation, shuffling and background anchor draws.
    #[config(default = 0)]
    pub seed: u64,
    /// Optional torchvision ResNet state dict for the trunk (`.pth` or `.safetensors`).
    #[config(default = "None")]
    pub pretrained: Option<String>,
    /// Background anchors drawn into the landmark classification loss per image, besides
    /// every positive anchor (the paper: 10).
    #[config(default = 10)]
    pub background_per_image: usize,
    /// Minimum landmark probability kept at decoding (the paper: 0.5).
    #[config(default = 0.5)]
    pub score_threshold: f32,
    /// Validation images logged with overlays each epoch.
    #[config(default = 4)]
    pub logged_val_images: usize,
    /// Log the training loss every this many steps (1 = every step).
    #[config(default = 1)]
    pub log_every_steps: usize,
    /// How this configuration departs from the paper's model and schedule, one sentence
    /// each; the report prints them next to the results (empty for the paper profile).
    #[config(default = "Vec::new()")]
    pub departures_from_paper: Vec<String>,
}

/// Error of [`TrainConfig::from_file`].
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Not readable.
    #[error("cannot read config {}: {source}", path.display())]
    Read {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Not a valid config.
    #[error("invalid config ({source}) in {}", path.display())]
    Parse {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
    /// A field outside its allowed range.
    #[error("invalid config: {violation} in {}", path.display())]
    Field {
        /// The field, its value and its range.
        violation: FieldViolation,
        /// The file.
        path: std::path::PathBuf,
    },
    /// Parsed but inconsistent.
    #[error("invalid config: {message} in {}", path.display())]
    Invalid {
        /// What is wrong.
        message: String,
        /// The file.
        path: std::path::PathBuf,
    },
}

impl TrainConfig {
    /// Reads and checks a JSON config file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, ConfigError> {
        let text = garm_io::read::read_metadata(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let config: TrainConfig =
            serde_json::from_str(&text).map_err(|source| ConfigError::Parse {
                path: path.to_path_buf(),
                source,
            })?;
        let raw: serde_json::Value =
            serde_json::from_str(&text).map_err(|source| ConfigError::Parse {
                path: path.to_path_buf(),
                source,
            })?;
        let known = serde_json::to_value(&config).expect("config serialises");
        if let Some(key) = unknown_key("", &raw, &known) {
            return Err(ConfigError::Invalid {
                message: format!("unknown key `{key}`"),
                path: path.to_path_buf(),
            });
        }
        config.check().map_err(|violation| ConfigError::Field {
            violation,
            path: path.to_path_buf(),
        })?;
        Ok(config)
    }

    /// Checks every field against its allowed range ([`crate::train::limits::RULES`]) and
    /// the relations between fields that serde cannot express.
    pub fn check(&self) -> Result<(), FieldViolation> {
        let value = serde_json::to_value(self).expect("config serialises");
        crate::train::limits::check_fields(&value)?;
        let violation = |key: &str, value: String, allowed: String| FieldViolation {
            key: key.to_string(),
            value,
            allowed,
        };
        let s = self.model.image_size;
        if !s.is_multiple_of(16) {
            return Err(violation(
                "model.image_size",
                s.to_string(),
                "a multiple of 16 in [64, 2048]".into(),
            ));
        }
        let box_px = self.model.landmark_box_px;
        if box_px > s as f32 {
            return Err(violation(
                "model.landmark_box_px",
                box_px.to_string(),
                format!("at most model.image_size ({s})"),
            ));
        }
        if self.model.anchor_grid().is_none() {
            return Err(violation(
                "model.image_size",
                s.to_string(),
                format!(
                    "a size that leaves an anchor grid of at least 2 x 2 cells with \
                     detector_stride {} and landmark_box_px {box_px}",
                    self.model.detector_stride
                ),
            ));
        }
        let a = &self.train_augment;
        if a.scale_min > a.scale_max {
            return Err(violation(
                "train_augment.scale_min",
                a.scale_min.to_string(),
                format!("at most train_augment.scale_max ({})", a.scale_max),
            ));
        }
        let l = &self.loss;
        if [
            l.landmark_cls,
            l.landmark_offset,
            l.garment_cls,
            l.garment_box,
        ]
        .iter()
        .all(|w| *w == 0.0)
        {
            return Err(violation(
                "loss",
                "0 for every term".into(),
                "at least one weight above 0".into(),
            ));
        }
        Ok(())
    }

    /// Every hyperparameter as `dotted.key -> value` strings (the run log's `config` record).
    pub fn flatten(&self) -> std::collections::BTreeMap<String, String> {
        let value = serde_json::to_value(self).expect("config serialises");
        let mut out = std::collections::BTreeMap::new();
        super::json_leaves::for_each_leaf("", &value, &mut |key, leaf| {
            let text = match leaf {
                serde_json::Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            out.insert(key, text);
        });
        out
    }
}

/// The first key of `raw` (dotted path) that `known` does not have: a typo in a config
/// file fails loudly instead of being ignored.
fn unknown_key(prefix: &str, raw: &serde_json::Value, known: &serde_json::Value) -> Option<String> {
    let (serde_json::Value::Object(r), serde_json::Value::Object(k)) = (raw, known) else {
        return None;
    };
    r.iter().find_map(|(key, value)| {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        match k.get(key) {
            None => Some(path),
            Some(inner) => unknown_key(&path, value, inner),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &std::path::Path, text: &str) -> std::path::PathBuf {
        let p = dir.join("c.json");
        std::fs::write(&p, text).unwrap();
        p
    }

    /// The committed tiny profile: every key spelled out (burn configs have no implicit
    /// defaults when read from a file, so a preset always states every value).
    const TINY: &str = include_str!("../../../../configs/tiny.json");

    #[test]
    fn the_tiny_preset_parses_and_flattens() {
        let dir = tempfile::tempdir().unwrap();
        let c = TrainConfig::from_file(&write(dir.path(), TINY)).unwrap();
        assert_eq!(c.model.landmark_box_px, 26.0);
        assert_eq!(c.model.grid_size(), 2); // 64/16 - 2
        assert_eq!(c.score_threshold, 0.5);
        assert_eq!(c.loss.garment_box, 1.0);
        assert_eq!(c.flatten()["model.trunk.base_width"], "4");
        assert_eq!(c.flatten()["optimizer.kind"], "adadelta");
    }

    #[test]
    fn unknown_keys_and_bad_values_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let typo = TINY.replace("\"epochs\"", "\"epoch\": 3, \"epochs\"");
        let err = TrainConfig::from_file(&write(dir.path(), &typo))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("unknown key `epoch`") && err.ends_with("c.json"),
            "{err}"
        );
        let nested = TINY.replace("\"image_size\"", "\"imagesize\": 1, \"image_size\"");
        let err = TrainConfig::from_file(&write(dir.path(), &nested))
            .unwrap_err()
            .to_string();
        assert!(err.contains("model.imagesize"), "{err}");
        let missing = TINY.replace("\"seed\": 0,", "");
        let err = TrainConfig::from_file(&write(dir.path(), &missing))
            .unwrap_err()
            .to_string();
        assert!(err.contains("missing field `seed`"), "{err}");
        let odd = TINY.replace("\"image_size\": 64", "\"image_size\": 70");
        let err = TrainConfig::from_file(&write(dir.path(), &odd))
            .unwrap_err()
            .to_string();
        assert!(err.contains("multiple of 16"), "{err}");
    }

    /// Values outside each rule: both sides of an integer range, the open or just-past
    /// ends of a real interval and far beyond them, fractions and negatives for integers,
    /// and a stride that is not offered.
    fn hostile_values(allowed: crate::train::limits::Allowed) -> Vec<serde_json::Value> {
        use crate::train::limits::Allowed;
        use serde_json::json;
        match allowed {
            Allowed::Int { min, max } => {
                let mut v = vec![
                    json!(max + 1),
                    json!(u64::MAX),
                    json!(-1),
                    json!(min as f64 + 0.5),
                ];
                if min > 0 {
                    v.push(json!(min - 1));
                }
                v
            }
            Allowed::Real {
                min,
                min_open,
                max,
                max_open,
            } => {
                let mut v = vec![
                    json!(max * 1.5 + 1.0),
                    json!(-1e300),
                    json!(1e300),
                    json!("1"),
                ];
                v.push(json!(if min_open { min } else { min - 1e-3 }));
                if max_open {
                    v.push(json!(max));
                }
                v
            }
            Allowed::OneOf(_) => vec![json!(12), json!(0), json!(-8)],
            Allowed::Any => Vec::new(),
        }
    }

    #[test]
    fn every_field_of_every_preset_has_a_rule_and_hostile_values_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let presets = [
            ("tiny", TINY),
            ("quick", include_str!("../../../../configs/quick.json")),
            ("paper", include_str!("../../../../configs/paper.json")),
        ];
        for (name, text) in presets {
            let base: serde_json::Value = serde_json::from_str(text).unwrap();
            let parsed = TrainConfig::from_file(&write(dir.path(), text))
                .unwrap_or_else(|e| panic!("preset {name}: {e}"));
            parsed.check().unwrap();
            let mut leaves = Vec::new();
            crate::train::limits::leaves_of("", &base, &mut leaves);
            let keys: Vec<String> = leaves.iter().map(|(k, _)| k.clone()).collect();
            let mut refused = 0;
            for key in &keys {
                let rule = crate::train::limits::rule(key)
                    .unwrap_or_else(|| panic!("{name}: `{key}` has no rule"));
                for bad in hostile_values(rule.allowed) {
                    let mut config = base.clone();
                    let mut node = &mut config;
                    for part in key.split('.') {
                        node = match part.strip_suffix("[]") {
                            Some(array) => &mut node[array][0],
                            None => &mut node[part],
                        };
                    }
                    *node = bad.clone();
                    let result = TrainConfig::from_file(&write(dir.path(), &config.to_string()));
                    let err = match result {
                        Ok(_) => panic!("{name}: `{key}` = {bad} was accepted"),
                        Err(e) => e,
                    };
                    // Type errors come from serde (with the line); range errors name the
                    // field and its range.
                    if let ConfigError::Field { violation, .. } = &err {
                        assert_eq!(violation.key, *key, "{name}: {err}");
                        assert!(err.to_string().contains("allowed:"), "{err}");
                    } else {
                        assert!(matches!(err, ConfigError::Parse { .. }), "{name}: {err}");
                    }
                    refused += 1;
                }
            }
            assert!(refused > 80, "{name}: only {refused} hostile values tried");
        }
    }

    /// configs/quick.json trains with the `train_augment` section on (decided on the
    /// development split: configs/README.md, "Training-time augmentation"), with the
    /// section's defaults but for the wider photometric ranges it documents; the paper's
    /// and the tiny profile have none (the paper did no training-time augmentation).
    #[test]
    fn the_quick_profile_augments_at_training_time_and_the_paper_does_not() {
        let dir = tempfile::tempdir().unwrap();
        let read = |text: &str| TrainConfig::from_file(&write(dir.path(), text)).unwrap();
        let quick = read(include_str!("../../../../configs/quick.json")).train_augment;
        let wider = TrainAugment {
            enabled: true,
            brightness: 0.3,
            contrast: 0.3,
            saturation: 0.5,
            greyscale_probability: 0.2,
            blur_probability: 0.2,
            ..TrainAugment::default()
        };
        assert_eq!(quick, wider);
        for text in [
            include_str!("../../../../configs/paper.json"),
            include_str!("../../../../configs/tiny.json"),
        ] {
            assert_eq!(read(text).train_augment, TrainAugment::default());
        }
    }

    /// The committed runs' configs parse and carry the quick profile's section; a config
    /// without the section (every one written before it existed) parses with it off; a
    /// present section is checked like any other field.
    #[test]
    fn configs_without_the_section_parse_with_it_off_and_bad_sections_are_refused() {
        const QUICK: &str = include_str!("../../../../configs/quick.json");
        let profile = {
            let dir = tempfile::tempdir().unwrap();
            let quick = TrainConfig::from_file(&write(dir.path(), QUICK)).unwrap();
            let mut raw: serde_json::Value = serde_json::from_str(QUICK).unwrap();
            raw.as_object_mut().unwrap().remove("train_augment");
            let without = write(dir.path(), &raw.to_string());
            let off = TrainConfig::from_file(&without).unwrap().train_augment;
            assert_eq!(off, TrainAugment::default());
            quick.train_augment
        };
        let runs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../runs/quick");
        let mut seen = 0;
        for entry in std::fs::read_dir(&runs).unwrap() {
            let path = entry.unwrap().path().join("config.json");
            if path.is_file() {
                let c = TrainConfig::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
                assert_eq!(c.train_augment, profile, "{}", path.display());
                seen += 1;
            }
        }
        assert!(
            seen >= 4,
            "only {seen} run configs under {}",
            runs.display()
        );
        let dir = tempfile::tempdir().unwrap();
        let swapped = QUICK
            .replace("\"scale_min\": 0.9", "\"scale_min\": 1.2")
            .replace("\"scale_max\": 1.1", "\"scale_max\": 1.0");
        let err = TrainConfig::from_file(&write(dir.path(), &swapped))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(
                "`train_augment.scale_min` is 1.2, allowed: at most train_augment.scale_max (1)"
            ),
            "{err}"
        );
        let typo = QUICK.replace("\"noise_sigma\"", "\"noise\"");
        let err = TrainConfig::from_file(&write(dir.path(), &typo))
            .unwrap_err()
            .to_string();
        assert!(err.contains("unknown field `noise`"), "{err}");
        let flat = TrainConfig::from_file(&write(dir.path(), QUICK))
            .unwrap()
            .flatten();
        assert_eq!(flat["train_augment.enabled"], "true");
        assert_eq!(flat["train_augment.scale_min"], "0.9");
        assert_eq!(flat["train_augment.blur_radius_px"], "1");
    }

    #[test]
    fn cosine_schedule_runs_from_the_rate_to_its_final_fraction() {
        let c = LrSchedule::Cosine {
            final_fraction: 0.1,
        };
        // 5 steps, t = step / 4: step 0 -> lr; step 2 (t = 1/2, cos = 0) -> lr * (0.1 + 0.9 *
        // 0.5) = 0.55 lr; step 4 (t = 1, cos = -1) -> 0.1 lr; later steps stay there.
        assert!((c.at(2.0, 0, 5) - 2.0).abs() < 1e-12);
        assert!((c.at(2.0, 2, 5) - 1.1).abs() < 1e-12);
        assert!((c.at(2.0, 4, 5) - 0.2).abs() < 1e-12);
        assert!((c.at(2.0, 9, 5) - 0.2).abs() < 1e-12);
        assert_eq!(LrSchedule::Constant.at(2.0, 3, 5), 2.0);
    }

    #[test]
    fn ablations_set_the_switches() {
        let m = GarmNetConfig::new(crate::config::TrunkConfig::resnet18());
        assert!(apply_ablation(Ablation::Bridge, m.clone()).bridge);
        assert!(!apply_ablation(Ablation::Bridge, m.clone()).spatial_constraint);
        assert!(apply_ablation(Ablation::Sc, m.clone()).spatial_constraint);
        assert!(apply_ablation(Ablation::Ad, m.clone()).bridge);
        let b = apply_ablation(
            Ablation::Base,
            m.with_bridge(true).with_spatial_constraint(true),
        );
        assert!(!b.bridge && !b.spatial_constraint);
    }
}
