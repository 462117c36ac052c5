//! Data layer: episodes and datasets.
//!
//! An **episode** is a sequence of steps; step `t` has a state s_t ∈ R^ds, an action (a
//! continuous a_t ∈ R^da or a discrete index) and reward features φ(s_t, a_t) ∈ R^q. A
//! **dataset** is a list of episodes with the same dimensions, the feature names and the
//! discount γ. Everything is stored row-major in flat `Vec<f64>` so that the hot loops of the
//! policy and gradient layers read contiguous memory.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

mod assemble;
pub mod csv;
pub mod folder;
pub mod jacobians;
pub mod npy;
mod options;

pub use options::{ActionKind, Columns, CsvColumns, LoadOptions};

/// Loads a dataset from `path`: a folder in the `.npy` layout ([`folder::load_folder`]) or a
/// `.csv` file ([`csv::load_csv`]). See `docs/formats.md`.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Dataset> {
    opts.validate()?;
    if path.is_dir() {
        return folder::load_folder(path, opts);
    }
    if !path.exists() {
        return Err(Error::input(
            path,
            "",
            "no such file or folder (expected a folder in the .npy layout or a .csv file)",
        ));
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("csv") => csv::load_csv(path, opts),
        Some("npy") => Err(Error::input(
            path,
            "",
            "a single .npy file is not a dataset (expected the folder holding states.npy, actions.npy and rewards.npy; precomputed Jacobians are loaded separately)",
        )),
        _ => Err(Error::input(
            path,
            "",
            "unknown data format (expected a folder in the .npy layout or a file ending in .csv)",
        )),
    }
}

/// The actions of an episode, one per step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Actions {
    /// Continuous actions, `values` row-major with `dim` entries per step.
    Continuous { dim: usize, values: Vec<f64> },
    /// Discrete actions, an index in `0..n_actions` per step.
    Discrete {
        n_actions: usize,
        values: Vec<usize>,
    },
}

impl Actions {
    /// Number of steps these actions cover.
    pub fn len(&self) -> usize {
        match self {
            Actions::Continuous { dim, values } => {
                if *dim == 0 {
                    0
                } else {
                    values.len() / dim
                }
            }
            Actions::Discrete { values, .. } => values.len(),
        }
    }

    /// True when there are no steps.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The action space these actions live in.
    pub fn space(&self) -> ActionSpace {
        match self {
            Actions::Continuous { dim, .. } => ActionSpace::Continuous { dim: *dim },
            Actions::Discrete { n_actions, .. } => ActionSpace::Discrete {
                n_actions: *n_actions,
            },
        }
    }
}

/// Where actions live: R^dim, or `0..n_actions`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ActionSpace {
    Continuous { dim: usize },
    Discrete { n_actions: usize },
}

/// One episode (trajectory) of an operator: states, actions and reward features per step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    state_dim: usize,
    n_features: usize,
    states: Vec<f64>,
    actions: Actions,
    features: Vec<f64>,
}

impl Episode {
    /// Builds an episode, checking that every array covers the same number of steps and that
    /// every number is finite. `what` names the source in errors (a file, a stream).
    pub fn new(
        what: &str,
        state_dim: usize,
        states: Vec<f64>,
        actions: Actions,
        n_features: usize,
        features: Vec<f64>,
    ) -> Result<Self> {
        let bad = |detail: String| Error::input(what, "", detail);
        if state_dim == 0 {
            return Err(bad("the state has no dimension (expected ds ≥ 1)".into()));
        }
        if n_features == 0 {
            return Err(bad("there are no reward features (expected q ≥ 1)".into()));
        }
        if !states.len().is_multiple_of(state_dim) {
            return Err(bad(format!(
                "{} state values do not fill rows of width {state_dim}",
                states.len()
            )));
        }
        let len = states.len() / state_dim;
        if len == 0 {
            return Err(bad("the episode has no steps".into()));
        }
        if actions.len() != len {
            return Err(bad(format!(
                "{} actions for {len} steps (expected one action per step)",
                actions.len()
            )));
        }
        if features.len() != len * n_features {
            return Err(bad(format!(
                "{} feature values for {len} steps of {n_features} features (expected {})",
                features.len(),
                len * n_features
            )));
        }
        if let Some(i) = states.iter().position(|x| !x.is_finite()) {
            return Err(Error::input(
                what,
                format!("step {}, state column {}", i / state_dim, i % state_dim),
                format!("value {} is not finite", states[i]),
            ));
        }
        if let Some(i) = features.iter().position(|x| !x.is_finite()) {
            return Err(Error::input(
                what,
                format!("step {}, feature column {}", i / n_features, i % n_features),
                format!("value {} is not finite", features[i]),
            ));
        }
        match &actions {
            Actions::Continuous { dim, values } => {
                if *dim == 0 {
                    return Err(bad("continuous actions with dimension 0".into()));
                }
                if let Some(i) = values.iter().position(|x| !x.is_finite()) {
                    return Err(Error::input(
                        what,
                        format!("step {}, action column {}", i / dim, i % dim),
                        format!("value {} is not finite", values[i]),
                    ));
                }
            }
            Actions::Discrete { n_actions, values } => {
                if let Some(i) = values.iter().position(|&a| a >= *n_actions) {
                    return Err(Error::input(
                        what,
                        format!("step {i}, action"),
                        format!(
                            "action index {} is outside 0..{} (expected {n_actions} discrete actions)",
                            values[i], n_actions
                        ),
                    ));
                }
            }
        }
        Ok(Episode {
            state_dim,
            n_features,
            states,
            actions,
            features,
        })
    }

