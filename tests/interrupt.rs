//! `kill -INT` at spread-out moments of `run`, `collect` and `train`: whatever the moment, no
//! temporary file is left, and an output is either absent, complete, or marked
//! `"complete": false` with exit status 130 (issue 10). Every wait is bounded.

mod common;
use common::*;

use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// Moments per command.
const MOMENTS: usize = 12;

/// xorshift64*: reproducible moments without a dependency.
struct Moments(u64);

impl Moments {
    /// A moment in [0, 1.2 span]: most during the work, some after it.
    fn next(&mut self, span: Duration) -> Duration {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64;
        span.mul_f64(1.2 * u)
    }
}

/// Start `nanotele args`, send SIGINT after `after`, wait at most 120 s.
fn interrupt(args: &[&str], after: Duration) -> ExitStatus {
    let child = spawn(args);
    std::thread::sleep(after);
    // SAFETY: kill(2) on the pid of our own child, which we have not reaped yet
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
    wait_within(child, 120)
        .unwrap_or_else(|| panic!("{args:?}: still running 120 s after SIGINT"))
        .status
}

/// How long `args` takes without a signal.
fn span(args: &[&str]) -> Duration {
    let t = Instant::now();
    let o = nanotele(args);
    assert!(o.status.success(), "{}", stderr(&o));
    t.elapsed()
}

/// Every path under `dir` whose name says it is temporary.
fn temporaries(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.file_name().unwrap().to_string_lossy().contains("partial") {
                out.push(p.clone());
            }
            if p.is_dir() {
                stack.push(p);
            }
        }
    }
    out
}

/// What one interrupted command left, checked against the contract; returns the outcome's
/// name for the tally.
fn check(
    status: ExitStatus,
    scratch: &Path,
    files: &[&Path],
    manifest: &Path,
    complete: impl Fn(&serde_json::Value) -> bool,
) -> &'static str {
    use std::os::unix::process::ExitStatusExt;
    let left = temporaries(scratch);
    assert!(
        left.is_empty(),
        "temporary files left: {left:?} ({status:?})"
    );
    if status.signal() == Some(libc::SIGINT) {
        // before the handler was installed: killed with nothing written
        assert!(files.iter().all(|f| !f.exists()), "{status:?}: {files:?}");
        return "killed before the handler";
    }
    match status.code() {
        Some(0) => {
            assert!(files.iter().all(|f| f.exists()), "exit 0 writes everything");
            assert!(complete(&json(manifest)), "exit 0 is complete");
            "finished"
        }
        Some(130) => {
            if !manifest.exists() {
                assert!(
                    files.iter().all(|f| !f.exists()),
                    "no file without its manifest"
                );
                return "stopped, nothing written";
            }
            assert!(
                files.iter().all(|f| f.exists()),
                "all files with the manifest"
            );
            if complete(&json(manifest)) {
                "stopped after the work, complete"
            } else {
                "stopped, marked incomplete"
            }
        }
        other => panic!("exit {other:?} after SIGINT"),
    }
}

fn tally(name: &str, outcomes: &[&str]) {
    let mut names: Vec<&str> = outcomes.to_vec();
    names.sort();
    names.dedup();
    let counts: Vec<String> = names
        .iter()
        .map(|n| format!("{} {n}", outcomes.iter().filter(|o| *o == n).count()))
        .collect();
    eprintln!("{name}: {}", counts.join(", "));
    assert!(
        outcomes.contains(&"stopped, marked incomplete"),
        "{name}: no moment fell inside the work: {outcomes:?}"
    );
}

