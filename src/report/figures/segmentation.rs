//! Figures of a segmentation over years: regimes for every k, the selected regimes' weights, the loss curve; a replay's three files.

use super::*;

/// Figure (a): one row per k, regimes as bars over the years.
pub fn regimes_svg<S: RegimeSolution>(
    result: &SegmentResult<S>,
    years: &[i32],
    names: &[String],
    intervals: &crate::report::segment::ResultIntervals,
) -> Result<String> {
    let kmax = result.segmentations.len().max(1) as i32;
    let (x0, x1) = year_span(years);
    let height = 140 + 46 * kmax as u32;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100, height)).into_drawing_area();
        let e = |e| draw_err("regimes", e);
        root.fill(&WHITE).map_err(e)?;
        let q = n_weights(
            result
                .segmentations
                .iter()
                .filter_map(|k| k.segmentation.as_ref())
                .flat_map(|s| s.regimes.iter()),
        );
        let legend = feature_legend(names, q, "mostly ");
        let title = match intervals.by_k.iter().flatten().next() {
            Some(ci) => format!(
                "When did the operator's priorities change? The best split into k regimes, for \
                 every k (grey bands: {:.0}% intervals of the change years)",
                100.0 * ci.confidence
            ),
            None => "When did the operator's priorities change? The best split into k regimes, \
                     for every k"
                .to_string(),
        };
        let body = header(&root, &title, &legend)?;
        let mut chart = row_chart(&body, (x0, x1), kmax, 130).map_err(e)?;
        let selected = result.selected_k;
        let ylabel = |v: &SegmentValue<i32>| match v {
            SegmentValue::CenterOf(r) => {
                let k = kmax - r;
                if Some(k as usize) == selected {
                    format!("k = {k} (selected)")
                } else {
                    format!("k = {k}")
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
            .x_desc("year")
            .y_desc("number of regimes")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        let label_style = TextStyle::from((FONT, 13).into_font())
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Center));
        for ks in &result.segmentations {
            let row = kmax - ks.k as i32;
            let Some(seg) = &ks.segmentation else {
                chart
                    .draw_series(std::iter::once(Text::new(
                        "no allowed segmentation",
                        (x0 + 0.5, SegmentValue::CenterOf(row)),
                        label_style.clone(),
                    )))
                    .map_err(e)?;
                continue;
            };
            for (i, r) in seg.regimes.iter().enumerate() {
                let fill = dominant(r.solution.shown_weights()).map_or(GREY, colour);
                let a = years[r.start] as f64 + if i > 0 { 0.12 } else { 0.0 };
                let b = years[r.end] as f64 + 1.0;
                // Bars inset vertically by drawing on a sub-band of the row.
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [
                            (a, SegmentValue::Exact(row)),
                            (b, SegmentValue::Exact(row + 1)),
                        ],
                        fill.mix(0.85).filled(),
                    )))
                    .map_err(e)?;
            }
            // Each change's interval of plausible years: a band over the bars, under the labels.
            let ci = intervals.by_k.get(ks.k - 1).and_then(Option::as_ref);
            for &[lo, hi] in ci.map_or(&[][..], |c| c.intervals.as_slice()) {
                if let (Some(&ylo), Some(&yhi)) = (years.get(lo), years.get(hi)) {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [
                                (ylo as f64, SegmentValue::Exact(row)),
                                (yhi as f64 + 1.0, SegmentValue::Exact(row + 1)),
                            ],
                            BLACK.mix(0.22).filled(),
                        )))
                        .map_err(e)?;
                }
            }
            for r in seg.regimes.iter().skip(1) {
                let a = years[r.start] as f64 + 0.12;
                chart
                    .draw_series(std::iter::once(Text::new(
                        years[r.start].to_string(),
                        (a + 0.25, SegmentValue::CenterOf(row)),
                        label_style.clone(),
                    )))
                    .map_err(e)?;
            }
        }
        // White gaps between the rows.
        row_gaps(&mut chart, (x0, x1), kmax, 8).map_err(e)?;
        if let Some(k) = selected.filter(|&k| k >= 1 && k as i32 <= kmax) {
            let row = kmax - k as i32;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [
                        (x0, SegmentValue::Exact(row)),
                        (x1, SegmentValue::Exact(row + 1)),
                    ],
                    ShapeStyle::from(&BLACK).stroke_width(3),
                )))
                .map_err(e)?;
        }
        root.present().map_err(e)?;
    }
    Ok(svg)
}

