//! The registry of interval costs: every cost by name, and the one type that holds whichever
//! cost over episodes a front end chose (the role of ruptures' cost factory).
//!
//! ```text
//! name ("paper", "behaviour") ─CostKind::from_str→ CostKind ─EpisodeCostSettings::build→ EpisodeCost
//!                                                                                          │
//!                     Watcher<EpisodeCost>, Confirmer<EpisodeCost>, segment, fleet, detection
//! ```
//!
//! [`COSTS`] lists every cost with what it reads ([`CostInput`]) and what it answers; the CLI
//! builds its `--cost` values and their help from it. The costs over demonstrations (episodes
//! of states, actions and features) are built through [`EpisodeCostSettings::build`] into an
//! [`EpisodeCost`], an enum over their types that is itself an [`IncrementalCost`] and a
//! [`Resample`]: so the watcher, the confirmer, `replay`, the monitor's sink and the studies
//! are written once, for any registered cost, and a cost is chosen by a setting, not by a type.
//! The other costs read other inputs (a signal, a precomputed matrix) and are built from them
//! directly.
//!
//! **Adding a cost over episodes** = its file in `cost/`, one line in [`COSTS`], one variant of
//! [`CostKind`], [`EpisodeCost`] and [`EpisodeSolution`] (the `match`es below then name what is
//! missing), and its docs; `tests/cost_contract.rs` runs the contract suite over every
//! registered cost.
//!
//! Serialization: an [`EpisodeCost`] and an [`EpisodeSolution`] serialize as the cost or
//! solution they hold (untagged), so reports and snapshots read as before the registry existed;
//! the settings that go with them name the kind, and a restore checks that the cost it read is
//! of that kind ([`EpisodeCost::kind`]).

use serde::{Deserialize, Serialize};

use super::behaviour::{BehaviourCost, BehaviourSolution};
use super::sigma_girl::{IntervalSolution, SigmaGirlCost, SigmaGirlCostSettings};
use super::{IncrementalCost, IntervalCost, IntervalFit, RegimeSolution, Resample};
use crate::data::Episode;
use crate::error::{Error, Result};
use crate::fit::IrlSettings;

/// Every registered interval cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CostKind {
    /// NS-Σ-GIRL's cost n·f(ω*) (paper eq. 14): BC, Jacobians and Σ-GIRL on the interval.
    #[default]
    Paper,
    /// −log-likelihood of the actions under one linear-Gaussian policy per regime.
    Behaviour,
    /// Gaussian-mean / L2 cost of a signal, one row per episode (the search's test cost).
    L2,
    /// A precomputed (T, T) `.npy` cost matrix.
    Matrix,
}

crate::base::choice::choice!(CostKind, "cost", [
    Paper => "paper": "The authors' NS-Σ-GIRL cost n·f(ω*) (paper eq. 14): did the intention change?",
    Behaviour => "behaviour": "−log-likelihood of the actions under one linear-Gaussian policy per regime: did the behaviour change?",
    L2 => "l2": "Gaussian-mean (L2) cost of a signal, one row per episode",
    Matrix => "matrix": "A precomputed (T, T) cost matrix (.npy), entry [u][v] = C(u, v)",
]);

/// What a cost reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CostInput {
    /// Demonstrations: episodes of states, actions and reward features ([`EpisodeCost`]).
    Episodes,
    /// A signal, one vector per episode ([`super::l2::L2Cost`]).
    Signal,
    /// A precomputed cost matrix ([`super::matrix::MatrixCost`]).
    Matrix,
}

/// One registered cost: its kind, what it reads, and what its cost values can be resampled
/// for (permutation tests, bootstraps).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CostEntry {
    pub kind: CostKind,
    pub input: CostInput,
    /// Whether it implements [`Resample`] (calibrated penalties, change-point intervals).
    pub resamples: bool,
    /// Whether each regime's solution carries reward weights ω.
    pub weights: bool,
}

/// Every registered cost, in the order shown to users.
pub const COSTS: &[CostEntry] = &[
    CostEntry {
        kind: CostKind::Paper,
        input: CostInput::Episodes,
        resamples: true,
        weights: true,
    },
    CostEntry {
        kind: CostKind::Behaviour,
        input: CostInput::Episodes,
        resamples: true,
        weights: false,
    },
    CostEntry {
        kind: CostKind::L2,
        input: CostInput::Signal,
        resamples: true,
        weights: false,
    },
    CostEntry {
        kind: CostKind::Matrix,
        input: CostInput::Matrix,
        resamples: false,
        weights: false,
    },
];

