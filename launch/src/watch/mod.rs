//! `marlas watch`: a live terminal view of a running team. It joins the run's Zenoh network like
//! any outside client, subscribes to the coordinator's view stream (`marlas_shared::view`), the
//! coordinator's liveliness token and, with `--robot I`, robot I's opt-in belief stream, and
//! never publishes: the run's lockstep never waits for it (the streams drop frames a slow
//! watcher cannot take). It exits when the run's last tick arrives, when the coordinator leaves,
//! or when nothing arrives for `--timeout-ms`.
//!
//! Authenticated runs: `marlas run` writes the read-only `watch` user's line to
//! `<out>/watch.credentials` (mode 0600) and prints the command to use.

pub mod draw;
pub mod state;

use std::collections::VecDeque;
use std::io::Write;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use ratatui::buffer::Buffer;
use ratatui::layout::Rect;

use marlas_shared::net::{self, ConnectArgs, Defaults, Member, Mode};
use marlas_shared::protocol::decode;
use marlas_shared::view::{BeliefFrame, ViewFrame};
use marlas_shared::{RobotId, auth};

use self::state::State;

#[derive(Debug, Clone, Args)]
pub struct WatchArgs {
    /// The run's name (`marlas run --name`, or the name it prints)
    #[arg(long)]
    pub run: String,
    /// Also show what this robot believes (the run must be started with --debug-beliefs)
    #[arg(long, value_name = "I")]
    pub robot: Option<RobotId>,
    /// Print plain text frames to standard output instead of drawing on the terminal
    #[arg(long)]
    pub dump: bool,
    /// Stop after this many frames
    #[arg(long, value_name = "N")]
    pub frames: Option<u64>,
    /// Size of a dumped frame in characters, HxW (rows x columns, as every --size)
    #[arg(long, default_value = "34x100", value_name = "HxW", value_parser = parse_size)]
    pub size: (u16, u16),
    /// Give up (exit 1) when nothing arrives for this long
    #[arg(long, default_value_t = 10_000)]
    pub timeout_ms: u64,
    /// On the terminal, keep the last frame this long after the run ends
    #[arg(long, default_value_t = 3000)]
    pub linger_ms: u64,
    #[command(flatten)]
    pub net: ConnectArgs,
}

/// `--size HxW`: 5 to 1000 rows of 20 to 1000 characters.
fn parse_size(s: &str) -> Result<(u16, u16), String> {
    let (h, w) = marlas_shared::grid::parse_size(s, 5..=1000, 20..=1000)?;
    Ok((h as u16, w as u16))
}

/// What the subscriptions hand the drawing loop.
enum Msg {
    View(Vec<u8>),
    Belief(Vec<u8>),
    World(bool),
}

/// How a watch ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// The run's last tick arrived.
    Finished,
    /// `--frames` frames were shown.
    Frames,
    /// The user quit.
    Quit,
}

/// Watches the run until it ends; an error when the run vanished or nothing arrived in time.
pub fn run(args: &WatchArgs) -> Result<End> {
    net::check_run_name(&args.run)?;
    let rt = net::zenoh_runtime().context("cannot start the tokio runtime")?;
    let (tx, rx) = mpsc::channel();
    let (session, subs) = rt.block_on(connect(args, tx))?;
    let result = if args.dump { dump(args, &rx) } else { interactive(args, &rx) };
    drop(subs);
    rt.block_on(net::close_bounded(session, Duration::from_millis(500)));
    result
}

/// The session's declarations, kept for the watch.
struct Subs {
    _view: zenoh::pubsub::Subscriber<()>,
    _belief: Option<zenoh::pubsub::Subscriber<()>>,
    _world: zenoh::pubsub::Subscriber<()>,
}

