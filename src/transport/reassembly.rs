//! Episode reassembly: samples (single steps or whole episodes) back into [`Episode`]s, with
//! sequence numbers checked so that gaps, duplicates and cut-off episodes are reported, never
//! silently absorbed.
//!
//! The reassembler keeps two sequence numbers: `committed`, the first step after the last
//! episode it finished (processed, or reported incomplete), and `expected`, the next step it
//! needs. A sample at sequence number `seq` with `n` steps is
//! - **already processed** when `seq + n ≤ committed`: ignored and reported once per run
//!   ([`StreamReport::Duplicates`]), which is how a producer replaying from an earlier
//!   `--from-seq` after a crash is made harmless;
//! - **a restart** when `committed ≤ seq < expected`: the producer went back into the episode in
//!   progress; that partial episode is dropped (reported) and reassembly resumes at `seq`;
//! - **a gap** when `seq > expected`: the missing steps are reported ([`StreamReport::Gap`]), the
//!   episode in progress is dropped, and reassembly resumes with the next whole episode;
//! - **in order** otherwise, and appended to the episode in progress.
//!
//! Values are read straight out of the shared-memory sample into the episode's own storage:
//! the one read of each value on the consumer side.

use serde::{Deserialize, Serialize};

use super::decl::StreamDecl;
use super::payload::{stream_id, SampleHeader};
use crate::data::{ActionSpace, Actions, Episode};

/// An episode reassembled from its steps, with where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct CompletedEpisode {
    /// Episode index in the producer's history.
    pub index: u64,
    /// The episode's label (e.g. its year).
    pub label: String,
    /// Sequence number of its first step.
    pub first_seq: u64,
    /// Sequence number after its last step.
    pub next_seq: u64,
    /// Source timestamp of the sample that ended it (ns since the Unix epoch).
    pub end_ts_ns: u64,
    /// The episode.
    pub episode: Episode,
}

/// What the reassembler noticed on a stream.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum StreamReport {
    /// Steps `expected_seq .. got_seq` never arrived.
    Gap {
        expected_seq: u64,
        got_seq: u64,
        missing_steps: u64,
    },
    /// Steps `first_seq ..= last_seq` had been processed before and were ignored.
    Duplicates {
        first_seq: u64,
        last_seq: u64,
        steps: u64,
    },
    /// An episode that could not be reassembled whole; none of its steps were processed.
    IncompleteEpisode {
        episode: u64,
        label: String,
        first_seq: u64,
        steps_received: u64,
        reason: String,
    },
    /// An episode whose values the data layer rejects (e.g. a non-finite value).
    InvalidEpisode {
        episode: u64,
        label: String,
        first_seq: u64,
        reason: String,
    },
    /// A sample that does not fit the stream's declaration; ignored.
    MalformedSample { seq: u64, reason: String },
    /// The producer published everything; `next_seq` is where a continuation would start.
    StreamEnd { next_seq: u64 },
    /// After a restart from a snapshot, the producer sent seq `got_seq` beyond the resume point
    /// `resume_seq`: processing it would lose the steps between for good, so everything beyond
    /// is held back (ignored) until the producer restarts at `--from-seq resume_seq` or earlier.
    AwaitingRewind { resume_seq: u64, got_seq: u64 },
}

/// The output of the reassembler.
#[derive(Clone, Debug, PartialEq)]
pub enum Reassembled {
    Episode(CompletedEpisode),
    Report(StreamReport),
}

/// Counters of a stream, kept across restarts in the snapshot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StreamCounters {
    pub samples: u64,
    pub steps: u64,
    pub episodes: u64,
    pub duplicate_steps: u64,
    pub gaps: u64,
    pub missing_steps: u64,
    pub incomplete_episodes: u64,
    pub invalid_episodes: u64,
    pub malformed_samples: u64,
    /// Steps ignored while waiting for a producer to rewind after a restart.
    pub held_back_steps: u64,
}

struct Partial {
    episode: u64,
    label: String,
    first_seq: u64,
    first_step: u64,
    steps: u64,
    /// Why this episode cannot be completed (it is only being skipped to its end).
    broken: Option<String>,
    states: Vec<f64>,
    actions: Vec<f64>,
    features: Vec<f64>,
}

/// Reassembles one stream.
pub struct Reassembler {
    service: String,
    stream_id: u64,
    decl: StreamDecl,
    committed: u64,
    expected: u64,
    partial: Option<Partial>,
    duplicates: Option<(u64, u64, u64)>,
    ended: bool,
    awaiting_rewind: bool,
    rewind_reported: bool,
    counters: StreamCounters,
}

