//! The data layer's loaders: round trips, one test per malformed input (asserting the message
//! names the file, the row/line and column, and what was expected), and the reference data.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use regimewatch::data::jacobians::load_jacobians;
use regimewatch::data::npy::{read_array, read_f64, write_f64, write_i64, NpyValues};
use regimewatch::data::{
    self, csv::load_csv, folder::load_folder, ActionKind, ActionSpace, Actions, Columns,
    LoadOptions,
};
use regimewatch::gradient::Jacobians;

// ---------------------------------------------------------------- helpers

/// A fresh, empty temporary folder unique to this process and call.
fn tmp(name: &str) -> PathBuf {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let k = COUNTER.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!(
        "regimewatch-loaders-{}-{k}-{name}",
        std::process::id()
    ));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes a `.npy` file by hand: any descr, order and raw data bytes.
fn raw_npy(path: &Path, descr: &str, fortran: bool, shape: &[usize], data: &[u8]) {
    let shape = match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let py_bool = if fortran { "True" } else { "False" };
    let mut header =
        format!("{{'descr': '{descr}', 'fortran_order': {py_bool}, 'shape': {shape}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut f = fs::File::create(path).unwrap();
    f.write_all(b"\x93NUMPY\x01\x00").unwrap();
    f.write_all(&(header.len() as u16).to_le_bytes()).unwrap();
    f.write_all(header.as_bytes()).unwrap();
    f.write_all(data).unwrap();
}

fn err_text<T: std::fmt::Debug>(r: regimewatch::Result<T>) -> String {
    r.expect_err("expected an error").to_string()
}

/// Asserts that `msg` contains every one of `parts`.
fn assert_has(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "expected {p:?} in the error: {msg}");
    }
}

/// A folder with 6 steps: states (6, 2), integer actions (6,), rewards (6, 2).
fn small_folder(name: &str) -> PathBuf {
    let dir = tmp(name);
    let states: Vec<f64> = (0..12).map(|x| x as f64 * 0.5).collect();
    write_f64(&dir.join("states.npy"), &[6, 2], &states).unwrap();
    write_i64(&dir.join("actions.npy"), &[6], &[0, 1, 2, 0, 0, 1]).unwrap();
    let rewards: Vec<f64> = (0..12).map(|x| -(x as f64)).collect();
    write_f64(&dir.join("rewards.npy"), &[6, 2], &rewards).unwrap();
    dir
}

fn write_text(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    fs::write(&p, text).unwrap();
    p
}

// ---------------------------------------------------------------- .npy files

#[test]
fn npy_f64_round_trips_any_shape() {
    let dir = tmp("npy-roundtrip");
    let p = dir.join("a.npy");
    let data: Vec<f64> = (0..24).map(|x| x as f64 / 7.0 - 1.0).collect();
    write_f64(&p, &[2, 3, 4], &data).unwrap();
    let (shape, back) = read_f64(&p).unwrap();
    assert_eq!(shape, vec![2, 3, 4]);
    assert_eq!(back, data);
    write_f64(&p, &[5], &data[..5]).unwrap();
    assert_eq!(read_f64(&p).unwrap(), (vec![5], data[..5].to_vec()));
    write_f64(&p, &[], &[3.5]).unwrap();
    assert_eq!(read_f64(&p).unwrap(), (vec![], vec![3.5]));
    let err = err_text(write_f64(&p, &[2, 2], &data[..3]));
    assert_has(&err, &["3 values for shape (2, 2)", "expected 4"]);
}

#[test]
fn npy_reads_integer_arrays_exactly() {
    let dir = tmp("npy-int");
    let p = dir.join("a.npy");
    write_i64(&p, &[3], &[0, -2, 1 << 60]).unwrap();
    let a = read_array(&p).unwrap();
    assert!(a.is_integer());
    assert_eq!(a.dtype, "<i8");
    assert_eq!(a.values, NpyValues::Int(vec![0, -2, 1 << 60]));
    // 2^60 has no exact float: refused, not rounded.
    let err = err_text(read_f64(&p));
    assert_has(&err, &["a.npy", "row 2", "does not fit a float exactly"]);
    let err = err_text(a.to_indices(&p));
    assert_has(&err, &["a.npy", "row 1", "value -2 is negative"]);
}

#[test]
fn npy_reads_f4_i4_and_big_endian() {
    let dir = tmp("npy-dtypes");
    let p = dir.join("f4.npy");
    let bytes: Vec<u8> = [1.5f32, -2.25]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    raw_npy(&p, "<f4", false, &[2], &bytes);
    assert_eq!(read_f64(&p).unwrap(), (vec![2], vec![1.5, -2.25]));

    let bytes: Vec<u8> = [1.5f64, 2.0, 3.0, -4.0]
        .iter()
        .flat_map(|x| x.to_be_bytes())
        .collect();
    raw_npy(&p, ">f8", false, &[2, 2], &bytes);
    assert_eq!(
        read_f64(&p).unwrap(),
        (vec![2, 2], vec![1.5, 2.0, 3.0, -4.0])
    );

    let bytes: Vec<u8> = [7i32, -1].iter().flat_map(|x| x.to_be_bytes()).collect();
    raw_npy(&p, ">i4", false, &[2], &bytes);
    assert_eq!(read_array(&p).unwrap().values, NpyValues::Int(vec![7, -1]));

    let bytes: Vec<u8> = [3i32, 4].iter().flat_map(|x| x.to_le_bytes()).collect();
    raw_npy(&p, "<i4", false, &[2], &bytes);
    assert_eq!(read_array(&p).unwrap().values, NpyValues::Int(vec![3, 4]));

    // Fortran order is harmless for 1-d arrays.
    raw_npy(&p, "<i4", true, &[2], &bytes);
    assert_eq!(read_array(&p).unwrap().values, NpyValues::Int(vec![3, 4]));
}

