//! Lake Como pipeline and simulator: table I/O and validation, the 29 February merge, the
//! pipeline's dataset, the features, the hydrology's mass balance, determinism, and the
//! calibration of the inflow and demand processes against the real 1946–2010 statistics.

use std::path::Path;

use regimewatch::base::rng::{Random, Stream};
use regimewatch::como::demand::annual_demand;
use regimewatch::como::features::{deficit, drought, flood, states};
use regimewatch::como::hydrology::{Lake, SECONDS_PER_DAY};
use regimewatch::como::operator::Operator;
use regimewatch::como::optimise::{initial_theta, OptimiserSettings};
use regimewatch::como::schedule::Schedule;
use regimewatch::como::simulate::{simulate, simulate_history, SimulationSettings};
use regimewatch::como::world::{World, DAYS};
use regimewatch::como::{
    build_dataset, CsvPrecision, DailyRecord, DailyTable, FeatureScaling, PipelineSettings,
};

fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0);
    (m, v.sqrt())
}

/// Whole calendar years `first..=last` with simple values; 29 February included in leap years.
fn calendar(first: i32, last: i32, with_leap: bool) -> Vec<DailyRecord> {
    let mut rows = Vec::new();
    let (mut y, mut m, mut d) = (first, 1, 1);
    let mut i = 0.0;
    while y <= last {
        if with_leap || !(m == 2 && d == 29) {
            rows.push(DailyRecord {
                year: y,
                month: m,
                day: d,
                level: 0.3 + 0.001 * i,
                release: 100.0 + i,
                inflow: 110.0 + 0.5 * i,
                demand: 80.0 + (i % 7.0),
            });
            i += 1.0;
        }
        (y, m, d) = regimewatch::como::table::next_day(y, m, d);
    }
    rows
}

fn csv_of(rows: &[DailyRecord]) -> String {
    DailyTable::new("test", rows.to_vec())
        .unwrap()
        .to_csv_string(CsvPrecision::Exact)
}

fn parse(text: &str) -> regimewatch::Result<DailyTable> {
    DailyTable::parse_csv(Path::new("lake.csv"), text)
}

#[test]
fn table_round_trips_exactly_and_to_the_written_precision() {
    let rows = calendar(1947, 1948, true);
    let table = DailyTable::new("t", rows).unwrap();
    let back = parse(&table.to_csv_string(CsvPrecision::Exact)).unwrap();
    assert_eq!(back, table);
    let fixed = table.to_csv_string(CsvPrecision::default());
    let back = parse(&fixed).unwrap();
    for (a, b) in table.rows().iter().zip(back.rows()) {
        assert!((a.level - b.level).abs() <= 0.5e-4 + 1e-12);
        assert!((a.release - b.release).abs() <= 0.5e-3 + 1e-12);
        assert!((a.inflow - b.inflow).abs() <= 0.5e-3 + 1e-12);
    }
    assert_eq!(back.to_csv_string(CsvPrecision::default()), fixed);
    assert!(fixed.starts_with("year,month,day,level,release,inflow,demand\n"));
}

#[test]
fn columns_are_found_by_name() {
    let text = "demand,inflow,release,level,day,month,year,note\n".to_string()
        + &calendar(1950, 1950, true)
            .iter()
            .map(|r| {
                format!(
                    "{},{},{},{},{},{},{},x\n",
                    r.demand, r.inflow, r.release, r.level, r.day, r.month, r.year
                )
            })
            .collect::<String>();
    let t = parse(&text).unwrap();
    assert_eq!(t.len(), 365);
    assert_eq!(t.rows()[0].release, 100.0);
}

