//! `hapticd view`: a live terminal view of a running daemon, read from its iceoryx2
//! services (SPEC §9): the platform from above with its beams and their ranges, the
//! obstacles coloured by in-path, the path over the horizon, the threat, a force bar
//! and the loop statistics.
//!
//! [`draw()`](fn@draw) is a pure function of a [`ViewState`] and a [`ViewModel`], so it is tested
//! on ratatui's `TestBackend`; [`run`] owns the terminal and the subscriptions.

pub mod draw;
mod state;

pub use draw::draw;
pub use state::{DEFAULT_EXTENT_M, EXTENT_RANGE_M, ViewModel, ViewState};

use crate::config::Config;
use crate::ipc::{self, Ipc, IpcError};
use crate::time::monotonic_ns;
use ratatui::DefaultTerminal;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The iceoryx2 node name of the viewer.
pub const NODE_NAME: &str = "hapticd-view";
/// Time between two refreshes (~20 Hz).
pub const REFRESH: Duration = Duration::from_millis(50);
/// Zoom step of the `+` and `-` keys.
const ZOOM_STEP: f64 = 1.25;

/// What `hapticd view` is asked to watch.
#[derive(Debug, Clone)]
pub struct ViewOptions {
    /// Service prefix (`ipc.prefix`).
    pub prefix: String,
    /// iceoryx2 domain (`ipc.domain`; empty: the default).
    pub domain: String,
    /// The configuration the daemon runs with: platform, sensor poses, beam pattern,
    /// collision model and `f_max` are drawn from it.
    pub config: Config,
}

/// Why the view stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The iceoryx2 node or a subscription could not be set up.
    #[error("{0}")]
    Ipc(#[from] IpcError),
    /// The terminal could not be set up, drawn on or restored.
    #[error("terminal: {0}")]
    Terminal(#[from] io::Error),
    /// A signal handler could not be installed.
    #[error("cannot install a handler for signal {signal}: {source}")]
    Signal {
        /// The signal number.
        signal: i32,
        /// The error.
        #[source]
        source: io::Error,
    },
}

/// The subscriptions of the view.
struct Subscriptions {
    obstacles: ipc::Sub<ipc_types::obstacles::ObstacleSet>,
    force: ipc::Sub<ipc_types::force::ForceSample>,
    stats: ipc::Sub<ipc_types::stats::LoopStats>,
    twist: ipc::Sub<ipc_types::twist::TwistSample>,
    map: ipc::Sub<ipc_types::map::MapSample>,
}

impl Subscriptions {
    fn open(ipc: &Ipc) -> Result<Self, IpcError> {
        Ok(Self {
            obstacles: ipc.obstacles_subscriber()?,
            force: ipc.force_subscriber()?,
            stats: ipc.stats_subscriber()?,
            twist: ipc.twist_subscriber()?,
            map: ipc.map_subscriber()?,
        })
    }

    /// Takes the newest sample of each service into `state`. A receive error is shown
    /// in the status line rather than ending the view: the daemon may die and come
    /// back while it watches.
    fn poll(&self, state: &mut ViewState) {
        let mut errors = Vec::new();
        newest(&self.obstacles, &mut state.obstacles, &mut errors);
        newest(&self.force, &mut state.force, &mut errors);
        newest(&self.stats, &mut state.stats, &mut errors);
        newest(&self.twist, &mut state.twist, &mut errors);
        match ipc::receive_newest(&self.map) {
            Ok(Some(map)) => state.map = Some(Box::new(map)),
            Ok(None) => {}
            Err(e) => errors.push(format!("map: {e}")),
        }
        state.message = (!errors.is_empty()).then(|| errors.join("; "));
    }
}

/// Replaces `slot` with the newest sample waiting on `subscriber`, if any.
fn newest<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Copy>(
    subscriber: &ipc::Sub<T>,
    slot: &mut Option<T>,
    errors: &mut Vec<String>,
) {
    match ipc::receive_newest(subscriber) {
        Ok(Some(v)) => *slot = Some(v),
        Ok(None) => {}
        Err(e) => errors.push(e.to_string()),
    }
}

/// Runs the view until `q`, Esc, Ctrl-C, SIGINT, SIGTERM or SIGHUP.
///
/// The terminal is put in raw mode on the alternate screen, and restored on exit, on
/// error and on panic (ratatui's panic hook). Nothing needs the daemon to be running:
/// the panels say what they are waiting for.
pub fn run(options: ViewOptions) -> Result<(), ViewError> {
    let ipc = Ipc::open(&options.prefix, &options.domain, NODE_NAME)?;
    let subscriptions = Subscriptions::open(&ipc)?;
    let quit = Arc::new(AtomicBool::new(false));
    let mut handlers = Vec::new();
    for signal in [
        signal_hook::consts::SIGINT,
        signal_hook::consts::SIGTERM,
        signal_hook::consts::SIGHUP,
    ] {
        match signal_hook::flag::register(signal, Arc::clone(&quit)) {
            Ok(id) => handlers.push(id),
            Err(source) => {
                for id in handlers {
                    signal_hook::low_level::unregister(id);
                }
                return Err(ViewError::Signal { signal, source });
            }
        }
    }
    let result = run_terminal(&subscriptions, &options.config, &quit);
    // The caller gets its signals back as they were.
    for id in handlers {
        signal_hook::low_level::unregister(id);
    }
    result
}

fn run_terminal(
    subscriptions: &Subscriptions,
    config: &Config,
    quit: &AtomicBool,
) -> Result<(), ViewError> {
    let mut model = ViewModel::from_config(config);
    let mut terminal = match ratatui::try_init() {
        Ok(t) => t,
        Err(e) => {
            // Raw mode may be on already when the alternate screen failed.
            ratatui::restore();
            return Err(e.into());
        }
    };
    let result = event_loop(&mut terminal, subscriptions, &mut model, quit);
    let restored = ratatui::try_restore();
    result?;
    restored?;
    Ok(())
}

/// What a key asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Action {
    Quit,
    Zoom(f64),
    Nothing,
}

