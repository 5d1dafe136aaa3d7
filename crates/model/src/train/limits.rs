//! The allowed range of every training-config field ([`RULES`]), checked before a run,
//! a benchmark or a ceiling writes anything.
//!
//! Each field of `configs/*.json` has one rule, keyed by its dotted path as in the run
//! log's `config` record (`optimizer.learning_rate`; `[]` for every element of an array).
//! A field of an enum variant the config does not use (`optimizer.rho` under Adam) is
//! simply absent and not checked. [`check_fields`] applies the rules; the cross-field
//! checks (a multiple of 16, an anchor grid, a box inside the image, a non-zero loss)
//! live in [`crate::train::TrainConfig::check`]. `configs/README.md` prints the same
//! table ([`rules_markdown`]), and a test keeps the two equal.

use std::fmt;

/// What values a field may take.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Allowed {
    /// An integer in `[min, max]`.
    Int {
        /// Smallest allowed value.
        min: u64,
        /// Largest allowed value.
        max: u64,
    },
    /// A finite real number in an interval whose ends may be open.
    Real {
        /// Lower end.
        min: f64,
        /// Whether `min` itself is excluded.
        min_open: bool,
        /// Upper end.
        max: f64,
        /// Whether `max` itself is excluded.
        max_open: bool,
    },
    /// One of these integers.
    OneOf(&'static [u64]),
    /// Any value of the field's type (booleans, strings, seeds, enum kinds, which serde
    /// already checks).
    Any,
}

impl fmt::Display for Allowed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Allowed::Int { min, max } if min == max => write!(f, "exactly {min}"),
            Allowed::Int { min, max } => write!(f, "an integer in [{min}, {max}]"),
            Allowed::Real {
                min,
                min_open,
                max,
                max_open,
            } => write!(
                f,
                "a number in {}{min}, {max}{}",
                if min_open { "(" } else { "[" },
                if max_open { ")" } else { "]" }
            ),
            Allowed::OneOf(values) => {
                let list: Vec<String> = values.iter().map(u64::to_string).collect();
                write!(f, "one of {}", list.join(", "))
            }
            Allowed::Any => write!(f, "any value of its type"),
        }
    }
}

/// One field's rule.
#[derive(Debug, Clone, Copy)]
pub struct FieldRule {
    /// Dotted path of the field (`model.trunk.blocks[]` for each element).
    pub key: &'static str,
    /// Its allowed values.
    pub allowed: Allowed,
    /// Why the range is what it is, for the README table.
    pub why: &'static str,
}

const fn int(min: u64, max: u64) -> Allowed {
    Allowed::Int { min, max }
}

/// `(min, max]`.
const fn open_closed(min: f64, max: f64) -> Allowed {
    Allowed::Real {
        min,
        min_open: true,
        max,
        max_open: false,
    }
}

/// `[min, max]`.
const fn closed(min: f64, max: f64) -> Allowed {
    Allowed::Real {
        min,
        min_open: false,
        max,
        max_open: false,
    }
}

/// `[min, max)`.
const fn closed_open(min: f64, max: f64) -> Allowed {
    Allowed::Real {
        min,
        min_open: false,
        max,
        max_open: true,
    }
}

/// `(min, max)`.
const fn open(min: f64, max: f64) -> Allowed {
    Allowed::Real {
        min,
        min_open: true,
        max,
        max_open: true,
    }
}

const LOSS_WHY: &str = "a weight of the loss sum; 0 switches the term off (not all four)";

