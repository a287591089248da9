//! Reward fields: the non-negative grid of values the robots sample, its errors and resampling.
//!
//! Generators live in `gen` (mixture of Gaussians, c-shape, a moving mixture) and `diffusion`
//! (Gray-Scott reaction-diffusion); file loaders (.csv, .npy, .png) in `load` and `npy`. Their
//! public items are re-exported here.

mod diffusion;
mod r#gen;
mod load;
mod npy;

pub use diffusion::*;
pub use r#gen::*;
pub use load::*;

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::grid::{Cell, Grid};

/// A non-negative reward field, row-major, row 0 = north.
///
/// Every value is finite and `>= 0`; `new` and deserialization both enforce it, so code that
/// holds a `Field` never has to re-check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "FieldParts")]
pub struct Field {
    h: usize,
    w: usize,
    data: Vec<f64>,
}

/// The unchecked wire form of a `Field`; deserialization goes through `Field::new`.
#[derive(Deserialize)]
struct FieldParts {
    h: usize,
    w: usize,
    data: Vec<f64>,
}

impl TryFrom<FieldParts> for Field {
    type Error = FieldError;
    fn try_from(p: FieldParts) -> Result<Self, FieldError> {
        Field::new(p.h, p.w, p.data)
    }
}

/// Why a field could not be built or loaded.
///
/// Row and column numbers in messages are 1-based (row 1 is the first, northern row), so they
/// match CSV line numbers. Variants about a file carry its path. Display strings never repeat a
/// `source()`, so `{:#}` (anyhow's chain format) reads cleanly.
#[derive(Debug, thiserror::Error)]
pub enum FieldError {
    #[error("a field needs at least one row and one column, got {h}x{w}")]
    EmptyShape { h: usize, w: usize },
    #[error("a {h}x{w} field needs {} values, got {len}", h * w)]
    WrongLength { h: usize, w: usize, len: usize },
    #[error("{value} at row {row}, column {col} (field values must be finite)")]
    NonFinite { row: usize, col: usize, value: f64 },
    #[error("negative value {value} at row {row}, column {col}")]
    Negative { row: usize, col: usize, value: f64 },
    #[error("cannot read {}: {error}", path.display())]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{}: empty file", path.display())]
    EmptyFile { path: PathBuf },
    #[error("{}: unknown field file extension (expected .csv, .npy or .png)", path.display())]
    UnknownExtension { path: PathBuf },
    /// The file is not well-formed for its format; `problem` says where and how.
    #[error("{}: {problem}", path.display())]
    Format { path: PathBuf, problem: String },
    /// Decoding the file would take more memory than the limit allows.
    #[error(
        "{}: {what} needs about {need} of memory to decode, more than --max-memory {limit}; use a smaller \
         file or raise --max-memory",
        path.display()
    )]
    TooLarge { path: PathBuf, what: String, need: String, limit: String },
    /// The file parsed but its values are not a valid field (NaN, negative, ...).
    #[error("{}: {inner}", path.display())]
    InFile { path: PathBuf, inner: Box<FieldError> },
}

impl Field {
    /// Checks `h, w > 0`, `data.len() == h * w` and every value finite and `>= 0`.
    pub fn new(h: usize, w: usize, data: Vec<f64>) -> Result<Field, FieldError> {
        if h == 0 || w == 0 {
            return Err(FieldError::EmptyShape { h, w });
        }
        if h.checked_mul(w) != Some(data.len()) {
            return Err(FieldError::WrongLength { h, w, len: data.len() });
        }
        for (i, &value) in data.iter().enumerate() {
            let (row, col) = (i / w + 1, i % w + 1);
            if !value.is_finite() {
                return Err(FieldError::NonFinite { row, col, value });
            }
            if value < 0.0 {
                return Err(FieldError::Negative { row, col, value });
            }
        }
        Ok(Field { h, w, data })
    }

