//! The simulated world: lake, inflow, demand and an operator tied together, day by day.
//!
//! Day t (index 0 = 1 January of a 365-day year):
//!
//! 1. state s_t = (h_t, q_{t−1}, d_t, r_{t−1}, r_{t−2}), x_t = [s̃_t; 1];
//! 2. decision a_t = θᵀ x_t + σ ε_t (the regime's operator);
//! 3. release r_t = clamp(a_t, r_min(h_t, q_t), r_max(h_t)) (the release function);
//! 4. features φ_t = φ(r_t, d_t) (deficit, flood, drought);
//! 5. h_{t+1} from S_{t+1} = S_t + 86400 (q_t − r_t).
//!
//! Inflows and decision noises are drawn ahead of time from their own seeded streams, so the
//! same seed gives the same history bit for bit, and two operators can be compared on the same
//! weather (common random numbers).

use serde::{Deserialize, Serialize};

use super::demand::annual_demand;
use super::features::features;
use super::hydrology::Lake;
use super::inflow::InflowModel;
use super::operator::{Operator, OperatorScaling, N_PARAMS, STATE_DIM};
use super::table::DailyRecord;

/// Days of a simulated year (29 February is never simulated).
pub const DAYS: usize = 365;

/// Month and day of day-of-year index `i` (0-based) of a 365-day year.
pub fn month_day(i: usize) -> (u32, u32) {
    const LEN: [usize; 12] = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
    let mut rest = i;
    for (m, &len) in LEN.iter().enumerate() {
        if rest < len {
            return (m as u32 + 1, rest as u32 + 1);
        }
        rest -= len;
    }
    (12, 31)
}

/// Everything physical the operator acts in: lake, inflow model, demand curve and the operator's
/// state scaling.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct World {
    pub lake: Lake,
    pub inflow: InflowModel,
    pub scaling: OperatorScaling,
    /// Demand of each day of the year (m³/s).
    #[serde(skip, default = "annual_demand_vec")]
    pub demand: Vec<f64>,
}

fn annual_demand_vec() -> Vec<f64> {
    annual_demand().to_vec()
}

impl Default for World {
    fn default() -> Self {
        World {
            lake: Lake::default(),
            inflow: InflowModel::default(),
            scaling: OperatorScaling::default(),
            demand: annual_demand_vec(),
        }
    }
}

/// What carries over from one day to the next: h_t, q_{t−1}, r_{t−1}, r_{t−2}.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Carry {
    pub level: f64,
    pub inflow_prev: f64,
    pub release_prev: f64,
    pub release_prev2: f64,
}

impl Carry {
    /// A calm start: level `level`, yesterday's inflow and releases all equal to `flow`.
    pub fn calm(level: f64, flow: f64) -> Self {
        Carry {
            level,
            inflow_prev: flow,
            release_prev: flow,
            release_prev2: flow,
        }
    }
}

/// One simulated day.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Day {
    /// Day-of-year index (0 = 1 January).
    pub index: usize,
    /// The unscaled state s_t.
    pub state: [f64; STATE_DIM],
    /// x_t = [s̃_t; 1].
    pub x: [f64; N_PARAMS],
    pub decision: f64,
    pub release: f64,
    pub inflow: f64,
    pub demand: f64,
    pub features: [f64; 3],
    /// True when the release function changed the decision.
    pub bound: bool,
}

impl World {
    /// max d over the year, the deficit's denominator.
    pub fn demand_max(&self) -> f64 {
        self.demand.iter().copied().fold(0.0, f64::max)
    }

    /// Runs one 365-day year: `inflow` and `noise` hold its 365 inflows and standard-normal
    /// decision noises; `carry` is advanced; `on_day` sees every day in order.
    pub fn run_year(
        &self,
        op: &Operator,
        inflow: &[f64],
        noise: &[f64],
        carry: &mut Carry,
        d_max: f64,
        mut on_day: impl FnMut(&Day),
    ) {
        // x_i = (s_i − low_i) · inv_i: multiplications in the daily loop.
        let low = self.scaling.low;
        let mut inv = [0.0; STATE_DIM];
        for i in 0..STATE_DIM {
            inv[i] = 1.0 / (self.scaling.high[i] - low[i]);
        }
        for t in 0..DAYS {
            let demand = self.demand[t];
            let state = [
                carry.level,
                carry.inflow_prev,
                demand,
                carry.release_prev,
                carry.release_prev2,
            ];
            let mut x = [1.0; N_PARAMS];
            for i in 0..STATE_DIM {
                x[i] = (state[i] - low[i]) * inv[i];
            }
            let decision = op.decision(&x, noise[t]);
            let q = inflow[t];
            let release = self.lake.release(carry.level, decision);
            let day = Day {
                index: t,
                state,
                x,
                decision,
                release,
                inflow: q,
                demand,
                features: features(release, demand, d_max),
                bound: release != decision,
            };
            on_day(&day);
            carry.level = self.lake.next_level(carry.level, q, release);
            carry.inflow_prev = q;
            carry.release_prev2 = carry.release_prev;
            carry.release_prev = release;
        }
    }
}

/// The daily record of a simulated day of `year`.
pub fn record(year: i32, day: &Day) -> DailyRecord {
    let (month, d) = month_day(day.index);
    DailyRecord {
        year,
        month,
        day: d,
        level: day.state[0],
        release: day.release,
        inflow: day.inflow,
        demand: day.demand,
    }
}
