//! Drawing a [`State`] into a ratatui buffer: a header with the run's numbers, the field being
//! consumed with robots, trails and links, a table of robots and, with `--robot I`, what robot I
//! believes. Everything reads as plain text too (shading characters, ids, marks), so a tmux
//! capture or `--dump` shows the same picture without colours.
//!
//! Symbols: unconsumed value `·░▒▓█` (low to high), consumed ` `, nodata `/`, trail `•`, link
//! `~`, robot its id, a failed robot `x` and its id.

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph, Widget};

use super::state::{Map, State};
use marlas_shared::Cell;
use marlas_shared::view::NODATA_LEVEL;

const RAMP: [&str; 5] = ["·", "░", "▒", "▓", "█"];
const COLOURS: [Color; 6] = [Color::Red, Color::Green, Color::Yellow, Color::Blue, Color::Magenta, Color::Cyan];

/// Draws the whole view into `area` of `buf`.
pub fn render(state: &State, area: Rect, buf: &mut Buffer) {
    let [head, body] = Layout::vertical([Constraint::Length(2), Constraint::Min(0)]).areas(area);
    Paragraph::new(header(state)).render(head, buf);
    let side_w = 40.min(body.width / 2);
    let [left, side] = Layout::horizontal([Constraint::Min(0), Constraint::Length(side_w)]).areas(body);
    let title = format!(
        " field ({}) ",
        state.map.as_ref().map_or("waiting for a keyframe".into(), |m| format!("{}x{}", m.h, m.w))
    );
    let block = Block::bordered().title(title);
    let inner = block.inner(left);
    block.render(left, buf);
    if let Some(map) = &state.map {
        paint_field(map, inner, buf);
        paint_links(state, map, inner, buf);
        paint_robots(state, map, inner, buf);
    }
    match state.belief_robot {
        Some(robot) => {
            let rows = (state.robots.len() as u16 + 4).min(side.height / 2);
            let [table, belief] = Layout::vertical([Constraint::Length(rows), Constraint::Min(0)]).areas(side);
            robots_table(state, table, buf);
            belief_view(state, robot, belief, buf);
        }
        None => robots_table(state, side, buf),
    }
}

fn header(s: &State) -> Vec<Line<'static>> {
    let tick = match s.tick {
        Some(t) => format!("tick {}/{}", t + 1, s.horizon),
        None => "waiting for the run's first frame".to_string(),
    };
    let rate = s.ticks_per_second.map_or("- ticks/s".to_string(), |r| format!("{r:.1} ticks/s"));
    let end = if s.ended() { " ENDED" } else { "" };
    let first = format!(
        "{tick}{end}  {rate}  reward {:.2}  collected {:.2}  active {}/{}  run {}",
        s.discounted_total,
        s.collected_total,
        s.active(),
        s.robots.len(),
        s.run,
    );
    let mut second = "·░▒▓█ value  ' ' consumed  / nodata  • trail  ~ link  x failed  q quits".to_string();
    if s.missed_frames + s.refused > 0 {
        second += &format!("  ({} frames missed, {} refused)", s.missed_frames, s.refused);
    }
    vec![Line::styled(first, Style::new().add_modifier(Modifier::BOLD)), Line::raw(second)]
}

/// How grid cells map to screen cells in `area`: 2 columns a cell where there is room.
#[derive(Debug, Clone, Copy)]
pub struct Scale {
    area: Rect,
    h: usize,
    w: usize,
    cw: u16,
    cols: u16,
    rows: u16,
}

impl Scale {
    pub fn new(area: Rect, h: usize, w: usize) -> Self {
        let cw = if usize::from(area.width) >= 2 * w { 2 } else { 1 };
        let cols = (area.width / cw).min(w.min(usize::from(u16::MAX)) as u16);
        let rows = area.height.min(h.min(usize::from(u16::MAX)) as u16);
        Self { area, h, w, cw, cols, rows }
    }

    /// The grid cell shown at screen column `x`, row `y` of the map (0-based in the area).
    fn cell_at(&self, x: u16, y: u16) -> usize {
        let col = usize::from(x) * self.w / usize::from(self.cols.max(1));
        let row = usize::from(y) * self.h / usize::from(self.rows.max(1));
        row * self.w + col
    }

    /// The screen position (left column, row) of a grid cell.
    pub fn pos(&self, c: Cell) -> (u16, u16) {
        let x = usize::from(c.col) * usize::from(self.cols) / self.w.max(1);
        let y = usize::from(c.row) * usize::from(self.rows) / self.h.max(1);
        (self.area.x + x as u16 * self.cw, self.area.y + y as u16)
    }
}

fn paint_field(map: &Map, area: Rect, buf: &mut Buffer) {
    let s = Scale::new(area, map.h, map.w);
    for y in 0..s.rows {
        for x in 0..s.cols {
            let k = s.cell_at(x, y);
            let level = map.levels[k];
            let (sym, style) = if level == NODATA_LEVEL {
                ("/", Style::new().fg(Color::DarkGray))
            } else if map.consumed[k] {
                (" ", Style::new())
            } else {
                let shade = 80 + (u16::from(level) * 175 / 254) as u8;
                (RAMP[usize::from(level) * RAMP.len() / 255], Style::new().fg(Color::Rgb(shade / 3, shade, shade / 2)))
            };
            for dx in 0..s.cw {
                put(buf, area.x + x * s.cw + dx, area.y + y, sym, style);
            }
        }
    }
}

