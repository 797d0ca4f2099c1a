//! A test's scratch directory, removed when dropped: at the end of the test,
//! and while a failing test's panic unwinds. One file, included by `#[path]`
//! wherever a test writes below `std::env::temp_dir()` (the reporting
//! crate's unit and integration tests and benchmarks, the CLI's tests).

#![allow(dead_code)]

use std::ffi::OsStr;
use std::ops::Deref;
use std::path::{Path, PathBuf};

/// `temp_dir()/armctl-WHAT-PID-NAME`, removed on drop.
#[derive(Debug)]
pub struct TestDir(PathBuf);

impl TestDir {
    /// The directory, emptied and created.
    pub fn new(what: &str, name: &str) -> Self {
        let d = Self::absent(what, name);
        std::fs::create_dir_all(&d.0).expect("create a test directory");
        d
    }

    /// The path, emptied and not created (for the code under test to create).
    pub fn absent(what: &str, name: &str) -> Self {
        let path =
            std::env::temp_dir().join(format!("armctl-{what}-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&path);
        Self(path)
    }

    /// The path.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TestDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

impl Deref for TestDir {
    type Target = PathBuf;
    fn deref(&self) -> &PathBuf {
        &self.0
    }
}

impl AsRef<Path> for TestDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<OsStr> for TestDir {
    fn as_ref(&self) -> &OsStr {
        self.0.as_os_str()
    }
}