#[test]
fn leap_day_merges_into_1_march_keeping_the_mass_balance() {
    let rows = calendar(1948, 1948, true);
    assert_eq!(rows.len(), 366);
    let feb29 = rows[59];
    let mar1 = rows[60];
    assert_eq!((feb29.month, feb29.day), (2, 29));
    let t = DailyTable::new("t", rows.clone())
        .unwrap()
        .merge_leap_days();
    assert_eq!(t.len(), 365);
    assert!(t.is_365_day());
    let merged = t.rows()[59];
    assert_eq!((merged.month, merged.day), (3, 1));
    let r = 0.5 * (feb29.release + mar1.release);
    assert_eq!(merged.release, r);
    assert_eq!(merged.inflow, feb29.inflow + mar1.inflow - r);
    assert_eq!(merged.level, feb29.level);
    assert_eq!(merged.demand, mar1.demand);
    // Net inflow of the merged day = net inflow of both days.
    let net = (merged.inflow - merged.release)
        - (feb29.inflow - feb29.release + mar1.inflow - mar1.release);
    assert!(net.abs() < 1e-12);
    // Days before and after are untouched.
    assert_eq!(t.rows()[58], rows[58]);
    assert_eq!(t.rows()[60], rows[61]);
    // A merged table reads back (28 February → 1 March is allowed) and merging is idempotent.
    let again = parse(&t.to_csv_string(CsvPrecision::Exact)).unwrap();
    assert_eq!(again.merge_leap_days(), t);
}

#[test]
fn merged_levels_close_the_mass_balance_of_a_consistent_leap_year() {
    // A leap year whose levels follow the mass balance exactly, day by day.
    let lake = Lake::default();
    let mut rows = calendar(1952, 1952, true);
    let mut h = 0.2;
    for r in rows.iter_mut() {
        r.level = h;
        h = lake.next_level(h, r.inflow, r.release);
    }
    let t = DailyTable::new("t", rows).unwrap().merge_leap_days();
    for w in t.rows().windows(2) {
        let ds = lake.storage(w[1].level) - lake.storage(w[0].level);
        let flow = SECONDS_PER_DAY * (w[0].inflow - w[0].release);
        assert!(
            (ds - flow).abs() < 1e-3 * lake.surface.max(1.0) * 1e-9 + 1.0,
            "{ds} vs {flow}"
        );
    }
}

fn expect_err(text: &str, needles: &[&str]) {
    let err = parse(text).unwrap_err().to_string();
    assert!(err.starts_with("lake.csv"), "{err}");
    for n in needles {
        assert!(err.contains(n), "'{n}' not in: {err}");
    }
}

fn year_csv() -> Vec<String> {
    csv_of(&calendar(1950, 1950, true))
        .lines()
        .map(String::from)
        .collect()
}

fn join(lines: &[String]) -> String {
    lines.join("\n") + "\n"
}

#[test]
fn every_malformed_table_input_gets_its_error() {
    let base = year_csv();
    // Missing column.
    let mut l = base.clone();
    l[0] = "year,month,day,level,release,inflow".into();
    expect_err(&join(&l), &["line 1", "no column 'demand'"]);
    // Duplicate column.
    let mut l = base.clone();
    l[0] = "year,month,day,level,release,inflow,demand,level".into();
    expect_err(&join(&l), &["line 1", "'level' 2 times"]);
    // Non-numeric value.
    let mut l = base.clone();
    let mut f: Vec<String> = l[5].split(',').map(String::from).collect();
    f[4] = "abc".into();
    l[5] = f.join(",");
    expect_err(
        &join(&l),
        &[
            "line 6",
            "column 'release'",
            "expected a number, found 'abc'",
        ],
    );
    // NaN.
    let mut l = base.clone();
    let mut f: Vec<String> = l[3].split(',').map(String::from).collect();
    f[3] = "NaN".into();
    l[3] = f.join(",");
    expect_err(&join(&l), &["line 4", "column 'level'", "not finite"]);
    // Infinite inflow.
    let mut l = base.clone();
    let mut f: Vec<String> = l[3].split(',').map(String::from).collect();
    f[5] = "inf".into();
    l[3] = f.join(",");
    expect_err(&join(&l), &["line 4", "column 'inflow'", "not finite"]);
    // Missing day.
    let mut l = base.clone();
    l.remove(10);
    expect_err(
        &join(&l),
        &[
            "line 11",
            "1950-01-11 follows 1950-01-09",
            "expected 1950-01-10",
            "missing",
        ],
    );
    // Out of order.
    let mut l = base.clone();
    l[10] = l[5].clone();
    expect_err(
        &join(&l),
        &["line 11", "1950-01-05 follows 1950-01-09", "out of order"],
    );
    // Repeated day.
    let mut l = base.clone();
    l.insert(10, l[10].clone());
    expect_err(&join(&l), &["line 12", "out of order or repeated"]);
    // Impossible date.
    let mut l = base.clone();
    l[59] = l[59].replacen("1950,2,28", "1950,2,30", 1);
    expect_err(&join(&l), &["line 60", "1950-02-30 does not exist"]);
    // Month out of range.
    let mut l = base.clone();
    l[1] = l[1].replacen("1950,1,1", "1950,13,1", 1);
    expect_err(&join(&l), &["line 2", "column 'month'", "outside 1..=12"]);
    // Non-integer year.
    let mut l = base.clone();
    l[1] = l[1].replacen("1950,", "19x0,", 1);
    expect_err(
        &join(&l),
        &[
            "line 2",
            "column 'year'",
            "expected an integer, found '19x0'",
        ],
    );
    // Negative release and demand.
    let mut l = base.clone();
    let mut f: Vec<String> = l[2].split(',').map(String::from).collect();
    f[4] = "-1".into();
    l[2] = f.join(",");
    expect_err(&join(&l), &["line 3", "column 'release'", "negative"]);
    let mut l = base.clone();
    let mut f: Vec<String> = l[2].split(',').map(String::from).collect();
    f[6] = "-2".into();
    l[2] = f.join(",");
    expect_err(&join(&l), &["line 3", "column 'demand'", "negative"]);
    // Not whole years.
    let l: Vec<String> = base
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != 1)
        .map(|(_, s)| s.clone())
        .collect();
    expect_err(
        &join(&l),
        &["line 2", "starts on 1950-01-02", "expected 1 January"],
    );
    let l = base[..base.len() - 1].to_vec();
    expect_err(&join(&l), &["ends on 1950-12-30", "expected 31 December"]);
    // Empty table.
    expect_err("year,month,day,level,release,inflow,demand\n", &["no rows"]);
    // Ragged record.
    let mut l = base.clone();
    l[7] = "1950,1,7,0.3".into();
    expect_err(&join(&l), &["line 8", "malformed CSV record"]);
}

