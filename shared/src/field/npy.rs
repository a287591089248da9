//! Parsing NumPy .npy files (versions 1.0-3.0) into fields, header dict included.

use super::Field;
use super::load::{Problem, build, fits, format};

/// The element types accepted in a .npy file.
#[derive(Clone, Copy)]
enum Dtype {
    F8,
    F4,
    U1,
}

pub(super) fn parse_npy(bytes: &[u8], limit: u64) -> Result<Field, Problem> {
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
    let header_len = raw_len.iter().rev().fold(0usize, |acc, &b| acc << 8 | usize::from(b));
    let Some(header) = bytes.get(start..start + header_len) else {
        return format(format!(
            ".npy header says {header_len} bytes but the file has only {} after the preamble",
            bytes.len().saturating_sub(start)
        ));
    };
    // Only ASCII matters for the keys we read; v1/v2 headers are latin-1, v3 UTF-8.
    let header = String::from_utf8_lossy(header);
    let dict = parse_header(&header).map_err(|e| Problem::Format(format!("bad .npy header: {e}")))?;

    let dtype = match dict.descr.as_str() {
        "<f8" => Dtype::F8,
        "<f4" => Dtype::F4,
        "|u1" | "<u1" | "u1" => Dtype::U1,
        other => {
            return format(format!("unsupported .npy dtype '{other}' (need '<f8' or '<f4', or '|u1' grey levels)"));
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
    // The values and the field, one f64 each, on top of the file.
    let decoded = (h as u64).saturating_mul(w as u64).saturating_mul(16).saturating_add(bytes.len() as u64);
    fits(|| format!("a {h}x{w} array"), decoded, limit)?;
    let body = &bytes[start + header_len..];
    if body.len() != need {
        let what = if body.len() < need { "truncated data" } else { "trailing bytes after the data" };
        return format(format!(
            "{what}: shape {shape_text} of '{}' needs {need} bytes, found {}",
            dict.descr,
            body.len()
        ));
    }
    let values: Vec<f64> = match dtype {
        Dtype::F8 => body.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8-byte chunk"))).collect(),
        Dtype::F4 => {
            body.chunks_exact(4).map(|c| f64::from(f32::from_le_bytes(c.try_into().expect("4-byte chunk")))).collect()
        }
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
    let mut p = Lexer { s: text.trim_end().as_bytes(), i: 0 };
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
        if self.eat(b) { Ok(()) } else { Err(format!("expected '{}' at byte {}", b as char, self.i)) }
    }

    fn string(&mut self) -> Result<String, String> {
        self.skip_space();
        let quote = match self.s.get(self.i) {
            Some(&q @ (b'\'' | b'"')) => q,
            _ => return Err(format!("expected a string at byte {}", self.i)),
        };
        let start = self.i + 1;
        let len = self.s[start..].iter().position(|&b| b == quote).ok_or("unterminated string")?;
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
            dims.push(digits.parse().map_err(|_| format!("expected a dimension at byte {start}"))?);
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
        _ => format!("({})", dims.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")),
    }
}
