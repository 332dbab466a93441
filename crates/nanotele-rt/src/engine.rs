//! The engine: packet intake and the per-period step, with no sockets and no clock of its own.
//!
//! [`Engine::intake`] judges each datagram: from the session's driver (the first address that
//! sent a valid packet), well formed, finite, in range, newer than every packet accepted so
//! far; anything else is dropped and counted by kind. The newest accepted packet waits for the
//! next period. [`Engine::step`] takes it (or holds the last position when none came), runs
//! the [`HapticLoop`] (the same code as offline runs), passes the loop's force through the
//! [`Safety`] layer and returns the reply to send. Each period is one row of the record.

use super::protocol::{DecodeError, ForcePacket, StatePacket, Status};
use super::safety::{EndReason, Safety, SafetyInput, SafetyLimits};
use super::timing::Percentiles;
use nanotele_core::environment::{Environment, EnvironmentError};
use nanotele_core::scenario::Scenario;
use nanotele_core::sim::HapticLoop;
use nanotele_core::sim::link::LinkStats;
use serde::Serialize;
use std::net::SocketAddr;

/// Largest |position| accepted [m] (the offline run's divergence bound of the device).
pub const MAX_POSITION_M: f64 = 1.0;
/// Largest |velocity| accepted [m/s] (the offline run's divergence bound of the device).
pub const MAX_VELOCITY_M_PER_S: f64 = 100.0;

/// Datagrams received, by what became of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Counters {
    /// Every datagram received.
    pub received: u64,
    /// Accepted as the newest state of the driver.
    pub accepted: u64,
    /// Accepted, then replaced by a newer packet before the period that would have used it.
    pub superseded: u64,
    /// Dropped: shorter than a packet.
    pub truncated: u64,
    /// Dropped: longer than a packet.
    pub oversized: u64,
    /// Dropped: wrong magic.
    pub wrong_magic: u64,
    /// Dropped: unknown protocol version.
    pub wrong_version: u64,
    /// Dropped: reserved flag bits set.
    pub malformed: u64,
    /// Dropped: position or velocity NaN or infinite.
    pub non_finite: u64,
    /// Dropped: position beyond 1 m or velocity beyond 100 m/s.
    pub out_of_range: u64,
    /// Dropped: same sequence number as the newest accepted.
    pub duplicate: u64,
    /// Dropped: sequence number older than the newest accepted.
    pub out_of_order: u64,
    /// Dropped: from an address other than the session's driver.
    pub foreign_source: u64,
}

impl Counters {
    /// Datagrams dropped for any reason.
    pub fn dropped(&self) -> u64 {
        self.truncated
            + self.oversized
            + self.wrong_magic
            + self.wrong_version
            + self.malformed
            + self.non_finite
            + self.out_of_range
            + self.duplicate
            + self.out_of_order
            + self.foreign_source
    }
}

/// What became of one datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Intake {
    /// Accepted as the newest state.
    Accepted,
    /// Dropped: not a packet.
    Undecodable(DecodeError),
    /// Dropped: NaN or infinite numbers.
    NonFinite,
    /// Dropped: numbers beyond the device bounds.
    OutOfRange,
    /// Dropped: sequence number seen already.
    Duplicate,
    /// Dropped: older sequence number.
    OutOfOrder,
    /// Dropped: another address than the driver's.
    ForeignSource,
}