#[test]
fn npy_reads_fortran_order_matrices_in_c_order() {
    let dir = tmp("npy-fortran");
    let p = dir.join("m.npy");
    // The (2, 3) matrix [[1, 2, 3], [4, 5, 6]] stored column by column.
    let bytes: Vec<u8> = [1.0f64, 4.0, 2.0, 5.0, 3.0, 6.0]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    raw_npy(&p, "<f8", true, &[2, 3], &bytes);
    assert_eq!(
        read_f64(&p).unwrap(),
        (vec![2, 3], vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    );
    // The same matrix in C order reads the same.
    let c = dir.join("c.npy");
    write_f64(&c, &[2, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).unwrap();
    assert_eq!(read_array(&c).unwrap(), read_array(&p).unwrap());
    // Integers too, and the element named in an error is the C-order one: (1, 0) holds -2.
    let bytes: Vec<u8> = [0i64, -2, 1, 3]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    raw_npy(&p, "<i8", true, &[2, 2], &bytes);
    let a = read_array(&p).unwrap();
    assert_eq!(a.values, NpyValues::Int(vec![0, 1, -2, 3]));
    assert_has(
        &err_text(a.to_indices(&p)),
        &["m.npy", "row 1, column 0", "value -2 is negative"],
    );
    // A truncated Fortran-ordered file is still refused before anything is read.
    raw_npy(&p, "<f8", true, &[2, 3], &[0u8; 40]);
    assert_has(
        &err_text(read_array(&p)),
        &["m.npy", "40 data bytes (expected 48"],
    );
}

#[test]
fn npy_rejects_pickled_objects() {
    let dir = tmp("npy-object");
    let p = dir.join("o.npy");
    raw_npy(&p, "|O", false, &[2], b"\x80\x02garbage");
    let err = err_text(read_array(&p));
    assert_has(
        &err,
        &[
            "o.npy",
            "dtype",
            "pickled Python objects",
            "expected a numeric dtype",
        ],
    );
}

#[test]
fn npy_rejects_unsupported_dtypes_truncation_and_garbage() {
    let dir = tmp("npy-bad");
    let p = dir.join("c.npy");
    raw_npy(&p, "<c16", false, &[1], &[0u8; 16]);
    assert_has(
        &err_text(read_array(&p)),
        &["c.npy", "unsupported dtype <c16", "expected f4, f8"],
    );

    raw_npy(&p, "<f8", false, &[4], &[0u8; 20]);
    assert_has(
        &err_text(read_array(&p)),
        &[
            "c.npy",
            "data",
            "20 data bytes",
            "expected 32 for shape (4,)",
            "truncated",
        ],
    );
    raw_npy(&p, "<f8", false, &[1], &[0u8; 9]);
    assert_has(&err_text(read_array(&p)), &["9 data bytes", "expected 8"]);

    // a header promising far more than the file holds is refused before allocating
    raw_npy(&p, "<f8", false, &[1 << 40, 1 << 20], &[0u8; 8]);
    assert_has(&err_text(read_array(&p)), &["8 data bytes", "truncated"]);
    raw_npy(&p, "<f8", false, &[usize::MAX, 4], &[0u8; 8]);
    assert_has(&err_text(read_array(&p)), &["shape", "too large"]);

    fs::write(&p, b"this is not numpy").unwrap();
    assert_has(
        &err_text(read_array(&p)),
        &["c.npy", "header", "not a valid .npy file"],
    );

    let err = err_text(read_array(&dir.join("missing.npy")));
    assert_has(&err, &["missing.npy"]);
}

// ---------------------------------------------------------------- the .npy folder layout

#[test]
fn folder_round_trip_with_fixed_length() {
    let dir = small_folder("folder-ok");
    let ds = load_folder(&dir, &LoadOptions::with_gamma(0.5).episode_len(3)).unwrap();
    assert_eq!(ds.len(), 2);
    assert_eq!(ds.state_dim(), 2);
    assert_eq!(ds.n_features(), 2);
    assert_eq!(ds.action_space(), ActionSpace::Discrete { n_actions: 3 });
    assert_eq!(ds.episodes[1].state(0), &[3.0, 3.5]);
    assert_eq!(ds.episodes[1].discrete_action(2), Some(1));
    assert_eq!(ds.episodes[0].features(2), &[-4.0, -5.0]);
    assert_eq!(ds.feature_names, vec!["phi0", "phi1"]);
    assert_eq!(ds.labels, vec!["0", "1"]);
    // ψ = mean over episodes of Σ_t 0.5^t φ_t; feature 0: episode 0 = 0 − 1 − 1 = −2,
    // episode 1 = −6 − 4 − 2.5 = −12.5.
    let psi = ds.feature_expectations();
    assert!((psi[0] - (-2.0 - 12.5) / 2.0).abs() < 1e-12, "{psi:?}");
    // the dispatcher sends folders here too
    assert_eq!(
        data::load(&dir, &LoadOptions::with_gamma(0.5).episode_len(3)).unwrap(),
        ds
    );
}

#[test]
fn folder_accepts_reward_features_name_1d_states_and_n_actions() {
    let dir = tmp("folder-1d");
    write_f64(&dir.join("states.npy"), &[4], &[0.0, 1.0, 2.0, 3.0]).unwrap();
    write_i64(&dir.join("actions.npy"), &[4, 1], &[0, 1, 1, 0]).unwrap();
    write_f64(&dir.join("reward_features.npy"), &[4], &[1.0; 4]).unwrap();
    let mut opts = LoadOptions::with_gamma(1.0).episode_len(2);
    opts.n_actions = Some(5);
    opts.feature_names = vec!["r".into()];
    let ds = load_folder(&dir, &opts).unwrap();
    assert_eq!(ds.state_dim(), 1);
    assert_eq!(ds.action_space(), ActionSpace::Discrete { n_actions: 5 });
    assert_eq!(ds.feature_names, vec!["r"]);
    opts.n_actions = Some(1);
    let err = err_text(load_folder(&dir, &opts));
    assert_has(&err, &["actions.npy", "row 1", "action 1 is outside 0..1"]);
}

#[test]
fn folder_episode_ids_give_contiguous_runs_and_labels() {
    let dir = small_folder("folder-ids");
    write_i64(
        &dir.join("episodes.npy"),
        &[6],
        &[1946, 1946, 1946, 1947, 1947, 3],
    )
    .unwrap();
    let ds = load_folder(&dir, &LoadOptions::with_gamma(0.9)).unwrap();
    assert_eq!(ds.labels, vec!["1946", "1947", "3"]);
    assert_eq!(
        ds.episodes.iter().map(|e| e.len()).collect::<Vec<_>>(),
        vec![3, 2, 1]
    );
    // a demanded fixed length makes uneven runs an error
    let err = err_text(load_folder(
        &dir,
        &LoadOptions::with_gamma(0.9).episode_len(3),
    ));
    assert_has(
        &err,
        &[
            "episodes.npy",
            "rows 3–4",
            "episode 1947 has 2 steps",
            "ragged",
        ],
    );
    // an id that comes back
    write_i64(&dir.join("episodes.npy"), &[6], &[1, 1, 2, 2, 1, 1]).unwrap();
    let err = err_text(load_folder(&dir, &LoadOptions::with_gamma(0.9)));
    assert_has(
        &err,
        &[
            "episodes.npy",
            "row 4",
            "episode id 1 reappears",
            "rows 0–1",
            "contiguous",
        ],
    );
    // ids of the wrong length
    write_i64(&dir.join("episodes.npy"), &[5], &[1, 1, 2, 2, 2]).unwrap();
    let err = err_text(load_folder(&dir, &LoadOptions::with_gamma(0.9)));
    assert_has(&err, &["episodes.npy", "5 rows, but states.npy has 6"]);
    // non-integral float ids
    write_f64(
        &dir.join("episodes.npy"),
        &[6],
        &[0.0, 0.0, 0.5, 1.0, 1.0, 1.0],
    )
    .unwrap();
    let err = err_text(load_folder(&dir, &LoadOptions::with_gamma(0.9)));
    assert_has(
        &err,
        &["episodes.npy", "row 2", "episode id 0.5 is not an integer"],
    );
    // truncate makes no sense with ids
    write_i64(&dir.join("episodes.npy"), &[6], &[0; 6]).unwrap();
    let err = err_text(load_folder(
        &dir,
        &LoadOptions::with_gamma(0.9).truncate(true),
    ));
    assert_has(&err, &["truncate applies to fixed-length episodes only"]);
}

#[test]
fn folder_fixed_length_remainder_is_named_or_truncated() {
    let dir = small_folder("folder-rest");
    let err = err_text(load_folder(
        &dir,
        &LoadOptions::with_gamma(0.9).episode_len(4),
    ));
    assert_has(
        &err,
        &[
            "states.npy",
            "rows 4–5",
            "6 steps do not split into episodes of 4",
            "2 steps left over after 1 full episodes",
        ],
    );
    let ds = load_folder(
        &dir,
        &LoadOptions::with_gamma(0.9).episode_len(4).truncate(true),
    )
    .unwrap();
    assert_eq!(ds.len(), 1);
    assert_eq!(ds.n_steps(), 4);
    let err = err_text(load_folder(&dir, &LoadOptions::with_gamma(0.9)));
    assert_has(&err, &["no episodes.npy and no fixed episode length"]);
    let err = err_text(load_folder(
        &dir,
        &LoadOptions::with_gamma(0.9).episode_len(0),
    ));
    assert_has(&err, &["episode length 0"]);
}

#[test]
fn folder_actions_float_continuous_or_discrete_on_request() {
    let dir = small_folder("folder-float-actions");
    write_f64(
        &dir.join("actions.npy"),
        &[6],
        &[0.0, 1.0, 2.0, 0.0, 0.0, 1.0],
    )
    .unwrap();
    let opts = LoadOptions::with_gamma(0.9).episode_len(3);
    let ds = load_folder(&dir, &opts).unwrap();
    assert_eq!(ds.action_space(), ActionSpace::Continuous { dim: 1 });
    let ds = load_folder(&dir, &opts.clone().actions(ActionKind::Discrete)).unwrap();
    assert_eq!(ds.action_space(), ActionSpace::Discrete { n_actions: 3 });
    assert_eq!(ds.episodes[0].discrete_action(2), Some(2));

    write_f64(
        &dir.join("actions.npy"),
        &[6],
        &[0.0, 1.0, 1.5, 0.0, 0.0, 1.0],
    )
    .unwrap();
    let err = err_text(load_folder(
        &dir,
        &opts.clone().actions(ActionKind::Discrete),
    ));
    assert_has(
        &err,
        &["actions.npy", "row 2", "value 1.5 is not an integer ≥ 0"],
    );
    write_f64(
        &dir.join("actions.npy"),
        &[6],
        &[0.0, -1.0, 1.0, 0.0, 0.0, 1.0],
    )
    .unwrap();
    let err = err_text(load_folder(
        &dir,
        &opts.clone().actions(ActionKind::Discrete),
    ));
    assert_has(
        &err,
        &["actions.npy", "row 1", "value -1 is not an integer ≥ 0"],
    );

    // multi-dimensional continuous actions, and an integer dtype read as continuous
    write_f64(&dir.join("actions.npy"), &[6, 2], &[0.25; 12]).unwrap();
    let ds = load_folder(&dir, &opts).unwrap();
    assert_eq!(ds.episodes[1].continuous_action(0), &[0.25, 0.25]);
    let err = err_text(load_folder(
        &dir,
        &opts.clone().actions(ActionKind::Discrete),
    ));
    assert_has(
        &err,
        &[
            "actions.npy",
            "discrete actions of shape (6, 2)",
            "expected (N,) or (N, 1)",
        ],
    );
    write_i64(&dir.join("actions.npy"), &[6], &[0, 1, 2, 0, 0, 1]).unwrap();
    let ds = load_folder(&dir, &opts.clone().actions(ActionKind::Continuous)).unwrap();
    assert!(matches!(
        ds.episodes[0].actions(),
        Actions::Continuous { dim: 1, .. }
    ));
}

#[test]
fn folder_rejects_missing_mismatched_nonfinite_and_misshapen_arrays() {
    let opts = LoadOptions::with_gamma(0.9).episode_len(3);

    let dir = small_folder("folder-missing");
    fs::remove_file(dir.join("actions.npy")).unwrap();
    assert_has(
        &err_text(load_folder(&dir, &opts)),
        &["actions.npy", "file not found", "expected states.npy"],
    );

    let dir = small_folder("folder-no-rewards");
    fs::remove_file(dir.join("rewards.npy")).unwrap();
    assert_has(
        &err_text(load_folder(&dir, &opts)),
        &["no reward_features.npy or rewards.npy"],
    );

    let dir = small_folder("folder-both-rewards");
    write_f64(&dir.join("reward_features.npy"), &[6], &[0.0; 6]).unwrap();
    assert_has(
        &err_text(load_folder(&dir, &opts)),
        &["both reward_features.npy and rewards.npy"],
    );

    let dir = small_folder("folder-rows");
    write_f64(&dir.join("rewards.npy"), &[5, 2], &[0.0; 10]).unwrap();
    assert_has(
        &err_text(load_folder(&dir, &opts)),
        &[
            "rewards.npy",
            "5 rows, but states.npy has 6",
            "one row per step",
        ],
    );

    let dir = small_folder("folder-nan");
    let mut s = vec![0.0; 12];
    s[3] = f64::NAN;
    write_f64(&dir.join("states.npy"), &[6, 2], &s).unwrap();
    assert_has(
        &err_text(load_folder(&dir, &opts)),
        &["states.npy", "row 1, column 1", "value NaN is not finite"],
    );

    let dir = small_folder("folder-inf");
    let mut r = vec![0.0; 12];
    r[11] = f64::INFINITY;
    write_f64(&dir.join("rewards.npy"), &[6, 2], &r).unwrap();
    assert_has(
        &err_text(load_folder(&dir, &opts)),
        &["rewards.npy", "row 5, column 1", "value inf is not finite"],
    );

    let dir = small_folder("folder-3d");
    write_f64(&dir.join("states.npy"), &[6, 1, 2], &[0.0; 12]).unwrap();
    assert_has(
        &err_text(load_folder(&dir, &opts)),
        &["states.npy", "shape (6, 1, 2)", "expected (N,) or (N, k)"],
    );

    let dir = small_folder("folder-empty");
    write_f64(&dir.join("states.npy"), &[0, 2], &[]).unwrap();
    assert_has(
        &err_text(load_folder(&dir, &opts)),
        &["states.npy", "empty array of shape (0, 2)"],
    );
}

// ---------------------------------------------------------------- CSV

const CSV_OK: &str = "\
episode,t,s_x,s_y,action,phi_a,phi_b,note
e1,0,0.5,1,0,-1,0,first
e1,1,0.25,2,2,-1,0.5,x
e1,2,0,3,1,0,1,x
e2,0,1,4,0,-1,0,x
e2,5,1.5,5,0,-1,0.25,x
";

#[test]
fn csv_round_trip_with_episode_and_time_columns() {
    let dir = tmp("csv-ok");
    let p = write_text(&dir, "d.csv", CSV_OK);
    let ds = load_csv(&p, &LoadOptions::with_gamma(0.5)).unwrap();
    assert_eq!(ds.labels, vec!["e1", "e2"]);
    assert_eq!(ds.state_names, vec!["s_x", "s_y"]);
    assert_eq!(ds.feature_names, vec!["phi_a", "phi_b"]);
    assert_eq!(ds.action_space(), ActionSpace::Discrete { n_actions: 3 });
    assert_eq!(ds.episodes[0].len(), 3);
    assert_eq!(ds.episodes[1].len(), 2);
    assert_eq!(ds.episodes[0].state(1), &[0.25, 2.0]);
    assert_eq!(ds.episodes[0].discrete_action(1), Some(2));
    assert_eq!(ds.episodes[1].features(1), &[-1.0, 0.25]);
    // ψ_b = ((0 + 0.5·0.5 + 0.25·1) + (0 + 0.5·0.25)) / 2
    let psi = ds.feature_expectations();
    assert!((psi[1] - (0.5 + 0.125) / 2.0).abs() < 1e-15, "{psi:?}");
    assert_eq!(data::load(&p, &LoadOptions::with_gamma(0.5)).unwrap(), ds);
    // explicit names pick the order
    let mut opts = LoadOptions::with_gamma(0.5);
    opts.csv.states = Columns::names(["s_y", "s_x"]);
    let ds2 = load_csv(&p, &opts).unwrap();
    assert_eq!(ds2.episodes[0].state(1), &[2.0, 0.25]);
    // a demanded length makes the uneven episodes an error
    let err = err_text(load_csv(&p, &LoadOptions::with_gamma(0.5).episode_len(3)));
    assert_has(
        &err,
        &[
            "d.csv",
            "lines 5–6",
            "episode e2 has 2 steps",
            "fixed episode length 3",
        ],
    );
}

#[test]
fn csv_accepts_bom_crlf_quotes_and_blank_lines_and_counts_real_lines() {
    let dir = tmp("csv-dialect");
    let text =
        "\u{feff}episode,s_x,action,phi_a\r\n\"a\",1,0,\" 2 \"\r\n\r\na,2,1,3\r\na,x,1,3\r\n";
    let p = write_text(&dir, "d.csv", text);
    let err = err_text(load_csv(&p, &LoadOptions::default()));
    // the blank line 3 still counts: the bad row is line 5 of the file
    assert_has(
        &err,
        &["d.csv", "line 5, column `s_x`", "`x` is not a number"],
    );
    let bad = b"episode,s_x,action,phi_a\n\na,1,0,2\na,\xff,0,2\n".to_vec();
    let p = dir.join("utf8.csv");
    fs::write(&p, &bad).unwrap();
    let err = err_text(load_csv(&p, &LoadOptions::default()));
    assert_has(&err, &["utf8.csv", "line 4", "invalid UTF-8"]);
    let p = write_text(&dir, "ok.csv", &text.replace("a,x,1,3", "a,3,1,3"));
    let ds = load_csv(&p, &LoadOptions::default()).unwrap();
    assert_eq!(ds.labels, vec!["a"]);
    assert_eq!(ds.episodes[0].all_features(), &[2.0, 3.0, 3.0]);
}

#[test]
fn csv_fixed_length_without_episode_column() {
    let dir = tmp("csv-fixed");
    let text = "s_0,a_0,a_1,phi_0\n1,0.5,0.5,1\n2,0.5,1,1\n3,1,1,1\n4,1,2,1\n5,1,1,1\n";
    let p = write_text(&dir, "f.csv", text);
    let mut opts = LoadOptions::with_gamma(1.0).episode_len(2);
    opts.csv.actions = Columns::prefix("a_");
    let err = err_text(load_csv(&p, &opts));
    assert_has(
        &err,
        &[
            "f.csv",
            "lines 6–6",
            "1 steps left over after 2 full episodes",
        ],
    );
    let ds = load_csv(&p, &opts.clone().truncate(true)).unwrap();
    assert_eq!(ds.len(), 2);
    assert_eq!(ds.action_space(), ActionSpace::Continuous { dim: 2 });
    assert_eq!(ds.episodes[1].continuous_action(1), &[1.0, 2.0]);
    opts.episode_len = None;
    let err = err_text(load_csv(&p, &opts));
    assert_has(
        &err,
        &[
            "f.csv",
            "line 1",
            "no episode column and no fixed episode length",
            "columns: s_0, a_0, a_1, phi_0",
        ],
    );
}

#[test]
fn csv_missing_columns_list_the_available_ones() {
    let dir = tmp("csv-missing");
    let p = write_text(&dir, "d.csv", CSV_OK);
    let available = "available columns: episode, t, s_x, s_y, action, phi_a, phi_b, note";
    let mut opts = LoadOptions::with_gamma(0.9);
    opts.csv.features = Columns::names(["phi_a", "phi_z"]);
    assert_has(
        &err_text(load_csv(&p, &opts)),
        &["d.csv", "line 1", "no feature column `phi_z`", available],
    );
    let mut opts = LoadOptions::with_gamma(0.9);
    opts.csv.states = Columns::prefix("state_");
    assert_has(
        &err_text(load_csv(&p, &opts)),
        &["no state column starts with `state_`", available],
    );
    let mut opts = LoadOptions::with_gamma(0.9);
    opts.csv.episode = Some("run".into());
    assert_has(
        &err_text(load_csv(&p, &opts)),
        &["no episode column `run`", available],
    );
    let mut opts = LoadOptions::with_gamma(0.9);
    opts.csv.time = Some("step".into());
    assert_has(
        &err_text(load_csv(&p, &opts)),
        &["no time-step column `step`"],
    );
    let mut opts = LoadOptions::with_gamma(0.9);
    opts.csv.states = Columns::names(["s_x", "phi_a"]);
    assert_has(
        &err_text(load_csv(&p, &opts)),
        &["column `phi_a` is chosen both as state and as feature column"],
    );
    let p = write_text(&dir, "dup.csv", "episode,s_x,s_x,action,phi_a\n0,1,1,0,1\n");
    assert_has(
        &err_text(load_csv(&p, &LoadOptions::default())),
        &["dup.csv", "line 1", "column `s_x` appears twice"],
    );
}

#[test]
fn csv_wrong_field_count_names_the_line() {
    let dir = tmp("csv-width");
    let text = CSV_OK.replace("e1,1,0.25,2,2,-1,0.5,x", "e1,1,0.25,2,2,-1,0.5");
    let p = write_text(&dir, "w.csv", &text);
    assert_has(
        &err_text(load_csv(&p, &LoadOptions::default())),
        &["w.csv", "line 3", "7 fields (expected 8, as in the header)"],
    );
}

#[test]
fn csv_non_numeric_and_non_finite_values_name_line_and_column() {
    let dir = tmp("csv-values");
    let opts = LoadOptions::default();
    let p = write_text(&dir, "n.csv", &CSV_OK.replace("e1,2,0,3,", "e1,2,abc,3,"));
    assert_has(
        &err_text(load_csv(&p, &opts)),
        &["n.csv", "line 4, column `s_x`", "`abc` is not a number"],
    );
    let p = write_text(
        &dir,
        "e.csv",
        &CSV_OK.replace("e2,0,1,4,0,-1,0,x", "e2,0,1,4,0,,0,x"),
    );
    assert_has(
        &err_text(load_csv(&p, &opts)),
        &[
            "e.csv",
            "line 5, column `phi_a`",
            "empty field (expected a number)",
        ],
    );
    let p = write_text(&dir, "nan.csv", &CSV_OK.replace("e2,5,1.5,5", "e2,5,NaN,5"));
    assert_has(
        &err_text(load_csv(&p, &opts)),
        &[
            "nan.csv",
            "line 6, column `s_x`",
            "value `NaN` is not finite",
        ],
    );
    let p = write_text(
        &dir,
        "inf.csv",
        &CSV_OK.replace("e1,0,0.5,1,0,-1,0,", "e1,0,0.5,1,0,-inf,0,"),
    );
    assert_has(
        &err_text(load_csv(&p, &opts)),
        &[
            "inf.csv",
            "line 2, column `phi_a`",
            "value `-inf` is not finite",
        ],
    );
    let p = write_text(&dir, "t.csv", &CSV_OK.replace("e1,2,0,3", "e1,x,0,3"));
    assert_has(
        &err_text(load_csv(&p, &opts)),
        &["t.csv", "line 4, column `t`", "`x` is not a number"],
    );
}

#[test]
fn csv_empty_file_and_header_only() {
    let dir = tmp("csv-empty");
    let p = write_text(&dir, "empty.csv", "");
    assert_has(
        &err_text(load_csv(&p, &LoadOptions::default())),
        &["empty.csv", "empty file", "expected a header line"],
    );
    let p = write_text(&dir, "header.csv", "episode,s_x,action,phi_a\n");
    assert_has(
        &err_text(load_csv(&p, &LoadOptions::default())),
        &["header.csv", "no data rows after the header"],
    );
}

#[test]
fn csv_discrete_actions_must_be_integers() {
    let dir = tmp("csv-discrete");
    let text = CSV_OK.replace("e1,2,0,3,1,", "e1,2,0,3,1.5,");
    let p = write_text(&dir, "a.csv", &text);
    // auto: a non-integer literal makes the column continuous
    let ds = load_csv(&p, &LoadOptions::default()).unwrap();
    assert_eq!(ds.action_space(), ActionSpace::Continuous { dim: 1 });
    let err = err_text(load_csv(
        &p,
        &LoadOptions::default().actions(ActionKind::Discrete),
    ));
    assert_has(
        &err,
        &[
            "a.csv",
            "line 4, column `action`",
            "`1.5` is not an integer ≥ 0",
            "discrete action index",
        ],
    );
    // integral floats are fine when discrete is asked for
    let p = write_text(
        &dir,
        "b.csv",
        &CSV_OK.replace("e1,2,0,3,1,", "e1,2,0,3,1.0,"),
    );
    let ds = load_csv(&p, &LoadOptions::default().actions(ActionKind::Discrete)).unwrap();
    assert_eq!(ds.episodes[0].discrete_action(2), Some(1));
    // a negative integer under auto is discrete and wrong
    let p = write_text(
        &dir,
        "c.csv",
        &CSV_OK.replace("e2,5,1.5,5,0,", "e2,5,1.5,5,-1,"),
    );
    let err = err_text(load_csv(&p, &LoadOptions::default()));
    assert_has(
        &err,
        &[
            "c.csv",
            "line 6, column `action`",
            "`-1` is not an integer ≥ 0",
        ],
    );
    // n_actions below an index
    let opts = LoadOptions::default().n_actions(2);
    let p = write_text(&dir, "d.csv", CSV_OK);
    let err = err_text(load_csv(&p, &opts));
    assert_has(
        &err,
        &[
            "d.csv",
            "line 3, column `action`",
            "action 2 is outside 0..2",
        ],
    );
    // discrete needs one column
    let mut opts = LoadOptions::default().actions(ActionKind::Discrete);
    opts.csv.actions = Columns::names(["action", "note"]);
    let err = err_text(load_csv(&p, &opts));
    assert_has(&err, &["exactly one action column, found 2"]);
}

#[test]
fn csv_time_must_increase_and_episodes_be_contiguous() {
    let dir = tmp("csv-order");
    let p = write_text(&dir, "t.csv", &CSV_OK.replace("e1,2,0,3", "e1,1,0,3"));
    assert_has(
        &err_text(load_csv(&p, &LoadOptions::default())),
        &[
            "t.csv",
            "line 4, column `t`",
            "time step 1 does not increase",
            "previous step 1 on line 3",
        ],
    );
    let p = write_text(&dir, "e.csv", &format!("{CSV_OK}e1,9,0,0,0,0,0,x\n"));
    assert_has(
        &err_text(load_csv(&p, &LoadOptions::default())),
        &[
            "e.csv",
            "line 7, column `episode`",
            "episode `e1` reappears",
            "lines 2–4",
            "contiguous",
        ],
    );
    let p = write_text(&dir, "id.csv", &CSV_OK.replace("e2,0,1,4", ",0,1,4"));
    assert_has(
        &err_text(load_csv(&p, &LoadOptions::default())),
        &["id.csv", "line 5", "empty episode id"],
    );
    let p = write_text(&dir, "d.csv", CSV_OK);
    let err = err_text(load_csv(&p, &LoadOptions::default().truncate(true)));
    assert_has(&err, &["truncate applies to fixed-length episodes only"]);
}

#[test]
fn load_dispatches_by_path_kind() {
    let dir = tmp("dispatch");
    assert_has(
        &err_text(data::load(&dir.join("nope"), &LoadOptions::default())),
        &["nope", "no such file or folder"],
    );
    write_f64(&dir.join("x.npy"), &[1], &[0.0]).unwrap();
    assert_has(
        &err_text(data::load(&dir.join("x.npy"), &LoadOptions::default())),
        &["x.npy", "not a dataset"],
    );
    let p = write_text(&dir, "x.txt", "a");
    assert_has(
        &err_text(data::load(&p, &LoadOptions::default())),
        &["x.txt", "unknown data format"],
    );
    let p = write_text(&dir, "X.CSV", CSV_OK);
    assert_eq!(data::load(&p, &LoadOptions::default()).unwrap().len(), 2);
}

// ---------------------------------------------------------------- Jacobians

#[test]
fn jacobians_round_trip_and_shape_errors() {
    let dir = tmp("jac");
    let p = dir.join("j.npy");
    let data: Vec<f64> = (0..24).map(|x| x as f64).collect();
    write_f64(&p, &[2, 4, 3], &data).unwrap();
    let j = load_jacobians(&p).unwrap();
    assert_eq!((j.n_episodes(), j.n_params(), j.n_features()), (2, 4, 3));
    assert_eq!(j.episode(1)[0], 12.0);
    assert_eq!(j.param_indices(), &[0, 1, 2, 3]);
    write_f64(&p, &[4, 3], &data[..12]).unwrap();
    assert_has(
        &err_text(load_jacobians(&p)),
        &["j.npy", "shape (4, 3)", "expected 3 dimensions"],
    );
    let mut bad = data.clone();
    bad[13] = f64::NAN;
    write_f64(&p, &[2, 4, 3], &bad).unwrap();
    assert_has(
        &err_text(load_jacobians(&p)),
        &["j.npy", "episode 1, parameter 0, feature 1", "not finite"],
    );
}

#[test]
fn filter_drops_parameters_with_zero_mean_and_std_for_every_feature() {
    // n = 3 episodes, d = 5 parameters, q = 2 features.
    // u0: informative; u1: exactly 0; u2: mean 0 but std > 0 (kept); u3: ±1e-9 (dropped);
    // u4: zero on feature 0 only (kept).
    let (n, d, q) = (3, 5, 2);
    let mut data = vec![0.0; n * d * q];
    let at = |i: usize, u: usize, v: usize| (i * d + u) * q + v;
    for i in 0..n {
        data[at(i, 0, 0)] = 1.0 + i as f64;
        data[at(i, 0, 1)] = -2.0;
        data[at(i, 2, 1)] = [-1.0, 0.0, 1.0][i];
        data[at(i, 3, 0)] = [1e-9, -1e-9, 0.0][i];
        data[at(i, 4, 1)] = 0.5;
    }
    let j = Jacobians::new("test", n, d, q, data.clone()).unwrap();
    let (f, dropped) = j.filter_zero_params(1e-8).unwrap();
    assert_eq!(dropped, vec![1, 3]);
    assert_eq!(f.param_indices(), &[0, 2, 4]);
    assert_eq!(f.n_params(), 3);
    assert_eq!(f.episode(2), &[3.0, -2.0, 0.0, 1.0, 0.0, 0.5]);
    // filtering again keeps the original indices
    let (g, dropped) = f.filter_zero_params(0.6).unwrap();
    assert_eq!(dropped, vec![4]);
    assert_eq!(g.param_indices(), &[0, 2]);
    // everything zero is an error, not an empty problem
    let z = Jacobians::new("test", 2, 2, 1, vec![0.0; 4]).unwrap();
    let err = err_text(z.filter_zero_params(1e-8));
    assert_has(&err, &["every one of the 2 policy parameters"]);
}

// ---------------------------------------------------------------- reference data

fn reference(sub: &str) -> Option<PathBuf> {
    regimewatch::testkit::reference_or_skip(sub).map(|root| root.join(sub))
}

fn published(dir: &Path) -> serde_json::Value {
    let text = fs::read_to_string(dir.join("published_results.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn published_fe(json: &serde_json::Value, agent: &str) -> Vec<f64> {
    json["feature_expectations"]["values"][agent]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn assert_close(got: &[f64], want: &[f64], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g - w).abs() <= tol * w.abs().max(1.0),
            "{what}: got {got:?}, want {want:?}"
        );
    }
}

#[test]
fn reference_highway_drivers_load_with_published_counts_and_feature_expectations() {
    let Some(dir) = reference("highway") else {
        return;
    };
    let json = published(&dir);
    // agent, episodes, NOP, LEFT, RIGHT (reference README)
    let table = [
        ("Alice", 52, 20675, 47, 78),
        ("Bob", 50, 19857, 57, 86),
        ("Carol", 50, 19984, 15, 1),
        ("Chuck", 43, 16998, 99, 103),
        ("Craig", 50, 19932, 0, 68),
        ("Dan", 50, 19900, 28, 72),
        ("Erin", 50, 19967, 30, 3),
        ("Eve", 50, 19893, 34, 73),
        ("Grace", 50, 19871, 48, 81),
        ("Judy", 50, 19947, 0, 53),
    ];
    for (agent, episodes, nop, left, right) in table {
        let mut opts = LoadOptions::with_gamma(0.9999).episode_len(400);
        opts.n_actions = Some(3);
        opts.feature_names = vec![
            "r_freeright".into(),
            "r_lanechange".into(),
            "r_distancefront".into(),
        ];
        let ds = data::load(&dir.join(agent), &opts).unwrap();
        assert_eq!(ds.len(), episodes, "{agent}");
        assert!(ds.episodes.iter().all(|e| e.len() == 400), "{agent}");
        assert_eq!(ds.state_dim(), 25, "{agent}");
        assert_eq!(ds.action_space(), ActionSpace::Discrete { n_actions: 3 });
        let mut counts = [0usize; 3];
        for e in &ds.episodes {
            for t in 0..e.len() {
                counts[e.discrete_action(t).unwrap()] += 1;
            }
        }
        assert_eq!(counts, [nop, left, right], "{agent}");
        let fe = ds.feature_expectations();
        assert_close(&fe, &published_fe(&json, agent), 1e-9, agent);
        if agent == "Bob" {
            // as printed: [−21.21878, −87.18844, −7.49446]
            let printed = [-21.21878, -87.18844, -7.49446];
            for (g, p) in fe.iter().zip(printed) {
                assert!((g - p).abs() < 5e-6, "Bob {fe:?}");
            }
        }
    }
}

#[test]
fn reference_highway_jacobians_load_and_refilter_as_the_authors() {
    let Some(dir) = reference("highway") else {
        return;
    };
    let bob = load_jacobians(&dir.join("Bob/jacobians.npy")).unwrap();
    assert_eq!(
        (bob.n_episodes(), bob.n_params(), bob.n_features()),
        (50, 210, 3)
    );
    // The authors' clustering script re-runs the filter (np.isclose, atol 1e-8): nothing more
    // for Bob, one more row for Eve and for Judy.
    let (f, dropped) = bob.filter_zero_params(1e-8).unwrap();
    assert!(dropped.is_empty(), "{dropped:?}");
    assert_eq!(f.n_params(), 210);
    for (agent, before) in [("Eve", 208), ("Judy", 190)] {
        let j = load_jacobians(&dir.join(agent).join("jacobians.npy")).unwrap();
        assert_eq!(j.n_params(), before, "{agent}");
        let (f, dropped) = j.filter_zero_params(1e-8).unwrap();
        assert_eq!(dropped.len(), 1, "{agent}: {dropped:?}");
        assert_eq!(f.n_params(), before - 1, "{agent}");
    }
}

#[test]
fn reference_twitter_csvs_cut_into_20_step_trajectories() {
    let Some(dir) = reference("twitter") else {
        return;
    };
    let json = published(&dir);
    // agent, rows, 20-step trajectories (reference README)
    let table = [
        ("Bob", 216, 10),
        ("Carol", 282, 14),
        ("Chuck", 850, 42),
        ("Craig", 386, 19),
        ("Dan", 342, 17),
        ("Erin", 780, 39),
        ("Frank", 351, 17),
        ("Grace", 428, 21),
        ("Heidi", 563, 28),
        ("Ivan", 327, 16),
        ("Mallory", 678, 33),
        ("Mike", 133, 6),
        ("Niaj", 181, 9),
        ("Olivia", 497, 24),
    ];
    for (agent, rows, trajectories) in table {
        let path = dir.join(format!("{agent}.csv"));
        let mut opts = LoadOptions::with_gamma(0.99).episode_len(20);
        opts.csv.time = Some("step".into());
        match data::load(&path, &opts) {
            Ok(ds) => assert_eq!(rows % 20, 0, "{agent}: {} episodes", ds.len()),
            Err(e) => assert_has(
                &e.to_string(),
                &[
                    &format!("{rows} steps do not split into episodes of 20"),
                    &format!("{} steps left over", rows % 20),
                ],
            ),
        }
        let ds = data::load(&path, &opts.truncate(true)).unwrap();
        assert_eq!(ds.len(), trajectories, "{agent}");
        assert_eq!(
            ds.state_names,
            vec!["s_dtime", "s_popularity", "s_n_retweets"]
        );
        assert_eq!(
            ds.feature_names,
            vec!["phi_dtime", "phi_popularity", "phi_n_retweets"]
        );
        assert_eq!(
            ds.action_space(),
            ActionSpace::Discrete { n_actions: 2 },
            "{agent}"
        );
        let fe = ds.feature_expectations();
        assert_close(&fe, &published_fe(&json, agent), 1e-9, agent);
        if agent == "Bob" {
            let printed = [-1.80589, 0.42481, 0.39729];
            for (g, p) in fe.iter().zip(printed) {
                assert!((g - p).abs() < 5e-6, "Bob {fe:?}");
            }
        }
    }
}
