//! A run's cells in metres: an affine map from pixel coordinates (column, row, continuous; (0, 0)
//! is the north-west corner of the first cell) to east and north metres. A projected field's
//! CRS units are taken as metres; a geographic field is flattened onto the tangent plane at the
//! grid's centre (one degree of latitude `EARTH_RADIUS_M * pi / 180` metres, one of longitude
//! that times the cosine of the centre's latitude), which over a survey of tens of kilometres is
//! off by well under 1%.

use std::f64::consts::PI;

use marlas_shared::geo::{CrsKind, EARTH_RADIUS_M, GeoRef};
use marlas_shared::{Cell, Grid};

/// See the module doc: `east = m[0] + col m[1] + row m[2]`, `north = m[3] + col m[4] + row m[5]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    m: [f64; 6],
    /// The determinant of the linear part (never 0 for a frame that was built).
    det: f64,
}

impl Frame {
    /// The frame of `geo` over `grid`; refuses a CRS whose units are unknown and a degenerate
    /// transform.
    pub fn of(geo: &GeoRef, grid: Grid) -> Result<Frame, String> {
        let t = geo.transform;
        let m = match geo.crs.kind {
            CrsKind::Projected => t,
            CrsKind::Geographic => {
                let (lon, lat) = geo.at(grid.w as f64 / 2.0, grid.h as f64 / 2.0);
                let k = EARTH_RADIUS_M * PI / 180.0;
                let kx = k * (lat * PI / 180.0).cos();
                [(t[0] - lon) * kx, t[1] * kx, t[2] * kx, (t[3] - lat) * k, t[4] * k, t[5] * k]
            }
            CrsKind::Unknown => {
                return Err(format!(
                    "the field's CRS ({}) does not say its units, so cells have no size in metres",
                    geo.crs.name()
                ));
            }
        };
        let det = m[1] * m[5] - m[2] * m[4];
        if !(det.is_finite() && det.abs() > 1e-12) || m.iter().any(|v| !v.is_finite()) {
            return Err(format!("the field's georeference {:?} does not map cells to an area", geo.transform));
        }
        Ok(Frame { m, det })
    }

    /// Metres east and north of pixel position (col, row).
    pub fn metres(&self, col: f64, row: f64) -> (f64, f64) {
        let m = &self.m;
        (m[0] + col * m[1] + row * m[2], m[3] + col * m[4] + row * m[5])
    }

    /// A cell's centre in metres.
    pub fn centre(&self, c: Cell) -> (f64, f64) {
        self.metres(f64::from(c.col) + 0.5, f64::from(c.row) + 0.5)
    }

    /// The pixel position (col, row) of a point in metres.
    pub fn pixel(&self, east: f64, north: f64) -> (f64, f64) {
        let m = &self.m;
        let (x, y) = (east - m[0], north - m[3]);
        ((x * m[5] - y * m[2]) / self.det, (y * m[1] - x * m[4]) / self.det)
    }

    /// The cell holding a point in metres, if it is on the grid.
    pub fn cell(&self, east: f64, north: f64, grid: Grid) -> Option<Cell> {
        let (col, row) = self.pixel(east, north);
        let inside = col >= 0.0 && row >= 0.0 && col < grid.w as f64 && row < grid.h as f64;
        inside.then(|| Cell::new(row as u16, col as u16))
    }

    /// The length of the longest of the eight moves, metres (a diagonal).
    pub fn longest_move(&self) -> f64 {
        let m = &self.m;
        let d = |a: f64, b: f64| (a * m[1] + b * m[2]).hypot(a * m[4] + b * m[5]);
        d(1.0, 1.0).max(d(1.0, -1.0)).max(d(1.0, 0.0)).max(d(0.0, 1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use marlas_shared::geo::Crs;

    #[test]
    fn pixels_round_trip_and_cells_are_their_size() {
        let g = GeoRef::local(250.0, 6.13, 49.61).unwrap();
        let f = Frame::of(&g, Grid::new(20, 20)).unwrap();
        let (e0, n0) = f.centre(Cell::new(3, 4));
        let (e1, n1) = f.centre(Cell::new(3, 5));
        let (e2, n2) = f.centre(Cell::new(4, 4));
        assert!((e2 - e0).abs() < 1e-9, "rows run north-south");
        // Cells are 250 m wide at the origin's latitude; the frame measures 2.5 km south of it.
        assert!(((e1 - e0) - 250.0).abs() < 0.2 && (n1 - n0).abs() < 1e-9, "{} {}", e1 - e0, n1 - n0);
        assert!(((n0 - n2) - 250.0).abs() < 1e-6, "south is down the rows");
        let (c, r) = f.pixel(e0, n0);
        assert!((c - 4.5).abs() < 1e-9 && (r - 3.5).abs() < 1e-9);
        assert_eq!(f.cell(e0 + 120.0, n0 - 120.0, Grid::new(20, 20)), Some(Cell::new(3, 4)));
        assert_eq!(f.cell(e0 + 130.0, n0, Grid::new(20, 20)), Some(Cell::new(3, 5)));
        assert_eq!(f.cell(-1e6, 0.0, Grid::new(20, 20)), None);
        assert!((f.longest_move() - 250.0 * 2f64.sqrt()).abs() < 0.2);
    }

    #[test]
    fn projected_units_are_metres_and_unknown_ones_are_refused() {
        let crs = Crs { kind: CrsKind::Projected, epsg: Some(28992), citation: None };
        let g = GeoRef { transform: [1000.0, 40.0, 0.0, 5000.0, 0.0, -40.0], crs };
        let f = Frame::of(&g, Grid::new(5, 5)).unwrap();
        assert_eq!(f.centre(Cell::new(0, 0)), (1020.0, 4980.0));
        let unknown = GeoRef { crs: Crs { kind: CrsKind::Unknown, epsg: None, citation: None }, ..g.clone() };
        assert!(Frame::of(&unknown, Grid::new(5, 5)).unwrap_err().contains("no size in metres"));
        let flat = GeoRef { transform: [0.0, 1.0, 0.0, 0.0, 0.0, 0.0], ..g };
        assert!(Frame::of(&flat, Grid::new(5, 5)).is_err());
    }
}
