//! Helpers shared by the binary's integration tests: running `nanotele`, scratch folders
//! (`tempfile`, removed when dropped), reading outputs, and the bad-input contract (exit 2, one
//! line naming every needle, no panic, nothing written).

#![allow(dead_code)] // each test file uses a part of this

use std::ops::Deref;
use std::path::Path;
use std::process::{Command, Output};

/// Run the binary with `args` and wait for it.
pub fn nanotele(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nanotele"))
        .args(args)
        .output()
        .expect("binary runs")
}

/// Start the binary with `args`, its output piped.
pub fn spawn(args: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_nanotele"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("binary runs")
}

/// Wait for `child` at most `secs` seconds; `None` (and the child killed) if it is still
/// running then.
pub fn wait_within(mut child: std::process::Child, secs: u64) -> Option<Output> {
    let end = std::time::Instant::now() + std::time::Duration::from_secs(secs);
    loop {
        if child.try_wait().expect("wait").is_some() {
            return Some(child.wait_with_output().expect("output"));
        }
        if std::time::Instant::now() > end {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// A scratch folder, removed when dropped; derefs to its path.
pub struct Scratch(tempfile::TempDir);

impl Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.0.path()
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        self.0.path()
    }
}

impl Scratch {
    /// Keep the folder after the scratch is dropped (a fixture shared by several tests).
    pub fn keep(self) -> std::path::PathBuf {
        self.0.keep()
    }
}

/// A new empty scratch folder named after `name`.
pub fn tmp(name: &str) -> Scratch {
    Scratch(
        tempfile::Builder::new()
            .prefix(&format!("nanotele-{name}-"))
            .tempdir()
            .expect("temp dir"),
    )
}

/// The path as text (test paths are UTF-8).
pub fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// A JSON file.
pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("file exists")).expect("JSON")
}

/// Exit 2 with a single line containing every needle, no panic.
pub fn assert_bad_input(o: &Output, needles: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {e}");
    assert_eq!(e.trim_end().lines().count(), 1, "one line: {e}");
    assert!(!e.contains("panicked"), "{e}");
    for n in needles {
        assert!(e.contains(n), "{e:?} lacks {n:?}");
    }
}

/// [`assert_bad_input`], and nothing written into `out`.
pub fn assert_bad_input_writes_nothing(o: &Output, needles: &[&str], out: &Path) {
    assert_bad_input(o, needles);
    let left: Vec<_> = std::fs::read_dir(out)
        .map(|d| d.flatten().collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "no output files: {left:?}");
}