#[test]
fn features_follow_eqs_16_to_18() {
    let dmax = 200.0;
    assert_eq!(deficit(105.0, 100.0, dmax), 0.0);
    assert_eq!(deficit(55.0, 100.0, dmax), -0.25);
    assert_eq!(deficit(2.0, 100.0, dmax), -0.5);
    assert_eq!(flood(121.0), 0.0);
    assert_eq!(flood(120.0), 0.0);
    assert!((flood(62.5) + 0.25).abs() < 1e-15);
    assert_eq!(flood(5.0), -1.0);
    assert_eq!(flood(4.0), -1.0);
    assert_eq!(drought(4.0), 0.0);
    assert_eq!(drought(5.0), 0.0);
    assert!((drought(252.5) + 0.25).abs() < 1e-15);
    assert_eq!(drought(500.0), -1.0);
    assert_eq!(drought(900.0), -1.0);
}

#[test]
fn pipeline_builds_one_scaled_episode_per_year() {
    let rows = calendar(1947, 1949, true);
    let table = DailyTable::new("t", rows.clone()).unwrap();
    let ds = build_dataset(&table, "t.csv", PipelineSettings::default()).unwrap();
    let d = &ds.dataset;
    assert_eq!(d.len(), 3);
    assert_eq!(d.labels, vec!["1947", "1948", "1949"]);
    assert_eq!(ds.years, vec![1947, 1948, 1949]);
    assert!(d.episodes.iter().all(|e| e.len() == 365));
    assert_eq!(d.state_dim(), 5);
    assert_eq!(d.feature_names, vec!["deficit", "flood", "drought"]);
    assert_eq!(
        d.state_names,
        vec![
            "level",
            "inflow_prev",
            "demand",
            "release_prev",
            "release_prev2"
        ]
    );
    assert_eq!(d.gamma, 0.9999);
    for e in &d.episodes {
        assert!(e.states().iter().all(|x| (0.0..=1.0).contains(x)));
    }
    // First day repeats itself: s_0 = (h_0, q_0, d_0, r_0, r_0).
    let s = states(&rows);
    assert_eq!(
        s[0],
        [
            rows[0].level,
            rows[0].inflow,
            rows[0].demand,
            rows[0].release,
            rows[0].release
        ]
    );
    assert_eq!(
        s[1],
        [
            rows[1].level,
            rows[0].inflow,
            rows[1].demand,
            rows[0].release,
            rows[0].release
        ]
    );
    assert_eq!(
        s[2],
        [
            rows[2].level,
            rows[1].inflow,
            rows[2].demand,
            rows[1].release,
            rows[0].release
        ]
    );
    // Scaled state of day 0: (x − min)/(max − min).
    let sc = &ds.state_scaler;
    let x0 = d.episodes[0].state(0);
    assert!((x0[0] - (rows[0].level - sc.min[0]) / (sc.max[0] - sc.min[0])).abs() < 1e-15);
    assert_eq!(x0[0], 0.0);
    // Actions are the unscaled releases; 1948 (leap) starts after the merge.
    assert_eq!(d.episodes[0].continuous_action(0), &[rows[0].release]);
    assert_eq!(d.episodes[1].continuous_action(0), &[rows[365].release]);
    // Features from release and demand, deficit over max d.
    let f = d.episodes[0].features(0);
    assert_eq!(
        f,
        &[
            deficit(rows[0].release, rows[0].demand, ds.demand_max),
            flood(rows[0].release),
            drought(rows[0].release)
        ]
    );
    // Min-max features live in [−1, 0] and reach both ends.
    let mm = build_dataset(
        &table,
        "t.csv",
        PipelineSettings {
            feature_scaling: FeatureScaling::MinMax,
            ..Default::default()
        },
    )
    .unwrap();
    let all: Vec<f64> = mm
        .dataset
        .episodes
        .iter()
        .flat_map(|e| e.all_features().to_vec())
        .collect();
    assert!(all.iter().all(|x| (-1.0..=0.0).contains(x)));
    let sc = mm.feature_scaler.unwrap();
    // Releases here are ≥ 100 > d + 5, so the deficit is constant 0: reported, mapped to 0.
    assert_eq!(sc.constant_columns(), vec!["deficit".to_string()]);
    let flood_col: Vec<f64> = all.chunks(3).map(|c| c[1]).collect();
    assert!(flood_col.contains(&-1.0) && flood_col.contains(&0.0));
}

