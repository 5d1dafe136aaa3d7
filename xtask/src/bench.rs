//! `cargo xtask bench`: `garm bench` next to the PyTorch reference of GarmNet-B on the same
//! machine in the same command, one model after the other, as a Markdown table of figures
//! and ratios (the table of BENCHMARKS.md). Each ratio is given twice: of the two sides'
//! medians, and in parentheses the median of the rounds' own ratios (each round runs both
//! sides one right after the other, so that one holds when the machine drifts within the
//! command).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};

/// Options of `cargo xtask bench`.
#[derive(Args, Debug, Clone)]
pub struct BenchArgs {
    /// A Python with torch (from PyPI) for the PyTorch peer
    /// (crates/model/benches/torch_garmnet.py); without it only this project is measured.
    #[arg(long)]
    pub torch_python: Option<PathBuf>,
    /// Models to measure (default: all).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub models: Vec<BenchModel>,
    /// Use the binaries in this folder instead of building them with cargo.
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// Measure each model this many times, alternating this project and PyTorch, and
    /// report the medians and the median of the rounds' ratios (a shared machine drifts
    /// by 20 % between runs).
    #[arg(long, default_value_t = 1)]
    pub rounds: usize,
}

/// The benchmarked models.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum BenchModel {
    /// GarmNet-B on ResNet-50 at 224 px, batch 30.
    R50,
    /// GarmNet-B on ResNet-18 at 224 px, batch 30.
    R18,
    /// GarmNet-B on ResNet-18 at 128 px, batch 16.
    R18Small,
    /// The quick profile's model (configs/quick.json) with the bridge, batch 16.
    Quick,
}

impl BenchModel {
    const ALL: [BenchModel; 4] = [Self::R50, Self::R18, Self::R18Small, Self::Quick];

    fn label(self) -> &'static str {
        match self {
            Self::R50 => "ResNet-50 @224, batch 30",
            Self::R18 => "ResNet-18 @224, batch 30",
            Self::R18Small => "ResNet-18 @128, batch 16",
            Self::Quick => "quick model @128, batch 16",
        }
    }

    /// Arguments of `garm bench train|infer`.
    fn garm_args(self) -> Vec<&'static str> {
        match self {
            Self::R50 => vec![
                "--trunk", "resnet50", "--size", "224", "--batch", "30", "--steps", "3",
            ],
            Self::R18 => vec![
                "--trunk", "resnet18", "--size", "224", "--batch", "30", "--steps", "3",
            ],
            Self::R18Small => {
                vec![
                    "--trunk", "resnet18", "--size", "128", "--batch", "16", "--steps", "5",
                ]
            }
            Self::Quick => vec![
                "--config",
                "configs/quick.json",
                "--batch",
                "16",
                "--steps",
                "5",
            ],
        }
    }

    /// Arguments of the PyTorch peer: the same trunk, heads, input, batch and optimizer
    /// (`--config` gives it the quick profile's model and Adam, as `garm bench`).
    fn torch_args(self) -> Vec<&'static str> {
        match self {
            Self::R50 => vec![
                "--depth", "50", "--size", "224", "--batch", "30", "--steps", "3",
            ],
            Self::R18 => vec![
                "--depth", "18", "--size", "224", "--batch", "30", "--steps", "3",
            ],
            Self::R18Small => vec![
                "--depth", "18", "--size", "128", "--batch", "16", "--steps", "5",
            ],
            // The two command lines share --config, --batch and --steps.
            Self::Quick => self.garm_args(),
        }
    }

    fn batch(self) -> &'static str {
        match self {
            Self::R50 | Self::R18 => "30",
            Self::R18Small | Self::Quick => "16",
        }
    }
}

/// `key=value` lines of a benchmark's output.
pub fn parse_key_values(text: &str) -> BTreeMap<String, String> {
    text.lines()
        .filter_map(|line| line.split_once('='))
        .filter(|(k, _)| !k.is_empty() && !k.contains(' '))
        .map(|(k, v)| (k.to_string(), v.trim().to_string()))
        .collect()
}

