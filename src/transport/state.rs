//! Monitor snapshots: one JSON file per stream in `--state-dir`, written after every episode
//! with an atomic replace (write a temporary file, fsync it, rename it over the old one, fsync
//! the directory), so a crash at any instant leaves either the old or the new snapshot.

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::decl::StreamDecl;
use super::payload::stream_id;
use super::reassembly::StreamCounters;
use crate::error::{Error, Result};

/// Version of the snapshot format.
pub const SNAPSHOT_FORMAT: u32 = 1;

/// What a monitor knows about one stream after its last processed episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StreamSnapshot {
    pub format: u32,
    pub service: String,
    pub decl: StreamDecl,
    /// The sequence number after the last processed episode: where to resume.
    pub next_seq: u64,
    /// Index of the last processed episode.
    pub last_episode: Option<u64>,
    pub counters: StreamCounters,
    /// Which sink made `sink_state`.
    pub sink: String,
    pub sink_state: serde_json::Value,
}

/// The snapshot file of `service` in `dir`: a readable name plus the stream id, so distinct
/// services never share a file.
pub fn snapshot_path(dir: &Path, service: &str) -> PathBuf {
    let readable: String = service
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .take(64)
        .collect();
    dir.join(format!(
        "stream-{readable}-{:016x}.json",
        stream_id(service)
    ))
}

/// Reads the snapshot of `service`, if there is one.
pub fn load(dir: &Path, service: &str) -> Result<Option<StreamSnapshot>> {
    let path = snapshot_path(dir, service);
    let text = match fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => {
            return Err(Error::io(
                format!("cannot read snapshot {}", path.display()),
                e,
            ))
        }
    };
    let snap: StreamSnapshot = serde_json::from_str(&text).map_err(|e| Error::Snapshot {
        what: format!("{}, line {}", path.display(), e.line()),
        detail: format!("not a stream snapshot: {e}"),
    })?;
    if snap.format != SNAPSHOT_FORMAT || snap.service != service {
        return Err(Error::Snapshot {
            what: path.display().to_string(),
            detail: format!(
                "snapshot format {} of service '{}', expected format {SNAPSHOT_FORMAT} of '{service}'",
                snap.format, snap.service
            ),
        });
    }
    Ok(Some(snap))
}

/// Writes the snapshot of its service atomically.
pub fn save(dir: &Path, snap: &StreamSnapshot) -> Result<()> {
    let bytes = serde_json::to_vec(snap).map_err(|e| Error::Serialize {
        what: format!("the snapshot of {}", snap.service),
        detail: e.to_string(),
    })?;
    write_atomic(&snapshot_path(dir, &snap.service), &bytes)
}

/// Replaces `path` with `bytes` atomically: temporary file, fsync, rename, fsync of the
/// directory.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let tmp = path.with_extension("json.tmp");
    let io = |what: &str, p: &Path| {
        let what = format!("{what} {}", p.display());
        move |e| Error::io(what, e)
    };
    let mut f = File::create(&tmp).map_err(io("cannot create", &tmp))?;
    f.write_all(bytes).map_err(io("cannot write", &tmp))?;
    f.sync_all().map_err(io("cannot fsync", &tmp))?;
    drop(f);
    fs::rename(&tmp, path).map_err(io("cannot rename over", path))?;
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(io("cannot fsync directory", dir))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::ActionSpace;

    #[test]
    fn snapshots_round_trip_and_replace_atomically() {
        let dir = std::env::temp_dir().join(format!("regimewatch-state-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let mut snap = StreamSnapshot {
            format: SNAPSHOT_FORMAT,
            service: "a/b c".into(),
            decl: StreamDecl {
                state_dim: 2,
                actions: ActionSpace::Continuous { dim: 1 },
                n_features: 2,
                gamma: 0.95,
            },
            next_seq: 10,
            last_episode: Some(1),
            counters: StreamCounters::default(),
            sink: "count".into(),
            sink_state: serde_json::json!({"x": 1}),
        };
        assert_eq!(load(&dir, "a/b c").unwrap(), None);
        save(&dir, &snap).unwrap();
        snap.next_seq = 20;
        save(&dir, &snap).unwrap();
        assert_eq!(load(&dir, "a/b c").unwrap(), Some(snap));
        let names: Vec<_> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "no temporary file left behind: {names:?}");
        fs::write(snapshot_path(&dir, "a/b c"), "{").unwrap();
        let err = load(&dir, "a/b c").unwrap_err().to_string();
        assert!(err.contains("not a stream snapshot"), "{err}");
        fs::remove_dir_all(&dir).unwrap();
    }
}
