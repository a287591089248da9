use super::*;

fn flat(grid: Grid, v: f32) -> Vec<f32> {
    vec![v; grid.cells()]
}

#[test]
fn heads_for_the_best_three_step_value() {
    let g = Grid::new(12, 12);
    let mut f = flat(g, 0.01);
    // A rich cell three steps east beats a modest neighbour to the west.
    f[g.index(Cell::new(5, 8))] = 1.0;
    f[g.index(Cell::new(5, 4))] = 0.2;
    // Every shortest way there (E, NE or SE first) scores the same.
    let a = plan(&Walls::none(g), &f, Cell::new(5, 5), 0, std::iter::empty(), 3, 0.9, &mut Scratch::default());
    assert_eq!(a.map(|a| a.delta().1), Some(1), "{a:?}");
    // Depth 1 sees only the neighbour.
    let a = plan(&Walls::none(g), &f, Cell::new(5, 5), 0, std::iter::empty(), 1, 0.9, &mut Scratch::default());
    assert_eq!(a, Some(Action::W));
}

#[test]
fn first_values_score_each_first_move_as_plan_scores_sequences() {
    let g = Grid::new(12, 12);
    let mut f = flat(g, 0.0);
    f[g.index(Cell::new(5, 6))] = 1.0; // one step east
    f[g.index(Cell::new(5, 3))] = 0.5; // two steps west
    let walls = Walls::none(g);
    let own = Cell::new(5, 5);
    let v = first_values(&walls, &f, own, 0, std::iter::empty(), 2, 0.9, &mut Scratch::default());
    // East collects 1 at once; west collects 0.5 one step later; the others reach one of them
    // on the second step at best.
    assert!((v[Action::E.index()] - 1.0).abs() < 1e-12, "{v:?}");
    assert!((v[Action::W.index()] - 0.45).abs() < 1e-12, "{v:?}");
    assert!((v[Action::NE.index()] - 0.9).abs() < 1e-12, "{v:?}");
    let planned = plan(&walls, &f, own, 0, std::iter::empty(), 2, 0.9, &mut Scratch::default());
    assert_eq!(planned, Some(Action::E));
}

#[test]
fn yields_cells_a_teammate_reaches_first() {
    let g = Grid::new(12, 12);
    let mut f = flat(g, 0.0);
    f[g.index(Cell::new(5, 7))] = 1.0; // two steps east of us
    f[g.index(Cell::new(5, 3))] = 0.6; // two steps west
    // A teammate sits right next to the eastern prize, certain.
    let mut mate = flat(g, 0.0);
    mate[g.index(Cell::new(5, 8))] = 1.0;
    let east = |a: Option<Action>| a.map(|a| a.delta().1);
    let alone = plan(&Walls::none(g), &f, Cell::new(5, 5), 1, std::iter::empty(), 2, 0.9, &mut Scratch::default());
    assert_eq!(east(alone), Some(1));
    let (rows, cols) = window(g, Cell::new(5, 5), 2);
    let mate: Vec<f32> = rows.flat_map(|r| cols.clone().map(move |c| (r, c))).map(|(r, c)| mate[r * g.w + c]).collect();
    let with_mate = |f: &[f32]| {
        let mates = [(0u16, &mate[..])].into_iter();
        plan(&Walls::none(g), f, Cell::new(5, 5), 1, mates, 2, 0.9, &mut Scratch::default())
    };
    // A lower-id teammate one step from the prize: at it at step 1 with 1/8, at step 2 (the tie,
    // which it wins) with 4/64, so free = 0.8125 and the prize is worth 0.8125 > 0.6.
    assert_eq!(east(with_mate(&f)), Some(1));
    f[g.index(Cell::new(5, 3))] = 0.85;
    assert_eq!(east(with_mate(&f)), Some(-1), "0.8125 left of the eastern prize is less than the western 0.85");
}

#[test]
fn a_consumed_neighbourhood_heads_for_the_nearest_value() {
    let g = Grid::new(20, 20);
    let mut f = flat(g, 0.0);
    f[g.index(Cell::new(5, 15))] = 0.5; // ten steps east, beyond depth 3
    let a = plan(&Walls::none(g), &f, Cell::new(5, 5), 0, std::iter::empty(), 3, 0.9, &mut Scratch::default());
    assert_eq!(a, Some(Action::E));
    assert_eq!(
        plan(&Walls::none(g), &flat(g, 0.0), Cell::new(5, 5), 0, std::iter::empty(), 3, 0.9, &mut Scratch::default()),
        None
    );
}

