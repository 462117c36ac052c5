//! MI-Σ-GIRL by expectation–maximisation over experts (paper §3.2, Algorithm 1).
//!
//! With L_ij = f_i(ω_j) (expert i's Σ-GIRL loss under intention j) and log p(D_i|ω_j) =
//! c_i − ½ L_ij (eq. 11; c_i = [`Expert::log_normaliser`] does not depend on j):
//!
//! ```text
//! E-step (eq11):    log r_ij = log α_j − ½ L_ij,        z_ij = exp(log r_ij − LSE_h log r_ih)
//! E-step (authors): log r_ij = −λ L_ij                   (no prior, λ = 0.5 for highway)
//! hard variant:     z_ij = 1 for j = argmax_h log r_ih (lowest j on ties), 0 otherwise
//! M-step:           ω_j = argmin_{ω∈Δ} Σ_i z_ij f_i(ω)   (eq. 12), α_j = (1/m) Σ_i z_ij
//! ```
//!
//! The E-step is computed in log space (log-sum-exp), so responsibilities never underflow to a
//! 0/0. c_i cancels in z; it enters only the reported log-likelihood
//! ℓ = Σ_i LSE_j(log α_j + log p(D_i|ω_j)). Iterations stop when max_ij |z_ij − z'_ij| ≤ `tol`
//! (ω is a function of z, so z repeating means a fixed point) or at `max_iter`.
//!
//! Each restart is scored by the criterion its E-step ascends: eq11 soft — ℓ; eq11 hard — the
//! classification log-likelihood Σ_i max_j log r_ij; authors (soft or hard) — minus the hard
//! loss Σ_i min_j L_ij, as the authors keep the restart of least loss. The best score wins
//! (ties: the earlier restart).
//!
//! Initialisation, per restart ([`crate::base::rng::stream`] r of `seed`):
//! `kmeans++` — ω_1 the individual ω̂_i of a uniformly drawn expert, each further ω_j the ω̂_i of
//! an expert drawn with probability ∝ D(i)², D(i) the L2 distance from ω̂_i to the nearest chosen
//! ω; `random` — the ω̂_i of k distinct experts drawn uniformly; `random-assignment` — the
//! authors' start, z_ij uniform on [0,1) normalised over j, then an M-step; `mixed` (default) —
//! even restarts kmeans++, odd restarts random. Restarts whose start is a set of experts already
//! run are deterministic repeats and are answered from the earlier run.
//!
//! Degenerate cases, handled deliberately: a cluster whose total responsibility Σ_i z_ij falls
//! below [`MIN_MASS`] = 0.05 experts while no expert has it as its most likely cluster (in the
//! hard variant: an empty cluster) is re-seeded at the ω̂_i of the expert worst explained
//! by the current intentions (largest min_j L_ij) and counted in `reseeds`; terms with
//! z_ij < 1e-8 · max_i z_ij are dropped from the M-step sum (a responsibility EM cannot tell
//! from 0: it stops at max |Δz| ≤ 1e-7; on highway this drops 16 % of the terms, which were
//! evaluated at every Newton point); M-steps are memoised on the exact bits of z_·j.

use std::collections::HashMap;
use std::sync::{Arc, Condvar, Mutex};

use serde::{Deserialize, Serialize};

mod step;

pub use step::lse;
use step::*;

use super::loss::{fit_group, GroupCache, WeightedSum};
use super::Expert;
use crate::base::rng::{self, Rng};
use crate::error::{Error, Result};
use crate::girl::{self, SimplexObjective, SimplexSettings};

/// A cluster that is no expert's most likely one and whose total responsibility Σ_i z_ij is
/// below this (in experts) is re-seeded: under eq. 11 a losing component's prior α_j decays
/// only geometrically (≈ ×0.9 per iteration on highway), so without this a restart spends its
/// iterations letting a dead cluster fade.
pub const MIN_MASS: f64 = 0.05;

/// A soft restart whose intentions and priors come within this (the largest |Δω_jv| and |Δα_j|,
/// clusters matched greedily) of the end point of a converged restart more than [`JOIN_LAG`]
/// distinct restarts earlier stops and takes that restart's outcome: from there it would only
/// converge to the same fixed point, to EM's tolerance. On highway (k = 4, 100 restarts) 67 distinct
/// restarts end at 19 fixed points, and a third of their iterations are spent converging again
/// to one found before.
pub const JOIN_TOL: f64 = 1e-4;

