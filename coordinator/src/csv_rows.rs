//! Every CSV file the project writes goes through here: one `#[derive(Serialize)]` struct per
//! row, whose field names are the header, written by the `csv` crate (quoting included).
//!
//! Numbers keep Rust's `{}` format ([`Shown`]) or a fixed number of decimals ([`Fixed`]):
//! the `csv` crate would print floats its own way ("1.0" for `{}`'s "1", "1e-7" for
//! "0.0000001"), and the files are meant to read the same as before the crate was used.

use std::fmt;
use std::path::Path;

use anyhow::{Context, Result};
use serde::{Serialize, Serializer};

/// A value written as Rust's `{}` prints it (for f64: the shortest text that reads back to the
/// same bits, never an exponent).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Shown<T>(pub T);

impl<T: fmt::Display> Serialize for Shown<T> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.collect_str(&self.0)
    }
}

/// A float written with a fixed number of decimals: `Fixed(x, d)` prints as `{x:.d$}`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Fixed(pub f64, pub usize);

impl fmt::Display for Fixed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.*}", self.1, self.0)
    }
}

impl Serialize for Fixed {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// The CSV text of `rows`, header first. With no rows the header still comes from `R`'s fields
/// (a default row is serialised and only its header line kept), so an empty table is still a
/// valid file with its columns named.
pub fn to_bytes<R: Serialize + Default>(rows: impl IntoIterator<Item = R>) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut any = false;
    for r in rows {
        w.serialize(r).context("cannot write a CSV row")?;
        any = true;
    }
    if !any {
        w.serialize(R::default()).context("cannot write a CSV header")?;
    }
    let mut bytes = w.into_inner().map_err(|e| anyhow::anyhow!("cannot write CSV: {}", e.error()))?;
    if !any {
        let end = bytes.iter().position(|&b| b == b'\n').map_or(bytes.len(), |i| i + 1);
        bytes.truncate(end);
    }
    Ok(bytes)
}

/// Writes `rows` as CSV to `path`, atomically (a temporary file, then a rename).
pub fn write<R: Serialize + Default>(path: &Path, rows: impl IntoIterator<Item = R>) -> Result<()> {
    let bytes = to_bytes(rows).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(marlas_shared::write_atomic(path, &bytes)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize, Default)]
    struct Row<'a> {
        name: &'a str,
        count: u32,
        value: Shown<f64>,
        rounded: Fixed,
        maybe: Option<Shown<f64>>,
        ok: bool,
    }

    fn text(rows: Vec<Row<'_>>) -> String {
        String::from_utf8(to_bytes(rows).unwrap()).unwrap()
    }

    #[test]
    fn floats_print_as_rust_display_does() {
        let values = [1.0, 0.1 + 0.2, 1e-7, 1e21, -0.0, f64::NAN, f64::INFINITY, 123.456, 5e-324];
        for v in values {
            let row = Row { name: "a", count: 2, value: Shown(v), rounded: Fixed(v, 3), maybe: None, ok: true };
            let want = format!("name,count,value,rounded,maybe,ok\na,2,{v},{v:.3},,true\n");
            assert_eq!(text(vec![row]), want, "{v}");
        }
        let row = Row { maybe: Some(Shown(2.5)), ..Row::default() };
        assert_eq!(text(vec![row]), "name,count,value,rounded,maybe,ok\n,0,0,0,2.5,false\n");
    }

    #[test]
    fn no_rows_still_give_the_header() {
        assert_eq!(text(vec![]), "name,count,value,rounded,maybe,ok\n");
    }

    #[test]
    fn text_with_commas_or_quotes_is_quoted_so_columns_stay_in_place() {
        let row = Row { name: "N=4, d=\"5\"", ..Row::default() };
        let t = text(vec![row]);
        assert_eq!(t.lines().nth(1), Some("\"N=4, d=\"\"5\"\"\",0,0,0,,false"));
        let mut r = csv::Reader::from_reader(t.as_bytes());
        let rec = r.records().next().unwrap().unwrap();
        assert_eq!((rec.len(), &rec[0]), (6, "N=4, d=\"5\""));
    }

    #[test]
    fn write_is_atomic_and_names_the_file_on_error() {
        let dir = std::env::temp_dir().join(format!("marlas-csv-rows-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.csv");
        write(&path, [Row { name: "x", count: 1, ..Row::default() }]).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "name,count,value,rounded,maybe,ok\nx,1,0,0,,false\n");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "no temporary file left");
        let e = format!("{:#}", write(&dir.join("no/such/t.csv"), Vec::<Row<'_>>::new()).unwrap_err());
        assert!(e.contains("no/such"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
