//! Outputs written beside their final path and renamed into place when complete.

use std::path::{Component, Path, PathBuf};

use crate::error::IoError;
use crate::interrupt;
use crate::lock::{OutputLock, remove_dead_siblings};

/// Refuses `out` if it exists and `force` is false, or if it overlaps any of
/// `inputs` (the same path, or one inside the other; even with `force`).
pub fn check_output(out: &Path, force: bool, inputs: &[&Path]) -> Result<(), IoError> {
    let out_abs = absolute(out);
    for input in inputs {
        let in_abs = absolute(input);
        if out_abs.starts_with(&in_abs) || in_abs.starts_with(&out_abs) {
            return Err(IoError::OverlapsInput {
                output: out.to_path_buf(),
                input: input.to_path_buf(),
            });
        }
    }
    if out.symlink_metadata().is_ok() && !force {
        return Err(IoError::Exists {
            path: out.to_path_buf(),
        });
    }
    Ok(())
}

/// Refuses two outputs of one command that are the same path or where one lies inside
/// the other: committing the second would replace the first, `--force` or not.
pub fn check_distinct(outputs: &[&Path]) -> Result<(), IoError> {
    for (i, first) in outputs.iter().enumerate() {
        let a = absolute(first);
        for second in &outputs[i + 1..] {
            let b = absolute(second);
            if a.starts_with(&b) || b.starts_with(&a) {
                return Err(IoError::OutputsOverlap {
                    first: first.to_path_buf(),
                    second: second.to_path_buf(),
                });
            }
        }
    }
    Ok(())
}

/// `path` made absolute and normalised lexically (`.` and `..` removed, no
/// symlinks resolved), so that overlap checks do not depend on how a path was
/// spelled. Symlinked ancestors that exist are resolved through
/// `canonicalize` of the longest existing prefix.
pub fn absolute(path: &Path) -> PathBuf {
    let joined = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_default().join(path)
    };
    let mut normal = PathBuf::new();
    for part in joined.components() {
        match part {
            Component::CurDir => {}
            Component::ParentDir => {
                normal.pop();
            }
            other => normal.push(other),
        }
    }
    // Resolve the existing prefix (symlinks), keep the rest as written.
    let mut prefix = normal.clone();
    let mut rest = Vec::new();
    while !prefix.exists() {
        match prefix.file_name() {
            Some(name) => rest.push(name.to_owned()),
            None => break,
        }
        if !prefix.pop() {
            break;
        }
    }
    let mut resolved = prefix.canonicalize().unwrap_or(prefix);
    for name in rest.into_iter().rev() {
        resolved.push(name);
    }
    resolved
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    File,
    Dir,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::File => "file",
            Kind::Dir => "directory",
        }
    }
}

/// An output being written: a temporary sibling of the final path
/// (`NAME.tmp-PID` for a directory, `STEM.tmp-PID.EXT` for a file, so the
/// extension a writer may look at is kept). [`Staged::commit`] renames it into
/// place; dropping it uncommitted removes it, and so does Ctrl-C once
/// [`interrupt::install`] has run.
#[derive(Debug)]
pub struct Staged {
    target: PathBuf,
    temp: PathBuf,
    kind: Kind,
    committed: bool,
    /// The parent folders this output created, deepest first: removed again, if still
    /// empty, when it is dropped uncommitted (a failed command leaves no empty folders).
    created_parents: Vec<PathBuf>,
    /// This process's claim on `target`, held until the output is committed or dropped.
    lock: Option<OutputLock>,
}

impl Staged {
    /// Stages a file output: checks `target` as [`check_output`] does and
    /// returns the temporary path to write (nothing is created yet).
    pub fn file(target: &Path, force: bool, inputs: &[&Path]) -> Result<Staged, IoError> {
        Staged::new(target, force, inputs, Kind::File)
    }

    /// Stages a directory output: checks `target` and creates the empty
    /// temporary directory (and the missing parents of `target`).
    pub fn dir(target: &Path, force: bool, inputs: &[&Path]) -> Result<Staged, IoError> {
        let staged = Staged::new(target, force, inputs, Kind::Dir)?;
        std::fs::create_dir(&staged.temp)
            .map_err(|e| IoError::io("create directory", &staged.temp, e))?;
        Ok(staged)
    }