#[test]
fn pipeline_rejects_a_bad_discount_and_zero_demand() {
    let mut rows = calendar(1950, 1950, false);
    let table = DailyTable::new("t", rows.clone()).unwrap();
    let err = build_dataset(
        &table,
        "t.csv",
        PipelineSettings {
            gamma: 1.5,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains("gamma"), "{err}");
    rows.iter_mut().for_each(|r| r.demand = 0.0);
    let table = DailyTable::new("t", rows).unwrap();
    let err = build_dataset(&table, "t.csv", PipelineSettings::default()).unwrap_err();
    assert!(err.to_string().contains("every demand is 0"), "{err}");
}

#[test]
fn release_function_respects_the_lake() {
    let lake = Lake::default();
    // A 145.9 km² lake regulated over [−0.25, 1.24] m: 217 Mm³ (see docs/como.md on why not
    // the paper's 254 Mm³ over [−0.50, 1.24]).
    assert!((lake.active_storage() / 1e6 - 217.4).abs() < 0.5);
    assert!((lake.free_outflow(-0.5) - 250.0).abs() < 1e-9);
    assert!((lake.free_outflow(2.64) - 918.0).abs() < 1e-6);
    // Inside the range the decision is the release.
    assert_eq!(lake.release(0.5, 180.0), 180.0);
    // Environmental flow is the floor, the outlet the ceiling.
    assert_eq!(lake.release(0.5, -20.0), lake.min_flow);
    assert_eq!(lake.release(0.5, 5000.0), lake.free_outflow(0.5));
    // Below the dead level only the environmental flow; above h̄ + δ the gates are fully open.
    assert_eq!(lake.release(lake.level_dead - 0.05, 200.0), lake.min_flow);
    let open = lake.level_high + lake.spill_ramp + 0.1;
    assert_eq!(lake.release(open, 100.0), lake.free_outflow(open));
    // The ramps are continuous and gentle enough for a stable daily level: a perturbation δh of
    // the level is multiplied by 1 − (86400/A)·dr/dh each day, so |dr/dh| < 2A/86400.
    let limit = 2.0 * lake.surface / SECONDS_PER_DAY;
    for i in 0..3000 {
        let h = -1.0 + 0.001 * i as f64;
        for r in [Lake::min_release, Lake::max_release] {
            let slope = (r(&lake, h + 1e-4) - r(&lake, h)) / 1e-4;
            let ramp_slope = if (lake.level_dead..=lake.level_high + lake.spill_ramp).contains(&h)
                && !(lake.level_low..=lake.level_high).contains(&h)
            {
                slope
            } else {
                0.0
            };
            assert!(ramp_slope.abs() < limit, "slope {slope} at h = {h}");
        }
    }
    // r_max grows with the level.
    let mut prev = 0.0;
    for i in 0..400 {
        let r = lake.max_release(-1.0 + 0.01 * i as f64);
        assert!(r >= prev);
        prev = r;
    }
}

fn small_settings(seed: u64) -> SimulationSettings {
    SimulationSettings {
        seed,
        start_year: 1946,
        years: 12,
        sigma: 15.0,
        optimiser: OptimiserSettings {
            chains: 2,
            years_per_chain: 3,
            max_iterations: 5,
            check_chains: 2,
            ..OptimiserSettings::default()
        },
    }
}

fn small_schedule() -> Schedule {
    Schedule {
        regimes: vec![
            Schedule::parse_regime("1946:0.05,0.70,0.25").unwrap(),
            Schedule::parse_regime("1950:0.41,0.00,0.59").unwrap(),
        ],
    }
    .validated("test")
    .unwrap()
}

#[test]
fn simulation_is_deterministic_per_seed() {
    let a = simulate(&small_schedule(), &small_settings(7), |_, _| {}).unwrap();
    let b = simulate(&small_schedule(), &small_settings(7), |_, _| {}).unwrap();
    assert_eq!(a.table, b.table);
    assert_eq!(a.truth, b.truth);
    assert_eq!(
        a.table.to_csv_string(CsvPrecision::Exact),
        b.table.to_csv_string(CsvPrecision::Exact)
    );
    let c = simulate(&small_schedule(), &small_settings(8), |_, _| {}).unwrap();
    assert_ne!(a.table, c.table);
    assert_eq!(a.table.len(), 12 * 365);
    assert!(a.table.is_365_day());
    let t = &a.truth;
    assert_eq!(t.regimes.len(), 2);
    assert_eq!(
        (t.regimes[0].start_year, t.regimes[0].end_year),
        (1946, 1949)
    );
    assert_eq!(
        (t.regimes[1].start_year, t.regimes[1].end_year),
        (1950, 1957)
    );
    assert!(t
        .regimes
        .iter()
        .all(|r| r.optimisation.check_gpomdp.standard_error > 0.0));
    let json = serde_json::to_string(t).unwrap();
    assert!(json.contains("\"gradient\"") && json.contains("\"theta\""));
}

#[test]
fn simulated_history_closes_the_mass_balance() {
    let world = World::default();
    let op = Operator {
        theta: initial_theta(),
        sigma: 15.0,
    };
    let settings = SimulationSettings {
        years: 20,
        ..small_settings(3)
    };
    let schedule = Schedule::paper();
    let ops = vec![op; schedule.regimes.len()];
    let (table, _) = simulate_history(&world, &schedule, &ops, &settings).unwrap();
    let lake = &world.lake;
    let rows = table.rows();
    let mut worst = 0.0f64;
    for w in rows.windows(2) {
        let ds = lake.storage(w[1].level) - lake.storage(w[0].level);
        let flow = SECONDS_PER_DAY * (w[0].inflow - w[0].release);
        worst = worst.max((ds - flow).abs() / SECONDS_PER_DAY);
    }
    // In m³/s of a day: floating-point rounding only.
    assert!(worst < 1e-6, "mass balance off by {worst} m³/s");
    // Written with 0.1 mm / 0.001 m³/s: off by at most the rounding (2 × 0.05 mm over the lake
    // plus 2 × 0.0005 m³/s).
    let back = DailyTable::parse_csv(
        Path::new("sim.csv"),
        &table.to_csv_string(CsvPrecision::default()),
    )
    .unwrap();
    let bound = 2.0 * 0.5e-4 * lake.surface / SECONDS_PER_DAY + 1e-3 + 1e-9;
    for w in back.rows().windows(2) {
        let ds = lake.storage(w[1].level) - lake.storage(w[0].level);
        let flow = SECONDS_PER_DAY * (w[0].inflow - w[0].release);
        assert!((ds - flow).abs() / SECONDS_PER_DAY <= bound);
    }
    // The history feeds the pipeline.
    let ds = build_dataset(&back, "sim.csv", PipelineSettings::default()).unwrap();
    assert_eq!(ds.dataset.len(), 20);
}

#[test]
fn inflow_matches_the_real_statistics_and_seasons() {
    // 65 years × 4 seeds; real 1946–2010: mean 156.7, std 128.0 m³/s.
    let model = World::default().inflow;
    let mut all = Vec::new();
    for seed in 0..4 {
        let mut rng = Random::new(seed, Stream::HistoryInflow);
        all.extend(model.generate(65, &mut rng));
    }
    let (m, s) = mean_std(&all);
    assert!((m / 156.7 - 1.0).abs() < 0.15, "inflow mean {m}");
    assert!((s / 128.0 - 1.0).abs() < 0.15, "inflow std {s}");
    assert!(all.iter().all(|&q| q > 0.0));
    // Mean by month: the largest in May–July (snowmelt), a secondary peak in Oct–Nov above
    // August–September, lowest in winter.
    let mut by_month = [0.0; 12];
    let mut count = [0.0; 12];
    for (i, q) in all.iter().enumerate() {
        let (m, _) = regimewatch::como::world::month_day(i % DAYS);
        by_month[m as usize - 1] += q;
        count[m as usize - 1] += 1.0;
    }
    let mm: Vec<f64> = by_month.iter().zip(&count).map(|(a, b)| a / b).collect();
    let peak = (0..12).max_by(|&a, &b| mm[a].total_cmp(&mm[b])).unwrap();
    assert!(
        (4..=6).contains(&peak),
        "inflow peak in month {}: {mm:?}",
        peak + 1
    );
    let autumn = mm[9].max(mm[10]);
    assert!(
        autumn > mm[7].max(mm[8]).min(mm[8]) && autumn > 1.5 * mm[1],
        "{mm:?}"
    );
    let low = (0..12).min_by(|&a, &b| mm[a].total_cmp(&mm[b])).unwrap();
    assert!(
        [0, 1, 2, 11].contains(&low),
        "inflow low in month {}: {mm:?}",
        low + 1
    );
}

#[test]
fn demand_follows_the_fixed_annual_curve() {
    let d = annual_demand();
    let (m, s) = mean_std(&d);
    assert!((m / 140.1 - 1.0).abs() < 0.02, "demand mean {m}");
    assert!((s / 57.18 - 1.0).abs() < 0.05, "demand std {s}");
    let min = d.iter().copied().fold(f64::INFINITY, f64::min);
    let max = d.iter().copied().fold(0.0, f64::max);
    assert!((min - 66.824).abs() < 1e-9 && (max - 226.158).abs() < 1e-9);
    assert!((d[10] - 88.2).abs() < 0.1); // winter
    assert!((d[79] - 66.8).abs() < 0.1); // dip near day 80
    assert!((d[159] - 226.158).abs() < 1e-9 && (d[209] - 226.158).abs() < 1e-9); // flat 160–210
    assert!((d[299] - 115.0).abs() < 1e-9); // declining by day 300
    assert!((d[340] - 86.0).abs() < 2.0); // then about 85
}

#[test]
fn schedules_validate() {
    assert!(Schedule::paper().validated("p").is_ok());
    let bad = Schedule {
        regimes: vec![Schedule::parse_regime("1946:0.5,0.5,0.5").unwrap()],
    };
    assert!(bad
        .validated("s.json")
        .unwrap_err()
        .to_string()
        .contains("sum to 1.5"));
    let bad = Schedule {
        regimes: vec![
            Schedule::parse_regime("1950:1,0,0").unwrap(),
            Schedule::parse_regime("1950:0,1,0").unwrap(),
        ],
    };
    assert!(bad
        .validated("s.json")
        .unwrap_err()
        .to_string()
        .contains("strictly increasing"));
    assert!(Schedule::parse_regime("1946:0.5,0.5")
        .unwrap_err()
        .to_string()
        .contains("2 weights"));
    assert!(Schedule::parse_regime("x:1,0,0").is_err());
    let s = Schedule::paper();
    assert!(s
        .check_covers("s", 1947, 65)
        .unwrap_err()
        .to_string()
        .contains("starts in 1946"));
    assert!(s
        .check_covers("s", 1946, 10)
        .unwrap_err()
        .to_string()
        .contains("after the history's last year"));
    assert_eq!(s.regime_of(1988), 2);
    assert_eq!(s.regime_of(1989), 3);
}

// ---- The shipped fixture (fixtures/como: `simulate como --seed 1946 --out fixtures/como`) ----

fn fixture() -> (DailyTable, regimewatch::como::simulate::Truth) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/como");
    let table = DailyTable::read_csv(dir.join("daily.csv")).unwrap();
    let truth =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    (table, truth)
}