impl Reassembler {
    /// A reassembler for stream `service` with declaration `decl`, resuming at sequence number
    /// `resume_seq` (0 for a fresh stream) with the counters of a previous run.
    pub fn new(service: &str, decl: StreamDecl, resume_seq: u64, counters: StreamCounters) -> Self {
        Reassembler {
            service: service.to_string(),
            stream_id: stream_id(service),
            decl,
            committed: resume_seq,
            expected: resume_seq,
            partial: None,
            duplicates: None,
            ended: false,
            awaiting_rewind: false,
            rewind_reported: false,
            counters,
        }
    }

    /// Resuming from a snapshot: until a sample at or before the resume point arrives, samples
    /// beyond it are held back and reported ([`StreamReport::AwaitingRewind`]) instead of being
    /// treated as a gap, so a producer that did not rewind cannot make episodes be lost.
    pub fn strict_resume(mut self) -> Self {
        self.awaiting_rewind = true;
        self
    }

    /// The counters so far.
    pub fn counters(&self) -> StreamCounters {
        self.counters
    }

    /// True while an episode is partly received.
    pub fn in_episode(&self) -> bool {
        self.partial.is_some()
    }

    /// True after an end-of-stream marker (until new data arrives).
    pub fn ended(&self) -> bool {
        self.ended
    }

    /// The first step after the last finished episode.
    pub fn committed_seq(&self) -> u64 {
        self.committed
    }

    /// The next step this stream needs from its producer so that nothing is lost and nothing
    /// duplicated: inside the episode in progress while its first steps are held, otherwise the
    /// first step after the last finished episode (what [`crate::transport::position`]
    /// publishes as `next_seq`).
    pub fn next_needed_seq(&self) -> u64 {
        match &self.partial {
            Some(p) if p.broken.is_some() => self.committed,
            _ if self.awaiting_rewind => self.committed,
            _ => self.expected,
        }
    }

    /// Takes one sample: header `h` and its values.
    pub fn accept(&mut self, h: &SampleHeader, values: &[f64], out: &mut Vec<Reassembled>) {
        self.counters.samples += 1;
        let width = self.decl.width();
        if h.stream_id != self.stream_id {
            return self.malformed(
                h.seq,
                format!(
                    "the sample belongs to another stream (id {:#x}, expected {:#x} for '{}')",
                    h.stream_id, self.stream_id, self.service
                ),
                out,
            );
        }
        if self.awaiting_rewind {
            if h.seq > self.expected {
                self.counters.held_back_steps += u64::from(h.n_steps);
                if !self.rewind_reported {
                    self.rewind_reported = true;
                    out.push(Reassembled::Report(StreamReport::AwaitingRewind {
                        resume_seq: self.expected,
                        got_seq: h.seq,
                    }));
                }
                return;
            }
            self.awaiting_rewind = false;
        }
        if h.ends_stream() {
            self.flush(out);
            if self.partial.is_some() {
                self.abandon("the stream ended in the middle of it", out);
            }
            self.ended = true;
            out.push(Reassembled::Report(StreamReport::StreamEnd {
                next_seq: h.seq,
            }));
            return;
        }
        let n = u64::from(h.n_steps);
        if h.width as usize != width || n == 0 || values.len() as u64 != n * width as u64 {
            return self.malformed(
                h.seq,
                format!(
                    "{} values for {} steps of width {} (the stream declares width {width}: {})",
                    values.len(),
                    h.n_steps,
                    h.width,
                    self.decl.describe()
                ),
                out,
            );
        }
        self.ended = false;
        self.counters.steps += n;
        let seq = h.seq;
        if seq + n <= self.committed {
            self.counters.duplicate_steps += n;
            self.duplicates = Some(match self.duplicates {
                Some((first, last, count)) if seq == last + 1 => (first, seq + n - 1, count + n),
                Some(run) => {
                    self.push_duplicates(run, out);
                    (seq, seq + n - 1, n)
                }
                None => (seq, seq + n - 1, n),
            });
            return;
        }
        self.flush(out);
        if seq < self.expected {
            if self.partial.is_some() {
                self.abandon(&format!("the producer restarted it at seq {seq}"), out);
            }
            self.expected = self.committed;
            if seq < self.committed {
                return self.malformed(
                    seq,
                    format!(
                        "steps {seq}..{} straddle the last processed step {}",
                        seq + n,
                        self.committed
                    ),
                    out,
                );
            }
        }
        if seq > self.expected {
            self.counters.gaps += 1;
            self.counters.missing_steps += seq - self.expected;
            out.push(Reassembled::Report(StreamReport::Gap {
                expected_seq: self.expected,
                got_seq: seq,
                missing_steps: seq - self.expected,
            }));
            if self.partial.is_some() {
                self.abandon(&format!("steps {}..{seq} are missing", self.expected), out);
            }
            self.committed = seq;
            self.expected = seq;
        }
        // in order
        if let Some(p) = &self.partial {
            if h.episode != p.episode || u64::from(h.step) != p.first_step + p.steps {
                let reason = if h.step == 0 {
                    format!(
                        "episode {} began before it ended (no end-of-episode mark)",
                        h.episode
                    )
                } else {
                    format!(
                        "it was followed by step {} of episode {}",
                        h.step, h.episode
                    )
                };
                self.abandon(&reason, out);
            }
        }
        let p = self.partial.get_or_insert_with(|| Partial {
            episode: h.episode,
            label: h.label(),
            first_seq: seq,
            first_step: u64::from(h.step),
            steps: 0,
            broken: (h.step != 0).then(|| {
                format!(
                    "it began at step {}: its earlier steps were not received",
                    h.step
                )
            }),
            states: Vec::new(),
            actions: Vec::new(),
            features: Vec::new(),
        });
        p.steps += n;
        if p.broken.is_none() {
            let (ds, da) = (self.decl.state_dim, self.decl.action_width());
            for row in values.chunks_exact(width) {
                p.states.extend_from_slice(&row[..ds]);
                p.actions.extend_from_slice(&row[ds..ds + da]);
                p.features.extend_from_slice(&row[ds + da..]);
            }
        }
        self.expected = seq + n;
        if h.ends_episode() {
            let p = self
                .partial
                .take()
                .expect("the partial episode was just inserted");
            self.committed = self.expected;
            self.finish(p, h.source_ts_ns, out);
        }
    }