    fn new(target: &Path, force: bool, inputs: &[&Path], kind: Kind) -> Result<Staged, IoError> {
        check_output(target, force, inputs)?;
        if let Ok(meta) = target.symlink_metadata() {
            let existing = if meta.is_dir() { Kind::Dir } else { Kind::File };
            if existing != kind {
                return Err(IoError::WrongKind {
                    existing: existing.name(),
                    wanted: kind.name(),
                    path: target.to_path_buf(),
                });
            }
        }
        let temp = temp_sibling(target, kind)?;
        let parent = temp.parent().filter(|p| !p.as_os_str().is_empty());
        let mut created_parents = Vec::new();
        let mut missing = parent;
        while let Some(dir) = missing.filter(|d| !d.as_os_str().is_empty() && !d.exists()) {
            created_parents.push(dir.to_path_buf());
            missing = dir.parent();
        }
        let mut staged = Staged {
            target: target.to_path_buf(),
            temp: temp.clone(),
            kind,
            committed: false,
            created_parents,
            lock: None,
        };
        // From here on, an error drops `staged`, which removes the folders it created (also
        // those a failing `create_dir_all` made before it failed).
        if let Some(parent) = parent {
            std::fs::create_dir_all(parent)
                .map_err(|e| IoError::io("create directory", parent, e))?;
        }
        // The claim, then the checks again: a writer that finished while this one started
        // has made the output exist, and without `force` it must not be replaced.
        staged.lock = Some(OutputLock::acquire(target)?);
        check_output(target, force, inputs)?;
        for path in remove_dead_siblings(target) {
            eprintln!(
                "warning: removed {}, left by a process that no longer exists",
                path.display()
            );
        }
        remove_path(&staged.temp).map_err(|e| IoError::io("remove stale", &staged.temp, e))?;
        interrupt::register(&staged.temp);
        Ok(staged)
    }

    /// Where to write: the temporary path.
    pub fn path(&self) -> &Path {
        &self.temp
    }

    /// The final path.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Renames the temporary path into place, replacing an existing output
    /// (which the constructor allowed), and returns the final path.
    pub fn commit(mut self) -> Result<PathBuf, IoError> {
        if self.kind == Kind::File && !self.temp.is_file() {
            return Err(IoError::io(
                "commit (nothing was written)",
                &self.temp,
                std::io::Error::from(std::io::ErrorKind::NotFound),
            ));
        }
        if self.target.symlink_metadata().is_ok() {
            // Move the old output aside first so that the rename cannot fail
            // half-way on a non-empty directory, then remove it.
            let old = temp_sibling(&self.target, self.kind)?.with_extension("old");
            std::fs::rename(&self.target, &old)
                .map_err(|e| IoError::io("move aside", &self.target, e))?;
            std::fs::rename(&self.temp, &self.target)
                .map_err(|e| IoError::io("rename into place", &self.target, e))?;
            remove_path(&old).map_err(|e| IoError::io("remove", &old, e))?;
        } else {
            std::fs::rename(&self.temp, &self.target)
                .map_err(|e| IoError::io("rename into place", &self.target, e))?;
        }
        self.committed = true;
        interrupt::unregister(&self.temp);
        Ok(self.target.clone())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        let claim = self.lock.take();
        if !self.committed {
            // The temporary path is this writer's only once it holds the claim: a writer
            // refused by another's claim removes nothing of it.
            if claim.is_some() {
                let _ = remove_path(&self.temp);
                interrupt::unregister(&self.temp);
            }
            // The claim goes before the parents: its lock file sits in the parent folder.
            drop(claim);
            // Deepest first; `remove_dir` refuses a folder that something else wrote into.
            for dir in &self.created_parents {
                if std::fs::remove_dir(dir).is_err() {
                    break;
                }
            }
        }
    }
}

/// Removes a file or a directory tree; a missing path is not an error.
pub fn remove_path(path: &Path) -> std::io::Result<()> {
    match path.symlink_metadata() {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
        Ok(meta) if meta.is_dir() => std::fs::remove_dir_all(path),
        Ok(_) => std::fs::remove_file(path),
    }
}