/// Figure (b): the weights of each regime of `seg` as stacked bars over the years.
pub fn weights_svg<S: RegimeSolution>(
    seg: &Segmentation<S>,
    years: &[i32],
    names: &[String],
    title: &str,
) -> Result<String> {
    let (x0, x1) = year_span(years);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100, 560)).into_drawing_area();
        let e = |e| draw_err("weights", e);
        root.fill(&WHITE).map_err(e)?;
        let q = n_weights(&seg.regimes);
        let body = header(&root, title, &feature_legend(names, q, ""))?;
        let mut chart = ChartBuilder::on(&body)
            .margin(12)
            .margin_top(4)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, 0.0..112.0)
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .max_light_lines(0)
            .x_labels(14)
            .x_label_formatter(&|x| format!("{:.0}", x))
            .y_labels(6)
            .y_label_formatter(&|y| {
                if *y <= 100.0 {
                    format!("{y:.0}%")
                } else {
                    String::new()
                }
            })
            .x_desc("year")
            .y_desc("share of the operator's priorities")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        for r in &seg.regimes {
            let (a, b) = (years[r.start] as f64, years[r.end] as f64 + 1.0);
            match r.solution.shown_weights() {
                Some(w) => {
                    let mut bottom = 0.0;
                    for (j, &x) in w.iter().enumerate() {
                        let top = bottom + 100.0 * x;
                        if top > bottom {
                            chart
                                .draw_series(std::iter::once(Rectangle::new(
                                    [(a, bottom), (b, top)],
                                    colour(j).filled(),
                                )))
                                .map_err(e)?;
                        }
                        if 100.0 * x >= 7.0 && b - a >= 2.0 {
                            chart
                                .draw_series(std::iter::once(Text::new(
                                    format!("{:.0}%", 100.0 * x),
                                    ((a + b) / 2.0, (bottom + top) / 2.0),
                                    TextStyle::from((FONT, 13).into_font())
                                        .color(&WHITE)
                                        .pos(Pos::new(HPos::Center, VPos::Center)),
                                )))
                                .map_err(e)?;
                        }
                        bottom = top;
                    }
                }
                None => {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(a, 0.0), (b, 100.0)],
                            GREY.filled(),
                        )))
                        .map_err(e)?;
                }
            }
            // Regime boundary and its years.
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(a, 0.0), (a, 112.0)],
                    BLACK.stroke_width(2),
                )))
                .map_err(e)?;
            let span = if r.start == r.end {
                years[r.start].to_string()
            } else {
                format!("{}–{}", years[r.start], years[r.end])
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    span,
                    ((a + b) / 2.0, 106.0),
                    TextStyle::from((FONT, 13).into_font())
                        .color(&BLACK)
                        .pos(Pos::new(HPos::Center, VPos::Center)),
                )))
                .map_err(e)?;
        }
        root.present().map_err(e)?;
    }
    Ok(svg)
}

/// Figure (c): the total cost against k, the selected k marked.
pub fn loss_svg<S: RegimeSolution>(result: &SegmentResult<S>) -> Result<String> {
    let points: Vec<(f64, f64)> = result
        .segmentations
        .iter()
        .filter_map(|k| k.segmentation.as_ref().map(|s| (k.k as f64, s.total_cost)))
        .filter(|(_, c)| c.is_finite())
        .collect();
    let kmax = result.segmentations.len().max(1) as f64;
    let ymax = points.iter().map(|p| p.1).fold(0.0, f64::max);
    let ymin = points.iter().map(|p| p.1).fold(ymax, f64::min).min(0.0);
    let ytop = if ymax > ymin { ymax * 1.1 } else { ymin + 1.0 };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (820, 520)).into_drawing_area();
        let e = |e| draw_err("loss", e);
        root.fill(&WHITE).map_err(e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "How much better does each extra regime explain the data?",
                (FONT, 20),
            )
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(74)
            .build_cartesian_2d(0.5..kmax + 0.5, ymin..ytop)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_labels(result.segmentations.len().max(1))
            .x_label_formatter(&|x| format!("{:.0}", x))
            .max_light_lines(1)
            .y_label_formatter(&|y| {
                if ytop - ymin >= 10.0 {
                    format!("{y:.0}")
                } else {
                    format!("{y:.3}")
                }
            })
            .x_desc("number of regimes k")
            .y_desc("total cost Σ C  (lower = better fit)")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        chart
            .draw_series(LineSeries::new(
                points.iter().copied(),
                colour(1).stroke_width(2),
            ))
            .map_err(e)?
            .label("optimal segmentation into k regimes")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour(1).stroke_width(2))
            });
        chart
            .draw_series(
                points
                    .iter()
                    .map(|&p| Circle::new(p, 4, colour(1).filled())),
            )
            .map_err(e)?;
        if let Some(k) = result.selected_k {
            if let Some(&p) = points.iter().find(|p| p.0 == k as f64) {
                let beta = result.penalty.as_ref().map(|c| c.penalty);
                let text = match beta {
                    Some(b) => format!("selected: k = {k} (penalty β = {b:.3} per regime)"),
                    None => format!("selected: k = {k}"),
                };
                chart
                    .draw_series(std::iter::once(Circle::new(
                        p,
                        10,
                        colour(4).stroke_width(3),
                    )))
                    .map_err(e)?
                    .label(text)
                    .legend(|(x, y)| Circle::new((x + 9, y), 6, colour(4).stroke_width(3)));
                chart
                    .draw_series(std::iter::once(Text::new(
                        format!("k = {k}"),
                        (p.0 + 0.25, p.1 + 0.06 * (ytop - ymin)),
                        TextStyle::from((FONT, 14).into_font())
                            .color(&colour(4))
                            .pos(Pos::new(HPos::Left, VPos::Center)),
                    )))
                    .map_err(e)?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FONT, 14))
            .draw()
            .map_err(e)?;
        root.present().map_err(e)?;
    }
    Ok(svg)
}