/// Every field of [`crate::train::TrainConfig`] and its allowed values.
pub const RULES: &[FieldRule] = &[
    FieldRule {
        key: "model.trunk.block",
        allowed: Allowed::Any,
        why: "`basic` or `bottleneck`",
    },
    FieldRule {
        key: "model.trunk.blocks[]",
        allowed: int(1, 64),
        why: "blocks per stage; ResNet-152 has 36",
    },
    FieldRule {
        key: "model.trunk.base_width",
        allowed: int(1, 1024),
        why: "torchvision: 64",
    },
    FieldRule {
        key: "model.image_size",
        allowed: int(64, 2048),
        why: "a multiple of 16, at most the bundle's image size",
    },
    FieldRule {
        key: "model.landmark_box_px",
        allowed: open_closed(0.0, 2048.0),
        why: "at most `model.image_size`; the paper: 26",
    },
    FieldRule {
        key: "model.n_landmarks",
        allowed: int(1, garm_taxonomy::MAX_CLASSES as u64),
        why: "set from the bundle's taxonomy when a run starts; CTU: 27",
    },
    FieldRule {
        key: "model.n_garments",
        allowed: int(1, garm_taxonomy::MAX_CLASSES as u64),
        why: "set from the bundle's taxonomy when a run starts; CTU: 9",
    },
    FieldRule {
        key: "model.detector_stride",
        allowed: Allowed::OneOf(&[8, 16]),
        why: "8 reads `conv3_x`, 16 `conv4_x` (the paper)",
    },
    FieldRule {
        key: "model.detector_filters",
        allowed: int(1, 4096),
        why: "the paper: 256",
    },
    FieldRule {
        key: "model.localizer_hidden",
        allowed: int(1, 65536),
        why: "the paper: 512",
    },
    FieldRule {
        key: "model.bridge",
        allowed: Allowed::Any,
        why: "set from the ablation when a run starts",
    },
    FieldRule {
        key: "model.spatial_constraint",
        allowed: Allowed::Any,
        why: "set from the ablation when a run starts",
    },
    FieldRule {
        key: "model.head_init_std",
        allowed: open_closed(0.0, 1.0),
        why: "Keras' `normal`: 0.05",
    },
    FieldRule {
        key: "model.head_bias_init",
        allowed: closed(-10.0, 10.0),
        why: "the paper: 1",
    },
    FieldRule {
        key: "batch_size",
        allowed: int(2, 4096),
        why: "batch norm needs two samples; at most the training split",
    },
    FieldRule {
        key: "epochs",
        allowed: int(1, 100_000),
        why: "the paper: 40",
    },
    FieldRule {
        key: "optimizer.kind",
        allowed: Allowed::Any,
        why: "`adadelta` or `adam`",
    },
    FieldRule {
        key: "optimizer.learning_rate",
        allowed: open_closed(0.0, 10.0),
        why: "Adadelta in the paper: 1.0",
    },
    FieldRule {
        key: "optimizer.rho",
        allowed: open(0.0, 1.0),
        why: "Adadelta's decay; 1 would never update the averages",
    },
    FieldRule {
        key: "optimizer.epsilon",
        allowed: open(0.0, 1.0),
        why: "added inside square roots or to a denominator",
    },
    FieldRule {
        key: "optimizer.beta_1",
        allowed: closed_open(0.0, 1.0),
        why: "Adam's first-moment decay",
    },
    FieldRule {
        key: "optimizer.beta_2",
        allowed: closed_open(0.0, 1.0),
        why: "Adam's second-moment decay",
    },
    FieldRule {
        key: "lr_schedule.kind",
        allowed: Allowed::Any,
        why: "`constant` or `cosine`",
    },
    FieldRule {
        key: "lr_schedule.final_fraction",
        allowed: closed(0.0, 1.0),
        why: "share of the learning rate left at the last step",
    },
    FieldRule {
        key: "loss.landmark_cls",
        allowed: closed(0.0, 1000.0),
        why: LOSS_WHY,
    },
    FieldRule {
        key: "loss.landmark_offset",
        allowed: closed(0.0, 1000.0),
        why: LOSS_WHY,
    },
    FieldRule {
        key: "loss.garment_cls",
        allowed: closed(0.0, 1000.0),
        why: LOSS_WHY,
    },
    FieldRule {
        key: "loss.garment_box",
        allowed: closed(0.0, 1000.0),
        why: LOSS_WHY,
    },
    FieldRule {
        key: "train_augment.enabled",
        allowed: Allowed::Any,
        why: "off when the section is absent: the run is then exactly as without it",
    },
    FieldRule {
        key: "train_augment.seed",
        allowed: Allowed::Any,
        why: "the transforms' own seed (not `seed`, not `--seed`)",
    },
    FieldRule {
        key: "train_augment.scale_min",
        allowed: closed(0.25, 4.0),
        why: "a scale factor, at most `train_augment.scale_max`; 1 keeps the size",
    },
    FieldRule {
        key: "train_augment.scale_max",
        allowed: closed(0.25, 4.0),
        why: "a scale factor",
    },
    FieldRule {
        key: "train_augment.translate_fraction",
        allowed: closed(0.0, 0.5),
        why: "largest shift along each axis, a fraction of the side",
    },
    FieldRule {
        key: "train_augment.rotate_degrees",
        allowed: closed(0.0, 180.0),
        why: "largest rotation either way, degrees",
    },
    FieldRule {
        key: "train_augment.flip_probability",
        allowed: closed(0.0, 1.0),
        why: "a probability; left/right landmarks swap on a flip",
    },
    FieldRule {
        key: "train_augment.brightness",
        allowed: closed(0.0, 1.0),
        why: "the factor is drawn in [1 - x, 1 + x]",
    },
    FieldRule {
        key: "train_augment.contrast",
        allowed: closed(0.0, 1.0),
        why: "the factor is drawn in [1 - x, 1 + x]",
    },
    FieldRule {
        key: "train_augment.saturation",
        allowed: closed(0.0, 1.0),
        why: "the factor is drawn in [1 - x, 1 + x]",
    },
    FieldRule {
        key: "train_augment.greyscale_probability",
        allowed: closed(0.0, 1.0),
        why: "a probability",
    },
    FieldRule {
        key: "train_augment.blur_probability",
        allowed: closed(0.0, 1.0),
        why: "a probability",
    },
    FieldRule {
        key: "train_augment.blur_radius_px",
        allowed: int(1, 16),
        why: "a box of 2 r + 1 pixels a side",
    },
    FieldRule {
        key: "train_augment.noise_sigma",
        allowed: closed(0.0, 64.0),
        why: "Gaussian noise, 0-255 units; 0 adds none",
    },
    FieldRule {
        key: "seed",
        allowed: Allowed::Any,
        why: "any unsigned 64-bit integer",
    },
    FieldRule {
        key: "pretrained",
        allowed: Allowed::Any,
        why: "null or an existing `.pth` / `.safetensors` file",
    },
    FieldRule {
        key: "background_per_image",
        allowed: int(0, 10_000),
        why: "more than the grid's background cells takes them all; the paper: 10",
    },
    FieldRule {
        key: "score_threshold",
        allowed: closed_open(0.0, 1.0),
        why: "a softmax probability; 1 would keep no landmark",
    },
    FieldRule {
        key: "logged_val_images",
        allowed: int(0, 1000),
        why: "validation images logged with overlays each epoch",
    },
    FieldRule {
        key: "log_every_steps",
        allowed: int(1, 1_000_000),
        why: "1 logs every step",
    },
    FieldRule {
        key: "departures_from_paper",
        allowed: Allowed::Any,
        why: "sentences the report prints",
    },
];

