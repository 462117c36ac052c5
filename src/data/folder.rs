//! The authors' `.npy` folder layout.
//!
//! ```text
//! DIR/states.npy                      (N, ds) or (N,) for ds = 1, numeric
//! DIR/actions.npy                     (N,) or (N, da); integer dtype = discrete
//! DIR/reward_features.npy | rewards.npy  (N, q) or (N,) for q = 1
//! DIR/episodes.npy  (optional)        (N,) integer episode ids, in contiguous runs
//! ```
//!
//! Without `episodes.npy` the rows are cut into consecutive episodes of the fixed length
//! [`LoadOptions::episode_len`].

use std::path::{Path, PathBuf};

use super::assemble::{self, Flat, FlatActions, Run};
use super::npy::{self, element_location, shape_text, NpyArray, NpyValues};
use super::{ActionKind, Dataset, LoadOptions};
use crate::error::{Error, Result};

const LAYOUT: &str =
    "expected states.npy, actions.npy and reward_features.npy (or rewards.npy), optionally episodes.npy";

/// Loads a dataset from a folder in the `.npy` layout. Options out of range
/// ([`LoadOptions::validate`]) are an [`crate::Error::Setting`], found before any file is read.
pub fn load_folder(dir: &Path, opts: &LoadOptions) -> Result<Dataset> {
    opts.validate()?;
    let states_path = dir.join("states.npy");
    let actions_path = dir.join("actions.npy");
    let features_path = feature_file(dir)?;
    let (n, ds, states) = matrix(&require(&states_path)?, "states")?;
    let (na, da, actions) = table(&require(&actions_path)?)?;
    let (nf, q, features) = matrix(&features_path, "reward features")?;
    for (p, rows) in [(&actions_path, na), (&features_path, nf)] {
        if rows != n {
            return Err(Error::input(
                p,
                "",
                format!("{rows} rows, but states.npy has {n} (expected one row per step)"),
            ));
        }
    }
    let actions = flat_actions(&actions_path, actions, da, opts)?;
    let episodes_path = dir.join("episodes.npy");
    let row_range = |a: usize, b: usize| format!("rows {a}–{b}");
    let runs = if episodes_path.is_file() {
        if opts.truncate {
            return Err(Error::Invalid(
                "truncate applies to fixed-length episodes only, but episodes.npy gives episode ids"
                    .to_string(),
            ));
        }
        let runs = id_runs(&episodes_path, n)?;
        if let Some(len) = opts.episode_len {
            assemble::check_run_lengths(&episodes_path, &runs, len, &row_range)?;
        }
        runs
    } else {
        let len = opts.episode_len.ok_or_else(|| {
            Error::input(
                dir,
                "",
                "no episodes.npy and no fixed episode length (expected one of them to cut the rows into episodes)",
            )
        })?;
        assemble::fixed_runs(&states_path, n, len, opts.truncate, &row_range)?
    };
    let flat = Flat {
        state_dim: ds,
        states,
        actions,
        n_features: q,
        features,
    };
    assemble::dataset(dir, flat, runs, opts, Vec::new(), Vec::new())
}

fn require(path: &Path) -> Result<PathBuf> {
    if path.is_file() {
        Ok(path.to_path_buf())
    } else {
        Err(Error::input(path, "", format!("file not found ({LAYOUT})")))
    }
}

fn feature_file(dir: &Path) -> Result<PathBuf> {
    let a = dir.join("reward_features.npy");
    let b = dir.join("rewards.npy");
    match (a.is_file(), b.is_file()) {
        (true, false) => Ok(a),
        (false, true) => Ok(b),
        (true, true) => Err(Error::input(
            dir,
            "",
            "both reward_features.npy and rewards.npy are present (expected exactly one)",
        )),
        (false, false) => Err(Error::input(
            dir,
            "",
            format!("no reward_features.npy or rewards.npy ({LAYOUT})"),
        )),
    }
}

