//! ARCHITECTURE.md checked against the tree: one code-map heading per crate, every module
//! file or folder a section names exists in that crate, the table of dependency layers is
//! the one [`crate::layers`] enforces (generated between markers), and a crate README with
//! a module table names every top-level module of its crate.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::layers::{FORBIDDEN, LAYERS, STANDALONE};

const BEGIN: &str = "<!-- layers:begin -->";
const END: &str = "<!-- layers:end -->";

/// The layer table as ARCHITECTURE.md shows it, generated from [`LAYERS`], [`STANDALONE`]
/// and [`FORBIDDEN`].
pub fn layers_markdown() -> String {
    let mut out = String::from("| layer | crates | may depend on |\n|---|---|---|\n");
    for (i, layer) in LAYERS.iter().enumerate() {
        let names: Vec<String> = layer.iter().map(|n| format!("`{n}`")).collect();
        let below = if i == 0 {
            "no workspace crate".to_string()
        } else {
            format!("layers 0-{}", i - 1)
        };
        out.push_str(&format!("| {i} | {} | {below} |\n", names.join(", ")));
    }
    for name in STANDALONE {
        out.push_str(&format!(
            "| - | `{name}` | no workspace crate: it calls the binaries |\n"
        ));
    }
    out.push_str("\nNever reached through any chain of dependencies:");
    for (from, forbidden) in FORBIDDEN {
        out.push_str(&format!(" `{from}` -> `{forbidden}`;"));
    }
    out.pop();
    out.push_str(".\n");
    out
}

/// The code map's sections: (the folder the heading names, the section's text).
fn sections(md: &str) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = Vec::new();
    let mut current: Option<(String, String)> = None;
    for line in md.lines() {
        if line.starts_with("## ") || line.starts_with("### ") {
            out.extend(current.take());
            if let Some(rest) = line.strip_prefix("### `")
                && let Some(end) = rest.find('`')
            {
                current = Some((rest[..end].trim_end_matches('/').to_string(), String::new()));
            }
        } else if let Some((_, body)) = current.as_mut() {
            body.push_str(line);
            body.push('\n');
        }
    }
    out.extend(current);
    out
}

/// Backticked names in `text` that look like module paths: `foo.rs`, `dir/`, `dir/*`,
/// `dir/file.rs` (no spaces, no flags).
fn module_mentions(text: &str) -> Vec<String> {
    text.split('`')
        .skip(1)
        .step_by(2)
        .filter(|t| !t.contains(' ') && !t.starts_with('-'))
        .filter(|t| t.ends_with(".rs") || t.ends_with('/') || t.ends_with("/*"))
        .map(|t| t.trim_end_matches('*').to_string())
        .collect()
}

/// Whether `mention` (a file or a folder ending in `/`) exists anywhere under `src`.
fn exists_under(src: &Path, mention: &str) -> bool {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in fs::read_dir(dir).into_iter().flatten().flatten() {
            let path = entry.path();
            if path.is_dir() {
                out.push(path.clone());
                walk(&path, out);
            } else {
                out.push(path);
            }
        }
    }
    let mut paths = Vec::new();
    walk(src, &mut paths);
    let wanted = mention.trim_end_matches('/');
    paths.iter().any(|p| {
        let rel = p
            .strip_prefix(src)
            .unwrap_or(p)
            .to_string_lossy()
            .replace('\\', "/");
        let is_dir_mention = mention.ends_with('/');
        (rel == wanted || rel.ends_with(&format!("/{wanted}"))) && p.is_dir() == is_dir_mention
    })
}

/// The modules `src` declares at its top (`mod x;`, `pub mod x;`, `pub(crate) mod x;` in
/// `lib.rs` and `main.rs`).
fn top_modules(src: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for file in ["lib.rs", "main.rs"] {
        let Ok(text) = fs::read_to_string(src.join(file)) else {
            continue;
        };
        for line in text.lines() {
            let line = line.trim_start();
            let rest = ["pub(crate) mod ", "pub mod ", "mod "]
                .iter()
                .find_map(|p| line.strip_prefix(p));
            if let Some(name) = rest.and_then(|r| r.strip_suffix(';'))
                && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            {
                out.push(name.to_string());
            }
        }
    }
    out
}