    /// An all-zero field. Panics if `h` or `w` is 0 (a programming error, not input).
    pub fn zeros(h: usize, w: usize) -> Field {
        assert!(h > 0 && w > 0, "Field::zeros({h}, {w}): empty shape");
        Field { h, w, data: vec![0.0; h * w] }
    }

    /// Builds from values a generator computed, clamping tiny negative round-off to 0.
    /// Non-finite values would be a generator bug, hence the assert.
    pub(crate) fn from_generated(h: usize, w: usize, mut data: Vec<f64>) -> Field {
        for v in &mut data {
            assert!(v.is_finite(), "generator produced a non-finite value");
            *v = v.max(0.0);
        }
        Field::new(h, w, data).expect("generated field has the right shape")
    }

    pub fn h(&self) -> usize {
        self.h
    }

    pub fn w(&self) -> usize {
        self.w
    }

    pub fn grid(&self) -> Grid {
        Grid::new(self.h, self.w)
    }

    pub fn data(&self) -> &[f64] {
        &self.data
    }

    /// The value at `cell`. Panics if the cell is outside the field.
    pub fn get(&self, cell: Cell) -> f64 {
        let (r, c) = (usize::from(cell.row), usize::from(cell.col));
        assert!(r < self.h && c < self.w, "cell {cell} outside a {}x{} field", self.h, self.w);
        self.data[r * self.w + c]
    }

    /// The largest value (0 for an all-zero field).
    pub fn max(&self) -> f64 {
        self.data.iter().copied().fold(0.0, f64::max)
    }

    pub fn sum(&self) -> f64 {
        self.data.iter().sum()
    }

    /// Scaled so the largest value is 1 (an all-zero field stays zero).
    pub fn normalized(&self) -> Field {
        let max = self.max();
        if max <= 0.0 {
            return self.clone();
        }
        let data = self.data.iter().map(|v| v / max).collect();
        Field { h: self.h, w: self.w, data }
    }

    /// Resample to `h` x `w` by exact area averaging: each target cell is the area-weighted mean
    /// of the source cells it overlaps. Works for up- and down-sampling and non-integer ratios,
    /// and preserves the mean value. Panics if `h` or `w` is 0.
    pub fn resample(&self, h: usize, w: usize) -> Field {
        assert!(h > 0 && w > 0, "Field::resample to {h}x{w}: empty shape");
        let rows = axis_weights(self.h, h);
        let cols = axis_weights(self.w, w);
        // Separable: first average along columns into a (self.h x w) buffer, then along rows.
        let mut tmp = vec![0.0; self.h * w];
        for r in 0..self.h {
            let src = &self.data[r * self.w..(r + 1) * self.w];
            for (c, weights) in cols.iter().enumerate() {
                tmp[r * w + c] = weights.iter().map(|&(i, wt)| wt * src[i]).sum();
            }
        }
        let mut data = vec![0.0; h * w];
        for (r, weights) in rows.iter().enumerate() {
            for &(i, wt) in weights {
                for c in 0..w {
                    data[r * w + c] += wt * tmp[i * w + c];
                }
            }
        }
        Field::from_generated(h, w, data)
    }
}