    /// Number of steps.
    pub fn len(&self) -> usize {
        self.states.len() / self.state_dim
    }

    /// Always false: an episode has at least one step.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// State dimension ds.
    pub fn state_dim(&self) -> usize {
        self.state_dim
    }

    /// Number of reward features q.
    pub fn n_features(&self) -> usize {
        self.n_features
    }

    /// The state at step `t`.
    pub fn state(&self, t: usize) -> &[f64] {
        &self.states[t * self.state_dim..(t + 1) * self.state_dim]
    }

    /// The reward features φ(s_t, a_t) at step `t`.
    pub fn features(&self, t: usize) -> &[f64] {
        &self.features[t * self.n_features..(t + 1) * self.n_features]
    }

    /// All states, row-major (len × ds).
    pub fn states(&self) -> &[f64] {
        &self.states
    }

    /// All features, row-major (len × q).
    pub fn all_features(&self) -> &[f64] {
        &self.features
    }

    /// The actions.
    pub fn actions(&self) -> &Actions {
        &self.actions
    }

    /// The continuous action at step `t` (empty for discrete actions).
    pub fn continuous_action(&self, t: usize) -> &[f64] {
        match &self.actions {
            Actions::Continuous { dim, values } => &values[t * dim..(t + 1) * dim],
            Actions::Discrete { .. } => &[],
        }
    }

    /// The discrete action at step `t` (`None` for continuous actions).
    pub fn discrete_action(&self, t: usize) -> Option<usize> {
        match &self.actions {
            Actions::Discrete { values, .. } => Some(values[t]),
            Actions::Continuous { .. } => None,
        }
    }

    /// The discounted feature sum Σ_t γ^t φ(s_t, a_t) of this episode.
    pub fn discounted_features(&self, gamma: f64) -> Vec<f64> {
        let q = self.n_features;
        let mut out = vec![0.0; q];
        let mut g = 1.0;
        for t in 0..self.len() {
            for (o, f) in out.iter_mut().zip(self.features(t)) {
                *o += g * f;
            }
            g *= gamma;
        }
        out
    }
}

/// A list of episodes with the same dimensions, plus names and the discount γ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dataset {
    /// The episodes, in time order.
    pub episodes: Vec<Episode>,
    /// One name per reward feature (length q).
    pub feature_names: Vec<String>,
    /// One name per state column (length ds).
    pub state_names: Vec<String>,
    /// One label per episode (e.g. the year), for reports. Same length as `episodes`.
    pub labels: Vec<String>,
    /// Discount factor γ ∈ (0, 1].
    pub gamma: f64,
}

impl Dataset {
    /// Builds a dataset, checking that all episodes share dimensions and action space, and that
    /// the names fit. Missing names are filled with `s0, s1, …`, `phi0, …` and episode indices.
    pub fn new(
        what: &str,
        episodes: Vec<Episode>,
        feature_names: Vec<String>,
        state_names: Vec<String>,
        labels: Vec<String>,
        gamma: f64,
    ) -> Result<Self> {
        let first = episodes
            .first()
            .ok_or_else(|| Error::input(what, "", "the dataset has no episodes"))?;
        let (ds, q, space) = (
            first.state_dim(),
            first.n_features(),
            first.actions().space(),
        );
        for (i, e) in episodes.iter().enumerate() {
            if e.state_dim() != ds || e.n_features() != q || e.actions().space() != space {
                return Err(Error::input(
                    what,
                    format!("episode {i}"),
                    format!(
                        "dimensions (ds={}, q={}, actions {:?}) differ from episode 0 (ds={ds}, q={q}, actions {space:?})",
                        e.state_dim(),
                        e.n_features(),
                        e.actions().space()
                    ),
                ));
            }
        }
        if !(gamma > 0.0 && gamma <= 1.0) {
            return Err(Error::setting("gamma", gamma, "0 < gamma ≤ 1"));
        }
        let feature_names = fill_names(what, "feature", feature_names, q, "phi")?;
        let state_names = fill_names(what, "state", state_names, ds, "s")?;
        let labels = if labels.is_empty() {
            (0..episodes.len()).map(|i| i.to_string()).collect()
        } else if labels.len() != episodes.len() {
            return Err(Error::input(
                what,
                "",
                format!(
                    "{} episode labels for {} episodes",
                    labels.len(),
                    episodes.len()
                ),
            ));
        } else {
            labels
        };
        Ok(Dataset {
            episodes,
            feature_names,
            state_names,
            labels,
            gamma,
        })
    }

