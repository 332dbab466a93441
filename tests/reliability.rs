//! Reliability through the binary (issue 10): inputs that used to crash, hang, half-write or
//! report non-finite numbers with exit 0. Each test here failed before its fix; every wait is
//! bounded, so a hang shows as a failure, not a stuck test run.

mod common;
use common::*;

use nanotele_core::surrogate::model_file::{ModelFile, Quantity};
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

/// Run the binary with `args`, killing it after `secs` seconds; `None` if it had to be killed.
fn nanotele_within(args: &[&str], secs: u64) -> Option<Output> {
    wait_within(spawn(args), secs)
}

/// `eval --model model --data data --out out`, killed after 120 s.
fn eval_within(model: &Path, data: &Path, out: &Path) -> Option<Output> {
    let args = [
        "eval",
        "--model",
        s(model),
        "--data",
        s(data),
        "--out",
        s(out),
    ];
    nanotele_within(&args, 120)
}

/// Every file under `dir` (recursively), as paths.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p.clone());
            }
            out.push(p);
        }
    }
    out
}

/// No temporary file or folder (`.NAME.partial`, `.partial-*`) anywhere under `dir`.
fn assert_no_temporaries(dir: &Path) {
    let left: Vec<_> = files_under(dir)
        .into_iter()
        .filter(|p| p.to_string_lossy().contains("partial"))
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
}

#[test]
fn tiny_positive_parameters_are_refused_with_the_allowed_range() {
    // a class, not one value: the smallest subnormal on every kind of positive parameter
    let keys = [
        "device.damping_n_s_per_m",
        "device.mass_kg",
        "cantilever.mass_kg",
        "cantilever.damping_n_s_per_m",
        "tip_sample.hamaker_j",
        "stage.resonance_hz",
        "operator.damping_n_s_per_m",
        "damping.fixed_n_s_per_m",
    ];
    for key in keys {
        for cmd in ["run", "velocity"] {
            let dir = tmp("tiny");
            let out = dir.join("out");
            let set = format!("{key}=5e-324");
            let o = nanotele_within(&[cmd, "--set", &set, "--out", s(&out)], 120)
                .unwrap_or_else(|| panic!("{cmd} --set {set} hangs"));
            assert_bad_input(&o, &[key, "1e-60"]);
            assert!(!out.exists(), "{cmd} --set {set}: nothing written");
        }
    }
}

#[test]
fn a_non_finite_meniscus_rupture_is_refused_with_the_meniscus_off() {
    for v in ["nan", "inf", "-inf"] {
        let dir = tmp("meniscus");
        let out = dir.join("out");
        let set = format!("tip_sample.meniscus_rupture_m={v}");
        let o = nanotele(&["run", "--set", &set, "--out", s(&out)]);
        assert_bad_input(&o, &["tip_sample.meniscus_rupture_m"]);
        assert!(!out.exists());
    }
}

/// A small dataset of one material, shared by the tests that damage it.
fn dataset() -> &'static Path {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| {
        let data = tmp("rel-data").keep().join("data");
        let o = nanotele(&[
            "collect",
            "--runs",
            "3",
            "--seed",
            "2",
            "--set",
            "collect.youngs_moduli_pa=[1e10]",
            "--out",
            s(&data),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        data
    })
}

/// A copy of the dataset with `edit(row index, fields)` applied to each data row.
fn edited_dataset(name: &str, edit: impl Fn(usize, &mut Vec<String>)) -> PathBuf {
    let d = tmp(name).keep().join("data");
    std::fs::create_dir_all(&d).unwrap();
    // edited on purpose: without the checksum of the original data
    let mut meta = json(&dataset().join("metadata.json"));
    meta.as_object_mut().unwrap().remove("data_sha256");
    std::fs::write(d.join("metadata.json"), meta.to_string()).unwrap();
    let csv = std::fs::read_to_string(dataset().join("data.csv")).unwrap();
    let mut lines = csv.lines();
    let mut text = format!("{}\n", lines.next().unwrap());
    for (i, l) in lines.enumerate() {
        let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
        edit(i, &mut f);
        text.push_str(&f.join(","));
        text.push('\n');
    }
    std::fs::write(d.join("data.csv"), text).unwrap();
    d
}

