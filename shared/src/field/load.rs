//! Loading reward fields from files: .csv, .npy, .png and GeoTIFF (.tif, .tiff), by extension.
//!
//! Loaders never panic on file content; every problem becomes a `FieldError` naming the file.
//! Values are returned as stored (metres, grey levels, ...): callers normalize, usually through
//! `load_resampled`.

use std::path::{Path, PathBuf};

use super::geotiff::parse_tiff;
use super::npy::parse_npy;
use super::{Field, FieldError};
use crate::geo::GeoRef;

/// Loads a field by extension (case-insensitive): `.csv`, `.npy`, `.png`, `.tif` or `.tiff`.
/// Not normalized. The georeference of a GeoTIFF is dropped: see [`load_with_geo`].
///
/// * CSV: comma-separated numbers, one grid row per line, optional spaces around values, blank
///   lines allowed only at the end.
/// * NPY: versions 1.0-3.0, dtype `<f8`, `<f4` or `|u1` (grey levels), C or Fortran order,
///   shape (H, W).
/// * PNG: 8- or 16-bit grey, grey+alpha, RGB, RGBA or palette; colour becomes the mean of R, G
///   and B, alpha is ignored. Values are raw levels (0-255 or 0-65535).
/// * GeoTIFF: one band, see `geotiff.rs`; the GDAL nodata value (and NaN) marks nodata cells.
///
/// Refuses, before decoding, a file whose decoded size exceeds the default memory limit
/// ([`crate::limits::default_max_memory`]); [`load_path_within`] takes the limit.
pub fn load_path(path: &Path) -> Result<Field, FieldError> {
    load_with_geo(path).map(|(f, _)| f)
}

/// [`load_path`] with a memory limit in bytes (`--max-memory`): the file itself, the decoded
/// pixels or values and the field must fit, which is checked from the file size and the image
/// or array header before anything of that size is allocated.
pub fn load_path_within(path: &Path, max_memory: u64) -> Result<Field, FieldError> {
    load_with_geo_within(path, max_memory).map(|(f, _)| f)
}

/// A parser of a format without a georeference.
type PlainParser = fn(&[u8], u64) -> Result<Field, Problem>;

/// Loads a field and, for a georeferenced GeoTIFF, where its cells are.
pub fn load_with_geo(path: &Path) -> Result<(Field, Option<GeoRef>), FieldError> {
    load_with_geo_within(path, crate::limits::default_max_memory())
}

/// [`load_with_geo`] with a memory limit in bytes (see [`load_path_within`]).
pub fn load_with_geo_within(path: &Path, max_memory: u64) -> Result<(Field, Option<GeoRef>), FieldError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    // None: a GeoTIFF, the one format with a georeference.
    let plain: Option<PlainParser> = match ext.as_deref() {
        Some("csv") => Some(parse_csv),
        Some("npy") => Some(parse_npy),
        Some("png") => Some(parse_png),
        Some("tif" | "tiff") => None,
        _ => {
            return Err(FieldError::UnknownExtension { path: path.to_path_buf() });
        }
    };
    let io = |error| FieldError::Io { path: path.to_path_buf(), error };
    let size = std::fs::metadata(path).map_err(io)?.len();
    if size > max_memory {
        return Err(Problem::TooLarge { what: format!("the file itself ({size} bytes)"), need: size }
            .at(path.to_path_buf(), max_memory));
    }
    let bytes = std::fs::read(path).map_err(io)?;
    if bytes.is_empty() {
        return Err(FieldError::EmptyFile { path: path.to_path_buf() });
    }
    let parsed = match plain {
        Some(parse) => parse(&bytes, max_memory).map(|f| (f, None)),
        None => parse_tiff(&bytes, max_memory),
    };
    parsed.map_err(|p| p.at(path.to_path_buf(), max_memory))
}

/// Loads a field, resamples it to `h` x `w` by area averaging and normalizes it to max 1.
pub fn load_resampled(path: &Path, h: usize, w: usize) -> Result<Field, FieldError> {
    load_resampled_geo(path, h, w).map(|(f, _)| f)
}

/// [`load_resampled`] with a memory limit in bytes (see [`load_path_within`]).
pub fn load_resampled_within(path: &Path, h: usize, w: usize, max_memory: u64) -> Result<Field, FieldError> {
    load_resampled_geo_within(path, h, w, max_memory).map(|(f, _)| f)
}

/// `load_resampled`, keeping the georeference (adjusted to the new cells).
pub fn load_resampled_geo(path: &Path, h: usize, w: usize) -> Result<(Field, Option<GeoRef>), FieldError> {
    load_resampled_geo_within(path, h, w, crate::limits::default_max_memory())
}

/// [`load_resampled_geo`] with a memory limit in bytes (see [`load_path_within`]).
pub fn load_resampled_geo_within(
    path: &Path,
    h: usize,
    w: usize,
    max_memory: u64,
) -> Result<(Field, Option<GeoRef>), FieldError> {
    if h == 0 || w == 0 {
        return Err(FieldError::EmptyShape { h, w });
    }
    let (f, geo) = load_with_geo_within(path, max_memory)?;
    let geo = geo.map(|g| g.resampled((f.h(), f.w()), (h, w)));
    let f = f.resample(h, w);
    if f.nodata().is_some_and(|m| m.iter().all(|&b| b)) {
        return Err(FieldError::InFile { path: path.to_path_buf(), inner: Box::new(FieldError::AllNodata) });
    }
    Ok((f.normalized(), geo))
}

