//! The transport in one process: flow control (drop counts what a full subscriber missed,
//! block waits and can be interrupted) and the events service.

mod common;

use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};

use iceoryx2::prelude::PortFactory as _;
use regimewatch::data::{Actions, Dataset, Episode};
use regimewatch::transport::monitor::{self, MonitorSettings};
use regimewatch::transport::node::{cleanup_dead_nodes, create_node};
use regimewatch::transport::record::Output;
use regimewatch::transport::{
    feed, service, CountingSinkFactory, FeedEnd, FeedSettings, FlowControl, Shutdown,
};

fn dataset(episodes: usize, len: usize) -> Dataset {
    let eps = (0..episodes)
        .map(|e| {
            let v = |k: usize| (e * len + k) as f64;
            Episode::new(
                "t",
                1,
                (0..len).map(v).collect(),
                Actions::Discrete {
                    n_actions: 2,
                    values: (0..len).map(|k| k % 2).collect(),
                },
                1,
                (0..len).map(|k| -v(k)).collect(),
            )
            .unwrap()
        })
        .collect();
    Dataset::new("t", eps, vec![], vec![], vec![], 0.9).unwrap()
}

fn settings(service: &str, flow: FlowControl) -> FeedSettings {
    FeedSettings {
        service: service.to_string(),
        per_episode: false,
        rate: None,
        from_seq: 0,
        flow,
        subscribers: 1,
        wait_timeout: Duration::from_secs(20),
        ack_timeout: Duration::from_millis(50),
        resume_on_loss: false,
        reconnect_timeout: None,
    }
}

/// Runs `feed` on a thread (its own iceoryx2 node) while this thread holds a subscriber that
/// reads nothing until `release` returns; then drains it. Returns the feed's outcome and the
/// sequence numbers received.
fn feed_against_a_stalled_subscriber(
    flow: FlowControl,
    release: impl FnOnce(&Shutdown),
) -> (regimewatch::transport::FeedOutcome, Vec<u64>) {
    let name = common::unique("rwtest-lib", "flow");
    let shutdown = Shutdown::new();
    let feeder = {
        let (name, shutdown) = (name.clone(), shutdown.clone());
        thread::spawn(move || feed(&dataset(3, 1000), &settings(&name, flow), &shutdown))
    };
    let node = create_node("rwtest").unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    let (svc, _) = loop {
        if let Some(s) = service::open(&node, &name).unwrap() {
            break s;
        }
        assert!(
            Instant::now() < deadline,
            "the feed never created its service"
        );
        thread::sleep(Duration::from_millis(2));
    };
    let sub = svc
        .subscriber_builder()
        .buffer_size(service::SUBSCRIBER_BUFFER)
        .create()
        .unwrap();
    // a subscriber connects to publishers when it polls: poll once, as a monitor would
    // a subscriber connects to a publisher when it polls after the publisher appeared: do so
    // once, as a monitor's polling loop would, then stall
    while svc.dynamic_config().number_of_publishers() == 0 {
        assert!(
            Instant::now() < deadline,
            "the feed never created its publisher"
        );
        thread::sleep(Duration::from_millis(1));
    }
    let mut seqs = Vec::new();
    if let Some(s) = sub.receive().unwrap() {
        seqs.push(s.user_header().seq);
    }
    release(&shutdown);
    loop {
        while let Some(s) = sub.receive().unwrap() {
            if s.user_header().n_steps > 0 {
                seqs.push(s.user_header().seq);
            }
        }
        if feeder.is_finished() {
            break;
        }
        assert!(Instant::now() < deadline, "the feed did not end");
        thread::sleep(Duration::from_millis(1));
    }
    let outcome = feeder.join().unwrap().unwrap();
    while let Some(s) = sub.receive().unwrap() {
        if s.user_header().n_steps > 0 {
            seqs.push(s.user_header().seq);
        }
    }
    (outcome, seqs)
}

#[test]
fn drop_mode_counts_exactly_what_a_full_subscriber_missed() {
    // the subscriber reads nothing until the feed has sent everything
    let (outcome, seqs) = feed_against_a_stalled_subscriber(FlowControl::Drop, |_| {
        thread::sleep(Duration::from_millis(300));
    });
    assert_eq!(outcome.end, FeedEnd::Finished);
    assert_eq!(
        outcome.stats.samples, 3001,
        "3000 steps and the end-of-stream marker"
    );
    assert!(outcome.stats.dropped > 0);
    // every sample is either received or counted as dropped
    let received_end = 1; // the end-of-stream marker may be received or dropped
    assert!(
        outcome.stats.dropped + seqs.len() as u64 + received_end >= 3001
            && outcome.stats.dropped + seqs.len() as u64 <= 3001,
        "dropped {} + received {} vs 3001 sent",
        outcome.stats.dropped,
        seqs.len()
    );
    assert_eq!(
        seqs,
        (0..seqs.len() as u64).collect::<Vec<_>>(),
        "the buffer keeps the oldest"
    );
    cleanup_dead_nodes().unwrap();
}

