//! `collect --from-recording`: recorded session folders (here three `run` outputs) become a
//! dataset that trains and evaluates like a simulated one; too few recordings are refused.

mod common;
use common::*;

#[test]
fn recordings_make_a_dataset_that_trains() {
    let dir = tmp("rec");
    let mut recs = Vec::new();
    for d in ["1.5e-9", "2e-9", "2.5e-9"] {
        let out = dir.join(format!("r{d}"));
        let o = nanotele(&[
            "run",
            "--set",
            &format!("task.target_depth_m={d}"),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success());
        recs.push(out);
    }
    let ds = dir.join("ds");
    let mut args = vec![
        "collect".to_string(),
        "--out".into(),
        ds.display().to_string(),
    ];
    for r in &recs {
        args.push("--from-recording".into());
        args.push(r.display().to_string());
    }
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = nanotele(&a);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ds.join("metadata.json")).unwrap()).unwrap();
    assert_eq!(meta["runs"].as_array().unwrap().len(), 3);
    assert_eq!(meta["split"]["test"].as_array().unwrap().len(), 1);
    assert_eq!(meta["split"]["validation"].as_array().unwrap().len(), 1);
    let csv = std::fs::read_to_string(ds.join("data.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 3000);
    let model = dir.join("m.json");
    let o = nanotele(&[
        "train",
        "--data",
        ds.to_str().unwrap(),
        "--inputs",
        "position-velocity",
        "--restarts",
        "1",
        "--max-epochs",
        "20",
        "--stride",
        "10",
        "--out",
        model.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = nanotele(&[
        "eval",
        "--model",
        model.to_str().unwrap(),
        "--data",
        ds.to_str().unwrap(),
        "--out",
        dir.join("ev").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // one recording is not enough for a split
    let o = nanotele(&[
        "collect",
        "--from-recording",
        recs[0].to_str().unwrap(),
        "--out",
        dir.join("bad").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("at least 3"));
    assert!(!dir.join("bad").exists());
    // a folder without a summary
    let o = nanotele(&[
        "collect",
        "--from-recording",
        dir.to_str().unwrap(),
        "--out",
        dir.join("bad").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("summary.json"));
}
