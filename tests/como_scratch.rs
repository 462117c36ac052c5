use regimewatch::como::{demand, inflow::InflowModel, random::{Random, Stream}};
fn stats(x: &[f64]) -> String {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let s = (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0)).sqrt();
    let mut y = x.to_vec();
    y.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let q = |p: f64| y[((n - 1.0) * p) as usize];
    format!("mean {m:.1} std {s:.1} min {:.1} q25 {:.1} q50 {:.1} q75 {:.1} max {:.1}", y[0], q(0.25), q(0.5), q(0.75), y[y.len() - 1])
}
#[test]
fn scratch() {
    let d: Vec<f64> = (0..65).flat_map(|_| demand::annual_demand()).collect();
    println!("demand {}", stats(&d));
    for seed in 0..6 {
        let mut rng = Random::new(seed, Stream::HistoryInflow);
        let q = InflowModel::default().generate(65, &mut rng);
        println!("inflow {}", stats(&q));
        let mut monthly = [0.0; 12];
        for (i, v) in q.iter().enumerate() { monthly[((i % 365) * 12 / 365).min(11)] += v / (65.0 * 30.4); }
        println!("{:?}", monthly.iter().map(|x| x.round()).collect::<Vec<_>>());
    }
}
