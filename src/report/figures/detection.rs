//! The detection benchmark's figure (`bench detection --svg`).

use super::*;

/// The detection benchmark as grouped bars per scenario: the share of histories with a false
/// alarm (target ≤ α), the share of true changes found within the margin, and the coverage of
/// the 90% weight intervals (target 0.85–0.95).
pub fn detection_svg(
    results: &[crate::studies::detection::ScenarioResult],
    alarm_level: f64,
) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 480)).into_drawing_area();
        let e = |e| draw_err("detection", e);
        root.fill(&WHITE).map_err(e)?;
        let n = results.len().max(1) as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Confirmed alarms on histories with a known truth",
                (FONT, 20),
            )
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..n, 0.0..1.05)
            .map_err(e)?;
        let names: Vec<&str> = results.iter().map(|r| r.scenario.name()).collect();
        chart
            .configure_mesh()
            .x_labels(0)
            .disable_x_mesh()
            .y_desc("share")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        let series: [(&str, RGBColor); 3] = [
            ("histories with a false alarm", RGBColor(200, 60, 50)),
            ("true changes found (±margin)", RGBColor(40, 110, 190)),
            ("90% weight-interval coverage", RGBColor(80, 160, 80)),
        ];
        for (s, &(label, color)) in series.iter().enumerate() {
            let bars: Vec<(f64, f64)> = results
                .iter()
                .enumerate()
                .filter_map(|(i, r)| {
                    let v = match s {
                        0 => Some(r.histories_with_false_alarm as f64 / r.histories.max(1) as f64),
                        1 => (r.changes > 0).then(|| r.changes_found as f64 / r.changes as f64),
                        _ => (r.intervals > 0)
                            .then(|| r.intervals_covering as f64 / r.intervals as f64),
                    }?;
                    Some((i as f64 + 0.15 + 0.24 * s as f64, v))
                })
                .collect();
            chart
                .draw_series(
                    bars.iter()
                        .map(|&(x, v)| Rectangle::new([(x, 0.0), (x + 0.22, v)], color.filled())),
                )
                .map_err(e)?
                .label(label)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], color.filled())
                });
        }
        chart
            .draw_series(LineSeries::new(
                [(0.0, alarm_level), (n, alarm_level)],
                RGBColor(200, 60, 50).stroke_width(1),
            ))
            .map_err(e)?
            .label(format!("α = {alarm_level}"))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 12, y)], RGBColor(200, 60, 50)));
        for (i, name) in names.iter().enumerate() {
            root.draw(&Text::new(
                name.to_string(),
                chart.backend_coord(&(i as f64 + 0.1, 0.0)),
                (FONT, 13),
            ))
            .map_err(e)?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(e)?;
        root.present().map_err(e)?;
    }
    Ok(svg)
}
