//! `.npy` arrays: read numeric arrays of any shape, write `f64` / `i64` arrays. The crate's only
//! `.npy` reader: the dataset folders, the Jacobians and the cost matrices all read through
//! [`read_array`] / [`read_f64`].
//!
//! Accepted dtypes: floats `f4`, `f8` and integers `i1`, `i2`, `i4`, `i8`, `u1`, `u2`, `u4`,
//! `u8`, little- or big-endian, C or Fortran order. A Fortran-ordered array is transposed to C
//! order on reading, so callers always see row-major values (for 0-d and 1-d arrays the two
//! layouts are the same). Object (pickled) arrays, structured dtypes, strings and complex numbers
//! are rejected with an error that names the file and says what was expected.
//!
//! The reader parses the header with npyz, then reads the data bytes in one `read` and decodes
//! them in one pass (no per-value allocation). Values are not checked for finiteness here
//! (cost matrices legitimately hold `+inf`); the dataset loaders check that.

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek};
use std::path::Path;

use npyz::{DType, Endianness, NpyHeader, Order, TypeChar, TypeStr, WriterBuilder};

use crate::error::{Error, Result};

/// The element values of an array: floats, or integers kept exact.
#[derive(Clone, Debug, PartialEq)]
pub enum NpyValues {
    /// A float dtype (`f4`, `f8`), widened to `f64`.
    Float(Vec<f64>),
    /// An integer dtype (`i1`…`i8`, `u1`…`u8`), widened to `i64`.
    Int(Vec<i64>),
}

/// An array read from a `.npy` file: shape, the dtype as written, and the values in C order.
#[derive(Clone, Debug, PartialEq)]
pub struct NpyArray {
    /// The shape as written in the header (empty for a 0-d scalar).
    pub shape: Vec<usize>,
    /// The dtype string as written, e.g. `<f8`, `>i4`.
    pub dtype: String,
    /// The values, row-major.
    pub values: NpyValues,
}

impl NpyArray {
    /// Number of elements.
    pub fn len(&self) -> usize {
        match &self.values {
            NpyValues::Float(v) => v.len(),
            NpyValues::Int(v) => v.len(),
        }
    }

    /// True when the array has no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// True for an integer dtype.
    pub fn is_integer(&self) -> bool {
        matches!(self.values, NpyValues::Int(_))
    }

    /// The values as `f64`. Integers beyond ±2^53 cannot be represented exactly and are an
    /// error rather than a silently rounded number. `path` names the file in errors.
    pub fn into_f64(self, path: &Path) -> Result<Vec<f64>> {
        match self.values {
            NpyValues::Float(v) => Ok(v),
            NpyValues::Int(v) => {
                const EXACT: i64 = 1 << 53;
                if let Some(k) = v.iter().position(|x| x.unsigned_abs() > EXACT as u64) {
                    return Err(Error::input(
                        path,
                        element_location(&self.shape, k),
                        format!(
                            "integer {} does not fit a float exactly (expected |value| ≤ 2^53)",
                            v[k]
                        ),
                    ));
                }
                Ok(v.into_iter().map(|x| x as f64).collect())
            }
        }
    }

    /// The values as indices `0, 1, 2, …` (discrete actions, episode ids): every value must be
    /// an integer ≥ 0; float dtypes are accepted when every value is integral. The error names
    /// the first offending element.
    pub fn to_indices(&self, path: &Path) -> Result<Vec<usize>> {
        match &self.values {
            NpyValues::Int(v) => v
                .iter()
                .enumerate()
                .map(|(k, &x)| {
                    usize::try_from(x).map_err(|_| {
                        Error::input(
                            path,
                            element_location(&self.shape, k),
                            format!("value {x} is negative (expected an integer ≥ 0)"),
                        )
                    })
                })
                .collect(),
            NpyValues::Float(v) => v
                .iter()
                .enumerate()
                .map(|(k, &x)| {
                    float_index(x).ok_or_else(|| {
                        Error::input(
                            path,
                            element_location(&self.shape, k),
                            format!("value {x} is not an integer ≥ 0 (expected a discrete index)"),
                        )
                    })
                })
                .collect(),
        }
    }
}

