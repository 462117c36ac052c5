//! The common random numbers of the optimisation: `chains` runs of a warm-up year and
//! `years_per_chain` episodes (inflows and decision noises drawn once from their seed streams),
//! their episodic starts, and the feature sums and episodes an operator produces on them.

use super::{OptimiserSettings, Q};
use crate::base::rng::{Random, Stream};
use crate::como::features::FEATURE_NAMES;
use crate::como::operator::{Operator, STATE_DIM};
use crate::como::world::{Carry, World, DAYS};
use crate::data::{Actions, Episode};
use crate::error::Result;

/// The common random numbers of a set of training (or check) years.
#[derive(Clone, Debug)]
pub struct TrainingYears {
    chains: usize,
    pub(super) years_per_chain: usize,
    inflow: Vec<f64>,
    noise: Vec<f64>,
    /// Episodic mode: the state on 1 January of every episode (run-major), fixed whatever the
    /// operator; `None`: each episode starts where the operator left the previous one.
    starts: Option<Vec<Carry>>,
}

impl TrainingYears {
    /// Draws `chains` runs of a warm-up year and `years_per_chain` episodes from the streams
    /// `inflow_stream` and `noise_stream` of `seed`.
    pub fn draw_streams(
        world: &World,
        chains: usize,
        years_per_chain: usize,
        seed: u64,
        inflow_stream: Stream,
        noise_stream: Stream,
    ) -> Self {
        let per_chain = (years_per_chain + 1) * DAYS;
        let mut rq = Random::new(seed, inflow_stream);
        let mut inflow = Vec::with_capacity(chains * per_chain);
        for _ in 0..chains {
            inflow.extend(world.inflow.generate(years_per_chain + 1, &mut rq));
        }
        let mut rn = Random::new(seed, noise_stream);
        let noise = (0..chains * per_chain).map(|_| rn.normal()).collect();
        TrainingYears {
            chains,
            years_per_chain,
            inflow,
            noise,
            starts: None,
        }
    }

    /// The same years in episodic mode, every episode starting from the 1 January state that
    /// `op` reaches when it runs the years in sequence (see [`optimise`](super::optimise)).
    pub fn with_starts_of(&self, world: &World, op: &Operator) -> Self {
        let d_max = world.demand_max();
        let mut starts = Vec::with_capacity(self.n_episodes());
        for c in 0..self.chains {
            let (q, e) = self.chain(c);
            let mut carry = Carry::calm(0.4, q[0]);
            for y in 0..self.years_per_chain {
                let r = y * DAYS..(y + 1) * DAYS;
                world.run_year(op, &q[r.clone()], &e[r], &mut carry, d_max, |_| {});
                starts.push(carry);
            }
        }
        TrainingYears {
            starts: Some(starts),
            ..self.clone()
        }
    }

    /// The start of episode `y` (1-based) of run `c` given the carry the previous year left.
    fn start(&self, c: usize, y: usize, carry: Carry) -> Carry {
        match &self.starts {
            Some(s) => s[c * self.years_per_chain + y - 1],
            None => carry,
        }
    }

    /// The training years of `seed` (streams `TrainingInflow`, `TrainingOperator`).
    pub fn draw(world: &World, settings: &OptimiserSettings, seed: u64) -> Self {
        Self::draw_streams(
            world,
            settings.chains,
            settings.years_per_chain,
            seed,
            Stream::TrainingInflow,
            Stream::TrainingOperator,
        )
    }

    /// The check years of `seed` (streams `CheckInflow`, `CheckOperator`), never used by the
    /// ascent.
    pub fn draw_check(world: &World, settings: &OptimiserSettings, seed: u64) -> Self {
        Self::draw_streams(
            world,
            settings.check_chains,
            settings.years_per_chain,
            seed,
            Stream::CheckInflow,
            Stream::CheckOperator,
        )
    }

    /// Number of runs.
    pub fn n_chains(&self) -> usize {
        self.chains
    }

    /// Number of episodes.
    pub fn n_episodes(&self) -> usize {
        self.chains * self.years_per_chain
    }

    fn chain(&self, c: usize) -> (&[f64], &[f64]) {
        let per_chain = (self.years_per_chain + 1) * DAYS;
        let r = c * per_chain..(c + 1) * per_chain;
        (&self.inflow[r.clone()], &self.noise[r])
    }

    /// Σ over the episodes of run `c` of Σ_t γ^t φ_t under `op`, and the days on which the
    /// release function bound. No allocation.
    pub fn chain_feature_sums(
        &self,
        world: &World,
        op: &Operator,
        gamma: f64,
        c: usize,
    ) -> ([f64; Q], usize) {
        let d_max = world.demand_max();
        let (q, e) = self.chain(c);
        let mut carry = Carry::calm(0.4, q[0]);
        world.run_year(op, &q[..DAYS], &e[..DAYS], &mut carry, d_max, |_| {});
        let mut sum = [0.0; Q];
        let mut bound = 0usize;
        for y in 1..=self.years_per_chain {
            let r = y * DAYS..(y + 1) * DAYS;
            carry = self.start(c, y, carry);
            let mut disc = 1.0;
            world.run_year(op, &q[r.clone()], &e[r], &mut carry, d_max, |d| {
                for v in 0..Q {
                    sum[v] += disc * d.features[v];
                }
                disc *= gamma;
                bound += d.bound as usize;
            });
        }
        (sum, bound)
    }

    /// Per-run feature sums of `op` (one row per run) and the fraction of days bound.
    pub fn feature_sums(&self, world: &World, op: &Operator, gamma: f64) -> (Vec<[f64; Q]>, f64) {
        let mut bound = 0;
        let sums = (0..self.chains)
            .map(|c| {
                let (s, b) = self.chain_feature_sums(world, op, gamma, c);
                bound += b;
                s
            })
            .collect();
        (sums, bound as f64 / (self.n_episodes() * DAYS) as f64)
    }

    /// The episodes of `op` for the G(PO)MDP estimator: scaled states, decisions, features of
    /// the releases.
    pub fn episodes(&self, world: &World, op: &Operator) -> Result<Vec<Episode>> {
        let d_max = world.demand_max();
        let mut out = Vec::with_capacity(self.n_episodes());
        for c in 0..self.chains {
            let (q, e) = self.chain(c);
            let mut carry = Carry::calm(0.4, q[0]);
            world.run_year(op, &q[..DAYS], &e[..DAYS], &mut carry, d_max, |_| {});
            for y in 1..=self.years_per_chain {
                let r = y * DAYS..(y + 1) * DAYS;
                carry = self.start(c, y, carry);
                let mut states = Vec::with_capacity(DAYS * STATE_DIM);
                let mut decisions = Vec::with_capacity(DAYS);
                let mut phi = Vec::with_capacity(DAYS * Q);
                world.run_year(op, &q[r.clone()], &e[r], &mut carry, d_max, |d| {
                    states.extend_from_slice(&d.x[..STATE_DIM]);
                    decisions.push(d.decision);
                    phi.extend_from_slice(&d.features);
                });
                out.push(Episode::new(
                    "training year",
                    STATE_DIM,
                    states,
                    Actions::Continuous {
                        dim: 1,
                        values: decisions,
                    },
                    FEATURE_NAMES.len(),
                    phi,
                )?);
            }
        }
        Ok(out)
    }
}
