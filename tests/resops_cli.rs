//! `--resops` end to end through the binary, on the shipped fixture (no reference data needed).

mod common;

use common::bin::run;
use std::process::Command;

const NIMROD: &str = "fixtures/resopsus/ResOpsUS_1092.csv";

#[test]
fn segment_resops_json_finds_nimrods_change_with_water_year_labels() {
    // The defaults: behaviour cost, calibrated penalty, change-point intervals.
    let (ok, out, err) = run(&["segment", "--resops", NIMROD, "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("one JSON object");
    let labels: Vec<&str> = v["labels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect();
    assert_eq!(labels.len(), 75);
    assert_eq!((labels[0], labels[74]), ("1945", "2019"));
    let warnings = v["warnings"].as_array().unwrap();
    assert!(!warnings.is_empty());
    assert!(warnings
        .iter()
        .any(|w| w["kind"] == "year_left_out" && w["water_year"] == 2020));
    // Every warning also went to stderr.
    assert_eq!(err.matches("warning: ").count(), warnings.len(), "{err}");
    let p = v["calibration"]["p_value"].as_f64().unwrap();
    assert!(p <= 0.05, "p = {p}");
    let cps: Vec<usize> = v["penalized"]["change_points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_u64().unwrap() as usize)
        .collect();
    assert!(cps.iter().any(|&c| labels[c] == "1954"), "{cps:?}");
    let regimes = v["penalized"]["regimes"].as_array().unwrap();
    assert_eq!(regimes.len(), cps.len() + 1);
    // Every regime shows its weights, or says why ω is not identified (never a bare vertex).
    for r in regimes {
        let shown = r["weights"].as_array().is_some();
        let why = r["weights_note"].as_str().unwrap_or("");
        assert!(
            shown != why.starts_with("not identified: "),
            "weights and a note, or neither: {r}"
        );
    }
}

#[test]
fn fit_resops_json_has_labels_and_warnings() {
    let (ok, out, err) = run(&["fit", "--resops", NIMROD, "--json", "--bootstrap", "0"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["labels"].as_array().unwrap().len(), 75);
    assert!(!v["warnings"].as_array().unwrap().is_empty());
    assert!(err.contains("75 water years kept (1945–2019)"), "{err}");
}

#[test]
fn resops_refusals_name_the_flag_or_the_warning() {
    let (ok, _, err) = run(&["segment", "--resops", NIMROD, "--strict", "--json"]);
    assert!(!ok);
    assert!(
        err.contains("ResOpsUS_1092.csv") && err.contains("strict"),
        "{err}"
    );
    let (ok, _, err) = run(&["fit", "--resops", NIMROD, "--episode-len", "5"]);
    assert!(!ok);
    assert!(
        err.contains("--episode-len does not apply to a ResOpsUS file"),
        "{err}"
    );
    let (ok, _, err) = run(&["segment", "--resops", NIMROD, "--data", NIMROD]);
    assert!(!ok);
    assert!(err.contains("cannot be used with"), "{err}");
}

#[test]
fn replay_resops_confirms_nimrods_change_water_year_by_water_year() {
    let (ok, out, err) = run(&["replay", "--resops", NIMROD, "--json", "--no-figures"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["labels"].as_array().unwrap().len(), 75);
    assert_eq!(v["start_year"], 1945);
    assert!(!v["warnings"].as_array().unwrap().is_empty());
    assert_eq!(v["confirmed"]["change_labels"], serde_json::json!(["1954"]));
    let ci = &v["confirmed"]["change_points_ci"][0];
    let (lo, hi) = (ci[0].as_u64().unwrap(), ci[1].as_u64().unwrap());
    assert!(
        lo <= 9 && 9 <= hi,
        "interval {ci} around WY 1954 (episode 9)"
    );
    assert_eq!(v["feature_names"][0], "supply_shortfall");
}

/// `replay --resops` without a file replays the reservoir embedded in the binary — the same
/// answer as the shipped file, from any directory.
#[test]
fn replay_resops_without_a_file_replays_the_embedded_reservoir() {
    let dir = std::env::temp_dir();
    let out = Command::new(env!("CARGO_BIN_EXE_regimewatch"))
        .args([
            "replay",
            "--resops",
            "--json",
            "--no-figures",
            "--bootstrap",
            "0",
        ])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let embedded: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(embedded["source"].as_str().unwrap().contains("embedded"));
    let (ok, file, err) = run(&[
        "replay",
        "--resops",
        NIMROD,
        "--json",
        "--no-figures",
        "--bootstrap",
        "0",
    ]);
    assert!(ok, "{err}");
    let file: serde_json::Value = serde_json::from_str(&file).unwrap();
    for key in ["labels", "confirmed", "alarms", "segmentations"] {
        assert_eq!(embedded[key], file[key], "{key}");
    }
}