/// The three figures of a replay, written to `dir` (created if needed). Returns the paths.
#[cfg(feature = "como")]
pub fn write_all(r: &ReplayResult, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)
        .map_err(|e| Error::io(format!("creating {}", dir.display()), e))?;
    let mut files = vec![
        (
            "regimes.svg",
            regimes_svg(
                &r.result,
                &r.years,
                &r.feature_names,
                &crate::report::replay::result_intervals(r),
            )?,
        ),
        ("loss.svg", loss_svg(&r.result)?),
    ];
    let selected = r
        .result
        .penalized
        .as_ref()
        .and_then(|p| p.segmentation.as_ref());
    if let Some(seg) = selected {
        let title = format!(
            "What the operator balanced in each of the {} regimes (selected k = {})",
            seg.k, seg.k
        );
        files.push((
            "weights.svg",
            weights_svg(seg, &r.years, &r.feature_names, &title)?,
        ));
    }
    // The answer's regimes (the confirmed ones with confirmation, else the selected) with their
    // weight intervals: error bars, and the simplex for three weights.
    let y = |i: usize| r.years[i];
    let span = |a: usize, b: usize| {
        if a == b {
            y(a).to_string()
        } else {
            format!("{}–{}", y(a), y(b))
        }
    };
    let answer: Vec<RegimeWeights> = match (&r.confirmed, selected) {
        (Some(c), _) => c
            .regimes
            .iter()
            .enumerate()
            .map(|(j, &(a, b))| RegimeWeights {
                span: span(a, b),
                weights: c.weights[j].as_deref(),
                intervals: r.regime_intervals.get(j),
            })
            .collect(),
        (None, Some(seg)) => seg
            .regimes
            .iter()
            .enumerate()
            .map(|(j, g)| RegimeWeights {
                span: span(g.start, g.end),
                weights: g.solution.shown_weights(),
                intervals: r.regime_intervals.get(j),
            })
            .collect(),
        (None, None) => Vec::new(),
    };
    if !answer.is_empty() && !r.regime_intervals.is_empty() {
        let which = if r.confirmed.is_some() {
            "confirmed"
        } else {
            "selected"
        };
        let level = 100.0 * r.regime_intervals[0].confidence;
        files.push((
            "weight_intervals.svg",
            weight_intervals_svg(
                &answer,
                &r.feature_names,
                &format!("Weights of the {which} regimes with {level:.0}% intervals"),
            )?,
        ));
        if let Some(svg) = simplex_svg(
            &answer,
            &r.feature_names,
            &format!("The {which} regimes on the simplex: estimate (×) and bootstrap replicates"),
        )? {
            files.push(("simplex.svg", svg));
        }
    }
    let mut paths = Vec::new();
    for (name, svg) in files {
        let path = dir.join(name);
        std::fs::write(&path, svg)
            .map_err(|e| Error::io(format!("writing {}", path.display()), e))?;
        paths.push(path);
    }
    Ok(paths)
}