/// One period of the session: a row of `timeseries.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SessionRow {
    /// Period index k.
    pub period: u64,
    /// Session time k T [s].
    pub time_s: f64,
    /// A new packet arrived for this period.
    pub fresh: bool,
    /// Packets accepted since the previous period (more than 1: the older were superseded).
    pub packets: u32,
    /// Sequence number of the packet used (the newest so far).
    pub sequence: u64,
    /// Device position used [m] (held from the last packet when stale).
    pub encoder_position_m: f64,
    /// Velocity sent by the driver [m/s] (NaN if it sends none).
    pub driver_velocity_m_per_s: f64,
    /// Velocity the loop used [m/s]: the driver's, or the backward difference.
    pub velocity_estimate_m_per_s: f64,
    /// Environment input: scaled command alpha_p x (AFM) [m].
    pub command_m: f64,
    /// Slave position x_s [m].
    pub slave_position_m: f64,
    /// Cantilever deflection xi [m].
    pub deflection_m: f64,
    /// Tip-surface distance h - a0 [m], negative = penetration.
    pub tip_surface_distance_m: f64,
    /// Tip force F_e [N].
    pub tip_force_n: f64,
    /// Penetration sent to the device [m]: the environment's, or across the channel the one
    /// that came back.
    pub shown_penetration_m: f64,
    /// Force of the environment side [N].
    pub rendered_force_n: f64,
    /// Injected damping force -b* v [N].
    pub injected_force_n: f64,
    /// Force the loop asked for [N] (the offline run's `device_force_n`).
    pub loop_force_n: f64,
    /// Force commanded to the device after the safety layer [N].
    pub device_force_n: f64,
    /// Miller's alpha [N s/m].
    pub alpha_n_s_per_m: f64,
    /// Injected damping b* [N s/m].
    pub injected_damping_n_s_per_m: f64,
    /// Status flags sent (bits of `protocol::Status`).
    pub status: u16,
    /// The cap or the step limit bound.
    pub saturated: bool,
    /// A ramp shaped the force.
    pub ramping: bool,
    /// The session is faulted.
    pub faulted: bool,
    /// Consecutive periods without a new packet.
    pub silent_periods: u32,
    /// Wake-up minus deadline [us]: the period jitter.
    pub lateness_us: f64,
    /// Wake-up to reply sent [us].
    pub compute_us: f64,
    /// Arrival of the packet used to reply sent [us] (NaN when stale).
    pub round_trip_us: f64,
    /// The reply went out.
    pub reply_sent: bool,
    /// Energy the environment's force gave the device up to this period's position [J]
    /// (port energies: held force times the measured displacement, see [`PortEnergies`]).
    pub environment_port_energy_j: f64,
    /// Energy the stabiliser's force (injected damping, passivity controller) gave it [J].
    pub stabiliser_port_energy_j: f64,
    /// Energy the safety layer's change of the force (ramps, cap, step limit, watchdog) gave
    /// it [J].
    pub safety_port_energy_j: f64,
    /// Energy the commanded force gave it [J]: the sum of the three above.
    pub device_port_energy_j: f64,
}

/// Port energies of a session [J]: the work each part of the commanded force did on the
/// device, F_k (x_{k+1} - x_k) summed, with F_k held over period k and x the positions the
/// engine used (held over stale periods: the displacement that comes with the next packet
/// is booked with the force of the period before it). The commanded force is the loop's
/// environment force plus its stabiliser force plus the safety layer's change, so the
/// device's energy is the sum of the three ports: what the safety layer removed (a clamp) or
/// added is booked, not hidden in the environment's port.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PortEnergies {
    /// The environment's force (as rendered at the device: across the channel, what came
    /// back; with a local model, the model's) [J].
    pub environment_j: f64,
    /// The stabiliser's force [J].
    pub stabiliser_j: f64,
    /// The safety layer's change of the loop's force [J].
    pub safety_j: f64,
    /// The commanded force [J].
    pub device_j: f64,
}

/// The parts of the force held over one period.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Held {
    x: f64,
    environment: f64,
    stabiliser: f64,
    device: f64,
}

impl PortEnergies {
    fn close(&mut self, h: &Held, x: f64) {
        let dx = x - h.x;
        let safety = h.device - h.environment - h.stabiliser;
        self.environment_j += h.environment * dx;
        self.stabiliser_j += h.stabiliser * dx;
        self.safety_j += safety * dx;
        self.device_j += h.device * dx;
    }
}

/// Scalar results of a session (`summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SessionSummary {
    /// The session ran its duration, or was stopped on request, without fault.
    pub complete: bool,
    /// The session is faulted (watchdog or environment failure).
    pub faulted: bool,
    /// Why it ended (`null` when no driver came).
    pub ended_by: Option<EndReason>,
    /// What went wrong, in words.
    pub fault: Option<String>,
    /// The address bound.
    pub listen: String,
    /// The session's driver.
    pub driver: Option<String>,
    /// Periods run.
    pub periods: u64,
    /// Periods with a new packet.
    pub fresh_periods: u64,
    /// Periods without one (last position held).
    pub stale_periods: u64,
    /// Replies sent.
    pub replies_sent: u64,
    /// Replies that failed to send.
    pub send_errors: u64,
    /// Datagrams by what became of them.
    pub packets: Counters,
    /// Datagrams dropped for any reason.
    pub dropped: u64,
    /// Largest |force commanded| [N].
    pub max_device_force_n: f64,
    /// Largest change of the commanded force between periods [N].
    pub max_force_step_n: f64,
    /// Periods where the cap or the step limit bound.
    pub saturated_periods: u64,
    /// Largest injected damping [N s/m].
    pub injected_damping_max: f64,
    /// Session time of the first contact [s].
    pub first_contact_s: Option<f64>,
    /// Last period with a new packet.
    pub last_fresh_period: Option<u64>,
    /// Port energies at the end of the session [J] ([`PortEnergies`]).
    pub port_energies: PortEnergies,
    /// What happened on the channel (`[channel]` on top of the real link), if it is on.
    pub channel: Option<LinkStats>,
}