fn action(key: &KeyEvent) -> Action {
    if key.kind != KeyEventKind::Press {
        return Action::Nothing;
    }
    match key.code {
        KeyCode::Char('q') | KeyCode::Char('Q') | KeyCode::Esc => Action::Quit,
        KeyCode::Char('c') if key.modifiers.contains(KeyModifiers::CONTROL) => Action::Quit,
        KeyCode::Char('+') | KeyCode::Char('=') => Action::Zoom(1.0 / ZOOM_STEP),
        KeyCode::Char('-') | KeyCode::Char('_') => Action::Zoom(ZOOM_STEP),
        _ => Action::Nothing,
    }
}

fn event_loop(
    terminal: &mut DefaultTerminal,
    subscriptions: &Subscriptions,
    model: &mut ViewModel,
    quit: &AtomicBool,
) -> Result<(), ViewError> {
    let mut state = ViewState::default();
    let mut next = Instant::now();
    while !quit.load(Ordering::Relaxed) {
        subscriptions.poll(&mut state);
        state.now_ns = monotonic_ns();
        terminal.draw(|frame| draw(frame, &state, model))?;
        next += REFRESH;
        let now = Instant::now();
        if next < now {
            next = now + REFRESH;
        }
        // Keys are handled as they come; a resize redraws at once.
        loop {
            let wait = next.saturating_duration_since(Instant::now());
            if wait.is_zero() || quit.load(Ordering::Relaxed) || !event::poll(wait)? {
                break;
            }
            match event::read()? {
                Event::Key(key) => match action(&key) {
                    Action::Quit => return Ok(()),
                    Action::Zoom(f) => {
                        model.zoom(f);
                        break;
                    }
                    Action::Nothing => {}
                },
                Event::Resize(..) => break,
                _ => {}
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(code: KeyCode, modifiers: KeyModifiers) -> KeyEvent {
        KeyEvent::new(code, modifiers)
    }

    #[test]
    fn keys_quit_and_zoom() {
        assert_eq!(
            action(&key(KeyCode::Char('q'), KeyModifiers::NONE)),
            Action::Quit
        );
        assert_eq!(action(&key(KeyCode::Esc, KeyModifiers::NONE)), Action::Quit);
        assert_eq!(
            action(&key(KeyCode::Char('c'), KeyModifiers::CONTROL)),
            Action::Quit
        );
        assert_eq!(
            action(&key(KeyCode::Char('c'), KeyModifiers::NONE)),
            Action::Nothing
        );
        assert!(matches!(
            action(&key(KeyCode::Char('+'), KeyModifiers::NONE)),
            Action::Zoom(f) if f < 1.0
        ));
        let mut release = key(KeyCode::Char('q'), KeyModifiers::NONE);
        release.kind = KeyEventKind::Release;
        assert_eq!(action(&release), Action::Nothing);
    }

    #[test]
    fn zoom_stays_in_range() {
        let mut model = ViewModel::from_config(&Config::default());
        for _ in 0..50 {
            model.zoom(ZOOM_STEP);
        }
        assert_eq!(model.extent_m, EXTENT_RANGE_M.1);
        for _ in 0..50 {
            model.zoom(1.0 / ZOOM_STEP);
        }
        assert_eq!(model.extent_m, EXTENT_RANGE_M.0);
    }
}