/// `x` as an index when it is an integral, non-negative, exactly representable float.
pub fn float_index(x: f64) -> Option<usize> {
    (x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x <= (1u64 << 53) as f64)
        .then_some(x as usize)
}

/// Where element `k` (row-major) of an array of `shape` sits: `row i` for 1-d arrays,
/// `row i, column j` for 2-d, `index [i, j, k]` above.
pub fn element_location(shape: &[usize], k: usize) -> String {
    match shape.len() {
        0 => "the scalar".to_string(),
        1 => format!("row {k}"),
        2 => format!(
            "row {}, column {}",
            k / shape[1].max(1),
            k % shape[1].max(1)
        ),
        _ => {
            let mut idx = vec![0; shape.len()];
            let mut rest = k;
            for (i, &n) in shape.iter().enumerate().rev() {
                idx[i] = rest % n.max(1);
                rest /= n.max(1);
            }
            let parts: Vec<String> = idx.iter().map(usize::to_string).collect();
            format!("index [{}]", parts.join(", "))
        }
    }
}

/// Formats a shape the NumPy way: `(3,)`, `(2, 4)`.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => {
            let parts: Vec<String> = shape.iter().map(usize::to_string).collect();
            format!("({})", parts.join(", "))
        }
    }
}

#[derive(Clone, Copy)]
enum Kind {
    F4,
    F8,
    I(usize),
    U(usize),
}

/// Reads a numeric `.npy` file: its shape and values (floats or exact integers).
pub fn read_array(path: &Path) -> Result<NpyArray> {
    let file = File::open(path).map_err(|e| Error::io(format!("opening {}", path.display()), e))?;
    let mut reader = BufReader::new(file);
    let header = NpyHeader::from_reader(&mut reader)
        .map_err(|e| Error::input(path, "header", format!("not a valid .npy file: {e}")))?;
    let dtype = header.dtype();
    let descr = dtype.descr();
    if header.uses_pickled_array() {
        return Err(Error::input(
            path,
            "dtype",
            format!("dtype {descr} holds pickled Python objects (expected a numeric dtype such as <f8 or <i8; re-save with arr.astype(float))"),
        ));
    }
    let type_str = match &dtype {
        DType::Plain(t) => t.clone(),
        _ => {
            return Err(Error::input(
                path,
                "dtype",
                format!(
                    "structured dtype {descr} (expected a plain numeric dtype such as <f8 or <i8)"
                ),
            ))
        }
    };
    let size = type_str.size_field() as usize;
    let kind = match (type_str.type_char(), size) {
        (TypeChar::Float, 4) => Kind::F4,
        (TypeChar::Float, 8) => Kind::F8,
        (TypeChar::Int, 1 | 2 | 4 | 8) => Kind::I(size),
        (TypeChar::Uint, 1 | 2 | 4 | 8) => Kind::U(size),
        _ => {
            return Err(Error::input(
                path,
                "dtype",
                format!("unsupported dtype {type_str} (expected f4, f8, i1–i8 or u1–u8)"),
            ))
        }
    };
    let shape: Vec<usize> = header
        .shape()
        .iter()
        .map(|&n| usize::try_from(n))
        .collect::<Result<_, _>>()
        .map_err(|_| Error::input(path, "shape", "a dimension does not fit in memory"))?;
    let expected = shape
        .iter()
        .try_fold(size, |a, &b| a.checked_mul(b))
        .ok_or_else(|| Error::input(path, "shape", "the array is too large for memory"))?;
    // The header's shape is checked against the file's size before anything is allocated.
    let io_err = |e| Error::io(format!("reading {}", path.display()), e);
    let file_len = reader.get_ref().metadata().map_err(io_err)?.len();
    let data_len = file_len.saturating_sub(reader.stream_position().map_err(io_err)?);
    if data_len != expected as u64 {
        return Err(Error::input(
            path,
            "data",
            format!(
                "{data_len} data bytes (expected {expected} for shape {} of {type_str}: truncated or corrupt file)",
                shape_text(&shape)
            ),
        ));
    }
    let mut bytes = vec![0u8; expected];
    reader.read_exact(&mut bytes).map_err(io_err)?;
    if header.order() == Order::Fortran && shape.len() > 1 {
        bytes = fortran_to_c(&bytes, size, &shape);
    }
    let big = type_str.endianness() == Endianness::Big;
    let values = decode(&bytes, kind, big).map_err(|k| {
        Error::input(
            path,
            element_location(&shape, k),
            format!("unsigned value does not fit in i64 (dtype {type_str})"),
        )
    })?;
    Ok(NpyArray {
        shape,
        dtype: type_str.to_string(),
        values,
    })
}