/// A soft restart may join the end point of a converged restart more than this many distinct
/// restarts before it (in restart order), never a nearer one: the nearer ones may still be
/// running on other threads. Fixed (not the thread count), so the outcome is the same for any
/// number of threads; a worker waits for the restarts it may join to finish (on two threads,
/// only behind a restart that runs longer than the JOIN_LAG after it together).
pub const JOIN_LAG: usize = 4;

/// Which distinct soft restarts are done (`Some`), with the end point of each that converged
/// without joining (the ones a later restart may join), and how many, from the first, are all
/// done.
struct Finished {
    ends: Vec<Option<Option<Arc<EmRun>>>>,
    done_prefix: usize,
    /// A worker panicked: nobody waits any more.
    failed: bool,
}

/// Marks [`Finished::failed`] and wakes the waiting workers when dropped during a panic.
struct PanicAlarm<'a> {
    state: &'a Mutex<Finished>,
    ready: &'a Condvar,
}

impl Drop for PanicAlarm<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.state.lock().unwrap_or_else(|e| e.into_inner()).failed = true;
            self.ready.notify_all();
        }
    }
}

/// Which E-step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Likelihood {
    /// z_ij ∝ α_j p(D_i|ω_j) with the Σ-GIRL likelihood of eq. 11.
    #[default]
    Eq11,
    /// The authors' code: z_ij ∝ exp(−λ f_i(ω_j)), no prior α.
    Authors,
}

crate::base::choice::choice!(Likelihood, "likelihood", [
    Eq11 => "eq11": "z_ij ∝ α_j p(D_i|ω_j) with the Σ-GIRL likelihood of eq. 11",
    Authors => "authors": "The authors' code: z_ij ∝ exp(−λ f_i(ω_j)), no prior α",
]);

impl Likelihood {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        crate::base::choice::Choice::name(self)
    }
}

/// How a restart starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Init {
    /// Even restarts k-means++, odd restarts random.
    #[default]
    Mixed,
    /// k-means++-like seeding on the experts' individual ω̂_i.
    #[serde(rename = "kmeans++")]
    KmeansPlusPlus,
    /// The ω̂_i of k distinct experts drawn uniformly.
    Random,
    /// Uniform random soft assignment, then an M-step (the authors' start).
    RandomAssignment,
}

crate::base::choice::choice!(Init, "init", [
    Mixed => "mixed": "Even restarts k-means++, odd restarts random",
    KmeansPlusPlus => "kmeans++": "k-means++-like seeding on the experts' individual ω̂_i",
    Random => "random": "The ω̂_i of k distinct experts drawn uniformly",
    RandomAssignment => "random-assignment": "Uniform random soft assignment, then an M-step (the authors' start)",
]);

/// EM settings; `EmSettings::default()` has the defaults below.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EmSettings {
    /// Number of restarts R ≥ 1.
    pub restarts: usize,
    pub likelihood: Likelihood,
    /// λ of the authors' E-step.
    pub lambda: f64,
    /// Hard assignments (classification EM).
    pub hard: bool,
    pub init: Init,
    /// Iteration cap per restart.
    pub max_iter: usize,
    /// Stop when max |Δz| ≤ tol.
    pub tol: f64,
    pub seed: u64,
    /// Worker threads for the restarts (`0` = all cores). Soft restarts run in parallel; the
    /// result is the same for any thread count (hard EM runs its restarts in order).
    #[serde(skip, default)]
    pub threads: usize,
}

impl EmSettings {
    /// Checks every setting is in range — restarts ≥ 1, λ finite and > 0, tol ≥ 0, max_iter ≥ 1:
    /// [`Error::Setting`] names the first that is not.
    pub fn validate(&self) -> Result<()> {
        if self.restarts == 0 {
            return Err(Error::setting("restarts", self.restarts, "≥ 1"));
        }
        if !(self.lambda.is_finite() && self.lambda > 0.0) {
            return Err(Error::setting("lambda", self.lambda, "a finite number > 0"));
        }
        if !(self.tol >= 0.0) {
            return Err(Error::setting("em.tol", self.tol, "a number ≥ 0"));
        }
        if self.max_iter == 0 {
            return Err(Error::setting("em.max_iter", self.max_iter, "≥ 1"));
        }
        Ok(())
    }
}