fn temp_sibling(target: &Path, kind: Kind) -> Result<PathBuf, IoError> {
    let pid = std::process::id();
    let name = target.file_name().ok_or_else(|| {
        IoError::io(
            "use as an output (no file name)",
            target,
            std::io::Error::from(std::io::ErrorKind::InvalidInput),
        )
    })?;
    let name = name.to_string_lossy();
    let temp_name = match (kind, target.extension()) {
        (Kind::File, Some(ext)) => {
            let stem = target.file_stem().unwrap_or_default().to_string_lossy();
            format!("{stem}.tmp-{pid}.{}", ext.to_string_lossy())
        }
        _ => format!("{name}.tmp-{pid}"),
    };
    Ok(target.with_file_name(temp_name))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_that_coincide_or_nest_are_refused_and_siblings_pass() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        // Spelled differently, the same path: `a/./x.json` is `a/x.json`.
        let same = check_distinct(&[&d.join("a/x.json"), &d.join("a/./x.json")]);
        assert!(
            matches!(same, Err(IoError::OutputsOverlap { .. })),
            "{same:?}"
        );
        // A file inside the other output's directory, in either order.
        for pair in [
            [d.join("o"), d.join("o/p.json")],
            [d.join("o/p.json"), d.join("o")],
        ] {
            let err = check_distinct(&[&pair[0], &pair[1]]).unwrap_err();
            assert_eq!(
                err.to_string(),
                format!(
                    "outputs {} and {} overlap",
                    pair[0].display(),
                    pair[1].display()
                )
            );
        }
        // `o2` starts with the string `o` but is not inside `o`.
        check_distinct(&[&d.join("o"), &d.join("o2"), &d.join("p.json")]).unwrap();
    }

    #[test]
    fn a_file_appears_only_on_commit_and_keeps_its_extension() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("pred.json");
        let staged = Staged::file(&target, false, &[]).unwrap();
        let temp_name = staged
            .path()
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        assert!(temp_name.starts_with("pred.tmp-") && temp_name.ends_with(".json"));
        std::fs::write(staged.path(), "{}").unwrap();
        assert!(!target.exists(), "visible before commit");
        assert_eq!(staged.commit().unwrap(), target);
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "{}");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "temp left"
        );
    }

    /// Issue 29: two writers of one output. The second is refused while the first holds
    /// the claim, and once the first has committed, a writer without `force` finds the
    /// output; a dead writer's leftover is removed by the next one.
    #[test]
    fn a_second_writer_is_refused_and_a_dead_ones_leftovers_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("bundle");
        let leftover = dir.path().join("bundle.tmp-99999999");
        std::fs::create_dir_all(leftover.join("images")).unwrap();
        let first = Staged::dir(&target, false, &[]).unwrap();
        assert!(!leftover.exists(), "the dead writer's temporary is gone");
        let err = Staged::dir(&target, false, &[]).unwrap_err();
        assert!(matches!(err, IoError::Locked { .. }), "{err}");
        std::fs::write(first.path().join("a"), "x").unwrap();
        first.commit().unwrap();
        let err = Staged::dir(&target, false, &[]).unwrap_err();
        assert!(matches!(err, IoError::Exists { .. }), "{err}");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["bundle"], "no lock or temporary is left");
    }

    #[test]
    fn dropping_uncommitted_removes_the_temporary_directory() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("overlays");
        {
            let staged = Staged::dir(&target, false, &[]).unwrap();
            std::fs::write(staged.path().join("a.png"), b"x").unwrap();
        }
        assert!(!target.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn a_dropped_output_removes_the_parents_it_created_and_only_those() {
        let dir = tempfile::tempdir().unwrap();
        // Two missing levels: both go again with the uncommitted output.
        drop(Staged::dir(&dir.path().join("a/b/out"), false, &[]).unwrap());
        assert!(
            !dir.path().join("a").exists(),
            "created parents left behind"
        );
        // A parent that existed before stays, even empty; one that another output wrote
        // into stays too.
        std::fs::create_dir(dir.path().join("kept")).unwrap();
        drop(Staged::file(&dir.path().join("kept/new/x.json"), false, &[]).unwrap());
        assert!(dir.path().join("kept").is_dir());
        assert!(!dir.path().join("kept/new").exists());
        let first = Staged::file(&dir.path().join("c/d/x.json"), false, &[]).unwrap();
        std::fs::write(dir.path().join("c/other.txt"), b"x").unwrap();
        drop(first);
        assert!(!dir.path().join("c/d").exists());
        assert!(dir.path().join("c/other.txt").is_file());
        // Committed: the parents are the output's and stay.
        let staged = Staged::file(&dir.path().join("e/f/x.json"), false, &[]).unwrap();
        std::fs::write(staged.path(), "{}").unwrap();
        staged.commit().unwrap();
        assert!(dir.path().join("e/f/x.json").is_file());
    }

    #[test]
    fn existing_outputs_need_force_and_are_replaced_whole() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out");
        std::fs::create_dir(&target).unwrap();
        std::fs::write(target.join("old.png"), b"old").unwrap();
        let err = Staged::dir(&target, false, &[]).unwrap_err();
        assert!(matches!(err, IoError::Exists { .. }), "{err}");
        assert!(err.to_string().ends_with(&target.display().to_string()));
        let staged = Staged::dir(&target, true, &[]).unwrap();
        std::fs::write(staged.path().join("new.png"), b"new").unwrap();
        staged.commit().unwrap();
        let names: Vec<_> = std::fs::read_dir(&target)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert_eq!(
            names,
            ["new.png"],
            "the old files must go with the old output"
        );
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_file_does_not_replace_a_directory() {
        let dir = tempfile::tempdir().unwrap();
        let err = Staged::file(dir.path(), true, &[]).unwrap_err();
        assert!(matches!(err, IoError::WrongKind { .. }), "{err}");
    }

    #[test]
    fn outputs_inside_inputs_are_refused_even_with_force() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("bundle");
        std::fs::create_dir(&input).unwrap();
        // Spelled through `..` to check the lexical normalisation.
        let inside = input.join("x").join("..").join("images").join("a.png");
        let err = check_output(&inside, true, &[&input]).unwrap_err();
        assert!(matches!(err, IoError::OverlapsInput { .. }), "{err}");
        let outside = dir.path().join("bundle-show.png");
        check_output(&outside, false, &[&input]).unwrap();
    }
}
