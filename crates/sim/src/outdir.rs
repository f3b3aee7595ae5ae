//! Output folders that hold either the previous complete run or the new complete run,
//! never a mixture and never a half-written file.
//!
//! [`OutputDir::prepare`] checks the folder before anything is simulated: it must be a
//! folder (or not exist yet), hold nothing but files the tool itself writes, and its parent
//! must be writable. The new run is written into a staging folder beside it
//! (`.NAME.partial-PID`); [`OutputDir::commit`] then puts the staging folder in the
//! folder's place in one step (Linux: `renameat2` with `RENAME_EXCHANGE`; elsewhere two
//! renames) and removes the previous run. Files of the previous run that the new run does
//! not write are not carried over; `commit` lists them.
//!
//! A process killed at any moment leaves the folder as it was or as the new run left it;
//! what it leaves beside it (a staging folder) is removed by the next `prepare` of the same
//! folder once its process is gone.

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};

/// Why an output folder cannot be used.
#[derive(Debug)]
pub struct OutDirError {
    /// The folder as given.
    pub path: PathBuf,
    /// What is wrong.
    pub reason: String,
}

impl fmt::Display for OutDirError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "output folder `{}`: {}",
            self.path.display(),
            self.reason
        )
    }
}

impl std::error::Error for OutDirError {}

/// What [`OutputDir::commit`] did besides putting the new run in place.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Committed {
    /// Files of the previous run that the new run did not write (removed with it).
    pub cleared: Vec<String>,
}

impl Committed {
    /// Tells the user what left `target` with the earlier `what` (a run, a sweep) and
    /// where the outputs are.
    pub fn announce(&self, what: &str, target: &std::path::Path) {
        if !self.cleared.is_empty() {
            crate::console::line(&format!(
                "removed from the earlier {what} in {}: {}",
                target.display(),
                self.cleared.join(", ")
            ));
        }
        crate::console::line(&format!("outputs in {}", target.display()));
    }
}

/// An output folder being written: the files go into a staging folder until
/// [`OutputDir::commit`].
#[derive(Debug)]
pub struct OutputDir {
    target: PathBuf,
    staging: PathBuf,
    previous: Vec<String>,
    removed_leftovers: Vec<PathBuf>,
    committed: bool,
}

/// The staging-folder prefix of `name`: `.NAME.partial-`.
fn staging_prefix(name: &str) -> String {
    format!(".{name}.partial-")
}

/// A process with this id is running (Linux: `/proc/PID` exists; elsewhere assumed).
fn process_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new("/proc").join(pid.to_string()).exists()
    } else {
        true
    }
}

