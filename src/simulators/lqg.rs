//! Linear–quadratic–Gaussian (LQG) test problems with closed-form feature expectations: the
//! ground truth for the Σ-GIRL pipeline (an expert whose optimal policy, Jacobian and reward
//! weights are known exactly).
//!
//! Dynamics s_{t+1} = A s_t + B a_t + σ_w ξ_t, s_0 ~ N(0, σ_0² I); policy a_t = K s_t + b +
//! σ ε_t (the linear-Gaussian class of [`crate::policy::LinearGaussian`]); features
//! φ(s, a) = (−s_1², …, −s_ds², −‖a‖²), q = ds + 1; episodes of L steps, discount γ.
//!
//! At b = 0 the state stays centred and, with ρ = A + BK, its covariance evolves as
//! P_0 = σ_0² I, P_{t+1} = ρ P_t ρᵀ + σ² BBᵀ + σ_w² I, so
//!
//! ```text
//! ψ_j(K) = −Σ_{t<L} γ^t (P_t)_jj,     ψ_a(K) = −Σ_{t<L} γ^t (tr(K P_t Kᵀ) + da σ²).
//! ```
//!
//! The expert for weights ω uses the *stationary* gain K*(ω) = argmax_K ωᵀψ(K) for this L
//! and γ (found by Newton's method on the closed form), not the infinite-horizon Riccati gain,
//! which is not optimal for short episodes. ψ is even in b, so b = 0 is stationary and the
//! true Jacobian's bias rows vanish.

use serde::{Deserialize, Serialize};

use crate::base::rng;
use crate::data::{Actions, Dataset, Episode};
use crate::error::{Error, Result};
use crate::policy::LinearGaussian;

/// An LQG problem.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Lqg {
    pub state_dim: usize,
    pub action_dim: usize,
    /// A, ds×ds row-major.
    pub a: Vec<f64>,
    /// B, ds×da row-major.
    pub b: Vec<f64>,
    /// Transition noise σ_w.
    pub noise_std: f64,
    /// Initial state spread σ_0.
    pub init_std: f64,
    /// Policy noise σ.
    pub policy_std: f64,
    /// Episode length L.
    pub horizon: usize,
    pub gamma: f64,
}

fn matmul(x: &[f64], y: &[f64], r: usize, k: usize, c: usize) -> Vec<f64> {
    let mut out = vec![0.0; r * c];
    for i in 0..r {
        for l in 0..k {
            let xil = x[i * k + l];
            for j in 0..c {
                out[i * c + j] += xil * y[l * c + j];
            }
        }
    }
    out
}

fn transpose(x: &[f64], r: usize, c: usize) -> Vec<f64> {
    let mut out = vec![0.0; r * c];
    for i in 0..r {
        for j in 0..c {
            out[j * r + i] = x[i * c + j];
        }
    }
    out
}

impl Lqg {
    /// A one-dimensional problem with an unstable open loop: s' = 1.2 s + a + 0.01 ξ,
    /// σ = 1, σ_0 = 0.1, L = 20, γ = 0.9 (chosen among scanned designs for the best
    /// signal-to-noise ratio of the G(PO)MDP Jacobian; see docs/algorithms.md).
    pub fn scalar() -> Self {
        Lqg {
            state_dim: 1,
            action_dim: 1,
            a: vec![1.2],
            b: vec![1.0],
            noise_std: 0.01,
            init_std: 0.1,
            policy_std: 1.0,
            horizon: 20,
            gamma: 0.9,
        }
    }

    /// A two-dimensional problem with coupled dynamics and two actions (d = 6, q = 3).
    pub fn planar() -> Self {
        Lqg {
            state_dim: 2,
            action_dim: 2,
            a: vec![1.2, 0.2, 0.0, 1.02],
            b: vec![1.0, 0.0, 0.3, 1.0],
            noise_std: 0.3,
            init_std: 1.0,
            policy_std: 1.0,
            horizon: 20,
            gamma: 0.9,
        }
    }

    /// Number of features q = ds + 1.
    pub fn n_features(&self) -> usize {
        self.state_dim + 1
    }