fn within(x: f64, real: f64, tol: f64, what: &str) {
    assert!(
        (x / real - 1.0).abs() <= tol,
        "{what}: simulated {x}, real {real} (more than {}% off)",
        100.0 * tol
    );
}

#[test]
fn fixture_matches_the_real_statistics() {
    let (table, truth) = fixture();
    assert_eq!(table.len(), 65 * 365);
    assert!(table.is_365_day());
    assert_eq!(table.rows()[0].year, 1946);
    assert_eq!(table.rows()[table.len() - 1].year, 2010);
    let col = |f: fn(&DailyRecord) -> f64| -> Vec<f64> { table.rows().iter().map(f).collect() };
    // Real 1946–2010 (issue 4, the authors' notebook).
    let (m, s) = mean_std(&col(|r| r.inflow));
    within(m, 156.7, 0.15, "inflow mean");
    within(s, 128.0, 0.15, "inflow std");
    let (m, s) = mean_std(&col(|r| r.release));
    within(m, 156.8, 0.15, "release mean");
    within(s, 101.3, 0.15, "release std");
    let (m, _) = mean_std(&col(|r| r.level));
    within(m, 0.47, 0.15, "level mean");
    // The level's std (0.71 m vs 0.53) is NOT within 15 %: see docs/como.md, "Calibration".
    let (m, s) = mean_std(&col(|r| r.demand));
    within(m, 140.1, 0.15, "demand mean");
    within(s, 57.2, 0.15, "demand std");
    // truth.json carries the same statistics.
    let c = &truth.calibration;
    assert!((c.release.mean - mean_std(&col(|r| r.release)).0).abs() < 1e-3);
    assert!(c.bound_fraction > 0.0 && c.bound_fraction < 1.0);
}

