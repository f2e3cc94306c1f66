//! Output folders and files, prepared before any work and replaced only at the end
//! (docs/cli.md, "Output"): a run writes into a fresh folder beside `-o DIR` and renames
//! it to `DIR` when it is done, so it never mixes with an earlier run's files, and a run
//! that fails leaves the old `DIR` as it was.

use std::path::{Path, PathBuf};

use thiserror::Error;

/// The file every run leaves in its output folder: it marks the folder as one that a
/// later run may replace without `--force`.
pub const MARKER: &str = ".embodied-out";

/// Why an output cannot be used; each says what to do.
#[derive(Debug, Error)]
pub enum OutputError {
    /// `--out` names a file, not a folder.
    #[error("{flag} {path}: exists and is not a folder")]
    NotAFolder {
        /// The flag.
        flag: &'static str,
        /// The path given.
        path: PathBuf,
    },
    /// `--json` names a folder, not a file.
    #[error("{flag} {path}: is a folder; give a file name")]
    FolderNotFile {
        /// The flag.
        flag: &'static str,
        /// The path given.
        path: PathBuf,
    },
    /// `--out` names a non-empty folder that no earlier run wrote.
    #[error(
        "{flag} {path}: the folder holds files that no earlier run wrote (it has no {MARKER}); \
         give an empty or new folder, or --force to replace it"
    )]
    ForeignFolder {
        /// The flag.
        flag: &'static str,
        /// The folder.
        path: PathBuf,
    },
    /// The folder that would hold the output is missing or not writable.
    #[error("{flag} {path}: cannot write beside it in {parent}: {source}")]
    NotWritable {
        /// The flag.
        flag: &'static str,
        /// The path given.
        path: PathBuf,
        /// The folder that must be writable.
        parent: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Renaming the finished output into place failed.
    #[error("moving the finished output {from} to {to}: {source}")]
    Replace {
        /// Where the output was written.
        from: PathBuf,
        /// Where it should have gone.
        to: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// `-o/--out DIR` and `--force`, the same in every binary (flattened into its clap
/// arguments).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct OutArgs {
    /// Output folder (default: results/BINARY). Replaced only at the end of a run;
    /// see "Output" below.
    #[arg(short = 'o', long = "out", value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Replace --out even when it holds files that no earlier run wrote.
    #[arg(long)]
    pub force: bool,
}

impl OutArgs {
    /// The folder given, or `default`.
    pub fn dir_or(&self, default: &str) -> PathBuf {
        self.out.clone().unwrap_or_else(|| PathBuf::from(default))
    }

    /// Prepares the folder given, or `default` (see [`OutDir::prepare`]).
    pub fn prepare_or(&self, default: &str) -> Result<OutDir, OutputError> {
        OutDir::prepare(&self.dir_or(default), self.force)
    }

    /// Prepares the folder given, if one was.
    pub fn prepare(&self) -> Result<Option<OutDir>, OutputError> {
        self.out
            .as_deref()
            .map(|dir| OutDir::prepare(dir, self.force))
            .transpose()
    }
}

/// The folder a run writes into ([`OutDir::path`]), renamed to the folder the user gave
/// by [`OutDir::commit`]; dropped without a commit (the run failed), it is removed.
#[derive(Debug)]
pub struct OutDir {
    target: PathBuf,
    work: PathBuf,
    committed: bool,
}

fn sibling(path: &Path, tag: &str) -> PathBuf {
    let name = path
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!("{name}.{tag}-{}", std::process::id()))
}

fn parent_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Whether `dir` may be replaced without `--force`: it is empty, holds [`MARKER`], or
/// holds only folders that do (`results/` after `evr-touch` and `evr-clear` wrote
/// `results/evr-touch` and `results/evr-clear`, replaced by `reproduce -o results`).
fn is_earlier_output(dir: &Path) -> bool {
    if dir.join(MARKER).exists() {
        return true;
    }
    std::fs::read_dir(dir).is_ok_and(|entries| {
        entries
            .filter_map(Result::ok)
            .all(|e| e.path().join(MARKER).exists())
    })
}