    /// Closed-form feature expectations ψ(K) at b = 0; K is da×ds row-major.
    pub fn feature_expectations(&self, k: &[f64]) -> Vec<f64> {
        let (ds, da) = (self.state_dim, self.action_dim);
        let bk = matmul(&self.b, k, ds, da, ds);
        let rho: Vec<f64> = self.a.iter().zip(&bk).map(|(x, y)| x + y).collect();
        let rho_t = transpose(&rho, ds, ds);
        let bbt = matmul(&self.b, &transpose(&self.b, ds, da), ds, da, ds);
        let kt = transpose(k, da, ds);
        let s2 = self.policy_std * self.policy_std;
        let mut p = vec![0.0; ds * ds];
        for i in 0..ds {
            p[i * ds + i] = self.init_std * self.init_std;
        }
        let mut psi = vec![0.0; ds + 1];
        let mut disc = 1.0;
        for _ in 0..self.horizon {
            for j in 0..ds {
                psi[j] -= disc * p[j * ds + j];
            }
            let kpk = matmul(&matmul(k, &p, da, ds, ds), &kt, da, ds, da);
            let tr: f64 = (0..da).map(|i| kpk[i * da + i]).sum();
            psi[ds] -= disc * (tr + da as f64 * s2);
            let mut next = matmul(&matmul(&rho, &p, ds, ds, ds), &rho_t, ds, ds, ds);
            for i in 0..ds {
                for j in 0..ds {
                    next[i * ds + j] += s2 * bbt[i * ds + j];
                }
                next[i * ds + i] += self.noise_std * self.noise_std;
            }
            p = next;
            disc *= self.gamma;
        }
        psi
    }

    /// The true Jacobian ∇θψ (d×q row-major, d = (ds+1)·da in the
    /// [`LinearGaussian`] parameter order) at gain K and b = 0, by central differences of the
    /// closed form (relative error ~1e-10); the bias rows are exactly zero.
    pub fn jacobian(&self, k: &[f64]) -> Vec<f64> {
        let (ds, da) = (self.state_dim, self.action_dim);
        let q = self.n_features();
        let d = (ds + 1) * da;
        let mut jac = vec![0.0; d * q];
        let h = 1e-5;
        for i in 0..ds {
            for j in 0..da {
                // θ_{i,j} (state i, action j) is K_{j,i}.
                let mut kp = k.to_vec();
                let mut km = k.to_vec();
                kp[j * ds + i] += h;
                km[j * ds + i] -= h;
                let fp = self.feature_expectations(&kp);
                let fm = self.feature_expectations(&km);
                for v in 0..q {
                    jac[(i * da + j) * q + v] = (fp[v] - fm[v]) / (2.0 * h);
                }
            }
        }
        jac
    }

    /// J(K) = ωᵀψ(K).
    pub fn value(&self, k: &[f64], w: &[f64]) -> f64 {
        self.feature_expectations(k)
            .iter()
            .zip(w)
            .map(|(a, b)| a * b)
            .sum()
    }

    /// The optimal stationary gain K*(ω) = argmax_K ωᵀψ(K), by damped Newton on finite
    /// differences of the closed form, from the dead-beat gain (ρ = A + BK ≈ 0, which keeps an
    /// unstable open loop from overflowing on long horizons); stops when ‖∇J‖∞ < 1e-9·|J| or
    /// when no step improves J at working precision.
    pub fn optimal_gain(&self, w: &[f64]) -> Result<Vec<f64>> {
        let (ds, da) = (self.state_dim, self.action_dim);
        if w.len() != self.n_features() {
            return Err(Error::Invalid(format!(
                "{} weights for {} LQG features",
                w.len(),
                self.n_features()
            )));
        }
        let m = ds * da;
        let mut k = self.deadbeat_gain();
        let f = |k: &[f64]| -self.value(k, w);
        for _ in 0..200 {
            let h = 1e-5;
            let f0 = f(&k);
            let mut g = vec![0.0; m];
            for i in 0..m {
                let mut kp = k.clone();
                let mut km = k.clone();
                kp[i] += h;
                km[i] -= h;
                g[i] = (f(&kp) - f(&km)) / (2.0 * h);
            }
            if g.iter().map(|x| x.abs()).fold(0.0, f64::max) < 1e-9 * f0.abs().max(1e-12) {
                return Ok(k);
            }
            let h2 = 1e-4;
            let mut hess = vec![0.0; m * m];
            for i in 0..m {
                for j in 0..m {
                    let e = |si: f64, sj: f64| {
                        let mut kk = k.clone();
                        kk[i] += si * h2;
                        kk[j] += sj * h2;
                        f(&kk)
                    };
                    hess[i * m + j] = (e(1.0, 1.0) - e(1.0, -1.0) - e(-1.0, 1.0) + e(-1.0, -1.0))
                        / (4.0 * h2 * h2);
                }
            }
            let mut step: Vec<f64> = g.iter().map(|x| -x).collect();
            let mut l = hess.clone();
            if crate::base::linalg::cholesky(&mut l, m).is_ok() {
                crate::base::linalg::cholesky_solve(&l, m, &mut step);
            }
            let slope: f64 = step.iter().zip(&g).map(|(a, b)| a * b).sum();
            let mut t = 1.0;
            loop {
                let trial: Vec<f64> = k.iter().zip(&step).map(|(a, s)| a + t * s).collect();
                if f(&trial) <= f0 + 1e-4 * t * slope {
                    k = trial;
                    break;
                }
                t *= 0.5;
                if t < 1e-12 {
                    return Ok(k);
                }
            }
        }
        Err(Error::Degenerate(
            "LQG optimal gain: Newton did not converge".into(),
        ))
    }

