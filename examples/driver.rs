//! An example device driver for `nanotele serve` (docs/protocol.md) that emulates the device
//! with the offline run's device, hand and indentation task, so the engine can be tried
//! without hardware.
//!
//!     nanotele serve --out out/serve &
//!     cargo run --release --example driver -- --connect 127.0.0.1:47000
//!
//! It ticks at the scenario's rate on its own clock (absolute deadlines, like a device's
//! servo loop): each tick it holds the newest force over the period just ended (the reply to
//! that period's packet when it came in time, which makes the trajectory the offline run's),
//! propagates the device, reads the emulated encoder and sends the position. It stops when the engine ends the session, after `--duration`, or with exit 1 when
//! the engine stays silent for `--timeout`. `--out FILE` writes its own timing (round trip on
//! the driver's clock, tick lateness) as JSON. A driver for a real device keeps the same
//! loop with the device SDK's servo callback in place of the emulation, and should zero its
//! force itself when replies stop.

use clap::Parser;
use nanotele_core::scenario::Scenario;
use nanotele_rt::clock::{Clock, MonotonicClock, tighten_timer_slack};
use nanotele_rt::emulator::EmulatedDevice;
use nanotele_rt::protocol::{ForcePacket, StatePacket, Status};
use nanotele_rt::timing::Percentiles;
use nanotele_rt::transport::{Transport, UdpTransport};
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "driver", about = "Emulated haptic device for `nanotele serve`")]
struct Args {
    /// Scenario file (the device, operator, task and rate are taken from it).
    scenario: Option<PathBuf>,
    /// Override one parameter, e.g. --set task.target_depth_m=2e-9 (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    set: Vec<String>,
    /// The engine's address.
    #[arg(long, default_value = "127.0.0.1:47000")]
    connect: SocketAddr,
    /// Local address to send from.
    #[arg(long, default_value = "127.0.0.1:0")]
    bind: SocketAddr,
    /// Tick rate [Hz] (overrides `sampling.rate_hz`; must match the engine's).
    #[arg(long)]
    rate: Option<f64>,
    /// Stop after this long [s] even if the engine has not ended the session.
    #[arg(long, default_value_t = 3600.0)]
    duration: f64,
    /// Send the emulated device's velocity with each position.
    #[arg(long)]
    send_velocity: bool,
    /// Give up when no reply came for this long [s].
    #[arg(long, default_value_t = 2.0)]
    timeout: f64,
    /// Busy-wait before each tick [us].
    #[arg(long, default_value_t = 30.0)]
    spin_us: f64,
    /// Write the driver's timing here (JSON).
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(serde::Serialize)]
struct DriverReport {
    ticks: u64,
    replies: u64,
    /// Ticks whose reply did not arrive before the next tick (the last force was held).
    late_ticks: u64,
    ended: bool,
    faulted: bool,
    /// Send to receipt of the reply echoing the packet, on the driver's clock.
    round_trip: Percentiles,
    /// Tick wake-up minus its deadline.
    lateness: Percentiles,
    final_position_m: f64,
}

fn main() -> ExitCode {
    let a = Args::parse();
    match drive(&a) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", e.to_string().replace('\n', " "));
            ExitCode::from(2)
        }
    }
}

fn drive(a: &Args) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let mut sets = a.set.clone();
    if let Some(r) = a.rate {
        sets.push(format!("sampling.rate_hz={r:?}"));
    }
    let s = Scenario::load(a.scenario.as_deref(), &sets)?;
    let socket = UdpSocket::bind(a.bind)?;
    socket.connect(a.connect)?;
    let mut net = UdpTransport::new(socket)?;
    tighten_timer_slack();
    let clock = MonotonicClock::new();
    let period = (s.period_s() * 1e9).round() as u64;
    let spin = (a.spin_us * 1e3) as u64;
    let max_ticks = (a.duration / s.period_s()).ceil() as u64;
    let timeout = (a.timeout * 1e9) as u64;
    let mut dev = EmulatedDevice::new(&s);
    let mut buf = [0u8; 256];
    let mut newest: Option<ForcePacket> = None; // newest reply not yet applied
    let mut applied: Option<u64> = None; // sequence of the reply applied last
    let (mut replies, mut late, mut rtt, mut lateness) = (0u64, 0u64, vec![], vec![]);
    let mut last_reply_ns = clock.now_ns();
    let (mut ended, mut faulted, mut silent) = (false, false, false);
    let start = clock.now_ns();
    let mut receive = |net: &mut UdpTransport,
                       timeout_ns: u64,
                       newest: &mut Option<ForcePacket>,
                       last_reply_ns: &mut u64|
     -> std::io::Result<bool> {
        let Some((n, _)) = net.wait(&mut buf, timeout_ns)? else {
            return Ok(false);
        };
        let now = clock.now_ns();
        if let Ok(p) = ForcePacket::decode(&buf[..n]) {
            replies += 1;
            rtt.push(now.saturating_sub(p.driver_time_ns) as f64 * 1e-3);
            *last_reply_ns = now;
            if newest.is_none_or(|q| p.sequence >= q.sequence) {
                *newest = Some(p);
            }
        }
        Ok(true)
    };
    println!("driving {} at {} Hz", a.connect, 1.0 / s.period_s());
    let mut j: u64 = 0;
    loop {
        if j > 0 {
            // until tick j: sleep (waking for replies), then poll; then hold the newest
            // force over period j - 1 (the reply to packet j - 1 if it came in time)
            let tick = start + j * period;
            loop {
                let now = clock.now_ns();
                if now >= tick {
                    break;
                }
                let sleep = (tick - now).saturating_sub(spin);
                if !receive(&mut net, sleep, &mut newest, &mut last_reply_ns)? && sleep == 0 {
                    clock.relax();
                }
            }
            while receive(&mut net, 0, &mut newest, &mut last_reply_ns)? {}
            lateness.push(clock.now_ns().saturating_sub(tick) as f64 * 1e-3);
            if newest.is_none_or(|q| q.sequence + 1 < j) {
                late += 1;
            }
            let fresh = newest.filter(|q| applied.is_none_or(|s| q.sequence > s));
            if let Some(q) = fresh {
                applied = Some(q.sequence);
                ended |= q.status.has(Status::ENDED);
                faulted |= q.status.has(Status::FAULTED);
            }
            dev.advance(fresh.map(|q| (q.force_n, q.penetration_m)));
            if ended || j >= max_ticks {
                break;
            }
            if clock.now_ns().saturating_sub(last_reply_ns) > timeout {
                silent = true;
                break;
            }
        }
        let x = dev.measure();
        let v = a.send_velocity.then(|| dev.state().1);
        let p = StatePacket {
            sequence: j,
            driver_time_ns: clock.now_ns(),
            position_m: x,
            velocity_m_per_s: v,
        };
        let _ = net.send_to(&p.encode(), a.connect);
        j += 1;
    }
    let report = DriverReport {
        ticks: j,
        replies,
        late_ticks: late,
        ended,
        faulted,
        round_trip: Percentiles::of(rtt),
        lateness: Percentiles::of(lateness),
        final_position_m: dev.state().0,
    };
    println!(
        "{} ticks, {} replies, {} late, round trip {}, tick lateness {}{}",
        report.ticks,
        report.replies,
        report.late_ticks,
        report.round_trip,
        report.lateness,
        if report.faulted {
            ", session faulted"
        } else {
            ""
        }
    );
    if let Some(path) = &a.out {
        nanotele_lab::output::write_json(path, &report)?;
    }
    if silent {
        eprintln!(
            "error: no reply from {} for {} s; stopping",
            a.connect, a.timeout
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
