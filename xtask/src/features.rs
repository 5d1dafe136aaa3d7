//! `cargo xtask features`: checks that building with the wgpu backend changes the features
//! of no crate outside burn's own stack, so that the GPU build CI runs after the default one
//! recompiles burn and adds the wgpu crates instead of recompiling polars and most of the
//! graph (issue 14; the unification list is a block of `crates/model/Cargo.toml`).
//!
//! It compares `cargo tree -e features` of the workspace with and without the feature:
//! every package present in both trees must have the same feature set, except the packages
//! that are rebuilt by the feature anyway (burn's crates and the workspace's crates above
//! them). Build-time crates count too: syn 3 gaining `visit-mut` (burn's derive macros ask
//! for it) recompiles serde_derive, and with it everything that derives serde.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::{Context, Result, bail};

use crate::gpu::FEATURE;

/// Package (`name vX.Y.Z`) -> the union of its enabled features over the tree.
pub type FeatureSets = BTreeMap<String, BTreeSet<String>>;

/// Parses `cargo tree --prefix none -e features -f '{p} {f}'`. Package lines are
/// `name vX.Y.Z [(path) | (proc-macro)] [f1,f2,...] [(*)]`; the tree's feature-node lines
/// (`name feature "x"`) repeat what package lines say and are skipped.
pub fn parse_tree(text: &str) -> FeatureSets {
    let mut sets = FeatureSets::new();
    for line in text.lines() {
        let mut tokens = line.split_whitespace();
        let (Some(name), Some(version)) = (tokens.next(), tokens.next()) else {
            continue;
        };
        let is_version = version
            .strip_prefix('v')
            .is_some_and(|rest| rest.chars().next().is_some_and(|c| c.is_ascii_digit()));
        if !is_version {
            continue;
        }
        let features = sets.entry(format!("{name} {version}")).or_default();
        for token in tokens.filter(|t| !t.starts_with('(')) {
            features.extend(token.split(',').filter(|f| !f.is_empty()).map(String::from));
        }
    }
    sets
}

/// Packages whose features legitimately change with the GPU feature: they are rebuilt by
/// it whatever the rest of the graph does.
fn rebuilt_anyway(package: &str) -> bool {
    let name = package.split(' ').next().unwrap_or_default();
    name == "burn" || name.starts_with("burn-") || name.starts_with("garm-")
}

/// Packages in both trees whose features differ (and are not rebuilt anyway), with the
/// features the GPU build adds and removes.
pub fn drift(default: &FeatureSets, gpu: &FeatureSets) -> Vec<(String, Vec<String>, Vec<String>)> {
    default
        .iter()
        .filter(|(package, _)| !rebuilt_anyway(package))
        .filter_map(|(package, base)| {
            let with = gpu.get(package)?;
            let added: Vec<String> = with.difference(base).cloned().collect();
            let removed: Vec<String> = base.difference(with).cloned().collect();
            (!added.is_empty() || !removed.is_empty()).then(|| (package.clone(), added, removed))
        })
        .collect()
}

fn tree(root: &Path, extra: &[&str]) -> Result<FeatureSets> {
    let out = crate::gpu::cargo()
        .current_dir(root)
        .args([
            "tree",
            "--workspace",
            "-e",
            "features",
            "--prefix",
            "none",
            "-f",
            "{p} {f}",
        ])
        .args(extra)
        .output()
        .context("cannot run cargo tree")?;
    if !out.status.success() {
        bail!(
            "cargo tree {extra:?} failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(parse_tree(&String::from_utf8_lossy(&out.stdout)))
}

/// See the module docs; an error lists every drifting package.
pub fn check(root: &Path) -> Result<()> {
    let default = tree(root, &[])?;
    let gpu = tree(root, &["--features", FEATURE])?;
    let drifted = drift(&default, &gpu);
    if drifted.is_empty() {
        println!(
            "features: --features {FEATURE} changes no crate outside burn's stack ({} packages compared)",
            default.keys().filter(|p| gpu.contains_key(*p)).count()
        );
        return Ok(());
    }
    let mut msg = format!(
        "--features {FEATURE} changes the features of {} crates outside burn's stack, so the \
         GPU build would recompile them and everything above them; add the features to the \
         unification block of crates/model/Cargo.toml:",
        drifted.len()
    );
    for (package, added, removed) in &drifted {
        msg.push_str(&format!("\n  {package}: adds {added:?}"));
        if !removed.is_empty() {
            msg.push_str(&format!(", removes {removed:?}"));
        }
    }
    bail!(msg)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-made excerpt in `cargo tree`'s format: serde gains `rc` with the feature
    /// (drift), burn-tensor gains `wgpu` (rebuilt anyway), hashbrown 0.13 exists only in
    /// the GPU tree (new, not compared), and feature-node lines are ignored.
    #[test]
    fn drift_names_shared_crates_outside_burn_only() {
        let default = parse_tree(
            "serde v1.0.230 alloc,default,std\n\
             serde feature \"std\"\n\
             burn-tensor v0.22.1 default\n\
             garm-data v0.1.0 (/w/crates/dataset) \n\
             polars v0.55.2 csv,parquet (*)\n",
        );
        let gpu = parse_tree(
            "serde v1.0.230 alloc,default,rc,std\n\
             serde feature \"rc\"\n\
             burn-tensor v0.22.1 default,wgpu\n\
             hashbrown v0.13.2 ahash\n\
             garm-data v0.1.0 (/w/crates/dataset) \n\
             polars v0.55.2 csv,parquet\n",
        );
        assert_eq!(
            default["polars v0.55.2"],
            BTreeSet::from(["csv".to_string(), "parquet".to_string()])
        );
        assert!(default["garm-data v0.1.0"].is_empty());
        let drifted = drift(&default, &gpu);
        assert_eq!(
            drifted,
            vec![("serde v1.0.230".to_string(), vec!["rc".to_string()], vec![])]
        );
    }

    #[test]
    fn proc_macro_marker_is_not_a_feature() {
        let sets = parse_tree("burn-derive v0.22.1 (proc-macro) \nsyn v3.0.10 full,visit\n");
        assert!(sets["burn-derive v0.22.1"].is_empty());
        assert_eq!(sets["syn v3.0.10"].len(), 2);
        assert!(rebuilt_anyway("burn-derive v0.22.1"));
        // Build-time crates are not exempt: serde_derive compiles against syn 3.
        assert!(!rebuilt_anyway("syn v3.0.10"));
    }
}