impl Default for EmSettings {
    /// 100 restarts, eq. 11, soft, mixed seeding, 100 iterations, tol 1e-7 (the authors'),
    /// seed 0.
    fn default() -> Self {
        EmSettings {
            restarts: 100,
            likelihood: Likelihood::Eq11,
            lambda: 0.5,
            hard: false,
            init: Init::Mixed,
            max_iter: 100,
            tol: 1e-7,
            seed: 0,
            threads: 0,
        }
    }
}

/// One restart's outcome.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct EmRun {
    /// Responsibilities z, m×k row-major (expert i, cluster j).
    pub z: Vec<f64>,
    /// ω_j of the last M-step.
    pub weights: Vec<Vec<f64>>,
    /// α_j.
    pub alpha: Vec<f64>,
    /// L_ij = f_i(ω_j), m×k row-major.
    pub losses: Vec<f64>,
    /// The restart's score (higher is better; see the module docs).
    pub score: f64,
    /// ℓ = Σ_i LSE_j(log α_j + log p(D_i|ω_j)) when every log-normaliser exists.
    pub log_likelihood: Option<f64>,
    /// Σ_i min_j L_ij.
    pub hard_loss: f64,
    pub iterations: usize,
    pub converged: bool,
    /// Clusters re-seeded after emptying.
    pub reseeds: usize,
    /// The experts whose ω̂_i started this restart (empty for random assignments).
    pub start: Vec<usize>,
    /// The restart whose end point this one reached ([`JOIN_TOL`]) and whose outcome it took.
    pub joined: Option<usize>,
}

/// All restarts and the best.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct EmResult {
    pub best: EmRun,
    /// Index of the best restart.
    pub best_restart: usize,
    /// Score of every restart.
    pub scores: Vec<f64>,
    /// Restarts that converged within the iteration cap.
    pub converged_restarts: usize,
    /// Restarts answered from an identical earlier start.
    pub repeated_restarts: usize,
    /// Restarts stopped at the end point of an earlier one ([`JOIN_TOL`]).
    pub joined_restarts: usize,
    /// M-step solves run and answered from the memo.
    pub mstep_solves: usize,
    pub mstep_hits: usize,
}

