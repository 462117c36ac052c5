//! Weight intervals and the simplex of the weights (`fit`, `cluster`).

use super::*;

/// One regime of an uncertainty figure: its span (text), its ω and its intervals.
pub struct RegimeWeights<'a> {
    pub span: String,
    pub weights: Option<&'a [f64]>,
    pub intervals: Option<&'a crate::fit::uncertainty::WeightIntervals>,
}

/// Each regime's weights as points with their confidence intervals as error bars (one group
/// of q bars per regime, in the feature colours).
pub fn weight_intervals_svg(
    regimes: &[RegimeWeights],
    names: &[String],
    title: &str,
) -> Result<String> {
    let q = regimes
        .iter()
        .find_map(|r| r.weights.map(<[f64]>::len))
        .unwrap_or(0);
    let n = regimes.len().max(1);
    let mut svg = String::new();
    {
        let width = (220 + 160 * n as u32).clamp(700, 1400);
        let root = SVGBackend::with_string(&mut svg, (width, 520)).into_drawing_area();
        let e = |e| draw_err("weight intervals", e);
        root.fill(&WHITE).map_err(e)?;
        let body = header(&root, title, &feature_legend(names, q, ""))?;
        let mut chart = ChartBuilder::on(&body)
            .margin(12)
            .margin_top(4)
            .x_label_area_size(52)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..n as f64, 0.0..105.0)
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_labels(6)
            .y_label_formatter(&|y| format!("{y:.0}%"))
            .y_desc("weight (point: estimate; bar: interval)")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        for (i, r) in regimes.iter().enumerate() {
            for j in 0..q {
                let x = i as f64 + (j as f64 + 1.0) / (q as f64 + 1.0);
                if let Some(u) = r.intervals {
                    if let Some(&[lo, hi]) = u.intervals.get(j) {
                        let cap = 0.25 / (q as f64 + 1.0);
                        let (lo, hi) = (100.0 * lo, 100.0 * hi);
                        chart
                            .draw_series(
                                [
                                    vec![(x, lo), (x, hi)],
                                    vec![(x - cap, lo), (x + cap, lo)],
                                    vec![(x - cap, hi), (x + cap, hi)],
                                ]
                                .into_iter()
                                .map(|p| PathElement::new(p, colour(j).stroke_width(3))),
                            )
                            .map_err(e)?;
                    }
                }
                if let Some(&w) = r.weights.and_then(|w| w.get(j)) {
                    chart
                        .draw_series(std::iter::once(Circle::new(
                            (x, 100.0 * w),
                            5,
                            colour(j).filled(),
                        )))
                        .map_err(e)?;
                }
            }
            root.draw(&Text::new(
                r.span.clone(),
                chart.backend_coord(&(i as f64 + 0.5, 0.0)),
                TextStyle::from((FONT, 13).into_font())
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Center, VPos::Top)),
            ))
            .map_err(e)?;
        }
        root.present().map_err(e)?;
    }
    Ok(svg)
}

/// For three weights: each regime's bootstrap replicates (small dots) and estimate (large
/// marker, labelled with its span) on the simplex triangle, vertex j = "all weight on feature
/// j". `None` unless q = 3.
pub fn simplex_svg(
    regimes: &[RegimeWeights],
    names: &[String],
    title: &str,
) -> Result<Option<String>> {
    if regimes
        .iter()
        .any(|r| r.weights.is_some_and(|w| w.len() != 3))
        || regimes.iter().all(|r| r.weights.is_none())
    {
        return Ok(None);
    }
    let h = 3f64.sqrt() / 2.0;
    // ω = (w0, w1, w2) ↦ vertex 0 at (0, 0), vertex 1 at (1, 0), vertex 2 at (1/2, √3/2).
    let at = |w: &[f64]| (w[1] + w[2] / 2.0, w[2] * h);
    let palette = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (760, 720)).into_drawing_area();
        let e = |e| draw_err("simplex", e);
        root.fill(&WHITE).map_err(e)?;
        let legend: Vec<(String, RGBColor)> = regimes
            .iter()
            .enumerate()
            .map(|(i, r)| (r.span.clone(), palette[i % palette.len()]))
            .collect();
        let body = header(&root, title, &legend)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(40)
            .build_cartesian_2d(-0.08..1.08, -0.08..h + 0.06)
            .map_err(e)?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.0, 0.0), (1.0, 0.0), (0.5, h), (0.0, 0.0)],
                BLACK.stroke_width(2),
            )))
            .map_err(e)?;
        for (j, (x, y, hp, vp)) in [
            (0.0, -0.04, HPos::Center, VPos::Top),
            (1.0, -0.04, HPos::Center, VPos::Top),
            (0.5, h + 0.02, HPos::Center, VPos::Bottom),
        ]
        .into_iter()
        .enumerate()
        {
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("100% {}", feature_name(names, j)),
                    (x, y),
                    TextStyle::from((FONT, 15).into_font())
                        .color(&colour(j))
                        .pos(Pos::new(hp, vp)),
                )))
                .map_err(e)?;
        }
        for (i, r) in regimes.iter().enumerate() {
            let c = palette[i % palette.len()];
            if let Some(u) = r.intervals {
                chart
                    .draw_series(
                        u.draws
                            .iter()
                            .filter(|w| w.len() == 3)
                            .map(|w| Circle::new(at(w), 2, c.mix(0.35).filled())),
                    )
                    .map_err(e)?;
            }
            if let Some(w) = r.weights {
                chart
                    .draw_series(std::iter::once(Cross::new(at(w), 9, c.stroke_width(4))))
                    .map_err(e)?;
            }
        }
        root.present().map_err(e)?;
    }
    Ok(Some(svg))
}