impl OutDir {
    /// Checks `dir` before any work and creates the fresh folder beside it that the run
    /// writes into: `dir` must be missing, empty, an earlier run's output (it holds
    /// [`MARKER`]), or any folder with `force`; its parent folder is created if missing
    /// and must be writable.
    pub fn prepare(dir: &Path, force: bool) -> Result<Self, OutputError> {
        let flag = "--out";
        if dir.exists() {
            if !dir.is_dir() {
                return Err(OutputError::NotAFolder {
                    flag,
                    path: dir.to_path_buf(),
                });
            }
            if !force && !is_earlier_output(dir) {
                return Err(OutputError::ForeignFolder {
                    flag,
                    path: dir.to_path_buf(),
                });
            }
        }
        let parent = parent_of(dir);
        let not_writable = |source| OutputError::NotWritable {
            flag,
            path: dir.to_path_buf(),
            parent: parent.clone(),
            source,
        };
        std::fs::create_dir_all(&parent).map_err(not_writable)?;
        let work = sibling(dir, "partial");
        if work.exists() {
            // A leftover of a crashed run with our process id: not anyone's results.
            let _ = std::fs::remove_dir_all(&work);
        }
        std::fs::create_dir(&work).map_err(not_writable)?;
        std::fs::write(
            work.join(MARKER),
            "written by an embodied binary (docs/cli.md)\n",
        )
        .map_err(not_writable)?;
        Ok(Self {
            target: dir.to_path_buf(),
            work,
            committed: false,
        })
    }

    /// Where the run writes its files now.
    pub fn path(&self) -> &Path {
        &self.work
    }

    /// Where the files will be after [`OutDir::commit`] (the folder the user gave).
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Moves the finished output to the folder the user gave, replacing what was there;
    /// returns that folder.
    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        let replace = |source| OutputError::Replace {
            from: self.work.clone(),
            to: self.target.clone(),
            source,
        };
        let old = sibling(&self.target, "old");
        let had_old = self.target.exists();
        if had_old {
            std::fs::rename(&self.target, &old).map_err(replace)?;
        }
        if let Err(e) = std::fs::rename(&self.work, &self.target) {
            if had_old {
                let _ = std::fs::rename(&old, &self.target);
            }
            return Err(replace(e));
        }
        self.committed = true;
        if had_old {
            let _ = std::fs::remove_dir_all(&old);
        }
        Ok(self.target.clone())
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.work);
        }
    }
}

/// A single output file (`--json FILE`): checked before any work, written beside it and
/// renamed over it by [`OutFile::write_json`].
#[derive(Debug, Clone)]
pub struct OutFile {
    target: PathBuf,
}

impl OutFile {
    /// Checks that `file` (given as `flag`) can be written: not a folder, its parent
    /// folder existing (or creatable) and writable.
    pub fn prepare(flag: &'static str, file: &Path) -> Result<Self, OutputError> {
        if file.is_dir() {
            return Err(OutputError::FolderNotFile {
                flag,
                path: file.to_path_buf(),
            });
        }
        let parent = parent_of(file);
        let probe = sibling(file, "probe");
        std::fs::create_dir_all(&parent)
            .and_then(|()| std::fs::write(&probe, b""))
            .and_then(|()| std::fs::remove_file(&probe))
            .map_err(|source| OutputError::NotWritable {
                flag,
                path: file.to_path_buf(),
                parent,
                source,
            })?;
        Ok(Self {
            target: file.to_path_buf(),
        })
    }

    /// The file's final path.
    pub fn path(&self) -> &Path {
        &self.target
    }

