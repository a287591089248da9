//! The support-window filter against the rules of the model and against the reference filter.

use marlas_shared::rng::{Stream, stream};
use rand::Rng as _;

use super::reference;
use super::*;

fn sum(b: &Belief) -> f32 {
    b.p().iter().sum()
}

fn l1(a: &[f32], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(&x, &y)| (f64::from(x) - f64::from(y)).abs()).sum()
}

/// Every cell outside the support box is exactly zero.
fn zero_outside_support(grid: Grid, b: &Belief, p: &[f32]) -> bool {
    let (rows, cols) = b.support();
    (0..grid.cells()).all(|k| (rows.contains(&(k / grid.w)) && cols.contains(&(k % grid.w))) || p[k] == 0.0)
}

#[test]
fn interior_point_spreads_to_eight_neighbours() {
    let g = Grid::new(5, 5);
    let mut b = Belief::point(g, Cell::new(2, 2));
    b.action_update(g, &mut Scratch::default());
    for r in 0..5 {
        for c in 0..5 {
            let v = b.p()[r * 5 + c];
            let expect =
                if (r, c) != (2, 2) && (r as i32 - 2).abs() <= 1 && (c as i32 - 2).abs() <= 1 { 0.125 } else { 0.0 };
            assert!((v - expect).abs() < 1e-6, "cell ({r},{c}) = {v}");
        }
    }
    assert_eq!(b.support(), (1..4, 1..4));
}

#[test]
fn corner_point_follows_the_clamp_rule() {
    // From (0,0): N, NW, W stay; NE->(0,1); E->(0,1); SE->(1,1); S->(1,0); SW->(1,0).
    let g = Grid::new(3, 3);
    let mut b = Belief::point(g, Cell::new(0, 0));
    b.action_update(g, &mut Scratch::default());
    let expect = [3.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 0.0].map(|x: f32| x / 8.0);
    for (k, (&got, &want)) in b.p().iter().zip(&expect).enumerate() {
        assert!((got - want).abs() < 1e-6, "index {k}: {got} vs {want}");
    }
    // Matches moving the point with Grid::step for every action.
    let mut direct = [0.0f32; 9];
    for a in marlas_shared::Action::ALL {
        direct[g.index(g.step(Cell::new(0, 0), a))] += 0.125;
    }
    assert_eq!(direct.map(|x| (x * 8.0) as i32), expect.map(|x| (x * 8.0).round() as i32));
    assert_eq!(b.support(), (0..2, 0..2));
}

#[test]
fn stays_normalised_over_many_steps() {
    let g = Grid::new(7, 4);
    let mut b = Belief::point(g, Cell::new(6, 3));
    let mut s = Scratch::default();
    for _ in 0..200 {
        b.action_update(g, &mut s);
    }
    assert!((sum(&b) - 1.0).abs() < 1e-5);
    assert!(b.p().iter().all(|&v| v >= 0.0));
    assert_eq!(b.support(), (0..7, 0..4));
}

#[test]
fn detection_collapses_and_miss_keeps_mass_outside() {
    let g = Grid::new(20, 20);
    let sensor =
        SensorModel { disk: Disk::new(3.0, g), false_positive: 0.001, false_negative: 0.05, walls: Walls::none(g) };
    let mut s = Scratch::default();
    let mut b = Belief::from_probabilities(g, vec![1.0 / 400.0; 400]);
    b.sensor_update(g, &sensor, Cell::new(10, 10), &[Cell::new(11, 10)], &mut s);
    assert!((sum(&b) - 1.0).abs() < 1e-5);
    let at = b.p()[g.index(Cell::new(11, 10))];
    assert!(at > 0.7, "a detection should hold most of the mass, got {at}");

    // No detection: the disk's cells lose mass but keep some (false negatives), the rest
    // of the map gains it.
    let mut b = Belief::from_probabilities(g, vec![1.0 / 400.0; 400]);
    b.sensor_update(g, &sensor, Cell::new(10, 10), &[], &mut s);
    let inside = b.p()[g.index(Cell::new(10, 10))];
    let outside = b.p()[g.index(Cell::new(0, 0))];
    assert!(inside > 0.0 && inside < outside);
    let ratio = inside / outside;
    assert!((ratio - (0.05 / 0.999) as f32).abs() < 1e-4, "ratio {ratio}");
    assert!((sum(&b) - 1.0).abs() < 1e-5);
}