/// Runs EM for k intentions with restarts on `experts` (m ≥ k ≥ 1; checked by the caller).
///
/// `simplex` is the search of every global solve; hard M-steps are group fits answered by
/// `cache`. Settings out of range ([`EmSettings::validate`]) are an [`Error::Setting`].
pub fn em(
    experts: &[Expert],
    k: usize,
    s: &EmSettings,
    simplex: &SimplexSettings,
    cache: &mut GroupCache,
) -> Result<EmResult> {
    s.validate()?;
    let m = experts.len();
    // The starts first (cheap, sequential): restart r's own stream draws its start; a start
    // drawn from a set of experts already started is a deterministic repeat of that restart.
    enum Plan {
        Run(Vec<usize>, Box<Rng>),
        Repeat(usize, Vec<usize>),
    }
    let mut by_start: HashMap<Vec<usize>, usize> = HashMap::new();
    let mut plans = Vec::with_capacity(s.restarts);
    for r in 0..s.restarts {
        let mut rng = rng::stream(s.seed, r as u64);
        let init = match s.init {
            Init::Mixed if r % 2 == 0 => Init::KmeansPlusPlus,
            Init::Mixed => Init::Random,
            other => other,
        };
        let start = match init {
            Init::KmeansPlusPlus => kmeanspp_start(experts, k, &mut rng),
            Init::Random => random_start(m, k, &mut rng),
            _ => Vec::new(),
        };
        if !start.is_empty() {
            let mut key = start.clone();
            key.sort_unstable();
            if let Some(&prev) = by_start.get(&key) {
                plans.push(Plan::Repeat(prev, start));
                continue;
            }
            by_start.insert(key, r);
        }
        plans.push(Plan::Run(start, Box::new(rng)));
    }
    let run_one = |start: Vec<usize>,
                   mut rng: Rng,
                   memo: &mut MStep,
                   known: &[(usize, Arc<EmRun>)]|
     -> EmRun {
        if start.is_empty() {
            let mut z = vec![0.0; m * k];
            for i in 0..m {
                let row = &mut z[i * k..(i + 1) * k];
                row.iter_mut().for_each(|x| *x = rng::uniform(&mut rng));
                let sum: f64 = row.iter().sum();
                if sum > 0.0 {
                    row.iter_mut().for_each(|x| *x /= sum);
                } else {
                    row.iter_mut().for_each(|x| *x = 1.0 / k as f64);
                }
            }
            let (weights, alpha) = memo.step(experts, &z, k, s, None);
            run_from(experts, weights, alpha, Vec::new(), s, memo, known)
        } else {
            let weights = start
                .iter()
                .map(|&i| experts[i].individual_weights.clone())
                .collect();
            let alpha = vec![1.0 / k as f64; k];
            run_from(experts, weights, alpha, start, s, memo, known)
        }
    };
    // The distinct restarts. Soft restarts share nothing but the experts' memos (a pure
    // function's) and the end points of restarts more than JOIN_LAG earlier, so they run in
    // parallel and give the same runs for any thread count; hard M-steps go through the shared
    // group cache, so hard EM runs them in order (and never joins).
    let todo: Vec<(usize, Vec<usize>, Rng)> = plans
        .iter_mut()
        .enumerate()
        .filter_map(|(r, p)| match p {
            Plan::Run(start, rng) => Some((r, std::mem::take(start), (**rng).clone())),
            Plan::Repeat(..) => None,
        })
        .collect();
    let (mut solves, mut hits) = (0, 0);
    let mut done: Vec<Option<EmRun>> = (0..s.restarts).map(|_| None).collect();
    if s.hard {
        let mut memo = MStep {
            simplex,
            cache,
            solves: 0,
            hits: 0,
        };
        for (r, start, rng) in todo {
            done[r] = Some(run_one(start, rng, &mut memo, &[]));
        }
        solves += memo.solves;
        hits += memo.hits;
    } else {
        // Distinct restart t may join the converged end points of distinct restarts before
        // t − JOIN_LAG (in restart order), whatever thread ran them: a worker that takes t
        // waits until those are done (`parallel::map` hands the indices out in increasing
        // order, so the least unfinished one never waits), so every run, and the outcome, is
        // the same for any thread count, with no barrier between groups of restarts.
        let n = todo.len();
        let state = Mutex::new(Finished {
            ends: (0..n).map(|_| None).collect(),
            done_prefix: 0,
            failed: false,
        });
        let ready = Condvar::new();
        let out = crate::base::parallel::map(n, s.threads, |t| {
            // A panicking run must not leave the workers that wait for it waiting forever.
            let alarm = PanicAlarm {
                state: &state,
                ready: &ready,
            };
            let need = t.saturating_sub(JOIN_LAG);
            let known: Vec<(usize, Arc<EmRun>)> = {
                let mut st = state.lock().unwrap_or_else(|e| e.into_inner());
                // After a panic elsewhere nothing waits (the panic is re-raised at the end).
                while st.done_prefix < need && !st.failed {
                    st = ready.wait(st).unwrap_or_else(|e| e.into_inner());
                }
                st.ends[..need]
                    .iter()
                    .zip(&todo)
                    .filter_map(|(end, (r, _, _))| end.clone().flatten().map(|e| (*r, e)))
                    .collect()
            };
            let (_, start, rng) = &todo[t];
            let mut local = GroupCache::new();
            let mut memo = MStep {
                simplex,
                cache: &mut local,
                solves: 0,
                hits: 0,
            };
            let run = run_one(start.clone(), rng.clone(), &mut memo, &known);
            let mut st = state.lock().unwrap_or_else(|e| e.into_inner());
            st.ends[t] =
                Some((run.converged && run.joined.is_none()).then(|| Arc::new(run.clone())));
            while st.done_prefix < n && st.ends[st.done_prefix].is_some() {
                st.done_prefix += 1;
            }
            drop(st);
            drop(alarm);
            ready.notify_all();
            (run, memo.solves, memo.hits)
        });
        for ((r, _, _), (run, sv, h)) in todo.iter().zip(out) {
            solves += sv;
            hits += h;
            done[*r] = Some(run);
        }
    }
    let mut runs: Vec<EmRun> = Vec::with_capacity(s.restarts);
    let mut repeated = 0;
    for (r, p) in plans.into_iter().enumerate() {
        match p {
            Plan::Run(..) => runs.push(done[r].take().expect("every distinct restart ran")),
            Plan::Repeat(prev, start) => {
                repeated += 1;
                let mut run = runs[prev].clone();
                run.start = start;
                runs.push(run);
            }
        }
    }
    let mut best = 0;
    for (r, run) in runs.iter().enumerate() {
        if run.score > runs[best].score {
            best = r;
        }
    }
    Ok(EmResult {
        scores: runs.iter().map(|r| r.score).collect(),
        converged_restarts: runs.iter().filter(|r| r.converged).count(),
        repeated_restarts: repeated,
        joined_restarts: runs.iter().filter(|r| r.joined.is_some()).count(),
        mstep_solves: solves,
        mstep_hits: hits,
        best_restart: best,
        best: runs.swap_remove(best),
    })
}