/// A parse failure before the path is known; `at` attaches it.
pub(super) enum Problem {
    Empty,
    Format(String),
    Value(FieldError),
    /// Decoding `what` would take `need` bytes, more than the limit.
    TooLarge {
        what: String,
        need: u64,
    },
}

impl Problem {
    fn at(self, path: PathBuf, limit: u64) -> FieldError {
        match self {
            Problem::Empty => FieldError::EmptyFile { path },
            Problem::Format(problem) => FieldError::Format { path, problem },
            Problem::Value(inner) => FieldError::InFile { path, inner: Box::new(inner) },
            Problem::TooLarge { what, need } => FieldError::TooLarge {
                path,
                what,
                need: crate::limits::human(need),
                limit: crate::limits::human(limit),
            },
        }
    }
}

/// Refuses decoding `what` into `need` bytes when that exceeds `limit`.
pub(super) fn fits(what: impl FnOnce() -> String, need: u64, limit: u64) -> Result<(), Problem> {
    if need > limit { Err(Problem::TooLarge { what: what(), need }) } else { Ok(()) }
}

pub(super) fn format<T>(problem: impl Into<String>) -> Result<T, Problem> {
    Err(Problem::Format(problem.into()))
}

pub(super) fn build(h: usize, w: usize, data: Vec<f64>) -> Result<Field, Problem> {
    Field::new(h, w, data).map_err(Problem::Value)
}

fn parse_csv(bytes: &[u8], limit: u64) -> Result<Field, Problem> {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return format("not UTF-8 text (expected comma-separated numbers)");
    };
    // Every value is 8 bytes once parsed and every line a 16-byte slice: count before parsing.
    let (commas, lines) =
        bytes.iter().fold((0u64, 1u64), |(c, l), &b| (c + u64::from(b == b','), l + u64::from(b == b'\n')));
    let need = (bytes.len() as u64).saturating_add((commas + lines).saturating_mul(8)).saturating_add(lines * 16);
    fits(|| format!("{} values on {lines} lines", commas + lines), need, limit)?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines: Vec<&str> = text.lines().collect();
    while lines.last().is_some_and(|l| l.trim().is_empty()) {
        lines.pop();
    }
    if lines.is_empty() {
        return Err(Problem::Empty);
    }
    let mut data = Vec::new();
    let mut width = 0;
    for (i, line) in lines.iter().enumerate() {
        let n = i + 1;
        if line.trim().is_empty() {
            return format(format!("blank line {n} inside the CSV (only trailing blank lines are allowed)"));
        }
        let mut count = 0;
        for (j, cell) in line.split(',').enumerate() {
            let cell = cell.trim();
            let value: f64 = match cell.parse() {
                Ok(v) => v,
                Err(_) if cell.is_empty() => {
                    return format(format!("empty value at line {n}, column {}", j + 1));
                }
                Err(_) => {
                    return format(format!("'{cell}' at line {n}, column {} is not a number", j + 1));
                }
            };
            data.push(value);
            count += 1;
        }
        if i == 0 {
            width = count;
        } else if count != width {
            return format(format!("ragged CSV: line {n} has {count} values, line 1 has {width}"));
        }
    }
    build(lines.len(), width, data)
}

fn parse_png(bytes: &[u8], limit: u64) -> Result<Field, Problem> {
    use png::{BitDepth, ColorType, Transformations};
    let mut decoder = png::Decoder::new(bytes);
    // EXPAND turns palette images into RGB(A) and sub-byte grey into 8-bit.
    decoder.set_transformations(Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(|e| Problem::Format(format!("not a valid PNG: {e}")))?;
    // The header declares the size: the pixel buffer and one f64 per pixel must fit the limit.
    let (pw, ph) = (u64::from(reader.info().width), u64::from(reader.info().height));
    let need = (reader.output_buffer_size() as u64).saturating_add(pw.saturating_mul(ph).saturating_mul(8));
    fits(|| format!("a {pw}x{ph} image"), need, limit)?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).map_err(|e| Problem::Format(format!("bad PNG data: {e}")))?;
    let channels = match info.color_type {
        ColorType::Grayscale => 1,
        ColorType::GrayscaleAlpha => 2,
        ColorType::Rgb => 3,
        ColorType::Rgba => 4,
        ColorType::Indexed => return format("palette PNG was not expanded"),
    };
    let sample_bytes = match info.bit_depth {
        BitDepth::Eight => 1,
        BitDepth::Sixteen => 2,
        other => {
            return format(format!("unsupported PNG bit depth {other:?} after expansion"));
        }
    };
    let (h, w) = (info.height as usize, info.width as usize);
    if info.line_size == 0 {
        return format("PNG has no pixels");
    }
    let pixel = channels * sample_bytes;
    let mut data = Vec::with_capacity(h * w);
    for row in buf.chunks(info.line_size).take(h) {
        if row.len() < w * pixel {
            return format("truncated PNG image data");
        }
        for px in row[..w * pixel].chunks_exact(pixel) {
            let sample = |k: usize| match sample_bytes {
                1 => f64::from(px[k]),
                _ => f64::from(u16::from_be_bytes([px[2 * k], px[2 * k + 1]])),
            };
            // Grey is the level itself; colour is the plain mean of R, G, B (alpha ignored).
            data.push(if channels < 3 { sample(0) } else { (sample(0) + sample(1) + sample(2)) / 3.0 });
        }
    }
    build(h, w, data)
}

#[cfg(test)]
#[path = "load_tests.rs"]
mod tests;