#[test]
fn snapshots_restore_bit_for_bit_and_collapse_clears_the_old_support() {
    let g = Grid::new(12, 9);
    let mut s = Scratch::default();
    let mut b = Belief::point(g, Cell::new(3, 2));
    for _ in 0..4 {
        b.action_update(g, &mut s);
    }
    let mut snap = Snapshot::default();
    b.save(&mut snap);
    let mut c = Belief::point(g, Cell::new(11, 8));
    c.restore(g, &snap);
    assert_eq!(c.p(), b.p());
    assert_eq!(c.support(), b.support());
    c.collapse(g, Cell::new(0, 0));
    assert_eq!(c.p(), Belief::point(g, Cell::new(0, 0)).p());
}

/// Bound on the L1 distance between this filter and the reference after `STEPS` steps. Both work
/// in f32 (one unit in the last place at p = 0.5 is 6e-8, so 1e-9 is below what either can
/// represent); the difference is the reference's extra normalisation and its sequential sums.
const TOLERANCE_L1: f64 = 1e-5;
const STEPS: usize = 300;

/// One random scenario: an observer walking about, a teammate walking about, detections with the
/// sensor's rates, and now and then an exact fix (collapse). Returns the largest L1 gap seen.
fn compare_with_reference(h: usize, w: usize, radius: f64, seed: u64) -> f64 {
    let g = Grid::new(h, w);
    let sensor =
        SensorModel { disk: Disk::new(radius, g), false_positive: 0.001, false_negative: 0.05, walls: Walls::none(g) };
    let mut rng = stream(seed, Stream::Robot(0));
    let cell =
        |rng: &mut marlas_shared::rng::Rng| Cell::new(rng.random_range(0..h) as u16, rng.random_range(0..w) as u16);
    let (mut own, mut mate) = (cell(&mut rng), cell(&mut rng));
    let mut new = Belief::point(g, mate);
    let mut old = reference::Belief::point(g, mate);
    let (mut s, mut rs) = (Scratch::default(), reference::Scratch::default());
    let mut worst = 0.0f64;
    for t in 0..STEPS {
        own = g.step(own, marlas_shared::Action::ALL[rng.random_range(0..8)]);
        mate = g.step(mate, marlas_shared::Action::ALL[rng.random_range(0..8)]);
        let mut detected = Vec::new();
        if sensor.disk.covers(own, mate) && rng.random::<f64>() > sensor.false_negative {
            detected.push(mate);
        }
        if rng.random::<f64>() < 0.02 {
            detected.push(cell(&mut rng)); // a false positive (ignored when outside the disk)
        }
        new.step(g, &sensor, t > 0, own, &detected, &mut s);
        if t > 0 {
            old.action_update(g, &mut rs);
        }
        old.sensor_update(g, &sensor, own, &detected, &mut rs);
        assert!(zero_outside_support(g, &new, &new.p()), "{h}x{w} seed {seed} tick {t}: mass outside support");
        assert!(zero_outside_support(g, &new, &old.p), "{h}x{w} seed {seed} tick {t}: support too small");
        worst = worst.max(l1(&new.p(), &old.p));
        if rng.random::<f64>() < 0.03 {
            new.collapse(g, mate);
            old.collapse(g, mate);
        }
    }
    worst
}

