//! An RGB raster with the few drawing primitives the charts need, saved as PNG.
//!
//! Every primitive clips to the canvas and ignores non-finite coordinates, so odd data (NaN,
//! huge values, cells off the field) can never panic or index out of bounds.

use std::path::Path;

use super::font;

/// An RGB raster with simple drawing, saved as PNG.
#[derive(Debug, Clone)]
pub struct Canvas {
    width: u32,
    height: u32,
    data: Vec<u8>,
}

/// The clipped pixel range `[lo, hi)` covering the real interval `[a, b]` on an axis of `len`.
/// Clamping in f64 before the cast keeps huge or infinite extents from overflowing i32.
fn span(a: f64, b: f64, len: u32) -> (i32, i32) {
    let lo = a.floor().clamp(0.0, f64::from(len)) as i32;
    let hi = b.ceil().clamp(0.0, f64::from(len)) as i32;
    (lo, hi)
}

impl Canvas {
    pub fn new(width: u32, height: u32, background: [u8; 3]) -> Self {
        let n = width as usize * height as usize;
        let mut data = Vec::with_capacity(n * 3);
        for _ in 0..n {
            data.extend_from_slice(&background);
        }
        Self { width, height, data }
    }

    /// The pixels, row-major, 3 bytes (R, G, B) each.
    pub fn rgb(&self) -> &[u8] {
        &self.data
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    fn index(&self, x: i32, y: i32) -> Option<usize> {
        let inside = x >= 0 && y >= 0 && (x as u32) < self.width && (y as u32) < self.height;
        inside.then(|| (y as usize * self.width as usize + x as usize) * 3)
    }

    /// Sets one pixel; off-canvas pixels are silently dropped (that is the clipping).
    pub fn set(&mut self, x: i32, y: i32, c: [u8; 3]) {
        if let Some(i) = self.index(x, y) {
            self.data[i..i + 3].copy_from_slice(&c);
        }
    }

    /// The colour at (x, y); black outside the canvas (meant for tests, so it never panics).
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let (Ok(x), Ok(y)) = (i32::try_from(x), i32::try_from(y)) else {
            return [0, 0, 0];
        };
        self.index(x, y).map_or([0, 0, 0], |i| [self.data[i], self.data[i + 1], self.data[i + 2]])
    }

    /// Fills the half-open rectangle `[x0, x1) x [y0, y1)`; corners may be given in any order.
    pub fn fill_rect(&mut self, x0: i32, y0: i32, x1: i32, y1: i32, c: [u8; 3]) {
        let (xa, xb) = span(f64::from(x0.min(x1)), f64::from(x0.max(x1)), self.width);
        let (ya, yb) = span(f64::from(y0.min(y1)), f64::from(y0.max(y1)), self.height);
        for y in ya..yb {
            for x in xa..xb {
                self.set(x, y, c);
            }
        }
    }

    /// A 1-pixel rectangle outline around the same box `fill_rect` would fill.
    pub fn stroke_rect(&mut self, x0: i32, y0: i32, x1: i32, y1: i32, c: [u8; 3]) {
        let (xa, xb, ya, yb) = (x0.min(x1), x0.max(x1), y0.min(y1), y0.max(y1));
        self.fill_rect(xa, ya, xb, ya + 1, c);
        self.fill_rect(xa, yb - 1, xb, yb, c);
        self.fill_rect(xa, ya, xa + 1, yb, c);
        self.fill_rect(xb - 1, ya, xb, yb, c);
    }

