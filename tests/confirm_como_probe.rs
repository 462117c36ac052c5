use regimewatch::como::{build_dataset, fixture_table, PipelineSettings};
use regimewatch::cost::behaviour::BehaviourCost;
use regimewatch::search::{ConfirmSettings, Confirmer};
#[test]
fn probe() {
    let table = fixture_table().unwrap();
    let data = build_dataset(&table, "fixture", PipelineSettings::default()).unwrap();
    let mut c = Confirmer::new(BehaviourCost::new(), ConfirmSettings::default()).unwrap();
    let mut times = vec![];
    for (e, y) in data.dataset.episodes.iter().zip(&data.years) {
        let t0 = std::time::Instant::now();
        let s = c.push(e.clone(), y.to_string()).unwrap();
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        if let Some(t) = &s.test { println!("{y} p={:.3} perms={} sig={} cps={:?} cand={:?}", t.p_value, t.permutations, t.significant, t.change_points.iter().map(|&i| data.years[i]).collect::<Vec<_>>(), s.candidates.iter().map(|c| (data.years[c.position], c.streak)).collect::<Vec<_>>()); }
        for a in &s.alarms { println!("ALARM {:?} {} at {}: {}", a.kind, a.change_label, a.label, a.reason); }
    }
    times.sort_by(f64::total_cmp);
    println!("total {:.0} ms, max {:.1} ms", times.iter().sum::<f64>(), times.last().unwrap());
}