/// Column index of `name` in data.csv.
fn column(name: &str) -> usize {
    let csv = std::fs::read_to_string(dataset().join("data.csv")).unwrap();
    csv.lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == name)
        .unwrap()
}

/// A network on (position, velocity) whose parameters are all `w`, saved as a model file.
fn model_with_weights(dir: &Path, w: f64) -> PathBuf {
    use nanotele_core::surrogate::mlp::{Layout, Mlp};
    use nanotele_core::surrogate::norm::{MinMaxScaler, Normaliser};
    let mut mlp = Mlp::nguyen_widrow(
        Layout::new(2, &[3]).unwrap(),
        Normaliser::new(vec![
            MinMaxScaler::from_range(-0.03, 0.03).unwrap(),
            MinMaxScaler::from_range(-0.1, 0.1).unwrap(),
        ]),
        MinMaxScaler::from_range(-3.0, 0.5).unwrap(),
        1,
    )
    .unwrap();
    let n = mlp.params().len();
    mlp.set_params(vec![w; n]).unwrap();
    let meta = serde_json::from_value(serde_json::json!({
        "dataset_id": "test material=10GPa",
        "seed": 1,
        "restarts": 1,
        "epochs": 0,
        "best_epoch": 0,
        "stop_reason": "MaxEpochs",
        "train_mse": 0.0,
        "validation_mse": null,
        "train_rmse": 0.0,
        "validation_rmse": null,
        "crate_version": "0.1.0"
    }))
    .unwrap();
    let m = ModelFile::new(
        &mlp,
        &[
            Quantity::new("position_m", "m"),
            Quantity::new("velocity_m_per_s", "m/s"),
        ],
        &Quantity::new("rendered_force_n", "N"),
        meta,
    )
    .unwrap();
    let path = dir.join(format!("w{w:e}.json"));
    nanotele_lab::output::save_model(&m, &path).unwrap();
    path
}

/// Every number in `v` is finite (JSON has no NaN; a null stands for one) unless a key says
/// why it is undefined.
fn assert_no_bare_null(v: &serde_json::Value, at: &str) {
    match v {
        serde_json::Value::Null => panic!("bare null at {at}"),
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                assert_no_bare_null(x, &format!("{at}[{i}]"));
            }
        }
        serde_json::Value::Object(o) => {
            for (k, x) in o {
                assert_no_bare_null(x, &format!("{at}.{k}"));
            }
        }
        _ => {}
    }
}

#[test]
fn huge_values_in_a_dataset_are_refused_before_any_figure() {
    let col = column("rendered_force_n");
    let d = edited_dataset("huge-column", |i, f| {
        f[col] = if i % 2 == 0 { "1e308" } else { "-1e308" }.into()
    });
    let model = model_with_weights(d.parent().unwrap(), 0.5);
    let out = d.parent().unwrap().join("eval");
    let o = eval_within(&model, &d, &out).expect("eval on +-1e308 finishes");
    assert_bad_input(&o, &["rendered_force_n", "1e100"]);
    assert!(!out.exists(), "nothing written");
}

#[test]
fn huge_weights_in_a_model_are_refused_and_large_ones_evaluate_to_finite_numbers() {
    let dir = tmp("huge-model");
    let huge = model_with_weights(&dir, 1e308);
    let out = dir.join("eval");
    let o = eval_within(&huge, dataset(), &out).expect("eval with 1e308 weights finishes");
    assert_bad_input(&o, &["1e100"]);
    assert!(!out.exists(), "nothing written");
    // allowed, but the errors' squares overflow a naive sum: the figure and the RMS still work
    let large = model_with_weights(&dir, 1e90);
    let o = eval_within(&large, dataset(), &out).expect("eval with 1e90 weights finishes");
    assert!(o.status.success(), "{}", stderr(&o));
    let e = json(&out.join("eval.json"));
    assert_no_bare_null(&e["overall"], "overall");
    let rms = e["overall"]["rms_n"].as_f64().expect("rms is a number");
    assert!(rms.is_finite() && rms > 1e80, "{rms}");
    assert_no_temporaries(&dir);
}

