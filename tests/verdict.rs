//! `segment --cost both --penalty calibrated`: one command answers "did the behaviour change,
//! did the priorities?" on a history whose truth is known.

use std::fmt::Write as _;
use std::process::Command;

use regimewatch::testkit::Lqg;
use serde_json::Value;

/// 20 episodes of the planar LQ operator optimal for ω = (0.8, 0.1, 0.1), then 20 for
/// (0.1, 0.1, 0.8), as a CSV with the default column roles.
fn strong_change_csv() -> String {
    let lqg = Lqg::planar();
    let mut csv = String::from("episode,t,s_0,s_1,action_0,action_1,phi_0,phi_1,phi_2\n");
    let mut episode = 0;
    for (j, w) in [[0.8, 0.1, 0.1], [0.1, 0.1, 0.8]].iter().enumerate() {
        let k = lqg.optimal_gain(w).unwrap();
        for e in lqg.simulate(&k, 20, 50_000 + j as u64).episodes {
            for t in 0..e.len() {
                let s = e.state(t);
                let a = e.continuous_action(t);
                let f = e.features(t);
                let _ = writeln!(
                    csv,
                    "{episode},{t},{},{},{},{},{},{},{}",
                    s[0], s[1], a[0], a[1], f[0], f[1], f[2]
                );
            }
            episode += 1;
        }
    }
    csv
}