#[test]
fn matches_the_reference_filter_within_the_documented_tolerance() {
    let cases = [(1, 1, 2.0), (1, 9, 2.0), (8, 1, 3.0), (7, 4, 1.5), (20, 20, 3.0), (33, 17, 10.0), (80, 80, 10.0)];
    let mut worst = 0.0f64;
    for (i, &(h, w, radius)) in cases.iter().enumerate() {
        for seed in 0..3 {
            let gap = compare_with_reference(h, w, radius, 10 * i as u64 + seed);
            assert!(gap <= TOLERANCE_L1, "{h}x{w} seed {seed}: L1 gap {gap:e} above {TOLERANCE_L1:e}");
            worst = worst.max(gap);
        }
    }
    eprintln!("largest L1 gap to the reference filter: {worst:e}");
}

#[test]
fn all_mass_ruled_out_falls_back_to_uniform() {
    // With fn = 0 a miss on every cell that can hold mass leaves nothing: uniform ignorance.
    let g = Grid::new(4, 4);
    let sensor =
        SensorModel { disk: Disk::new(2.0, g), false_positive: 0.001, false_negative: 0.0, walls: Walls::none(g) };
    let mut b = Belief::point(g, Cell::new(1, 1));
    b.sensor_update(g, &sensor, Cell::new(1, 1), &[], &mut Scratch::default());
    assert!(b.p().iter().all(|&v| v == 1.0 / 16.0));
    assert_eq!(b.support(), (0..4, 0..4));
}

#[test]
fn the_walk_never_enters_a_wall() {
    // 3x3 with the centre column walled except the bottom cell.
    let nodata = vec![false, true, false, false, true, false, false, false, false];
    let f = marlas_shared::field::Field::with_nodata(3, 3, vec![1.0; 9], nodata).unwrap();
    let walls = Walls::of(&f);
    let mut b = Belief::point(walls.grid(), Cell::new(0, 0));
    let mut s = Scratch::default();
    b.action_update_walls(&walls, &mut s);
    // From (0,0): N, NE (wall), E (wall), SE (wall), W, NW stay; S and SW reach (1,0).
    assert!((b.p()[0] - 6.0 / 8.0).abs() < 1e-6 && (b.p()[3] - 2.0 / 8.0).abs() < 1e-6, "{:?}", b.p());
    for _ in 0..50 {
        b.action_update_walls(&walls, &mut s);
    }
    assert_eq!((b.p()[1], b.p()[4]), (0.0, 0.0));
    assert!((sum(&b) - 1.0).abs() < 1e-5);
    assert!(b.p()[2] > 0.0, "mass goes round through the gap");
    // Without walls it is the separable update.
    let (mut x, mut y) =
        (Belief::point(Grid::new(4, 5), Cell::new(1, 1)), Belief::point(Grid::new(4, 5), Cell::new(1, 1)));
    x.action_update(Grid::new(4, 5), &mut s);
    y.action_update_walls(&Walls::none(Grid::new(4, 5)), &mut s);
    assert!(x.p().iter().zip(y.p()).all(|(a, b)| (a - b).abs() < 1e-6));
}

/// The step before the passes were fused: prediction, sensing and normalisation one after another.
fn separate_step(b: &mut Belief, g: Grid, sensor: &SensorModel, own: Cell, detected: &[Cell], s: &mut Scratch) {
    b.predict(g, s);
    b.sense(g, sensor, own, detected, s);
    b.normalise(g);
}