    /// K₀ = −(BᵀB + εI)⁻¹BᵀA, the least-squares dead-beat gain.
    fn deadbeat_gain(&self) -> Vec<f64> {
        let (ds, da) = (self.state_dim, self.action_dim);
        let bt = transpose(&self.b, ds, da);
        let mut btb = matmul(&bt, &self.b, da, ds, da);
        for i in 0..da {
            btb[i * da + i] += 1e-9;
        }
        let bta = matmul(&bt, &self.a, da, ds, ds);
        if crate::base::linalg::cholesky(&mut btb, da).is_err() {
            return vec![0.0; da * ds];
        }
        let mut k = vec![0.0; da * ds];
        for c in 0..ds {
            let mut col: Vec<f64> = (0..da).map(|r| bta[r * ds + c]).collect();
            crate::base::linalg::cholesky_solve(&btb, da, &mut col);
            for r in 0..da {
                k[r * ds + c] = -col[r];
            }
        }
        k
    }

    /// The linear-Gaussian policy a = K s + σ ε in [`LinearGaussian`] form.
    pub fn policy(&self, k: &[f64]) -> LinearGaussian {
        let (ds, da) = (self.state_dim, self.action_dim);
        let mut theta = vec![0.0; (ds + 1) * da];
        for i in 0..ds {
            for j in 0..da {
                theta[i * da + j] = k[j * ds + i];
            }
        }
        LinearGaussian::new(ds, da, theta, self.policy_std).expect("valid LQG policy")
    }

    /// `n` episodes of the policy with gain K, seeded.
    pub fn simulate(&self, k: &[f64], n: usize, seed: u64) -> Dataset {
        let (ds, da) = (self.state_dim, self.action_dim);
        let q = self.n_features();
        let mut rng = rng::seeded(seed);
        let mut episodes = Vec::with_capacity(n);
        for _ in 0..n {
            let mut s: Vec<f64> = (0..ds)
                .map(|_| self.init_std * rng::standard_normal(&mut rng))
                .collect();
            let mut states = Vec::with_capacity(self.horizon * ds);
            let mut actions = Vec::with_capacity(self.horizon * da);
            let mut feats = Vec::with_capacity(self.horizon * q);
            for _ in 0..self.horizon {
                let a: Vec<f64> = (0..da)
                    .map(|j| {
                        (0..ds).map(|i| k[j * ds + i] * s[i]).sum::<f64>()
                            + self.policy_std * rng::standard_normal(&mut rng)
                    })
                    .collect();
                states.extend_from_slice(&s);
                actions.extend_from_slice(&a);
                for x in &s {
                    feats.push(-x * x);
                }
                feats.push(-a.iter().map(|x| x * x).sum::<f64>());
                let next: Vec<f64> = (0..ds)
                    .map(|i| {
                        (0..ds).map(|l| self.a[i * ds + l] * s[l]).sum::<f64>()
                            + (0..da).map(|j| self.b[i * da + j] * a[j]).sum::<f64>()
                            + self.noise_std * rng::standard_normal(&mut rng)
                    })
                    .collect();
                s = next;
            }
            episodes.push(
                Episode::new(
                    "LQG simulation",
                    ds,
                    states,
                    Actions::Continuous {
                        dim: da,
                        values: actions,
                    },
                    q,
                    feats,
                )
                .expect("finite simulation"),
            );
        }
        let mut names: Vec<String> = (0..ds).map(|i| format!("state_cost_{i}")).collect();
        names.push("action_cost".into());
        Dataset::new(
            "LQG simulation",
            episodes,
            names,
            vec![],
            vec![],
            self.gamma,
        )
        .expect("consistent simulation")
    }
}