/// A field outside its allowed values.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{key}` is {value}, allowed: {allowed}")]
pub struct FieldViolation {
    /// Dotted path of the field.
    pub key: String,
    /// The value found, as JSON.
    pub value: String,
    /// What is allowed, in words.
    pub allowed: String,
}

/// The rule of `key` (dotted, `[]` for array elements).
pub fn rule(key: &str) -> Option<&'static FieldRule> {
    RULES.iter().find(|r| r.key == key)
}

/// Checks every leaf of a serialised config against [`RULES`]: the first violation, or a
/// leaf without a rule (a field added to the config without a range).
pub fn check_fields(config: &serde_json::Value) -> Result<(), FieldViolation> {
    let mut leaves = Vec::new();
    leaves_of("", config, &mut leaves);
    for (key, value) in leaves {
        let Some(rule) = rule(&key) else {
            return Err(FieldViolation {
                key,
                value: value.to_string(),
                allowed: "nothing: the field has no rule in garm_model::train::limits".into(),
            });
        };
        if !admits(rule.allowed, value) {
            return Err(FieldViolation {
                key,
                value: if value.is_null() {
                    "not a finite number".into()
                } else {
                    value.to_string()
                },
                allowed: rule.allowed.to_string(),
            });
        }
    }
    Ok(())
}

/// Every leaf of `value` as `(dotted key, value)`, array elements under `KEY[]`.
pub fn leaves_of<'a>(
    prefix: &str,
    value: &'a serde_json::Value,
    out: &mut Vec<(String, &'a serde_json::Value)>,
) {
    super::json_leaves::for_each_leaf(prefix, value, &mut |key, leaf| match leaf {
        // Arrays of strings (the departures) are one leaf; arrays of numbers are checked
        // element by element.
        serde_json::Value::Array(items) if items.iter().all(|v| v.is_number()) => {
            for item in items {
                out.push((format!("{key}[]"), item));
            }
        }
        other => out.push((key, other)),
    });
}

