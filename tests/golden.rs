//! Golden outputs: the default run on both paper samples gives the same bytes of
//! `timeseries.csv` on every run and every thread count, and the same bytes as the code before
//! the workspace split (digests recorded from commit 3d46cd7, the single-crate version, on this
//! kind of machine). Any change to the numbers of the default run shows here first.
//! Issue 17 appended four columns (beta_n_s_per_m, alpha_identified_n_s_per_m,
//! alpha_identified_std_n_s_per_m, beta_identified_n_s_per_m; the last three NaN with the
//! identification off): the first 21 columns still hash to the digests of before
//! (b6174a1d... and 4e9560fa..., `cut -d, -f1-21 timeseries.csv | sha256sum`). Issue 14b
//! changed the default integrator (tabulated fine steps): those digests are now those of
//! `--set sampling.fine_table_substep_s=0`, and the defaults have new ones.

mod common;
use common::*;
use sha2::{Digest, Sha256};
use std::process::Command;

fn hex(d: &[u8]) -> String {
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// Columns of `timeseries.csv` before issue 17 appended beta and the identified alpha: the
/// recorded digests cover these (`cut -d, -f1-21`).
const RECORDED_COLUMNS: usize = 21;

/// sha256 of the first [`RECORDED_COLUMNS`] columns of `timeseries.csv` of `nanotele run
/// [args]` with `threads` rayon threads, and of the whole file.
fn run_digest(args: &[&str], threads: usize) -> (String, String) {
    let dir = tmp("golden");
    let out = dir.join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_nanotele"))
        .arg("run")
        .args(args)
        .args(["--out", s(&out)])
        .env("RAYON_NUM_THREADS", threads.to_string())
        .output()
        .expect("binary runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(out.join("timeseries.csv")).expect("time series written");
    let text = std::str::from_utf8(&bytes).expect("utf-8");
    let mut recorded = String::with_capacity(text.len());
    for line in text.lines() {
        let cols: Vec<&str> = line.split(',').take(RECORDED_COLUMNS).collect();
        recorded.push_str(&cols.join(","));
        recorded.push('\n');
    }
    (
        hex(&Sha256::digest(recorded.as_bytes())),
        hex(&Sha256::digest(&bytes)),
    )
}

#[test]
fn default_runs_are_bit_identical_across_runs_threads_and_the_refactor() {
    // Issue 14b made the tabulated fine steps (`sampling.fine_table_substep_s = 250e-9`) and the
    // long steps in contact (`sampling.long_substep_s = 1e-4`, the far field with the van der
    // Waals stiffness folded in) the default, which changes every run's numbers from the first
    // contact on: the new defaults' digests were recorded from branch i14e (where they were the
    // tabulated fine steps with the opt-in long steps). With `sampling.long_substep_s=0` and
    // `sampling.fine_table_substep_s=0` (the integrator before issue 14) the first 21 columns
    // still give the bytes recorded from 3d46cd7 (the columns issue 17 appended are not in
    // those digests); with the explicit fine steps and the long steps, those recorded from
    // i14b's 2d78682; with the tabulated fine steps and no long steps, those recorded from
    // i14e. So a change to any of the integrators shows here. The whole file, new columns
    // included, is the same on every thread count.
    const OLD_FINE: &str = "sampling.fine_table_substep_s=0";
    const NO_LONG: &str = "sampling.long_substep_s=0";
    const PAPER_1GPA: &str = "scenarios/paper-1gpa.toml";
    let cases: [(&[&str], &str); 8] = [
        (
            &[],
            "7a47cdb0fdd54c37840906a3000494fd18fc61b7c145d391ab6eef726e29a7fe",
        ),
        (
            &[PAPER_1GPA],
            "9991e0834ce0fe058dbff00ab8cb029928490e5fd797132db9b8d6525a5c6099",
        ),
        (
            &["--set", NO_LONG],
            "93c70b61d24af57922990d08821cc2904824a1aadd00099692c377f42d324a08",
        ),
        (
            &[PAPER_1GPA, "--set", NO_LONG],
            "90ead2e7651774bfb93c14f8cc8bf65c44d3d8733622ad1fbbf663f299121d23",
        ),
        (
            &["--set", NO_LONG, "--set", OLD_FINE],
            "b6174a1de501036c1b810267747dac93e9d26d40509cc03113101ef305635f09",
        ),
        (
            &[PAPER_1GPA, "--set", NO_LONG, "--set", OLD_FINE],
            "4e9560fafc827bb3f4a480d8b8a61f253e9fc7a3a76e44a87cfc9fe2fc38dfbc",
        ),
        (
            &["--set", OLD_FINE],
            "ee9880a6fd30d4c9118071aecd6dcbaea2da7e91c9e4a1bea7adf72614161a18",
        ),
        (
            &[PAPER_1GPA, "--set", OLD_FINE],
            "47101ec9c0d8f815fb5bc7b130a93c952f6176a8c081faccf412563d83e2a59d",
        ),
    ];
    for (args, golden) in cases {
        let digests: Vec<(String, String)> =
            [1, 2, 1].iter().map(|&t| run_digest(args, t)).collect();
        assert!(
            digests.iter().all(|d| d.0 == golden),
            "{args:?}: digests {digests:?}, golden {golden}"
        );
        assert!(
            digests.iter().all(|d| d.1 == digests[0].1),
            "{args:?}: the whole file differs between thread counts: {digests:?}"
        );
    }
}

#[test]
fn a_seeded_dataset_does_not_depend_on_the_thread_count() {
    let digest = |threads: usize| {
        let dir = tmp("golden-collect");
        let out = dir.join("data");
        let o = Command::new(env!("CARGO_BIN_EXE_nanotele"))
            .args(["collect", "--runs", "3", "--seed", "7", "--out", s(&out)])
            .env("RAYON_NUM_THREADS", threads.to_string())
            .output()
            .expect("binary runs");
        assert!(o.status.success(), "{}", stderr(&o));
        let bytes = std::fs::read(out.join("data.csv")).expect("data written");
        hex(&Sha256::digest(&bytes))
    };
    assert_eq!(digest(1), digest(2));
}