    /// Drops the episode in progress, reporting `reason` (e.g. its producer died). A producer
    /// that restarts at the episode's first step is then accepted without a gap.
    pub fn abandon(&mut self, reason: &str, out: &mut Vec<Reassembled>) {
        if let Some(p) = self.partial.take() {
            self.counters.incomplete_episodes += 1;
            let why = match &p.broken {
                Some(b) => format!("{b}; {reason}"),
                None => reason.to_string(),
            };
            out.push(Reassembled::Report(StreamReport::IncompleteEpisode {
                episode: p.episode,
                label: p.label,
                first_seq: p.first_seq,
                steps_received: p.steps,
                reason: why,
            }));
        }
        self.expected = self.committed;
    }

    /// Reports a pending run of duplicates.
    pub fn flush(&mut self, out: &mut Vec<Reassembled>) {
        if let Some(run) = self.duplicates.take() {
            self.push_duplicates(run, out);
        }
    }

    fn push_duplicates(&self, (first, last, steps): (u64, u64, u64), out: &mut Vec<Reassembled>) {
        out.push(Reassembled::Report(StreamReport::Duplicates {
            first_seq: first,
            last_seq: last,
            steps,
        }));
    }

    fn malformed(&mut self, seq: u64, reason: String, out: &mut Vec<Reassembled>) {
        self.counters.malformed_samples += 1;
        out.push(Reassembled::Report(StreamReport::MalformedSample {
            seq,
            reason,
        }));
    }

