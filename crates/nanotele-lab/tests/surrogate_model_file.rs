//! Model file: exact round trip, atomic save, and one specific error per kind of damage.

use nanotele_core::surrogate::lm::StopReason;
use nanotele_core::surrogate::mlp::{Layout, Mlp};
use nanotele_core::surrogate::model_file::{
    FORMAT, ModelFile, ModelFileError, Quantity, TrainingMeta, VERSION, checksum_of,
};
use nanotele_core::surrogate::norm::{MinMaxScaler, Normaliser};
use serde_json::Value;

fn model() -> ModelFile {
    let mlp = Mlp::nguyen_widrow(
        Layout::new(2, &[10]).expect("layout"),
        Normaliser::new(vec![
            MinMaxScaler::from_range(-1.3e-9, 9.7e-9).expect("valid"),
            MinMaxScaler::from_range(-4.1e-8, 3.3e-8).expect("valid"),
        ]),
        MinMaxScaler::from_range(-3.33e-8, 2.1e-8).expect("valid"),
        17,
    )
    .expect("net");
    let meta = TrainingMeta {
        dataset_id: "synthetic-wall-v1".into(),
        seed: Some(17),
        restarts: 3,
        epochs: 42,
        best_epoch: 36,
        stop_reason: StopReason::ValidationStop,
        train_mse: 1.234_567_890_123e-5,
        validation_mse: Some(2.5e-5),
        train_rmse: 3.1e-11,
        validation_rmse: Some(4.4e-11),
        crate_version: "0.1.0".into(),
        complete: true,
    };
    ModelFile::new(
        &mlp,
        &[Quantity::new("x_m1", "m"), Quantity::new("v_m1", "m/s")],
        &Quantity::new("tau_m", "N"),
        meta,
    )
    .expect("two inputs described")
}

/// The file's JSON after `edit`, with the checksum left as it was.
fn edited(edit: impl FnOnce(&mut Value)) -> String {
    let mut v: Value = serde_json::from_str(&model().to_json()).expect("valid json");
    edit(&mut v);
    serde_json::to_string_pretty(&v).expect("serialises")
}

/// The file's JSON after `edit`, with the checksum recomputed over the edited content, so
/// that only the check under test can fail.
fn edited_resealed(edit: impl FnOnce(&mut Value)) -> String {
    edited(|v| {
        edit(v);
        v["checksum"] = Value::String(checksum_of(v));
    })
}

#[test]
fn round_trip_through_a_file_is_exact() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("psi.json");
    let m = model();
    nanotele_lab::output::save_model(&m, &path).expect("saves");
    let back = ModelFile::load(&path).expect("loads");
    assert_eq!(back, m);
    let (a, b) = (m.to_mlp().expect("valid"), back.to_mlp().expect("valid"));
    let bits = |m: &Mlp| m.params().iter().map(|p| p.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.input_norm(), b.input_norm());
    assert_eq!(
        a.eval(&[3.3e-9, 1e-9]).to_bits(),
        b.eval(&[3.3e-9, 1e-9]).to_bits()
    );
    // Only the file itself is left in the folder (the temporary was renamed).
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .expect("list")
        .map(|e| e.expect("entry").file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("psi.json")]);
    // Saving again replaces the file.
    nanotele_lab::output::save_model(&m, &path).expect("saves again");
    assert_eq!(ModelFile::load(&path).expect("loads"), m);
}

#[test]
fn file_names_format_version_and_checksum() {
    let m = model();
    let v: Value = serde_json::from_str(&m.to_json()).expect("json");
    assert_eq!(v["format"], FORMAT);
    assert_eq!(v["version"], VERSION);
    assert_eq!(v["layers"], serde_json::json!([2, 10, 1]));
    assert_eq!(v["inputs"][1]["unit"], "m/s");
    assert_eq!(v["training"]["stop_reason"], "ValidationStop");
    let c = v["checksum"].as_str().expect("string");
    assert!(c.starts_with("sha256:") && c.len() == 7 + 64, "{c}");
    // Reformatting and reordering do not matter; the checksum is over content. (The saved
    // file has the members in declaration order, this compact text has them sorted.)
    let compact = serde_json::to_string(&v).expect("json");
    assert_eq!(ModelFile::from_json(&compact).expect("loads"), m);
    let mut sorted = v.clone();
    sorted["checksum"] = Value::String(String::new());
    sorted["checksum"] = Value::String(checksum_of(&sorted));
    assert_eq!(sorted["checksum"], v["checksum"]);
    // A sealed edit of any value does change it.
    let mut edited = v.clone();
    edited["training"]["dataset_id"] = Value::String("other".into());
    assert_ne!(checksum_of(&edited), m.checksum);
}

#[test]
fn flipped_weight_is_a_checksum_error() {
    let text = edited(|v| {
        let w = v["weights"][5].as_f64().expect("number");
        v["weights"][5] = serde_json::json!(-w);
    });
    assert!(matches!(
        ModelFile::from_json(&text),
        Err(ModelFileError::Checksum { .. })
    ));
}