#[test]
fn robots_sharing_a_cell_on_a_flat_map_fan_out() {
    let g = Grid::new(30, 30);
    let f = flat(g, 1.0);
    let firsts: Vec<Option<Action>> = (0..4u16)
        .map(|me| plan(&Walls::none(g), &f, Cell::new(15, 15), me, std::iter::empty(), 2, 0.9, &mut Scratch::default()))
        .collect();
    let mut distinct = firsts.clone();
    distinct.sort_by_key(|a| a.map(Action::index));
    distinct.dedup();
    assert_eq!(distinct.len(), 4, "{firsts:?}");
}

#[test]
fn the_window_prediction_is_the_full_random_walk_near_the_robot() {
    // Mass far from the robot must not change free() near it; mass near it must.
    let g = Grid::new(25, 25);
    let own = Cell::new(12, 12);
    let win = Window::around(g, own, 6);
    let (rows, cols) = window(g, own, 3);
    assert_eq!((rows.clone(), cols.clone()), (win.r0..win.r1, win.c0..win.c1));
    let local = |full: &[f32]| -> Vec<f32> {
        rows.clone().flat_map(|r| cols.clone().map(move |c| (r, c))).map(|(r, c)| full[r * g.w + c]).collect()
    };
    let mut far = flat(g, 0.0);
    far[g.index(Cell::new(0, 0))] = 1.0;
    let far = local(&far);
    let mut s = Scratch::default();
    moves(&Walls::none(g), &win, &mut s.moves);
    let at = win.local(own).unwrap();
    free_map(&win, at, false, 1, [(0u16, &far[..])].into_iter(), 3, &mut s);
    assert!(s.free.iter().all(|&v| v == 1.0));
    let mut near = flat(g, 0.0);
    near[g.index(Cell::new(12, 14))] = 1.0;
    let near = local(&near);
    free_map(&win, at, false, 1, [(0u16, &near[..])].into_iter(), 3, &mut s);
    let n = win.cells();
    let x = win.local(Cell::new(12, 13)).unwrap();
    // Lower id: at (12, 13) at step 1 with probability 1/8.
    assert!((s.free[x] - (1.0 - 0.125)).abs() < 1e-12);
    assert!(s.free[n + x] < s.free[x]);
}

#[test]
fn a_kept_move_table_scores_as_a_fresh_one_at_edges_corners_and_inside() {
    let g = Grid::new(20, 17);
    let walls = Walls::none(g);
    let fhat: Vec<f32> = (0..g.cells()).map(|k| ((k * 7919) % 101) as f32 / 100.0).collect();
    let mate: Vec<f32> = vec![0.01; 13 * 13];
    let mut kept = Scratch::default();
    for k in 0..g.cells() {
        let own = g.cell_of((k * 37) % g.cells());
        let (rows, cols) = window(g, own, 3);
        let belief = &mate[..rows.len() * cols.len()];
        let run = |s: &mut Scratch| first_values(&walls, &fhat, own, 1, [(0u16, belief)].into_iter(), 3, 0.9, s);
        let (a, b) = (run(&mut kept), run(&mut Scratch::default()));
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "at {own:?}");
    }
}

#[test]
fn the_gather_step_gives_the_scatter_steps_bits_where_it_is_read() {
    let g = Grid::new(30, 30);
    let own = Cell::new(14, 15);
    let win = Window::around(g, own, 6);
    let mut to = Vec::new();
    moves(&Walls::none(g), &win, &mut to);
    let at = win.local(own).unwrap();
    let q: Vec<f64> = (0..win.cells()).map(|k| if k % 5 == 0 { 0.0 } else { ((k * 31) % 17) as f64 * 0.013 }).collect();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for radius in [3, 4, 5] {
        let (rows, cols) = win.within(at, radius);
        gather_step(&q, &mut a, win.width(), rows.clone(), cols.clone());
        let (sr, sc) = win.within(at, radius + 1);
        step(&to, &q, &mut b, win.width(), sr, sc);
        for r in rows {
            for c in cols.clone() {
                let x = r * win.width() + c;
                assert_eq!(a[x].to_bits(), b[x].to_bits(), "radius {radius}, cell {r},{c}");
            }
        }
    }
}
