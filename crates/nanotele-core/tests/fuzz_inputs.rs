//! Fuzz targets on stable Rust (proptest) for the inputs a user or an attacker controls in
//! this crate: scenario text, `--set section.key=value` on every key, and model-file text.
//! Each asserts: no panic, and either a one-line error or a valid value whose derived numbers
//! (period, delta_available through the Nyquist grid, the loop's set-up) are finite.
//!
//! Cases per target: 2000 here (`cargo test --release`); a long run sets `PROPTEST_CASES`,
//! e.g. `PROPTEST_CASES=500000 cargo test --release -p nanotele-core --test fuzz_inputs`
//! (docs/architecture.md, Reliability). Failures proptest finds are saved in
//! `proptest-regressions/` and replayed first; the ones found so far are also written out
//! below as plain tests.

use nanotele_core::scenario::Scenario;
use nanotele_core::surrogate::mlp::{Layout, Mlp};
use nanotele_core::surrogate::model_file::{ModelFile, Quantity, TrainingMeta};
use nanotele_core::surrogate::norm::{MinMaxScaler, Normaliser};
use proptest::prelude::*;

/// `cases` unless `PROPTEST_CASES` asks for another number.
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

/// Every `section.key` of the scenario, from its serialised defaults.
fn keys() -> Vec<String> {
    let table = toml::Table::try_from(Scenario::default()).unwrap();
    let mut out = Vec::new();
    for (section, v) in &table {
        if let toml::Value::Table(t) = v {
            out.extend(t.keys().map(|k| format!("{section}.{k}")));
        }
    }
    out
}

/// The numbers that break numerics: subnormals, extremes, signed zeros, non-finite, and
/// arbitrary bit patterns.
fn nasty_number() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("5e-324".to_string()),
        Just("-5e-324".to_string()),
        Just("2.2250738585072014e-308".to_string()),
        Just("1e308".to_string()),
        Just("-1.7976931348623157e308".to_string()),
        Just("-0.0".to_string()),
        Just("0".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e-61".to_string()),
        Just("1e61".to_string()),
        any::<u64>().prop_map(|b| format!("{:?}", f64::from_bits(b))),
        (-400i32..400).prop_map(|e| format!("1e{e}")),
        any::<i64>().prop_map(|i| i.to_string()),
        any::<f64>().prop_map(|v| format!("{v:?}")),
    ]
}

/// A value as `--set` text: numbers, strings, booleans, lists, garbage.
fn set_value() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => nasty_number(),
        1 => prop::collection::vec(nasty_number(), 0..4).prop_map(|v| format!("[{}]", v.join(","))),
        1 => "[a-z\\-]{0,12}".prop_map(|s| format!("{s:?}")),
        1 => Just("true".to_string()),
        1 => ".{0,16}",
    ]
}

/// What a valid scenario must give: finite derived numbers, and the set-up of the loop.
fn check_valid(s: &Scenario) {
    assert!(s.period_s().is_finite() && s.period_s() > 0.0);
    let d = nanotele_core::sim::delta_available(s);
    assert!(d.is_finite(), "delta_available {d}");
    assert!(s.to_toml_string().is_ok());
}

fn one_line(e: &impl std::fmt::Display) {
    let m = e.to_string();
    assert!(!m.is_empty() && !m.contains('\n'), "{m:?}");
}

proptest! {
    #![proptest_config(config(2000))]

    /// `--set key=value` on every key, one to three at a time.
    #[test]
    fn set_on_every_key(sets in prop::collection::vec(
        (prop::sample::select(keys()), set_value()), 1..4)
    ) {
        let overrides: Vec<String> = sets.iter().map(|(k, v)| format!("{k}={v}")).collect();
        match Scenario::load(None, &overrides) {
            Ok(s) => check_valid(&s),
            Err(e) => one_line(&e),
        }
    }

    /// Scenario text: the defaults with lines dropped, duplicated or mangled, and bytes
    /// replaced.
    #[test]
    fn scenario_text(edits in prop::collection::vec((any::<prop::sample::Index>(), 0u8..4, ".{0,8}"), 0..6),
                     bytes in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..4)) {
        let base = Scenario::default().to_toml_string().unwrap();
        let mut lines: Vec<String> = base.lines().map(str::to_string).collect();
        for (at, op, text) in &edits {
            let i = at.index(lines.len());
            match op {
                0 => { lines.remove(i); }
                1 => { let l = lines[i].clone(); lines.insert(i, l); }
                2 => {
                    let n = lines[i].chars().count() / 2;
                    lines[i] = lines[i].chars().take(n).collect::<String>() + text;
                }
                _ => { if let Some(eq) = lines[i].find('=') { lines[i] = format!("{}= {text}", &lines[i][..eq]); } }
            }
        }
        let mut raw = lines.join("\n").into_bytes();
        for (at, b) in &bytes {
            let i = at.index(raw.len());
            raw[i] = *b;
        }
        let text = String::from_utf8_lossy(&raw);
        match Scenario::from_toml_str(&text) {
            Ok(s) => check_valid(&s),
            Err(e) => one_line(&e),
        }
    }
}

