//! The crate's renderings of a weight vector ω — every report prints weights through here:
//!
//! - [`named`]: `deficit 5% · flood 70% · drought 25%`, for operators (replay, the monitor);
//!   unnamed features are `phi0, phi1, …` as in `fit`;
//! - [`named_with_intervals`]: `deficit 46% [20–70] · flood 0% [0–3] · …`, the same with
//!   each weight's confidence interval;
//! - [`vector`]: `[0.7581, 0.0000, 0.2419]`, for tables compared with the paper's (segment,
//!   cluster), `—` when there are none.

/// Weights as percentages with their names: `deficit 5% · flood 70% · drought 25%`.
pub fn named(names: &[String], w: Option<&[f64]>) -> String {
    match w {
        None => "weights not available".into(),
        Some(w) => w
            .iter()
            .enumerate()
            .map(|(j, x)| {
                let name = names.get(j).map_or_else(|| format!("phi{j}"), Clone::clone);
                format!("{name} {:>3.0}%", 100.0 * x)
            })
            .collect::<Vec<_>>()
            .join(" · "),
    }
}

/// Weights as a vector with 4 decimals: `[0.7581, 0.0000, 0.2419]`, or `—`.
pub fn vector(w: Option<&[f64]>) -> String {
    match w {
        None => "—".into(),
        Some(w) => {
            let parts: Vec<String> = w.iter().map(|x| format!("{x:.4}")).collect();
            format!("[{}]", parts.join(", "))
        }
    }
}

/// Named percentages with each weight's interval: `deficit 46% [20–70] · flood 0% [0–3]`.
/// Without intervals this is [`named`].
pub fn named_with_intervals(
    names: &[String],
    w: Option<&[f64]>,
    intervals: Option<&[[f64; 2]]>,
) -> String {
    match (w, intervals) {
        (Some(w), Some(ci)) if ci.len() == w.len() => w
            .iter()
            .zip(ci)
            .enumerate()
            .map(|(j, (x, [lo, hi]))| {
                let name = names.get(j).map_or_else(|| format!("phi{j}"), Clone::clone);
                format!(
                    "{name} {:>3.0}% [{:.0}–{:.0}]",
                    100.0 * x,
                    100.0 * lo,
                    100.0 * hi
                )
            })
            .collect::<Vec<_>>()
            .join(" · "),
        _ => named(names, w),
    }
}
