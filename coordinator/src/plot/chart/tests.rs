//! Chart tests, on the decoded PNG bytes: size, colours, determinism and odd input.

use super::*;

/// Decodes an RGB PNG into (width, height, pixels).
fn decode(png_bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn contains(img: &(u32, u32, Vec<u8>), c: [u8; 3]) -> bool {
    img.2.chunks_exact(3).any(|p| p == c)
}

/// Pixels that are neither white nor grey: drawn in some colour.
fn coloured(img: &(u32, u32, Vec<u8>)) -> usize {
    img.2.chunks_exact(3).filter(|p| !(p[0] == p[1] && p[1] == p[2])).count()
}

/// Dark pixels (text and axes) inside the rectangle `[x0, x1) x [y0, y1)`.
fn ink(img: &(u32, u32, Vec<u8>), (x0, x1): (u32, u32), (y0, y1): (u32, u32)) -> usize {
    let mut n = 0;
    for y in y0..y1 {
        for x in x0..x1 {
            let i = (y as usize * img.0 as usize + x as usize) * 3;
            n += usize::from(img.2[i..i + 3].iter().all(|&v| v < 120));
        }
    }
    n
}

fn series(name: &str, x: &[f64], y: &[f64], band: Option<(Vec<f64>, Vec<f64>)>) -> Series {
    Series { name: name.into(), x: x.to_vec(), y: y.to_vec(), band }
}

fn example_lines() -> Vec<Series> {
    let x: Vec<f64> = (0..20).map(f64::from).collect();
    let y: Vec<f64> = x.iter().map(|v| v * v).collect();
    let band = (y.iter().map(|v| v - 10.0).collect(), y.iter().map(|v| v + 10.0).collect());
    let mut y2: Vec<f64> = x.iter().map(|v| 300.0 - v * 5.0).collect();
    y2[7] = f64::NAN;
    vec![series("MARLAS", &x, &y, Some(band)), series("random walk", &x, &y2, None)]
}

fn example_bars() -> Bars {
    Bars {
        groups: vec!["cshape".into(), "mog".into(), "reaction-diffusion".into()],
        methods: vec!["MARLAS".into(), "lawnmower".into()],
        mean: vec![vec![1.0, 2.0, 3.0], vec![1.5, f64::NAN, 2.0]],
        lower: vec![vec![0.8, 1.7, 2.5], vec![1.2, 1.0, 1.8]],
        upper: vec![vec![1.2, 2.3, 3.5], vec![1.8, 3.0, 2.2]],
    }
}

fn rgb(c: RGBColor) -> [u8; 3] {
    [c.0, c.1, c.2]
}

#[test]
fn line_chart_is_a_png_of_chart_size_with_series_colours_band_and_text() {
    let png = line_chart_png("Error vs time", "time step", "RMSE", &example_lines()).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let img = decode(&png);
    assert_eq!((img.0, img.1), (CHART_W, CHART_H));
    assert!(contains(&img, rgb(colour(0))) && contains(&img, rgb(colour(1))));
    // The band is a lighter shade of the first series' colour somewhere in the image.
    let c = colour(0);
    let light = img.2.chunks_exact(3).any(|p| p[0] > c.0 && p[1] > c.1 && p[1] < 255 && p[0] < 255);
    assert!(light, "no band");
    // The title is drawn in the top strip, the y-axis title in the left strip.
    assert!(ink(&img, (200, 700), (0, 40)) > 100, "no title ink");
    assert!(ink(&img, (0, 40), (100, 440)) > 50, "no y-axis title ink");
}

#[test]
fn bar_chart_is_a_png_of_chart_size_with_method_colours_and_group_labels() {
    let png = bar_chart_png("Final error", "RMSE", &example_bars()).unwrap();
    let img = decode(&png);
    assert_eq!((img.0, img.1), (CHART_W, CHART_H));
    assert!(contains(&img, rgb(colour(0))) && contains(&img, rgb(colour(1))));
    assert!(ink(&img, (90, 700), (CHART_H - 60, CHART_H)) > 100, "no group labels under the bars");
}

#[test]
fn same_inputs_give_the_same_bytes() {
    let a = line_chart_png("t", "x", "y", &example_lines()).unwrap();
    let b = line_chart_png("t", "x", "y", &example_lines()).unwrap();
    assert_eq!(a, b);
    let c = bar_chart_png("t", "y", &example_bars()).unwrap();
    assert_eq!(c, bar_chart_png("t", "y", &example_bars()).unwrap());
    // And the inputs matter: another title gives another image.
    assert_ne!(a, line_chart_png("u", "x", "y", &example_lines()).unwrap());
}

#[test]
fn a_single_point_is_drawn_as_a_dot() {
    let png = line_chart_png("one", "x", "y", &[series("only", &[3.0], &[7.0], None)]).unwrap();
    let img = decode(&png);
    let c = rgb(colour(0));
    // The legend swatch is 16 x 16 = 256 pixels of the colour; the dot adds more.
    let n = img.2.chunks_exact(3).filter(|p| *p == c).count();
    assert!(n > 256, "{n} pixels of the series colour");
}

#[test]
fn line_chart_survives_odd_input() {
    let nan = f64::NAN;
    let cases: Vec<Vec<Series>> = vec![
        vec![],
        vec![series("all nan", &[nan, nan], &[nan, nan], None)],
        vec![series("flat", &[1.0, 1.0, 1.0], &[5.0, 5.0, 5.0], Some((vec![5.0], vec![])))],
        vec![series("ragged", &[0.0, 1.0, 2.0], &[1.0], Some((vec![0.0, 1.0, nan], vec![2.0, 3.0, 4.0])))],
        vec![series("huge", &[-1e308, 1e308], &[f64::MAX, -f64::MAX], None)],
        vec![series("tiny", &[0.0, 1e-9], &[2.5e-4, 2.6e-4], None)],
        vec![series("inf", &[0.0, f64::INFINITY, 2.0], &[1.0, 2.0, f64::NEG_INFINITY], None)],
        vec![series(&"a very long series name that would not fit ".repeat(5), &[0.0, 1.0], &[0.0, 1.0], None)],
    ];
    for s in &cases {
        let img = decode(&line_chart_png("", "", "", s).unwrap());
        assert_eq!((img.0, img.1), (CHART_W, CHART_H));
    }
    let empty = decode(&line_chart_png("", "", "", &[]).unwrap());
    assert_eq!(coloured(&empty), 0, "no data, no colour");
}

#[test]
fn bar_chart_survives_odd_input() {
    let ragged = Bars {
        groups: vec!["a".into()],
        methods: vec!["m".into(), "n".into()],
        mean: vec![vec![-2.0]],
        ..Bars::default()
    };
    let zeros = Bars {
        groups: vec!["z".into()],
        methods: vec!["m".into()],
        mean: vec![vec![0.0]],
        lower: vec![vec![0.0]],
        upper: vec![vec![0.0]],
    };
    let nan = Bars {
        groups: vec!["a".into(), "a group name far too long for its slot in the chart".into()],
        methods: vec!["m".into()],
        mean: vec![vec![f64::NAN, f64::INFINITY]],
        lower: vec![vec![f64::NAN, 1.0]],
        upper: vec![vec![f64::MAX, 2.0]],
    };
    for b in [Bars::default(), ragged, zeros, nan] {
        let img = decode(&bar_chart_png("odd", "", &b).unwrap());
        assert_eq!((img.0, img.1), (CHART_W, CHART_H));
    }
}

#[test]
fn charts_are_written_atomically_and_errors_name_the_file() {
    let dir = std::env::temp_dir().join(format!("marlas-chart-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("x.png");
    std::fs::write(&path, b"old").unwrap();
    line_chart("t", "x", "y", &example_lines(), &path).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), line_chart_png("t", "x", "y", &example_lines()).unwrap());
    let names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 1, "{names:?}");
    let e = format!("{:#}", bar_chart("t", "y", &example_bars(), &dir.join("missing/b.png")).unwrap_err());
    assert!(e.contains("missing"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn ranges_are_finite_and_wide() {
    assert_eq!(axis_range(None, 0.0), (0.0, 1.0));
    let (lo, hi) = axis_range(Some((5.0, 5.0)), 0.0);
    assert!(lo < 5.0 && hi > 5.0);
    let (lo, hi) = axis_range(Some((-f64::MAX, f64::MAX)), 0.05);
    assert!(lo.is_finite() && hi.is_finite() && lo < hi && (hi - lo).is_finite());
    assert_eq!(extent([f64::NAN, 2.0, f64::INFINITY, -1.0]), Some((-1.0, 2.0)));
    assert_eq!(extent([f64::NAN]), None);
    assert_eq!(shorten("short"), "short");
    assert_eq!(shorten(&"x".repeat(40)).chars().count(), MAX_NAME);
}
