//! Shared by the loaders: cutting rows into episodes and building the [`Dataset`].

use std::path::Path;

use super::{Actions, Dataset, Episode, LoadOptions};
use crate::error::{Error, Result};

/// One episode's rows `start..end` of the flat arrays, with its id if the source had ids.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Run {
    pub start: usize,
    pub end: usize,
    pub label: Option<String>,
}

/// The actions of all rows, before cutting.
pub(crate) enum FlatActions {
    Continuous {
        dim: usize,
        values: Vec<f64>,
    },
    Discrete {
        n_actions: usize,
        values: Vec<usize>,
    },
}

/// All rows of a source, row-major.
pub(crate) struct Flat {
    pub state_dim: usize,
    pub states: Vec<f64>,
    pub actions: FlatActions,
    pub n_features: usize,
    pub features: Vec<f64>,
}

/// Consecutive episodes of `len` rows over `n` rows. A remainder is an error naming the
/// left-over rows (described by `rows(first, last)`), unless `truncate` drops it.
pub(crate) fn fixed_runs(
    path: &Path,
    n: usize,
    len: usize,
    truncate: bool,
    rows: &dyn Fn(usize, usize) -> String,
) -> Result<Vec<Run>> {
    if len == 0 {
        return Err(Error::setting(
            "episode_len",
            len,
            "an episode length L ≥ 1 (episode length 0 holds no step)",
        ));
    }
    let full = n / len;
    let left = n - full * len;
    if left != 0 && !truncate {
        return Err(Error::input(
            path,
            rows(full * len, n - 1),
            format!(
                "{n} steps do not split into episodes of {len}: {left} steps left over after {full} full episodes (expected a multiple of {len}, or enable truncation to drop the tail)"
            ),
        ));
    }
    if full == 0 {
        return Err(Error::input(
            path,
            "",
            format!("{n} steps are fewer than one episode of {len} (expected at least {len})"),
        ));
    }
    Ok((0..full)
        .map(|i| Run {
            start: i * len,
            end: (i + 1) * len,
            label: None,
        })
        .collect())
}

/// Checks that every run has exactly `len` steps (a demanded fixed length).
pub(crate) fn check_run_lengths(
    path: &Path,
    runs: &[Run],
    len: usize,
    rows: &dyn Fn(usize, usize) -> String,
) -> Result<()> {
    if len == 0 {
        return Err(Error::setting(
            "episode_len",
            len,
            "an episode length L ≥ 1 (episode length 0 holds no step)",
        ));
    }
    match runs.iter().find(|r| r.end - r.start != len) {
        Some(r) => Err(Error::input(
            path,
            rows(r.start, r.end - 1),
            format!(
                "episode {} has {} steps (expected the fixed episode length {len}: ragged episodes)",
                r.label.as_deref().unwrap_or("?"),
                r.end - r.start
            ),
        )),
        None => Ok(()),
    }
}

/// The number of discrete actions: `given`, or `max + 1`.
pub(crate) fn n_actions(given: Option<usize>, max: Option<usize>) -> usize {
    given.unwrap_or_else(|| max.map_or(0, |m| m + 1))
}

/// Cuts `flat` into the episodes `runs` and builds the dataset (names from `opts` unless
/// empty, then the given defaults).
pub(crate) fn dataset(
    path: &Path,
    flat: Flat,
    runs: Vec<Run>,
    opts: &LoadOptions,
    state_names: Vec<String>,
    feature_names: Vec<String>,
) -> Result<Dataset> {
    let what = path.display().to_string();
    let (ds, q) = (flat.state_dim, flat.n_features);
    let mut episodes = Vec::with_capacity(runs.len());
    let mut labels = Vec::with_capacity(runs.len());
    for r in &runs {
        let actions = match &flat.actions {
            FlatActions::Continuous { dim, values } => Actions::Continuous {
                dim: *dim,
                values: values[r.start * dim..r.end * dim].to_vec(),
            },
            FlatActions::Discrete { n_actions, values } => Actions::Discrete {
                n_actions: *n_actions,
                values: values[r.start..r.end].to_vec(),
            },
        };
        episodes.push(Episode::new(
            &what,
            ds,
            flat.states[r.start * ds..r.end * ds].to_vec(),
            actions,
            q,
            flat.features[r.start * q..r.end * q].to_vec(),
        )?);
        if let Some(l) = &r.label {
            labels.push(l.clone());
        }
    }
    if labels.len() != episodes.len() {
        labels.clear();
    }
    let pick = |given: &[String], default: Vec<String>| {
        if given.is_empty() {
            default
        } else {
            given.to_vec()
        }
    };
    Dataset::new(
        &what,
        episodes,
        pick(&opts.feature_names, feature_names),
        pick(&opts.state_names, state_names),
        labels,
        opts.gamma,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(a: usize, b: usize) -> String {
        format!("rows {a}–{b}")
    }

    #[test]
    fn fixed_runs_name_the_left_over_rows() {
        let p = Path::new("x.npy");
        let err = fixed_runs(p, 216, 20, false, &rows)
            .unwrap_err()
            .to_string();
        assert!(err.contains("rows 200–215"), "{err}");
        assert!(
            err.contains("16 steps left over after 10 full episodes"),
            "{err}"
        );
        let runs = fixed_runs(p, 216, 20, true, &rows).unwrap();
        assert_eq!(runs.len(), 10);
        assert_eq!(runs[9].end, 200);
        let err = fixed_runs(p, 5, 20, true, &rows).unwrap_err().to_string();
        assert!(err.contains("fewer than one episode"), "{err}");
        assert!(fixed_runs(p, 5, 0, true, &rows).is_err());
    }

    #[test]
    fn run_lengths_must_match_a_demanded_length() {
        let runs = vec![
            Run {
                start: 0,
                end: 3,
                label: Some("a".into()),
            },
            Run {
                start: 3,
                end: 5,
                label: Some("b".into()),
            },
        ];
        let err = check_run_lengths(Path::new("f"), &runs, 3, &rows)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("rows 3–4") && err.contains("episode b has 2 steps"),
            "{err}"
        );
    }
}