/// Interrupt `args(out)` at [`MOMENTS`] moments spread over its duration (seeded), checking
/// each outcome with [`check`]: `files(out)` are the outputs, the first of them with a
/// `complete` flag read by `complete`.
fn interrupt_at_moments(
    name: &str,
    out_name: &str,
    seed: u64,
    args: impl Fn(&Path) -> Vec<String>,
    files: impl Fn(&Path) -> Vec<PathBuf>,
    complete: impl Fn(&Path, &serde_json::Value) -> bool,
) {
    let probe = tmp(&format!("int-{name}-probe"));
    let a = args(&probe.join(out_name));
    let t = span(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let mut m = Moments(seed);
    let mut outcomes = Vec::new();
    for _ in 0..MOMENTS {
        let dir = tmp(&format!("int-{name}"));
        let out = dir.join(out_name);
        let a = args(&out);
        let st = interrupt(&a.iter().map(String::as_str).collect::<Vec<_>>(), m.next(t));
        let f = files(&out);
        let refs: Vec<&Path> = f.iter().map(PathBuf::as_path).collect();
        outcomes.push(check(st, &dir, &refs, &f[0], |v| complete(&out, v)));
    }
    tally(name, &outcomes);
}

fn strings(a: &[&str]) -> Vec<String> {
    a.iter().map(|x| x.to_string()).collect()
}

#[test]
fn sigint_during_run_leaves_no_temporary_and_marks_the_partial_run() {
    interrupt_at_moments(
        "run",
        "run",
        0x9e37_79b9_7f4a_7c15,
        |out| strings(&["run", "--set", "task.duration_s=120", "--out", s(out)]),
        |out| vec![out.join("summary.json"), out.join("timeseries.csv")],
        |out, v| {
            let complete = v["complete"].as_bool().unwrap();
            let rows = std::fs::read_to_string(out.join("timeseries.csv"))
                .unwrap()
                .lines()
                .count()
                - 1;
            assert_eq!(
                rows as u64,
                v["samples"].as_u64().unwrap(),
                "rows = samples"
            );
            assert_eq!(complete, !v["interrupted"].as_bool().unwrap());
            complete
        },
    );
}

#[test]
fn sigint_during_collect_leaves_no_temporary_and_marks_the_partial_dataset() {
    interrupt_at_moments(
        "collect",
        "data",
        0x2545_f491_4f6c_dd1d,
        |out| strings(&["collect", "--runs", "12", "--out", s(out)]),
        |out| vec![out.join("metadata.json"), out.join("data.csv")],
        |_, v| {
            let runs = v["runs"].as_array().unwrap().len();
            let complete = v["complete"].as_bool().unwrap();
            assert_eq!(complete, runs == 24, "{runs} runs listed");
            complete
        },
    );
}

/// A dataset for the training runs.
fn dataset() -> &'static Path {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| {
        let data = tmp("int-data").keep().join("data");
        let o = nanotele(&["collect", "--runs", "8", "--seed", "4", "--out", s(&data)]);
        assert!(o.status.success(), "{}", stderr(&o));
        data
    })
}

#[test]
fn sigint_during_train_leaves_no_temporary_and_marks_the_partial_model() {
    interrupt_at_moments(
        "train",
        "m.json",
        0x853c_49e6_748f_ea9b,
        |out| {
            strings(&[
                "train",
                "--data",
                s(dataset()),
                "--inputs",
                "position-velocity",
                "--restarts",
                "3",
                "--max-epochs",
                "200",
                "--out",
                s(out),
            ])
        },
        |out| vec![out.to_path_buf()],
        |out, v| {
            // a model file that loads, marked
            nanotele_core::surrogate::model_file::ModelFile::load(out).expect("loads");
            v["training"]["complete"].as_bool().unwrap()
        },
    );
}

#[test]
fn sigint_during_demo_stops_at_the_next_stage_and_says_so() {
    let dir = tmp("int-demo");
    let out = dir.join("demo");
    let st = interrupt(
        &["demo", "--quick", "--out", s(&out)],
        Duration::from_millis(300),
    );
    assert_eq!(st.code(), Some(130), "{st:?}");
    let v = json(&out.join("summary.json"));
    assert_eq!(v["complete"], false, "{v}");
    assert!(v["interrupted_before"].is_string(), "{v}");
    assert!(!out.join("report.html").exists());
    assert!(temporaries(&dir).is_empty(), "{:?}", temporaries(&dir));
}
