use regimewatch::como::{
    operator::Operator,
    random::{Random, Stream},
    simulate::{Carry, World, DAYS},
};
use std::time::Instant;
use regimewatch::gradient::Jacobians;
use regimewatch::girl;

fn irl(jac: Vec<f64>, n: usize) -> Vec<f64> {
    let j = Jacobians::new("x", n, 6, 3, jac).unwrap();
    let sol = girl::solve(&j, &girl::Settings::default()).unwrap();
    sol.weights
}

/// OLS of y on x (n x 6) -> theta, sigma
fn ols(x: &[f64], y: &[f64]) -> ([f64; 6], f64) {
    let n = y.len();
    let mut a = [[0.0; 7]; 6];
    for k in 0..n { for i in 0..6 { for j in 0..6 { a[i][j] += x[k*6+i]*x[k*6+j]; } a[i][6] += x[k*6+i]*y[k]; } }
    // gaussian elimination
    for c in 0..6 { let p = a[c][c]; for j in c..7 { a[c][j] /= p; } for r in 0..6 { if r != c { let f = a[r][c]; for j in c..7 { a[r][j] -= f*a[c][j]; } } } }
    let th: [f64; 6] = std::array::from_fn(|i| a[i][6]);
    let mut ss = 0.0; for k in 0..n { let m: f64 = (0..6).map(|i| th[i]*x[k*6+i]).sum(); ss += (y[k]-m).powi(2); }
    (th, (ss / n as f64).sqrt())
}


fn stats(x: &[f64]) -> String {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let s = (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0)).sqrt();
    let mut y = x.to_vec();
    y.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let q = |p: f64| y[((n - 1.0) * p) as usize];
    format!("mean {m:.3} std {s:.3} min {:.3} q25 {:.3} q50 {:.3} q75 {:.3} max {:.3}", y[0], q(0.25), q(0.5), q(0.75), y[y.len() - 1])
}

struct Batch {
    n: usize,
    x: Vec<f64>,    // n*365*6
    eps: Vec<f64>,  // n*365
    phi: Vec<f64>,  // n*365*3
    level: Vec<f64>,
    release: Vec<f64>,
    inflow: Vec<f64>,
    bound: usize,
}

fn simulate(world: &World, op: &Operator, chains: usize, years: usize, inflow: &[f64], noise: &[f64]) -> Batch {
    let d_max = world.demand_max();
    let n = chains * years;
    let mut b = Batch { n, x: Vec::with_capacity(n * DAYS * 6), eps: Vec::with_capacity(n * DAYS), phi: Vec::with_capacity(n * DAYS * 3), level: vec![], release: vec![], inflow: vec![], bound: 0 };
    let per_chain = (years + 1) * DAYS;
    for c in 0..chains {
        let q = &inflow[c * per_chain..(c + 1) * per_chain];
        let e = &noise[c * per_chain..(c + 1) * per_chain];
        let mut carry = Carry::calm(0.4, q[0]);
        world.run_year(op, &q[..DAYS], &e[..DAYS], &mut carry, d_max, |_| {});
        for y in 1..=years {
            let r = y * DAYS..(y + 1) * DAYS;
            world.run_year(op, &q[r.clone()], &e[r], &mut carry, d_max, |d| {
                b.x.extend_from_slice(&d.x);
                b.eps.push((d.decision - op.mean_decision(&d.x)) / op.sigma);
                b.phi.extend_from_slice(&d.features);
                b.level.push(d.state[0]);
                b.release.push(d.release);
                b.inflow.push(d.inflow);
                if d.bound { b.bound += 1; }
            });
        }
    }
    b
}

/// per-episode jacobians n x 6 x 3 with variance-minimising baseline; score = x*eps/sigma
fn gpomdp(n: usize, x: &[f64], resid: &[f64], phi: &[f64], gamma: f64) -> Vec<f64> {
    let p = 6;
    let mut c = vec![0.0; n * DAYS * p];
    for i in 0..n {
        let mut acc = [0.0; 6];
        for t in 0..DAYS {
            let k = i * DAYS + t;
            for u in 0..p { acc[u] += x[k * p + u] * resid[k]; c[k * p + u] = acc[u]; }
        }
    }
    let mut base = vec![0.0; DAYS * p * 3];
    for t in 0..DAYS {
        for u in 0..p {
            let (mut num, mut den) = ([0.0; 3], 0.0);
            for i in 0..n {
                let k = i * DAYS + t;
                let c2 = c[k * p + u] * c[k * p + u];
                den += c2;
                for f in 0..3 { num[f] += c2 * phi[k * 3 + f]; }
            }
            for f in 0..3 { base[(t * p + u) * 3 + f] = if den > 0.0 { num[f] / den } else { 0.0 }; }
        }
    }
    let mut jac = vec![0.0; n * p * 3];
    for i in 0..n {
        let mut g = 1.0;
        for t in 0..DAYS {
            let k = i * DAYS + t;
            for u in 0..p {
                for f in 0..3 {
                    jac[(i * p + u) * 3 + f] += g * c[k * p + u] * (phi[k * 3 + f] - base[(t * p + u) * 3 + f]);
                }
            }
            g *= gamma;
        }
    }
    jac
}

