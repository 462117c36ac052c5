//! Limited-memory BFGS with Armijo backtracking and early stopping on a held-out loss: the
//! optimiser of the MLP's behavioural cloning ([`super::mlp`]).
//!
//! Each iteration takes the two-loop recursion's direction d = −H∇L (H from the last `memory`
//! pairs s = θ' − θ, y = ∇L' − ∇L with sᵀy > 1e-12·‖s‖‖y‖, scaled by γ₀ = sᵀy/yᵀy), restarts
//! from steepest descent when d is not a descent direction, and halves the step from 1 until
//! L(θ + t·d) ≤ L(θ) + 1e-4·t·∇Lᵀd (at most 40 halvings). It stops at `max_iter` iterations,
//! when max|∇L| < `tol`, when no step is accepted, or — with a held-out loss — when that loss
//! has not improved for `patience` iterations; the answer is then the iterate of the best
//! held-out loss (else the last). Inner products are summed left to right, so a run is
//! reproducible bit for bit.

/// When the iterations stop.
#[derive(Clone, Debug, PartialEq)]
pub struct LbfgsSettings {
    /// Iteration cap.
    pub max_iter: usize,
    /// Stop when max|∇L| < tol.
    pub tol: f64,
    /// Pairs (s, y) kept.
    pub memory: usize,
    /// Iterations without a better held-out loss before stopping early.
    pub patience: usize,
}

/// What the iterations gave.
#[derive(Clone, Debug, PartialEq)]
pub struct LbfgsOutcome {
    /// The answer: the iterate of the best held-out loss, or the last without one.
    pub theta: Vec<f64>,
    /// Iterations taken, and the one whose iterate is the answer.
    pub iterations: usize,
    pub best_iteration: usize,
    /// The training loss after every iteration (the start first), and the held-out loss.
    pub train_loss: Vec<f64>,
    pub held_out_loss: Vec<f64>,
    /// `max-iter`, `tolerance`, `line-search` or `early-stop`.
    pub stop: &'static str,
}

/// Σ a_i b_i, summed left to right.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// y += α x.
fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// Minimises `objective(θ, grad)` (the loss; with `Some(grad)` also its gradient, written into
/// `grad`) from `theta0`, stopping early on `held(θ)` (the held-out loss, `None` without one).
pub fn minimize(
    theta0: Vec<f64>,
    objective: impl Fn(&[f64], Option<&mut [f64]>) -> f64,
    held: impl Fn(&[f64]) -> Option<f64>,
    settings: &LbfgsSettings,
) -> LbfgsOutcome {
    let d = theta0.len();
    let mut theta = theta0;
    let mut grad = vec![0.0; d];
    let mut loss = objective(&theta, Some(&mut grad));
    let mut train_loss = vec![loss];
    let mut held_out_loss = Vec::new();
    let mut best = (f64::INFINITY, 0usize, theta.clone());
    if let Some(h) = held(&theta) {
        held_out_loss.push(h);
        best.0 = h;
    }
    let m = settings.memory;
    let mut s_hist: Vec<Vec<f64>> = Vec::with_capacity(m);
    let mut y_hist: Vec<Vec<f64>> = Vec::with_capacity(m);
    let mut rho: Vec<f64> = Vec::with_capacity(m);
    let mut alpha = vec![0.0; m];
    let mut dir = vec![0.0; d];
    let mut trial = vec![0.0; d];
    let mut grad_new = vec![0.0; d];
    let mut iterations = 0;
    let mut stop = "max-iter";
    while iterations < settings.max_iter {
        let gmax = grad.iter().map(|g| g.abs()).fold(0.0, f64::max);
        if gmax < settings.tol {
            stop = "tolerance";
            break;
        }
        // Two-loop recursion: dir = −H∇L.
        dir.copy_from_slice(&grad);
        for i in (0..s_hist.len()).rev() {
            alpha[i] = rho[i] * dot(&s_hist[i], &dir);
            axpy(-alpha[i], &y_hist[i], &mut dir);
        }
        let gamma0 = match (s_hist.last(), y_hist.last()) {
            (Some(s), Some(y)) => dot(s, y) / dot(y, y),
            _ => 1.0 / grad.iter().map(|g| g * g).sum::<f64>().sqrt().max(1e-300),
        };
        dir.iter_mut().for_each(|v| *v *= gamma0);
        for i in 0..s_hist.len() {
            let b = rho[i] * dot(&y_hist[i], &dir);
            axpy(alpha[i] - b, &s_hist[i], &mut dir);
        }
        dir.iter_mut().for_each(|v| *v = -*v);
        let mut slope = dot(&dir, &grad);
        if !(slope < 0.0) {
            // Not a descent direction: restart from steepest descent.
            s_hist.clear();
            y_hist.clear();
            rho.clear();
            let gn = grad.iter().map(|g| g * g).sum::<f64>().sqrt().max(1e-300);
            for (dv, g) in dir.iter_mut().zip(&grad) {
                *dv = -g / gn;
            }
            slope = dot(&dir, &grad);
        }
        let mut step = 1.0;
        let mut accepted = false;
        for _ in 0..40 {
            for ((tr, th), dv) in trial.iter_mut().zip(&theta).zip(&dir) {
                *tr = th + step * dv;
            }
            let f = objective(&trial, None);
            if f <= loss + 1e-4 * step * slope {
                accepted = true;
                break;
            }
            step *= 0.5;
        }
        if !accepted {
            stop = "line-search";
            break;
        }
        iterations += 1;
        let new_loss = objective(&trial, Some(&mut grad_new));
        let s: Vec<f64> = trial.iter().zip(&theta).map(|(a, b)| a - b).collect();
        let y: Vec<f64> = grad_new.iter().zip(&grad).map(|(a, b)| a - b).collect();
        let sy = dot(&s, &y);
        if sy > 1e-12 * dot(&s, &s).sqrt() * dot(&y, &y).sqrt() {
            if s_hist.len() == m {
                s_hist.remove(0);
                y_hist.remove(0);
                rho.remove(0);
            }
            s_hist.push(s);
            y_hist.push(y);
            rho.push(1.0 / sy);
        }
        std::mem::swap(&mut theta, &mut trial);
        std::mem::swap(&mut grad, &mut grad_new);
        loss = new_loss;
        train_loss.push(loss);
        if let Some(h) = held(&theta) {
            held_out_loss.push(h);
            if h < best.0 {
                best = (h, iterations, theta.clone());
            } else if iterations - best.1 >= settings.patience {
                stop = "early-stop";
                break;
            }
        }
    }
    let best_iteration = if held_out_loss.is_empty() {
        theta.clone_into(&mut best.2);
        iterations
    } else {
        best.1
    };
    LbfgsOutcome {
        theta: best.2,
        iterations,
        best_iteration,
        train_loss,
        held_out_loss,
        stop,
    }
}