fn run_capture(program: &Path, args: &[&str], root: &Path) -> Result<BTreeMap<String, String>> {
    println!("$ {} {}", program.display(), args.join(" "));
    let out = Command::new(program)
        .args(args)
        .current_dir(root)
        .output()
        .with_context(|| format!("cannot run {}", program.display()))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    print!("{stdout}");
    if !out.status.success() {
        bail!(
            "{} failed ({}): {}",
            program.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    // torch_garmnet.py prints a header line with spaces ("torch 2.x threads=2 ..."): keep
    // its key=value pairs too.
    let mut kv = parse_key_values(&stdout);
    for word in stdout.split_whitespace() {
        if let Some((k, v)) = word.split_once('=') {
            kv.entry(k.to_string()).or_insert_with(|| v.to_string());
        }
    }
    Ok(kv)
}

/// One row of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Which model.
    pub model: BenchModel,
    /// Trainable parameters (this project's count).
    pub params: String,
    /// (ours, PyTorch) for training img/s, batch-1 FPS, batch-N img/s.
    pub figures: [(f64, Option<f64>); 3],
    /// The median of the rounds' ratios (ours / PyTorch) of each figure.
    pub paired: [Option<f64>; 3],
    /// The ratio of the two sides' best rounds (interference on a shared machine only
    /// ever slows a round down, so the best round is the nearest to the machine's speed).
    pub best: [Option<f64>; 3],
}

fn number(kv: &BTreeMap<String, String>, key: &str) -> Result<f64> {
    kv.get(key)
        .with_context(|| format!("benchmark output has no `{key}`"))?
        .parse()
        .with_context(|| format!("`{key}` is not a number"))
}

/// The median of a non-empty list (the mean of the middle two for an even count).
pub fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let mid = v.len() / 2;
    if v.len().is_multiple_of(2) {
        (v[mid - 1] + v[mid]) / 2.0
    } else {
        v[mid]
    }
}

/// The median of the per-round ratios `ours[r] / theirs[r]`, or `None` without a peer.
pub fn paired_ratio(ours: &[f64], theirs: &[f64]) -> Option<f64> {
    if theirs.is_empty() || theirs.len() != ours.len() {
        return None;
    }
    let ratios: Vec<f64> = ours.iter().zip(theirs).map(|(a, b)| a / b).collect();
    Some(median(&ratios))
}

/// `max(ours) / max(theirs)`, or `None` without a peer.
pub fn best_ratio(ours: &[f64], theirs: &[f64]) -> Option<f64> {
    let best = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (!theirs.is_empty() && !ours.is_empty()).then(|| best(ours) / best(theirs))
}

/// The Markdown table of `rows`.
pub fn table(rows: &[Row]) -> String {
    let mut t = String::from(
        "| model | params | train img/s | torch | ratio (paired, best) | infer b1 FPS | torch | ratio (paired, best) | infer bN img/s | torch | ratio (paired, best) |\n\
         |-------|-------:|------:|------:|------:|------:|------:|------:|------:|------:|------:|\n",
    );
    for r in rows {
        t.push_str(&format!("| {} | {} ", r.model.label(), r.params));
        for (((ours, theirs), paired), best) in r.figures.into_iter().zip(r.paired).zip(r.best) {
            match (theirs, paired, best) {
                (Some(th), Some(p), Some(b)) => t.push_str(&format!(
                    "| {ours:.2} | {th:.2} | {:.2}x ({p:.2}x, {b:.2}x) ",
                    ours / th
                )),
                (Some(th), _, _) => {
                    t.push_str(&format!("| {ours:.2} | {th:.2} | {:.2}x ", ours / th))
                }
                (None, _, _) => t.push_str(&format!("| {ours:.2} | - | - ")),
            }
        }
        t.push_str("|\n");
    }
    t
}