impl CostKind {
    /// The name used on the command line, in settings and in reports.
    pub fn name(self) -> &'static str {
        crate::base::choice::Choice::name(self)
    }

    /// Its registry entry.
    pub fn entry(self) -> &'static CostEntry {
        COSTS
            .iter()
            .find(|e| e.kind == self)
            .expect("every kind is registered")
    }

    /// The registered costs that read episodes, in order.
    pub fn over_episodes() -> impl Iterator<Item = CostKind> {
        COSTS
            .iter()
            .filter(|e| e.input == CostInput::Episodes)
            .map(|e| e.kind)
    }

    /// Whether this is the default kind (serialization leaves it out; see the module docs).
    pub fn is_paper(&self) -> bool {
        *self == CostKind::Paper
    }

    /// Whether this is the behaviour cost (the confirmer's default).
    pub fn is_behaviour(&self) -> bool {
        *self == CostKind::Behaviour
    }

    /// The behaviour cost (the confirmer's default).
    pub fn behaviour() -> Self {
        CostKind::Behaviour
    }
}

/// Everything a cost over episodes is built from: its kind, and for the Σ-GIRL cost the
/// discount, the IRL pipeline of each interval and the worker threads (the behaviour cost has
/// no setting).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeCostSettings {
    pub kind: CostKind,
    /// Discount γ of the data.
    pub gamma: f64,
    /// BC, baseline, filter, covariance and solver of each interval's Σ-GIRL.
    pub irl: IrlSettings,
    /// Worker threads per cost column (0 = all cores). Changes no value.
    pub threads: usize,
}

impl EpisodeCostSettings {
    /// The cost `kind` at discount `gamma` with the IRL pipeline `irl` on `threads` workers.
    pub fn new(kind: CostKind, gamma: f64, irl: IrlSettings, threads: usize) -> Self {
        EpisodeCostSettings {
            kind,
            gamma,
            irl,
            threads,
        }
    }

    /// The Σ-GIRL cost's settings of these.
    pub fn sigma_girl(&self) -> SigmaGirlCostSettings {
        SigmaGirlCostSettings::with_irl(self.gamma, self.irl.clone(), self.threads)
    }

    /// Checks that the kind reads episodes and its settings.
    pub fn validate(&self) -> Result<()> {
        self.empty().map(|_| ())
    }

    /// An empty cost model of these settings (checked: the Σ-GIRL cost checks its own; a kind
    /// that does not read episodes is an [`Error::Setting`] `cost`).
    pub fn empty(&self) -> Result<EpisodeCost> {
        match self.kind {
            CostKind::Paper => Ok(EpisodeCost::Paper(SigmaGirlCost::new(self.sigma_girl())?)),
            CostKind::Behaviour => Ok(EpisodeCost::Behaviour(BehaviourCost::new())),
            CostKind::L2 | CostKind::Matrix => Err(Error::setting(
                "cost",
                self.kind,
                format!(
                    "a cost over episodes: one of {}",
                    CostKind::over_episodes()
                        .map(CostKind::name)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )),
        }
    }

    /// The cost model of these settings over `episodes`: [`EpisodeCostSettings::empty`] with
    /// the episodes pushed in order (what each cost's `with_episodes` does).
    pub fn build(&self, episodes: Vec<Episode>) -> Result<EpisodeCost> {
        let mut cost = self.empty()?;
        for e in episodes {
            cost.push_episode(e)?;
        }
        Ok(cost)
    }
}

/// A registered cost over episodes, whichever was chosen.
// One value per watcher or search (never in a collection): the size difference costs nothing,
// a box would cost an indirection on every interval.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(untagged)]
pub enum EpisodeCost {
    Paper(SigmaGirlCost),
    Behaviour(BehaviourCost),
}

/// What a registered cost over episodes fitted on an interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum EpisodeSolution {
    Paper(IntervalSolution),
    Behaviour(BehaviourSolution),
}

impl EpisodeSolution {
    /// The Σ-GIRL solution, when the cost was Σ-GIRL's.
    pub fn sigma_girl(&self) -> Option<&IntervalSolution> {
        match self {
            EpisodeSolution::Paper(s) => Some(s),
            EpisodeSolution::Behaviour(_) => None,
        }
    }
}

impl RegimeSolution for EpisodeSolution {
    fn weights(&self) -> Option<&[f64]> {
        match self {
            EpisodeSolution::Paper(s) => s.weights(),
            EpisodeSolution::Behaviour(s) => s.weights(),
        }
    }

    fn not_identified(&self) -> &[String] {
        match self {
            EpisodeSolution::Paper(s) => s.not_identified(),
            EpisodeSolution::Behaviour(s) => s.not_identified(),
        }
    }

    fn heap_bytes(&self) -> usize {
        match self {
            EpisodeSolution::Paper(s) => s.heap_bytes(),
            EpisodeSolution::Behaviour(s) => s.heap_bytes(),
        }
    }
}

fn wrap<S>(
    fits: Vec<IntervalFit<S>>,
    f: impl Fn(S) -> EpisodeSolution,
) -> Vec<IntervalFit<EpisodeSolution>> {
    fits.into_iter()
        .map(|x| IntervalFit {
            cost: x.cost,
            solution: f(x.solution),
        })
        .collect()
}