    fn finish(&mut self, p: Partial, end_ts_ns: u64, out: &mut Vec<Reassembled>) {
        if let Some(reason) = p.broken {
            self.counters.incomplete_episodes += 1;
            out.push(Reassembled::Report(StreamReport::IncompleteEpisode {
                episode: p.episode,
                label: p.label,
                first_seq: p.first_seq,
                steps_received: p.steps,
                reason,
            }));
            return;
        }
        let what = format!("stream '{}', episode {}", self.service, p.episode);
        let actions = match self.decl.actions {
            ActionSpace::Continuous { dim } => Ok(Actions::Continuous {
                dim,
                values: p.actions,
            }),
            ActionSpace::Discrete { n_actions } => p
                .actions
                .iter()
                .enumerate()
                .map(|(t, &a)| {
                    if a >= 0.0 && a.fract() == 0.0 && a < n_actions as f64 {
                        Ok(a as usize)
                    } else {
                        Err(format!(
                            "step {t}: action {a} is not an index in 0..{n_actions}"
                        ))
                    }
                })
                .collect::<Result<Vec<_>, _>>()
                .map(|values| Actions::Discrete { n_actions, values }),
        };
        let episode = actions.and_then(|actions| {
            Episode::new(
                &what,
                self.decl.state_dim,
                p.states,
                actions,
                self.decl.n_features,
                p.features,
            )
            .map_err(|e| e.to_string())
        });
        match episode {
            Ok(episode) => {
                self.counters.episodes += 1;
                out.push(Reassembled::Episode(CompletedEpisode {
                    index: p.episode,
                    label: p.label,
                    first_seq: p.first_seq,
                    next_seq: self.committed,
                    end_ts_ns,
                    episode,
                }));
            }
            Err(reason) => {
                self.counters.invalid_episodes += 1;
                out.push(Reassembled::Report(StreamReport::InvalidEpisode {
                    episode: p.episode,
                    label: p.label,
                    first_seq: p.first_seq,
                    reason,
                }));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transport::payload::{encode_label, END_OF_EPISODE, END_OF_STREAM};

    const SVC: &str = "test/reassembly";

    fn decl() -> StreamDecl {
        StreamDecl {
            state_dim: 1,
            actions: ActionSpace::Discrete { n_actions: 3 },
            n_features: 1,
            gamma: 0.9,
        }
    }

    /// Steps of episode `e` (length `len`, starting at seq `base`): state = seq, action = seq % 3,
    /// feature = -seq.
    fn step(base: u64, e: u64, t: u32, len: u32) -> (SampleHeader, Vec<f64>) {
        let seq = base + u64::from(t);
        let h = SampleHeader {
            stream_id: stream_id(SVC),
            seq,
            episode: e,
            step: t,
            n_steps: 1,
            flags: if t + 1 == len { END_OF_EPISODE } else { 0 },
            width: 3,
            label: encode_label(&format!("y{e}")).unwrap(),
            ..Default::default()
        };
        (h, vec![seq as f64, (seq % 3) as f64, -(seq as f64)])
    }

    fn feed(r: &mut Reassembler, samples: &[(SampleHeader, Vec<f64>)]) -> Vec<Reassembled> {
        let mut out = Vec::new();
        for (h, v) in samples {
            r.accept(h, v, &mut out);
        }
        out
    }

    fn episode_steps(base: u64, e: u64, len: u32) -> Vec<(SampleHeader, Vec<f64>)> {
        (0..len).map(|t| step(base, e, t, len)).collect()
    }

    fn episodes(out: &[Reassembled]) -> Vec<(u64, u64, usize)> {
        out.iter()
            .filter_map(|o| match o {
                Reassembled::Episode(c) => Some((c.index, c.first_seq, c.episode.len())),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn in_order_steps_make_whole_episodes_with_their_values() {
        let mut r = Reassembler::new(SVC, decl(), 0, StreamCounters::default());
        let mut s = episode_steps(0, 0, 3);
        s.extend(episode_steps(3, 1, 2));
        let out = feed(&mut r, &s);
        assert_eq!(episodes(&out), vec![(0, 0, 3), (1, 3, 2)]);
        let Reassembled::Episode(c) = &out[1] else {
            panic!()
        };
        assert_eq!(c.episode.states(), &[3.0, 4.0]);
        assert_eq!(c.episode.all_features(), &[-3.0, -4.0]);
        assert_eq!(c.episode.discrete_action(1), Some(1));
        assert_eq!(c.label, "y1");
        assert_eq!(r.committed_seq(), 5);
    }

    #[test]
    fn a_gap_drops_the_cut_episode_and_resumes_at_the_next_whole_one() {
        let mut r = Reassembler::new(SVC, decl(), 0, StreamCounters::default());
        let mut s = episode_steps(0, 0, 3);
        s.remove(1); // seq 1 lost
        s.extend(episode_steps(3, 1, 2));
        let out = feed(&mut r, &s);
        assert_eq!(episodes(&out), vec![(1, 3, 2)]);
        assert!(out.contains(&Reassembled::Report(StreamReport::Gap {
            expected_seq: 1,
            got_seq: 2,
            missing_steps: 1
        })));
        assert!(out.iter().any(|o| matches!(
            o,
            Reassembled::Report(StreamReport::IncompleteEpisode {
                episode: 0,
                steps_received: 1,
                ..
            })
        )));
        // the tail of episode 0 (seq 2) began mid-episode: reported too, never processed
        let c = r.counters();
        assert_eq!(
            (c.episodes, c.gaps, c.missing_steps, c.incomplete_episodes),
            (1, 1, 1, 2)
        );
    }

    #[test]
    fn already_processed_steps_are_reported_once_per_run_and_ignored() {
        let mut r = Reassembler::new(SVC, decl(), 3, StreamCounters::default());
        let mut s = episode_steps(0, 0, 3);
        s.extend(episode_steps(3, 1, 2));
        let out = feed(&mut r, &s);
        assert_eq!(episodes(&out), vec![(1, 3, 2)]);
        assert_eq!(
            out[0],
            Reassembled::Report(StreamReport::Duplicates {
                first_seq: 0,
                last_seq: 2,
                steps: 3
            })
        );
    }

    #[test]
    fn a_producer_restarting_mid_episode_replaces_the_partial_episode() {
        let mut r = Reassembler::new(SVC, decl(), 0, StreamCounters::default());
        let full = episode_steps(0, 0, 4);
        let mut s = full[..2].to_vec();
        s.extend(full.iter().cloned()); // restart from seq 0
        let out = feed(&mut r, &s);
        assert_eq!(episodes(&out), vec![(0, 0, 4)]);
        assert_eq!(r.counters().incomplete_episodes, 1);
        assert_eq!(r.counters().gaps, 0);
    }

    #[test]
    fn an_abandoned_episode_can_be_resent_from_its_start() {
        let mut r = Reassembler::new(SVC, decl(), 0, StreamCounters::default());
        let full = episode_steps(0, 0, 4);
        let mut out = feed(&mut r, &full[..3]);
        r.abandon("the producer died", &mut out);
        assert!(
            matches!(&out[0], Reassembled::Report(StreamReport::IncompleteEpisode { reason, .. }) if reason == "the producer died")
        );
        let out = feed(&mut r, &full);
        assert_eq!(episodes(&out), vec![(0, 0, 4)]);
        assert_eq!(r.counters().gaps, 0);
    }

    #[test]
    fn whole_episode_samples_and_stream_end() {
        let mut r = Reassembler::new(SVC, decl(), 0, StreamCounters::default());
        let steps = episode_steps(0, 7, 3);
        let mut h = steps[0].0;
        h.n_steps = 3;
        h.flags = END_OF_EPISODE;
        let values: Vec<f64> = steps.iter().flat_map(|(_, v)| v.clone()).collect();
        let mut out = Vec::new();
        r.accept(&h, &values, &mut out);
        let end = SampleHeader {
            seq: 3,
            flags: END_OF_STREAM,
            n_steps: 0,
            ..h
        };
        r.accept(&end, &[], &mut out);
        assert_eq!(episodes(&out), vec![(7, 0, 3)]);
        assert_eq!(
            out[1],
            Reassembled::Report(StreamReport::StreamEnd { next_seq: 3 })
        );
        assert!(r.ended());
    }

    #[test]
    fn a_resumed_stream_holds_back_samples_beyond_the_resume_point_until_the_producer_rewinds() {
        let mut r = Reassembler::new(SVC, decl(), 3, StreamCounters::default()).strict_resume();
        let mut s = episode_steps(0, 0, 3);
        s.extend(episode_steps(3, 1, 2));
        s.extend(episode_steps(5, 2, 2));
        // the old producer goes on at episode 2, then a restarted one replays from seq 0
        let mut samples = s[5..].to_vec();
        samples.extend(s.iter().cloned());
        let out = feed(&mut r, &samples);
        assert_eq!(
            out[0],
            Reassembled::Report(StreamReport::AwaitingRewind {
                resume_seq: 3,
                got_seq: 5
            })
        );
        assert_eq!(episodes(&out), vec![(1, 3, 2), (2, 5, 2)]);
        assert_eq!(r.counters().held_back_steps, 2);
        assert_eq!(r.counters().gaps, 0);
    }

    #[test]
    fn wrong_width_and_bad_actions_are_reported_not_processed() {
        let mut r = Reassembler::new(SVC, decl(), 0, StreamCounters::default());
        let (mut h, _) = step(0, 0, 0, 1);
        h.width = 4;
        let mut out = Vec::new();
        r.accept(&h, &[0.0; 4], &mut out);
        assert!(
            matches!(&out[0], Reassembled::Report(StreamReport::MalformedSample { reason, .. }) if reason.contains("declares width 3"))
        );
        let (h, _) = step(0, 0, 0, 1);
        r.accept(&h, &[0.0, 5.0, 0.0], &mut out);
        assert!(
            matches!(&out[1], Reassembled::Report(StreamReport::InvalidEpisode { reason, .. }) if reason.contains("not an index in 0..3"))
        );
        assert_eq!(r.counters().episodes, 0);
    }
}