#[test]
fn altered_checksum_is_a_checksum_error() {
    let text = edited(|v| {
        v["checksum"] = Value::String(format!("sha256:{}", "0".repeat(64)));
    });
    match ModelFile::from_json(&text) {
        Err(ModelFileError::Checksum { stored, computed }) => {
            assert_eq!(stored, format!("sha256:{}", "0".repeat(64)));
            assert_eq!(computed, model().checksum);
        }
        other => panic!("expected a checksum error, got {other:?}"),
    }
}

#[test]
fn wrong_version_is_reported_as_such() {
    let text = edited_resealed(|v| v["version"] = serde_json::json!(VERSION + 1));
    match ModelFile::from_json(&text) {
        Err(ModelFileError::UnsupportedVersion { found }) => {
            assert_eq!(found, (VERSION + 1).to_string())
        }
        other => panic!("expected a version error, got {other:?}"),
    }
}

#[test]
fn wrong_format_is_reported_as_such() {
    let text = edited_resealed(|v| v["format"] = Value::String("matlab-network".into()));
    assert!(matches!(
        ModelFile::from_json(&text),
        Err(ModelFileError::WrongFormat { found }) if found == "matlab-network"
    ));
}

#[test]
fn truncated_file_is_reported_as_truncated() {
    let text = model().to_json();
    for cut in [text.len() / 3, text.len() - 2] {
        assert!(
            matches!(
                ModelFile::from_json(&text[..cut]),
                Err(ModelFileError::Truncated { .. })
            ),
            "cut at {cut}"
        );
    }
    assert!(matches!(
        ModelFile::from_json("{\"format\": ]"),
        Err(ModelFileError::Syntax { .. })
    ));
}

#[test]
fn nan_weight_is_reported_with_its_index() {
    // JSON has no NaN: writers (serde_json, MATLAB's jsonencode) put null.
    let text = edited_resealed(|v| v["weights"][7] = Value::Null);
    assert!(matches!(
        ModelFile::from_json(&text),
        Err(ModelFileError::NonFiniteWeight { index: 7, ref found }) if found == "null"
    ));
}

#[test]
fn layers_that_do_not_match_the_weights_are_reported() {
    let text = edited_resealed(|v| v["layers"] = serde_json::json!([2, 12, 1]));
    match ModelFile::from_json(&text) {
        Err(ModelFileError::WeightCount {
            expected, found, ..
        }) => {
            assert_eq!(expected, 2 * 12 + 12 + 12 + 1);
            assert_eq!(found, 2 * 10 + 10 + 10 + 1);
        }
        other => panic!("expected a weight count error, got {other:?}"),
    }
    let text = edited_resealed(|v| v["layers"] = serde_json::json!([2, 10]));
    assert!(matches!(
        ModelFile::from_json(&text),
        Err(ModelFileError::Layers { .. })
    ));
    let text = edited_resealed(|v| v["layers"] = serde_json::json!([1, 10, 1]));
    assert!(matches!(
        ModelFile::from_json(&text),
        Err(ModelFileError::Layers { .. })
    ));
    let text = edited_resealed(|v| {
        v["weights"].as_array_mut().expect("array").pop();
    });
    assert!(matches!(
        ModelFile::from_json(&text),
        Err(ModelFileError::WeightCount { .. })
    ));
}

#[test]
fn schema_and_range_errors_name_the_field() {
    let text = edited_resealed(|v| v["inputs"][0]["colour"] = Value::String("red".into()));
    match ModelFile::from_json(&text) {
        Err(ModelFileError::Schema { path, .. }) => assert_eq!(path, "inputs[0].colour"),
        other => panic!("expected a schema error, got {other:?}"),
    }
    let text = edited_resealed(|v| {
        v["training"]
            .as_object_mut()
            .expect("object")
            .remove("dataset_id");
    });
    assert!(matches!(
        ModelFile::from_json(&text),
        Err(ModelFileError::Schema { .. })
    ));
    let text = edited_resealed(|v| v["output"]["min"] = serde_json::json!(1.0));
    assert!(matches!(
        ModelFile::from_json(&text),
        Err(ModelFileError::Range { .. })
    ));
    let text = edited_resealed(|v| v["hidden_activation"] = Value::String("relu".into()));
    assert!(matches!(
        ModelFile::from_json(&text),
        Err(ModelFileError::Activation { .. })
    ));
}

#[test]
fn errors_are_one_line_and_io_names_the_path() {
    let e = ModelFile::load("/nonexistent/psi.json").expect_err("missing file");
    let msg = e.to_string();
    assert!(msg.contains("/nonexistent/psi.json"), "{msg}");
    let text = model().to_json();
    let errors = [
        e,
        ModelFile::from_json(&text[..100]).expect_err("truncated"),
        ModelFile::from_json(&edited(|v| v["checksum"] = Value::String("x".into())))
            .expect_err("checksum"),
    ];
    for e in errors {
        assert!(!e.to_string().contains('\n'), "{e}");
    }
    assert!(matches!(
        ModelFile::new(
            &model().to_mlp().expect("valid"),
            &[Quantity::new("x", "m")],
            &Quantity::new("f", "N"),
            model().training,
        ),
        Err(ModelFileError::ChannelCount {
            expected: 2,
            found: 1
        })
    ));
}
