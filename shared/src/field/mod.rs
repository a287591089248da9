//! Reward fields: the non-negative grid of values the robots sample, its errors and resampling.
//!
//! Generators live in `gen` (mixture of Gaussians, c-shape, a moving mixture), `diffusion`
//! (Gray-Scott reaction-diffusion) and `ridges` (curved ridges); file loaders (.csv, .npy, .png) in `load` and `npy`. Their
//! public items are re-exported here.

mod diffusion;
mod r#gen;
mod geotiff;
mod load;
mod npy;
mod ridges;

pub use diffusion::*;
pub use r#gen::*;
pub use load::*;
pub use ridges::*;

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::grid::{Cell, Grid};

/// A non-negative reward field, row-major, row 0 = north, with optional nodata cells.
///
/// Every value is finite and `>= 0`; `new` and deserialization both enforce it, so code that
/// holds a `Field` never has to re-check. Nodata cells (a raster's nodata value: land on a sea
/// map, outside the survey area) hold 0 and are walls no robot may enter (`docs/MODEL.md`,
/// "Walls"); `nodata` is empty when the field has none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "FieldParts")]
pub struct Field {
    h: usize,
    w: usize,
    data: Vec<f64>,
    #[serde(default)]
    nodata: Vec<bool>,
}

/// The unchecked wire form of a `Field`; deserialization goes through `Field::with_nodata`.
#[derive(Deserialize)]
struct FieldParts {
    h: usize,
    w: usize,
    data: Vec<f64>,
    #[serde(default)]
    nodata: Vec<bool>,
}

impl TryFrom<FieldParts> for Field {
    type Error = FieldError;
    fn try_from(p: FieldParts) -> Result<Self, FieldError> {
        if p.nodata.is_empty() { Field::new(p.h, p.w, p.data) } else { Field::with_nodata(p.h, p.w, p.data, p.nodata) }
    }
}

/// A file of the real data sets in `shared/data/` beside the repository (tests and examples read
/// them from there, never from a copy): the first ancestor of the repository root that has
/// `shared/data/README.md`, so it works in a clone, a worktree further down, and CI alike.
pub fn shared_data(name: &str) -> PathBuf {
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = repo
        .ancestors()
        .map(|a| a.join("../shared/data"))
        .find(|d| d.join("README.md").is_file())
        .unwrap_or_else(|| repo.join("../shared/data"));
    dir.join(name)
}

/// A target cell of an area-average resampling is nodata when less than this share of its area
/// is valid source data (`docs/MODEL.md`, "Walls").
pub const MIN_VALID_SHARE: f64 = 0.5;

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
    #[error("{}: unknown field file extension (expected .csv, .npy, .png or .tif)", path.display())]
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
    #[error("a {h}x{w} field needs {} nodata flags, got {len}", h * w)]
    WrongMaskLength { h: usize, w: usize, len: usize },
    #[error("every cell is nodata: no robot could move")]
    AllNodata,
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
        Ok(Field { h, w, data, nodata: Vec::new() })
    }

    /// A field with nodata cells (`nodata[k]` true). The values of nodata cells are ignored and
    /// stored as 0; every other value must be finite and `>= 0`. A mask with no nodata cell
    /// gives a plain field; one with only nodata cells is refused.
    pub fn with_nodata(h: usize, w: usize, mut data: Vec<f64>, nodata: Vec<bool>) -> Result<Field, FieldError> {
        if h.checked_mul(w) != Some(nodata.len()) {
            return Err(FieldError::WrongMaskLength { h, w, len: nodata.len() });
        }
        if h.checked_mul(w) == Some(data.len()) {
            for (v, &no) in data.iter_mut().zip(&nodata) {
                if no {
                    *v = 0.0;
                }
            }
        }
        let mut f = Field::new(h, w, data)?;
        if nodata.iter().all(|&b| b) {
            return Err(FieldError::AllNodata);
        }
        if nodata.iter().any(|&b| b) {
            f.nodata = nodata;
        }
        Ok(f)
    }

    /// Whether any cell is nodata.
    pub fn has_nodata(&self) -> bool {
        !self.nodata.is_empty()
    }

    /// The nodata flags, row-major (None when the field has no nodata cell).
    pub fn nodata(&self) -> Option<&[bool]> {
        (!self.nodata.is_empty()).then_some(&self.nodata[..])
    }

    /// Whether `cell` is nodata. Panics if the cell is outside the field.
    pub fn is_nodata(&self, cell: Cell) -> bool {
        let k = self.grid().index(cell);
        assert!(k < self.data.len(), "cell {cell} outside a {}x{} field", self.h, self.w);
        self.nodata.get(k).copied().unwrap_or(false)
    }

    /// This field with `other`'s nodata cells (same shape): a resampled prior keeps the truth's
    /// walls exactly. Values on the new nodata cells become 0.
    pub fn with_mask_of(mut self, other: &Field) -> Field {
        assert_eq!((self.h, self.w), (other.h, other.w), "with_mask_of: shapes differ");
        self.nodata = other.nodata.clone();
        for (v, &no) in self.data.iter_mut().zip(&self.nodata) {
            if no {
                *v = 0.0;
            }
        }
        self
    }

    /// An all-zero field. Panics if `h` or `w` is 0 (a programming error, not input).
    pub fn zeros(h: usize, w: usize) -> Field {
        assert!(h > 0 && w > 0, "Field::zeros({h}, {w}): empty shape");
        Field { h, w, data: vec![0.0; h * w], nodata: Vec::new() }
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
        Field { h: self.h, w: self.w, data, nodata: self.nodata.clone() }
    }

    /// Resample to `h` x `w` by exact area averaging: each target cell is the area-weighted mean
    /// of the source cells it overlaps. Works for up- and down-sampling and non-integer ratios,
    /// and preserves the mean value. Panics if `h` or `w` is 0.
    ///
    /// Nodata cells are skipped: a target cell is the mean over the valid part of its area, and
    /// is itself nodata when less than [`MIN_VALID_SHARE`] of its area is valid.
    pub fn resample(&self, h: usize, w: usize) -> Field {
        assert!(h > 0 && w > 0, "Field::resample to {h}x{w}: empty shape");
        let sum = resample_values(self.h, self.w, &self.data, h, w);
        if self.nodata.is_empty() {
            return Field::from_generated(h, w, sum);
        }
        let valid: Vec<f64> = self.nodata.iter().map(|&no| if no { 0.0 } else { 1.0 }).collect();
        let share = resample_values(self.h, self.w, &valid, h, w);
        let nodata: Vec<bool> = share.iter().map(|&s| s < MIN_VALID_SHARE).collect();
        let data = sum.iter().zip(&share).map(|(&v, &s)| if s >= MIN_VALID_SHARE { (v / s).max(0.0) } else { 0.0 });
        let mut f = Field::from_generated(h, w, data.collect());
        if nodata.iter().any(|&b| b) {
            f.nodata = nodata;
        }
        f
    }
}