/// The elements (`size` bytes each) of a Fortran-ordered (column-major) array of `shape`,
/// rearranged in C (row-major) order.
fn fortran_to_c(bytes: &[u8], size: usize, shape: &[usize]) -> Vec<u8> {
    let n = bytes.len() / size.max(1);
    let mut out = Vec::with_capacity(bytes.len());
    if n == 0 {
        return out;
    }
    // Fortran strides (in elements): the first index varies fastest.
    let mut stride = vec![1usize; shape.len()];
    for j in 1..shape.len() {
        stride[j] = stride[j - 1] * shape[j - 1];
    }
    // An odometer over the C-order multi-index, carrying its Fortran offset along.
    let mut idx = vec![0usize; shape.len()];
    let mut off = 0usize;
    for _ in 0..n {
        out.extend_from_slice(&bytes[off * size..(off + 1) * size]);
        for j in (0..shape.len()).rev() {
            idx[j] += 1;
            off += stride[j];
            if idx[j] < shape[j] {
                break;
            }
            off -= stride[j] * shape[j];
            idx[j] = 0;
        }
    }
    out
}

/// One pass over the raw bytes; `Err(k)` when element `k` (a `u8`) exceeds `i64::MAX`.
fn decode(bytes: &[u8], kind: Kind, big: bool) -> Result<NpyValues, usize> {
    macro_rules! conv {
        ($t:ty, $n:expr) => {
            bytes.chunks_exact($n).map(|c| {
                let a: [u8; $n] = c.try_into().expect("chunk of exact size");
                if big {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }
            })
        };
    }
    Ok(match kind {
        Kind::F4 => NpyValues::Float(conv!(f32, 4).map(f64::from).collect()),
        Kind::F8 => NpyValues::Float(conv!(f64, 8).collect()),
        Kind::I(1) => NpyValues::Int(conv!(i8, 1).map(i64::from).collect()),
        Kind::I(2) => NpyValues::Int(conv!(i16, 2).map(i64::from).collect()),
        Kind::I(4) => NpyValues::Int(conv!(i32, 4).map(i64::from).collect()),
        Kind::I(_) => NpyValues::Int(conv!(i64, 8).collect()),
        Kind::U(1) => NpyValues::Int(conv!(u8, 1).map(i64::from).collect()),
        Kind::U(2) => NpyValues::Int(conv!(u16, 2).map(i64::from).collect()),
        Kind::U(4) => NpyValues::Int(conv!(u32, 4).map(i64::from).collect()),
        Kind::U(_) => {
            let mut out = Vec::with_capacity(bytes.len() / 8);
            for (k, x) in conv!(u64, 8).enumerate() {
                out.push(i64::try_from(x).map_err(|_| k)?);
            }
            NpyValues::Int(out)
        }
    })
}

/// Reads a numeric `.npy` file as `f64`: `(shape, values)` in C order.
pub fn read_f64(path: &Path) -> Result<(Vec<usize>, Vec<f64>)> {
    let a = read_array(path)?;
    let shape = a.shape.clone();
    Ok((shape, a.into_f64(path)?))
}

/// Writes `data` (C order) as a little-endian `<f8` array of `shape`.
pub fn write_f64(path: &Path, shape: &[usize], data: &[f64]) -> Result<()> {
    write(path, shape, data, "<f8")
}

