//! `run.gif`: the run picture growing over the episode, one frame every k ticks, drawn by the
//! same code as `run.png` (paths so far, starts as circles, robots as triangles where they are).
//!
//! GIF frames hold at most 256 colours. The palette is fixed and built from what the picture
//! uses, so colours match `run.png`: white, ink, the nodata greys, the 24 robot colours exactly,
//! and the heat map's colormap sampled at the remaining levels (neighbouring heat colours differ
//! by at most one or two units per channel). Anti-aliased edges map to the nearest palette colour.
//! No quantiser runs, so the file is the same for the same run.

use std::collections::HashMap;
use std::path::Path;

use marlas_shared::Cell;
use marlas_shared::field::Field;

use super::canvas::Canvas;
use super::color::{colormap, palette};
use super::run::{HATCH, INK, NODATA, WHITE, draw_run};

/// Hundredths of a second per frame, and for the last frame.
const DELAY: u16 = 8;
const LAST_DELAY: u16 = 200;

fn gif_palette() -> Vec<[u8; 3]> {
    let mut p = vec![WHITE, INK, NODATA, HATCH];
    p.extend((0..24).map(palette));
    let heat = 256 - p.len();
    p.extend((0..heat).map(|i| colormap(i as f64 / (heat - 1) as f64)));
    p
}

fn nearest(palette: &[[u8; 3]], c: [u8; 3]) -> u8 {
    let d = |p: &[u8; 3]| (0..3).map(|k| (i32::from(p[k]) - i32::from(c[k])).pow(2)).sum::<i32>();
    palette.iter().enumerate().min_by_key(|(_, p)| d(p)).map_or(0, |(i, _)| i as u8)
}

/// The ticks that get a frame: 0, k, 2k, ... and always the last.
pub fn frame_ticks(positions: usize, every: usize) -> Vec<usize> {
    let last = positions.saturating_sub(1);
    let mut ticks: Vec<usize> = (0..=last).step_by(every.max(1)).collect();
    if ticks.last() != Some(&last) {
        ticks.push(last);
    }
    ticks
}

fn indexed(cv: &Canvas, palette: &[[u8; 3]], cache: &mut HashMap<[u8; 3], u8>) -> Vec<u8> {
    cv.rgb()
        .chunks_exact(3)
        .map(|p| *cache.entry([p[0], p[1], p[2]]).or_insert_with(|| nearest(palette, [p[0], p[1], p[2]])))
        .collect()
}

/// Writes the animation of a run to `path` atomically (`marlas_shared::write_atomic`), a frame
/// every `every` ticks.
pub fn render_gif(
    field: &Field,
    trajectories: &[Vec<Cell>],
    title: &str,
    every: usize,
    path: &Path,
) -> std::io::Result<()> {
    let err = |e: ::gif::EncodingError| std::io::Error::other(e.to_string());
    let positions = trajectories.iter().map(Vec::len).max().unwrap_or(1);
    let pal = gif_palette();
    let flat: Vec<u8> = pal.iter().flatten().copied().collect();
    let mut cache = HashMap::new();
    let mut encoder: Option<::gif::Encoder<Vec<u8>>> = None;
    let ticks = frame_ticks(positions, every);
    for (n, &t) in ticks.iter().enumerate() {
        let cut: Vec<Vec<Cell>> = trajectories.iter().map(|tr| tr[..(t + 1).min(tr.len())].to_vec()).collect();
        let cv = draw_run(field, &cut, &format!("{title} - tick {t}"));
        let (w, h) = (u16::try_from(cv.width()), u16::try_from(cv.height()));
        let (Ok(w), Ok(h)) = (w, h) else {
            return Err(std::io::Error::other("the picture is too large for a GIF (over 65535 pixels a side)"));
        };
        let enc = match encoder.as_mut() {
            Some(e) => e,
            None => {
                let mut e = ::gif::Encoder::new(Vec::new(), w, h, &flat).map_err(err)?;
                e.set_repeat(::gif::Repeat::Infinite).map_err(err)?;
                encoder.insert(e)
            }
        };
        let delay = if n + 1 == ticks.len() { LAST_DELAY } else { DELAY };
        let frame = ::gif::Frame {
            width: w,
            height: h,
            delay,
            buffer: std::borrow::Cow::Owned(indexed(&cv, &pal, &mut cache)),
            ..::gif::Frame::default()
        };
        enc.write_frame(&frame).map_err(err)?;
    }
    let Some(encoder) = encoder else { return Ok(()) };
    marlas_shared::write_atomic(path, &encoder.into_inner()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_every_k_ticks_and_the_last() {
        assert_eq!(frame_ticks(11, 5), vec![0, 5, 10]);
        assert_eq!(frame_ticks(12, 5), vec![0, 5, 10, 11]);
        assert_eq!(frame_ticks(1, 5), vec![0]);
        assert_eq!(frame_ticks(3, 0), vec![0, 1, 2]);
    }

    #[test]
    fn the_palette_holds_the_pictures_colours_exactly() {
        let p = gif_palette();
        assert_eq!(p.len(), 256);
        for c in [WHITE, INK, NODATA, HATCH, palette(0), palette(23), colormap(0.0), colormap(1.0)] {
            assert_eq!(p[usize::from(nearest(&p, c))], c);
        }
        // Any heat colour is within a couple of units of its palette entry.
        for i in 0..=100 {
            let c = colormap(f64::from(i) / 100.0);
            let q = p[usize::from(nearest(&p, c))];
            assert!((0..3).all(|k| (i32::from(q[k]) - i32::from(c[k])).abs() <= 2), "{c:?} -> {q:?}");
        }
    }

    #[test]
    fn writes_a_decodable_animation() {
        let f = Field::new(4, 5, (0..20).map(f64::from).collect()).unwrap();
        let trajs = vec![
            vec![Cell::new(0, 0), Cell::new(1, 1), Cell::new(2, 2)],
            vec![Cell::new(3, 4), Cell::new(3, 3), Cell::new(3, 3)],
        ];
        let path = std::env::temp_dir().join(format!("marlas-anim-{}.gif", std::process::id()));
        render_gif(&f, &trajs, "t", 1, &path).unwrap();
        let mut opts = ::gif::DecodeOptions::new();
        opts.set_color_output(::gif::ColorOutput::RGBA);
        let mut d = opts.read_info(std::fs::File::open(&path).unwrap()).unwrap();
        let mut frames = 0;
        let mut last = Vec::new();
        while let Some(fr) = d.read_next_frame().unwrap() {
            frames += 1;
            last = fr.buffer.to_vec();
        }
        assert_eq!(frames, 3);
        // The last frame is the finished picture: its pixels are run.png's, palette-mapped.
        let png = draw_run(&f, &trajs, "t - tick 2");
        // Palette mapping is lossy on the colour ramp: compare within a few levels per channel.
        let far = |a: &[u8], b: &[u8]| (0..3).map(|k| (i32::from(a[k]) - i32::from(b[k])).abs()).max().unwrap_or(0);
        let worst = last.chunks_exact(4).zip(png.rgb().chunks_exact(3)).map(|(a, b)| far(a, b)).max().unwrap_or(0);
        // Measured: every pixel within 1 level.
        assert!(worst <= 2, "a pixel {worst} levels from run.png's");
        std::fs::remove_file(&path).ok();
    }
}