/// A valid model file's text.
fn model_text() -> String {
    let mlp = Mlp::nguyen_widrow(
        Layout::new(2, &[4]).unwrap(),
        Normaliser::new(vec![
            MinMaxScaler::from_range(-0.03, 0.03).unwrap(),
            MinMaxScaler::from_range(-0.2, 0.2).unwrap(),
        ]),
        MinMaxScaler::from_range(-3.0, 0.5).unwrap(),
        7,
    )
    .unwrap();
    let meta = TrainingMeta {
        dataset_id: "fuzz".into(),
        seed: Some(7),
        restarts: 1,
        epochs: 0,
        best_epoch: 0,
        stop_reason: nanotele_core::surrogate::lm::StopReason::MaxEpochs,
        train_mse: 0.1,
        validation_mse: Some(0.1),
        train_rmse: 0.1,
        validation_rmse: Some(0.1),
        crate_version: "0.1.0".into(),
        complete: true,
    };
    ModelFile::new(
        &mlp,
        &[Quantity::new("x", "m"), Quantity::new("v", "m/s")],
        &Quantity::new("f", "N"),
        meta,
    )
    .unwrap()
    .to_json()
}

proptest! {
    #![proptest_config(config(2000))]

    /// Model-file text: numbers replaced by nasty ones, bytes replaced, truncated.
    #[test]
    fn model_file_text(numbers in prop::collection::vec((any::<prop::sample::Index>(), nasty_number()), 0..4),
                       bytes in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..3),
                       cut in any::<prop::sample::Index>(), truncate in any::<bool>(),
                       reseal in any::<bool>()) {
        let base = model_text();
        // the positions of the numbers in the text
        let starts: Vec<usize> = base
            .char_indices()
            .filter(|&(i, c)| (c == '-' || c.is_ascii_digit())
                && !base[..i].ends_with(|p: char| p.is_ascii_digit() || p == '.' || p == 'e' || p == '-'))
            .map(|(i, _)| i)
            .collect();
        let mut text = base.clone();
        for (at, n) in &numbers {
            let i = starts[at.index(starts.len())];
            if i >= text.len() { continue; }
            let end = text[i..].find([',', '\n', ']', '}']).map_or(text.len(), |e| i + e);
            text.replace_range(i..end, n);
        }
        let mut raw = text.into_bytes();
        for (at, b) in &bytes {
            let i = at.index(raw.len());
            raw[i] = *b;
        }
        if truncate {
            raw.truncate(cut.index(raw.len() + 1));
        }
        let mut text = String::from_utf8_lossy(&raw).to_string();
        if reseal {
            // a checksum that matches the edits, so the edited content itself is checked
            if let Ok(mut v) = serde_json::from_str::<serde_json::Value>(&text) {
                let sum = nanotele_core::surrogate::model_file::checksum_of(&v);
                if let Some(c) = v.get_mut("checksum") {
                    *c = serde_json::Value::String(sum);
                }
                text = v.to_string();
            }
        }
        match ModelFile::from_json(&text) {
            Ok(m) => {
                let mlp = m.to_mlp().expect("a loaded model builds its network");
                let y = mlp.eval(&[0.01, 0.05]);
                assert!(y.is_finite(), "output {y} of a loaded model");
            }
            Err(e) => one_line(&e),
        }
    }
}

/// Found by the long run: a key holding a line break (`"m\n"`) made a two-line schema error.
#[test]
fn a_key_with_a_line_break_gives_a_one_line_error() {
    let text = model_text().replacen("\"min\"", "\"m\\n\"", 1);
    let e = ModelFile::from_json(&text).unwrap_err();
    one_line(&e);
    assert!(e.to_string().contains("m\\n"), "{e}");
}
