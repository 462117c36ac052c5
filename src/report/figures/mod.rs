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
//!
//! By family (files of this module): `segmentation` (the three above and [`write_all`]), `detection` (the
//! detection benchmark's figure), `intervals` (weight intervals and the simplex of `fit` and
//! `cluster`), `fleet` (the fleet report's timeline and weights). The helpers every family
//! draws with (colours, header, legend, rows) are here.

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

mod detection;
mod fleet;
mod intervals;
mod segmentation;

pub use detection::*;
pub use fleet::*;
pub use intervals::*;
pub use segmentation::*;