/// For each of `dst` target intervals along an axis of `src` source cells, the source cells it
/// overlaps and their weights (overlap / target length, summing to 1).
///
/// Lengths are measured in units of 1/(src*dst) of the axis, so source cell i spans
/// [i*dst, (i+1)*dst) and target cell j spans [j*src, (j+1)*src): all boundaries are integers
/// and the overlaps are exact, with no floating-point drift at shared edges.
fn axis_weights(src: usize, dst: usize) -> Vec<Vec<(usize, f64)>> {
    (0..dst)
        .map(|j| {
            let (lo, hi) = (j * src, (j + 1) * src);
            let first = lo / dst;
            let last = (hi - 1) / dst;
            (first..=last)
                .filter_map(|i| {
                    let overlap = hi.min((i + 1) * dst).saturating_sub(lo.max(i * dst));
                    (overlap > 0).then(|| (i, overlap as f64 / src as f64))
                })
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    #[test]
    fn field_new_rejects_bad_input() {
        assert!(matches!(Field::new(0, 3, vec![]), Err(FieldError::EmptyShape { .. })));
        assert!(matches!(Field::new(2, 2, vec![1.0; 3]), Err(FieldError::WrongLength { h: 2, w: 2, len: 3 })));
        let e = Field::new(2, 3, vec![0.0, 1.0, 2.0, 3.0, f64::NAN, 5.0]).unwrap_err();
        assert!(matches!(e, FieldError::NonFinite { row: 2, col: 2, .. }));
        assert_eq!(e.to_string(), "NaN at row 2, column 2 (field values must be finite)");
        let e = Field::new(2, 2, vec![0.0, -2.5, 1.0, 1.0]).unwrap_err();
        assert_eq!(e.to_string(), "negative value -2.5 at row 1, column 2");
        assert!(Field::new(1, 1, vec![f64::INFINITY]).is_err());
        let f = Field::new(2, 2, vec![0.0, 1.0, 2.0, 4.0]).unwrap();
        assert_eq!(f.get(Cell::new(1, 0)), 2.0);
        assert_eq!((f.max(), f.sum()), (4.0, 7.0));
        assert_eq!(f.normalized().data(), &[0.0, 0.25, 0.5, 1.0]);
        assert_eq!(Field::zeros(2, 3).normalized(), Field::zeros(2, 3));
        assert_eq!(f.grid(), Grid::new(2, 2));
    }

    #[test]
    fn field_deserialize_validates() {
        let f = Field::new(1, 2, vec![0.5, 1.0]).unwrap();
        let json = serde_json::to_string(&f).unwrap();
        assert_eq!(serde_json::from_str::<Field>(&json).unwrap(), f);
        let bad = r#"{"h":1,"w":2,"data":[0.5,-1.0]}"#;
        let err = serde_json::from_str::<Field>(bad).unwrap_err().to_string();
        assert!(err.contains("negative value -1"), "{err}");
        assert!(serde_json::from_str::<Field>(r#"{"h":2,"w":2,"data":[1.0]}"#).is_err());
    }

    #[test]
    fn field_resample_4x4_to_2x2_is_block_means() {
        let data: Vec<f64> = (0..16).map(f64::from).collect();
        let f = Field::new(4, 4, data).unwrap().resample(2, 2);
        // Blocks: {0,1,4,5}, {2,3,6,7}, {8,9,12,13}, {10,11,14,15}.
        assert!(close(f.data(), &[2.5, 4.5, 10.5, 12.5]), "{:?}", f.data());
    }

    #[test]
    fn field_resample_3x3_to_2x2_non_integer_ratio() {
        let data = vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
        let src = Field::new(3, 3, data).unwrap();
        let f = src.resample(2, 2);
        assert!((f.sum() / 4.0 - src.sum() / 9.0).abs() < 1e-12);
        // Top-left target covers source rows/cols [0, 1.5): weights 2/3 and 1/3 on each axis.
        let tl = (4.0 * 1.0 + 2.0 * 2.0 + 2.0 * 4.0 + 1.0 * 5.0) / 9.0;
        assert!((f.data()[0] - tl).abs() < 1e-12, "{:?}", f.data());
        // A constant field stays constant.
        let c = Field::new(3, 5, vec![0.7; 15]).unwrap().resample(4, 2);
        assert!(c.data().iter().all(|v| (v - 0.7).abs() < 1e-12));
    }

    #[test]
    fn field_upsample_2x2_to_4x4_replicates() {
        let f = Field::new(2, 2, vec![1.0, 2.0, 3.0, 4.0]).unwrap().resample(4, 4);
        let want = [1., 1., 2., 2., 1., 1., 2., 2., 3., 3., 4., 4., 3., 3., 4., 4.];
        assert!(close(f.data(), &want), "{:?}", f.data());
        // Identity resample is exact.
        let g = Field::new(2, 3, vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6]).unwrap();
        assert_eq!(g.resample(2, 3), g);
    }
}