#[test]
fn both_costs_give_a_behaviour_and_an_intention_verdict() {
    let dir = std::env::temp_dir().join(format!("rw-verdict-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("history.csv");
    std::fs::write(&file, strong_change_csv()).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_regimewatch"))
        .args(["segment", "--cost", "both", "--penalty", "calibrated"])
        .args([
            "--permutations",
            "39",
            "--max-regimes",
            "4",
            "--gamma",
            "0.9",
            "--json",
        ])
        .arg("--data")
        .arg(&file)
        .output()
        .unwrap();
    std::fs::remove_dir_all(&dir).ok();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let behaviour = &v["behaviour"];
    assert_eq!(
        behaviour["calibration"]["change_detected"], true,
        "{behaviour}"
    );
    let cps: Vec<u64> = behaviour["penalized"]["change_points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_u64().unwrap())
        .collect();
    assert!(cps.iter().any(|&c| c.abs_diff(20) <= 2), "{cps:?}");
    // Each answer locates its changes: behaviour on every segmentation, intention on the
    // selected one.
    let ci = behaviour["penalized"]["change_points_ci"]
        .as_array()
        .unwrap();
    assert_eq!(ci.len(), cps.len(), "{ci:?}");
    assert_eq!(
        behaviour["change_intervals"]["computed_for"],
        "every segmentation"
    );
    let intention = &v["intention"];
    if let Some(cps) = intention["penalized"]["change_points"].as_array() {
        assert_eq!(
            intention["penalized"]["change_points_ci"]
                .as_array()
                .map(Vec::len),
            Some(cps.len()),
            "{intention}"
        );
    }
    let p = v["intention"]["calibration"]["p_value"].as_f64().unwrap();
    assert!(p > 0.0 && p <= 1.0);
    let verdict = v["verdict"].as_str().unwrap();
    assert!(
        verdict.starts_with("the behaviour changed") || verdict.starts_with("new behaviour"),
        "{verdict}"
    );
    // without calibration the comparison is refused with a clear message
    let out = Command::new(env!("CARGO_BIN_EXE_regimewatch"))
        .args([
            "segment",
            "--cost",
            "both",
            "--penalty",
            "knee",
            "--data",
            "x.csv",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--penalty calibrated"));
}

fn segment(args: &[&str], file: &std::path::Path) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_regimewatch"))
        .arg("segment")
        .args(args)
        .arg(file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `segment --cost behaviour`: every segmentation's change points get intervals (JSON and
/// text), `--bootstrap 0` turns them off, and a precomputed matrix says why it has none.
#[test]
fn segment_reports_change_point_intervals_or_why_not() {
    let dir = std::env::temp_dir().join(format!("rw-cpci-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("history.csv");
    std::fs::write(&file, strong_change_csv()).unwrap();
    let base = [
        "--cost",
        "behaviour",
        "--max-regimes",
        "4",
        "--gamma",
        "0.9",
    ];
    let json = |extra: &[&str]| -> Value {
        let args: Vec<&str> = base
            .iter()
            .chain(extra)
            .chain(&["--json", "--data"])
            .copied()
            .collect();
        serde_json::from_slice(&segment(&args, &file).stdout).unwrap()
    };
    let v = json(&[]);
    for s in v["segmentations"].as_array().unwrap() {
        let cps = s["change_points"].as_array().unwrap();
        let ci = s["change_points_ci"].as_array().unwrap();
        assert_eq!(ci.len(), cps.len(), "{s}");
        for (c, iv) in cps.iter().zip(ci) {
            let (c, lo, hi) = (
                c.as_u64().unwrap(),
                iv[0].as_u64().unwrap(),
                iv[1].as_u64().unwrap(),
            );
            assert!(lo <= hi && hi < 40, "{c}: [{lo}, {hi}]");
        }
    }
    // The strong change at 20 (k = 2) is located within ±3 and its interval contains it.
    let ci2 = &v["segmentations"][1]["change_points_ci"][0];
    let (lo, hi) = (ci2[0].as_u64().unwrap(), ci2[1].as_u64().unwrap());
    assert!(lo <= 20 && 20 <= hi && lo >= 17 && hi <= 23, "[{lo}, {hi}]");
    assert_eq!(v["change_intervals"]["replicates"], 200);
    assert_eq!(v["change_intervals"]["method"], "within-regime bootstrap");
    // The same seed repeats; another seed is a different bootstrap of the same data.
    assert_eq!(json(&[]), v);
    assert_eq!(
        json(&["--bootstrap", "50", "--seed", "9"])["change_intervals"]["seed"],
        9
    );
    // Off: no fields at all.
    let off = json(&["--bootstrap", "0"]);
    assert!(off.get("change_intervals").is_none());
    assert!(off["segmentations"][1].get("change_points_ci").is_none());
    assert!(off["penalized"].get("change_points_ci").is_none());
    // Text: "20 (20) [lo–hi]" next to each change point (the labels are the CSV's episode
    // ids), and the selected changes once more.
    let args: Vec<&str> = base.iter().chain(&["--data"]).copied().collect();
    let text = String::from_utf8(segment(&args, &file).stdout).unwrap();
    assert!(text.contains(&format!("20 (20) [{lo}–{hi}]")), "{text}");
    assert!(text.contains("Change points with 90% intervals"), "{text}");
    // Bad settings name their flag.
    let out = Command::new(env!("CARGO_BIN_EXE_regimewatch"))
        .args([
            "segment",
            "--cost",
            "behaviour",
            "--confidence",
            "1.5",
            "--data",
        ])
        .arg(&file)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--confidence"),
        "{err}"
    );
    // A precomputed matrix: no episodes, no intervals, and the text says why.
    let npy = dir.join("costs.npy");
    std::fs::write(&npy, npy_matrix(6)).unwrap();
    let v: Value = serde_json::from_slice(&segment(&["--json", "--costs"], &npy).stdout).unwrap();
    assert!(v.get("change_intervals").is_none(), "{v}");
    let text = String::from_utf8(segment(&["--costs"], &npy).stdout).unwrap();
    assert!(
        text.contains("No change-point intervals: a precomputed cost matrix"),
        "{text}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A (t, t) `.npy` matrix of f64 (version 1.0 header) with C(u, v) = (v − u + 1)².
fn npy_matrix(t: usize) -> Vec<u8> {
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({t}, {t}), }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend((header.len() as u16).to_le_bytes());
    out.extend(header.as_bytes());
    for u in 0..t {
        for v in 0..t {
            let x = if v >= u {
                ((v - u + 1) as f64).powi(2)
            } else {
                0.0
            };
            out.extend(x.to_le_bytes());
        }
    }
    out
}