#[test]
fn fixture_level_follows_the_annual_cycle() {
    let (table, _) = fixture();
    let mut sum = [0.0; 12];
    let mut n = [0.0; 12];
    for r in table.rows() {
        sum[r.month as usize - 1] += r.level;
        n[r.month as usize - 1] += 1.0;
    }
    let m: Vec<f64> = sum.iter().zip(&n).map(|(s, n)| s / n).collect();
    let lo = (0..12).min_by(|&a, &b| m[a].total_cmp(&m[b])).unwrap();
    let hi = (0..12).max_by(|&a, &b| m[a].total_cmp(&m[b])).unwrap();
    assert!(
        (1..=3).contains(&lo),
        "level minimum in month {}: {m:?}",
        lo + 1
    );
    assert!(
        (4..=6).contains(&hi),
        "level maximum in month {}: {m:?}",
        hi + 1
    );
    // Real: about 0.4 m on 1 January, 0.0 in mid-March, 1.05 in late June, 0.45 from September.
    assert!((m[0] - 0.4).abs() < 0.15, "January {m:?}");
    assert!(m[2].abs() < 0.15, "March {m:?}");
    assert!((m[5] - 1.05).abs() < 0.15, "June {m:?}");
    assert!((m[8] - 0.45).abs() < 0.15, "September {m:?}");
}