/// Whether a README has a module table (a table whose first header cell is `module`).
fn has_module_table(readme: &str) -> bool {
    readme.lines().any(|l| {
        l.trim_start_matches('|')
            .trim_start()
            .starts_with("module |")
    })
}

/// The top-level modules of `crate_dir` that its README's module table does not name (as
/// `` `x` ``, `` `x.rs` `` or `` `x/` ``, anywhere in the README); empty for a README
/// without a module table.
fn unlisted_modules(crate_dir: &Path) -> Vec<String> {
    let Ok(readme) = fs::read_to_string(crate_dir.join("README.md")) else {
        return Vec::new();
    };
    if !has_module_table(&readme) {
        return Vec::new();
    }
    let named: BTreeSet<String> = module_mentions(&readme)
        .into_iter()
        .chain(readme.split('`').skip(1).step_by(2).map(str::to_string))
        .map(|m| {
            m.trim_end_matches('/')
                .trim_end_matches(".rs")
                .split('/')
                .next()
                .unwrap_or("")
                .to_string()
        })
        .collect();
    top_modules(&crate_dir.join("src"))
        .into_iter()
        .filter(|m| !named.contains(m))
        .collect()
}

/// Every way ARCHITECTURE.md (`md`) disagrees with the tree at `root`.
pub fn problems(root: &Path, md: &str) -> Result<Vec<String>> {
    let mut out = Vec::new();
    let sections = sections(md);
    let mut crates: Vec<String> = fs::read_dir(root.join("crates"))
        .with_context(|| format!("reading {}", root.join("crates").display()))?
        .flatten()
        .filter(|e| e.path().join("Cargo.toml").is_file())
        .map(|e| format!("crates/{}", e.file_name().to_string_lossy()))
        .collect();
    crates.sort();
    for krate in &crates {
        if !sections.iter().any(|(dir, _)| dir == krate) {
            out.push(format!("no code-map heading for {krate}"));
        }
    }
    for (dir, body) in &sections {
        let src = root.join(dir).join("src");
        if !root.join(dir).join("Cargo.toml").is_file() {
            out.push(format!("heading `{dir}` names no crate"));
            continue;
        }
        for mention in module_mentions(body) {
            if src.is_dir() && !exists_under(&src, &mention) {
                out.push(format!("{dir}: `{mention}` is not in {}", src.display()));
            }
        }
    }
    for krate in &crates {
        for module in unlisted_modules(&root.join(krate)) {
            out.push(format!(
                "{krate}/README.md: its module table does not name `{module}`"
            ));
        }
    }
    let table = md
        .split_once(BEGIN)
        .and_then(|(_, rest)| rest.split_once(END))
        .map(|(t, _)| t);
    match table {
        Some(table) if table.trim() == layers_markdown().trim() => {}
        Some(_) => out.push(format!(
            "the layer table between {BEGIN} and {END} is not xtask's: run `cargo xtask layers --write`"
        )),
        None => out.push(format!("no layer table between {BEGIN} and {END}")),
    }
    Ok(out)
}

/// Rewrites the generated layer table of `md` (between the markers); `None` without them.
pub fn with_layers(md: &str) -> Option<String> {
    let (head, rest) = md.split_once(BEGIN)?;
    let (_, tail) = rest.split_once(END)?;
    Some(format!("{head}{BEGIN}\n{}{END}{tail}", layers_markdown()))
}