#[test]
fn a_zero_force_range_gives_an_undefined_normalised_rms_with_its_reason() {
    let col = column("rendered_force_n");
    let d = edited_dataset("flat-force", |_, f| f[col] = "0.25".into());
    let model = model_with_weights(d.parent().unwrap(), 0.5);
    let out = d.parent().unwrap().join("eval");
    let o = eval_within(&model, &d, &out).expect("eval finishes");
    assert!(o.status.success(), "{}", stderr(&o));
    let e = json(&out.join("eval.json"));
    assert_no_bare_null(&e["overall"], "overall");
    let why = e["overall"]["normalised_rms"]["undefined"]
        .as_str()
        .unwrap_or_else(|| panic!("undefined with a reason: {}", e["overall"]));
    assert!(why.contains("range"), "{why}");
    assert!(e["overall"]["rms_n"].as_f64().is_some_and(f64::is_finite));
}

#[test]
fn a_huge_initial_storage_gives_an_undefined_index_not_inf() {
    let dir = tmp("storage");
    let csv = dir.join("r.csv");
    let mut text = String::from("time_s,u,y\n");
    for k in 0..50 {
        let t = k as f64 * 1e-3;
        text.push_str(&format!("{t},{},{}\n", (t * 40.0).sin(), (t * 40.0).cos()));
    }
    std::fs::write(&csv, text).unwrap();
    let o = nanotele(&[
        "passivity",
        s(&csv),
        "--input",
        "u",
        "--output",
        "y",
        "--initial-storage",
        "1e308",
    ]);
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!out.contains("inf") && !out.contains("NaN"), "{out}");
    assert!(out.contains("undefined"), "{out}");
}

#[test]
fn serve_refuses_a_curve_table_that_would_overflow() {
    let dir = tmp("serve-curve");
    let table = dir.join("curve.csv");
    std::fs::write(&table, "position_m,force_n\n-1,1e308\n0,-1e308\n1,1e308\n").unwrap();
    let out = dir.join("out");
    let file = format!("curve.file={:?}", s(&table));
    let o = nanotele_within(
        &[
            "serve",
            "--set",
            "environment.kind=curve",
            "--set",
            &file,
            "--listen",
            "127.0.0.1:0",
            "--duration",
            "0.5",
            "--out",
            s(&out),
        ],
        60,
    )
    .expect("serve ends");
    assert_bad_input(&o, &["force_n", "1e100"]);
    assert!(!out.exists());
}

#[test]
fn a_failing_second_output_leaves_neither_file_nor_temporary() {
    let dir = tmp("second-fails");
    let out = dir.join("run");
    // a folder where summary.json should go: its rename fails after timeseries.csv is done
    std::fs::create_dir_all(out.join("summary.json")).unwrap();
    let o = nanotele(&["run", "--set", "task.duration_s=0.05", "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(stderr(&o).trim_end().lines().count(), 1, "{}", stderr(&o));
    assert!(
        !out.join("timeseries.csv").exists(),
        "no file without its partner"
    );
    assert_no_temporaries(&dir);
    // the same for a single file: a folder in the way of the model file is refused before
    // any training (issue 11: outputs checked before long work), leaving nothing behind
    let model = dir.join("m.json");
    std::fs::create_dir_all(&model).unwrap();
    let o = nanotele(&[
        "train",
        "--data",
        s(dataset()),
        "--inputs",
        "position",
        "--out",
        s(&model),
        "--restarts",
        "1",
        "--max-epochs",
        "2",
        "--stride",
        "20",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is a folder"), "{}", stderr(&o));
    assert_no_temporaries(&dir);
}
