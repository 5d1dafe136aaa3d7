//! `cargo xtask layers`: the dependency rules ARCHITECTURE.md states, checked against
//! `cargo metadata` instead of trusted.
//!
//! Every workspace package has a layer ([`LAYERS`]); a package may depend (normal, build or
//! dev) only on workspace packages of a lower layer, so dependencies point one way. On top
//! of that, [`FORBIDDEN`] lists packages that must not be reached at all, transitively
//! through any crate: `eval`, `runlog` and `report` never pull in burn, `kernels` never the
//! model or the data, and `xtask` links no workspace crate.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::path::Path;
use std::process::Command;

use anyhow::{Context, Result, bail};
use serde_json::Value;

/// Workspace packages by layer, lowest first. A package depends only on lower layers.
pub const LAYERS: &[&[&str]] = &[
    &["garm-io", "garm-taxonomy"],
    &["garm-layout"],
    &["garm-kernels", "garm-synth", "garm-eval", "garm-runlog"],
    &["garm-data"],
    &["garm-model", "garm-report"],
    &["garm-e2e"],
];

/// Packages that link no workspace crate at all (they call the binaries).
pub const STANDALONE: &[&str] = &["xtask"];

/// (package, forbidden package): the first must not reach the second through any chain
/// of normal or build dependencies, nor through its own dev-dependencies.
pub const FORBIDDEN: &[(&str, &str)] = &[
    ("garm-eval", "burn"),
    ("garm-runlog", "burn"),
    ("garm-report", "burn"),
    ("garm-taxonomy", "burn"),
    ("garm-io", "burn"),
    ("garm-layout", "burn"),
    ("garm-synth", "burn"),
    ("garm-kernels", "garm-model"),
    ("garm-kernels", "garm-data"),
];

/// One broken rule, as a sentence for the terminal.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Violation(pub String);

/// The dependency graph of a resolved workspace, by package name (the workspace has one
/// version of each of its own crates; external names that occur in several versions are
/// merged, which only makes the reachability checks stricter).
#[derive(Debug, Default)]
pub struct Graph {
    /// The workspace packages.
    pub members: BTreeSet<String>,
    /// Package -> (dependency, is the edge dev-only).
    pub edges: BTreeMap<String, Vec<(String, bool)>>,
}

impl Graph {
    /// Reads the output of `cargo metadata --format-version 1` (with its `resolve`).
    pub fn from_metadata(metadata: &Value) -> Result<Graph> {
        let packages = metadata["packages"]
            .as_array()
            .context("metadata has no packages")?;
        let mut name_of = BTreeMap::new();
        for p in packages {
            let id = p["id"].as_str().context("a package without an id")?;
            let name = p["name"].as_str().context("a package without a name")?;
            name_of.insert(id.to_string(), name.to_string());
        }
        let mut graph = Graph::default();
        for id in metadata["workspace_members"]
            .as_array()
            .context("no workspace_members")?
        {
            let id = id
                .as_str()
                .context("a workspace member that is not a string")?;
            let name = name_of
                .get(id)
                .with_context(|| format!("unknown member {id}"))?;
            graph.members.insert(name.clone());
        }
        let nodes = metadata["resolve"]["nodes"]
            .as_array()
            .context("metadata has no resolve graph (was --no-deps given?)")?;
        for node in nodes {
            let id = node["id"].as_str().context("a node without an id")?;
            let name = name_of
                .get(id)
                .with_context(|| format!("unknown node {id}"))?;
            let edges = graph.edges.entry(name.clone()).or_default();
            for dep in node["deps"].as_array().into_iter().flatten() {
                let pkg = dep["pkg"].as_str().context("a dependency without a pkg")?;
                let dep_name = name_of
                    .get(pkg)
                    .with_context(|| format!("unknown dep {pkg}"))?;
                let kinds: Vec<&str> = dep["dep_kinds"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .map(|k| k["kind"].as_str().unwrap_or("normal"))
                    .collect();
                let dev_only = !kinds.is_empty() && kinds.iter().all(|k| *k == "dev");
                edges.push((dep_name.clone(), dev_only));
            }
        }
        Ok(graph)
    }

    /// Every package `from` reaches: its own dependencies of every kind, then theirs
    /// without dev-dependencies (cargo never builds a dependency's tests).
    pub fn reachable(&self, from: &str) -> BTreeSet<String> {
        let mut seen = BTreeSet::new();
        let mut queue: VecDeque<String> = self
            .edges
            .get(from)
            .into_iter()
            .flatten()
            .map(|(d, _)| d.clone())
            .collect();
        while let Some(name) = queue.pop_front() {
            if !seen.insert(name.clone()) {
                continue;
            }
            for (dep, dev_only) in self.edges.get(&name).into_iter().flatten() {
                if !dev_only {
                    queue.push_back(dep.clone());
                }
            }
        }
        seen
    }
}

fn layer_of(name: &str) -> Option<usize> {
    LAYERS.iter().position(|layer| layer.contains(&name))
}

/// Every rule of this module that `graph` breaks, in a stable order.
pub fn violations(graph: &Graph) -> Vec<Violation> {
    let mut out = Vec::new();
    for member in &graph.members {
        if layer_of(member).is_none() && !STANDALONE.contains(&member.as_str()) {
            out.push(Violation(format!(
                "workspace package {member} has no layer: add it to xtask/src/layers.rs and to ARCHITECTURE.md"
            )));
        }
    }
    for member in &graph.members {
        for (dep, _) in graph.edges.get(member).into_iter().flatten() {
            if !graph.members.contains(dep) {
                continue;
            }
            if STANDALONE.contains(&member.as_str()) {
                out.push(Violation(format!("{member} links workspace crate {dep}")));
                continue;
            }
            if let (Some(from), Some(to)) = (layer_of(member), layer_of(dep))
                && to >= from
            {
                out.push(Violation(format!(
                    "{member} (layer {from}) depends on {dep} (layer {to}): dependencies point to lower layers only"
                )));
            }
        }
    }
    for (from, forbidden) in FORBIDDEN {
        if graph.members.contains(*from) && graph.reachable(from).contains(*forbidden) {
            out.push(Violation(format!(
                "{from} depends on {forbidden}, directly or through another crate"
            )));
        }
    }
    out
}

/// The host's target triple, from `rustc -vV`.
fn host_triple() -> Result<String> {
    let output = Command::new(std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into()))
        .arg("-vV")
        .output()
        .context("running rustc -vV")?;
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("host: ").map(str::to_string))
        .context("rustc -vV names no host")
}

