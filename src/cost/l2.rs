//! L2 (Gaussian-mean) interval cost on a scalar or vector signal, one row per episode: the
//! test cost of the search.
//!
//! C(u, v) = Σ_{i=u..=v} ‖x_i − x̄_uv‖² = Σ ‖x_i‖² − ‖Σ x_i‖² / n,  n = v − u + 1,
//!
//! computed in O(p) from prefix sums S_t = Σ_{i<t} x_i and Q_t = Σ_{i<t} ‖x_i‖² (p = signal
//! dimension). Rounding can make the difference slightly negative for a constant segment; it is
//! clamped at 0. The cost satisfies C(a, t) + C(t+1, b) ≤ C(a, b) (splitting never increases
//! the squared error), so PELT pruning with constant 0 is exact for it.

use serde::{Deserialize, Serialize};

use super::{IncrementalCost, IntervalCost, IntervalFit, RegimeSolution, Resample};
use crate::error::{Error, Result};

/// The solution of an L2 interval: the segment mean x̄_uv.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SegmentMean {
    pub mean: Vec<f64>,
}

impl RegimeSolution for SegmentMean {
    /// The segment mean is the regime's parameter vector.
    fn weights(&self) -> Option<&[f64]> {
        Some(&self.mean)
    }

    fn heap_bytes(&self) -> usize {
        self.mean.capacity() * std::mem::size_of::<f64>()
    }
}

/// L2 cost over a signal of `dim` components per episode, by prefix sums.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct L2Cost {
    dim: usize,
    /// S_t, row t at `t·dim`, t = 0..=T.
    sums: Vec<f64>,
    /// Q_t, t = 0..=T.
    squares: Vec<f64>,
}

impl L2Cost {
    /// An empty signal of `dim` ≥ 1 components per episode.
    pub fn new(dim: usize) -> Result<Self> {
        if dim == 0 {
            return Err(Error::setting("dim", dim, "a signal dimension ≥ 1"));
        }
        Ok(L2Cost {
            dim,
            sums: vec![0.0; dim],
            squares: vec![0.0],
        })
    }

    /// From rows of a vector signal (all of the same length).
    pub fn from_rows(rows: &[Vec<f64>]) -> Result<Self> {
        let dim = rows.first().map_or(1, Vec::len);
        let mut cost = Self::new(dim)?;
        for row in rows {
            cost.push_episode(row.clone())?;
        }
        Ok(cost)
    }

    /// From a scalar signal.
    pub fn from_scalars(values: &[f64]) -> Result<Self> {
        let mut cost = Self::new(1)?;
        for &x in values {
            cost.push_episode(vec![x])?;
        }
        Ok(cost)
    }

    /// Signal dimension p.
    pub fn dim(&self) -> usize {
        self.dim
    }
}

impl IntervalCost for L2Cost {
    type Solution = SegmentMean;

    fn episodes(&self) -> usize {
        self.squares.len() - 1
    }

    fn fit(&self, u: usize, v: usize) -> Result<IntervalFit<SegmentMean>> {
        if u > v || v >= self.episodes() {
            return Err(Error::Invalid(format!(
                "interval {u}..={v} outside the signal's {} episodes",
                self.episodes()
            )));
        }
        let n = (v - u + 1) as f64;
        let p = self.dim;
        let (lo, hi) = (
            &self.sums[u * p..(u + 1) * p],
            &self.sums[(v + 1) * p..(v + 2) * p],
        );
        let mut mean = Vec::with_capacity(p);
        let mut explained = 0.0;
        for j in 0..p {
            let s = hi[j] - lo[j];
            explained += s * s / n;
            mean.push(s / n);
        }
        let total = self.squares[v + 1] - self.squares[u];
        Ok(IntervalFit {
            cost: (total - explained).max(0.0),
            solution: SegmentMean { mean },
        })
    }
}

impl Resample for L2Cost {
    fn resampled(&self, order: &[usize]) -> Result<Self> {
        super::check_order(order, self.episodes())?;
        let mut out = L2Cost::new(self.dim)?;
        for &i in order {
            let row = (0..self.dim)
                .map(|j| self.sums[(i + 1) * self.dim + j] - self.sums[i * self.dim + j])
                .collect();
            out.push_episode(row)?;
        }
        Ok(out)
    }
}

impl IncrementalCost for L2Cost {
    /// One signal row of `dim` finite values.
    type Episode = Vec<f64>;

    fn push_episode(&mut self, row: Vec<f64>) -> Result<()> {
        let t = self.episodes();
        if row.len() != self.dim {
            return Err(Error::Invalid(format!(
                "L2 cost: episode {t} has {} components, expected {}",
                row.len(),
                self.dim
            )));
        }
        if let Some(j) = row.iter().position(|x| !x.is_finite()) {
            return Err(Error::Invalid(format!(
                "L2 cost: episode {t}, component {j} is {}, expected a finite value",
                row[j]
            )));
        }
        let base = t * self.dim;
        for (j, &x) in row.iter().enumerate() {
            let next = self.sums[base + j] + x;
            self.sums.push(next);
        }
        let q = self.squares[t] + row.iter().map(|x| x * x).sum::<f64>();
        self.squares.push(q);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cost_is_the_squared_error_around_the_mean() {
        let c = L2Cost::from_rows(&[vec![1.0, 0.0], vec![3.0, 2.0], vec![5.0, 4.0]]).unwrap();
        let fit = c.fit(0, 2).unwrap();
        // mean (3, 2); errors 4+4, 0+0, 4+4
        assert!((fit.cost - 16.0).abs() < 1e-12);
        assert_eq!(fit.solution.mean, vec![3.0, 2.0]);
        assert_eq!(c.fit(1, 1).unwrap().cost, 0.0);
    }

    #[test]
    fn bad_rows_are_rejected_without_changing_the_model() {
        let mut c = L2Cost::from_scalars(&[1.0, 2.0]).unwrap();
        let before = c.clone();
        assert!(c.push_episode(vec![f64::NAN]).is_err());
        assert!(c.push_episode(vec![1.0, 2.0]).is_err());
        assert_eq!(c, before);
    }
}
