//! Loading reward fields from files: .csv, .npy and .png, chosen by extension.
//!
//! Loaders never panic on file content; every problem becomes a `FieldError` naming the file.
//! Values are returned as stored (metres, grey levels, ...): callers normalize, usually through
//! `load_resampled`.

use std::path::{Path, PathBuf};

use super::{Field, FieldError};

/// Loads a field by extension (case-insensitive): `.csv`, `.npy` or `.png`. Not normalized.
///
/// * CSV: comma-separated numbers, one grid row per line, optional spaces around values, blank
///   lines allowed only at the end.
/// * NPY: versions 1.0-3.0, dtype `<f8`, `<f4` or `|u1` (grey levels), C or Fortran order,
///   shape (H, W).
/// * PNG: 8- or 16-bit grey, grey+alpha, RGB, RGBA or palette; colour becomes the mean of R, G
///   and B, alpha is ignored. Values are raw levels (0-255 or 0-65535).
pub fn load_path(path: &Path) -> Result<Field, FieldError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let parse: fn(&[u8]) -> Result<Field, Problem> = match ext.as_deref() {
        Some("csv") => parse_csv,
        Some("npy") => parse_npy,
        Some("png") => parse_png,
        _ => {
            return Err(FieldError::UnknownExtension {
                path: path.to_path_buf(),
            });
        }
    };
    let bytes = std::fs::read(path).map_err(|error| FieldError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    if bytes.is_empty() {
        return Err(FieldError::EmptyFile {
            path: path.to_path_buf(),
        });
    }
    parse(&bytes).map_err(|p| p.at(path.to_path_buf()))
}

/// Loads a field, resamples it to `h` x `w` by area averaging and normalizes it to max 1.
pub fn load_resampled(path: &Path, h: usize, w: usize) -> Result<Field, FieldError> {
    if h == 0 || w == 0 {
        return Err(FieldError::EmptyShape { h, w });
    }
    Ok(load_path(path)?.resample(h, w).normalized())
}

/// A parse failure before the path is known; `at` attaches it.
enum Problem {
    Empty,
    Format(String),
    Value(FieldError),
}

impl Problem {
    fn at(self, path: PathBuf) -> FieldError {
        match self {
            Problem::Empty => FieldError::EmptyFile { path },
            Problem::Format(problem) => FieldError::Format { path, problem },
            Problem::Value(inner) => FieldError::InFile {
                path,
                inner: Box::new(inner),
            },
        }
    }
}

fn format<T>(problem: impl Into<String>) -> Result<T, Problem> {
    Err(Problem::Format(problem.into()))
}

fn build(h: usize, w: usize, data: Vec<f64>) -> Result<Field, Problem> {
    Field::new(h, w, data).map_err(Problem::Value)
}

fn parse_csv(bytes: &[u8]) -> Result<Field, Problem> {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return format("not UTF-8 text (expected comma-separated numbers)");
    };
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
            return format(format!(
                "blank line {n} inside the CSV (only trailing blank lines are allowed)"
            ));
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
                    return format(format!(
                        "'{cell}' at line {n}, column {} is not a number",
                        j + 1
                    ));
                }
            };
            data.push(value);
            count += 1;
        }
        if i == 0 {
            width = count;
        } else if count != width {
            return format(format!(
                "ragged CSV: line {n} has {count} values, line 1 has {width}"
            ));
        }
    }
    build(lines.len(), width, data)
}

/// The element types accepted in a .npy file.
#[derive(Clone, Copy)]
enum Dtype {
    F8,
    F4,
    U1,
}

fn parse_npy(bytes: &[u8]) -> Result<Field, Problem> {
    const MAGIC: &[u8] = b"\x93NUMPY";
    if !bytes.starts_with(MAGIC) {
        return format("not a .npy file (missing the \\x93NUMPY magic)");
    }
    let (Some(&major), Some(&minor)) = (bytes.get(6), bytes.get(7)) else {
        return format("truncated .npy header");
    };
    let (len_bytes, start) = match major {
        1 => (2, 10),
        2 | 3 => (4, 12),
        _ => return format(format!("unsupported .npy version {major}.{minor}")),
    };
    let Some(raw_len) = bytes.get(8..8 + len_bytes) else {
        return format("truncated .npy header");
    };
    let header_len = raw_len
        .iter()
        .rev()
        .fold(0usize, |acc, &b| acc << 8 | usize::from(b));
    let Some(header) = bytes.get(start..start + header_len) else {
        return format(format!(
            ".npy header says {header_len} bytes but the file has only {} after the preamble",
            bytes.len().saturating_sub(start)
        ));
    };
    // Only ASCII matters for the keys we read; v1/v2 headers are latin-1, v3 UTF-8.
    let header = String::from_utf8_lossy(header);
    let dict =
        parse_header(&header).map_err(|e| Problem::Format(format!("bad .npy header: {e}")))?;

    let dtype = match dict.descr.as_str() {
        "<f8" => Dtype::F8,
        "<f4" => Dtype::F4,
        "|u1" | "<u1" | "u1" => Dtype::U1,
        other => {
            return format(format!(
                "unsupported .npy dtype '{other}' (need '<f8' or '<f4', or '|u1' grey levels)"
            ));
        }
    };
    let shape_text = python_tuple(&dict.shape);
    let &[h, w] = dict.shape.as_slice() else {
        return format(format!("expected a 2-D array, got shape {shape_text}"));
    };
    let size = match dtype {
        Dtype::F8 => 8,
        Dtype::F4 => 4,
        Dtype::U1 => 1,
    };
    let Some(need) = h.checked_mul(w).and_then(|n| n.checked_mul(size)) else {
        return format(format!("shape {shape_text} is too large"));
    };
    let body = &bytes[start + header_len..];
    if body.len() != need {
        let what = if body.len() < need {
            "truncated data"
        } else {
            "trailing bytes after the data"
        };
        return format(format!(
            "{what}: shape {shape_text} of '{}' needs {need} bytes, found {}",
            dict.descr,
            body.len()
        ));
    }
    let values: Vec<f64> = match dtype {
        Dtype::F8 => body
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8-byte chunk")))
            .collect(),
        Dtype::F4 => body
            .chunks_exact(4)
            .map(|c| f64::from(f32::from_le_bytes(c.try_into().expect("4-byte chunk"))))
            .collect(),
        Dtype::U1 => body.iter().map(|&b| f64::from(b)).collect(),
    };
    let data = if dict.fortran_order {
        // Column-major on disk: element (r, c) is at c * h + r.
        (0..h * w).map(|i| values[(i % w) * h + i / w]).collect()
    } else {
        values
    };
    build(h, w, data)
}

