//! The real-time engine (`nanotele serve`): the offline run's [`HapticLoop`](crate::sim::HapticLoop)
//! driven by a real device over UDP, at 1/T with a real clock, behind a safety layer.
//!
//! - [`protocol`]: the packet codec (`docs/protocol.md`);
//! - [`safety`]: ramp-in, force cap, step limit, watchdog;
//! - [`engine`]: packet intake and the per-period step (no sockets, no clock);
//! - [`clock`], [`transport`]: the injected clock and datagram transport (real and mock);
//! - [`runner`]: the deadline loop;
//! - [`emulator`]: a simulated device and operator for drivers without hardware;
//! - [`timing`]: percentiles for `timing.json`.
//!
//! [`serve`] binds the socket, runs one session and returns its record; [`write_session`]
//! writes `timeseries.csv`, `summary.json` and `timing.json`.

pub mod clock;
pub mod emulator;
pub mod engine;
pub mod protocol;
pub mod runner;
pub mod safety;
pub mod timing;
pub mod transport;

use crate::environment::{
    Environment, afm::AfmEnvironment, curve::CurveEnvironment,
    force_modification::ForceModification, wall::WallEnvironment,
};
use crate::report::{OutputError, write_csv, write_json};
use crate::scenario::{EnvironmentKind, Scenario};
use clock::{MonotonicClock, tighten_timer_slack};
use engine::{Engine, SessionRecord, TimingContext};
use runner::{RunOutcome, RunnerTiming};
use serde::Serialize;
use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use transport::UdpTransport;

/// Errors before a session can start.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The socket could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The environment could not be built (e.g. the curve file).
    #[error(transparent)]
    Setup(#[from] crate::sim::SetupError),
    /// The model given does not fit a neural environment.
    #[error(transparent)]
    Neural(#[from] crate::environment::neural::NeuralError),
}

/// Bind `s.realtime.listen`, call `on_bound` with the address bound (port 0 picks a free
/// one), wait for a driver and run one session on the real clock until its duration, a
/// fault, or `stop`.
pub fn serve(
    s: &Scenario,
    stop: &AtomicBool,
    on_bound: impl FnOnce(SocketAddr),
) -> Result<SessionRecord, ServeError> {
    serve_with_model(s, None, stop, on_bound)
}

/// As [`serve`]; with a model, the trained network psi(x, v) is the environment the device
/// feels (the paper's final architecture, Fig. 8: Miller's alpha from psi at every sample),
/// with the physics AFM chain alongside for the operator's display and the reference force.
pub fn serve_with_model(
    s: &Scenario,
    model: Option<&crate::surrogate::model_file::ModelFile>,
    stop: &AtomicBool,
    on_bound: impl FnOnce(SocketAddr),
) -> Result<SessionRecord, ServeError> {
    let addr = s.realtime.listen.clone();
    let bind_err = |source| ServeError::Bind {
        addr: addr.clone(),
        source,
    };
    let socket = UdpSocket::bind(&addr).map_err(bind_err)?;
    let local = socket.local_addr().map_err(bind_err)?;
    let mut transport = UdpTransport::new(socket).map_err(bind_err)?;
    if let Some(m) = model {
        let env = crate::environment::shadow::Shadowed {
            rendered: crate::environment::neural::NeuralEnvironment::new(m, s)?,
            shadow: AfmEnvironment::new(s),
        };
        return Ok(session(s, env, &mut transport, local, stop, on_bound));
    }
    Ok(match s.environment.kind {
        EnvironmentKind::Afm => session(
            s,
            AfmEnvironment::new(s),
            &mut transport,
            local,
            stop,
            on_bound,
        ),
        EnvironmentKind::Wall => session(
            s,
            WallEnvironment::new(&s.wall),
            &mut transport,
            local,
            stop,
            on_bound,
        ),
        EnvironmentKind::Curve => session(
            s,
            CurveEnvironment::from_params(&s.curve).map_err(crate::sim::SetupError::from)?,
            &mut transport,
            local,
            stop,
            on_bound,
        ),
    })
}

fn session<E: Environment>(
    s: &Scenario,
    env: E,
    transport: &mut UdpTransport,
    local: SocketAddr,
    stop: &AtomicBool,
    on_bound: impl FnOnce(SocketAddr),
) -> SessionRecord {
    let mut engine = Engine::new(s, env);
    engine.set_listen(local);
    let slack = tighten_timer_slack();
    let clock = MonotonicClock::new();
    on_bound(local);
    let outcome = runner::run(&mut engine, &clock, transport, RunnerTiming::new(s), stop);
    let note = match outcome {
        RunOutcome::Finished | RunOutcome::InterruptedBeforeDriver => None,
        RunOutcome::NoDriver => Some(format!(
            "no driver sent a valid packet to {local} within {} s",
            s.realtime.connect_timeout_s
        )),
        RunOutcome::Transport(e) => Some(format!("socket error: {e}")),
    };
    engine.finish(
        note,
        TimingContext {
            spin_s: s.realtime.spin_s,
            timer_slack_ns: slack,
            clock: "monotonic".into(),
        },
    )
}

/// The content of a session's `summary.json`.
#[derive(Debug, Serialize)]
pub struct SessionSummaryFile<'a> {
    /// Crate version that wrote it.
    pub version: &'a str,
    /// Scalar results.
    #[serde(flatten)]
    pub summary: &'a engine::SessionSummary,
    /// Force modification gains derived from the scenario (eq. 6-7).
    pub force_modification: ForceModification,
    /// The resolved scenario.
    pub scenario: &'a Scenario,
}

/// Write `timeseries.csv`, `summary.json` and `timing.json` of a session into `dir`
/// (created if missing).
pub fn write_session(dir: &Path, r: &SessionRecord, s: &Scenario) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Io {
        path: dir.display().to_string(),
        source,
    })?;
    write_csv(&dir.join("timeseries.csv"), &r.rows)?;
    write_json(&dir.join("timing.json"), &r.timing)?;
    write_json(
        &dir.join("summary.json"),
        &SessionSummaryFile {
            version: env!("CARGO_PKG_VERSION"),
            summary: &r.summary,
            force_modification: ForceModification::new(s),
            scenario: s,
        },
    )
}
