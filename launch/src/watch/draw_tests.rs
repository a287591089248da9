use marlas_shared::view::{KeyFrame, ViewFrame};
use ratatui::Terminal;
use ratatui::backend::TestBackend;

use super::*;

fn state() -> State {
    let mut s = State::new("demo", None);
    let positions = vec![Cell::new(1, 2), Cell::new(3, 7), Cell::new(6, 0)];
    let frame = ViewFrame {
        tick: 56,
        horizon: 200,
        positions: positions.clone(),
        failed_at: vec![None, Some(40), None],
        links: vec![(0, 2)],
        collected: vec![4.25, 1.5, 3.0],
        discounted_total: 10.52,
        collected_total: 8.75,
        key: Some(KeyFrame {
            h: 8,
            w: 10,
            levels: (0..80).map(|k| if k == 79 { NODATA_LEVEL } else { (k * 3) as u8 }).collect(),
            consumed: vec![0; 10],
            trails: vec![
                vec![Cell::new(0, 0), Cell::new(0, 1), Cell::new(1, 2)],
                vec![Cell::new(3, 7)],
                vec![Cell::new(6, 0)],
            ],
        }),
    };
    s.apply(frame).unwrap();
    s.ticks_per_second = Some(12.5);
    s
}

fn draw(s: &State, w: u16, h: u16) -> Buffer {
    let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
    t.draw(|f| render(s, f.area(), f.buffer_mut())).unwrap();
    t.backend().buffer().clone()
}

#[test]
fn the_header_shows_tick_rate_and_reward() {
    let buf = draw(&state(), 100, 20);
    let lines = text(&buf);
    assert_eq!(lines[0], "tick 57/200  12.5 ticks/s  reward 10.52  collected 8.75  active 2/3  run demo");
    assert!(lines[1].contains("x failed"), "{}", lines[1]);
}

#[test]
fn robots_are_drawn_at_their_cells_and_the_failed_one_is_marked() {
    let s = state();
    let buf = draw(&s, 100, 20);
    // The map's inner area starts below the header (2 lines) and the border (1), right of the
    // border: cell (row, col) is at x = 1 + 2 col, y = 3 + row with 2 columns a cell.
    let at = |c: Cell| -> String {
        let (x, y) = (1 + 2 * c.col, 3 + c.row);
        format!("{}{}", buf[(x, y)].symbol(), buf[(x + 1, y)].symbol())
    };
    assert_eq!(at(Cell::new(1, 2)), " 0");
    assert_eq!(at(Cell::new(3, 7)), "x1", "robot 1 failed at tick 40");
    assert_eq!(at(Cell::new(6, 0)), " 2");
    assert_eq!(buf[(1 + 2, 3)].symbol(), "•", "robot 0's trail");
    assert_eq!(buf[(1 + 2 * 9, 3 + 7)].symbol(), "/", "the nodata cell");
    assert_eq!(at(Cell::new(7, 8)), "██", "an unconsumed high cell");
    // The link 0-2 runs between their cells.
    assert!((4..9).any(|y| buf[(1 + 2, y)].symbol() == "~" || buf[(2 + 2, y)].symbol() == "~"), "no link drawn");
    let all = text(&buf).join("\n");
    assert!(all.contains("FAILED@40") && all.contains("4.25") && all.contains("links: 0-2"), "{all}");
}

#[test]
fn a_small_terminal_and_a_missing_map_do_not_panic() {
    let mut s = State::new("r", Some(1));
    for (w, h) in [(1, 1), (10, 3), (30, 8)] {
        draw(&s, w, h);
    }
    s = state();
    s.belief_robot = Some(2);
    for (w, h) in [(1, 1), (12, 5), (40, 12), (120, 40)] {
        draw(&s, w, h);
    }
    let all = text(&draw(&s, 120, 40)).join("\n");
    assert!(all.contains("robot 2 believes") && all.contains("--debug-beliefs"), "{all}");
}
