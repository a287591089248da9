//! GeoTIFF loader tests: the two real files, files written with the `tiff` crate's encoder
//! (strips; none, LZW, Deflate; integer and float), hand-made tiled and bad files.

use std::io::Cursor;

use tiff::encoder::{Compression, DeflateLevel, TiffEncoder, colortype};
use tiff::tags::Tag;

use super::*;
use crate::field::shared_data;
use crate::field::{FieldError, load_path, load_resampled_geo, load_with_geo};

fn parse(bytes: &[u8]) -> Result<(Field, Option<GeoRef>), String> {
    parse_within(bytes, u64::MAX)
}

fn parse_within(bytes: &[u8], limit: u64) -> Result<(Field, Option<GeoRef>), String> {
    parse_tiff(bytes, limit).map_err(|p| match p {
        Problem::Format(s) => s,
        Problem::Value(e) => e.to_string(),
        Problem::Empty => "empty".into(),
        Problem::TooLarge { what, need } => format!("too large: {what} needs {need} bytes"),
    })
}

/// GeoTIFF tags of a geographic WGS 84 raster whose north-west corner is (5, 50), cells 0.1 deg.
fn geo_tags<W: std::io::Write + std::io::Seek>(
    e: &mut tiff::encoder::DirectoryEncoder<'_, W, tiff::encoder::TiffKindStandard>,
) {
    e.write_tag(Tag::ModelPixelScaleTag, &[0.1f64, 0.1, 0.0][..]).unwrap();
    e.write_tag(Tag::ModelTiepointTag, &[0.0f64, 0.0, 0.0, 5.0, 50.0, 0.0][..]).unwrap();
    // Version 1.1.0, 3 keys: model type 2 (geographic), raster type 1 (area), GCS 4326.
    let keys: [u16; 16] = [1, 1, 0, 3, 1024, 0, 1, 2, 1025, 0, 1, 1, 2048, 0, 1, 4326];
    e.write_tag(Tag::GeoKeyDirectoryTag, &keys[..]).unwrap();
}

fn encode_i16(compression: Compression, data: &[i16], w: u32, h: u32, nodata: Option<&str>) -> Vec<u8> {
    let mut buf = Cursor::new(Vec::new());
    let mut enc = TiffEncoder::new(&mut buf).unwrap().with_compression(compression);
    let mut img = enc.new_image::<colortype::GrayI16>(w, h).unwrap();
    img.rows_per_strip(2).unwrap();
    geo_tags(img.encoder());
    if let Some(n) = nodata {
        img.encoder().write_tag(Tag::GdalNodata, n).unwrap();
    }
    img.write_data(data).unwrap();
    buf.into_inner()
}

#[test]
fn strips_in_every_compression_give_the_same_field_and_nodata() {
    // 5 rows x 4 columns, -9999 = nodata.
    let data: Vec<i16> = (0..20).map(|k| if k % 7 == 3 { -9999 } else { k as i16 }).collect();
    let mut seen = Vec::new();
    for c in [
        Compression::Uncompressed,
        Compression::Lzw,
        Compression::Deflate(DeflateLevel::Balanced),
        Compression::Packbits,
    ] {
        let (f, geo) = parse(&encode_i16(c, &data, 4, 5, Some("-9999"))).unwrap();
        assert_eq!((f.h(), f.w()), (5, 4));
        let mask = f.nodata().expect("nodata cells");
        for (k, &m) in mask.iter().enumerate().take(20) {
            assert_eq!(m, k % 7 == 3, "cell {k}");
            assert_eq!(f.data()[k], if k % 7 == 3 { 0.0 } else { k as f64 });
        }
        let geo = geo.expect("georeferenced");
        assert_eq!(geo.transform, [5.0, 0.1, 0.0, 50.0, 0.0, -0.1]);
        assert_eq!(geo.crs.epsg, Some(4326));
        assert_eq!(geo.crs.kind, CrsKind::Geographic);
        seen.push(f);
    }
    assert!(seen.windows(2).all(|p| p[0] == p[1]));
}

/// `--max-memory` holds for rasters too: refused from the header, before the pixels are decoded.
#[test]
fn a_raster_over_the_memory_limit_is_refused_before_decoding() {
    let data: Vec<i16> = (0..20).collect();
    let file = encode_i16(Compression::Uncompressed, &data, 4, 5, None);
    // 20 cells x 17 bytes (samples, values, nodata mask) = 340 bytes.
    let e = parse_within(&file, 339).unwrap_err();
    assert!(e.contains("too large: a 4x5 raster needs 340 bytes"), "{e}");
    assert!(parse_within(&file, 340).is_ok());
}