/// `cargo xtask layers [--write]`: the dependency rules, then ARCHITECTURE.md against the
/// tree; `write` first regenerates the layer table in ARCHITECTURE.md.
pub fn check(root: &Path, write: bool) -> Result<()> {
    crate::layers::check(root)?;
    let path = root.join("ARCHITECTURE.md");
    let mut md =
        fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    if write {
        md = with_layers(&md)
            .with_context(|| format!("no {BEGIN} ... {END} markers in {}", path.display()))?;
        fs::write(&path, &md).with_context(|| format!("writing {}", path.display()))?;
    }
    let found = problems(root, &md)?;
    if found.is_empty() {
        println!("ARCHITECTURE.md: every crate has its heading, every module it names exists");
        return Ok(());
    }
    for p in &found {
        eprintln!("  {p}");
    }
    anyhow::bail!(
        "ARCHITECTURE.md disagrees with the tree in {} place(s): {}",
        found.len(),
        path.display()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mentions_are_module_paths_only() {
        let text = "`conv/` and `loss/*`, `fuse.rs`, `head/landmarks.rs`; not `--force`, \
                    `garm-data`, `a b.rs` or `Staged`";
        assert_eq!(
            module_mentions(text),
            ["conv/", "loss/", "fuse.rs", "head/landmarks.rs"]
        );
    }

    #[test]
    fn a_missing_module_and_a_missing_heading_are_named() {
        let tmp = tempdir("headings");
        for f in [
            "crates/a/src/lib.rs",
            "crates/a/src/conv/mod.rs",
            "crates/b/src/lib.rs",
        ] {
            let path = tmp.join(f);
            fs::create_dir_all(path.parent().unwrap()).unwrap();
            fs::write(path, "").unwrap();
        }
        for c in ["a", "b"] {
            fs::write(tmp.join(format!("crates/{c}/Cargo.toml")), "").unwrap();
        }
        let md = format!(
            "## Code map\n### `crates/a` (`a`)\n`conv/`, `lib.rs`, `gone.rs`, `conv.rs`\n\
             ## Invariants\n{BEGIN}\n{}{END}\n",
            layers_markdown()
        );
        let found = problems(&tmp, &md).unwrap();
        // `conv.rs` is named as a file but exists only as a folder: a stale mention too.
        let src = tmp.join("crates/a/src").display().to_string();
        assert_eq!(
            found,
            [
                "no code-map heading for crates/b".to_string(),
                format!("crates/a: `gone.rs` is not in {src}"),
                format!("crates/a: `conv.rs` is not in {src}"),
            ]
        );
        // A hand-edited table is caught; with_layers puts the generated one back.
        let edited = md.replace("| 0 |", "| zero |");
        assert!(
            problems(&tmp, &edited)
                .unwrap()
                .iter()
                .any(|p| p.contains("layer table"))
        );
        assert_eq!(with_layers(&edited).unwrap(), md);
        fs::remove_dir_all(&tmp).unwrap();
    }

    #[test]
    fn a_module_missing_from_a_readme_table_is_named() {
        let tmp = tempdir("readme");
        fs::create_dir_all(tmp.join("src")).unwrap();
        fs::write(
            tmp.join("src/lib.rs"),
            "pub mod alpha;\nmod beta;\npub(crate) mod gamma;\n// mod no;\n",
        )
        .unwrap();
        fs::write(tmp.join("src/main.rs"), "mod cli;\n").unwrap();
        let readme = "| module | holds |\n|---|---|\n| `alpha.rs` | a |\n| `gamma/` | g |\n";
        fs::write(tmp.join("README.md"), readme).unwrap();
        assert_eq!(unlisted_modules(&tmp), ["beta", "cli"]);
        // Without a module table the README is prose and is not checked.
        fs::write(tmp.join("README.md"), "`alpha` only\n").unwrap();
        assert!(unlisted_modules(&tmp).is_empty());
        fs::remove_dir_all(&tmp).unwrap();
    }

    #[test]
    fn the_table_names_every_layer_and_rule() {
        let table = layers_markdown();
        for layer in LAYERS {
            for name in *layer {
                assert!(table.contains(&format!("`{name}`")), "{name}");
            }
        }
        assert!(table.contains("`garm-eval` -> `burn`"));
        assert!(table.contains("| 1 | `garm-layout`"));
        assert!(table.contains("| 2 | `garm-kernels`"));
        assert!(table.contains("layers 0-1 |"));
    }

    #[test]
    fn architecture_md_matches_the_tree() {
        let root = crate::workspace_root();
        let md = fs::read_to_string(root.join("ARCHITECTURE.md")).unwrap();
        let found = problems(&root, &md).unwrap();
        assert!(found.is_empty(), "ARCHITECTURE.md: {found:#?}");
    }

    /// A fresh folder under the system's temp dir (xtask has no tempfile dependency).
    fn tempdir(test: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("xtask-arch-{test}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }
}