/// The three keys of a .npy header dict.
struct NpyHeader {
    descr: String,
    fortran_order: bool,
    shape: Vec<usize>,
}

/// Parses the Python dict literal of a .npy header, e.g.
/// `{'descr': '<f8', 'fortran_order': False, 'shape': (50, 50), }`.
fn parse_header(text: &str) -> Result<NpyHeader, String> {
    let mut p = Lexer {
        s: text.trim_end().as_bytes(),
        i: 0,
    };
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    p.expect(b'{')?;
    while !p.eat(b'}') {
        let key = p.string()?;
        p.expect(b':')?;
        match key.as_str() {
            "descr" => descr = Some(p.string()?),
            "fortran_order" => fortran = Some(p.boolean()?),
            "shape" => shape = Some(p.tuple()?),
            other => return Err(format!("unexpected key '{other}'")),
        }
        if !p.eat(b',') {
            p.expect(b'}')?;
            break;
        }
    }
    Ok(NpyHeader {
        descr: descr.ok_or("no 'descr'")?,
        fortran_order: fortran.ok_or("no 'fortran_order'")?,
        shape: shape.ok_or("no 'shape'")?,
    })
}

/// A minimal tokenizer for the Python literals that appear in .npy headers.
struct Lexer<'a> {
    s: &'a [u8],
    i: usize,
}

impl Lexer<'_> {
    fn skip_space(&mut self) {
        while self.s.get(self.i).is_some_and(|b| b.is_ascii_whitespace()) {
            self.i += 1;
        }
    }

    fn eat(&mut self, b: u8) -> bool {
        self.skip_space();
        let hit = self.s.get(self.i) == Some(&b);
        self.i += usize::from(hit);
        hit
    }

    fn expect(&mut self, b: u8) -> Result<(), String> {
        if self.eat(b) {
            Ok(())
        } else {
            Err(format!("expected '{}' at byte {}", b as char, self.i))
        }
    }

    fn string(&mut self) -> Result<String, String> {
        self.skip_space();
        let quote = match self.s.get(self.i) {
            Some(&q @ (b'\'' | b'"')) => q,
            _ => return Err(format!("expected a string at byte {}", self.i)),
        };
        let start = self.i + 1;
        let len = self.s[start..]
            .iter()
            .position(|&b| b == quote)
            .ok_or("unterminated string")?;
        self.i = start + len + 1;
        Ok(String::from_utf8_lossy(&self.s[start..start + len]).into_owned())
    }

    fn boolean(&mut self) -> Result<bool, String> {
        self.skip_space();
        for (word, value) in [("True", true), ("False", false)] {
            if self.s[self.i..].starts_with(word.as_bytes()) {
                self.i += word.len();
                return Ok(value);
            }
        }
        Err(format!("expected True or False at byte {}", self.i))
    }

    fn tuple(&mut self) -> Result<Vec<usize>, String> {
        self.expect(b'(')?;
        let mut dims = Vec::new();
        while !self.eat(b')') {
            self.skip_space();
            let start = self.i;
            while self.s.get(self.i).is_some_and(u8::is_ascii_digit) {
                self.i += 1;
            }
            let digits = std::str::from_utf8(&self.s[start..self.i]).unwrap_or("");
            dims.push(
                digits
                    .parse()
                    .map_err(|_| format!("expected a dimension at byte {start}"))?,
            );
            if !self.eat(b',') {
                self.expect(b')')?;
                break;
            }
        }
        Ok(dims)
    }
}

/// Formats a shape the way Python prints a tuple: `(5,)`, `(3, 4, 5)`.
fn python_tuple(dims: &[usize]) -> String {
    match dims {
        [d] => format!("({d},)"),
        _ => format!(
            "({})",
            dims.iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

fn parse_png(bytes: &[u8]) -> Result<Field, Problem> {
    use png::{BitDepth, ColorType, Transformations};
    let mut decoder = png::Decoder::new(bytes);
    // EXPAND turns palette images into RGB(A) and sub-byte grey into 8-bit.
    decoder.set_transformations(Transformations::EXPAND);
    let mut reader = decoder
        .read_info()
        .map_err(|e| Problem::Format(format!("not a valid PNG: {e}")))?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| Problem::Format(format!("bad PNG data: {e}")))?;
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
            return format(format!(
                "unsupported PNG bit depth {other:?} after expansion"
            ));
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
            data.push(if channels < 3 {
                sample(0)
            } else {
                (sample(0) + sample(1) + sample(2)) / 3.0
            });
        }
    }
    build(h, w, data)
}

#[cfg(test)]
#[path = "load_tests.rs"]
mod tests;