impl OutputDir {
    /// Checks `target` and creates the staging folder beside it. `ours(name)` says whether
    /// a file name is one the tool writes; anything else in `target` (or any sub-folder) is
    /// an error, since the folder is replaced as a whole.
    ///
    /// Staging folders of earlier runs of `target` whose process is gone are removed (see
    /// [`OutputDir::removed_leftovers`]).
    ///
    /// # Errors
    /// `target` is a file, holds something the tool did not write, or its parent folder
    /// cannot be created or written.
    pub fn prepare(target: &Path, ours: impl Fn(&str) -> bool) -> Result<Self, OutDirError> {
        let fail = |reason: String| OutDirError {
            path: target.to_path_buf(),
            reason,
        };
        let name = target
            .file_name()
            .and_then(|n| n.to_str())
            .filter(|n| !n.is_empty() && *n != "." && *n != "..")
            .ok_or_else(|| {
                fail("needs a final folder name (not `/`, `.` or `..`), in UTF-8".into())
            })?
            .to_owned();
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let mut previous = Vec::new();
        match std::fs::symlink_metadata(target) {
            Ok(meta) if meta.is_dir() => {
                let entries = std::fs::read_dir(target)
                    .map_err(|e| fail(format!("cannot be listed: {e}")))?;
                for entry in entries {
                    let entry = entry.map_err(|e| fail(format!("cannot be listed: {e}")))?;
                    let file_name = entry.file_name().to_string_lossy().into_owned();
                    let is_file = entry.file_type().map(|t| t.is_file()).unwrap_or(false);
                    if !is_file || !ours(&file_name) {
                        return Err(fail(format!(
                            "holds `{file_name}`, which this tool does not write; the folder \
                             is replaced as a whole by each run, so give one of its own (or \
                             move `{file_name}` out)"
                        )));
                    }
                    previous.push(file_name);
                }
            }
            Ok(_) => {
                return Err(fail(
                    "exists and is not a folder (give a folder path; it is created if \
                     needed)"
                        .into(),
                ));
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            Err(e) => return Err(fail(format!("cannot be read: {e}"))),
        }
        previous.sort();
        std::fs::create_dir_all(&parent).map_err(|e| {
            fail(format!(
                "cannot create its parent folder `{}`: {e}",
                parent.display()
            ))
        })?;

        // Staging folders of runs killed before they finished.
        let prefix = staging_prefix(&name);
        let mut removed_leftovers = Vec::new();
        if let Ok(entries) = std::fs::read_dir(&parent) {
            for entry in entries.flatten() {
                let entry_name = entry.file_name().to_string_lossy().into_owned();
                let Some(pid) = entry_name
                    .strip_prefix(&prefix)
                    .and_then(|p| p.parse::<u32>().ok())
                else {
                    continue;
                };
                if pid != std::process::id()
                    && !process_alive(pid)
                    && std::fs::remove_dir_all(entry.path()).is_ok()
                {
                    removed_leftovers.push(entry.path());
                }
            }
        }

        let staging = parent.join(format!("{prefix}{}", std::process::id()));
        if staging.exists() {
            std::fs::remove_dir_all(&staging).map_err(|e| {
                fail(format!(
                    "cannot clear the staging folder `{}`: {e}",
                    staging.display()
                ))
            })?;
        }
        std::fs::create_dir(&staging).map_err(|e| {
            fail(format!(
                "cannot write beside it (staging folder `{}`): {e}",
                staging.display()
            ))
        })?;
        Ok(Self {
            target: target.to_path_buf(),
            staging,
            previous,
            removed_leftovers,
            committed: false,
        })
    }

    /// The folder the run ends up in.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Where a file `name` of the new run is written before [`OutputDir::commit`].
    pub fn path(&self, name: &str) -> PathBuf {
        self.staging.join(name)
    }

    /// The staging folder.
    pub fn staging(&self) -> &Path {
        &self.staging
    }

    /// Staging folders of earlier, killed runs that [`OutputDir::prepare`] removed.
    pub fn removed_leftovers(&self) -> &[PathBuf] {
        &self.removed_leftovers
    }

    /// Writes `bytes` to the new run's file `name`.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write(&self, name: &str, bytes: impl AsRef<[u8]>) -> io::Result<()> {
        std::fs::write(self.path(name), bytes)
            .map_err(|e| io::Error::new(e.kind(), format!("{name}: {e}")))
    }