/// An array of shape (N,) or (N, k) with N, k ≥ 1: `(N, k, array)`.
fn table(path: &Path) -> Result<(usize, usize, NpyArray)> {
    let a = npy::read_array(path)?;
    let (n, k) = match a.shape[..] {
        [n] => (n, 1),
        [n, k] => (n, k),
        _ => {
            return Err(Error::input(
                path,
                "shape",
                format!("shape {} (expected (N,) or (N, k))", shape_text(&a.shape)),
            ))
        }
    };
    if n == 0 || k == 0 {
        return Err(Error::input(
            path,
            "shape",
            format!(
                "empty array of shape {} (expected at least one step and one column)",
                shape_text(&a.shape)
            ),
        ));
    }
    Ok((n, k, a))
}

/// A finite numeric table as `f64`: `(N, k, values)`.
fn matrix(path: &Path, what: &str) -> Result<(usize, usize, Vec<f64>)> {
    let (n, k, a) = table(path)?;
    let shape = a.shape.clone();
    let v = a.into_f64(path)?;
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(Error::input(
            path,
            element_location(&shape, i),
            format!(
                "{what} value {} is not finite (expected a finite number)",
                v[i]
            ),
        ));
    }
    Ok((n, k, v))
}

fn flat_actions(path: &Path, a: NpyArray, da: usize, opts: &LoadOptions) -> Result<FlatActions> {
    let discrete = match opts.actions {
        ActionKind::Discrete => true,
        ActionKind::Continuous => false,
        ActionKind::Auto => a.is_integer(),
    };
    if !discrete {
        let shape = a.shape.clone();
        let values = a.into_f64(path)?;
        if let Some(i) = values.iter().position(|x| !x.is_finite()) {
            return Err(Error::input(
                path,
                element_location(&shape, i),
                format!(
                    "action value {} is not finite (expected a finite number)",
                    values[i]
                ),
            ));
        }
        return Ok(FlatActions::Continuous { dim: da, values });
    }
    if da != 1 {
        return Err(Error::input(
            path,
            "shape",
            format!(
                "discrete actions of shape {} (expected (N,) or (N, 1): one index per step)",
                shape_text(&a.shape)
            ),
        ));
    }
    let values = a.to_indices(path)?;
    let max = values.iter().copied().max();
    let n_actions = assemble::n_actions(opts.n_actions, max);
    if let Some(i) = values.iter().position(|&x| x >= n_actions) {
        return Err(Error::input(
            path,
            format!("row {i}"),
            format!(
                "action {} is outside 0..{n_actions} (expected {n_actions} discrete actions)",
                values[i]
            ),
        ));
    }
    Ok(FlatActions::Discrete { n_actions, values })
}

/// Episode runs from `episodes.npy`: one integer id per row, each id in one contiguous run.
fn id_runs(path: &Path, n: usize) -> Result<Vec<Run>> {
    let (ne, k, a) = table(path)?;
    if k != 1 {
        return Err(Error::input(
            path,
            "shape",
            format!(
                "shape {} (expected (N,): one episode id per step)",
                shape_text(&a.shape)
            ),
        ));
    }
    if ne != n {
        return Err(Error::input(
            path,
            "",
            format!("{ne} rows, but states.npy has {n} (expected one episode id per step)"),
        ));
    }
    let ids: Vec<i64> = match &a.values {
        NpyValues::Int(v) => v.clone(),
        NpyValues::Float(v) => v
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                if x.is_finite() && x.fract() == 0.0 && x.abs() <= (1u64 << 53) as f64 {
                    Ok(x as i64)
                } else {
                    Err(Error::input(
                        path,
                        format!("row {i}"),
                        format!("episode id {x} is not an integer (expected integer ids)"),
                    ))
                }
            })
            .collect::<Result<_>>()?,
    };
    let mut runs: Vec<Run> = Vec::new();
    let mut seen = std::collections::HashMap::new();
    let mut start = 0;
    for i in 1..=n {
        if i < n && ids[i] == ids[start] {
            continue;
        }
        if let Some(&(a, b)) = seen.get(&ids[start]) {
            return Err(Error::input(
                path,
                format!("row {start}"),
                format!(
                    "episode id {} reappears after its run ended (rows {a}–{b}); expected each episode's rows to be contiguous",
                    ids[start]
                ),
            ));
        }
        seen.insert(ids[start], (start, i - 1));
        runs.push(Run {
            start,
            end: i,
            label: Some(ids[start].to_string()),
        });
        start = i;
    }
    Ok(runs)
}