/// EM iterations from intentions `weights` and priors `alpha`.
fn run_from(
    experts: &[Expert],
    mut weights: Vec<Vec<f64>>,
    mut alpha: Vec<f64>,
    start: Vec<usize>,
    s: &EmSettings,
    memo: &mut MStep,
    known: &[(usize, Arc<EmRun>)],
) -> EmRun {
    let (m, k) = (experts.len(), weights.len());
    let mut prev: Option<Vec<f64>> = None;
    let mut iterations = 0;
    let mut converged = false;
    let mut reseeds = 0;
    let mut losses = loss_matrix(experts, &weights);
    let mut z = e_step(&losses, &alpha, m, k, s);
    loop {
        if let Some(p) = &prev {
            let dz = z
                .iter()
                .zip(p)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            if dz <= s.tol {
                converged = true;
                break;
            }
        }
        if iterations >= s.max_iter {
            break;
        }
        iterations += 1;
        // Re-seed clusters that have emptied.
        let mut reseeded = false;
        for j in 0..k {
            let mass: f64 = (0..m).map(|i| z[i * k + j]).sum();
            let leads = (0..m).any(|i| {
                let row = &z[i * k..(i + 1) * k];
                (0..k).all(|h| row[h] < row[j] || (row[h] == row[j] && h >= j))
            });
            if mass < MIN_MASS && !leads {
                let worst = (0..m)
                    .max_by(|&a, &b| {
                        row_min(&losses, a, k)
                            .total_cmp(&row_min(&losses, b, k))
                            .then(b.cmp(&a))
                    })
                    .unwrap_or(0);
                weights[j] = experts[worst].individual_weights.clone();
                alpha[j] = 1.0 / k as f64;
                losses = loss_matrix(experts, &weights);
                reseeds += 1;
                reseeded = true;
            }
        }
        if reseeded {
            z = e_step(&losses, &alpha, m, k, s);
        }
        let (w, a) = memo.step(experts, &z, k, s, Some(&weights));
        weights = w;
        alpha = a;
        prev = Some(z);
        losses = loss_matrix(experts, &weights);
        z = e_step(&losses, &alpha, m, k, s);
        if let Some((r, end)) = known
            .iter()
            .find(|(_, e)| near(&weights, &alpha, &e.weights, &e.alpha))
        {
            return EmRun {
                start,
                joined: Some(*r),
                ..EmRun::clone(end)
            };
        }
    }
    let log_r = log_r(&losses, &alpha, m, k, s);
    let hard_loss: f64 = (0..m).map(|i| row_min(&losses, i, k)).sum();
    let norms: Option<f64> = experts.iter().map(|e| e.log_normaliser).sum();
    let eq11 = eq11_log_r(&losses, &alpha, m, k);
    let mixture: f64 = (0..m).map(|i| lse(&eq11[i * k..(i + 1) * k])).sum();
    let log_likelihood = norms.map(|c| c + mixture);
    let score = match (s.likelihood, s.hard) {
        (Likelihood::Eq11, false) => mixture,
        (Likelihood::Eq11, true) => (0..m)
            .map(|i| {
                log_r[i * k..(i + 1) * k]
                    .iter()
                    .copied()
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .sum(),
        (Likelihood::Authors, _) => -hard_loss,
    };
    EmRun {
        z,
        weights,
        alpha,
        losses,
        score: if score.is_nan() {
            f64::NEG_INFINITY
        } else {
            score
        },
        log_likelihood,
        hard_loss,
        iterations,
        converged,
        reseeds,
        start,
        joined: None,
    }
}

/// Whether the intentions (ω, α) are within [`JOIN_TOL`] of (ω', α'), each cluster matched to
/// the nearest unmatched one (greedy: a match found is a true bound; a miss only costs time).
fn near(w: &[Vec<f64>], a: &[f64], w2: &[Vec<f64>], a2: &[f64]) -> bool {
    let mut used = vec![false; w2.len()];
    for (wj, aj) in w.iter().zip(a) {
        let dist = |h: usize| {
            w2[h]
                .iter()
                .zip(wj)
                .map(|(x, y)| (x - y).abs())
                .fold((a2[h] - aj).abs(), f64::max)
        };
        let best = (0..w2.len())
            .filter(|&h| !used[h])
            .min_by(|&x, &y| dist(x).total_cmp(&dist(y)));
        match best {
            Some(h) if dist(h) <= JOIN_TOL => used[h] = true,
            _ => return false,
        }
    }
    true
}

/// k distinct experts drawn uniformly.
fn random_start(m: usize, k: usize, rng: &mut Rng) -> Vec<usize> {
    let mut pool: Vec<usize> = (0..m).collect();
    let mut out = Vec::with_capacity(k);
    for _ in 0..k.min(m) {
        let t = rng::index(rng, pool.len());
        out.push(pool.swap_remove(t));
    }
    out
}

/// k-means++ on the individual ω̂_i (D² sampling; distinct experts).
fn kmeanspp_start(experts: &[Expert], k: usize, rng: &mut Rng) -> Vec<usize> {
    let points: Vec<&[f64]> = experts
        .iter()
        .map(|e| e.individual_weights.as_slice())
        .collect();
    super::kmeans::plus_plus(&points, k, rng)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setting_name(e: Error) -> String {
        match e {
            Error::Setting { name, .. } => name,
            other => panic!("expected Error::Setting, got {other:?}"),
        }
    }

    #[test]
    fn em_refuses_settings_out_of_range() {
        let ok = EmSettings::default();
        assert!(ok.validate().is_ok());
        let zero = EmSettings {
            restarts: 0,
            ..ok.clone()
        };
        assert_eq!(setting_name(zero.validate().unwrap_err()), "restarts");
        for lambda in [0.0, -0.5, f64::NAN, f64::INFINITY] {
            let s = EmSettings {
                lambda,
                ..ok.clone()
            };
            assert_eq!(
                setting_name(s.validate().unwrap_err()),
                "lambda",
                "λ = {lambda}"
            );
        }
        let s = EmSettings {
            tol: f64::NAN,
            ..ok.clone()
        };
        assert_eq!(setting_name(s.validate().unwrap_err()), "em.tol");
        // em() itself cannot run zero restarts.
        let e = em(
            &[],
            1,
            &zero,
            &SimplexSettings::default(),
            &mut GroupCache::new(),
        );
        assert_eq!(setting_name(e.unwrap_err()), "restarts");
    }

    #[test]
    fn lse_is_stable_for_large_and_infinite_entries() {
        assert!((lse(&[1000.0, 1000.0]) - (1000.0 + 2f64.ln())).abs() < 1e-12);
        assert_eq!(
            lse(&[f64::NEG_INFINITY, f64::NEG_INFINITY]),
            f64::NEG_INFINITY
        );
        assert!((lse(&[-1e4, 0.0]) - 0.0).abs() < 1e-12);
    }
}