async fn connect(args: &WatchArgs, tx: mpsc::Sender<Msg>) -> Result<(zenoh::Session, Subs)> {
    let mut config = args.net.zenoh_config(Defaults {
        mode: Mode::Client,
        endpoint: net::DEFAULT_ENDPOINT,
        connect_timeout: Duration::from_millis(args.timeout_ms),
    })?;
    // Retry the router often: a watcher started with the run attaches before its first tick.
    let retry = "{ period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2 }";
    config
        .insert_json5("connect/retry", retry)
        .map_err(|e| anyhow::anyhow!("zenoh configuration connect/retry: {e}"))?;
    let creds = auth::Credentials::from_process(args.net.credentials.as_deref())?;
    if let Some(c) = &creds {
        c.apply_user(&mut config, auth::WATCH)?;
    }
    let endpoints =
        if args.net.connect.is_empty() { net::DEFAULT_ENDPOINT.to_string() } else { args.net.connect.join(",") };
    let session = zenoh::open(config).await.map_err(|e| {
        let hint = if creds.is_none() {
            " (an authenticated run needs --credentials <its --out folder>/watch.credentials)"
        } else {
            " (are these the credentials of this run?)"
        };
        anyhow::anyhow!("cannot reach the run at {endpoints}: {e}{hint}")
    })?;
    let z = |e: zenoh::Error| anyhow::anyhow!("cannot subscribe to run '{}': {e}", args.run);
    let send = |wrap: fn(Vec<u8>) -> Msg| {
        let tx = tx.clone();
        move |s: zenoh::sample::Sample| {
            let _ = tx.send(wrap(s.payload().to_bytes().into_owned()));
        }
    };
    let view = session.declare_subscriber(net::view(&args.run)).callback(send(Msg::View)).await.map_err(z)?;
    let belief = match args.robot {
        Some(i) => {
            Some(session.declare_subscriber(net::belief(&args.run, i)).callback(send(Msg::Belief)).await.map_err(z)?)
        }
        None => None,
    };
    let world_tx = tx.clone();
    let world = session
        .liveliness()
        .declare_subscriber(net::alive(&args.run, Member::World))
        .history(true)
        .callback(move |s| {
            let _ = world_tx.send(Msg::World(s.kind() == zenoh::sample::SampleKind::Put));
        })
        .await
        .map_err(z)?;
    Ok((session, Subs { _view: view, _belief: belief, _world: world }))
}

/// The loop both modes share: takes what arrived into the state and says when to stop.
struct Feed<'a> {
    rx: &'a mpsc::Receiver<Msg>,
    state: State,
    timeout: Duration,
    last: Instant,
    arrivals: VecDeque<(u32, Instant)>,
    world_seen: bool,
    /// Frames and bytes received: view, belief.
    received: [(u64, u64); 2],
}

enum Step {
    /// A new frame (redraw).
    Frame,
    /// Nothing new within the poll.
    Idle,
    /// The run ended (its last tick arrived).
    Ended,
}

impl<'a> Feed<'a> {
    fn new(args: &WatchArgs, rx: &'a mpsc::Receiver<Msg>) -> Self {
        Self {
            rx,
            state: State::new(&args.run, args.robot),
            timeout: Duration::from_millis(args.timeout_ms),
            last: Instant::now(),
            arrivals: VecDeque::new(),
            world_seen: false,
            received: [(0, 0); 2],
        }
    }