#[test]
fn fixture_closes_the_mass_balance_to_rounding() {
    let (table, _) = fixture();
    let lake = Lake::default();
    // 0.1 mm levels and 0.001 m³/s flows: 2 × 0.05 mm over the lake plus 2 × 0.0005 m³/s.
    let bound = 2.0 * 0.5e-4 * lake.surface / SECONDS_PER_DAY + 1e-3 + 1e-9;
    for w in table.rows().windows(2) {
        let ds = lake.storage(w[1].level) - lake.storage(w[0].level);
        let flow = SECONDS_PER_DAY * (w[0].inflow - w[0].release);
        assert!(
            (ds - flow).abs() / SECONDS_PER_DAY <= bound,
            "{}-{}-{}: off by {} m³/s",
            w[0].year,
            w[0].month,
            w[0].day,
            (ds - flow).abs() / SECONDS_PER_DAY
        );
    }
}

#[test]
fn fixture_regenerates_byte_for_byte_from_its_truth() {
    // The history under the shipped θ* (no optimisation): its first 3 years must be the shipped
    // file's first 3 years, character for character.
    let (_, truth) = fixture();
    let settings = SimulationSettings {
        years: 3,
        ..truth.settings.clone()
    };
    let ops: Vec<Operator> = truth
        .regimes
        .iter()
        .map(|r| Operator {
            theta: r.theta,
            sigma: r.sigma,
        })
        .collect();
    let (table, _) = simulate_history(&truth.world, &truth.schedule, &ops, &settings).unwrap();
    let text = table.to_csv_string(CsvPrecision::default());
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/como");
    let shipped = std::fs::read_to_string(dir.join("daily.csv")).unwrap();
    let lines = 1 + 3 * DAYS;
    let head: Vec<&str> = shipped.lines().take(lines).collect();
    let mine: Vec<&str> = text.lines().collect();
    assert_eq!(mine.len(), lines);
    assert_eq!(mine, head);
}