/// Timing of a session (`timing.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimingReport {
    /// Loop rate 1/T [Hz].
    pub rate_hz: f64,
    /// Periods run.
    pub periods: u64,
    /// Period jitter: wake-up minus deadline.
    pub jitter: Percentiles,
    /// |interval between consecutive wake-ups - T|.
    pub interval_error: Percentiles,
    /// Wake-up to reply sent (loop, safety, send).
    pub compute: Percentiles,
    /// Arrival of the packet used to reply sent (includes the wait for the deadline, about
    /// `deadline_offset_periods` T with a driver at the same rate).
    pub round_trip: Percentiles,
    /// Periods that woke more than one period late.
    pub overruns: u64,
    /// Busy-wait before each deadline [us].
    pub spin_us: f64,
    /// Timer slack of the engine's thread [ns], if known.
    pub timer_slack_ns: Option<u64>,
    /// Which clock timed the session.
    pub clock: String,
}

/// Everything a session leaves behind.
#[derive(Debug, Clone)]
pub struct SessionRecord {
    /// One row per period.
    pub rows: Vec<SessionRow>,
    /// Scalar results.
    pub summary: SessionSummary,
    /// Timing statistics.
    pub timing: TimingReport,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Accepted {
    packet: StatePacket,
    received_ns: u64,
}

/// The reply of one period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reply {
    /// The driver's address (`None` before any packet).
    pub to: Option<SocketAddr>,
    /// The packet.
    pub packet: ForcePacket,
    /// The session is over: this was its last period.
    pub finished: bool,
}

/// The engine of one session.
pub struct Engine<E: Environment> {
    lp: HapticLoop<E>,
    safety: Safety,
    period_s: f64,
    duration_periods: u64,
    initial_position: f64,
    driver: Option<SocketAddr>,
    newest_sequence: Option<u64>,
    pending: Option<Accepted>,
    pending_count: u32,
    held: Option<Accepted>,
    env_error: Option<EnvironmentError>,
    counters: Counters,
    rows: Vec<SessionRow>,
    k: u64,
    last_wake_ns: Option<u64>,
    first_contact: Option<f64>,
    listen: String,
    sent: u64,
    send_errors: u64,
    energies: PortEnergies,
    held_force: Option<Held>,
    prefilled: usize,
}

impl<E: Environment> Engine<E> {
    /// The engine of scenario `s` around environment `env`. What the environment would build
    /// lazily inside a period (the slave side's stiffness-table entries: one ~0.8 ms overrun
    /// at the first bounce at 10 kHz before) is built here, before the loop starts
    /// ([`Environment::prefill`]).
    pub fn new(s: &Scenario, env: E) -> Self {
        let prefilled = env.prefill();
        let t = s.period_s();
        let duration_periods = s.realtime.duration_periods(t);
        let capacity = duration_periods + u64::from(s.realtime.watchdog_periods) + 1;
        Self {
            lp: HapticLoop::new(s, env),
            safety: Safety::new(SafetyLimits::new(&s.realtime, t)),
            period_s: t,
            duration_periods,
            initial_position: s.device.initial_position_m,
            driver: None,
            newest_sequence: None,
            pending: None,
            pending_count: 0,
            held: None,
            env_error: None,
            counters: Counters::default(),
            rows: Vec::with_capacity(capacity.min(20_000_000) as usize),
            k: 0,
            last_wake_ns: None,
            first_contact: None,
            listen: s.realtime.listen.clone(),
            sent: 0,
            send_errors: 0,
            energies: PortEnergies::default(),
            held_force: None,
            prefilled,
        }
    }

