//! Fuzz targets (proptest, stable Rust) for the files this crate reads: the dataset
//! (`data.csv` + `metadata.json`) and the numeric tables (a curve table, a recorded pair).
//! Each asserts: no panic, and a one-line error or a valid value (a dataset whose numbers are
//! all finite and within 1e100; a curve whose force is finite everywhere).
//!
//! 1000 cases per target here (each writes files); a long run sets `PROPTEST_CASES`
//! (docs/architecture.md, Reliability). Failures are saved in
//! `fuzz_tables.proptest-regressions` beside this file and replayed first; the ones found so
//! far (line breaks of the file echoed in an error) are also plain tests, below and in
//! `table.rs`.

use nanotele_core::environment::curve::CurveEnvironment;
use nanotele_core::scenario::Scenario;
use nanotele_lab::experiment::collect::{collect, write};
use nanotele_lab::experiment::dataset::Dataset;
use nanotele_lab::table::{MAX_MAGNITUDE, read_columns};
use proptest::prelude::*;
use std::path::PathBuf;
use std::sync::OnceLock;

fn config(cases: u32) -> ProptestConfig {
    let mut c = ProptestConfig::default();
    if std::env::var_os("PROPTEST_CASES").is_none() {
        c.cases = cases;
    }
    // failures saved beside this file (NAME.proptest-regressions), replayed first
    c.failure_persistence = Some(Box::new(
        proptest::test_runner::FileFailurePersistence::WithSource("proptest-regressions"),
    ));
    c
}

fn nasty_number() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("1e101".to_string()),
        Just("5e-324".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("".to_string()),
        Just("-0".to_string()),
        any::<f64>().prop_map(|v| format!("{v:?}")),
        any::<i64>().prop_map(|v| v.to_string()),
        ".{0,6}",
        // a quoted cell with a line break and a carriage return
        Just("\"a\nb\rc\"".to_string()),
    ]
}

/// The text of a small real dataset: (data.csv, metadata.json).
fn dataset_text() -> &'static (String, String) {
    static D: OnceLock<(String, String)> = OnceLock::new();
    D.get_or_init(|| {
        let s = Scenario::load(
            None,
            &[
                "collect.youngs_moduli_pa=[1e10]".into(),
                "task.duration_s=0.2".into(),
            ],
        )
        .unwrap();
        let mut c = collect(&s, 3, 1).unwrap();
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), &mut c).unwrap();
        let read = |n: &str| std::fs::read_to_string(dir.path().join(n)).unwrap();
        (read("data.csv"), read("metadata.json"))
    })
}

fn one_line(e: &impl std::fmt::Display) {
    let m = e.to_string();
    assert!(!m.is_empty() && !m.contains('\n'), "{m:?}");
}

proptest! {
    #![proptest_config(config(1000))]

    /// A dataset with cells replaced, lines dropped or cut, the checksum kept or removed,
    /// and metadata bytes changed.
    #[test]
    fn dataset(cells in prop::collection::vec((any::<prop::sample::Index>(), any::<prop::sample::Index>(), nasty_number()), 0..4),
               drop_line in prop::option::of(any::<prop::sample::Index>()),
               cut in prop::option::of(any::<prop::sample::Index>()),
               keep_checksum in any::<bool>(),
               meta_bytes in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..2)) {
        let (csv, meta) = dataset_text();
        let mut lines: Vec<String> = csv.lines().map(str::to_string).collect();
        for (row, col, v) in &cells {
            let r = row.index(lines.len());
            let mut f: Vec<String> = lines[r].split(',').map(str::to_string).collect();
            let c = col.index(f.len());
            f[c] = v.clone();
            lines[r] = f.join(",");
        }
        if let Some(d) = drop_line {
            lines.remove(d.index(lines.len()));
        }
        let mut csv_text = lines.join("\n") + "\n";
        if let Some(c) = cut {
            let at = c.index(csv_text.len());
            csv_text = String::from_utf8_lossy(&csv_text.as_bytes()[..at]).to_string();
        }
        let mut meta_v: serde_json::Value = serde_json::from_str(meta).unwrap();
        if !keep_checksum {
            meta_v.as_object_mut().unwrap().remove("data_sha256");
        }
        let mut meta_raw = serde_json::to_vec_pretty(&meta_v).unwrap();
        for (at, b) in &meta_bytes {
            let i = at.index(meta_raw.len());
            meta_raw[i] = *b;
        }
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("data.csv"), csv_text).unwrap();
        std::fs::write(dir.path().join("metadata.json"), meta_raw).unwrap();
        match Dataset::load(dir.path()) {
            Ok(ds) => {
                for col in ["position_m", "velocity_m_per_s", "rendered_force_n"] {
                    let v = ds.column(col).expect("a required column");
                    prop_assert!(v.iter().all(|x| x.is_finite() && x.abs() <= MAX_MAGNITUDE));
                }
            }
            Err(e) => one_line(&e),
        }
    }

    /// A curve table: arbitrary cells in two named columns (and a third), read as the
    /// `[curve]` environment is.
    #[test]
    fn curve_table(rows in prop::collection::vec((nasty_number(), nasty_number(), nasty_number()), 0..12),
                   header in prop_oneof![Just("position_m,force_n,other".to_string()), ".{0,20}"],
                   probes in prop::collection::vec(any::<f64>(), 1..8)) {
        let mut text = header + "\n";
        for (a, b, c) in &rows {
            text.push_str(&format!("{a},{b},{c}\n"));
        }
        let dir = tempfile::tempdir().unwrap();
        let path: PathBuf = dir.path().join("curve.csv");
        std::fs::write(&path, text).unwrap();
        match read_columns(&path, &["position_m", "force_n"]) {
            Ok(mut cols) => {
                let fs = cols.pop().unwrap();
                let xs = cols.pop().unwrap();
                match CurveEnvironment::from_table("curve.csv", xs, fs) {
                    Ok(c) => {
                        for x in probes.iter().filter(|x| x.is_finite()) {
                            let f = c.force(*x);
                            prop_assert!(f.is_finite(), "force({x}) = {f}");
                        }
                    }
                    Err(e) => one_line(&e),
                }
            }
            Err(e) => one_line(&e),
        }
    }
}

/// Found by the long run: a header cell with a quoted line break made a many-line
/// missing-column error.
#[test]
fn a_header_with_a_line_break_gives_a_one_line_error() {
    let (csv, meta) = dataset_text();
    let csv = csv.replacen("velocity_m_per_s", "\"a\nb\rc\"", 1);
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("data.csv"), csv).unwrap();
    std::fs::write(dir.path().join("metadata.json"), meta).unwrap();
    let e = Dataset::load(dir.path()).unwrap_err();
    one_line(&e);
    assert!(e.to_string().contains("velocity_m_per_s"), "{e}");
}
