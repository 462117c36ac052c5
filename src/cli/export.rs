//! `regimewatch export`: write the dataset `feed` would publish as an `.npy` folder, so that a
//! producer in another language (`examples/python/feed.py`) publishes exactly these values
//! without a second copy of the Lake Como or ResOpsUS pipelines.
//!
//! ```text
//! OUT/states.npy           (N, ds)  <f8
//! OUT/actions.npy          (N,) <i8 discrete indices, or (N, da) <f8
//! OUT/reward_features.npy  (N, q)   <f8
//! OUT/episodes.npy         (N,) <i8 episode index (0, 1, …, in contiguous runs)
//! OUT/stream.json          the stream declaration: the exact service attributes, the sample
//!                          header's type name / size / alignment, labels, names, γ
//! ```
//!
//! The folder also loads with `--data OUT` (the folder layout); labels and γ then come from the
//! loader's defaults, as for any `.npy` folder.

use std::path::PathBuf;

use anyhow::Context;
use serde_json::json;

use super::args::DataArgs;
use regimewatch::data::npy::{write_f64, write_i64};
use regimewatch::data::{ActionSpace, Actions};
use regimewatch::transport::payload::{
    header_type_name, END_OF_EPISODE, END_OF_STREAM, HEADER_ALIGN, HEADER_SIZE, LABEL_BYTES,
};
use regimewatch::transport::StreamDecl;

/// Arguments of `regimewatch export`.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    #[command(flatten)]
    data: DataArgs,
    /// `--data` is a Lake Como daily table (detected from its header when not given).
    #[arg(long)]
    como: bool,
    /// Output folder (created if missing; existing files of the layout are replaced).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

/// Runs `regimewatch export`.
pub fn run(args: ExportArgs) -> anyhow::Result<()> {
    let dataset = super::feed::load(&args.data, args.como)?;
    let source = args
        .data
        .source()
        .map(|p| p.display().to_string())
        .unwrap_or_default();
    // the labels must fit the stream header, as `feed` requires
    for l in &dataset.labels {
        regimewatch::transport::payload::encode_label(l)?;
    }
    let decl = StreamDecl::of(&dataset);
    let out = &args.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let (n, ds, q) = (dataset.n_steps(), dataset.state_dim(), dataset.n_features());
    let mut states = Vec::with_capacity(n * ds);
    let mut features = Vec::with_capacity(n * q);
    let mut ids = Vec::with_capacity(n);
    let mut discrete = Vec::new();
    let mut continuous = Vec::new();
    for (e, ep) in dataset.episodes.iter().enumerate() {
        states.extend_from_slice(ep.states());
        features.extend_from_slice(ep.all_features());
        ids.extend(std::iter::repeat_n(e as i64, ep.len()));
        match ep.actions() {
            Actions::Discrete { values, .. } => discrete.extend(values.iter().map(|&a| a as i64)),
            Actions::Continuous { values, .. } => continuous.extend_from_slice(values),
        }
    }
    write_f64(&out.join("states.npy"), &[n, ds], &states)?;
    match decl.actions {
        ActionSpace::Discrete { .. } => write_i64(&out.join("actions.npy"), &[n], &discrete)?,
        ActionSpace::Continuous { dim } => {
            write_f64(&out.join("actions.npy"), &[n, dim], &continuous)?
        }
    }
    write_f64(&out.join("reward_features.npy"), &[n, q], &features)?;
    write_i64(&out.join("episodes.npy"), &[n], &ids)?;
    let attributes: serde_json::Map<String, serde_json::Value> = decl
        .attribute_values(&dataset.feature_names)
        .into_iter()
        .map(|(k, v)| (k.to_string(), json!(v)))
        .collect();
    let meta = json!({
        "source": source,
        "format": regimewatch::transport::decl::FORMAT,
        "state_dim": ds,
        "actions": attributes["regimewatch.actions"],
        "action_width": decl.action_width(),
        "n_features": q,
        "width": decl.width(),
        "gamma": dataset.gamma,
        "n_episodes": dataset.len(),
        "n_steps": n,
        "episode_lengths": dataset.episodes.iter().map(|e| e.len()).collect::<Vec<_>>(),
        "labels": dataset.labels,
        "feature_names": dataset.feature_names,
        "state_names": dataset.state_names,
        "attributes": attributes,
        "header": {
            "type_name": header_type_name(),
            "size": HEADER_SIZE,
            "alignment": HEADER_ALIGN,
            "label_bytes": LABEL_BYTES,
            "end_of_episode": END_OF_EPISODE,
            "end_of_stream": END_OF_STREAM,
        },
        "payload_type_name": "f64",
    });
    let path = out.join("stream.json");
    std::fs::write(&path, serde_json::to_string_pretty(&meta)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!(
        "export: {} episodes, {n} steps ({}) from {source} to {}",
        dataset.len(),
        decl.describe(),
        out.display()
    );
    Ok(())
}
