//! What the loaders need to know beyond the files: discount, episode cutting, action kind,
//! names, and (for CSV) which columns play which role.

/// Whether actions are discrete indices or continuous vectors.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ActionKind {
    /// Decide from the data: an integer `.npy` dtype, or CSV action fields that are all integer
    /// literals (`0`, `2`, `-1`, no `.` or exponent) in a single column, mean discrete; anything
    /// else continuous.
    #[default]
    Auto,
    /// Discrete: every value must be an integer ≥ 0 (float values must be integral).
    Discrete,
    /// Continuous, whatever the dtype.
    Continuous,
}

/// A choice of CSV columns.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Columns {
    /// Exactly these columns, in this order.
    Names(Vec<String>),
    /// Every column whose name starts with this prefix, in file order.
    Prefix(String),
}

impl Columns {
    /// The columns named `names`.
    pub fn names<S: Into<String>>(names: impl IntoIterator<Item = S>) -> Self {
        Columns::Names(names.into_iter().map(Into::into).collect())
    }

    /// The columns starting with `prefix`.
    pub fn prefix(prefix: impl Into<String>) -> Self {
        Columns::Prefix(prefix.into())
    }
}

/// The roles of CSV columns. Columns given no role are ignored (but every row must still have
/// as many fields as the header).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CsvColumns {
    /// The episode-id column. `None` (default): the column `episode` if the header has one,
    /// else episodes of the fixed length [`LoadOptions::episode_len`]. `Some(name)`: that
    /// column, which must exist.
    pub episode: Option<String>,
    /// The time-step column, checked strictly increasing within each episode. `None`
    /// (default): the column `t` if present. `Some(name)`: that column, which must exist.
    pub time: Option<String>,
    /// State columns. Default: prefix `s_`.
    pub states: Columns,
    /// Action columns. Default: prefix `action` (matches `action`, `action_0`, …).
    pub actions: Columns,
    /// Reward-feature columns. Default: prefix `phi_`.
    pub features: Columns,
}

impl Default for CsvColumns {
    fn default() -> Self {
        CsvColumns {
            episode: None,
            time: None,
            states: Columns::prefix("s_"),
            actions: Columns::prefix("action"),
            features: Columns::prefix("phi_"),
        }
    }
}

/// Options shared by every dataset loader.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadOptions {
    /// Discount factor γ ∈ (0, 1]. Default 0.99.
    pub gamma: f64,
    /// Fixed episode length L. Without episode ids the rows are cut into consecutive episodes
    /// of L steps; with episode ids every episode must have exactly L steps.
    pub episode_len: Option<usize>,
    /// With a fixed length and no episode ids: drop the rows after the last full episode
    /// (as the paper does for Twitter) instead of rejecting them.
    pub truncate: bool,
    /// Discrete or continuous actions.
    pub actions: ActionKind,
    /// Number of discrete actions; default max index + 1. Every index must be below it.
    pub n_actions: Option<usize>,
    /// Names of the reward features (default: the CSV column names, or `phi0, phi1, …`).
    pub feature_names: Vec<String>,
    /// Names of the state columns (default: the CSV column names, or `s0, s1, …`).
    pub state_names: Vec<String>,
    /// CSV column roles.
    pub csv: CsvColumns,
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions {
            gamma: 0.99,
            episode_len: None,
            truncate: false,
            actions: ActionKind::Auto,
            n_actions: None,
            feature_names: Vec::new(),
            state_names: Vec::new(),
            csv: CsvColumns::default(),
        }
    }
}

impl LoadOptions {
    /// Checks every setting is in range — 0 < gamma ≤ 1, an episode length L ≥ 1:
    /// [`crate::Error::Setting`] names the first that is not.
    pub fn validate(&self) -> crate::error::Result<()> {
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(crate::error::Error::setting(
                "gamma",
                self.gamma,
                "0 < gamma ≤ 1",
            ));
        }
        if self.episode_len == Some(0) {
            return Err(crate::error::Error::setting(
                "episode_len",
                0,
                "an episode length L ≥ 1 (episode length 0 holds no step)",
            ));
        }
        for (name, role, cols) in [
            ("csv.states", "state", &self.csv.states),
            ("csv.actions", "action", &self.csv.actions),
            ("csv.features", "feature", &self.csv.features),
        ] {
            if matches!(cols, Columns::Names(list) if list.is_empty()) {
                return Err(crate::error::Error::setting(
                    name,
                    "[]",
                    format!("at least one {role} column"),
                ));
            }
        }
        Ok(())
    }

    /// Default options with discount `gamma`.
    pub fn with_gamma(gamma: f64) -> Self {
        LoadOptions {
            gamma,
            ..LoadOptions::default()
        }
    }

    /// Sets the fixed episode length L.
    pub fn episode_len(mut self, len: usize) -> Self {
        self.episode_len = Some(len);
        self
    }

    /// Drops rows after the last full episode of fixed length.
    pub fn truncate(mut self, yes: bool) -> Self {
        self.truncate = yes;
        self
    }

    /// Sets the number of discrete actions.
    pub fn n_actions(mut self, n: usize) -> Self {
        self.n_actions = Some(n);
        self
    }

    /// Sets the action kind.
    pub fn actions(mut self, kind: ActionKind) -> Self {
        self.actions = kind;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;

    fn setting_name(o: &LoadOptions) -> String {
        match o.validate().unwrap_err() {
            Error::Setting { name, .. } => name,
            other => panic!("expected Error::Setting, got {other:?}"),
        }
    }

    #[test]
    fn load_options_out_of_range_are_setting_errors() {
        assert!(LoadOptions::default().validate().is_ok());
        for gamma in [0.0, 1.5, f64::NAN] {
            assert_eq!(setting_name(&LoadOptions::with_gamma(gamma)), "gamma");
        }
        assert_eq!(
            setting_name(&LoadOptions::default().episode_len(0)),
            "episode_len"
        );
        let mut o = LoadOptions::default();
        o.csv.actions = Columns::Names(Vec::new());
        assert_eq!(setting_name(&o), "csv.actions");
        // data::load checks them before touching the path.
        let e = crate::data::load(
            std::path::Path::new("/nonexistent/regimewatch"),
            &LoadOptions::with_gamma(2.0),
        )
        .unwrap_err();
        assert!(
            matches!(e, Error::Setting { ref name, .. } if name == "gamma"),
            "{e:?}"
        );
    }
}