fn put(buf: &mut Buffer, x: u16, y: u16, sym: &str, style: Style) {
    if let Some(c) = buf.cell_mut((x, y)) {
        c.set_symbol(sym).set_style(style);
    }
}

fn paint_links(state: &State, map: &Map, area: Rect, buf: &mut Buffer) {
    let s = Scale::new(area, map.h, map.w);
    let style = Style::new().fg(Color::Cyan);
    for &(a, b) in &state.links {
        let (Some(ra), Some(rb)) = (state.robots.get(usize::from(a)), state.robots.get(usize::from(b))) else {
            continue;
        };
        let (p, q) = (s.pos(ra.cell), s.pos(rb.cell));
        let steps = p.0.abs_diff(q.0).max(p.1.abs_diff(q.1));
        for i in 1..steps {
            let lerp = |u: u16, v: u16| {
                (f64::from(u) + (f64::from(v) - f64::from(u)) * f64::from(i) / f64::from(steps)).round() as u16
            };
            put(buf, lerp(p.0, q.0), lerp(p.1, q.1), "~", style);
        }
    }
}

fn paint_robots(state: &State, map: &Map, area: Rect, buf: &mut Buffer) {
    let s = Scale::new(area, map.h, map.w);
    for (i, r) in state.robots.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        for &c in r.trail.iter().filter(|&&c| map.contains(c) && c != r.cell) {
            let (x, y) = s.pos(c);
            put(buf, x, y, "•", Style::new().fg(colour));
        }
    }
    for (i, r) in state.robots.iter().enumerate().filter(|(_, r)| map.contains(r.cell)) {
        let (x, y) = s.pos(r.cell);
        let (label, style) = robot_label(i, r.failed_at.is_some(), s.cw);
        for (dx, ch) in label.chars().enumerate() {
            put(buf, x + dx as u16, y, &ch.to_string(), style);
        }
    }
}

/// What marks robot `i` on the map, `width` characters wide: its id, or `x` and its id.
pub fn robot_label(i: usize, failed: bool, width: u16) -> (String, Style) {
    let id = if width >= 2 { format!("{:>2}", i % 100) } else { (i % 10).to_string() };
    if failed {
        let label = if width >= 2 { format!("x{}", i % 10) } else { "x".into() };
        (label, Style::new().fg(Color::White).bg(Color::Red).add_modifier(Modifier::BOLD))
    } else {
        (id, Style::new().fg(Color::Black).bg(COLOURS[i % COLOURS.len()]).add_modifier(Modifier::BOLD))
    }
}

fn robots_table(state: &State, area: Rect, buf: &mut Buffer) {
    let mut lines = vec![Line::raw(" id  cell      collected  state")];
    for (i, r) in state.robots.iter().enumerate() {
        let st = r.failed_at.map_or("active".to_string(), |t| format!("FAILED@{t}"));
        let cell = format!("({},{})", r.cell.row, r.cell.col);
        let text = format!("{i:>3}  {cell:<9} {:>9.2}  {st}", r.collected);
        let style = if r.failed_at.is_some() {
            Style::new().fg(Color::Red)
        } else {
            Style::new().fg(COLOURS[i % COLOURS.len()])
        };
        lines.push(Line::styled(text, style));
    }
    let links: Vec<String> = state.links.iter().map(|(a, b)| format!("{a}-{b}")).collect();
    lines.push(Line::raw(format!(" links: {}", if links.is_empty() { "none".into() } else { links.join(" ") })));
    Paragraph::new(lines).block(Block::bordered().title(" robots ")).render(area, buf);
}

fn belief_view(state: &State, robot: u16, area: Rect, buf: &mut Buffer) {
    let block = Block::bordered().title(format!(" robot {robot} believes "));
    let inner = block.inner(area);
    block.render(area, buf);
    let Some(b) = &state.belief else {
        let text = vec![Line::raw("no beliefs yet: the run must be"), Line::raw("started with --debug-beliefs")];
        Paragraph::new(text).render(inner, buf);
        return;
    };
    let (h, w) = (usize::from(b.h), usize::from(b.w));
    let map = Map { h, w, levels: b.levels.clone(), consumed: vec![false; h * w] };
    paint_field(&map, inner, buf);
    let s = Scale::new(inner, h, w);
    for &(mate, cell, p) in &b.teammates {
        let (x, y) = s.pos(cell);
        let sym = if p >= 0.5 { "?" } else { "¿" };
        put(buf, x, y, &(mate % 10).to_string(), Style::new().fg(Color::Black).bg(Color::White));
        put(buf, x + 1, y, sym, Style::new().fg(Color::White));
    }
    if let Some(me) = state.robots.get(usize::from(robot)).filter(|r| map.contains(r.cell)) {
        let (x, y) = s.pos(me.cell);
        put(buf, x, y, "@", Style::new().fg(Color::Black).bg(Color::Yellow));
    }
}

/// The buffer as plain text lines, trailing blanks trimmed (what `--dump` prints).
pub fn text(buf: &Buffer) -> Vec<String> {
    let a = buf.area;
    (a.y..a.y + a.height)
        .map(|y| (a.x..a.x + a.width).map(|x| buf[(x, y)].symbol()).collect::<String>().trim_end().to_string())
        .collect()
}

#[cfg(test)]
#[path = "draw_tests.rs"]
mod tests;
