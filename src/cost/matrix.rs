//! A precomputed interval-cost matrix as a cost.
//!
//! File format: a NumPy `.npy` array of shape (T, T), dtype `<f8`/`>f8` or `<f4`/`>f4`, C or
//! Fortran order (read by [`crate::data::npy`], which transposes Fortran order to C order).
//! Entry \[u\]\[v\] with u ≤ v is C(u, v), the cost of episodes u..=v; entries below the
//! diagonal are ignored; `+inf` means "not allowed". NaN and `-inf` on or above the diagonal are
//! errors naming the entry.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{IncrementalCost, IntervalCost, IntervalFit, NoSolution};
use crate::base::nonfinite;
use crate::error::{Error, Result};

/// Upper triangle of a (T, T) cost matrix, stored column by column: C(u, v) at
/// `v(v+1)/2 + u`, so that appending an episode appends one column.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MatrixCost {
    episodes: usize,
    #[serde(with = "nonfinite::vec")]
    upper: Vec<f64>,
}

/// Why an entry cannot be a cost, if it cannot.
fn entry_problem(value: f64) -> Option<&'static str> {
    if value.is_nan() {
        Some("NaN; expected a finite cost or +inf (not allowed)")
    } else if value == f64::NEG_INFINITY {
        Some("-inf; expected a finite cost or +inf (not allowed)")
    } else {
        None
    }
}

impl MatrixCost {
    /// An empty matrix, to be grown column by column with [`IncrementalCost::push_episode`].
    pub fn empty() -> Self {
        MatrixCost {
            episodes: 0,
            upper: Vec::new(),
        }
    }

    /// From row-major (T, T) values; `name` is used in error messages.
    pub fn from_row_major(name: &Path, t: usize, values: &[f64]) -> Result<Self> {
        if values.len() != t * t {
            return Err(Error::input(
                name,
                "",
                format!(
                    "expected {t}×{t} = {} values, found {}",
                    t * t,
                    values.len()
                ),
            ));
        }
        let mut upper = Vec::with_capacity(t * (t + 1) / 2);
        for v in 0..t {
            for u in 0..=v {
                let value = values[u * t + v];
                if let Some(problem) = entry_problem(value) {
                    return Err(Error::input(name, format!("entry [{u}][{v}]"), problem));
                }
                upper.push(value);
            }
        }
        Ok(MatrixCost { episodes: t, upper })
    }

    /// From rows (`rows[u][v]`), for tests and small inputs.
    pub fn from_rows(rows: &[Vec<f64>]) -> Result<Self> {
        let t = rows.len();
        let name = Path::new("<matrix>");
        if let Some((u, row)) = rows.iter().enumerate().find(|(_, r)| r.len() != t) {
            return Err(Error::input(
                name,
                format!("row {u}"),
                format!(
                    "expected {t} entries (a square matrix), found {}",
                    row.len()
                ),
            ));
        }
        let flat: Vec<f64> = rows.iter().flatten().copied().collect();
        Self::from_row_major(name, t, &flat)
    }

    /// Reads a (T, T) `.npy` file of f64 or f32, C or Fortran order (through
    /// [`crate::data::npy::read_array`], the crate's one `.npy` reader).
    pub fn from_npy(path: &Path) -> Result<Self> {
        let npy = crate::data::npy::read_array(path)?;
        let shape = npy.shape.clone();
        if shape.len() != 2 || shape[0] != shape[1] {
            return Err(Error::input(
                path,
                "shape",
                format!("expected a square (T, T) matrix, found shape {shape:?}"),
            ));
        }
        if npy.is_integer() {
            return Err(Error::input(
                path,
                "dtype",
                format!("expected float64 or float32, found {}", npy.dtype),
            ));
        }
        let t = shape[0];
        let row_major = npy.into_f64(path)?;
        Self::from_row_major(path, t, &row_major)
    }
}

impl IntervalCost for MatrixCost {
    type Solution = NoSolution;

    fn episodes(&self) -> usize {
        self.episodes
    }

    fn fit(&self, u: usize, v: usize) -> Result<IntervalFit<NoSolution>> {
        if u > v || v >= self.episodes {
            return Err(Error::Invalid(format!(
                "interval {u}..={v} outside the matrix's {} episodes",
                self.episodes
            )));
        }
        Ok(IntervalFit {
            cost: self.upper[v * (v + 1) / 2 + u],
            solution: NoSolution,
        })
    }
}

impl IncrementalCost for MatrixCost {
    /// The new column: C(u, T) for u = 0..=T (T + 1 values, the new episode's index last).
    type Episode = Vec<f64>;