    /// Items the environment built ahead in [`Engine::new`] (stiffness-table entries).
    pub fn prefilled(&self) -> usize {
        self.prefilled
    }

    /// Record the address actually bound (for the summary).
    pub fn set_listen(&mut self, addr: SocketAddr) {
        self.listen = addr.to_string();
    }

    /// The loop.
    pub fn haptic_loop(&self) -> &HapticLoop<E> {
        &self.lp
    }

    /// The session's driver, once a valid packet came.
    pub fn driver(&self) -> Option<SocketAddr> {
        self.driver
    }

    /// Arrival time [ns] of the packet waiting for the next period, if any.
    pub fn pending_received_ns(&self) -> Option<u64> {
        self.pending.map(|a| a.received_ns)
    }

    /// Counters so far.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Rows so far.
    pub fn rows(&self) -> &[SessionRow] {
        &self.rows
    }

    /// Judge one datagram from `from` that arrived at `received_ns`.
    pub fn intake(&mut self, from: SocketAddr, bytes: &[u8], received_ns: u64) -> Intake {
        let c = &mut self.counters;
        c.received += 1;
        if self.driver.is_some_and(|d| d != from) {
            c.foreign_source += 1;
            return Intake::ForeignSource;
        }
        let p = match StatePacket::decode(bytes) {
            Ok(p) => p,
            Err(e) => {
                match e {
                    DecodeError::Truncated { .. } => c.truncated += 1,
                    DecodeError::Oversized { .. } => c.oversized += 1,
                    DecodeError::WrongMagic { .. } => c.wrong_magic += 1,
                    DecodeError::WrongVersion { .. } => c.wrong_version += 1,
                    DecodeError::Malformed { .. } => c.malformed += 1,
                }
                return Intake::Undecodable(e);
            }
        };
        let v = p.velocity_m_per_s.unwrap_or(0.0);
        if !p.position_m.is_finite() || !v.is_finite() {
            c.non_finite += 1;
            return Intake::NonFinite;
        }
        if p.position_m.abs() > MAX_POSITION_M || v.abs() > MAX_VELOCITY_M_PER_S {
            c.out_of_range += 1;
            return Intake::OutOfRange;
        }
        match self.newest_sequence {
            Some(s) if p.sequence == s => {
                c.duplicate += 1;
                return Intake::Duplicate;
            }
            Some(s) if p.sequence < s => {
                c.out_of_order += 1;
                return Intake::OutOfOrder;
            }
            _ => {}
        }
        if self.driver.is_none() {
            self.driver = Some(from);
        }
        if self.pending.is_some() {
            c.superseded += 1;
        }
        c.accepted += 1;
        self.newest_sequence = Some(p.sequence);
        self.pending = Some(Accepted {
            packet: p,
            received_ns,
        });
        self.pending_count += 1;
        Intake::Accepted
    }