#[test]
fn blocking_mode_waits_for_a_full_subscriber_loses_nothing_and_stops_on_request() {
    let (outcome, seqs) = feed_against_a_stalled_subscriber(FlowControl::Block, |shutdown| {
        thread::sleep(Duration::from_millis(300));
        shutdown.request();
    });
    assert_eq!(
        outcome.end,
        FeedEnd::Interrupted,
        "{outcome:?}, {} received",
        seqs.len()
    );
    assert_eq!(outcome.stats.dropped, 0);
    assert!(outcome.next_seq < 3000, "the feed must have been blocked");
    // everything sent before the interruption was delivered, in order, nothing missing
    assert_eq!(seqs, (0..outcome.next_seq).collect::<Vec<_>>());
    cleanup_dead_nodes().unwrap();
}

/// A monitor with the counting sink on `name` until the end of the stream, republishing its
/// records on `NAME/events` (where a feed reads its acknowledgement); `spin`: busy-polling.
fn counting_monitor(
    name: &str,
    spin: bool,
) -> thread::JoinHandle<regimewatch::error::Result<monitor::MonitorOutcome>> {
    let settings = MonitorSettings {
        services: vec![name.to_string()],
        state_dir: None,
        until_end: true,
        publish_events: true,
        measure: false,
        spin,
        ingest_cpu: None,
    };
    thread::spawn(move || {
        monitor::run(
            &settings,
            Arc::new(CountingSinkFactory),
            Output::discard(),
            Shutdown::new(),
        )
    })
}

#[test]
fn the_monitor_republishes_its_records_on_the_events_service() {
    let name = common::unique("rwtest-lib", "events");
    let d = dataset(3, 10);
    let mon = counting_monitor(&name, false);
    // a reader of NAME/events, polling as a program would
    let reader = {
        let name = name.clone();
        thread::spawn(move || {
            let node = create_node("rwtest-events").unwrap();
            let events =
                regimewatch::transport::events::EventSubscriber::new(&node, &name).unwrap();
            let mut records = Vec::new();
            let deadline = Instant::now() + Duration::from_secs(20);
            while !records
                .iter()
                .any(|v: &serde_json::Value| v["event"] == "summary")
            {
                match events.receive().unwrap() {
                    Some(v) => records.push(v),
                    None => {
                        assert!(Instant::now() < deadline, "events so far: {records:?}");
                        thread::sleep(Duration::from_millis(1));
                    }
                }
            }
            records
        })
    };
    let mut s = settings(&name, FlowControl::Block);
    s.ack_timeout = Duration::from_secs(10);
    let fed = feed(&d, &s, &Shutdown::new()).unwrap();
    assert_eq!(
        fed.acknowledged,
        Some(true),
        "the monitor acknowledges the end of stream"
    );
    let outcome = mon.join().unwrap().unwrap();
    assert_eq!(outcome.streams[0].counters.episodes, 3);
    let records = reader.join().unwrap();
    for v in &records {
        assert_eq!(v["stream"], name.as_str());
        if v["event"] == "episode" {
            assert_eq!(v["steps"], 10);
        }
    }
    let kinds: Vec<&str> = records
        .iter()
        .map(|v| v["event"].as_str().unwrap())
        .collect();
    assert_eq!(
        kinds,
        [
            "stream_open",
            "episode",
            "episode",
            "episode",
            "stream_end",
            "summary"
        ]
    );
    cleanup_dead_nodes().unwrap();
}

/// `--spin`: a busy-polling ingest delivers the same episodes, in order, nothing lost.
#[test]
fn a_spinning_monitor_receives_every_episode_intact() {
    let name = common::unique("rwtest-lib", "spin");
    let d = dataset(4, 25);
    let mon = counting_monitor(&name, true);
    let mut s = settings(&name, FlowControl::Block);
    s.ack_timeout = Duration::from_secs(10);
    let fed = feed(&d, &s, &Shutdown::new()).unwrap();
    assert_eq!(fed.acknowledged, Some(true));
    let outcome = mon.join().unwrap().unwrap();
    let c = &outcome.streams[0].counters;
    assert_eq!((c.episodes, c.steps, c.gaps), (4, 100, 0));
    // the counting sink's digests: every episode as it was sent
    let seen = outcome.streams[0].sink_summary["seen"].as_array().unwrap();
    assert_eq!(seen.len(), 4);
    for (e, v) in d.episodes.iter().zip(seen) {
        assert_eq!(v["digest"], regimewatch::transport::sink::episode_digest(e));
    }
    cleanup_dead_nodes().unwrap();
}