/// Exact area averaging of a `sh x sw` grid of values to `h x w` (separable).
fn resample_values(sh: usize, sw: usize, src: &[f64], h: usize, w: usize) -> Vec<f64> {
    let rows = axis_weights(sh, h);
    let cols = axis_weights(sw, w);
    // Separable: first average along columns into a (sh x w) buffer, then along rows.
    let mut tmp = vec![0.0; sh * w];
    for r in 0..sh {
        let src = &src[r * sw..(r + 1) * sw];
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
    data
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
    fn nodata_cells_are_zero_kept_by_normalising_and_serialised() {
        let f = Field::with_nodata(1, 3, vec![-32768.0, 2.0, f64::NAN], vec![true, false, true]).unwrap();
        assert_eq!(f.data(), &[0.0, 2.0, 0.0]);
        assert!(f.is_nodata(Cell::new(0, 0)) && !f.is_nodata(Cell::new(0, 1)));
        assert_eq!(f.normalized().nodata(), Some(&[true, false, true][..]));
        let json = serde_json::to_string(&f).unwrap();
        assert_eq!(serde_json::from_str::<Field>(&json).unwrap(), f);
        assert!(matches!(Field::with_nodata(1, 2, vec![1.0; 2], vec![true]), Err(FieldError::WrongMaskLength { .. })));
        assert!(matches!(Field::with_nodata(1, 2, vec![1.0; 2], vec![true; 2]), Err(FieldError::AllNodata)));
        // A mask without nodata gives a plain field; a negative valid value is still refused.
        assert!(!Field::with_nodata(1, 2, vec![1.0; 2], vec![false; 2]).unwrap().has_nodata());
        assert!(Field::with_nodata(1, 2, vec![-1.0, 1.0], vec![false, true]).is_err());
        let g = Field::new(1, 3, vec![1.0; 3]).unwrap().with_mask_of(&f);
        assert_eq!((g.data(), g.nodata()), (&[0.0, 1.0, 0.0][..], f.nodata()));
    }

    #[test]
    fn resampling_skips_nodata() {
        // Rows [x 1 x x] and [2 3 x 5] to 1x2: the left block is 3/4 valid (mean of 1, 2, 3),
        // the right one 1/4 valid, so nodata.
        let nodata = vec![true, false, true, true, false, false, true, false];
        let f = Field::with_nodata(2, 4, vec![9.0, 1.0, 9.0, 9.0, 2.0, 3.0, 9.0, 5.0], nodata).unwrap();
        let r = f.resample(1, 2);
        assert!(close(r.data(), &[2.0, 0.0]), "{:?}", r.data());
        assert_eq!(r.nodata(), Some(&[false, true][..]));
        // Exactly half valid stays passable; upsampling replicates the mask.
        let half = Field::with_nodata(1, 2, vec![4.0, 0.0], vec![false, true]).unwrap().resample(1, 1);
        assert!(!half.has_nodata() && close(half.data(), &[4.0]));
        let up = Field::with_nodata(1, 2, vec![4.0, 0.0], vec![false, true]).unwrap().resample(2, 4);
        assert_eq!(up.nodata(), Some(&[false, false, true, true, false, false, true, true][..]));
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
