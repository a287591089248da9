//! GeoTIFF fields: one band of integer or float samples, in strips or tiles, uncompressed, LZW,
//! Deflate or PackBits (decoded by the pure-Rust `tiff` crate), with GDAL's nodata tag and the
//! GeoTIFF georeference.
//!
//! Georeference: ModelPixelScale + ModelTiepoint (one tiepoint) or ModelTransformation, pixel-is-
//! area or pixel-is-point (GTRasterTypeGeoKey); the CRS from the GeoKey directory: model type
//! (projected or geographic), its EPSG code, and its citation (the only name of a user-defined
//! CRS). A south-up raster is flipped so row 0 is north. Every problem is a message naming it;
//! nothing in a file can panic the loader or make it allocate more than [`MAX_CELLS`] cells.

use std::io::Cursor;

use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::tags::Tag;

use super::Field;
use super::load::{Problem, fits, format};
use crate::geo::{Crs, CrsKind, GeoRef};

/// The largest raster accepted, in cells (a 5792 x 5792 square; 256 MiB as f64 values).
pub const MAX_CELLS: u64 = 1 << 25;

type Tiff<'a> = Decoder<Cursor<&'a [u8]>>;

/// Reads a GeoTIFF's first image: the field (nodata cells marked) and its georeference, if any.
pub(super) fn parse_tiff(bytes: &[u8], limit: u64) -> Result<(Field, Option<GeoRef>), Problem> {
    let mut limits = Limits::default();
    limits.decoding_buffer_size = (MAX_CELLS * 8) as usize;
    let mut d = Decoder::new(Cursor::new(bytes))
        .map_err(|e| Problem::Format(format!("not a valid TIFF: {e}")))?
        .with_limits(limits);
    let (w, h) = d.dimensions().map_err(|e| Problem::Format(format!("bad TIFF header: {e}")))?;
    let cells = u64::from(w) * u64::from(h);
    if cells == 0 {
        return format(format!("the image is {w}x{h}: a field needs at least one cell"));
    }
    if cells > MAX_CELLS {
        return format(format!(
            "the image declares {w}x{h} = {cells} cells, more than the limit of {MAX_CELLS} (256 MiB of values); \
             crop or downsample it first"
        ));
    }
    // The decoded samples (up to 8 bytes each), the f64 values and the nodata mask.
    fits(|| format!("a {w}x{h} raster"), cells.saturating_mul(8 + 8 + 1), limit)?;
    check_layout(&mut d)?;
    let mut data = samples(d.read_image().map_err(|e| Problem::Format(format!("cannot decode the image data: {e}")))?);
    if data.len() as u64 != cells {
        return format(format!("decoded {} samples for a {w}x{h} image", data.len()));
    }
    let nodata_value = nodata_tag(&mut d)?;
    let mut geo = georeference(&mut d)?;
    let (h, w) = (h as usize, w as usize);
    if let Some(g) = geo.as_mut().filter(|g| g.transform[5] > 0.0 && g.transform[2] == 0.0) {
        // South-up: flip the rows so row 0 is north, and the transform with them.
        let rows: Vec<Vec<f64>> = data.chunks(w).rev().map(<[f64]>::to_vec).collect();
        data = rows.concat();
        g.transform[3] += h as f64 * g.transform[5];
        g.transform[5] = -g.transform[5];
    }
    // NaN samples are nodata whatever the tag says (GDAL's convention for float rasters).
    let nodata: Vec<bool> = data.iter().map(|&v| v.is_nan() || Some(v) == nodata_value).collect();
    let field = if nodata.iter().any(|&b| b) { Field::with_nodata(h, w, data, nodata) } else { Field::new(h, w, data) };
    Ok((field.map_err(Problem::Value)?, geo))
}

/// Refuses what the decoder would misread or we cannot use: several bands, unsupported
/// compression, sample formats other than integers and floats, another orientation.
fn check_layout(d: &mut Tiff) -> Result<(), Problem> {
    let tag = |d: &mut Tiff, t: Tag, default: u16| -> Result<u16, Problem> {
        d.find_tag_unsigned::<u16>(t)
            .map_err(|e| Problem::Format(format!("bad {t:?} tag: {e}")))
            .map(|v| v.unwrap_or(default))
    };
    let bands = tag(d, Tag::SamplesPerPixel, 1)?;
    if bands != 1 {
        return format(format!("the image has {bands} samples per pixel (bands); a field needs exactly one"));
    }
    let compression = tag(d, Tag::Compression, 1)?;
    let name = match compression {
        1 | 5 | 8 | 32946 | 32773 => None,
        2 => Some("CCITT RLE"),
        3 | 4 => Some("CCITT fax"),
        6 | 7 => Some("JPEG"),
        34712 => Some("JPEG 2000"),
        50000 => Some("ZSTD"),
        34925 => Some("LZMA"),
        _ => Some("unknown"),
    };
    if let Some(name) = name {
        return format(format!(
            "compression {compression} ({name}) is not supported: use none, LZW, Deflate or PackBits"
        ));
    }
    let bits = d
        .find_tag_unsigned_vec::<u16>(Tag::BitsPerSample)
        .map_err(|e| Problem::Format(format!("bad BitsPerSample tag: {e}")))?
        .and_then(|v| v.first().copied())
        .unwrap_or(1);
    let sample_format = tag(d, Tag::SampleFormat, 1)?;
    let ok = match sample_format {
        1 | 2 => matches!(bits, 8 | 16 | 32 | 64),
        3 => matches!(bits, 16 | 32 | 64),
        _ => false,
    };
    if !ok {
        let kind = match sample_format {
            1 => "unsigned integer",
            2 => "signed integer",
            3 => "float",
            4 => "undefined",
            5 | 6 => "complex",
            _ => "unknown",
        };
        return format(format!(
            "{bits}-bit {kind} samples (SampleFormat {sample_format}) are not supported: \
             use 8- to 64-bit integers or 16- to 64-bit floats"
        ));
    }
    let orientation = tag(d, Tag::Orientation, 1)?;
    if orientation != 1 {
        return format(format!("orientation {orientation} is not supported (only 1, row 0 at the top)"));
    }
    Ok(())
}

