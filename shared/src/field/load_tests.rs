//! Tests of the field loaders on good and bad files written to a temp dir, and on the real data.

use super::*;

/// Writes `bytes` to a uniquely named file in the temp dir; removed when dropped.
struct TempFile(PathBuf);

impl TempFile {
    fn new(name: &str, bytes: &[u8]) -> TempFile {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("marlas-field-{}-{n}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        TempFile(path)
    }

    fn load(&self) -> Result<Field, FieldError> {
        load_path(&self.0)
    }

    /// The error message, with the (varying) directory stripped so tests can compare it.
    fn err(&self) -> String {
        let e = self.load().expect_err("expected a load error");
        let msg = format!("{e:#}");
        let path = self.0.display().to_string();
        assert!(msg.starts_with(&path), "message does not name the file: {msg}");
        msg[path.len()..].to_string()
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
        if let Some(dir) = self.0.parent() {
            let _ = std::fs::remove_dir(dir);
        }
    }
}

/// A .npy file: version 1.0, the given header dict, padded like numpy does, then `body`.
fn npy(dict: &str, body: &[u8]) -> Vec<u8> {
    // Preamble (10 bytes) + header + newline is a multiple of 64.
    let pad = (64 - (11 + dict.len()) % 64) % 64;
    let header = format!("{dict}{}\n", " ".repeat(pad));
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(body);
    out
}

fn f8(values: &[f64]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn dict(descr: &str, fortran: bool, shape: &str) -> String {
    let order = if fortran { "True" } else { "False" };
    format!("{{'descr': '{descr}', 'fortran_order': {order}, 'shape': {shape}, }}")
}

#[test]
fn field_csv_good() {
    let f = TempFile::new("a.csv", b"1, 2,3\n 4,5.5 ,6e0\r\n\n  \n").load().unwrap();
    assert_eq!((f.h(), f.w()), (2, 3));
    assert_eq!(f.data(), &[1.0, 2.0, 3.0, 4.0, 5.5, 6.0]);
    // Upper-case extension is accepted too.
    assert_eq!(TempFile::new("b.CSV", b"7\n").load().unwrap().data(), &[7.0]);
}

#[test]
fn field_csv_bad() {
    let ragged = TempFile::new("r.csv", b"1,2,3\n4,5,6\n7,8\n");
    assert_eq!(ragged.err(), ": ragged CSV: line 3 has 2 values, line 1 has 3");
    let word = TempFile::new("w.csv", b"1,2,3\n4,abc,6\n");
    assert_eq!(word.err(), ": 'abc' at line 2, column 2 is not a number");
    let nan = TempFile::new("n.csv", b"1,2,3\n4,5,6\n7,8,NaN\n");
    assert_eq!(nan.err(), ": NaN at row 3, column 3 (field values must be finite)");
    assert!(matches!(nan.load(), Err(FieldError::InFile { .. })));
    let neg = TempFile::new("g.csv", b"1,2\n-2.5,0\n");
    assert_eq!(neg.err(), ": negative value -2.5 at row 2, column 1");
    let empty = TempFile::new("e.csv", b"");
    assert_eq!(empty.err(), ": empty file");
    assert!(matches!(empty.load(), Err(FieldError::EmptyFile { .. })));
    assert_eq!(TempFile::new("s.csv", b"\n  \n").err(), ": empty file");
    assert_eq!(TempFile::new("c.csv", b"1,,2\n").err(), ": empty value at line 1, column 2");
    let gap = TempFile::new("b.csv", b"1\n\n2\n");
    assert!(gap.err().contains("blank line 2"), "{}", gap.err());
    assert!(TempFile::new("u.csv", b"\xff\xfe1\n").err().contains("not UTF-8"));
}

#[test]
fn field_load_errors_name_the_path() {
    let missing = std::env::temp_dir().join("marlas-field-definitely-missing.csv");
    let e = load_path(&missing).unwrap_err();
    assert!(matches!(e, FieldError::Io { .. }));
    assert!(format!("{e:#}").starts_with(&format!("cannot read {}: ", missing.display())));
    let txt = TempFile::new("x.txt", b"1\n");
    assert_eq!(txt.err(), ": unknown field file extension (expected .csv, .npy, .png or .tif)");
    let no_ext = TempFile::new("noext", b"1\n");
    assert!(matches!(no_ext.load(), Err(FieldError::UnknownExtension { .. })));
    assert!(matches!(load_resampled(&txt.0, 0, 5), Err(FieldError::EmptyShape { .. })));
}

#[test]
fn field_npy_good() {
    let vals = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    let c = TempFile::new("c.npy", &npy(&dict("<f8", false, "(2, 3)"), &f8(&vals)));
    let f = c.load().unwrap();
    assert_eq!((f.h(), f.w()), (2, 3));
    assert_eq!(f.data(), &vals);
    // Fortran order: the same 2x3 array stored column by column.
    let cols = [1.0, 4.0, 2.0, 5.0, 3.0, 6.0];
    let fo = TempFile::new("f.npy", &npy(&dict("<f8", true, "(2, 3)"), &f8(&cols)));
    assert_eq!(fo.load().unwrap(), f);
    let f4: Vec<u8> = vals.iter().flat_map(|&v| (v as f32).to_le_bytes()).collect();
    let t = TempFile::new("4.npy", &npy(&dict("<f4", false, "(2, 3)"), &f4));
    assert_eq!(t.load().unwrap(), f);
    let u1 = TempFile::new("u.npy", &npy(&dict("|u1", false, "(2, 3)"), &[1, 2, 3, 4, 5, 6]));
    assert_eq!(u1.load().unwrap(), f);
    // Version 2.0 has a 4-byte header length.
    let header = format!("{:<115}\n", dict("<f8", false, "(2, 3)"));
    let mut v2 = b"\x93NUMPY\x02\x00".to_vec();
    v2.extend_from_slice(&(header.len() as u32).to_le_bytes());
    v2.extend_from_slice(header.as_bytes());
    v2.extend_from_slice(&f8(&vals));
    assert_eq!(TempFile::new("v2.npy", &v2).load().unwrap(), f);
}

#[test]
fn field_npy_bad() {
    let body = f8(&[1.0; 6]);
    let dtype = TempFile::new("d.npy", &npy(&dict("<i4", false, "(2, 3)"), &body));
    assert_eq!(dtype.err(), ": unsupported .npy dtype '<i4' (need '<f8' or '<f4', or '|u1' grey levels)");
    let one = TempFile::new("1.npy", &npy(&dict("<f8", false, "(6,)"), &body));
    assert_eq!(one.err(), ": expected a 2-D array, got shape (6,)");
    let three = TempFile::new("3.npy", &npy(&dict("<f8", false, "(1, 2, 3)"), &body));
    assert_eq!(three.err(), ": expected a 2-D array, got shape (1, 2, 3)");
    let short = TempFile::new("t.npy", &npy(&dict("<f8", false, "(2, 3)"), &body[..40]));
    assert_eq!(short.err(), ": truncated data: shape (2, 3) of '<f8' needs 48 bytes, found 40");
    let full = npy(&dict("<f8", false, "(2, 3)"), &body);
    let header_cut = TempFile::new("h.npy", &full[..40]);
    assert!(header_cut.err().contains("header says"), "{}", header_cut.err());
    assert!(TempFile::new("p.npy", &full[..7]).err().contains("truncated .npy header"));
    assert!(TempFile::new("m.npy", b"PK\x03\x04").err().contains("not a .npy file"));
    let mut v9 = full.clone();
    v9[6] = 9;
    assert_eq!(TempFile::new("v9.npy", &v9).err(), ": unsupported .npy version 9.0");
    let garbled = TempFile::new("g.npy", &npy("{'descr': '<f8', 'shape': (2, 3)}", &body));
    assert!(garbled.err().contains("no 'fortran_order'"), "{}", garbled.err());
    assert!(TempFile::new("q.npy", &npy("{'descr' '<f8'}", &body)).err().contains("bad .npy header"));
    let nan = TempFile::new("n.npy", &npy(&dict("<f8", false, "(2, 3)"), &f8(&[0., 0., 0., 0., f64::NAN, 0.])));
    assert_eq!(nan.err(), ": NaN at row 2, column 2 (field values must be finite)");
    let zero = TempFile::new("z.npy", &npy(&dict("<f8", false, "(0, 3)"), &[]));
    assert!(zero.err().contains("at least one row"), "{}", zero.err());
}

fn png_bytes(w: u32, h: u32, color: png::ColorType, depth: png::BitDepth, data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(color);
    enc.set_depth(depth);
    enc.write_header().unwrap().write_image_data(data).unwrap();
    out
}

#[test]
fn field_png_grey_and_rgb() {
    use png::{BitDepth, ColorType};
    let grey =
        TempFile::new("g.png", &png_bytes(3, 2, ColorType::Grayscale, BitDepth::Eight, &[0, 10, 20, 30, 40, 255]));
    let f = grey.load().unwrap();
    assert_eq!((f.h(), f.w()), (2, 3));
    assert_eq!(f.data(), &[0.0, 10.0, 20.0, 30.0, 40.0, 255.0]);
    let rgb = [30, 60, 90, 255, 255, 255, 0, 0, 3, 9, 9, 9];
    let c = TempFile::new("c.png", &png_bytes(2, 2, ColorType::Rgb, BitDepth::Eight, &rgb)).load().unwrap();
    assert_eq!(c.data(), &[60.0, 255.0, 1.0, 9.0]);
    let rgba = [30, 60, 90, 0, 3, 6, 9, 255];
    let a = TempFile::new("a.png", &png_bytes(2, 1, ColorType::Rgba, BitDepth::Eight, &rgba)).load().unwrap();
    assert_eq!(a.data(), &[60.0, 6.0]);
    let g16 = [0x01, 0x00, 0xff, 0xff];
    let s = TempFile::new("s.png", &png_bytes(2, 1, ColorType::Grayscale, BitDepth::Sixteen, &g16)).load().unwrap();
    assert_eq!(s.data(), &[256.0, 65535.0]);
    let bad = TempFile::new("b.png", b"\x89PNG\r\n\x1a\nnot really");
    assert!(bad.err().contains("not a valid PNG"), "{}", bad.err());
    let mut cut = png_bytes(3, 2, ColorType::Grayscale, BitDepth::Eight, &[1; 6]);
    cut.truncate(cut.len() - 20);
    assert!(TempFile::new("t.png", &cut).load().is_err());
}

fn real(name: &str) -> PathBuf {
    crate::field::shared_data(name)
}

#[test]
fn field_real_data_loads() {
    for (stem, side) in [("etopo1_barbados_depth_60", 60), ("andros_reef_lum_50", 50)] {
        let csv = load_path(&real(&format!("{stem}.csv"))).unwrap_or_else(|e| panic!("{e:#}"));
        let npy = load_path(&real(&format!("{stem}.npy"))).unwrap_or_else(|e| panic!("{e:#}"));
        assert_eq!((csv.h(), csv.w()), (side, side), "{stem}");
        assert_eq!((npy.h(), npy.w()), (side, side), "{stem}");
        // The CSVs are written with 5 decimals and the .npy files at full precision, so they
        // can only agree to half a unit in the 5th decimal; 1e-9 is not attainable for andros.
        let diff = csv.data().iter().zip(npy.data()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(diff <= 5.000001e-6, "{stem}: CSV and NPY differ by {diff}");
        assert!(csv.max() > 0.0 && csv.max() > csv.sum() / csv.data().len() as f64);
        let small = load_resampled(&real(&format!("{stem}.npy")), 30, 30).unwrap();
        assert_eq!((small.h(), small.w()), (30, 30));
        assert!((small.max() - 1.0).abs() < 1e-12, "{stem}");
        // Area averaging preserves the mean.
        let big = csv.resample(30, 30);
        assert!((big.sum() / 900.0 - csv.sum() / (side * side) as f64).abs() < 1e-6);
    }
    let png = load_path(&real("andros_crop_rgb.png")).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!((png.h(), png.w()), (200, 200));
    assert!(png.max() <= 255.0 && png.max() > 0.0);
}

#[test]
fn field_corrupt_files_never_panic() {
    use png::{BitDepth, ColorType};
    let npy_ok = npy(&dict("<f8", true, "(2, 3)"), &f8(&[1.0; 6]));
    let png_ok = png_bytes(3, 2, ColorType::Rgb, BitDepth::Sixteen, &[7; 36]);
    for (ext, good) in [("npy", npy_ok), ("png", png_ok), ("csv", b"1,2\n3,4\n".to_vec())] {
        // Every truncation, and every single byte set to a few awkward values.
        let mut variants: Vec<Vec<u8>> = (0..good.len()).map(|n| good[..n].to_vec()).collect();
        for i in 0..good.len() {
            for b in [0u8, b'(', b',', 0xff] {
                let mut v = good.clone();
                v[i] = b;
                variants.push(v);
            }
        }
        for v in variants {
            let _ = TempFile::new(&format!("x.{ext}"), &v).load();
        }
    }
}