    /// Waits up to `poll` for what arrives next.
    fn next(&mut self, poll: Duration) -> Result<Step> {
        let msg = match self.rx.recv_timeout(poll) {
            Ok(m) => m,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if self.last.elapsed() >= self.timeout {
                    let hint =
                        if self.world_seen { "" } else { " (its coordinator was never seen: is the name right?)" };
                    bail!(
                        "nothing from run '{}' for {} ms (last tick seen: {}){hint}",
                        self.state.run,
                        self.timeout.as_millis(),
                        self.state.tick.map_or("none".into(), |t| t.to_string())
                    );
                }
                return Ok(Step::Idle);
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => bail!("the subscriptions closed"),
        };
        self.last = Instant::now();
        match msg {
            Msg::View(bytes) => {
                self.received[0] = (self.received[0].0 + 1, self.received[0].1 + bytes.len() as u64);
                let applied = decode::<ViewFrame>(&bytes).map_err(|e| e.to_string()).and_then(|f| self.state.apply(f));
                if let Err(e) = applied {
                    tracing::debug!("view frame refused: {e}");
                    return Ok(Step::Idle);
                }
                self.measure();
                Ok(if self.state.ended() { Step::Ended } else { Step::Frame })
            }
            Msg::Belief(bytes) => {
                self.received[1] = (self.received[1].0 + 1, self.received[1].1 + bytes.len() as u64);
                let applied =
                    decode::<BeliefFrame>(&bytes).map_err(|e| e.to_string()).and_then(|b| self.state.apply_belief(b));
                Ok(if applied.is_ok() { Step::Frame } else { Step::Idle })
            }
            Msg::World(true) => {
                self.world_seen = true;
                Ok(Step::Idle)
            }
            Msg::World(false) if self.state.ended() => Ok(Step::Ended),
            Msg::World(false) => bail!(
                "the coordinator of run '{}' left before the end (last tick seen: {})",
                self.state.run,
                self.state.tick.map_or("none".into(), |t| t.to_string())
            ),
        }
    }

    /// What arrived, for standard error at the end: the streams' cost in bytes.
    fn report(&self) {
        let per = |(n, b): (u64, u64)| if n == 0 { 0.0 } else { b as f64 / n as f64 };
        eprintln!(
            "watched run '{}': {} view frames ({:.0} B each on average), {} belief frames ({:.0} B each), {} missed, {} refused",
            self.state.run,
            self.received[0].0,
            per(self.received[0]),
            self.received[1].0,
            per(self.received[1]),
            self.state.missed_frames,
            self.state.refused
        );
    }

    /// Ticks per second over the last 20 frames, as they arrive here.
    fn measure(&mut self) {
        let Some(t) = self.state.tick else { return };
        self.arrivals.push_back((t, Instant::now()));
        while self.arrivals.len() > 20 {
            self.arrivals.pop_front();
        }
        if let (Some(a), Some(b)) = (self.arrivals.front(), self.arrivals.back()) {
            let secs = b.1.duration_since(a.1).as_secs_f64();
            if secs > 0.0 {
                self.state.ticks_per_second = Some(f64::from(b.0 - a.0) / secs);
            }
        }
    }
}

/// `--dump`: every frame as plain text on standard output.
fn dump(args: &WatchArgs, rx: &mpsc::Receiver<Msg>) -> Result<End> {
    let mut feed = Feed::new(args, rx);
    let (h, w) = args.size;
    let mut out = std::io::stdout().lock();
    let mut shown = 0u64;
    loop {
        let step = feed.next(Duration::from_millis(50))?;
        if matches!(step, Step::Idle) {
            continue;
        }
        let mut buf = Buffer::empty(Rect::new(0, 0, w, h));
        draw::render(&feed.state, buf.area, &mut buf);
        let tick = feed.state.tick.map_or("-".into(), |t| t.to_string());
        let body = draw::text(&buf).join("\n");
        // A closed pipe (`marlas watch --dump | head`) ends the watch quietly.
        if writeln!(out, "--- frame {} tick {tick}\n{body}", shown + 1).and_then(|()| out.flush()).is_err() {
            return Ok(End::Quit);
        }
        shown += 1;
        if matches!(step, Step::Ended) {
            feed.report();
            return Ok(End::Finished);
        }
        if args.frames.is_some_and(|n| shown >= n) {
            feed.report();
            return Ok(End::Frames);
        }
    }
}

/// The terminal, restored on every exit path (raw mode off, main screen back, cursor shown).
struct Screen(ratatui::Terminal<ratatui::backend::CrosstermBackend<std::io::Stdout>>);

