//! `regimewatch fleet` and `cluster --expert` on ResOpsUS files, through the binary: the shipped
//! fixtures (three reservoirs), a folder with a malformed file, and (with the reference data)
//! all 24 reservoirs.

mod common;

use common::bin::run;
use std::path::{Path, PathBuf};

use regimewatch::testkit::reference_or_skip;
use serde_json::Value;

/// A fresh, empty folder under the system's temporary directory.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("regimewatch-fleet-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/resopsus")
        .join(name)
}

fn reservoir<'a>(v: &'a Value, name: &str) -> &'a Value {
    v["reservoirs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == name)
        .unwrap_or_else(|| panic!("{name} is not in the report"))
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap().to_string())
        .collect()
}

#[test]
fn fleet_on_the_fixtures_segments_and_clusters_every_reservoir() {
    let out = scratch("fixtures");
    let out_s = out.to_str().unwrap();
    let (ok, stdout, err) = run(&[
        "fleet",
        "--resops",
        "fixtures/resopsus",
        "--out",
        out_s,
        "--clusters",
        "2",
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: Value = serde_json::from_str(&stdout).expect("one JSON object");
    // fleet.json is the same object.
    let file: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("fleet.json")).unwrap()).unwrap();
    assert_eq!(file, v);
    let names: Vec<String> = v["reservoirs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["name"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(
        names,
        ["ResOpsUS_1092.csv", "ResOpsUS_1753.csv", "ResOpsUS_872.csv"]
    );
    assert_eq!(strings(&v["ignored_files"]), ["README.md"]);
    assert!(v["failed"].as_array().unwrap().is_empty());
    for r in v["reservoirs"].as_array().unwrap() {
        assert_eq!(r["status"], "ok", "{}", r["error"]);
        let labels = r["labels"].as_array().unwrap();
        assert_eq!(labels.len(), r["kept"].as_array().unwrap().len());
        assert!(r["warnings"].is_array());
        assert!(r["cluster"].as_u64().unwrap() < 2);
        // The regimes cover the kept years, in order, with weights on the simplex.
        let regimes = r["regimes"].as_array().unwrap();
        assert_eq!(regimes[0]["start"], 0);
        assert_eq!(
            regimes.last().unwrap()["end"].as_u64().unwrap() as usize,
            labels.len() - 1
        );
        // A regime whose ω the data do not identify says so instead (Nimrod before 1954).
        for g in regimes {
            let Some(w) = g["weights"].as_array() else {
                let why = g["weights_note"].as_str().unwrap_or("");
                assert!(why.starts_with("not identified: "), "{g}");
                assert!(g["weights_ci"].is_null(), "{g}");
                continue;
            };
            let w: Vec<f64> = w.iter().map(|x| x.as_f64().unwrap()).collect();
            assert_eq!(w.len(), 3);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-6, "{w:?}");
            assert_eq!(g["weights_ci"].as_array().unwrap().len(), 3);
        }
        let whole = &r["whole_record"];
        assert_eq!(whole["weights"].as_array().unwrap().len(), 3);
        assert_eq!(whole["intervals"].as_array().unwrap().len(), 3);
    }
    // Nimrod: 75 water years 1945–2019 (2020 left out and said so), the change of 1954
    // confirmed by the calibrated test.
    let nimrod = reservoir(&v, "ResOpsUS_1092.csv");
    let labels = strings(&nimrod["labels"]);
    assert_eq!(labels.len(), 75);
    assert_eq!((labels[0].as_str(), labels[74].as_str()), ("1945", "2019"));
    assert!(nimrod["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .any(|w| w["kind"] == "year_left_out" && w["water_year"] == 2020));
    assert!(strings(&nimrod["confirmed_years"]).contains(&"1954".to_string()));
    assert!(strings(&reservoir(&v, "ResOpsUS_1753.csv")["confirmed_years"]).is_empty());
    // Each reservoir's segmentation is the one `segment --resops` gives, number for number.
    let (ok, seg, seg_err) = run(&[
        "segment",
        "--resops",
        "fixtures/resopsus/ResOpsUS_1092.csv",
        "--json",
    ]);
    assert!(ok, "{seg_err}");
    let seg: Value = serde_json::from_str(&seg).unwrap();
    assert_eq!(nimrod["segment"], seg);
    // Two intentions, both non-empty. (Under the textbook Ledoit–Wolf covariance, the default
    // before ledoit-wolf-diag, Nimrod stood apart from 1753 and 872; the partition of three
    // dams follows the covariance, so it is not pinned here.)
    let assignment = &v["clustering"]["assignment"];
    let clusters: std::collections::BTreeSet<u64> = names
        .iter()
        .map(|n| assignment[n.as_str()].as_u64().unwrap())
        .collect();
    assert_eq!(clusters.len(), 2, "{assignment}");
    // Where one regime covers the whole record, the whole-record fit and the regime agree on
    // whether ω is identified; Nimrod's pre-1954 regime is not (no significant mean gradient)
    // and says so instead of a drought vertex.
    for name in &names {
        let r = reservoir(&v, name);
        let regimes = r["regimes"].as_array().unwrap();
        if regimes.len() == 1 {
            assert_eq!(
                r["whole_record"]["identified"].as_bool().unwrap(),
                regimes[0]["weights"].is_array(),
                "{name}"
            );
        }
    }
    let first = &nimrod["regimes"][0];
    assert!(first["weights"].is_null(), "{first}");
    assert!(first["weights_note"]
        .as_str()
        .unwrap()
        .contains("no significant mean policy gradient"));
    for name in &names {
        assert_eq!(reservoir(&v, name)["cluster"], assignment[name.as_str()]);
    }
    // No GRanD table in the folder: no comparison with main use, and the report says why.
    assert!(v["agreement"].is_null());
    assert!(v["agreement_note"]
        .as_str()
        .unwrap()
        .contains("no GRanD table"));
    // The figures: one row per reservoir, the confirmed change marked with its year.
    let figures = strings(&v["figures"]);
    assert_eq!(figures.len(), 2);
    let timeline = std::fs::read_to_string(out.join("timeline.svg")).unwrap();
    assert!(timeline.starts_with("<svg"));
    for name in ["ResOpsUS_1092", "ResOpsUS_1753", "ResOpsUS_872"] {
        assert!(timeline.contains(name), "{name} has no row");
    }
    assert!(timeline.contains(">1954<") || timeline.contains("1954\n"));
    let weights = std::fs::read_to_string(out.join("fleet_weights.svg")).unwrap();
    assert!(weights.starts_with("<svg") && weights.contains("1092"));
    // stderr: one warning line per reservoir with warnings, pointing at fleet.json.
    assert!(err.contains("warning: ResOpsUS_1092.csv: "), "{err}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_malformed_file_is_reported_by_name_and_the_others_still_run() {
    let dir = scratch("malformed");
    let out = dir.join("out");
    for name in ["ResOpsUS_1092.csv", "ResOpsUS_1753.csv"] {
        std::fs::copy(fixture(name), dir.join(name)).unwrap();
    }
    // No outflow column.
    std::fs::write(
        dir.join("ResOpsUS_9.csv"),
        "date,storage,inflow\n2000-10-01,5,1\n2000-10-02,5,1\n",
    )
    .unwrap();
    // A GRanD table made up for the test (capacities unknown).
    std::fs::write(
        dir.join("reservoirs.csv"),
        "id,dam_name,cap_mcm,main_use\n1092,Dam A,NA,Use A\n1753,Dam B,NA,Use B\n9,Dam C,NA,Use A\n",
    )
    .unwrap();
    let (ok, stdout, err) = run(&[
        "fleet",
        "--resops",
        dir.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(
        err.contains("error: ResOpsUS_9.csv") && err.contains("outflow"),
        "{err}"
    );
    assert!(
        stdout.contains("ResOpsUS_9") && stdout.contains("FAILED"),
        "{stdout}"
    );
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("fleet.json")).unwrap()).unwrap();
    assert_eq!(v["reservoirs"].as_array().unwrap().len(), 3);
    assert_eq!(strings(&v["failed"]), ["ResOpsUS_9.csv"]);
    let bad = reservoir(&v, "ResOpsUS_9.csv");
    assert_eq!(bad["status"], "failed");
    assert!(
        bad["error"].as_str().unwrap().contains("outflow"),
        "{}",
        bad["error"]
    );
    assert!(bad["cluster"].is_null());
    for name in ["ResOpsUS_1092.csv", "ResOpsUS_1753.csv"] {
        let r = reservoir(&v, name);
        assert_eq!(r["status"], "ok");
        assert!(r["cluster"].is_u64());
    }
    assert_eq!(reservoir(&v, "ResOpsUS_1092.csv")["main_use"], "Use A");
    // k = the two main uses of the reservoirs that ran: each dam alone, which matches the two
    // uses exactly — and with two dams that is what every shuffle gives: at chance.
    let a = &v["agreement"];
    assert_eq!(a["n"], 2);
    assert_eq!(strings(&a["uses"]), ["Use A", "Use B"]);
    assert_eq!(a["adjusted_rand_index"], 1.0);
    assert_eq!(a["p_value"], 1.0);
    assert_eq!(a["at_chance"], true);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cluster_expert_accepts_resops_files() {
    // The three fixture reservoirs as experts, k = 2, with `extra` flags.
    let cluster = |extra: &[&str]| -> (Value, String) {
        let mut args = vec![
            "cluster",
            "--expert",
            "nimrod=fixtures/resopsus/ResOpsUS_1092.csv",
            "--expert",
            "b=fixtures/resopsus/ResOpsUS_1753.csv",
            "--expert",
            "c=fixtures/resopsus/ResOpsUS_872.csv",
            "-k",
            "2",
            "--json",
        ];
        args.extend_from_slice(extra);
        let (ok, out, err) = run(&args);
        assert!(ok, "{err}");
        (serde_json::from_str(&out).unwrap(), err)
    };
    // The partition below was pinned under the textbook Ledoit–Wolf covariance (the default
    // before ledoit-wolf-diag); under the default the three experts are still clustered into
    // two non-empty clusters (asserted after).
    let (v, err) = cluster(&["--covariance", "ledoit-wolf"]);
    assert_eq!(
        strings(&v["features"]),
        ["supply_shortfall", "flood", "drought"]
    );
    let z = &v["assignment"];
    assert_eq!(z["b"], z["c"]);
    assert_ne!(z["nimrod"], z["b"]);
    let (d, _) = cluster(&[]);
    let labels: std::collections::BTreeSet<u64> = ["nimrod", "b", "c"]
        .iter()
        .map(|e| d["assignment"][e].as_u64().unwrap())
        .collect();
    assert_eq!(
        labels.len(),
        2,
        "two non-empty clusters: {}",
        d["assignment"]
    );
    // One episode per kept water year.
    let n: Vec<u64> = v["experts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["n_episodes"].as_u64().unwrap())
        .collect();
    assert_eq!(n[0], 75);
    // Every loader warning is in the JSON, per expert, and on stderr.
    let total: usize = ["nimrod", "b", "c"]
        .iter()
        .map(|e| v["warnings"][e].as_array().unwrap().len())
        .sum();
    assert!(total > 0);
    assert_eq!(err.matches("warning: ").count(), total, "{err}");
    // The ResOpsUS flags refuse experts that are not ResOpsUS files.
    let (ok, _, err) = run(&[
        "cluster",
        "--expert",
        "x=fixtures/resopsus/README.md",
        "-k",
        "1",
        "--strict",
    ]);
    assert!(!ok);
    assert!(err.contains("--strict apply to ResOpsUS experts"), "{err}");
}

#[test]
fn fleet_on_the_24_reference_reservoirs() {
    let Some(root) = reference_or_skip("resopsus") else {
        return;
    };
    let dir = root.join("resopsus");
    let out = scratch("reference");
    let (ok, stdout, err) = run(&[
        "fleet",
        "--resops",
        dir.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: Value = serde_json::from_str(&stdout).unwrap();
    let reservoirs = v["reservoirs"].as_array().unwrap();
    assert_eq!(reservoirs.len(), 24);
    assert!(
        v["failed"].as_array().unwrap().is_empty(),
        "{}",
        v["failed"]
    );
    for r in reservoirs {
        assert_eq!(r["status"], "ok", "{}: {}", r["name"], r["error"]);
        assert!(r["cluster"].is_u64(), "{}", r["name"]);
        assert!(r["main_use"].is_string() || r["name"] == "ResOpsUS_575.csv");
        assert!(r["labels"].as_array().unwrap().len() >= 60, "{}", r["name"]);
    }
    // Nimrod's 1954 change is confirmed here too.
    assert!(
        strings(&reservoir(&v, "ResOpsUS_1092.csv")["confirmed_years"]).contains(&"1954".into())
    );
    // k = the six GRanD main uses; 23 dams have one (575 has none and is left out).
    assert_eq!(v["clustering"]["k"], 6);
    let a = &v["agreement"];
    assert_eq!(a["n"], 23);
    assert_eq!(strings(&a["unknown_use"]), ["ResOpsUS_575.csv"]);
    let counts: usize = a["counts"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|row| row.as_array().unwrap())
        .map(|x| x.as_u64().unwrap() as usize)
        .sum();
    assert_eq!(counts, 23);
    let ari = a["adjusted_rand_index"].as_f64().unwrap();
    let p = a["p_value"].as_f64().unwrap();
    assert!((-1.0..=1.0).contains(&ari) && p > 0.0 && p <= 1.0);
    assert_eq!(a["at_chance"], p > 0.05);
    let _ = std::fs::remove_dir_all(&out);
}
