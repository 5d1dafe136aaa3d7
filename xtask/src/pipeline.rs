//! The data side of a profile, `configs/PROFILE.pipeline.json`: typed, unknown keys
//! refused, every value range-checked before any stage runs or writes.
//!
//! The ranges are those of the `garm-data` flags each value is passed to (the xtask links
//! no workspace crate, so they are spelled here again; `garm-data` checks them a second
//! time). The checks here make a bad preset fail at once, naming the file, the key and
//! the allowed range, instead of after the 6-minute synth stage.

use std::ops::RangeInclusive;
use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::Deserialize;

/// One profile's data pipeline.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineConfig {
    /// Photos `garm-data synth` draws (`--count`).
    pub synth_count: u64,
    /// Width of the synthetic photos, px (`--width`).
    pub synth_width_px: u64,
    /// Height of the synthetic photos, px (`--height`).
    pub synth_height_px: u64,
    /// Physical garments per class (`--garments-per-class`).
    pub garments_per_class: u64,
    /// Share of folded photos (`--folded-share`); synth's default when absent.
    #[serde(default)]
    pub folded_share: Option<f64>,
    /// Side of the bundle's square images, px (`import --size`).
    pub import_size_px: u64,
    /// Validation samples (`split --val`).
    pub val_count: u64,
    /// Flags passed to `garm-data augment` as they are (it checks them).
    pub augment_args: Vec<String>,
    /// Seed of synth, split and augment.
    pub seed: u64,
    /// Seeds each ablation is trained with (`0..seeds`); `--seeds` overrides it.
    #[serde(default = "one")]
    pub seeds: u64,
    /// Training runs at a time; `--jobs` overrides it.
    #[serde(default = "one")]
    pub jobs: u64,
}

fn one() -> u64 {
    1
}

/// Seeds and jobs a pipeline may ask for (also the range of `--seeds` and `--jobs`).
pub const SEEDS: RangeInclusive<u64> = 1..=100;
/// See [`SEEDS`].
pub const JOBS: RangeInclusive<u64> = 1..=64;

fn check(key: &str, value: u64, range: RangeInclusive<u64>) -> Result<()> {
    if !range.contains(&value) {
        bail!(
            "`{key}` is {value}, allowed {}..={}",
            range.start(),
            range.end()
        );
    }
    Ok(())
}

impl PipelineConfig {
    /// Reads and checks `path`.
    pub fn from_file(path: &Path) -> Result<PipelineConfig> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        PipelineConfig::from_json(&text)
            .with_context(|| format!("bad pipeline config {}", path.display()))
    }

    /// Parses and checks a pipeline config's text.
    pub fn from_json(text: &str) -> Result<PipelineConfig> {
        let config: PipelineConfig = serde_json::from_str(text)?;
        config.validate()?;
        Ok(config)
    }

    /// Every value within the range of the flag it becomes.
    pub fn validate(&self) -> Result<()> {
        check("synth_count", self.synth_count, 1..=99_999)?;
        check("synth_width_px", self.synth_width_px, 32..=8192)?;
        check("synth_height_px", self.synth_height_px, 32..=8192)?;
        check("garments_per_class", self.garments_per_class, 1..=1000)?;
        if let Some(share) = self.folded_share
            && !(0.0..=1.0).contains(&share)
        {
            bail!("`folded_share` is {share}, allowed 0..=1");
        }
        check("import_size_px", self.import_size_px, 1..=4096)?;
        // At least one training sample must remain beside the validation set.
        check(
            "val_count",
            self.val_count,
            1..=self.synth_count.saturating_sub(1).max(1),
        )?;
        check("seeds", self.seeds, SEEDS)?;
        check("jobs", self.jobs, JOBS)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn presets() -> Vec<(String, serde_json::Value)> {
        let configs = crate::workspace_root().join("configs");
        let mut out = Vec::new();
        for entry in std::fs::read_dir(&configs).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            if name.ends_with(".pipeline.json") {
                let text = std::fs::read_to_string(&path).unwrap();
                out.push((name, serde_json::from_str(&text).unwrap()));
            }
        }
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    }

    #[test]
    fn every_committed_preset_passes() {
        let names: Vec<String> = presets().into_iter().map(|(n, _)| n).collect();
        assert_eq!(
            names,
            [
                "paper.pipeline.json",
                "quick.pipeline.json",
                "tiny.pipeline.json"
            ]
        );
        for (name, value) in presets() {
            PipelineConfig::from_json(&value.to_string())
                .unwrap_or_else(|e| panic!("{name}: {e:#}"));
        }
    }

    /// Every numeric field of every preset, one below its range and one above (where the
    /// range has an end a u64 can exceed), is refused with the key and the range named.
    #[test]
    fn every_field_out_of_range_is_refused_with_its_range() {
        let cases: [(&str, serde_json::Value, &str); 14] = [
            ("synth_count", 0.into(), "allowed 1..=99999"),
            ("synth_count", 100_000.into(), "allowed 1..=99999"),
            ("synth_width_px", 31.into(), "allowed 32..=8192"),
            ("synth_height_px", 8193.into(), "allowed 32..=8192"),
            ("garments_per_class", 0.into(), "allowed 1..=1000"),
            ("garments_per_class", 1001.into(), "allowed 1..=1000"),
            ("folded_share", (-0.1).into(), "allowed 0..=1"),
            ("folded_share", 1.5.into(), "allowed 0..=1"),
            ("import_size_px", 0.into(), "allowed 1..=4096"),
            ("import_size_px", 4097.into(), "allowed 1..=4096"),
            ("seeds", 0.into(), "allowed 1..=100"),
            ("seeds", 101.into(), "allowed 1..=100"),
            ("jobs", 0.into(), "allowed 1..=64"),
            ("val_count", 0.into(), "allowed 1..="),
        ];
        for (name, preset) in presets() {
            for (key, bad, range) in &cases {
                let mut v = preset.clone();
                v[*key] = bad.clone();
                let err = PipelineConfig::from_json(&v.to_string()).unwrap_err();
                let msg = format!("{err:#}");
                assert!(
                    msg.contains(&format!("`{key}` is {bad}")) && msg.contains(range),
                    "{name} {key}={bad}: {msg}"
                );
            }
            // As many validation samples as photos leaves nothing to train on.
            let mut v = preset.clone();
            v["val_count"] = v["synth_count"].clone();
            let msg = format!(
                "{:#}",
                PipelineConfig::from_json(&v.to_string()).unwrap_err()
            );
            assert!(msg.contains("`val_count`"), "{name}: {msg}");
        }
    }

    #[test]
    fn wrong_types_and_unknown_keys_are_refused_not_defaulted() {
        let (_, preset) = presets().remove(1);
        let mut v = preset.clone();
        v["jobs"] = "two".into();
        let msg = format!(
            "{:#}",
            PipelineConfig::from_json(&v.to_string()).unwrap_err()
        );
        assert!(msg.contains("invalid type"), "{msg}");
        let mut v = preset.clone();
        v["seeds"] = (-1).into();
        assert!(PipelineConfig::from_json(&v.to_string()).is_err());
        let mut v = preset.clone();
        v["folded_shares"] = 0.5.into();
        let msg = format!(
            "{:#}",
            PipelineConfig::from_json(&v.to_string()).unwrap_err()
        );
        assert!(msg.contains("unknown field `folded_shares`"), "{msg}");
        let mut v = preset;
        v["folded_share"] = "0.4".into();
        assert!(PipelineConfig::from_json(&v.to_string()).is_err());
    }
}
