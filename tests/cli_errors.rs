//! The CLI names its own flags when the library refuses a setting: the library reports
//! `Error::Setting { name, .. }` with its field name, and `cli::flag_of` maps it to the flag.
//! Every command here fails on the setting before any data is read (the paths do not exist).

use std::process::Command;

/// Runs the binary; (success, stderr).
fn run(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_regimewatch"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Asserts the command fails with exactly this message about a setting.
fn refuses(args: &[&str], message: &str) {
    let (ok, err) = run(args);
    assert!(!ok, "{args:?} succeeded");
    assert!(
        err.contains(message),
        "{args:?}: expected {message:?} in\n{err}"
    );
    assert!(
        !err.contains("setting "),
        "{args:?}: the library's name leaked:\n{err}"
    );
    assert!(!err.contains("panicked"), "{args:?}: {err}");
}

const MISSING: &str = "/nonexistent/regimewatch-cli-errors/costs.npy";

#[test]
fn segment_names_the_flag_of_a_bad_setting() {
    refuses(
        &["segment", "--costs", MISSING, "--max-regimes", "0"],
        "error: --max-regimes 0: expected ≥ 1",
    );
    refuses(
        &["segment", "--costs", MISSING, "--min-len", "0"],
        "error: --min-len 0: expected ≥ 1 episode",
    );
    refuses(
        &["segment", "--costs", MISSING, "--penalty", "abc"],
        "error: --penalty abc: expected `knee` (or `auto`), `calibrated` or a finite number",
    );
}

#[test]
fn cluster_names_the_flag_of_a_bad_setting() {
    let a = "a=/nonexistent/regimewatch-cli-errors/a.npy";
    let b = "b=/nonexistent/regimewatch-cli-errors/b.npy";
    let base = [
        "cluster",
        "--jacobians",
        "-k",
        "1",
        "--expert",
        a,
        "--expert",
        b,
    ];
    let with = |extra: &[&'static str]| -> Vec<&str> {
        base.iter().copied().chain(extra.iter().copied()).collect()
    };
    // restarts = 0 used to be patched to 1 by the library; now it is refused.
    refuses(
        &with(&["--restarts", "0"]),
        "error: --restarts 0: expected ≥ 1",
    );
    refuses(
        &with(&["--lambda", "0"]),
        "error: --lambda 0: expected a finite number > 0",
    );
    refuses(
        &with(&["--lambda", "NaN"]),
        "error: --lambda NaN: expected a finite number > 0",
    );
    refuses(
        &with(&["--lambda", "inf"]),
        "error: --lambda inf: expected a finite number > 0",
    );
    refuses(
        &with(&["--tol=-1"]),
        "error: --tol -1: expected a number ≥ 0",
    );
}

#[test]
fn fit_simulate_and_feed_name_the_flag_of_a_bad_setting() {
    refuses(
        &["fit", "--jacobians", MISSING, "--sigma", "0"],
        "error: --sigma 0: expected σ > 0",
    );
    refuses(
        &["fit", "--jacobians", MISSING, "--ridge=-1"],
        "error: --ridge -1: expected a finite number ≥ 0",
    );
    // The MLP policy's options, checked when it is the policy class.
    let mlp = |extra: &[&'static str]| -> Vec<&str> {
        ["fit", "--jacobians", MISSING, "--policy", "mlp"]
            .iter()
            .copied()
            .chain(extra.iter().copied())
            .collect()
    };
    refuses(
        &mlp(&["--hidden", "0"]),
        "error: --hidden 0: expected ≥ 1 hidden unit",
    );
    refuses(
        &mlp(&["--holdout", "1"]),
        "error: --holdout 1: expected 0 ≤ share < 1",
    );
    refuses(
        &mlp(&["--mlp-l2=-1"]),
        "error: --mlp-l2 -1: expected a finite number ≥ 0",
    );
    refuses(
        &mlp(&["--activation", "sigmoid"]),
        "invalid value 'sigmoid' for '--activation <ACTIVATION>'",
    );
    let out = std::env::temp_dir().join(format!("rw-cli-errors-{}", std::process::id()));
    let out = out.display().to_string();
    refuses(
        &["simulate", "como", "--out", &out, "--years", "0"],
        "error: --years 0: expected at least one year",
    );
    refuses(
        &["simulate", "como", "--out", &out, "--regime", "1946:0.5"],
        "error: --regime 1946:0.5: expected",
    );
    refuses(
        &[
            "feed",
            "--data",
            MISSING,
            "--service",
            "rw-cli-errors",
            "--rate",
            "0",
        ],
        "error: --rate 0: expected a positive number of samples per second",
    );
}