    fn push_episode(&mut self, column: Vec<f64>) -> Result<()> {
        let v = self.episodes;
        let name = Path::new("<cost column>");
        if column.len() != v + 1 {
            return Err(Error::input(
                name,
                format!("column {v}"),
                format!(
                    "expected {} costs C(0..={v}, {v}), found {}",
                    v + 1,
                    column.len()
                ),
            ));
        }
        if let Some((u, problem)) = column
            .iter()
            .enumerate()
            .find_map(|(u, &x)| entry_problem(x).map(|p| (u, p)))
        {
            return Err(Error::input(name, format!("entry [{u}][{v}]"), problem));
        }
        self.upper.extend_from_slice(&column);
        self.episodes += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn below_diagonal_is_ignored_and_inf_is_kept() {
        let inf = f64::INFINITY;
        let m = MatrixCost::from_rows(&[vec![1.0, 2.0], vec![f64::NAN, inf]]).unwrap();
        assert_eq!(m.fit(0, 1).unwrap().cost, 2.0);
        assert_eq!(m.fit(1, 1).unwrap().cost, inf);
    }

    #[test]
    fn nan_above_diagonal_is_an_error_naming_the_entry() {
        let err = MatrixCost::from_rows(&[vec![1.0, f64::NAN], vec![0.0, 1.0]]).unwrap_err();
        assert!(err.to_string().contains("entry [0][1]"), "{err}");
        let err = MatrixCost::from_rows(&[vec![f64::NEG_INFINITY]]).unwrap_err();
        assert!(err.to_string().contains("-inf"), "{err}");
    }

    #[test]
    fn non_square_is_an_error() {
        let err = MatrixCost::from_rows(&[vec![1.0, 2.0], vec![1.0]]).unwrap_err();
        assert!(err.to_string().contains("row 1"), "{err}");
    }

    fn write_npy<T: npyz::AutoSerialize + Copy>(path: &Path, shape: &[u64], values: &[T]) {
        use npyz::WriterBuilder;
        let mut out = Vec::new();
        {
            let mut w = npyz::WriteOptions::<T>::new()
                .default_dtype()
                .shape(shape)
                .writer(&mut out)
                .begin_nd()
                .unwrap();
            w.extend(values.iter().copied()).unwrap();
            w.finish().unwrap();
        }
        std::fs::write(path, &out).unwrap();
    }

    #[test]
    fn npy_f32_and_f64_read_the_same_matrix() {
        let dir = std::env::temp_dir().join(format!("rw-matrix-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let values = [0.5f64, 1.5, 9.0, f64::INFINITY];
        let p64 = dir.join("m64.npy");
        write_npy(&p64, &[2, 2], &values);
        let p32 = dir.join("m32.npy");
        let v32: Vec<f32> = values.iter().map(|&x| x as f32).collect();
        write_npy(&p32, &[2, 2], &v32);
        let a = MatrixCost::from_npy(&p64).unwrap();
        let b = MatrixCost::from_npy(&p32).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.fit(0, 1).unwrap().cost, 1.5);
        let p1 = dir.join("vec.npy");
        write_npy(&p1, &[3], &[1.0f64, 2.0, 3.0]);
        let err = MatrixCost::from_npy(&p1).unwrap_err();
        assert!(err.to_string().contains("square"), "{err}");
        let pn = dir.join("nan.npy");
        write_npy(&pn, &[2, 2], &[0.5f64, f64::NAN, 0.0, 1.0]);
        let err = MatrixCost::from_npy(&pn).unwrap_err();
        assert!(err.to_string().contains("nan.npy, entry [0][1]"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// Writes a (2, 2) `<f8` matrix by hand in the given order.
    fn raw_matrix(path: &Path, descr: &str, fortran: bool, data: &[u8]) {
        let order = if fortran { "True" } else { "False" };
        let mut header =
            format!("{{'descr': '{descr}', 'fortran_order': {order}, 'shape': (2, 2), }}");
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(data);
        std::fs::write(path, out).unwrap();
    }

    #[test]
    fn npy_c_and_fortran_order_read_the_same_matrix_and_bad_dtypes_are_named() {
        let dir = std::env::temp_dir().join(format!("rw-matrix-order-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let le = |v: &[f64]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        // C(0,0) = 1, C(0,1) = 2, C(1,1) = 4; below the diagonal 9 (ignored).
        let pc = dir.join("c.npy");
        raw_matrix(&pc, "<f8", false, &le(&[1.0, 2.0, 9.0, 4.0]));
        let pf = dir.join("f.npy");
        raw_matrix(&pf, "<f8", true, &le(&[1.0, 9.0, 2.0, 4.0]));
        let c = MatrixCost::from_npy(&pc).unwrap();
        assert_eq!(c, MatrixCost::from_npy(&pf).unwrap());
        assert_eq!(c.fit(0, 1).unwrap().cost, 2.0);
        assert_eq!(c.fit(1, 1).unwrap().cost, 4.0);
        // Integer and complex dtypes: the file, the dtype and what was expected.
        let pi = dir.join("int.npy");
        raw_matrix(&pi, "<i8", false, &[0u8; 32]);
        let err = MatrixCost::from_npy(&pi).unwrap_err().to_string();
        assert!(
            err.contains("int.npy")
                && err.contains("<i8")
                && err.contains("expected float64 or float32"),
            "{err}"
        );
        let px = dir.join("complex.npy");
        raw_matrix(&px, "<c16", false, &[0u8; 64]);
        let err = MatrixCost::from_npy(&px).unwrap_err().to_string();
        assert!(
            err.contains("complex.npy")
                && err.contains("unsupported dtype <c16")
                && err.contains("expected"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
