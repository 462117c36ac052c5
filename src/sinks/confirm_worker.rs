//! The confirmer of the ns-girl sink on its own thread, beside the ingest (the sink's module
//! docs): episodes are handed over in order, and the alarms of every episode it has finished
//! come back as `regime_shift` events naming the episode that raised them.

use serde_json::{json, Value};

use crate::cost::registry::EpisodeCost;
use crate::data::Episode;
use crate::error::{Error, Result};
use crate::report;
use crate::search::confirm::ConfirmedChange;
use crate::search::{Alarm, ConfirmSettings, ConfirmStatus, Confirmer};
use crate::transport::sink::{EpisodeMeta, SinkEvent};

use super::UNIT;

/// The confirmer on its own thread (module docs).
pub(super) struct ConfirmWorker {
    pub(super) settings: ConfirmSettings,
    pub(super) jobs: Option<crossbeam_channel::Sender<(Episode, String)>>,
    pub(super) done: crossbeam_channel::Receiver<Result<(ConfirmStatus, Value)>>,
    pub(super) handle: Option<std::thread::JoinHandle<()>>,
    /// Handed over and not finished, in order.
    pub(super) pending: std::collections::VecDeque<(Episode, EpisodeMeta)>,
    /// The confirmer's state after the last finished episode.
    pub(super) state: Value,
    /// What it has concluded so far.
    pub(super) status: Option<ConfirmStatus>,
    pub(super) alarms: Vec<Alarm>,
    pub(super) confirmed: Vec<ConfirmedChange>,
}

impl ConfirmWorker {
    /// Starts the thread with `confirmer` (empty, or restored).
    pub(super) fn start(confirmer: Confirmer<EpisodeCost>) -> Result<Self> {
        let state = confirmer.to_json()?;
        let settings = confirmer.settings().clone();
        let alarms = confirmer.alarms().to_vec();
        let confirmed = confirmer.confirmed().to_vec();
        let (jobs, inbox) = crossbeam_channel::unbounded::<(Episode, String)>();
        let (outbox, done) = crossbeam_channel::unbounded();
        let handle = std::thread::Builder::new()
            .name("confirm".into())
            .spawn(move || {
                let mut c = confirmer;
                for (episode, label) in inbox {
                    let r = c
                        .push(episode, label)
                        .and_then(|status| Ok((status, c.to_json()?)));
                    let failed = r.is_err();
                    if outbox.send(r).is_err() || failed {
                        break;
                    }
                }
            })
            .map_err(|e| Error::io("starting the confirmation thread", e))?;
        Ok(ConfirmWorker {
            settings,
            jobs: Some(jobs),
            done,
            handle: Some(handle),
            pending: Default::default(),
            state,
            status: None,
            alarms,
            confirmed,
        })
    }

    /// Hands one episode over.
    pub(super) fn send(&mut self, episode: Episode, meta: &EpisodeMeta) -> Result<()> {
        self.pending.push_back((episode.clone(), meta.clone()));
        self.jobs
            .as_ref()
            .and_then(|j| j.send((episode, meta.label.clone())).ok())
            .ok_or(Error::EngineStopped {
                reason: "the confirmation thread has stopped".into(),
            })
    }

    /// The alarms of the episodes finished since the last call; with `wait`, of every episode
    /// handed over.
    pub(super) fn drain(&mut self, wait: bool) -> Result<Vec<SinkEvent>> {
        let mut events = Vec::new();
        while !self.pending.is_empty() {
            let r = if wait {
                self.done.recv().map_err(|_| Error::EngineStopped {
                    reason: "the confirmation thread has stopped".into(),
                })?
            } else {
                match self.done.try_recv() {
                    Ok(r) => r,
                    Err(_) => break,
                }
            };
            let (status, state) = r?;
            let (_, meta) = self.pending.pop_front().expect("a pending episode");
            for a in &status.alarms {
                events.push(SinkEvent {
                    kind: "regime_shift".into(),
                    message: report::watch::alarm_lines(a, UNIT).trim_end().to_string(),
                    detail: serde_json::to_value(a)
                        .unwrap_or_else(|err| json!({ "serialization_error": err.to_string() })),
                    about: Some(meta.clone()),
                });
                self.alarms.push(a.clone());
            }
            self.confirmed = status.confirmed.clone();
            self.state = state;
            self.status = Some(status);
        }
        Ok(events)
    }
}

impl Drop for ConfirmWorker {
    fn drop(&mut self) {
        self.jobs = None; // ends the thread's loop
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
