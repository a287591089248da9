//! Tests for the plotting module: font, primitives and run pictures, checked on the decoded PNG
//! files rather than only the in-memory canvas.

use std::path::{Path, PathBuf};

use marlas_shared::Cell;
use marlas_shared::field::Field;

use super::run::{RunLayout, heat};
use super::*;

const WHITE: [u8; 3] = [255, 255, 255];

/// A per-test scratch directory, so tests running in parallel never share files.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("marlas-plot-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Decodes an RGB PNG into (width, height, pixels).
fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn at(img: &(u32, u32, Vec<u8>), x: u32, y: u32) -> [u8; 3] {
    let i = (y as usize * img.0 as usize + x as usize) * 3;
    [img.2[i], img.2[i + 1], img.2[i + 2]]
}

fn contains(img: &(u32, u32, Vec<u8>), c: [u8; 3]) -> bool {
    img.2.chunks_exact(3).any(|p| p == c)
}

#[test]
fn text_stays_in_its_box_and_width_counts_glyphs() {
    let red = [200, 0, 0];
    let mut cv = Canvas::new(120, 40, WHITE);
    let (x, y, scale) = (10, 5, 2);
    cv.text(x, y, "Ab1?", scale, red);
    let w = Canvas::text_width("Ab1?", scale);
    assert_eq!(w, (4 * 6 - 1) * 2);
    assert_eq!(Canvas::text_width("", 3), 0);
    assert_eq!(Canvas::text_width("héllo", 1), 5 * 6 - 1, "counts chars, not bytes");
    let (mut inside, mut outside) = (0, 0);
    for py in 0..40 {
        for px in 0..120 {
            if cv.pixel(px, py) == red {
                let within = (x..x + w).contains(&(px as i32)) && (y..y + 14).contains(&(py as i32));
                if within { inside += 1 } else { outside += 1 }
            }
        }
    }
    assert!(inside > 50, "text drew only {inside} pixels");
    assert_eq!(outside, 0);
}

#[test]
fn unknown_characters_draw_as_question_marks() {
    let mut a = Canvas::new(20, 10, WHITE);
    let mut b = Canvas::new(20, 10, WHITE);
    a.text(1, 1, "é", 1, [0, 0, 0]);
    b.text(1, 1, "?", 1, [0, 0, 0]);
    assert!((0..20).all(|x| (0..10).all(|y| a.pixel(x, y) == b.pixel(x, y))));
    assert_ne!(a.pixel(2, 1), WHITE, "the '?' top bar is drawn");
}

#[test]
fn primitives_clip_and_ignore_nan() {
    let mut cv = Canvas::new(30, 30, WHITE);
    cv.fill_rect(-100, -100, 1000, 5, [1, 2, 3]);
    cv.line(f64::NAN, 0.0, 10.0, 10.0, 2.0, [9, 9, 9]);
    cv.line(-1e300, 15.0, 1e300, 15.0, 2.0, [4, 4, 4]);
    cv.circle(15.0, 15.0, 1e9, [5, 5, 5], Some(WHITE));
    cv.triangle(f64::INFINITY, 1.0, 3.0, [6, 6, 6], None);
    cv.text(i32::MAX - 3, i32::MIN + 1, "overflow?", 64, [7, 7, 7]);
    assert_eq!(cv.pixel(29, 29), [5, 5, 5]);
    assert_eq!(cv.pixel(1000, 0), [0, 0, 0], "out of bounds reads are black, not a panic");
}

#[test]
fn circle_and_triangle_fill_their_centres_with_outline_at_edge() {
    let mut cv = Canvas::new(40, 40, WHITE);
    cv.circle(10.0, 10.0, 6.0, [1, 1, 1], Some([2, 2, 2]));
    cv.triangle(30.0, 30.0, 8.0, [3, 3, 3], Some([4, 4, 4]));
    assert_eq!(cv.pixel(10, 10), [1, 1, 1]);
    assert_eq!(cv.pixel(15, 10), [2, 2, 2]);
    assert_eq!(cv.pixel(30, 30), [3, 3, 3]);
    assert_eq!(cv.pixel(30, 21), WHITE, "above the apex");
}

fn gradient(h: usize, w: usize) -> Field {
    Field::new(h, w, (0..h * w).map(|i| i as f64).collect()).unwrap()
}