    /// One period: `deadline_ns` is when it was due, `wake_ns` when the engine started it,
    /// `interrupt` a stop request. The session's duration ends it on its own.
    pub fn step(&mut self, deadline_ns: u64, wake_ns: u64, interrupt: bool) -> Reply {
        let k = self.k;
        let fresh = self.pending.is_some();
        let packets = std::mem::take(&mut self.pending_count);
        let used = self.pending.take();
        if used.is_some() {
            self.held = used;
        }
        let (x, v_driver) = match self.held {
            Some(a) => (a.packet.position_m, a.packet.velocity_m_per_s),
            None => (self.initial_position, None),
        };
        if let Some(h) = self.held_force.take() {
            self.energies.close(&h, x);
        }
        let out = if self.env_error.is_none() {
            let r = match v_driver {
                Some(v) => self.lp.sample_with_velocity(x, v),
                None => self.lp.sample(x),
            };
            match r {
                Ok(o) => Some(o),
                Err(e) => {
                    self.env_error = Some(e);
                    None
                }
            }
        } else {
            None
        };
        let stop = if interrupt {
            Some(EndReason::Interrupted)
        } else if k >= self.duration_periods {
            Some(EndReason::Duration)
        } else {
            None
        };
        let so = self.safety.step(SafetyInput {
            fresh,
            loop_force_n: out.map(|o| o.force),
            stop,
        });
        if let Some(o) = out {
            // the passivity controller's observer books the force the device holds
            self.lp.book_applied_force(o.force, so.force_n);
        }
        let out = out.unwrap_or(nanotele_core::sim::LoopOutput::NAN);
        let finite_or_zero = |f: f64| if f.is_finite() { f } else { 0.0 };
        let environment = finite_or_zero(out.environment_force);
        self.held_force = Some(Held {
            x,
            environment,
            stabiliser: finite_or_zero(out.force) - environment,
            device: so.force_n,
        });
        let rec = self.lp.env.record();
        // contact at the slave side; the penetration shown at the device is what came back
        // over the channel (the environment's own without it)
        if self.first_contact.is_none()
            && self.lp.env.penetration() >= 0.0
            && self.env_error.is_none()
        {
            self.first_contact = Some(k as f64 * self.period_s);
        }
        let penetration = self.lp.shown_penetration();
        let mut status = Status::default();
        status.set(Status::SATURATED, so.saturated);
        status.set(Status::FAULTED, so.faulted);
        status.set(Status::DAMPING_ACTIVE, out.injected_damping > 0.0);
        status.set(Status::RAMPING, so.ramping);
        status.set(Status::STALE, !fresh);
        status.set(Status::ENDED, so.finished);
        let (sequence, driver_time_ns, received_ns) = self.held.map_or((0, 0, None), |a| {
            (
                a.packet.sequence,
                a.packet.driver_time_ns,
                Some(a.received_ns),
            )
        });
        let packet = ForcePacket {
            sequence,
            driver_time_ns,
            period: k,
            force_n: so.force_n,
            penetration_m: penetration,
            status,
        };
        let lateness_us = wake_ns.saturating_sub(deadline_ns) as f64 * 1e-3;
        self.rows.push(SessionRow {
            period: k,
            time_s: k as f64 * self.period_s,
            fresh,
            packets,
            sequence,
            encoder_position_m: x,
            driver_velocity_m_per_s: v_driver.unwrap_or(f64::NAN),
            velocity_estimate_m_per_s: out.velocity,
            command_m: rec.command_m,
            slave_position_m: rec.slave_position_m,
            deflection_m: rec.deflection_m,
            tip_surface_distance_m: rec.tip_surface_distance_m,
            tip_force_n: rec.tip_force_n,
            shown_penetration_m: penetration,
            rendered_force_n: out.environment_force,
            injected_force_n: out.injected_force,
            loop_force_n: out.force,
            device_force_n: so.force_n,
            alpha_n_s_per_m: out.alpha,
            injected_damping_n_s_per_m: out.injected_damping,
            status: status.0,
            saturated: so.saturated,
            ramping: so.ramping,
            faulted: so.faulted,
            silent_periods: so.silent_periods,
            lateness_us,
            compute_us: f64::NAN,
            // the wake-up time stands in for the send time until `record_sent`
            round_trip_us: match (fresh, received_ns) {
                (true, Some(r)) => wake_ns.saturating_sub(r) as f64 * 1e-3,
                _ => f64::NAN,
            },
            reply_sent: false,
            environment_port_energy_j: self.energies.environment_j,
            stabiliser_port_energy_j: self.energies.stabiliser_j,
            safety_port_energy_j: self.energies.safety_j,
            device_port_energy_j: self.energies.device_j,
        });
        self.last_wake_ns = Some(wake_ns);
        self.k += 1;
        Reply {
            to: self.driver,
            packet,
            finished: so.finished,
        }
    }

    /// Complete the last row: the reply went out at `sent_ns` (or failed to).
    pub fn record_sent(&mut self, sent_ns: u64, ok: bool) {
        if ok {
            self.sent += 1;
        } else {
            self.send_errors += 1;
        }
        if let (Some(row), Some(wake)) = (self.rows.last_mut(), self.last_wake_ns) {
            let dt = sent_ns.saturating_sub(wake) as f64 * 1e-3;
            row.compute_us = dt;
            row.round_trip_us += dt;
            row.reply_sent = ok;
        }
    }