/// Runs the benchmarks and prints the table.
pub fn bench(args: &BenchArgs, root: &Path, bin: &Path) -> Result<()> {
    let models = if args.models.is_empty() {
        BenchModel::ALL.to_vec()
    } else {
        args.models.clone()
    };
    let garm = bin.join("garm");
    let script = root.join("crates/model/benches/torch_garmnet.py");
    let mut rows = Vec::new();
    if args.rounds == 0 {
        bail!("--rounds must be at least 1");
    }
    for model in models {
        let bn_key = format!("infer_img_per_s_b{}", model.batch());
        let (mut ours, mut theirs) = (vec![Vec::new(); 3], vec![Vec::new(); 3]);
        let mut params = String::new();
        for round in 0..args.rounds {
            println!(
                "== {} (round {} of {})",
                model.label(),
                round + 1,
                args.rounds
            );
            let mut train = vec!["bench", "train", "--bridge"];
            train.extend(model.garm_args());
            let t = run_capture(&garm, &train, root)?;
            let mut infer = vec!["bench", "infer", "--bridge"];
            infer.extend(model.garm_args());
            let i = run_capture(&garm, &infer, root)?;
            params = i.get("params").cloned().unwrap_or_default();
            for (k, v) in [
                number(&t, "train_img_per_s")?,
                number(&i, "infer_fps_b1")?,
                number(&i, &bn_key)?,
            ]
            .into_iter()
            .enumerate()
            {
                ours[k].push(v);
            }
            if let Some(python) = &args.torch_python {
                let mut a = vec![script.to_str().context("non-UTF-8 path")?];
                a.extend(model.torch_args());
                let kv = run_capture(python, &a, root)?;
                // The same architecture or no comparison: the parameter counts must agree.
                let theirs_params = kv.get("params").map(String::as_str).unwrap_or("?");
                if theirs_params != params {
                    bail!(
                        "{}: the PyTorch peer has {theirs_params} parameters, garm bench {params}; \
                         the two are not the same architecture",
                        model.label()
                    );
                }
                for (k, key) in ["train_img_per_s", "infer_fps_b1", bn_key.as_str()]
                    .into_iter()
                    .enumerate()
                {
                    theirs[k].push(number(&kv, key)?);
                }
            }
            println!();
        }
        rows.push(Row {
            model,
            params,
            figures: [0, 1, 2].map(|k| {
                (
                    median(&ours[k]),
                    (!theirs[k].is_empty()).then(|| median(&theirs[k])),
                )
            }),
            paired: [0, 1, 2].map(|k| paired_ratio(&ours[k], &theirs[k])),
            best: [0, 1, 2].map(|k| best_ratio(&ours[k], &theirs[k])),
        });
    }
    println!("{}", table(&rows));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn medians() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert_eq!(median(&[7.0]), 7.0);
    }

    #[test]
    fn key_values_and_the_table() {
        let kv = parse_key_values("backend=cpu\ntrain_img_per_s=4.50\nnot a pair\n=x\n");
        assert_eq!(kv.get("train_img_per_s").map(String::as_str), Some("4.50"));
        assert_eq!(kv.len(), 2);
        let rows = [Row {
            model: BenchModel::R50,
            params: "28996459".into(),
            figures: [(4.5, Some(3.0)), (15.0, None), (20.0, Some(16.0))],
            paired: [Some(1.41), None, Some(1.2)],
            best: [Some(1.6), None, Some(1.1)],
        }];
        let t = table(&rows);
        // 4.5 / 3.0 = 1.50x; 20 / 16 = 1.25x; no peer for batch 1 here.
        assert!(t.contains("| ResNet-50 @224, batch 30 | 28996459 | 4.50 | 3.00 | 1.50x (1.41x, 1.60x) | 15.00 | - | - | 20.00 | 16.00 | 1.25x (1.20x, 1.10x) |"), "{t}");
    }

    /// Rounds in which both sides drift: ours 10, 20, 30 and PyTorch's 20, 10, 60 img/s.
    /// The medians are 20 and 20 (ratio 1.0x), but round by round ours was 0.5x, 2.0x and
    /// 0.5x PyTorch's, median 0.5x: the paired figure follows the rounds.
    #[test]
    fn paired_ratios_follow_the_rounds() {
        let (ours, theirs) = ([10.0, 20.0, 30.0], [20.0, 10.0, 60.0]);
        assert_eq!(median(&ours) / median(&theirs), 1.0);
        assert_eq!(paired_ratio(&ours, &theirs), Some(0.5));
        assert_eq!(paired_ratio(&ours, &[]), None);
        assert_eq!(paired_ratio(&ours, &[1.0]), None);
        // The best rounds: 30 against 60 img/s.
        assert_eq!(best_ratio(&ours, &theirs), Some(0.5));
        assert_eq!(best_ratio(&ours, &[]), None);
    }
}