#[test]
fn render_run_draws_heat_map_paths_and_markers() {
    let dir = scratch("run");
    let field = gradient(10, 10);
    let cell = |r, c| Cell::new(r, c);
    let trajs = vec![vec![cell(0, 0), cell(1, 0), cell(2, 0), cell(2, 1)], vec![cell(9, 9), cell(8, 9), cell(8, 8)]];
    let path = dir.join("run.png");
    render_run(&field, &trajs, "Run 1: cshape, k=2", &path).unwrap();
    let img = decode(&path);
    let lay = RunLayout::new(10, 10, true, &compact(field.max()));
    assert_eq!((img.0, img.1), (lay.width, lay.height));
    assert!((600..=900).contains(&img.0) && (600..=900).contains(&img.1), "{}x{}", img.0, img.1);

    for (i, t) in trajs.iter().enumerate() {
        let (x, y) = lay.centre(t[0]);
        let p = at(&img, x as u32, y as u32);
        assert!(p == palette(i) || p == WHITE, "robot {i} start is {p:?}");
    }
    // The midpoint of a path segment is the robot's colour.
    let ((ax, ay), (bx, by)) = (lay.centre(cell(1, 0)), lay.centre(cell(2, 0)));
    assert_eq!(at(&img, ((ax + bx) / 2.0) as u32, ((ay + by) / 2.0) as u32), palette(0));
    // Cell (0, 9) is far from both paths and keeps its heat-map colour.
    let (x, y) = lay.centre(cell(0, 9));
    assert_eq!(at(&img, x as u32, y as u32), heat(9.0, 99.0));
    assert_eq!(heat(9.0, 99.0), colormap(9.0 / 99.0));
    // A cell corner away from paths too (checks the fill covers the whole cell).
    assert_eq!(at(&img, (lay.map_x + 5 * lay.cell) as u32, (lay.map_y + 5 * lay.cell) as u32), heat(55.0, 99.0));
}

#[test]
fn render_run_survives_odd_input() {
    let dir = scratch("odd-run");
    let one = Field::new(1, 1, vec![3.0]).unwrap();
    let zero = Field::zeros(4, 7);
    let flat = gradient(1, 50);
    let off = vec![vec![Cell::new(500, 500), Cell::new(0, 0)], vec![], vec![Cell::new(0, 0)]];
    for (i, (f, t, title)) in [
        (&one, vec![], ""),
        (&one, vec![vec![]], "single cell"),
        (&zero, off.clone(), "all zero"),
        (&flat, off, "flat ~ é"),
    ]
    .into_iter()
    .enumerate()
    {
        let path = dir.join(format!("odd{i}.png"));
        render_run(f, &t, title, &path).unwrap();
        let img = decode(&path);
        assert!(img.0 > 0 && img.1 > 0);
    }
    let img = decode(&dir.join("odd2.png"));
    assert!(contains(&img, colormap(0.0)), "all-zero field is the bottom colour");
}

#[test]
fn save_png_leaves_no_tmp_file_and_replaces_old_file() {
    let dir = scratch("save");
    let path = dir.join("x.png");
    std::fs::write(&path, b"old").unwrap();
    Canvas::new(3, 2, [1, 2, 3]).save_png(&path).unwrap();
    assert!(!dir.join("x.png.tmp").exists());
    let names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 1, "{names:?}");
    let img = decode(&path);
    assert_eq!((img.0, img.1), (3, 2));
    assert_eq!(at(&img, 2, 1), [1, 2, 3]);
    assert!(Canvas::new(3, 2, WHITE).save_png(&dir.join("missing/x.png")).is_err());
}

#[test]
fn numbers_are_formatted_compactly() {
    let cases = [
        (0.0, "0"),
        (0.5, "0.5"),
        (1e3, "1000"),
        (2.5e-4, "2.5e-4"),
        (-1.25, "-1.25"),
        (0.1 + 0.2, "0.3"),
        (1e6, "1e6"),
        (123456.0, "123456"),
        (-0.0, "0"),
        (f64::NAN, "NaN"),
    ];
    for (v, want) in cases {
        assert_eq!(compact(v), want, "{v}");
    }
}

#[test]
fn palette_is_distinct_and_colormap_is_monotone_in_brightness() {
    let colours: Vec<_> = (0..20).map(palette).collect();
    for (i, a) in colours.iter().enumerate() {
        assert_ne!(*a, WHITE);
        assert!(colours[i + 1..].iter().all(|b| b != a), "palette({i}) repeats");
    }
    assert_eq!(palette(3), palette(3 + 24));
    let lum = |c: [u8; 3]| 0.3 * f64::from(c[0]) + 0.59 * f64::from(c[1]) + 0.11 * f64::from(c[2]);
    let steps: Vec<f64> = (0..=20).map(|i| lum(colormap(f64::from(i) / 20.0))).collect();
    assert!(steps.windows(2).all(|w| w[1] > w[0]), "{steps:?}");
    assert_eq!(colormap(f64::NAN), colormap(0.0));
    assert_eq!(colormap(2.0), colormap(1.0));
}