    /// The record of the session. `note` says what stopped it from outside the engine (no
    /// driver, a socket error), if anything did.
    pub fn finish(self, note: Option<String>, timing: TimingContext) -> SessionRecord {
        let channel = self.lp.link_stats();
        let rows = self.rows;
        let end = self.safety.end();
        // an environment failure faults the session even when it comes during the ramp of
        // a stop request, which the safety layer finishes as a stop (found by fuzzing)
        let faulted = self.safety.faulted() || note.is_some() || self.env_error.is_some();
        let last_fresh = rows.iter().rev().find(|r| r.fresh).map(|r| r.period);
        let fault = match (end, &self.env_error, note) {
            (_, _, Some(n)) => Some(n),
            (Some(EndReason::Watchdog), _, _) => Some(format!(
                "no packet from the driver for {} periods after period {}",
                self.safety.limits().watchdog_periods,
                last_fresh.map_or("(none)".into(), |p| p.to_string())
            )),
            (_, Some(e), _) => Some(format!(
                "environment failed at period {}: {e}",
                rows.iter()
                    .position(|r| r.loop_force_n.is_nan())
                    .unwrap_or(0)
            )),
            (Some(EndReason::Environment), None, _) => Some(format!(
                "the loop gave a non-finite force at period {}",
                rows.iter()
                    .position(|r| !r.loop_force_n.is_finite())
                    .map_or("(unknown)".into(), |p| p.to_string())
            )),
            // a faulted session always says why (docs/protocol.md)
            _ if faulted => Some(format!("faulted by the safety layer (end: {end:?})")),
            _ => None,
        };
        let mut max_step = 0.0f64;
        let mut prev = 0.0;
        for r in &rows {
            max_step = max_step.max((r.device_force_n - prev).abs());
            prev = r.device_force_n;
        }
        let fresh_periods = rows.iter().filter(|r| r.fresh).count() as u64;
        let summary = SessionSummary {
            complete: end.is_some() && !faulted,
            faulted,
            ended_by: end,
            fault,
            listen: self.listen,
            driver: self.driver.map(|d| d.to_string()),
            periods: rows.len() as u64,
            fresh_periods,
            stale_periods: rows.len() as u64 - fresh_periods,
            replies_sent: self.sent,
            send_errors: self.send_errors,
            packets: self.counters,
            dropped: self.counters.dropped(),
            max_device_force_n: rows
                .iter()
                .map(|r| r.device_force_n.abs())
                .fold(0.0, f64::max),
            max_force_step_n: max_step,
            saturated_periods: rows.iter().filter(|r| r.saturated).count() as u64,
            injected_damping_max: rows
                .iter()
                .map(|r| r.injected_damping_n_s_per_m)
                .filter(|b| !b.is_nan())
                .fold(0.0, f64::max),
            first_contact_s: self.first_contact,
            last_fresh_period: last_fresh,
            port_energies: self.energies,
            channel,
        };
        let period_us = self.period_s * 1e6;
        let timing = TimingReport {
            rate_hz: 1.0 / self.period_s,
            periods: rows.len() as u64,
            jitter: Percentiles::of(rows.iter().map(|r| r.lateness_us)),
            interval_error: Percentiles::of(
                rows.windows(2)
                    .map(|w| (w[1].lateness_us - w[0].lateness_us).abs()),
            ),
            compute: Percentiles::of(rows.iter().map(|r| r.compute_us)),
            round_trip: Percentiles::of(rows.iter().map(|r| r.round_trip_us)),
            overruns: rows.iter().filter(|r| r.lateness_us > period_us).count() as u64,
            spin_us: timing.spin_s * 1e6,
            timer_slack_ns: timing.timer_slack_ns,
            clock: timing.clock,
        };
        SessionRecord {
            rows,
            summary,
            timing,
        }
    }
}

/// How the session was timed (for `timing.json`).
#[derive(Debug, Clone, PartialEq)]
pub struct TimingContext {
    /// Busy-wait before each deadline [s].
    pub spin_s: f64,
    /// Timer slack of the engine's thread [ns], if known.
    pub timer_slack_ns: Option<u64>,
    /// Which clock.
    pub clock: String,
}

impl std::fmt::Display for SessionRecord {
    /// Periods, drops, force and timing of the session on one line.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (sm, t) = (&self.summary, &self.timing);
        write!(
            f,
            "{} periods ({} stale), {} packets dropped, max force {:.3} N, jitter {}, round trip p50 {:.1} us p99.9 {:.1} us",
            sm.periods,
            sm.stale_periods,
            sm.dropped,
            sm.max_device_force_n,
            t.jitter,
            t.round_trip.p50_us,
            t.round_trip.p999_us,
        )
    }
}
