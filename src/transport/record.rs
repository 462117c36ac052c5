//! What the monitor tells people and programs: one [`Record`] per fact, rendered as one human
//! line or one JSON object (`{"event": …, "stream": …, …}`), and republished on `NAME/events`.

use std::io::Write;

use serde::Serialize;
use serde_json::{json, Map, Value};

use super::decl::StreamDecl;
use super::reassembly::{StreamCounters, StreamReport};
use super::sink::{EpisodeMeta, SinkEvent, SinkStatus};

/// One fact about a stream.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    /// The stream (service name); empty for facts about the whole monitor.
    pub stream: String,
    /// snake_case kind: the `event` field of the JSON line.
    pub event: String,
    /// One human line (without the stream prefix).
    pub human: String,
    /// The facts, a JSON object.
    pub detail: Map<String, Value>,
}

fn object(v: impl Serialize) -> Map<String, Value> {
    match serde_json::to_value(v) {
        Ok(Value::Object(m)) => m,
        Ok(other) => {
            let mut m = Map::new();
            m.insert("value".into(), other);
            m
        }
        Err(e) => {
            let mut m = Map::new();
            m.insert("serialization_error".into(), Value::String(e.to_string()));
            m
        }
    }
}

impl Record {
    fn new(stream: &str, event: &str, human: String, detail: Map<String, Value>) -> Self {
        Record {
            stream: stream.to_string(),
            event: event.to_string(),
            human,
            detail,
        }
    }

    /// The JSON object: `event`, `stream`, `schema` ([`crate::base::RECORD_SCHEMA`]), then the
    /// details.
    pub fn to_json(&self) -> Value {
        let mut m = Map::new();
        m.insert("event".into(), Value::String(self.event.clone()));
        m.insert("stream".into(), Value::String(self.stream.clone()));
        m.insert("schema".into(), json!(crate::base::RECORD_SCHEMA));
        for (k, v) in &self.detail {
            if k != "event" && k != "stream" && k != "schema" {
                m.insert(k.clone(), v.clone());
            }
        }
        Value::Object(m)
    }

    /// The human line, `[stream] …`.
    pub fn to_human(&self) -> String {
        if self.stream.is_empty() {
            self.human.clone()
        } else {
            format!("[{}] {}", self.stream, self.human)
        }
    }

    /// The monitor waits for a producer to create the stream.
    pub fn waiting(stream: &str) -> Self {
        Self::new(
            stream,
            "waiting",
            "waiting for a producer to create the stream".into(),
            Map::new(),
        )
    }

    /// Dead processes' shared-memory resources were removed at start.
    pub fn cleaned(count: usize) -> Self {
        Self::new(
            "",
            "stale_resources_cleaned",
            format!("removed the shared-memory resources of {count} dead process(es)"),
            object(json!({ "dead_nodes": count })),
        )
    }

    /// The stream is open; reassembly resumes at `resume_seq`.
    pub fn opened(
        stream: &str,
        decl: &StreamDecl,
        feature_names: &[String],
        resume_seq: u64,
        episodes: u64,
        sink: &str,
    ) -> Self {
        let human = if resume_seq == 0 {
            format!("stream open: {}; sink {sink}", decl.describe())
        } else {
            format!(
                "stream open: {}; sink {sink}; resumed from the snapshot after {episodes} episode(s): the next step expected is seq {resume_seq} (restart the producer from seq {resume_seq} or earlier)",
                decl.describe()
            )
        };
        Self::new(
            stream,
            "stream_open",
            human,
            object(
                json!({ "decl": decl, "feature_names": feature_names, "resume_seq": resume_seq, "episodes_processed": episodes, "sink": sink }),
            ),
        )
    }

    /// The stream's snapshot does not fit what the service declares; the stream is refused.
    pub fn refused(stream: &str, reason: &str) -> Self {
        Self::new(
            stream,
            "stream_refused",
            format!("REFUSED: {reason}; nothing of this stream is processed"),
            object(json!({ "reason": reason })),
        )
    }

    /// An episode was decided (the status line).
    pub fn episode(
        stream: &str,
        ep: &EpisodeMeta,
        next_seq: u64,
        steps: usize,
        decision_ns: u64,
        queued: usize,
        counters: &StreamCounters,
    ) -> Self {
        let human = format!(
            "episode {} ({}): seq {}..{next_seq}, {steps} steps, decided in {:.3} ms; queue {queued}; totals: {} episodes, {} gaps, {} duplicate steps, {} incomplete",
            ep.index,
            ep.label,
            ep.first_seq,
            decision_ns as f64 / 1e6,
            counters.episodes,
            counters.gaps,
            counters.duplicate_steps,
            counters.incomplete_episodes
        );
        let detail = object(json!({
            "episode": ep.index,
            "label": ep.label,
            "first_seq": ep.first_seq,
            "next_seq": next_seq,
            "steps": steps,
            "decision_ns": decision_ns,
            "queued": queued,
            "counters": counters,
        }));
        Self::new(stream, "episode", human, detail)
    }

    /// The status line with the sink's status: its message appended to the human line, its
    /// facts as the `status` field.
    pub fn with_status(mut self, status: Option<&SinkStatus>) -> Self {
        if let Some(s) = status {
            self.human.push_str("; ");
            self.human.push_str(&s.message);
            self.detail.insert("status".into(), s.detail.clone());
        }
        self
    }