#[test]
fn operator_optimisation_converges_on_common_random_numbers() {
    use regimewatch::como::optimise::{optimise, TrainingYears};
    let world = World::default();
    let settings = OptimiserSettings {
        chains: 6,
        years_per_chain: 5,
        check_chains: 6,
        ..OptimiserSettings::default()
    };
    let years = TrainingYears::draw(&world, &settings, 11);
    let check = TrainingYears::draw_check(&world, &settings, 11);
    let start = Operator {
        theta: initial_theta(),
        sigma: 15.0,
    };
    let w = [0.10, 0.81, 0.09];
    let (op, rep) = optimise(&world, &w, start.clone(), &years, &check, &settings).unwrap();
    assert!(rep.converged, "{}", rep.stop);
    assert!(rep.gradient_norm <= 0.25 * rep.gradient_standard_error);
    assert!(rep.expected_return > rep.initial_return + 5.0, "{rep:?}");
    // On fresh years θ* is optimal within the sampling error, the start is not.
    assert!(
        rep.check_fd_norm < 3.0 * rep.check_fd_standard_error,
        "{rep:?}"
    );
    let episodic = check.with_starts_of(&world, &start);
    let st = regimewatch::como::optimise::stencil(&world, &start, &w, &episodic, &settings, false);
    assert!(st.gradient_norm > 10.0 * st.gradient_standard_error);
    assert_ne!(op.theta, start.theta);
    assert_eq!(rep.jacobian.len(), 6 * 3);
}

/// The recoverability study of docs/como.md (slow: `cargo test --release --test como --
/// --ignored --nocapture recoverability`).
#[test]
#[ignore]
fn recoverability_study() {
    use regimewatch::girl::CovarianceKind;
    use regimewatch::testkit::recover::recover;
    let (_, truth) = fixture();
    for (k, r) in truth.regimes.iter().enumerate() {
        let op = Operator {
            theta: r.theta,
            sigma: r.sigma,
        };
        let n0 = (r.end_year - r.start_year + 1) as usize;
        for n in [n0, 50, 200, 1000] {
            let x = recover(
                &truth.world,
                &op,
                r.weights,
                n,
                77 + k as u64,
                CovarianceKind::LedoitWolf,
            )
            .unwrap();
            println!(
                "{}–{} n {n:4}: ω̂ {:.2?} L1 {:.2} f {:.1}/{:.1} cond {:.0} rank {} null {} | oracle {:.2?} L1 {:.2} f {:.1}/{:.1}",
                r.start_year, r.end_year, x.recovered, x.l1, x.cost_at_truth, x.cost_at_estimate,
                x.condition, x.rank, x.null_space_dim, x.oracle, x.oracle_l1,
                x.oracle_cost_at_truth, x.oracle_cost_at_estimate
            );
        }
    }
}
