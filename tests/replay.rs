//! `replay`: the incremental replay equals the batch search bit for bit, what it recovers on the
//! shipped fixture (against `fixtures/como/truth.json`), its JSON and figures, and its errors.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use regimewatch::como::build_dataset;
use regimewatch::como::fixture_table;
use regimewatch::cost::RegimeSolution;
use regimewatch::report;
use regimewatch::search::run_segment;
use regimewatch::watch::replay::{replay, ReplayResult, ReplaySettings};
use serde_json::{json, Value};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The replay of the embedded fixture with the default settings (computed once per test binary).
fn fixture_replay() -> &'static ReplayResult {
    static R: OnceLock<ReplayResult> = OnceLock::new();
    R.get_or_init(|| {
        let table = fixture_table().expect("the embedded fixture parses");
        replay(&table, "fixture", &ReplaySettings::default()).expect("replay runs")
    })
}

/// The replay of the fixture under today's knee rule, without confirmation.
fn knee_replay() -> &'static ReplayResult {
    static R: OnceLock<ReplayResult> = OnceLock::new();
    R.get_or_init(|| {
        let table = fixture_table().expect("the embedded fixture parses");
        let settings = ReplaySettings {
            confirm: None,
            ..ReplaySettings::default()
        };
        replay(&table, "fixture", &settings).expect("replay runs")
    })
}

fn truth() -> Value {
    let path = repo().join("fixtures/como/truth.json");
    let text = std::fs::read_to_string(&path).expect("fixtures/como/truth.json is shipped");
    serde_json::from_str(&text).expect("truth.json parses")
}

fn binary() -> Command {
    Command::new(env!("CARGO_BIN_EXE_regimewatch"))
}

fn temp_dir(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("regimewatch-replay-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn the_incremental_replay_equals_a_batch_segment_of_the_same_table_bit_for_bit() {
    let r = fixture_replay();
    let settings = ReplaySettings::default();
    let table = fixture_table().unwrap();
    let data = build_dataset(&table, "fixture", settings.pipeline).unwrap();
    let cost = settings
        .watcher
        .cost_settings(data.dataset.gamma)
        .build(data.dataset.episodes.clone())
        .unwrap();
    let batch = run_segment(&cost, &settings.watcher.engine.segment).unwrap();
    assert_eq!(
        r.result, batch,
        "engine result differs from the batch search"
    );
    let a = serde_json::to_string(&report::segment::to_json(&r.result)).unwrap();
    let b = serde_json::to_string(&report::segment::to_json(&batch)).unwrap();
    assert_eq!(a, b);
    assert_eq!(batch.episodes, 65);
    assert_eq!(batch.segmentations.len(), 10);
}

#[test]
fn every_year_has_a_status_and_every_event_is_a_year_with_a_status() {
    let r = fixture_replay();
    assert_eq!(r.years, (1946..=2010).collect::<Vec<_>>());
    assert_eq!(r.statuses.len(), 65);
    // One year cannot form a regime of ≥ 2 years; from the second year on there is one.
    assert!(r.statuses[0].regime.is_none());
    for s in &r.statuses[1..] {
        let g = s.regime.as_ref().expect("a regime from the second year on");
        let (since, year): (i32, i32) = (g.since_label.parse().unwrap(), s.label.parse().unwrap());
        assert_eq!(year, r.years[s.episode]);
        assert!(since <= year && since >= 1946);
        assert_eq!(since, r.years[g.since_episode]);
        // the weights, or why the regime's years do not identify them: never both, never neither
        match (&g.weights, g.not_identified.is_empty()) {
            (Some(w), true) => {
                assert_eq!(w.len(), 3);
                assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9 && w.iter().all(|&x| x >= 0.0));
            }
            (None, false) => {}
            other => panic!(
                "{}: weights {:?} with not_identified {:?}",
                s.label, other.0, g.not_identified
            ),
        }
    }
    // most live readings of the fixture's short current regimes are not identified (52 of 64
    // on the defaults); some are, and they show their weights
    let shown = r
        .statuses
        .iter()
        .filter(|s| s.regime.as_ref().is_some_and(|g| g.weights.is_some()))
        .count();
    assert!(
        (5..64).contains(&shown),
        "{shown} of 64 readings show weights"
    );
    let flagged: Vec<usize> = r
        .statuses
        .iter()
        .filter(|s| s.event)
        .map(|s| s.episode)
        .collect();
    let events: Vec<usize> = r.events.iter().map(|e| e.episode).collect();
    assert_eq!(flagged, events);
    for e in &r.events {
        assert_eq!(e.label, r.years[e.episode].to_string());
        assert_eq!(e.event, "regime_shift");
    }
    // The last status is the final answer's last regime.
    let last = r.statuses.last().unwrap().regime.as_ref().unwrap();
    let seg = r.result.selected().unwrap();
    let reg = seg.regimes.last().unwrap();
    assert_eq!(last.since_episode, reg.start);
    assert_eq!(last.weights.as_deref(), reg.solution.weights());
    assert_eq!(Some(seg.k), r.result.selected_k);
}

