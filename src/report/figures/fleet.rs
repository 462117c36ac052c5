//! The fleet report's figures: each reservoir's regimes over time and their weights.

use super::*;

/// The fleet's regimes (`timeline.svg`): one row per reservoir file, water years on x; each
/// kept year a bar coloured by the feature that dominates its regime's Σ-GIRL weights (grey
/// without weights), left-out years blank, every confirmed change point a black tick with its
/// year; a reservoir that failed says so on its row. The cluster of each reservoir follows
/// its name.
pub fn fleet_timeline_svg(fleet: &crate::studies::fleet::Fleet) -> Result<String> {
    let rows = fleet.reservoirs.len().max(1) as i32;
    let years: Vec<i32> = fleet
        .reservoirs
        .iter()
        .filter_map(|r| r.outcome.as_ref().ok())
        .flat_map(|r| r.summary.kept.iter().copied())
        .collect();
    let (x0, x1) = match (years.iter().min(), years.iter().max()) {
        (Some(&a), Some(&b)) => (a as f64, b as f64 + 1.0),
        _ => (0.0, 1.0),
    };
    let names: Vec<String> = crate::resops::FEATURE_NAMES
        .iter()
        .map(|s| s.to_string())
        .collect();
    let mut svg = String::new();
    {
        let height = 150 + 26 * rows as u32;
        let root = SVGBackend::with_string(&mut svg, (1200, height)).into_drawing_area();
        let e = |e| draw_err("fleet timeline", e);
        root.fill(&WHITE).map_err(e)?;
        let body = header(
            &root,
            "Regimes per reservoir (colour: the objective that dominates the regime; black tick: \
             confirmed change)",
            &feature_legend(&names, names.len(), "mostly "),
        )?;
        let mut chart = row_chart(&body, (x0, x1), rows, 230).map_err(e)?;
        let ylabel = |v: &SegmentValue<i32>| match v {
            SegmentValue::CenterOf(r) => {
                let i = (rows - 1 - r) as usize;
                match fleet.reservoirs.get(i) {
                    Some(res) => {
                        let stem = res.name.trim_end_matches(".csv");
                        let c = fleet
                            .cluster_of(i)
                            .map_or_else(String::new, |c| format!(" · c{c}"));
                        format!("{stem} ({}){c}", res.main_use())
                    }
                    None => String::new(),
                }
            }
            _ => String::new(),
        };
        chart
            .configure_mesh()
            .disable_y_mesh()
            .x_labels(14)
            .x_label_formatter(&|x| format!("{:.0}", x))
            .y_label_formatter(&ylabel)
            .y_labels(rows as usize)
            .x_desc("water year (ends 30 September)")
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        let label_style = TextStyle::from((FONT, 12).into_font())
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Center));
        for (i, res) in fleet.reservoirs.iter().enumerate() {
            let row = rows - 1 - i as i32;
            let run = match &res.outcome {
                Ok(run) => run,
                Err(why) => {
                    let why: String = why.chars().take(90).collect();
                    chart
                        .draw_series(std::iter::once(Text::new(
                            format!("failed: {why}"),
                            (x0 + 0.5, SegmentValue::CenterOf(row)),
                            label_style.clone().color(&RED),
                        )))
                        .map_err(e)?;
                    continue;
                }
            };
            let kept = &run.summary.kept;
            for r in &run.segment.weights {
                let fill =
                    dominant(r.weights.as_ref().ok().map(Vec::as_slice)).map_or(GREY, colour);
                for &y in kept.get(r.span.0..=r.span.1).unwrap_or(&[]) {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [
                                (y as f64, SegmentValue::Exact(row)),
                                (y as f64 + 1.0, SegmentValue::Exact(row + 1)),
                            ],
                            fill.mix(0.85).filled(),
                        )))
                        .map_err(e)?;
                }
            }
            for &cp in &run.confirmed {
                let Some(&y) = kept.get(cp) else { continue };
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [
                            (y as f64 - 0.2, SegmentValue::Exact(row)),
                            (y as f64 + 0.2, SegmentValue::Exact(row + 1)),
                        ],
                        BLACK.filled(),
                    )))
                    .map_err(e)?;
                chart
                    .draw_series(std::iter::once(Text::new(
                        y.to_string(),
                        (y as f64 + 0.5, SegmentValue::CenterOf(row)),
                        label_style.clone(),
                    )))
                    .map_err(e)?;
            }
        }
        row_gaps(&mut chart, (x0, x1), rows, 6).map_err(e)?;
        root.present().map_err(e)?;
    }
    Ok(svg)
}

/// The fleet's weights (`fleet_weights.svg`): each reservoir's whole-record Σ-GIRL weights
/// with their bootstrap intervals ([`weight_intervals_svg`]), the reservoirs grouped by
/// MI-Σ-GIRL cluster (label `c<j> <id>`); reservoirs that failed are left out.
pub fn fleet_weights_svg(fleet: &crate::studies::fleet::Fleet) -> Result<String> {
    let mut order: Vec<(usize, usize)> = fleet
        .reservoirs
        .iter()
        .enumerate()
        .filter(|(_, r)| r.outcome.is_ok())
        .map(|(i, _)| (fleet.cluster_of(i).unwrap_or(usize::MAX), i))
        .collect();
    order.sort();
    let regimes: Vec<RegimeWeights> = order
        .iter()
        .filter_map(|&(c, i)| {
            let res = &fleet.reservoirs[i];
            let run = res.outcome.as_ref().ok()?;
            let id = run
                .summary
                .id
                .map_or_else(|| res.name.clone(), |id| id.to_string());
            Some(RegimeWeights {
                span: if c == usize::MAX {
                    id
                } else {
                    format!("c{c} {id}")
                },
                // No point where the whole record does not identify ω.
                weights: run
                    .whole_not_identified
                    .is_empty()
                    .then_some(run.whole_weights.as_slice()),
                intervals: run
                    .whole_intervals
                    .as_ref()
                    .filter(|_| run.whole_not_identified.is_empty()),
            })
        })
        .collect();
    let names: Vec<String> = crate::resops::FEATURE_NAMES
        .iter()
        .map(|s| s.to_string())
        .collect();
    weight_intervals_svg(
        &regimes,
        &names,
        "Whole-record weights per reservoir, grouped by MI-Σ-GIRL cluster (bar: bootstrap interval)",
    )
}

/// The two fleet figures written to `dir` (created if needed): `timeline.svg` and
/// `fleet_weights.svg`. Returns the paths.
pub fn write_fleet(fleet: &crate::studies::fleet::Fleet, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)
        .map_err(|e| Error::io(format!("creating {}", dir.display()), e))?;
    let files = [
        ("timeline.svg", fleet_timeline_svg(fleet)?),
        ("fleet_weights.svg", fleet_weights_svg(fleet)?),
    ];
    let mut paths = Vec::new();
    for (name, svg) in files {
        let path = dir.join(name);
        std::fs::write(&path, svg)
            .map_err(|e| Error::io(format!("writing {}", path.display()), e))?;
        paths.push(path);
    }
    Ok(paths)
}