    /// A segment with round caps: every pixel whose centre lies within `thickness / 2` of it.
    /// The distance test gives even joints on polylines without any join logic.
    pub fn line(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, thickness: f64, c: [u8; 3]) {
        if ![x0, y0, x1, y1, thickness].iter().all(|v| v.is_finite()) {
            return;
        }
        let r = thickness.max(1.0) / 2.0;
        let (xa, xb) = span(x0.min(x1) - r, x0.max(x1) + r, self.width);
        let (ya, yb) = span(y0.min(y1) - r, y0.max(y1) + r, self.height);
        let (dx, dy) = (x1 - x0, y1 - y0);
        let len2 = dx * dx + dy * dy;
        for y in ya..yb {
            for x in xa..xb {
                let (px, py) = (f64::from(x) + 0.5, f64::from(y) + 0.5);
                let t = if len2 > 0.0 { (((px - x0) * dx + (py - y0) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
                let (ex, ey) = (px - (x0 + t * dx), py - (y0 + t * dy));
                if ex * ex + ey * ey <= r * r {
                    self.set(x, y, c);
                }
            }
        }
    }

    /// A filled disc of radius `r`, with an optional outline ring about 1.5 px wide.
    pub fn circle(&mut self, cx: f64, cy: f64, r: f64, fill: [u8; 3], outline: Option<[u8; 3]>) {
        if ![cx, cy, r].iter().all(|v| v.is_finite()) || r <= 0.0 {
            return;
        }
        let (xa, xb) = span(cx - r, cx + r, self.width);
        let (ya, yb) = span(cy - r, cy + r, self.height);
        for y in ya..yb {
            for x in xa..xb {
                let (px, py) = (f64::from(x) + 0.5 - cx, f64::from(y) + 0.5 - cy);
                let d = (px * px + py * py).sqrt();
                if d <= r {
                    let ring = outline.filter(|_| d > r - 1.5);
                    self.set(x, y, ring.unwrap_or(fill));
                }
            }
        }
    }

    /// An equilateral triangle pointing up, centred (by centroid) on (cx, cy), with `size` the
    /// centroid-to-vertex distance, and an optional outline about 1.5 px wide.
    pub fn triangle(&mut self, cx: f64, cy: f64, size: f64, fill: [u8; 3], outline: Option<[u8; 3]>) {
        if ![cx, cy, size].iter().all(|v| v.is_finite()) || size <= 0.0 {
            return;
        }
        let half = size * 3f64.sqrt() / 2.0;
        let v = [(cx, cy - size), (cx + half, cy + size / 2.0), (cx - half, cy + size / 2.0)];
        let (xa, xb) = span(cx - half, cx + half, self.width);
        let (ya, yb) = span(cy - size, cy + size / 2.0, self.height);
        for y in ya..yb {
            for x in xa..xb {
                let (px, py) = (f64::from(x) + 0.5, f64::from(y) + 0.5);
                // Signed distance to each edge (positive inside for this clockwise-on-screen order).
                let mut inner = f64::INFINITY;
                for k in 0..3 {
                    let (ax, ay) = v[k];
                    let (bx, by) = v[(k + 1) % 3];
                    let (ex, ey) = (bx - ax, by - ay);
                    let d = (ex * (py - ay) - ey * (px - ax)) / (ex * ex + ey * ey).sqrt();
                    inner = inner.min(d);
                }
                if inner >= 0.0 {
                    let ring = outline.filter(|_| inner < 1.5);
                    self.set(x, y, ring.unwrap_or(fill));
                }
            }
        }
    }

    /// Calls `put(x, y)` for every lit font pixel of `s`, laid out left to right from (0, 0).
    fn glyph_pixels(s: &str, mut put: impl FnMut(i32, i32)) {
        for (i, ch) in s.chars().enumerate() {
            let g = font::glyph(ch);
            let left = i as i32 * font::ADVANCE;
            for (row, bits) in g.iter().enumerate() {
                for col in 0..font::GLYPH_W {
                    if bits & (1 << (font::GLYPH_W - 1 - col)) != 0 {
                        put(left + col, row as i32);
                    }
                }
            }
        }
    }

    /// Draws `s` with its top-left corner at (x, y), each font pixel a `scale` x `scale` square
    /// (a scale of 0 is treated as 1). Unknown characters are drawn as '?'.
    pub fn text(&mut self, x: i32, y: i32, s: &str, scale: u32, c: [u8; 3]) {
        let k = scale.clamp(1, 64) as i32;
        Self::glyph_pixels(s, |gx, gy| {
            let (px, py) = (x.saturating_add(gx * k), y.saturating_add(gy * k));
            self.fill_rect(px, py, px.saturating_add(k), py.saturating_add(k), c);
        });
    }

    /// The width in pixels `text` would use: glyphs plus the gaps between them (no trailing gap).
    pub fn text_width(s: &str, scale: u32) -> i32 {
        let k = scale.clamp(1, 64) as i32;
        let n = i32::try_from(s.chars().count()).unwrap_or(i32::MAX / (font::ADVANCE * 64));
        if n == 0 { 0 } else { (n * font::ADVANCE - 1) * k }
    }

    /// The height in pixels of one line of text.
    pub fn text_height(scale: u32) -> i32 {
        font::GLYPH_H * scale.clamp(1, 64) as i32
    }

    /// Writes the PNG to `path` atomically (`marlas_shared::write_atomic`), so a crash never
    /// leaves a truncated image where a reader expects a complete one.
    pub fn save_png(&self, path: &Path) -> std::io::Result<()> {
        marlas_shared::write_atomic(path, &self.png()?)
    }

    /// The picture as PNG bytes.
    pub fn png(&self) -> std::io::Result<Vec<u8>> {
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, self.width, self.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(std::io::Error::other)?;
        writer.write_image_data(&self.data).map_err(std::io::Error::other)?;
        writer.finish().map_err(std::io::Error::other)?;
        Ok(out)
    }
}