impl EpisodeCost {
    /// The kind of the cost held.
    pub fn kind(&self) -> CostKind {
        match self {
            EpisodeCost::Paper(_) => CostKind::Paper,
            EpisodeCost::Behaviour(_) => CostKind::Behaviour,
        }
    }

    /// The Σ-GIRL cost, when it is the one held.
    pub fn sigma_girl(&self) -> Option<&SigmaGirlCost> {
        match self {
            EpisodeCost::Paper(c) => Some(c),
            EpisodeCost::Behaviour(_) => None,
        }
    }

    /// Checks that the cost read from `what` (a snapshot) is of `kind`.
    pub fn check_kind(&self, kind: CostKind, what: &str) -> Result<()> {
        if self.kind() == kind {
            Ok(())
        } else {
            Err(Error::Snapshot {
                what: what.to_string(),
                detail: format!(
                    "holds a cost model of the {} cost where its settings name the {} cost",
                    self.kind(),
                    kind
                ),
            })
        }
    }
}

impl IntervalCost for EpisodeCost {
    type Solution = EpisodeSolution;

    fn episodes(&self) -> usize {
        match self {
            EpisodeCost::Paper(c) => c.episodes(),
            EpisodeCost::Behaviour(c) => c.episodes(),
        }
    }

    fn fit(&self, u: usize, v: usize) -> Result<IntervalFit<EpisodeSolution>> {
        Ok(match self {
            EpisodeCost::Paper(c) => {
                let f = c.fit(u, v)?;
                IntervalFit {
                    cost: f.cost,
                    solution: EpisodeSolution::Paper(f.solution),
                }
            }
            EpisodeCost::Behaviour(c) => {
                let f = c.fit(u, v)?;
                IntervalFit {
                    cost: f.cost,
                    solution: EpisodeSolution::Behaviour(f.solution),
                }
            }
        })
    }

    fn cost_value(&self, u: usize, v: usize) -> Result<f64> {
        match self {
            EpisodeCost::Paper(c) => c.cost_value(u, v),
            EpisodeCost::Behaviour(c) => c.cost_value(u, v),
        }
    }

    fn fit_column(&self, v: usize, min_len: usize) -> Result<Vec<IntervalFit<EpisodeSolution>>> {
        Ok(match self {
            EpisodeCost::Paper(c) => wrap(c.fit_column(v, min_len)?, EpisodeSolution::Paper),
            EpisodeCost::Behaviour(c) => {
                wrap(c.fit_column(v, min_len)?, EpisodeSolution::Behaviour)
            }
        })
    }
}

impl Resample for EpisodeCost {
    fn resampled(&self, order: &[usize]) -> Result<Self> {
        Ok(match self {
            EpisodeCost::Paper(c) => EpisodeCost::Paper(c.resampled(order)?),
            EpisodeCost::Behaviour(c) => EpisodeCost::Behaviour(c.resampled(order)?),
        })
    }
}

impl IncrementalCost for EpisodeCost {
    type Episode = Episode;

    fn push_episode(&mut self, episode: Episode) -> Result<()> {
        match self {
            EpisodeCost::Paper(c) => c.push_episode(episode),
            EpisodeCost::Behaviour(c) => c.push_episode(episode),
        }
    }

    fn new_column(&self, min_len: usize) -> Result<Vec<IntervalFit<EpisodeSolution>>> {
        Ok(match self {
            EpisodeCost::Paper(c) => wrap(c.new_column(min_len)?, EpisodeSolution::Paper),
            EpisodeCost::Behaviour(c) => wrap(c.new_column(min_len)?, EpisodeSolution::Behaviour),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::choice::Choice;

    #[test]
    fn every_kind_is_registered_once_and_parses_by_its_name() {
        for &(kind, name, _) in CostKind::CHOICES {
            assert_eq!(COSTS.iter().filter(|e| e.kind == kind).count(), 1);
            assert_eq!(name.parse::<CostKind>().unwrap(), kind);
        }
        assert_eq!(COSTS.len(), CostKind::CHOICES.len());
        let err = "sigma".parse::<CostKind>().unwrap_err();
        assert!(
            matches!(&err, Error::Setting { name, .. } if name == "cost"),
            "{err:?}"
        );
    }

    #[test]
    fn a_cost_that_does_not_read_episodes_is_refused_by_name() {
        let s = EpisodeCostSettings::new(CostKind::Matrix, 0.9, IrlSettings::default(), 1);
        match s.empty().unwrap_err() {
            Error::Setting {
                name,
                value,
                expected,
            } => {
                assert_eq!((name.as_str(), value.as_str()), ("cost", "matrix"));
                assert!(expected.contains("paper, behaviour"), "{expected}");
            }
            other => panic!("{other:?}"),
        }
    }
}
