//! An exclusive lock on an atlas directory while something writes it, so that two
//! generations of one directory (two `atlas generate`, or several `synth` building the
//! default atlas at once) never interleave their shards: the second waits, then finds the
//! complete atlas.
//!
//! The lock is an OS file lock (`flock`) on `<dir>.lock` beside the directory, so it exists
//! before the directory does and is released when the process ends, however it ends. The
//! file itself stays (removing it would race with a process about to lock it).

use std::fs::File;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Held while a directory is written; dropping it releases the lock.
#[derive(Debug)]
pub struct DirLock {
    _file: File,
    path: PathBuf,
}

impl DirLock {
    /// Waits for and takes the exclusive lock of `dir`. `waiting` is called once if another
    /// process holds it.
    pub fn acquire(dir: &Path, waiting: &dyn Fn(&Path)) -> Result<Self> {
        let (file, path) = open_lock_file(dir)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                waiting(&path);
                file.lock().map_err(|e| Error::io(&path, e))?;
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(Error::io(&path, e)),
        }
        Ok(Self { _file: file, path })
    }

    /// Takes the lock of `dir` if nobody holds it; `None` if another process (or another
    /// handle in this one) does.
    pub fn try_acquire(dir: &Path) -> Result<Option<Self>> {
        let (file, path) = open_lock_file(dir)?;
        match file.try_lock() {
            Ok(()) => Ok(Some(Self { _file: file, path })),
            Err(std::fs::TryLockError::WouldBlock) => Ok(None),
            Err(std::fs::TryLockError::Error(e)) => Err(Error::io(&path, e)),
        }
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Opens (creating it and its parent if needed) the lock file of `dir`.
fn open_lock_file(dir: &Path) -> Result<(File, PathBuf)> {
    let path = lock_path(dir);
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| Error::io(&path, e))?;
    Ok((file, path))
}

/// `<dir>.lock`, beside `dir`.
pub fn lock_path(dir: &Path) -> PathBuf {
    let mut name = dir
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_else(|| "atlas".into());
    name.push(".lock");
    dir.with_file_name(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn try_acquire_says_when_the_lock_is_held() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("atlas");
        let first = DirLock::try_acquire(&dir).unwrap().expect("free");
        assert!(DirLock::try_acquire(&dir).unwrap().is_none());
        drop(first);
        assert!(DirLock::try_acquire(&dir).unwrap().is_some());
    }

    #[test]
    fn a_second_holder_waits_for_the_first() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("atlas");
        let first = DirLock::acquire(&dir, &|_| panic!("nobody holds it yet")).unwrap();
        assert_eq!(first.path(), root.path().join("atlas.lock"));
        let released = std::sync::atomic::AtomicBool::new(false);
        std::thread::scope(|scope| {
            let waiter = scope.spawn(|| {
                let waited = std::sync::atomic::AtomicBool::new(false);
                let _second = DirLock::acquire(&dir, &|_| {
                    waited.store(true, std::sync::atomic::Ordering::SeqCst)
                })
                .unwrap();
                assert!(released.load(std::sync::atomic::Ordering::SeqCst));
                waited.load(std::sync::atomic::Ordering::SeqCst)
            });
            std::thread::sleep(std::time::Duration::from_millis(200));
            released.store(true, std::sync::atomic::Ordering::SeqCst);
            drop(first);
            assert!(waiter.join().unwrap(), "the second saw the lock held");
        });
    }
}
