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
    let p = v["intention"]["calibration"]["p_value"].as_f64().unwrap();
    assert!(p > 0.0 && p <= 1.0);
    let verdict = v["verdict"].as_str().unwrap();
    assert!(
        verdict.starts_with("the behaviour changed") || verdict.starts_with("new behaviour"),
        "{verdict}"
    );
    // without calibration the comparison is refused with a clear message
    let out = Command::new(env!("CARGO_BIN_EXE_regimewatch"))
        .args(["segment", "--cost", "both", "--data", "x.csv"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--penalty calibrated"));
}