#[test]
fn float_samples_with_nan_are_nodata_and_plain_tiffs_have_no_georeference() {
    let mut buf = Cursor::new(Vec::new());
    let data = [1.5f32, f32::NAN, 2.0, 0.25, 3.0, 4.0];
    TiffEncoder::new(&mut buf).unwrap().write_image::<colortype::Gray32Float>(3, 2, &data).unwrap();
    let (f, geo) = parse(buf.get_ref()).unwrap();
    assert!(geo.is_none());
    assert_eq!(f.nodata(), Some(&[false, true, false, false, false, false][..]));
    assert_eq!(f.data(), &[1.5, 0.0, 2.0, 0.25, 3.0, 4.0]);
    let mut buf = Cursor::new(Vec::new());
    TiffEncoder::new(&mut buf).unwrap().write_image::<colortype::Gray64Float>(2, 1, &[0.5f64, 7.0]).unwrap();
    assert_eq!(parse(buf.get_ref()).unwrap().0.data(), &[0.5, 7.0]);
    let mut buf = Cursor::new(Vec::new());
    TiffEncoder::new(&mut buf).unwrap().write_image::<colortype::Gray8>(2, 1, &[9u8, 200]).unwrap();
    let (f, _) = parse(buf.get_ref()).unwrap();
    assert!(!f.has_nodata() && f.data() == [9.0, 200.0]);
}

/// One IFD entry of a hand-made little-endian TIFF.
struct Entry {
    tag: u16,
    typ: u16,
    count: u32,
    bytes: Vec<u8>,
}

fn shorts(tag: u16, v: &[u16]) -> Entry {
    Entry { tag, typ: 3, count: v.len() as u32, bytes: v.iter().flat_map(|x| x.to_le_bytes()).collect() }
}

fn longs(tag: u16, v: &[u32]) -> Entry {
    Entry { tag, typ: 4, count: v.len() as u32, bytes: v.iter().flat_map(|x| x.to_le_bytes()).collect() }
}

fn doubles(tag: u16, v: &[f64]) -> Entry {
    Entry { tag, typ: 12, count: v.len() as u32, bytes: v.iter().flat_map(|x| x.to_le_bytes()).collect() }
}

/// A TIFF with `data` at offset 8 and one IFD of `entries` after it.
fn hand_tiff(data: &[u8], mut entries: Vec<Entry>) -> Vec<u8> {
    entries.sort_by_key(|e| e.tag);
    let mut out = b"II*\0".to_vec();
    let ifd = 8 + data.len() + data.len() % 2;
    out.extend_from_slice(&(ifd as u32).to_le_bytes());
    out.extend_from_slice(data);
    out.resize(ifd, 0);
    let mut extra_at = ifd + 2 + 12 * entries.len() + 4;
    let mut extra = Vec::new();
    out.extend_from_slice(&(entries.len() as u16).to_le_bytes());
    for e in &entries {
        out.extend_from_slice(&e.tag.to_le_bytes());
        out.extend_from_slice(&e.typ.to_le_bytes());
        out.extend_from_slice(&e.count.to_le_bytes());
        if e.bytes.len() <= 4 {
            let mut v = e.bytes.clone();
            v.resize(4, 0);
            out.extend_from_slice(&v);
        } else {
            out.extend_from_slice(&(extra_at as u32).to_le_bytes());
            extra.extend_from_slice(&e.bytes);
            extra_at += e.bytes.len();
        }
    }
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&extra);
    out
}

/// A w x h uncompressed 16-bit strip image (one strip) with the given extra entries.
fn strip_u16(w: u32, h: u32, extra: Vec<Entry>) -> Vec<u8> {
    let data: Vec<u8> = (0..w * h).flat_map(|k| (k as u16).to_le_bytes()).collect();
    let mut e = vec![
        longs(256, &[w]),
        longs(257, &[h]),
        shorts(258, &[16]),
        shorts(262, &[1]),
        longs(273, &[8]),
        longs(278, &[h]),
        longs(279, &[data.len() as u32]),
    ];
    let tags: Vec<u16> = extra.iter().map(|x| x.tag).collect();
    e.retain(|x| !tags.contains(&x.tag));
    e.extend(extra);
    hand_tiff(&data, e)
}

