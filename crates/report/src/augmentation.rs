//! How a run's augmented training data departs from the paper's: read from the
//! `augment.json` that `garm train` attaches to the log of a run on an augmented bundle, and
//! compared with the original code's class repeats, Gaussian noise and "hue" noise.

use garm_taxonomy::{GARMENT_NAMES, ORIGINAL_BALANCE_FACTORS};
use serde::Deserialize;

/// The Gaussian pixel noise of the paper's A.D. run: sigma 10 on 0-255.
pub const PAPER_NOISE_SIGMA: f32 = 10.0;
/// The original code's "hue" noise: a per-image N(0, 10) offset added to each RGB channel
/// (`garm-data augment --hue-mode channel-offset --hue-sigma 10`).
pub const PAPER_HUE_MODE: &str = "channel-offset";
/// The sigma of [`PAPER_HUE_MODE`], 0-255 units.
pub const PAPER_HUE_SIGMA: f32 = 10.0;

/// The fields of `augment.json` that decide the training data (the rest, such as the seed
/// and the source path, do not depart from anything).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Augmentation {
    /// The `--balance` option as given (`auto`, `none` or explicit factors).
    pub balance: String,
    /// The repeat factor of every class, `[name, factor]` in class-id order.
    pub factors: Vec<(String, u32)>,
    /// Gaussian noise sigma, 0-255 units (0 = none).
    pub noise_sigma: f32,
    /// `hsv` (a hue rotation, degrees) or `channel-offset` (per-channel offsets, 0-255).
    pub hue_mode: String,
    /// Sigma of the hue noise in the unit of `hue_mode` (0 = none).
    pub hue_sigma: f32,
    /// Probability of a horizontal flip.
    #[serde(default)]
    pub flip_prob: f32,
}

impl Augmentation {
    /// Parses an `augment.json`; the error says which field is missing or malformed.
    pub fn from_json(text: &str) -> Result<Self, String> {
        serde_json::from_str(text).map_err(|e| format!("the augment.json attachment: {e}"))
    }

    /// Every way this augmentation differs from the original code's, one sentence each, in
    /// the order repeats, Gaussian noise, hue noise, flips; empty when it is the original.
    pub fn departures(&self) -> Vec<String> {
        let mut out = Vec::new();
        let original: Vec<(String, u32)> = GARMENT_NAMES
            .iter()
            .zip(ORIGINAL_BALANCE_FACTORS)
            .map(|(n, f)| (n.to_string(), f))
            .collect();
        if self.factors != original {
            let list = |f: &[(String, u32)]| {
                f.iter()
                    .map(|(n, k)| format!("{n} {k}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            out.push(format!(
                "classes repeated by `--balance {}` ({}) instead of the original code's factors \
                 ({})",
                self.balance,
                list(&self.factors),
                list(&original)
            ));
        }
        if self.noise_sigma == 0.0 {
            out.push(format!(
                "no Gaussian noise (the paper: sigma {PAPER_NOISE_SIGMA} on 0-255)"
            ));
        } else if self.noise_sigma != PAPER_NOISE_SIGMA {
            out.push(format!(
                "Gaussian noise of sigma {} instead of {PAPER_NOISE_SIGMA} (0-255)",
                self.noise_sigma
            ));
        }
        let original_hue = format!(
            "the original code's per-image N(0, {PAPER_HUE_SIGMA}) offset of each RGB channel"
        );
        if self.hue_sigma == 0.0 {
            out.push(format!(
                "no hue noise (the paper adds hue noise: {original_hue})"
            ));
        } else if self.hue_mode == "hsv" {
            out.push(format!(
                "hue noise as an HSV hue rotation of sigma {} degrees instead of {original_hue}",
                self.hue_sigma
            ));
        } else if self.hue_mode != PAPER_HUE_MODE || self.hue_sigma != PAPER_HUE_SIGMA {
            out.push(format!(
                "hue noise `{}` of sigma {} instead of {original_hue}",
                self.hue_mode, self.hue_sigma
            ));
        }
        if self.flip_prob > 0.0 {
            out.push(format!(
                "horizontal flips with probability {} (the paper has none)",
                self.flip_prob
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An `augment.json` as `garm-data augment` writes it, with the original code's settings
    /// unless `edit` changes them.
    fn record(edit: impl FnOnce(&mut serde_json::Value)) -> Augmentation {
        let mut v = serde_json::json!({
            "source_bundle": "runs/quick/data/bundle",
            "balance": "pants=1,polo=2,hoody=5,tshirt=3,tshirt-long=3,polo-long=5,towel=6,skirt=8,bluse=8",
            "factors": [["pants", 1], ["polo", 2], ["hoody", 5], ["tshirt", 3], ["tshirt-long", 3],
                        ["polo-long", 5], ["towel", 6], ["skirt", 8], ["bluse", 8]],
            "noise_sigma": 10.0,
            "hue_mode": "channel-offset",
            "hue_sigma": 10.0,
            "flip_prob": 0.0,
            "seed": 0,
            "summary": {}
        });
        edit(&mut v);
        Augmentation::from_json(&v.to_string()).unwrap()
    }

    #[test]
    fn the_original_settings_depart_from_nothing() {
        assert_eq!(record(|_| {}).departures(), Vec::<String>::new());
    }

    #[test]
    fn each_changed_setting_is_one_sentence() {
        let a = record(|v| {
            v["balance"] = "auto".into();
            v["factors"][8][1] = 7.into();
            v["noise_sigma"] = 5.0.into();
            v["hue_mode"] = "hsv".into();
            v["flip_prob"] = 0.5.into();
        });
        let d = a.departures();
        assert_eq!(d.len(), 4, "{d:#?}");
        assert!(
            d[0].starts_with("classes repeated by `--balance auto` (pants 1, polo 2,"),
            "{}",
            d[0]
        );
        assert!(d[0].contains("bluse 7) instead of"), "{}", d[0]);
        assert!(d[0].ends_with("skirt 8, bluse 8)"), "{}", d[0]);
        assert_eq!(d[1], "Gaussian noise of sigma 5 instead of 10 (0-255)");
        assert!(d[2].starts_with("hue noise as an HSV hue rotation of sigma 10 degrees"));
        assert_eq!(
            d[3],
            "horizontal flips with probability 0.5 (the paper has none)"
        );
    }

    #[test]
    fn no_noise_is_named_as_such() {
        let d = record(|v| {
            v["noise_sigma"] = 0.0.into();
            v["hue_mode"] = "hsv".into();
            v["hue_sigma"] = 0.0.into();
        })
        .departures();
        assert_eq!(
            d,
            [
                "no Gaussian noise (the paper: sigma 10 on 0-255)",
                "no hue noise (the paper adds hue noise: the original code's per-image \
                 N(0, 10) offset of each RGB channel)"
            ]
        );
        let d = record(|v| v["hue_sigma"] = 4.0.into()).departures();
        assert_eq!(
            d,
            [
                "hue noise `channel-offset` of sigma 4 instead of the original code's per-image \
              N(0, 10) offset of each RGB channel"
            ]
        );
    }

    #[test]
    fn a_malformed_record_names_the_field() {
        let err = Augmentation::from_json(r#"{"balance": "auto"}"#).unwrap_err();
        assert!(
            err.starts_with("the augment.json attachment: missing field"),
            "{err}"
        );
        assert!(Augmentation::from_json("not json").is_err());
    }
}