/// Runs `cargo metadata` in `root` and checks it: offline (the lock file decides) and for
/// the host's platform only, so that no other platform's crates need downloading.
pub fn check(root: &Path) -> Result<()> {
    let host = host_triple()?;
    let output = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--offline",
            "--filter-platform",
            &host,
        ])
        .current_dir(root)
        .output()
        .context("running cargo metadata")?;
    if !output.status.success() {
        bail!(
            "cargo metadata failed: {}",
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    let metadata: Value =
        serde_json::from_slice(&output.stdout).context("parsing cargo metadata's output")?;
    let found = violations(&Graph::from_metadata(&metadata)?);
    if found.is_empty() {
        println!("dependency layers: every rule of ARCHITECTURE.md holds");
        return Ok(());
    }
    for v in &found {
        eprintln!("  {}", v.0);
    }
    bail!(
        "{} dependency rule(s) broken (xtask/src/layers.rs)",
        found.len()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// A metadata document of packages `(name, [(dep, kind)])`; every name starting with
    /// `garm-` or equal to `xtask` is a workspace member.
    fn metadata(packages: &[(&str, &[(&str, &str)])]) -> Value {
        let id = |n: &str| format!("{n} 0.1.0");
        let members: Vec<String> = packages
            .iter()
            .map(|(n, _)| *n)
            .filter(|n| n.starts_with("garm-") || *n == "xtask")
            .map(id)
            .collect();
        json!({
            "packages": packages.iter().map(|(n, _)| json!({"id": id(n), "name": n})).collect::<Vec<_>>(),
            "workspace_members": members,
            "resolve": {"nodes": packages.iter().map(|(n, deps)| json!({
                "id": id(n),
                "deps": deps.iter().map(|(d, kind)| json!({
                    "name": d, "pkg": id(d),
                    "dep_kinds": [{"kind": if *kind == "normal" { Value::Null } else { json!(kind) }}],
                })).collect::<Vec<_>>(),
            })).collect::<Vec<_>>()},
        })
    }

    fn check_of(packages: &[(&str, &[(&str, &str)])]) -> Vec<String> {
        violations(&Graph::from_metadata(&metadata(packages)).unwrap())
            .into_iter()
            .map(|v| v.0)
            .collect()
    }

    #[test]
    fn a_clean_graph_passes() {
        let found = check_of(&[
            ("garm-io", &[]),
            ("garm-eval", &[("garm-io", "normal"), ("serde", "normal")]),
            ("garm-model", &[("garm-eval", "normal"), ("burn", "normal")]),
            ("burn", &[]),
            ("serde", &[]),
            ("xtask", &[("serde", "normal")]),
        ]);
        assert!(found.is_empty(), "{found:?}");
    }

    #[test]
    fn burn_through_another_crate_is_caught() {
        // eval -> helper -> burn: two hops, no workspace crate on the way.
        let found = check_of(&[
            ("garm-eval", &[("helper", "normal")]),
            ("helper", &[("burn", "normal")]),
            ("burn", &[]),
        ]);
        assert_eq!(
            found,
            ["garm-eval depends on burn, directly or through another crate"]
        );
    }

    #[test]
    fn an_own_dev_dependency_counts_but_not_a_dependencys() {
        // report's own dev-dependency on burn is built for its tests: caught. The dev-
        // dependency of helper (a dependency of runlog) is never built: not caught.
        let found = check_of(&[
            ("garm-report", &[("burn", "dev")]),
            ("garm-runlog", &[("helper", "normal")]),
            ("helper", &[("burn", "dev")]),
            ("burn", &[]),
        ]);
        assert_eq!(
            found,
            ["garm-report depends on burn, directly or through another crate"]
        );
    }

    #[test]
    fn upward_and_sideways_edges_and_xtask_links_are_caught() {
        let found = check_of(&[
            (
                "garm-eval",
                &[("garm-model", "dev"), ("garm-runlog", "normal")],
            ),
            ("garm-model", &[]),
            ("garm-runlog", &[]),
            ("xtask", &[("garm-io", "normal")]),
            ("garm-io", &[]),
        ]);
        assert_eq!(
            found,
            [
                "garm-eval (layer 2) depends on garm-model (layer 4): dependencies point to lower layers only",
                "garm-eval (layer 2) depends on garm-runlog (layer 2): dependencies point to lower layers only",
                "xtask links workspace crate garm-io",
            ]
        );
    }

    #[test]
    fn a_package_without_a_layer_is_named() {
        let found = check_of(&[("garm-new", &[])]);
        assert_eq!(
            found,
            [
                "workspace package garm-new has no layer: add it to xtask/src/layers.rs and to ARCHITECTURE.md"
            ]
        );
    }

    #[test]
    fn the_workspace_keeps_its_rules() {
        // The real thing: the workspace's own metadata, as `cargo xtask layers` reads it.
        check(&crate::workspace_root()).unwrap();
    }
}
