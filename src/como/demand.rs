//! The downstream water demand: a fixed annual curve d(day of year), the same every year.
//!
//! Piecewise linear through the knots of [`DEMAND_KNOTS`] (day of year 1–365, m³/s): about 88
//! in winter, a dip to 66.8 near day 80 (irrigation not yet started, hydropower low), rising to
//! 226.2 by day 160, flat to day 210 (irrigation peak), falling to about 110 by day 300 and about
//! 85 in late autumn. Its statistics match the real table's demand column (min 66.8, max 226.2,
//! mean 140.1).

/// Knots (day of year, demand in m³/s) of the annual demand curve; linear in between.
pub const DEMAND_KNOTS: [(f64, f64); 9] = [
    (1.0, 88.234),
    (58.0, 88.234),
    (80.0, 66.824),
    (100.0, 96.0),
    (160.0, 226.158),
    (215.0, 226.158),
    (300.0, 115.0),
    (322.0, 85.0),
    (365.0, 88.234),
];

/// Linear interpolation through sorted knots (x, y); flat outside.
pub fn interpolate(knots: &[(f64, f64)], x: f64) -> f64 {
    let first = knots[0];
    if x <= first.0 {
        return first.1;
    }
    for w in knots.windows(2) {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        if x <= x1 {
            return y0 + (y1 - y0) * (x - x0) / (x1 - x0);
        }
    }
    knots[knots.len() - 1].1
}

/// The demand of each day of a 365-day year (index 0 = 1 January).
pub fn annual_demand() -> [f64; 365] {
    let mut d = [0.0; 365];
    for (i, v) in d.iter_mut().enumerate() {
        *v = interpolate(&DEMAND_KNOTS, (i + 1) as f64);
    }
    d
}