/// One criterion of the recovery check, and whether it holds on the fixture.
#[derive(Debug)]
struct Criterion {
    name: String,
    holds: bool,
    measured: String,
}

/// The criteria at k = 5: each true change year found within ±1 year, and each true
/// regime's weights within L1 0.15 of the found regime that covers most of its years.
fn recovery_at_k5(r: &ReplayResult, truth: &Value) -> Vec<Criterion> {
    let seg = r.result.segmentations[4]
        .segmentation
        .as_ref()
        .expect("k = 5 is feasible on 65 years");
    let found: Vec<i32> = seg.change_points.iter().map(|&c| r.years[c]).collect();
    let regimes = truth["regimes"].as_array().expect("truth regimes");
    let mut out = Vec::new();
    for g in &regimes[1..] {
        let y = g["start_year"].as_i64().unwrap() as i32;
        let nearest = found.iter().copied().min_by_key(|f| (f - y).abs()).unwrap();
        out.push(Criterion {
            name: format!("change year {y}"),
            holds: (nearest - y).abs() <= 1,
            measured: format!("nearest found {nearest} (found {found:?})"),
        });
    }
    for g in regimes {
        let (a, b) = (
            g["start_year"].as_i64().unwrap() as i32,
            g["end_year"].as_i64().unwrap() as i32,
        );
        let w: Vec<f64> = g["weights"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        // The found regime with the largest overlap with a..=b.
        let best = seg
            .regimes
            .iter()
            .max_by_key(|f| {
                let (fa, fb) = (r.years[f.start], r.years[f.end]);
                (fb.min(b) - fa.max(a) + 1).max(0)
            })
            .unwrap();
        let found = best.solution.weights().unwrap_or_default();
        let l1: f64 = found.iter().zip(&w).map(|(x, y)| (x - y).abs()).sum();
        out.push(Criterion {
            name: format!("weights {a}–{b}"),
            holds: l1 <= 0.15,
            measured: format!(
                "truth {w:?}, found {:?} on {}–{}, L1 {l1:.2}",
                found
                    .iter()
                    .map(|x| (x * 100.0).round() / 100.0)
                    .collect::<Vec<_>>(),
                r.years[best.start],
                r.years[best.end]
            ),
        });
    }
    out
}

/// Criteria of the issue that the shipped fixture does NOT meet, measured (docs/replay.md,
/// "Measured results", says why). The test below asserts that every other criterion holds AND
/// that each of these still fails: when the simulator improves and one starts to hold, this
/// test fails and asks for the entry to be removed — the gap can neither hide nor grow silently.
const KNOWN_GAPS: &[&str] = &[
    "change year 1950",
    "change year 1960",
    "change year 1989",
    "weights 1946–1949",
    "weights 1950–1959",
    "weights 1960–1988",
    "weights 2003–2010",
];

#[test]
fn at_k5_the_fixture_schedule_is_recovered_except_for_the_documented_gaps() {
    let criteria = recovery_at_k5(fixture_replay(), &truth());
    let report: Vec<String> = criteria
        .iter()
        .map(|c| {
            format!(
                "{:<24} {:<5} {}",
                c.name,
                if c.holds { "ok" } else { "MISS" },
                c.measured
            )
        })
        .collect();
    eprintln!("{}", report.join("\n"));
    for c in &criteria {
        let known = KNOWN_GAPS.contains(&c.name.as_str());
        assert!(
            c.holds || known,
            "{} fails and is not a documented gap: {}",
            c.name,
            c.measured
        );
        assert!(
            !(c.holds && known),
            "{} now holds ({}): remove it from KNOWN_GAPS and update docs/replay.md",
            c.name,
            c.measured
        );
    }
    for g in KNOWN_GAPS {
        assert!(
            criteria.iter().any(|c| c.name == *g),
            "KNOWN_GAPS names an unknown criterion {g}"
        );
    }
}

#[test]
fn the_replay_command_prints_one_json_object_with_the_segment_fields_start_year_and_events() {
    let out_dir = temp_dir("json");
    let out = binary()
        .args(["replay", "--json", "--out"])
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    assert_eq!(v["episodes"], 65);
    assert_eq!(v["start_year"], 1946);
    assert_eq!(v["max_regimes"], 10);
    assert_eq!(v["min_len"], 2);
    let segs = v["segmentations"].as_array().unwrap();
    assert_eq!(segs.len(), 10);
    for (i, s) in segs.iter().enumerate() {
        assert_eq!(s["k"], i + 1);
        assert_eq!(s["change_points"].as_array().unwrap().len(), i);
        let regimes = s["regimes"].as_array().unwrap();
        assert_eq!(regimes.len(), i + 1);
        assert_eq!(regimes[0]["start"], 0);
        assert_eq!(regimes[i]["end"], 64);
        // each regime shows its weights, or why its years do not identify them (weights null)
        for g in regimes {
            match (g["weights"].as_array(), g["not_identified"].as_array()) {
                (Some(w), None) => assert_eq!(w.len(), 3),
                (None, Some(why)) => assert!(!why.is_empty()),
                _ => panic!("k = {}: {g}", i + 1),
            }
        }
        assert!(s["total_cost"].as_f64().unwrap() > 0.0);
    }
    let k = v["selected_k"].as_u64().unwrap();
    assert!((1..=10).contains(&k));
    assert!(v["penalty"].as_f64().unwrap() > 0.0);
    let events = v["events"].as_array().unwrap();
    assert!(!events.is_empty());
    for e in events {
        assert_eq!(e["event"], "regime_shift");
        let year: i32 = e["label"].as_str().unwrap().parse().unwrap();
        assert!((1946..=2010).contains(&year));
    }
    // The same numbers as the library's replay.
    let lib = report::replay::to_json(fixture_replay());
    for key in [
        "segmentations",
        "selected_k",
        "penalty",
        "events",
        "statuses",
    ] {
        assert_eq!(v[key], lib[key], "{key}");
    }
    // Figures written next to the JSON.
    for f in ["regimes.svg", "weights.svg", "loss.svg"] {
        let svg = std::fs::read_to_string(out_dir.join(f)).unwrap_or_else(|_| panic!("{f}"));
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"), "{f}");
        assert!(
            svg.contains("1950") && svg.contains("year") || f == "loss.svg",
            "{f}"
        );
    }
    std::fs::remove_dir_all(&out_dir).ok();
}

#[test]
fn the_text_report_names_years_regimes_and_weights_in_percent() {
    let r = fixture_replay();
    let names: Vec<String> = r.feature_names.clone();
    let line = report::replay::status_line(&r.statuses[10], &names, 2);
    assert!(line.starts_with("1956  regime "), "{line}");
    // 1956's current regime (since 1955) is two years: too few to identify ω, and it says so
    assert!(
        line.contains("ω not identified (2 episodes for 6 policy parameters"),
        "{line}"
    );
    let shown = r
        .statuses
        .iter()
        .position(|s| s.regime.as_ref().is_some_and(|g| g.weights.is_some()))
        .expect("a reading with weights");
    let line = report::replay::status_line(&r.statuses[shown], &names, 2);
    assert!(
        line.contains("deficit")
            && line.contains("flood")
            && line.contains("drought")
            && line.contains('%'),
        "{line}"
    );
    let summary = report::replay::summary(r);
    assert!(summary.contains("<- selected"));
    assert!(summary.contains("1946–"));
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_malformed_data_file_gives_an_error_naming_file_line_and_column() {
    let dir = temp_dir("bad");
    let good = "year,month,day,level,release,inflow,demand\n1946,1,1,0.4,100,100,90\n1946,1,2,0.4,100,100,90\n";
    let bad = write(
        &dir,
        "bad.csv",
        &good.replace("1946,1,2,0.4,100,", "1946,1,2,0.4,abc,"),
    );
    for cmd in [
        ["replay", "--no-figures"].as_slice(),
        ["segment"].as_slice(),
    ] {
        let out = binary().args(cmd).arg("--data").arg(&bad).output().unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("bad.csv"), "{cmd:?}: {err}");
        assert!(err.contains("line 3"), "{cmd:?}: {err}");
        assert!(err.contains("release"), "{cmd:?}: {err}");
        assert!(!err.contains("panicked"), "{cmd:?}: {err}");
    }
    let missing = write(
        &dir,
        "nohead.csv",
        "year,month,day,level,release,inflow\n1946,1,1,0.4,100,100\n",
    );
    let out = binary()
        .args(["replay", "--no-figures", "--data"])
        .arg(&missing)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("nohead.csv") && err.contains("demand"),
        "{err}"
    );
    let none = dir.join("does-not-exist.csv");
    let out = binary()
        .args(["replay", "--data"])
        .arg(&none)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("does-not-exist.csv"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn segment_data_on_the_como_table_equals_the_replay() {
    // The replay's change intervals use at most CHANGE_INTERVAL_REPLICATES replicates: with as
    // many, segment's intervals of the same change points are the same, bit for bit.
    let replicates = regimewatch::watch::replay::CHANGE_INTERVAL_REPLICATES.to_string();
    let out = binary()
        .args([
            "segment",
            "--cost",
            "paper",
            "--json",
            "--bootstrap",
            &replicates,
            "--data",
        ])
        .arg(repo().join("fixtures/como/daily.csv"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let r = knee_replay();
    // `segment --data` adds the episode labels and the loader's warnings (none for Como).
    let fields = v.as_object_mut().unwrap();
    let years: Vec<String> = r.years.iter().map(i32::to_string).collect();
    assert_eq!(fields.remove("labels"), Some(json!(years)));
    assert_eq!(fields.remove("warnings"), Some(json!([])));
    assert_eq!(
        v,
        report::segment::to_json_with_intervals(&r.result, &report::replay::result_intervals(r))
    );
    assert_eq!(
        v["penalized"]["change_points_ci"],
        json!(r.change_points_ci)
    );
}

/// Every change of the selected segmentation has an interval of plausible years, and the
/// JSON, the text and the figure show them.
#[test]
fn the_selected_change_points_have_intervals_in_json_text_and_figure() {
    let r = knee_replay();
    let seg = r.result.selected().unwrap();
    assert_eq!(r.change_points_ci.len(), seg.change_points.len());
    let ci = r.change_intervals.as_ref().unwrap();
    assert_eq!(
        ci.replicates,
        regimewatch::watch::replay::CHANGE_INTERVAL_REPLICATES
    );
    assert_eq!(ci.failed, vec![0; seg.change_points.len()]);
    for (j, (&c, &[lo, hi])) in seg
        .change_points
        .iter()
        .zip(&r.change_points_ci)
        .enumerate()
    {
        // Within the span between the neighbouring changes, regimes of ≥ min_len years.
        let a = if j == 0 { 0 } else { seg.change_points[j - 1] };
        let b = seg
            .change_points
            .get(j + 1)
            .copied()
            .unwrap_or(r.years.len());
        assert!(
            a + 2 <= lo && lo <= hi && hi + 2 <= b,
            "{c}: [{lo}, {hi}] in {a}..{b}"
        );
    }
    let v = report::replay::to_json(r);
    assert_eq!(
        v["penalized"]["change_points_ci"],
        json!(r.change_points_ci)
    );
    assert_eq!(v["change_intervals"]["method"], "within-regime bootstrap");
    let k = seg.k;
    assert_eq!(
        v["segmentations"][k - 1]["change_points_ci"],
        json!(r.change_points_ci)
    );
    let text = report::replay::summary(r);
    let [lo, hi] = r.change_points_ci[0];
    let first = format!(
        "{} [{}–{}]",
        r.years[seg.change_points[0]], r.years[lo], r.years[hi]
    );
    assert!(text.contains(&first), "{text}");
    let svg = report::figures::regimes_svg(
        &r.result,
        &r.years,
        &r.feature_names,
        &report::replay::result_intervals(r),
    )
    .unwrap();
    assert!(svg.contains("grey bands: 90% intervals"), "title");
}

/// The weight intervals of the selected regimes: one per regime, inside the simplex's box, and
/// covering the planted weights of the planted regime that overlaps each most in all but one
/// (measured; a found regime that mixes two planted regimes misses).
#[test]
fn every_selected_regime_has_weight_intervals_that_mostly_cover_the_planted_weights() {
    let r = knee_replay();
    assert_eq!(
        r.result,
        fixture_replay().result,
        "confirmation changed the search"
    );
    let seg = r.result.selected().unwrap();
    assert_eq!(r.regime_intervals.len(), seg.regimes.len());
    let planted = truth();
    let planted = planted["regimes"].as_array().unwrap();
    let mut covered = 0;
    for (g, u) in seg.regimes.iter().zip(&r.regime_intervals) {
        assert_eq!(u.intervals.len(), 3);
        assert!((u.confidence - 0.9).abs() < 1e-12);
        for &[lo, hi] in &u.intervals {
            assert!(
                (0.0..=1.0).contains(&lo) && lo <= hi && hi <= 1.0,
                "[{lo}, {hi}]"
            );
        }
        let (a, b) = (r.years[g.start], r.years[g.end]);
        let best = planted
            .iter()
            .max_by_key(|p| {
                let (s, e) = (
                    p["start_year"].as_i64().unwrap() as i32,
                    p["end_year"].as_i64().unwrap() as i32,
                );
                (e.min(b) - s.max(a) + 1).max(0)
            })
            .unwrap();
        let w: Vec<f64> = best["weights"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        covered += usize::from(u.covers(&w));
    }
    // All but one: the knee segmentation has a found regime that straddles a planted change
    // (4 of 5 regimes under the textbook Ledoit–Wolf covariance, 3 of 4 under the default
    // ledoit-wolf-diag; docs/detection.md).
    assert!(
        seg.regimes.len() >= 4 && covered + 1 >= seg.regimes.len(),
        "{covered} of {} regimes covered",
        seg.regimes.len()
    );
    let summary = report::replay::summary(r);
    assert!(
        summary.contains("[intervals: 90% episode-bootstrap"),
        "{summary}"
    );
    // The regime inside the planted 1989–2002 flood regime (ω = 0.00, 0.94, 0.06): its Σ-GIRL
    // fit weighs flood most (measured: deficit 7% · flood 88% · drought 4%, with intervals over
    // most of the simplex), but its mean policy gradient is not significant, so the report says
    // "ω not identified" instead of printing those weights (docs/reservoirs.md, "The live view").
    let line = summary
        .lines()
        .find(|l| l.trim_start().starts_with("1995–"))
        .unwrap_or_else(|| panic!("no regime from 1995: {summary}"));
    assert!(
        line.contains("ω not identified (no significant mean policy gradient"),
        "{line}"
    );
    let g = seg
        .regimes
        .iter()
        .find(|g| r.years[g.start] == 1995)
        .expect("the regime from 1995");
    let w = g.solution.weights().expect("the fit's weights");
    assert!(
        w[1] > w[0] && w[1] > w[2],
        "the fit weighs flood most: {w:?}"
    );
    assert_eq!(g.solution.shown_weights(), None);
}

/// The default replay confirms alarms: few, each with its evidence, the planted 1964 change
/// among them (measured: 1964 confirmed in 1971 and withdrawn in 1992, when the 65-year history
/// stops being significantly different from one regime), and its answer's regimes carry
/// weight intervals.
#[test]
fn the_default_replay_raises_few_confirmed_alarms_each_with_its_evidence() {
    let r = fixture_replay();
    assert!(r.alarms.len() <= 8, "{} confirmed alarms", r.alarms.len());
    assert_eq!(r.tests.len(), r.years.len());
    let mut standing: Vec<usize> = Vec::new();
    for a in &r.alarms {
        assert!(a.confirmed && a.event == "regime_shift");
        match a.kind {
            regimewatch::search::events::ChangeKind::Appeared => {
                assert!(
                    a.evidence.significant && a.evidence.p_value <= 0.05,
                    "{a:?}"
                );
                assert!(
                    a.episode >= a.first_significant + 2,
                    "settled in < 3 years: {a:?}"
                );
                let [lo, hi] = a.interval.expect("a confirmed change has an interval");
                assert!(lo <= hi && hi < r.years.len(), "{a:?}");
                standing.push(a.change_point);
            }
            _ => {
                assert!(a.reason.starts_with("withdrawn"), "{a:?}");
                standing.retain(|&c| c.abs_diff(a.change_point) > 2);
            }
        }
        standing.sort_unstable();
        assert_eq!(standing, a.change_points);
        // the evidence is the test of the push that raised it
        assert_eq!(r.tests[a.episode].as_ref(), Some(&a.evidence));
    }
    assert!(
        r.alarms
            .iter()
            .any(|a| r.year(a.change_point).abs_diff(1960) <= 4),
        "the planted 1960 change is never confirmed: {:?}",
        r.alarms
    );
    let c = r.confirmed.as_ref().expect("confirmation is on by default");
    assert_eq!(c.regimes.len(), c.change_points.len() + 1);
    assert_eq!(r.regime_intervals.len(), c.regimes.len());
    // provisional events are marked as such
    assert!(r.events.iter().all(|e| !e.confirmed));
}

/// The monitor's sink, fed the fixture's years one by one with the same settings, raises
/// exactly the replay's confirmed alarms — also when it is snapshotted and restored halfway.
#[test]
fn the_monitor_sink_confirms_the_same_alarms_as_the_replay_across_a_restore() {
    use regimewatch::sinks::ns_girl::NsSink;
    use regimewatch::transport::sink::{EpisodeMeta, EpisodeSink};
    let r = fixture_replay();
    let settings = ReplaySettings::default();
    let table = fixture_table().unwrap();
    let data = build_dataset(&table, "fixture", settings.pipeline).unwrap();
    let gamma = data.dataset.gamma;
    let new_sink = || {
        NsSink::new(
            "como",
            settings.watcher.clone(),
            settings.confirm.clone(),
            gamma,
        )
        .unwrap()
    };
    let mut sink = new_sink();
    let mut alarms = Vec::new();
    let mut weights = Vec::new();
    let half = data.years.len() / 2;
    for (i, (e, y)) in data.dataset.episodes.iter().zip(&data.years).enumerate() {
        if i == half {
            let state = sink.snapshot().unwrap();
            let text = serde_json::to_string(&state).unwrap();
            sink = new_sink();
            sink.restore(serde_json::from_str(&text).unwrap()).unwrap();
        }
        let meta = EpisodeMeta {
            index: i as u64,
            label: y.to_string(),
            first_seq: 0,
        };
        for ev in sink.on_episode(&meta, e.clone()).unwrap() {
            if ev.kind == "regime_weights" {
                weights.push(ev.detail);
                continue;
            }
            assert_eq!(ev.kind, "regime_shift");
            assert_eq!(ev.detail["confirmed"], Value::Bool(true), "{}", ev.detail);
            alarms.push(ev.detail);
        }
    }
    // the confirmer runs beside the ingest: what it still has comes at the end
    for ev in sink.finish().unwrap() {
        if ev.kind == "regime_weights" {
            weights.push(ev.detail);
            continue;
        }
        assert_eq!(ev.detail["confirmed"], Value::Bool(true), "{}", ev.detail);
        alarms.push(ev.detail);
    }
    // After alarms, the confirmed regimes' weights (computed in the background): at least one
    // report, at most one per alarm (alarms of one episode share one), each covering every
    // episode with one regime more than the changes standing.
    assert!(
        !weights.is_empty() && weights.len() <= alarms.len(),
        "{}",
        weights.len()
    );
    for w in &weights {
        let changes = w["change_points"].as_array().unwrap().len();
        assert_eq!(w["regimes"].as_array().unwrap().len(), changes + 1, "{w}");
    }
    assert_eq!(
        alarms,
        serde_json::to_value(&r.alarms)
            .unwrap()
            .as_array()
            .unwrap()
            .clone()
    );
    assert!(
        !alarms.is_empty(),
        "the fixture raises at least one confirmed alarm"
    );
    let status = sink.status().unwrap();
    assert_eq!(status.detail["provisional"], Value::Bool(true));
    assert!(status.message.contains("test p ="), "{}", status.message);
}