/// Writes `data` (C order) as a little-endian `<i8` array of `shape`.
pub fn write_i64(path: &Path, shape: &[usize], data: &[i64]) -> Result<()> {
    write(path, shape, data, "<i8")
}

fn write<T: npyz::Serialize + Copy>(
    path: &Path,
    shape: &[usize],
    data: &[T],
    descr: &str,
) -> Result<()> {
    let n: usize = shape.iter().product();
    if n != data.len() {
        return Err(Error::Invalid(format!(
            "writing {}: {} values for shape {} (expected {n})",
            path.display(),
            data.len(),
            shape_text(shape)
        )));
    }
    let ctx = || format!("writing {}", path.display());
    let file = File::create(path).map_err(|e| Error::io(ctx(), e))?;
    let type_str: TypeStr = descr.parse().expect("a valid dtype string");
    let shape64: Vec<u64> = shape.iter().map(|&x| x as u64).collect();
    let mut w = npyz::WriteOptions::<T>::new()
        .dtype(DType::Plain(type_str))
        .shape(&shape64)
        .writer(BufWriter::new(file))
        .begin_nd()
        .map_err(|e| Error::io(ctx(), e))?;
    w.extend(data.iter().copied())
        .map_err(|e| Error::io(ctx(), e))?;
    w.finish().map_err(|e| Error::io(ctx(), e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn element_locations_name_rows_columns_and_indices() {
        assert_eq!(element_location(&[5], 3), "row 3");
        assert_eq!(element_location(&[5, 3], 7), "row 2, column 1");
        assert_eq!(element_location(&[2, 3, 4], 23), "index [1, 2, 3]");
        assert_eq!(shape_text(&[4]), "(4,)");
        assert_eq!(shape_text(&[4, 2]), "(4, 2)");
    }

    #[test]
    fn float_index_accepts_only_non_negative_integers() {
        assert_eq!(float_index(2.0), Some(2));
        assert_eq!(float_index(0.0), Some(0));
        assert_eq!(float_index(-1.0), None);
        assert_eq!(float_index(1.5), None);
        assert_eq!(float_index(f64::NAN), None);
    }

    #[test]
    fn fortran_order_is_transposed_to_c_order() {
        // (2, 3) with C values 0..6: column-major storage is 0 3 1 4 2 5.
        let f: Vec<u8> = [0u8, 3, 1, 4, 2, 5].to_vec();
        assert_eq!(fortran_to_c(&f, 1, &[2, 3]), vec![0, 1, 2, 3, 4, 5]);
        // (2, 3, 2): C index (i, j, k) = 6i + 2j + k at Fortran offset i + 2j + 6k.
        let mut f = vec![0u8; 12];
        for i in 0..2 {
            for j in 0..3 {
                for k in 0..2 {
                    f[i + 2 * j + 6 * k] = (6 * i + 2 * j + k) as u8;
                }
            }
        }
        assert_eq!(
            fortran_to_c(&f, 1, &[2, 3, 2]),
            (0..12).collect::<Vec<u8>>()
        );
        // Multi-byte elements move whole.
        let f: Vec<u8> = [1u16, 3, 2, 4]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let c: Vec<u8> = [1u16, 2, 3, 4]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        assert_eq!(fortran_to_c(&f, 2, &[2, 2]), c);
        assert!(fortran_to_c(&[], 8, &[0, 3]).is_empty());
    }

    #[test]
    fn decode_reads_big_and_little_endian() {
        let le = 1.5f64.to_le_bytes();
        let be = 1.5f64.to_be_bytes();
        assert_eq!(
            decode(&le, Kind::F8, false).unwrap(),
            NpyValues::Float(vec![1.5])
        );
        assert_eq!(
            decode(&be, Kind::F8, true).unwrap(),
            NpyValues::Float(vec![1.5])
        );
        let b = (-3i32).to_be_bytes();
        assert_eq!(
            decode(&b, Kind::I(4), true).unwrap(),
            NpyValues::Int(vec![-3])
        );
        assert_eq!(decode(&u64::MAX.to_le_bytes(), Kind::U(8), false), Err(0));
    }
}