#[test]
fn fused_step_equals_the_separate_passes_bit_for_bit() {
    for (i, &(h, w, radius)) in
        [(1, 1, 2.0), (1, 9, 2.0), (8, 1, 3.0), (2, 2, 1.0), (7, 4, 1.5), (33, 17, 10.0), (40, 40, 6.0)]
            .iter()
            .enumerate()
    {
        let g = Grid::new(h, w);
        let sensor = SensorModel {
            disk: Disk::new(radius, g),
            false_positive: 0.001,
            false_negative: 0.05,
            walls: Walls::none(g),
        };
        let mut rng = stream(i as u64, Stream::Robot(3));
        let cell =
            |rng: &mut marlas_shared::rng::Rng| Cell::new(rng.random_range(0..h) as u16, rng.random_range(0..w) as u16);
        let mut own = cell(&mut rng);
        let start = cell(&mut rng);
        let (mut fused, mut separate) = (Belief::point(g, start), Belief::point(g, start));
        let (mut s1, mut s2) = (Scratch::default(), Scratch::default());
        for t in 0..150 {
            own = g.step(own, marlas_shared::Action::ALL[rng.random_range(0..8)]);
            // Detections inside and outside the disk, duplicates included.
            let detected: Vec<Cell> = (0..rng.random_range(0..3)).map(|_| cell(&mut rng)).chain([own]).collect();
            fused.step_deferred(g, &sensor, true, own, &detected, &mut s1);
            let mut slot = vec![0.0f32; g.cells()];
            fused.settle_into(&mut slot);
            separate_step(&mut separate, g, &sensor, own, &detected, &mut s2);
            let bits = |p: &[f32]| p.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&fused.p()), bits(&separate.p()), "{h}x{w} tick {t}");
            assert_eq!(bits(&slot), bits(&separate.p()), "{h}x{w} tick {t}: the slot holds the belief");
            assert_eq!(fused.support(), separate.support());
            if rng.random::<f64>() < 0.05 {
                let c = cell(&mut rng);
                fused.collapse(g, c);
                separate.collapse(g, c);
            }
        }
    }
}

#[test]
fn a_belief_is_stored_on_a_frame_around_its_support() {
    let g = Grid::new(200, 300);
    let sensor =
        SensorModel { disk: Disk::new(3.0, g), false_positive: 0.001, false_negative: 0.05, walls: Walls::none(g) };
    let mut s = Scratch::default();
    let mut b = Belief::point(g, Cell::new(100, 150));
    let margin = |b: &Belief| {
        let (rows, cols) = b.support();
        (rows.len() + 2 * (FRAME_MARGIN + 2)) * (cols.len() + 2 * (FRAME_MARGIN + 2))
    };
    for t in 0..30 {
        b.step(g, &sensor, t > 0, Cell::new(0, 0), &[], &mut s);
        assert!(b.stored_cells() <= margin(&b), "tick {t}: {} cells stored", b.stored_cells());
    }
    // 29 predictions from an interior cell: a 59x59 support, nowhere near the 60 000 cells.
    assert_eq!(b.support_cells(), 59 * 59);
    assert!((sum(&b) - 1.0).abs() < 1e-5);
    // A collapse far away moves the belief to a small frame there.
    b.collapse(g, Cell::new(5, 5));
    assert!(b.stored_cells() <= (1 + 2 * FRAME_MARGIN).pow(2), "{}", b.stored_cells());
    assert_eq!(b.p()[g.index(Cell::new(5, 5))], 1.0);
}

#[test]
fn a_window_of_a_belief_is_the_full_copy_there() {
    let g = Grid::new(40, 30);
    let mut p = vec![0.0f32; g.cells()];
    for (k, v) in p.iter_mut().enumerate() {
        let (r, c) = (k / g.w, k % g.w);
        if (10..20).contains(&r) && (5..12).contains(&c) {
            *v = (1 + r * 31 + c) as f32;
        }
    }
    let b = Belief::from_probabilities(g, p.clone());
    let mut out = Vec::new();
    // Inside the frame, across its edge, and wholly outside it.
    for (rows, cols) in [(12..16, 6..9), (0..40, 0..30), (15..25, 10..20), (30..40, 20..30), (0..3, 0..3)] {
        b.window_into(rows.clone(), cols.clone(), &mut out);
        let want: Vec<f32> =
            rows.clone().flat_map(|r| cols.clone().map(move |c| (r, c))).map(|(r, c)| p[r * g.w + c]).collect();
        assert_eq!(out, want, "rows {rows:?} cols {cols:?}");
    }
    Belief::default().window_into(0..2, 0..2, &mut out);
    assert_eq!(out, vec![0.0; 4]);
}