impl Screen {
    fn open() -> Result<Self> {
        use crossterm::{execute, terminal};
        terminal::enable_raw_mode().context("cannot put the terminal in raw mode (use --dump without a terminal)")?;
        let mut out = std::io::stdout();
        let screen = execute!(out, terminal::EnterAlternateScreen).map_err(anyhow::Error::from).and_then(|()| {
            ratatui::Terminal::new(ratatui::backend::CrosstermBackend::new(out)).map_err(anyhow::Error::from)
        });
        match screen {
            Ok(t) => Ok(Self(t)),
            Err(e) => {
                let _ = terminal::disable_raw_mode();
                Err(e.context("cannot draw on this terminal (use --dump)"))
            }
        }
    }
}

impl Drop for Screen {
    fn drop(&mut self) {
        use crossterm::{execute, terminal};
        let _ = terminal::disable_raw_mode();
        let _ = execute!(self.0.backend_mut(), terminal::LeaveAlternateScreen, crossterm::cursor::Show);
    }
}

/// Whether the user asked to quit (q, Esc, Ctrl-C), without waiting.
fn quit_pressed() -> bool {
    use crossterm::event::{self, Event, KeyCode, KeyModifiers};
    while event::poll(Duration::ZERO).unwrap_or(false) {
        if let Ok(Event::Key(k)) = event::read() {
            let ctrl_c = k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
            if ctrl_c || matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) {
                return true;
            }
        }
    }
    false
}

/// The live view on the terminal, redrawn at most 30 times a second.
fn interactive(args: &WatchArgs, rx: &mpsc::Receiver<Msg>) -> Result<End> {
    let mut feed = Feed::new(args, rx);
    let mut screen = Screen::open()?;
    let mut shown = 0u64;
    let mut drawn = Instant::now() - Duration::from_secs(1);
    let mut dirty = true;
    let end = loop {
        if quit_pressed() {
            break End::Quit;
        }
        let step = feed.next(Duration::from_millis(30))?;
        dirty |= !matches!(step, Step::Idle);
        if matches!(step, Step::Frame | Step::Ended) {
            shown += 1;
        }
        let ended = matches!(step, Step::Ended);
        if dirty && (ended || drawn.elapsed() >= Duration::from_millis(33)) {
            screen.0.draw(|f| draw::render(&feed.state, f.area(), f.buffer_mut())).context("cannot draw")?;
            drawn = Instant::now();
            dirty = false;
        }
        if ended {
            break End::Finished;
        }
        if args.frames.is_some_and(|n| shown >= n) {
            break End::Frames;
        }
    };
    if end == End::Finished {
        let until = Instant::now() + Duration::from_millis(args.linger_ms);
        while Instant::now() < until && !quit_pressed() {
            std::thread::sleep(Duration::from_millis(30));
        }
    }
    drop(screen);
    let s = &feed.state;
    println!(
        "run {}: {} at tick {}/{}, reward {:.2}, collected {:.2}, {} of {} robots active",
        s.run,
        if end == End::Finished { "ended" } else { "left" },
        s.tick.map_or(0, |t| t + 1),
        s.horizon,
        s.discounted_total,
        s.collected_total,
        s.active(),
        s.robots.len()
    );
    Ok(end)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        watch: WatchArgs,
    }

    #[test]
    fn size_is_height_by_width_as_every_size_and_its_errors_name_the_flag() {
        assert_eq!(Cli::parse_from(["x", "--run", "r"]).watch.size, (34, 100));
        assert_eq!(Cli::parse_from(["x", "--run", "r", "--size", "24x100"]).watch.size, (24, 100));
        let e = Cli::try_parse_from(["x", "--run", "r", "--size", "100x3"]).err().expect("refused").to_string();
        assert!(e.contains("--size") && e.contains("the width (columns) must be between 20 and 1000"), "{e}");
    }
}