fn admits(allowed: Allowed, value: &serde_json::Value) -> bool {
    match allowed {
        Allowed::Any => true,
        Allowed::Int { min, max } => value.as_u64().is_some_and(|v| (min..=max).contains(&v)),
        Allowed::OneOf(values) => value.as_u64().is_some_and(|v| values.contains(&v)),
        Allowed::Real {
            min,
            min_open,
            max,
            max_open,
        } => value.as_f64().is_some_and(|v| {
            v.is_finite()
                && if min_open { v > min } else { v >= min }
                && if max_open { v < max } else { v <= max }
        }),
    }
}

/// The rules as the Markdown table of `configs/README.md`.
pub fn rules_markdown() -> String {
    let mut text = String::from("| field | allowed | note |\n|---|---|---|\n");
    for rule in RULES {
        text.push_str(&format!(
            "| `{}` | {} | {} |\n",
            rule.key, rule.allowed, rule.why
        ));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn intervals_admit_their_ends_as_written() {
        let lr = rule("optimizer.learning_rate").unwrap().allowed; // (0, 10]
        assert!(!admits(lr, &json!(0.0)));
        assert!(admits(lr, &json!(1e-9)));
        assert!(admits(lr, &json!(10.0)));
        assert!(!admits(lr, &json!(10.000001)));
        assert!(!admits(lr, &json!(-1.0)));
        assert!(!admits(lr, &serde_json::Value::Null)); // NaN serialises as null
        let beta = rule("optimizer.beta_1").unwrap().allowed; // [0, 1)
        assert!(admits(beta, &json!(0.0)));
        assert!(!admits(beta, &json!(1.0)));
        let batch = rule("batch_size").unwrap().allowed; // [2, 4096]
        assert!(!admits(batch, &json!(1)));
        assert!(admits(batch, &json!(2)));
        assert!(!admits(batch, &json!(2.5)));
        assert!(!admits(batch, &json!(-3)));
        let stride = rule("model.detector_stride").unwrap().allowed;
        assert!(admits(stride, &json!(8)) && !admits(stride, &json!(12)));
    }

    #[test]
    fn violations_name_the_key_the_value_and_the_range() {
        let config = json!({"model": {"trunk": {"blocks": [2, 0, 2, 2]}}});
        let err = check_fields(&config).unwrap_err();
        assert_eq!(
            err.to_string(),
            "`model.trunk.blocks[]` is 0, allowed: an integer in [1, 64]"
        );
        let unknown = check_fields(&json!({"momentum": 0.9})).unwrap_err();
        assert_eq!(unknown.key, "momentum");
        let none = check_fields(&json!({"model": {"n_landmarks": 0}})).unwrap_err();
        assert_eq!(none.allowed, "an integer in [1, 1000]");
    }

    #[test]
    fn every_key_is_unique() {
        let mut keys: Vec<_> = RULES.iter().map(|r| r.key).collect();
        keys.sort();
        let n = keys.len();
        keys.dedup();
        assert_eq!(keys.len(), n);
    }
}

#[cfg(test)]
mod readme {
    /// `configs/README.md` carries [`super::rules_markdown`] between its markers; run
    /// with `GARM_BLESS=1` to rewrite it after changing a rule.
    #[test]
    fn the_configs_readme_table_matches_the_rules() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/README.md");
        let text = std::fs::read_to_string(&path).unwrap();
        let (begin, end) = ("<!-- limits:begin -->\n", "<!-- limits:end -->");
        let start = text.find(begin).expect("begin marker") + begin.len();
        let stop = text.find(end).expect("end marker");
        let table = super::rules_markdown();
        if std::env::var_os("GARM_BLESS").is_some() {
            let blessed = format!("{}{table}{}", &text[..start], &text[stop..]);
            std::fs::write(&path, blessed).unwrap();
            return;
        }
        assert_eq!(
            &text[start..stop],
            table,
            "configs/README.md is stale: rerun this test with GARM_BLESS=1"
        );
    }
}