fn samples(r: DecodingResult) -> Vec<f64> {
    fn all<T: Copy>(v: Vec<T>, f: impl Fn(T) -> f64) -> Vec<f64> {
        v.into_iter().map(f).collect()
    }
    match r {
        DecodingResult::U8(v) => all(v, f64::from),
        DecodingResult::U16(v) => all(v, f64::from),
        DecodingResult::U32(v) => all(v, f64::from),
        DecodingResult::U64(v) => all(v, |x| x as f64),
        DecodingResult::I8(v) => all(v, f64::from),
        DecodingResult::I16(v) => all(v, f64::from),
        DecodingResult::I32(v) => all(v, f64::from),
        DecodingResult::I64(v) => all(v, |x| x as f64),
        DecodingResult::F16(v) => all(v, f64::from),
        DecodingResult::F32(v) => all(v, f64::from),
        DecodingResult::F64(v) => v,
    }
}

/// GDAL's nodata tag (42113): the value as ASCII text.
fn nodata_tag(d: &mut Tiff) -> Result<Option<f64>, Problem> {
    let Some(value) = d.find_tag(Tag::GdalNodata).map_err(|e| Problem::Format(format!("bad GDAL nodata tag: {e}")))?
    else {
        return Ok(None);
    };
    let text =
        value.into_string().map_err(|_| Problem::Format("the GDAL nodata tag (42113) is not ASCII text".into()))?;
    let text = text.trim_matches(|c: char| c == '\0' || c.is_whitespace());
    match text.to_ascii_lowercase().as_str() {
        "nan" | "-nan" => Ok(Some(f64::NAN)),
        t => t
            .parse::<f64>()
            .map(Some)
            .map_err(|_| Problem::Format(format!("the GDAL nodata tag '{text}' is not a number"))),
    }
}

fn doubles(d: &mut Tiff, tag: Tag) -> Result<Option<Vec<f64>>, Problem> {
    let Some(v) = d.find_tag(tag).map_err(|e| Problem::Format(format!("bad {tag:?}: {e}")))? else {
        return Ok(None);
    };
    let v = v.into_f64_vec().map_err(|_| Problem::Format(format!("{tag:?} is not a list of numbers")))?;
    if v.iter().any(|x| !x.is_finite()) {
        return format(format!("{tag:?} holds a value that is not finite"));
    }
    Ok(Some(v))
}

/// The affine transform and the CRS; None when the file has no georeference at all.
fn georeference(d: &mut Tiff) -> Result<Option<GeoRef>, Problem> {
    let scale = doubles(d, Tag::ModelPixelScaleTag)?;
    let tie = doubles(d, Tag::ModelTiepointTag)?;
    let matrix = doubles(d, Tag::ModelTransformationTag)?;
    let keys = geokeys(d)?;
    let mut transform = match (scale, tie, matrix) {
        (None, None, None) => {
            if keys.is_some() {
                return format(
                    "the GeoKey directory is there but no ModelPixelScale/ModelTiepoint or ModelTransformation",
                );
            }
            return Ok(None);
        }
        (_, _, Some(m)) => {
            if m.len() != 16 {
                return format(format!("ModelTransformation has {} values, expected 16", m.len()));
            }
            [m[3], m[0], m[1], m[7], m[4], m[5]]
        }
        (Some(s), Some(t), None) => {
            if s.len() < 2 || t.len() < 6 {
                return format("ModelPixelScale needs 3 values and ModelTiepoint 6");
            }
            if t.len() > 6 {
                return format(format!(
                    "{} tiepoints (a warped raster) are not supported: one tiepoint with ModelPixelScale",
                    t.len() / 6
                ));
            }
            let (sx, sy) = (s[0], s[1]);
            [t[3] - t[0] * sx, sx, 0.0, t[4] + t[1] * sy, 0.0, -sy]
        }
        (None, Some(_), None) => return format("ModelTiepoint without ModelPixelScale: the cell size is missing"),
        (Some(_), None, None) => return format("ModelPixelScale without ModelTiepoint: the position is missing"),
    };
    if (transform[1] * transform[5] - transform[2] * transform[4]).abs() < 1e-300 {
        return format("the georeference is degenerate (a cell has zero area)");
    }
    let Some(keys) = keys else {
        return format("a georeference but no GeoKey directory (34735): the CRS is unknown");
    };
    if keys.pixel_is_point {
        // The tiepoint names the first cell's centre: move the origin to its corner.
        transform[0] -= 0.5 * (transform[1] + transform[2]);
        transform[3] -= 0.5 * (transform[4] + transform[5]);
    }
    Ok(Some(GeoRef { transform, crs: keys.crs }))
}