    /// Writes `value` as pretty JSON beside the file and renames it over the file.
    pub fn write_json(&self, value: &impl serde::Serialize) -> anyhow::Result<()> {
        let work = sibling(&self.target, "partial");
        crate::report::write_json(&work, value)?;
        std::fs::rename(&work, &self.target).map_err(|source| OutputError::Replace {
            from: work.clone(),
            to: self.target.clone(),
            source,
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn files(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_rerun_replaces_the_earlier_output_without_stale_files() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("run");
        let first = OutDir::prepare(&out, false).unwrap();
        std::fs::write(first.path().join("stale.csv"), "1").unwrap();
        first.commit().unwrap();
        let second = OutDir::prepare(&out, false).unwrap();
        // Until the commit the old results stay where they were.
        assert!(out.join("stale.csv").exists());
        std::fs::write(second.path().join("results.json"), "{}").unwrap();
        second.commit().unwrap();
        assert_eq!(files(&out), [MARKER, "results.json"]);
        assert_eq!(files(tmp.path()), ["run"], "no partial or old folder left");
    }

    #[test]
    fn a_failed_run_leaves_the_old_output_as_it_was() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("run");
        let first = OutDir::prepare(&out, false).unwrap();
        std::fs::write(first.path().join("results.json"), "old").unwrap();
        first.commit().unwrap();
        let failed = OutDir::prepare(&out, false).unwrap();
        std::fs::write(failed.path().join("results.json"), "new").unwrap();
        drop(failed);
        assert_eq!(
            std::fs::read_to_string(out.join("results.json")).unwrap(),
            "old"
        );
        assert_eq!(files(tmp.path()), ["run"]);
    }

    #[test]
    fn a_foreign_folder_is_refused_unless_forced_and_a_file_always() {
        let tmp = tempfile::tempdir().unwrap();
        let mine = tmp.path().join("notes");
        std::fs::create_dir(&mine).unwrap();
        std::fs::write(mine.join("thesis.tex"), "x").unwrap();
        let err = OutDir::prepare(&mine, false).unwrap_err();
        assert!(matches!(err, OutputError::ForeignFolder { .. }), "{err}");
        assert!(err.to_string().contains("--force"), "{err}");
        assert!(mine.join("thesis.tex").exists());
        OutDir::prepare(&mine, true).unwrap().commit().unwrap();
        assert_eq!(files(&mine), [MARKER]);
        let file = tmp.path().join("file.txt");
        std::fs::write(&file, "x").unwrap();
        assert!(matches!(
            OutDir::prepare(&file, true),
            Err(OutputError::NotAFolder { .. })
        ));
    }

    #[test]
    fn a_folder_of_earlier_outputs_is_an_earlier_output_and_a_mixed_one_is_not() {
        let tmp = tempfile::tempdir().unwrap();
        let results = tmp.path().join("results");
        for name in ["evr-touch", "evr-clear"] {
            OutDir::prepare(&results.join(name), false)
                .unwrap()
                .commit()
                .unwrap();
        }
        assert!(is_earlier_output(&results));
        std::fs::write(results.join("notes.txt"), "mine").unwrap();
        assert!(!is_earlier_output(&results));
        assert!(matches!(
            OutDir::prepare(&results, false),
            Err(OutputError::ForeignFolder { .. })
        ));
    }

    #[test]
    fn an_output_under_a_file_is_refused_before_any_work() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("file.txt");
        std::fs::write(&file, "x").unwrap();
        let err = OutDir::prepare(&file.join("out"), false).unwrap_err();
        assert!(matches!(err, OutputError::NotWritable { .. }), "{err}");
        let err = OutFile::prepare("--json", &file.join("r.json")).unwrap_err();
        assert!(err.to_string().starts_with("--json "), "{err}");
        let ok = OutFile::prepare("--json", &tmp.path().join("new/r.json")).unwrap();
        ok.write_json(&serde_json::json!({"a": 1})).unwrap();
        assert!(ok.path().exists());
    }
}
