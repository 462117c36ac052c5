//! SVG figures of a segmentation over years, drawn with plotters, for people who run the dam
//! rather than the code.
//!
//! - [`regimes_svg`] (`regimes.svg`): the optimal regimes for every number of regimes k, one
//!   row per k, as the paper's Fig. 20. Each regime is a bar over its years, coloured by the
//!   objective that dominates its weights ω; the first year of every regime after the first is
//!   written on the bar; the selected k is marked. Where change-point intervals were computed
//!   (`search::change_interval`), each change's interval of plausible years is a grey band
//!   over its row.
//! - [`weights_svg`] (`weights.svg`): the weights of each regime of the selected k as stacked
//!   bars over the years (deficit, flood, drought, in percent), change years marked.
//! - [`loss_svg`] (`loss.svg`): the total cost Σ C of the optimal k-regime segmentation against
//!   k, the selected k marked (the "elbow" the automatic penalty picks).
//!
//! Every function returns the SVG text; [`write_all`] writes the three files of a replay.

use std::path::{Path, PathBuf};

use plotters::coord::ranged1d::SegmentValue;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::cost::RegimeSolution;
use crate::error::{Error, Result};
use crate::search::{SegmentResult, Segmentation};
#[cfg(feature = "como")]
use crate::watch::replay::ReplayResult;

/// Colour of each reward feature (Okabe–Ito palette, readable by colour-blind viewers):
/// deficit orange, flood blue, drought reddish purple; more features cycle through the rest.
const FEATURE_COLOURS: [RGBColor; 6] = [
    RGBColor(230, 159, 0),
    RGBColor(0, 114, 178),
    RGBColor(204, 121, 167),
    RGBColor(0, 158, 115),
    RGBColor(213, 94, 0),
    RGBColor(86, 180, 233),
];

const GREY: RGBColor = RGBColor(160, 160, 160);
const FONT: &str = "sans-serif";

fn colour(j: usize) -> RGBColor {
    FEATURE_COLOURS[j % FEATURE_COLOURS.len()]
}

fn draw_err<E: std::error::Error + Send + Sync>(what: &str, e: DrawingAreaErrorKind<E>) -> Error {
    Error::io(
        format!("drawing the {what} figure"),
        std::io::Error::other(e.to_string()),
    )
}

/// The feature with the largest weight (first on ties), `None` without weights.
fn dominant(w: Option<&[f64]>) -> Option<usize> {
    let w = w?;
    let mut best = 0;
    for j in 1..w.len() {
        if w[j] > w[best] {
            best = j;
        }
    }
    (!w.is_empty()).then_some(best)
}

fn feature_name(names: &[String], j: usize) -> String {
    names
        .get(j)
        .cloned()
        .unwrap_or_else(|| format!("feature {j}"))
}

/// Draws a title and a one-line legend (coloured squares and names) across the top band of a
/// figure; returns the area below it for the chart.
fn header<'a>(
    root: &DrawingArea<SVGBackend<'a>, plotters::coord::Shift>,
    title: &str,
    legend: &[(String, RGBColor)],
) -> Result<DrawingArea<SVGBackend<'a>, plotters::coord::Shift>> {
    let e = |e| draw_err("header", e);
    let (w, _) = root.dim_in_pixel();
    let band = if legend.is_empty() { 44 } else { 72 };
    let (top, body) = root.split_vertically(band);
    top.draw(&Text::new(
        title.to_string(),
        (w as i32 / 2, 20),
        TextStyle::from((FONT, 21).into_font())
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center)),
    ))
    .map_err(e)?;
    // Legend items laid out left to right, centred (text width estimated at 0.6 em a char).
    let widths: Vec<i32> = legend
        .iter()
        .map(|(name, _)| 22 + (name.chars().count() as f64 * 8.4) as i32 + 26)
        .collect();
    let mut x = (w as i32 - widths.iter().sum::<i32>()) / 2;
    for ((name, c), wd) in legend.iter().zip(&widths) {
        top.draw(&Rectangle::new([(x, 46), (x + 16, 62)], c.filled()))
            .map_err(e)?;
        top.draw(&Text::new(
            name.clone(),
            (x + 22, 54),
            TextStyle::from((FONT, 14).into_font())
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(e)?;
        x += wd;
    }
    Ok(body)
}

/// The feature names and colours of a legend, for `q` features.
fn feature_legend(names: &[String], q: usize, prefix: &str) -> Vec<(String, RGBColor)> {
    (0..q)
        .map(|j| (format!("{prefix}{}", feature_name(names, j)), colour(j)))
        .collect()
}

/// Number of weights of the first regime that has any.
fn n_weights<'a, S: RegimeSolution + 'a>(
    regimes: impl IntoIterator<Item = &'a crate::search::Regime<S>>,
) -> usize {
    regimes
        .into_iter()
        .find_map(|r| r.solution.weights().map(<[f64]>::len))
        .unwrap_or(0)
}

/// The chart of a figure with one row per regime count or reservoir over the years.
type RowChart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    plotters::coord::cartesian::Cartesian2d<
        plotters::coord::types::RangedCoordf64,
        plotters::coord::ranged1d::SegmentedCoord<plotters::coord::types::RangedCoordi32>,
    >,
>;

/// The chart of `regimes.svg` and `fleet_timeline.svg`: the years `x0..x1` across, `rows`
/// rows down (row 0 at the bottom), the row labels `y_label_area` pixels wide.
fn row_chart<'a, 'b>(
    body: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    (x0, x1): (f64, f64),
    rows: i32,
    y_label_area: u32,
) -> std::result::Result<RowChart<'a, 'b>, DrawingAreaErrorKind<std::io::Error>> {
    ChartBuilder::on(body)
        .margin(12)
        .margin_top(4)
        .x_label_area_size(44)
        .y_label_area_size(y_label_area)
        .build_cartesian_2d(x0..x1, (0..rows - 1).into_segmented())
}

/// White lines `width` pixels wide between the `rows` rows of a [`row_chart`].
fn row_gaps(
    chart: &mut RowChart<'_, '_>,
    (x0, x1): (f64, f64),
    rows: i32,
    width: u32,
) -> std::result::Result<(), DrawingAreaErrorKind<std::io::Error>> {
    for row in 1..rows {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![
                (x0, SegmentValue::Exact(row)),
                (x1, SegmentValue::Exact(row)),
            ],
            WHITE.stroke_width(width),
        )))?;
    }
    Ok(())
}

/// The year axis: regime `start..=end` covers [years[start], years[end] + 1).
fn year_span(years: &[i32]) -> (f64, f64) {
    let first = years.first().copied().unwrap_or(0) as f64;
    let last = years.last().copied().unwrap_or(0) as f64 + 1.0;
    (first, last)
}

/// Figure (a): one row per k, regimes as bars over the years.
pub fn regimes_svg<S: RegimeSolution>(
    result: &SegmentResult<S>,
    years: &[i32],
    names: &[String],
    intervals: &super::segment::ResultIntervals,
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
                let fill = dominant(r.solution.weights()).map_or(GREY, colour);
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
            match r.solution.weights() {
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
                &super::replay::result_intervals(r),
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
                weights: g.solution.weights(),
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
