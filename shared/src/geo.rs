//! Georeference: where a field's cells are on the Earth, read from a GeoTIFF or given by
//! `--cell-size` and `--origin`, so runs can write their trajectories as vehicle waypoints.
//!
//! A [`GeoRef`] is an affine map from continuous pixel coordinates (column, row; (0, 0) is the
//! north-west corner of the first cell) to the coordinates of its CRS, as GDAL's geotransform:
//! `x = t[0] + col * t[1] + row * t[2]`, `y = t[3] + col * t[4] + row * t[5]`. A cell's waypoint is
//! its centre. Geographic CRSs give longitude, latitude in degrees; projected ones their easting,
//! northing in the CRS's units.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::grid::Cell;

/// What a CRS measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CrsKind {
    /// Longitude and latitude in degrees.
    Geographic,
    /// Easting and northing of a map projection.
    Projected,
    /// The file does not say (no GeoKey directory, or a model type we do not know).
    Unknown,
}

/// A coordinate reference system as far as the file names it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Crs {
    pub kind: CrsKind,
    /// The EPSG code, when the file gives one (not for user-defined CRSs).
    pub epsg: Option<u32>,
    /// The file's citation or WKT text, when it has one (the only name of a user-defined CRS).
    pub citation: Option<String>,
}

impl Crs {
    /// WGS 84 longitude/latitude (EPSG 4326).
    pub fn wgs84() -> Self {
        Self { kind: CrsKind::Geographic, epsg: Some(4326), citation: Some("WGS 84".into()) }
    }

    /// A one-line name: `EPSG:4326`, else the citation, else `unknown CRS`.
    pub fn name(&self) -> String {
        match (&self.epsg, &self.citation) {
            (Some(code), _) => format!("EPSG:{code}"),
            (None, Some(c)) => c.clone(),
            (None, None) => "unknown CRS".into(),
        }
    }

    /// Whether coordinates are WGS 84 longitude/latitude, the only CRS RFC 7946 GeoJSON allows.
    /// A geographic CRS with no EPSG code or another datum (e.g. 4258, ETRS89) differs from WGS 84
    /// by well under a metre in practice; only 4326 and a citation naming WGS 84 count here.
    pub fn is_wgs84(&self) -> bool {
        self.kind == CrsKind::Geographic
            && match self.epsg {
                Some(code) => code == 4326,
                None => self.citation.as_deref().is_some_and(|c| c.to_ascii_uppercase().contains("WGS 84")),
            }
    }
}

/// Where a grid's cells are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GeoRef {
    /// GDAL-style geotransform of the pixel grid (see the module doc).
    pub transform: [f64; 6],
    pub crs: Crs,
}

/// Mean Earth radius (IUGG), metres: the local tangent-plane approximation of `GeoRef::local`.
pub const EARTH_RADIUS_M: f64 = 6_371_008.8;

impl GeoRef {
    /// The coordinates of pixel position (col, row), continuous.
    pub fn at(&self, col: f64, row: f64) -> (f64, f64) {
        let t = &self.transform;
        (t[0] + col * t[1] + row * t[2], t[3] + col * t[4] + row * t[5])
    }

    /// The coordinates of a cell's centre.
    pub fn centre(&self, cell: Cell) -> (f64, f64) {
        self.at(f64::from(cell.col) + 0.5, f64::from(cell.row) + 0.5)
    }

    /// The same footprint cut into `h x w` cells instead of `src_h x src_w` (a resampled field).
    pub fn resampled(&self, (src_h, src_w): (usize, usize), (h, w): (usize, usize)) -> GeoRef {
        let (fx, fy) = (src_w as f64 / w as f64, src_h as f64 / h as f64);
        let t = &self.transform;
        GeoRef { transform: [t[0], t[1] * fx, t[2] * fy, t[3], t[4] * fx, t[5] * fy], crs: self.crs.clone() }
    }

    /// Square cells of `cell_size` metres whose grid's north-west corner is at (`lon`, `lat`),
    /// mapped to WGS 84 by a local tangent plane (equirectangular: one degree of latitude is
    /// `EARTH_RADIUS_M * pi / 180` metres, one of longitude that times `cos(lat)`). Over a survey
    /// of a few tens of kilometres the error is well under 1% (docs/MODEL.md, "Coordinates").
    pub fn local(cell_size: f64, lon: f64, lat: f64) -> Result<GeoRef, String> {
        if !(cell_size.is_finite() && cell_size > 0.0) {
            return Err(format!("--cell-size {cell_size}: must be a positive number of metres"));
        }
        if !(lon.is_finite() && (-180.0..=180.0).contains(&lon) && lat.is_finite() && (-85.0..=85.0).contains(&lat)) {
            return Err(format!("--origin {lon},{lat}: longitude must be in [-180, 180], latitude in [-85, 85]"));
        }
        let deg_lat = cell_size / EARTH_RADIUS_M * 180.0 / PI;
        let deg_lon = deg_lat / (lat * PI / 180.0).cos();
        Ok(GeoRef { transform: [lon, deg_lon, 0.0, lat, 0.0, -deg_lat], crs: Crs::wgs84() })
    }
}

/// Parses `--origin LON,LAT`.
pub fn parse_origin(s: &str) -> Result<(f64, f64), String> {
    let bad = || format!("--origin '{s}' is not LON,LAT in degrees, e.g. 6.13,49.61");
    let (lon, lat) = s.split_once(',').ok_or_else(bad)?;
    let lon: f64 = lon.trim().parse().map_err(|_| bad())?;
    let lat: f64 = lat.trim().parse().map_err(|_| bad())?;
    Ok((lon, lat))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centres_and_resampling_keep_the_footprint() {
        let g = GeoRef { transform: [5.0, 0.1, 0.0, 50.0, 0.0, -0.1], crs: Crs::wgs84() };
        let (x, y) = g.centre(Cell::new(0, 0));
        assert!((x - 5.05).abs() < 1e-12 && (y - 49.95).abs() < 1e-12);
        // 90x90 cut into 30x30: cells three times as big, the same corners.
        let r = g.resampled((90, 90), (30, 30));
        let (x, y) = r.at(30.0, 30.0);
        assert!((x - 14.0).abs() < 1e-9 && (y - 41.0).abs() < 1e-9);
        assert!((r.centre(Cell::new(0, 0)).0 - 5.15).abs() < 1e-12);
        assert!(g.crs.is_wgs84() && g.crs.name() == "EPSG:4326");
    }

    #[test]
    fn local_plane_is_metres_at_the_origin() {
        let g = GeoRef::local(100.0, 6.0, 49.6).unwrap();
        let (lon0, lat0) = g.at(0.0, 0.0);
        let (lon1, lat1) = g.at(10.0, 10.0);
        assert_eq!((lon0, lat0), (6.0, 49.6));
        // 1 km south: 0.008993 degrees of latitude; 1 km east at 49.6 N: 0.01387 of longitude.
        assert!((lat0 - lat1 - 0.0089932).abs() < 1e-6, "{}", lat0 - lat1);
        assert!((lon1 - lon0 - 0.0138758).abs() < 1e-6, "{}", lon1 - lon0);
        assert!(GeoRef::local(0.0, 6.0, 49.0).is_err());
        assert!(GeoRef::local(10.0, 200.0, 49.0).is_err());
        assert_eq!(parse_origin("6.1, 49.5"), Ok((6.1, 49.5)));
        assert!(parse_origin("6.1").unwrap_err().contains("LON,LAT"));
    }
}