    /// Number of episodes.
    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    /// Always false: a dataset has at least one episode.
    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }

    /// State dimension ds.
    pub fn state_dim(&self) -> usize {
        self.episodes[0].state_dim()
    }

    /// Number of reward features q.
    pub fn n_features(&self) -> usize {
        self.episodes[0].n_features()
    }

    /// The action space.
    pub fn action_space(&self) -> ActionSpace {
        self.episodes[0].actions().space()
    }

    /// Total number of steps over all episodes.
    pub fn n_steps(&self) -> usize {
        self.episodes.iter().map(Episode::len).sum()
    }

    /// Feature expectations ψ̂ = mean over episodes of Σ_t γ^t φ_t.
    pub fn feature_expectations(&self) -> Vec<f64> {
        let q = self.n_features();
        let mut out = vec![0.0; q];
        for e in &self.episodes {
            for (o, x) in out.iter_mut().zip(e.discounted_features(self.gamma)) {
                *o += x;
            }
        }
        let n = self.len() as f64;
        out.iter_mut().for_each(|x| *x /= n);
        out
    }
}

fn fill_names(
    what: &str,
    kind: &str,
    names: Vec<String>,
    n: usize,
    prefix: &str,
) -> Result<Vec<String>> {
    if names.is_empty() {
        Ok((0..n).map(|i| format!("{prefix}{i}")).collect())
    } else if names.len() != n {
        Err(Error::input(
            what,
            "",
            format!("{} {kind} names for {n} {kind} columns", names.len()),
        ))
    } else {
        Ok(names)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(len: usize) -> Episode {
        Episode::new(
            "test",
            2,
            (0..2 * len).map(|x| x as f64).collect(),
            Actions::Continuous {
                dim: 1,
                values: vec![0.5; len],
            },
            1,
            vec![1.0; len],
        )
        .unwrap()
    }

    #[test]
    fn discounted_features_sum_geometric_series() {
        let e = ep(3);
        let d = e.discounted_features(0.5);
        assert!((d[0] - 1.75).abs() < 1e-15);
    }

    #[test]
    fn episode_rejects_ragged_and_non_finite_input() {
        let err = Episode::new(
            "f.npy",
            2,
            vec![0.0; 5],
            Actions::Discrete {
                n_actions: 2,
                values: vec![0; 2],
            },
            1,
            vec![0.0; 2],
        )
        .unwrap_err();
        assert!(
            err.to_string().contains("do not fill rows of width 2"),
            "{err}"
        );
        let err = Episode::new(
            "f.npy",
            1,
            vec![0.0, f64::NAN],
            Actions::Discrete {
                n_actions: 2,
                values: vec![0, 1],
            },
            1,
            vec![0.0; 2],
        )
        .unwrap_err();
        assert!(err.to_string().contains("step 1, state column 0"), "{err}");
        let err = Episode::new(
            "f.npy",
            1,
            vec![0.0, 1.0],
            Actions::Discrete {
                n_actions: 2,
                values: vec![0, 2],
            },
            1,
            vec![0.0; 2],
        )
        .unwrap_err();
        assert!(err.to_string().contains("outside 0..2"), "{err}");
    }

    #[test]
    fn dataset_rejects_mixed_dimensions() {
        let a = ep(2);
        let b = Episode::new(
            "x",
            1,
            vec![0.0; 2],
            Actions::Continuous {
                dim: 1,
                values: vec![0.0; 2],
            },
            1,
            vec![0.0; 2],
        )
        .unwrap();
        let err = Dataset::new("d", vec![a, b], vec![], vec![], vec![], 0.9).unwrap_err();
        assert!(err.to_string().contains("episode 1"), "{err}");
    }
}