    /// Puts the new run in place of the folder's content in one step and removes the
    /// previous run.
    ///
    /// # Errors
    /// The folder cannot be replaced; it then still holds the previous run.
    pub fn commit(mut self) -> io::Result<Committed> {
        let written: Vec<String> = std::fs::read_dir(&self.staging)?
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        let cleared = self
            .previous
            .iter()
            .filter(|name| !written.contains(name))
            .cloned()
            .collect();
        let replaced = self.target.exists();
        if replaced {
            exchange(&self.staging, &self.target)?;
        } else {
            std::fs::rename(&self.staging, &self.target)?;
        }
        self.committed = true;
        if replaced {
            // The staging path now holds the previous run.
            std::fs::remove_dir_all(&self.staging)?;
        }
        Ok(Committed { cleared })
    }
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        if !self.committed {
            // An error before the commit: the folder keeps the previous run.
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// Swaps two folders atomically.
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> io::Result<()> {
    use rustix::fs::{CWD, RenameFlags, renameat_with};
    match renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE) {
        Ok(()) => Ok(()),
        // Filesystems without RENAME_EXCHANGE (some network ones).
        Err(e) if e == rustix::io::Errno::INVAL || e == rustix::io::Errno::NOSYS => {
            swap_by_renames(a, b)
        }
        Err(e) => Err(io::Error::from(e)),
    }
}

/// Swaps two folders (not atomically: a kill between the renames leaves `b` absent and its
/// previous content in `a`).
#[cfg(not(target_os = "linux"))]
fn exchange(a: &Path, b: &Path) -> io::Result<()> {
    swap_by_renames(a, b)
}

fn swap_by_renames(a: &Path, b: &Path) -> io::Result<()> {
    let mut aside = a.as_os_str().to_owned();
    aside.push(".previous");
    let aside = PathBuf::from(aside);
    std::fs::rename(b, &aside)?;
    if let Err(e) = std::fs::rename(a, b) {
        let _ = std::fs::rename(&aside, b);
        return Err(e);
    }
    std::fs::rename(&aside, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("kestrel-outdir-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn ours(name: &str) -> bool {
        name.ends_with(".txt")
    }

    #[test]
    fn a_new_run_replaces_the_old_one_and_names_what_it_dropped() {
        let root = scratch("replace");
        let out = root.join("run");
        let first = OutputDir::prepare(&out, ours).unwrap();
        first.write("a.txt", "old a").unwrap();
        first.write("b.txt", "old b").unwrap();
        assert!(first.commit().unwrap().cleared.is_empty());

        let second = OutputDir::prepare(&out, ours).unwrap();
        second.write("a.txt", "new a").unwrap();
        // Until the commit the folder is the old run.
        assert_eq!(std::fs::read_to_string(out.join("b.txt")).unwrap(), "old b");
        let done = second.commit().unwrap();
        assert_eq!(done.cleared, ["b.txt"]);
        assert_eq!(std::fs::read_to_string(out.join("a.txt")).unwrap(), "new a");
        assert!(!out.join("b.txt").exists());
        // Nothing is left beside the folder.
        let names: Vec<_> = std::fs::read_dir(&root).unwrap().flatten().collect();
        assert_eq!(names.len(), 1);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn an_abandoned_run_leaves_the_old_one() {
        let root = scratch("abandon");
        let out = root.join("run");
        let first = OutputDir::prepare(&out, ours).unwrap();
        first.write("a.txt", "old").unwrap();
        first.commit().unwrap();
        let second = OutputDir::prepare(&out, ours).unwrap();
        second.write("a.txt", "half").unwrap();
        let staging = second.staging().to_path_buf();
        drop(second);
        assert!(!staging.exists());
        assert_eq!(std::fs::read_to_string(out.join("a.txt")).unwrap(), "old");
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn files_folders_and_foreign_content_are_refused_before_anything_runs() {
        let root = scratch("refuse");
        let file = root.join("plain-file");
        std::fs::write(&file, "x").unwrap();
        let err = OutputDir::prepare(&file, ours).unwrap_err();
        assert!(err.reason.contains("not a folder"), "{err}");

        let dir = root.join("mixed");
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        let err = OutputDir::prepare(&dir, ours).unwrap_err();
        assert!(err.reason.contains("`sub`"), "{err}");
        std::fs::remove_dir(dir.join("sub")).unwrap();
        std::fs::write(dir.join("notes.md"), "mine").unwrap();
        let err = OutputDir::prepare(&dir, ours).unwrap_err();
        assert!(err.reason.contains("`notes.md`"), "{err}");
        assert_eq!(
            std::fs::read_to_string(dir.join("notes.md")).unwrap(),
            "mine"
        );

        let err = OutputDir::prepare(Path::new("/"), ours).unwrap_err();
        assert!(err.reason.contains("final folder name"), "{err}");
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn staging_folders_of_dead_processes_are_removed() {
        let root = scratch("leftover");
        let out = root.join("run");
        // No process has this id (beyond the kernel's pid_max).
        let stale = root.join(".run.partial-4294967295");
        std::fs::create_dir_all(&stale).unwrap();
        std::fs::write(stale.join("a.txt"), "half").unwrap();
        let dir = OutputDir::prepare(&out, ours).unwrap();
        assert_eq!(dir.removed_leftovers(), std::slice::from_ref(&stale));
        assert!(!stale.exists());
        drop(dir);
        std::fs::remove_dir_all(&root).unwrap();
    }
}
