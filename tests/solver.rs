//! The Σ-GIRL solver against brute force (a fine simplex grid), the KKT conditions, and a
//! 10-restart SLSQP run of the same objective (scipy, when available).

use regimewatch::base::rng;
use regimewatch::data::npy::write_f64;
use regimewatch::girl::{self, simplex, Problem, Settings, SimplexObjective};
use regimewatch::gradient::Jacobians;

/// Random per-episode Jacobians whose mean has a planted near-null direction, so the optimum
/// is interior for some seeds and on a face for others.
fn jacobians(n: usize, d: usize, q: usize, seed: u64) -> Jacobians {
    let mut r = rng::seeded(seed);
    let w: Vec<f64> = (0..q).map(|_| rng::uniform(&mut r) + 0.05).collect();
    let base: Vec<f64> = (0..d * q).map(|_| rng::standard_normal(&mut r)).collect();
    // Project each row of the base onto the complement of w (so the mean nearly kills w).
    let ww: f64 = w.iter().map(|x| x * x).sum();
    let mut mean = base.clone();
    for u in 0..d {
        let row = &mut mean[u * q..(u + 1) * q];
        let c: f64 = row.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>() / ww;
        for (x, wv) in row.iter_mut().zip(&w) {
            *x -= c * wv;
        }
    }
    let noise = 0.3 + rng::uniform(&mut r);
    let data: Vec<f64> = (0..n)
        .flat_map(|_| mean.clone())
        .map(|m| m + noise * rng::standard_normal(&mut r))
        .collect();
    Jacobians::new("test", n, d, q, data).unwrap()
}

fn grid_minimum(obj: &dyn SimplexObjective, q: usize) -> f64 {
    let n = match q {
        2 => 4000,
        3 => 150,
        _ => 40,
    };
    let mut best = f64::INFINITY;
    for p in simplex::grid_points(q, n) {
        let w: Vec<f64> = p.iter().map(|&k| k as f64 / n as f64).collect();
        best = best.min(obj.value(&w));
    }
    best
}

#[test]
fn global_minimum_beats_a_fine_grid_and_satisfies_kkt() {
    for q in 2..=4 {
        for seed in 0..6u64 {
            for &(n, d) in &[(8usize, 10usize), (40, 4)] {
                let jac = jacobians(n, d, q, 1000 * q as u64 + seed);
                let sol = girl::solve(&jac, &Settings::default()).unwrap();
                let problem = Problem::new(&jac, Default::default(), "t").unwrap();
                let grid = grid_minimum(&problem.objective, q);
                assert!(
                    sol.objective <= grid * (1.0 + 1e-12) + 1e-300,
                    "q={q} seed={seed} n={n}: {} > grid {grid}",
                    sol.objective
                );
                // |∇f_k − λ| relative to f: at sharp minima with tiny f (ill-conditioned
                // Hessians) the last digits of the gradient are rounding, hence 1e-4.
                assert!(
                    sol.diagnostics.kkt_residual < 1e-4,
                    "q={q} seed={seed} n={n}: KKT residual {} at {:?}, f={} ({:?}, {} starts, {} evals)",
                    sol.diagnostics.kkt_residual,
                    sol.weights,
                    sol.objective,
                    sol.status,
                    sol.diagnostics.starts,
                    sol.diagnostics.evaluations
                );
                assert!((sol.weights.iter().sum::<f64>() - 1.0).abs() < 1e-12);
                assert!(sol.weights.iter().all(|&w| w >= 0.0));
            }
        }
    }
}

#[test]
fn never_worse_than_ten_restart_slsqp() {
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/python/slsqp_sigma_girl.py"
    );
    let probe = std::process::Command::new("python3")
        .args(["-c", "import numpy, scipy"])
        .output();
    if !matches!(probe, Ok(ref o) if o.status.success()) {
        regimewatch::testkit::skip_notice(format_args!(
            "skipping: python3 with numpy and scipy is not available (pip install numpy scipy)"
        ));
        return;
    }
    let dir = std::env::temp_dir().join(format!("regimewatch-slsqp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut compared = 0;
    for q in 2..=4 {
        for seed in 0..4u64 {
            let (n, d) = (12, 6);
            let jac = jacobians(n, d, q, 77 + 10 * q as u64 + seed);
            let path = dir.join(format!("j{q}_{seed}.npy"));
            write_f64(&path, &[n, d, q], jac.as_slice()).unwrap();
            let out = std::process::Command::new("python3")
                .arg(script)
                .arg(&path)
                .arg(seed.to_string())
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            let slsqp = v["objective"].as_f64().unwrap();
            let w: Vec<f64> = v["weights"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            let sol = girl::solve(&jac, &Settings::default()).unwrap();
            // Same objective on both sides.
            let problem = Problem::new(&jac, Default::default(), "t").unwrap();
            let ours_at_theirs = problem.objective.value(&w);
            assert!(
                (ours_at_theirs - slsqp).abs() <= 1e-7 * slsqp.abs().max(1e-12),
                "objective mismatch: {ours_at_theirs} vs scipy {slsqp}"
            );
            assert!(
                sol.objective <= slsqp * (1.0 + 1e-9) + 1e-300,
                "q={q} seed={seed}: ours {} > SLSQP {slsqp}",
                sol.objective
            );
            compared += 1;
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    eprintln!("compared {compared} problems with 10-restart SLSQP");
}