#[test]
fn tiles_are_read_like_strips() {
    // 20 x 20 in 16 x 16 tiles (2 x 2, the right and bottom ones padded).
    let (w, h, t) = (20u32, 20u32, 16u32);
    let mut data = Vec::new();
    for (tr, tc) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
        for r in 0..t {
            for c in 0..t {
                let (row, col) = (tr * t + r, tc * t + c);
                let v = if row < h && col < w { (row * w + col) as u16 } else { 0 };
                data.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    let tile = t * t * 2;
    let file = hand_tiff(
        &data,
        vec![
            longs(256, &[w]),
            longs(257, &[h]),
            shorts(258, &[16]),
            shorts(262, &[1]),
            longs(322, &[t]),
            longs(323, &[t]),
            longs(324, &[8, 8 + tile, 8 + 2 * tile, 8 + 3 * tile]),
            longs(325, &[tile; 4]),
        ],
    );
    let (f, _) = parse(&file).unwrap();
    assert_eq!((f.h(), f.w()), (20, 20));
    assert!(f.data().iter().enumerate().all(|(k, &v)| v == k as f64));
}

#[test]
fn model_transformation_pixel_is_point_and_south_up() {
    let keys: [u16; 12] = [1, 1, 0, 2, 1024, 0, 1, 1, 3072, 0, 1, 28992];
    // ModelTransformation: x = 1000 + 40 col, y = 2000 - 40 row.
    let m = [40.0, 0.0, 0.0, 1000.0, 0.0, -40.0, 0.0, 2000.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    let (_, g) = parse(&strip_u16(3, 2, vec![doubles(34264, &m), shorts(34735, &keys)])).unwrap();
    let g = g.unwrap();
    assert_eq!(g.transform, [1000.0, 40.0, 0.0, 2000.0, 0.0, -40.0]);
    assert_eq!((g.crs.kind, g.crs.epsg), (CrsKind::Projected, Some(28992)));
    assert!(!g.crs.is_wgs84());
    // Pixel-is-point: the tiepoint is the first cell's centre.
    let keys: [u16; 12] = [1, 1, 0, 2, 1024, 0, 1, 2, 1025, 0, 1, 2];
    let tags =
        vec![doubles(33550, &[1.0, 1.0, 0.0]), doubles(33922, &[0.0, 0.0, 0.0, 10.0, 20.0, 0.0]), shorts(34735, &keys)];
    let (_, g) = parse(&strip_u16(3, 2, tags)).unwrap();
    assert_eq!(g.unwrap().transform, [9.5, 1.0, 0.0, 20.5, 0.0, -1.0]);
    // South-up (a negative y scale): rows are flipped so row 0 is north.
    let keys: [u16; 8] = [1, 1, 0, 1, 1024, 0, 1, 2];
    let m = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    let (f, g) = parse(&strip_u16(3, 2, vec![doubles(34264, &m), shorts(34735, &keys)])).unwrap();
    assert_eq!(f.data(), &[3.0, 4.0, 5.0, 0.0, 1.0, 2.0]);
    assert_eq!(g.unwrap().transform, [0.0, 1.0, 0.0, 2.0, 0.0, -1.0]);
}

#[test]
fn bad_files_are_refused_with_the_problem() {
    let e = |bytes: &[u8]| parse(bytes).expect_err("expected a refusal");
    assert!(e(b"hello, not a tiff").contains("not a valid TIFF"));
    let msg = e(&strip_u16(2, 2, vec![shorts(259, &[7])]));
    assert!(msg.contains("compression 7 (JPEG) is not supported"), "{msg}");
    let msg = e(&strip_u16(2, 2, vec![shorts(277, &[3]), shorts(258, &[16, 16, 16])]));
    assert!(msg.contains("3 samples per pixel"), "{msg}");
    let msg = e(&strip_u16(2, 2, vec![shorts(339, &[6])]));
    assert!(msg.contains("complex samples (SampleFormat 6) are not supported"), "{msg}");
    let msg = e(&strip_u16(2, 2, vec![shorts(258, &[1])]));
    assert!(msg.contains("1-bit unsigned integer"), "{msg}");
    let msg = e(&strip_u16(2, 2, vec![shorts(258, &[8]), shorts(339, &[3])]));
    assert!(msg.contains("8-bit float"), "{msg}");
    // A header declaring 100000 x 100000 cells is refused before anything is allocated.
    let huge = vec![longs(256, &[100_000]), longs(257, &[100_000]), longs(278, &[100_000])];
    let msg = e(&strip_u16(2, 2, huge));
    assert!(msg.contains("100000x100000 = 10000000000 cells, more than the limit"), "{msg}");
    let msg = e(&strip_u16(2, 2, vec![doubles(33922, &[0.0, 0.0, 0.0, 1.0, 2.0, 0.0])]));
    assert!(msg.contains("ModelTiepoint without ModelPixelScale"), "{msg}");
    let tags = vec![doubles(33550, &[1.0, 1.0, 0.0]), doubles(33922, &[0.0, 0.0, 0.0, 1.0, 2.0, 0.0])];
    assert!(e(&strip_u16(2, 2, tags)).contains("no GeoKey directory"));
    let bad_keys =
        vec![doubles(33550, &[1.0, 1.0, 0.0]), doubles(33922, &[0.0; 6]), shorts(34735, &[1, 1, 0, 5, 1024])];
    assert!(e(&strip_u16(2, 2, bad_keys)).contains("GeoKey directory is truncated"));
    let nodata = Entry { tag: 42113, typ: 2, count: 4, bytes: b"abc\0".to_vec() };
    assert!(e(&strip_u16(2, 2, vec![nodata])).contains("nodata tag 'abc' is not a number"));
    // Strip offsets missing: the decoder's own message, prefixed.
    let mut no_strips = strip_u16(2, 2, vec![]);
    no_strips.truncate(40);
    assert!(e(&no_strips).contains("TIFF"));
    // Every cell nodata.
    let all = Entry { tag: 42113, typ: 2, count: 2, bytes: b"0\0".to_vec() };
    let one = strip_u16(1, 1, vec![all]);
    assert!(e(&one).contains("every cell is nodata"));
}

#[test]
fn the_two_real_geotiffs_load_with_their_georeference() {
    let lux = shared_data("lux_elev_wgs84.tif");
    let (f, g) = load_with_geo(&lux).unwrap_or_else(|e| panic!("{e:#}"));
    let g = g.expect("lux is georeferenced");
    assert_eq!((g.crs.kind, g.crs.epsg), (CrsKind::Geographic, Some(4326)));
    assert!(g.crs.is_wgs84());
    let share = f.nodata().unwrap().iter().filter(|&&b| b).count() as f64 / f.data().len() as f64;
    assert!((0.40..0.52).contains(&share), "nodata share {share}");
    let valid: Vec<f64> = f.data().iter().zip(f.nodata().unwrap()).filter(|(_, n)| !**n).map(|(v, _)| *v).collect();
    let (lo, hi) = valid.iter().fold((f64::MAX, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
    assert!((140.0..=142.0).contains(&lo) && (546.0..=548.0).contains(&hi), "{lo}..{hi}");
    let (x, y) = g.at(0.0, 0.0);
    assert!((x - 5.742).abs() < 0.01 && (y - 50.192).abs() < 0.01, "{x},{y}");

    let meuse = shared_data("meuse_rd.tif");
    let (f, g) = load_with_geo(&meuse).unwrap_or_else(|e| panic!("{e:#}"));
    let g = g.expect("meuse is georeferenced");
    assert_eq!(g.crs.kind, CrsKind::Projected);
    assert!(!g.crs.is_wgs84());
    assert!(g.crs.epsg.is_some() || g.crs.citation.is_some(), "the CRS must be named: {:?}", g.crs);
    assert!(f.has_nodata());
    assert!((g.transform[1] - 40.0).abs() < 1e-9, "40 m cells: {:?}", g.transform);

    // Resampled to 30x30: the footprint is the same, nodata stays nodata.
    let (r, rg) = load_resampled_geo(&lux, 30, 30).unwrap();
    let rg = rg.unwrap();
    assert!(r.has_nodata() && (r.max() - 1.0).abs() < 1e-12);
    let (big, gl) = load_with_geo(&lux).unwrap();
    let (x1, y1) = rg.at(30.0, 30.0);
    let (x2, y2) = gl.unwrap().at(big.w() as f64, big.h() as f64);
    assert!((x1 - x2).abs() < 1e-9 && (y1 - y2).abs() < 1e-9);
}

#[test]
fn load_errors_name_the_file() {
    let dir = std::env::temp_dir().join(format!("marlas-geotiff-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("bad.tif");
    std::fs::write(&p, strip_u16(2, 2, vec![shorts(259, &[7])])).unwrap();
    let e = load_path(&p).unwrap_err();
    assert!(matches!(e, FieldError::Format { .. }));
    let msg = format!("{e:#}");
    assert!(msg.starts_with(&p.display().to_string()) && msg.contains("JPEG"), "{msg}");
    std::fs::remove_dir_all(&dir).ok();
}