fn optimise(world: &World, w: [f64; 3], sigma: f64, chains: usize, years: usize, seed: u64) -> (Operator, f64, f64) {
    let per_chain = (years + 1) * DAYS;
    let mut rq = Random::new(seed, Stream::TrainingInflow);
    let mut inflow = Vec::new();
    for _ in 0..chains { inflow.extend(world.inflow.generate(years + 1, &mut rq)); }
    let mut rn = Random::new(seed, Stream::TrainingOperator);
    let noise: Vec<f64> = (0..chains * per_chain).map(|_| rn.normal()).collect();
    let mut op = Operator { theta: [400.0, 500.0, 0.0, 0.0, 0.0, -200.0], sigma };
    let (mut m, mut v) = ([0.0; 6], [0.0; 6]);
    let (b1, b2) = (0.9, 0.999);
    let (mut gn, mut se) = (0.0, 0.0);
    for it in 0..300 {
        let b = simulate(world, &op, chains, years, &inflow, &noise);
        let resid: Vec<f64> = b.eps.iter().map(|e| e / sigma).collect();
        let jac = gpomdp(b.n, &b.x, &resid, &b.phi, 0.9999);
        let n = b.n;
        let gi: Vec<[f64; 6]> = (0..n).map(|i| { let mut g = [0.0; 6]; for u in 0..6 { for f in 0..3 { g[u] += jac[(i * 6 + u) * 3 + f] * w[f]; } } g }).collect();
        let mut g = [0.0; 6];
        for x in &gi { for u in 0..6 { g[u] += x[u] / n as f64; } }
        let mut var = 0.0;
        for x in &gi { for u in 0..6 { var += (x[u] - g[u]).powi(2) / (n as f64 - 1.0); } }
        se = (var / n as f64).sqrt();
        gn = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        if it % 50 == 0 || gn < 0.05 * se {
            let ret: f64 = (0..n).map(|i| (0..DAYS).map(|t| (0..3).map(|f| w[f] * b.phi[(i * DAYS + t) * 3 + f]).sum::<f64>()).sum::<f64>()).sum::<f64>() / n as f64;
            println!("it {it} J {ret:.3} |g| {gn:.4} se {se:.4} theta {:?} bound {:.4}", op.theta.map(|x| (x * 10.0).round() / 10.0), b.bound as f64 / (n * DAYS) as f64);
        }
        if gn < 0.05 * se { break; }
        let lr = std::env::var("LR").ok().and_then(|s| s.parse().ok()).unwrap_or(1.0) / (1.0 + it as f64 / 100.0);
        for u in 0..6 {
            m[u] = b1 * m[u] + (1.0 - b1) * g[u];
            v[u] = b2 * v[u] + (1.0 - b2) * g[u] * g[u];
            let mh = m[u] / (1.0 - b1.powi(it + 1));
            let vh = v[u] / (1.0 - b2.powi(it + 1));
            op.theta[u] += lr * mh / (vh.sqrt() + 1e-12);
        }
    }
    (op, gn, se)
}

#[test]
fn scratch() {
    let world = World::default();
    let sigma: f64 = std::env::var("SIGMA").ok().and_then(|s| s.parse().ok()).unwrap_or(15.0);
    let regimes = [[0.05, 0.70, 0.25], [0.10, 0.81, 0.09], [0.47, 0.33, 0.20], [0.00, 0.94, 0.06], [0.41, 0.00, 0.59]];
    for w in regimes {
        let t0 = Instant::now();
        let (op, gn, se) = optimise(&world, w, sigma, 10, 20, 7);
        println!("w {w:?} theta {:?} |g| {gn:.4} se {se:.4} in {:?}", op.theta, t0.elapsed());
        // evaluate on fresh years
        let mut rq = Random::new(99, Stream::HistoryInflow);
        let inflow = world.inflow.generate(66, &mut rq);
        let mut rn = Random::new(99, Stream::HistoryOperator);
        let noise: Vec<f64> = (0..66 * DAYS).map(|_| rn.normal()).collect();
        let b = simulate(&world, &op, 1, 65, &inflow, &noise);
        println!("  level {}", stats(&b.level));
        println!("  release {}", stats(&b.release));
        println!("  inflow {}", stats(&b.inflow));
        let mut monthly = [0.0; 12];
        for (i, v) in b.level.iter().enumerate() { monthly[((i % 365) * 12 / 365).min(11)] += v / (65.0 * 30.4); }
        println!("  level by month {:?} bound {:.4}", monthly.map(|x| (x * 100.0).round() / 100.0), b.bound as f64 / b.level.len() as f64);
        for ny in [5usize, 15, 30, 65] {
            let n = ny;
            let sl = n * DAYS;
            let resid: Vec<f64> = b.eps[..sl].iter().map(|e| e / sigma).collect();
            let jac = gpomdp(n, &b.x[..sl * 6], &resid, &b.phi[..sl * 3], 0.9999);
            let w_oracle = irl(jac, n);
            let (th, sh) = ols(&b.x[..sl * 6], &b.release[..sl]);
            let resid: Vec<f64> = (0..sl).map(|k| (b.release[k] - (0..6).map(|i| th[i] * b.x[k * 6 + i]).sum::<f64>()) / (sh * sh)).collect();
            let jac = gpomdp(n, &b.x[..sl * 6], &resid, &b.phi[..sl * 3], 0.9999);
            let w_bc = irl(jac, n);
            println!("  {ny} years: oracle {:?} bc {:?} (bc sigma {sh:.1}, theta {:?})", w_oracle.iter().map(|x| (x*100.0).round()/100.0).collect::<Vec<_>>(), w_bc.iter().map(|x| (x*100.0).round()/100.0).collect::<Vec<_>>(), th.map(|x| x.round()));
        }
    }
}