    /// Something the reassembler noticed.
    pub fn report(stream: &str, r: &StreamReport) -> Self {
        let (event, human) = match r {
            StreamReport::Gap { expected_seq, got_seq, missing_steps } => (
                "gap",
                format!("GAP: steps {expected_seq}..{got_seq} never arrived ({missing_steps} steps); the episode they belong to is not processed"),
            ),
            StreamReport::Duplicates { first_seq, last_seq, steps } => (
                "duplicates",
                format!("ignored steps {first_seq}..={last_seq} ({steps} steps): already processed"),
            ),
            StreamReport::IncompleteEpisode { episode, label, first_seq, steps_received, reason } => (
                "incomplete_episode",
                format!("INCOMPLETE episode {episode} ({label}) from seq {first_seq}: {steps_received} steps received, not processed: {reason}"),
            ),
            StreamReport::InvalidEpisode { episode, label, first_seq, reason } => (
                "invalid_episode",
                format!("INVALID episode {episode} ({label}) from seq {first_seq}, not processed: {reason}"),
            ),
            StreamReport::MalformedSample { seq, reason } => {
                ("malformed_sample", format!("MALFORMED sample at seq {seq}, ignored: {reason}"))
            }
            StreamReport::AwaitingRewind { resume_seq, got_seq } => (
                "awaiting_rewind",
                format!("HELD BACK: the producer sent seq {got_seq} but this monitor resumed at seq {resume_seq}; samples beyond it are ignored until the producer restarts from seq {resume_seq} (or earlier)"),
            ),
            StreamReport::StreamEnd { next_seq } => (
                "stream_end",
                format!("the producer finished; a continuation starts at seq {next_seq}"),
            ),
        };
        Self::new(stream, event, human, object(r))
    }

    /// What a sink concluded about an episode.
    pub fn sink_event(stream: &str, ep: &EpisodeMeta, e: &SinkEvent) -> Self {
        let ep = e.about.as_ref().unwrap_or(ep);
        let mut detail = object(&e.detail);
        detail.insert("episode".into(), json!(ep.index));
        detail.insert("label".into(), json!(ep.label));
        detail.insert("message".into(), json!(e.message));
        Self::new(
            stream,
            &e.kind,
            format!(
                "{} after episode {} ({}): {}",
                e.kind, ep.index, ep.label, e.message
            ),
            detail,
        )
    }

    /// The sink failed on an episode: the stream stops being processed, its state stays that of
    /// the last good episode.
    pub fn sink_failed(stream: &str, ep: &EpisodeMeta, error: &str) -> Self {
        Self::new(
            stream,
            "sink_error",
            format!("SINK ERROR on episode {} ({}): {error}; the stream's state stays at the previous episode and further episodes are not processed", ep.index, ep.label),
            object(json!({ "episode": ep.index, "label": ep.label, "error": error })),
        )
    }

    /// The final summary of a stream.
    /// `sink` is the sink's summary (JSON), `sink_line` the same as one human phrase.
    pub fn summary(
        stream: &str,
        counters: &StreamCounters,
        resume_seq: u64,
        sink: &Value,
        sink_line: &str,
    ) -> Self {
        let c = counters;
        Self::new(
            stream,
            "summary",
            format!(
                "summary: {} episodes processed, {} samples ({} steps), {} gaps ({} missing steps), {} duplicate steps, {} incomplete, {} invalid, {} malformed, {} held back; resume at seq {resume_seq}; sink: {sink_line}",
                c.episodes, c.samples, c.steps, c.gaps, c.missing_steps, c.duplicate_steps, c.incomplete_episodes, c.invalid_episodes, c.malformed_samples, c.held_back_steps
            ),
            object(json!({ "counters": c, "resume_seq": resume_seq, "sink": sink })),
        )
    }
}

/// How records are printed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Human,
    Json,
}

/// Something else handed every record's JSON object (e.g. the dashboard's hub).
type Tap = Box<dyn FnMut(&Value) + Send>;

/// Prints records, one line each.
pub struct Output {
    format: Format,
    writer: Box<dyn Write + Send>,
    /// Also handed every record (e.g. the dashboard's hub); must not block.
    taps: Vec<Tap>,
}

impl Output {
    /// Prints to `writer` in `format`.
    pub fn new(format: Format, writer: Box<dyn Write + Send>) -> Self {
        Output {
            format,
            writer,
            taps: Vec::new(),
        }
    }

    /// Also hands every record's JSON object to `tap` (after printing it). The tap runs on the
    /// thread that emits (the monitor's solver thread), so it must return at once: e.g. a
    /// `try_send`.
    pub fn with_tap(mut self, tap: impl FnMut(&Value) + Send + 'static) -> Self {
        self.taps.push(Box::new(tap));
        self
    }

    /// Prints nothing (benchmarks).
    pub fn discard() -> Self {
        Output::new(Format::Json, Box::new(std::io::sink()))
    }

    /// Whether [`Output::emit_json`] reads the record's JSON object (JSON lines or taps): a
    /// caller that needs the object anyway builds it once and passes it.
    pub fn wants_json(&self) -> bool {
        self.format == Format::Json || !self.taps.is_empty()
    }

    /// Prints one record. A closed output (e.g. a closed pipe) is not an error of the monitor.
    pub fn emit(&mut self, r: &Record) {
        let json = self.wants_json().then(|| r.to_json());
        self.emit_json(r, json.as_ref());
    }

    /// [`Output::emit`] with the record's JSON object already built (`r.to_json()`; required
    /// when [`Output::wants_json`]).
    pub fn emit_json(&mut self, r: &Record, json: Option<&Value>) {
        let line = match (self.format, json) {
            (Format::Json, Some(v)) => v.to_string(),
            (Format::Json, None) => r.to_json().to_string(),
            (Format::Human, _) => r.to_human(),
        };
        let _ = writeln!(self.writer, "{line}");
        let _ = self.writer.flush();
        if let Some(v) = json {
            for tap in &mut self.taps {
                tap(v);
            }
        }
    }
}