struct GeoKeys {
    crs: Crs,
    pixel_is_point: bool,
}

/// The GeoKey directory (34735) with its ASCII parameters (34737).
fn geokeys(d: &mut Tiff) -> Result<Option<GeoKeys>, Problem> {
    let Some(dir) =
        d.find_tag(Tag::GeoKeyDirectoryTag).map_err(|e| Problem::Format(format!("bad GeoKey directory: {e}")))?
    else {
        return Ok(None);
    };
    let dir = dir.into_u16_vec().map_err(|_| Problem::Format("the GeoKey directory is not a list of shorts".into()))?;
    let ascii =
        match d.find_tag(Tag::GeoAsciiParamsTag).map_err(|e| Problem::Format(format!("bad GeoAsciiParams: {e}")))? {
            Some(v) => v.into_string().map_err(|_| Problem::Format("GeoAsciiParams is not ASCII text".into()))?,
            None => String::new(),
        };
    let count = usize::from(*dir.get(3).unwrap_or(&0));
    if dir.len() < 4 || dir.len() < 4 + 4 * count {
        return format(format!("the GeoKey directory is truncated ({} shorts for {count} keys)", dir.len()));
    }
    let mut short = std::collections::BTreeMap::new();
    let mut text = std::collections::BTreeMap::new();
    for k in dir[4..4 + 4 * count].chunks_exact(4) {
        let (id, loc, n, val) = (k[0], k[1], usize::from(k[2]), usize::from(k[3]));
        match loc {
            0 => {
                short.insert(id, k[3]);
            }
            34737 => {
                let s = ascii.get(val..val + n).ok_or_else(|| {
                    Problem::Format(format!("GeoKey {id} points outside GeoAsciiParams ({} bytes)", ascii.len()))
                })?;
                let s = s.trim_end_matches(['|', '\0']).trim();
                if !s.is_empty() {
                    text.insert(id, s.to_string());
                }
            }
            _ => {}
        }
    }
    let kind = match short.get(&1024) {
        Some(1) => CrsKind::Projected,
        Some(2) => CrsKind::Geographic,
        Some(3) => return format("a geocentric model (GTModelTypeGeoKey 3) is not supported"),
        Some(v) => return format(format!("unknown GTModelTypeGeoKey {v}")),
        None if short.contains_key(&3072) => CrsKind::Projected,
        None if short.contains_key(&2048) => CrsKind::Geographic,
        None => return format("the GeoKey directory has no model type (GTModelTypeGeoKey 1024)"),
    };
    // 32767 is "user-defined"; codes 1..32766 are EPSG's.
    let code = |id: u16| short.get(&id).copied().filter(|&c| (1..32767).contains(&c)).map(u32::from);
    let (epsg, citation) = match kind {
        CrsKind::Projected => (code(3072), text.get(&3073).or(text.get(&1026)).or(text.get(&2049))),
        _ => (code(2048), text.get(&2049).or(text.get(&1026))),
    };
    let citation = citation.cloned().or_else(|| user_defined(&short, kind));
    Ok(Some(GeoKeys { crs: Crs { kind, epsg, citation }, pixel_is_point: short.get(&1025) == Some(&2) }))
}

/// A name for a CRS with neither EPSG code nor citation: its projection method and datum keys.
fn user_defined(short: &std::collections::BTreeMap<u16, u16>, kind: CrsKind) -> Option<String> {
    let method = short.get(&3075).map(|&m| match m {
        1 => "Transverse Mercator".to_string(),
        7 => "Mercator".to_string(),
        8 => "Lambert Conformal Conic 2SP".to_string(),
        11 => "Albers Equal Area".to_string(),
        14 => "Stereographic".to_string(),
        16 => "Oblique Stereographic".to_string(),
        m => format!("ProjCoordTransGeoKey {m}"),
    });
    let datum = short.get(&2048).filter(|&&g| g != 32767).map(|g| format!("geographic CRS EPSG:{g}"));
    match (kind, method, datum) {
        (_, None, None) => None,
        (_, m, d) => Some(format!("user-defined: {}", [m, d].into_iter().flatten().collect::<Vec<_>>().join(", "))),
    }
}

#[cfg(test)]
#[path = "geotiff_tests.rs"]
mod tests;
