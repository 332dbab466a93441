//! Benchmarks of the real-time engine's work per period (issue 6). Run:
//! `cargo bench --bench realtime`.
//!
//! - the packet codec (encode and decode of both packets);
//! - one engine period (intake of the driver's packet, loop, safety, reply) in free motion and
//!   in contact, at 1 kHz and 10 kHz;
//! - the safety layer alone.
//!
//! The live figures (period jitter and round trip with the example driver at 1 and 10 kHz)
//! need two processes and a real clock; `docs/protocol.md` ("Measured timing") gives the
//! commands and the numbers.

use nanotele_core::environment::{Environment, afm::AfmEnvironment};
use nanotele_core::scenario::Scenario;
use nanotele_rt::engine::Engine;
use nanotele_rt::protocol::{ForcePacket, StatePacket};
use nanotele_rt::safety::{Safety, SafetyInput, SafetyLimits};
use std::net::SocketAddr;

fn main() {
    divan::main();
}

#[divan::bench]
fn codec_state_round_trip() -> StatePacket {
    let p = StatePacket {
        sequence: divan::black_box(12345),
        driver_time_ns: 678,
        position_m: 0.0161,
        velocity_m_per_s: Some(0.02),
    };
    StatePacket::decode(&divan::black_box(p.encode())).unwrap()
}

#[divan::bench]
fn codec_force_round_trip() -> ForcePacket {
    let p = ForcePacket {
        sequence: divan::black_box(12345),
        driver_time_ns: 678,
        period: 9,
        force_n: -1.25,
        penetration_m: 2e-9,
        status: Default::default(),
    };
    ForcePacket::decode(&divan::black_box(p.encode())).unwrap()
}

#[divan::bench]
fn safety_step(bencher: divan::Bencher) {
    let mut s = Safety::new(SafetyLimits {
        max_force_n: 12.0,
        max_step_n: 0.5,
        ramp_in_periods: 0,
        watchdog_periods: 50,
    });
    let mut k = 0u32;
    bencher.bench_local(|| {
        k = k.wrapping_add(1);
        s.step(SafetyInput {
            fresh: true,
            loop_force_n: Some(divan::black_box(f64::from(k % 7))),
            stop: None,
        })
    });
}

/// One period in contact at 10 kHz without the long steps of the slave side
/// (`sampling.long_substep_s = 0`), beside `engine_period_in_contact` (the default, long steps
/// since issue 14b) in the same run.
#[divan::bench(sample_count = 100, sample_size = 100)]
fn engine_period_in_contact_no_long_steps(bencher: divan::Bencher) {
    let (mut e, mut k, x) = engine_at_with(10000.0, 0.029, 0.0);
    assert!(e.haptic_loop().env.penetration() > 0.0);
    bencher.bench_local(|| {
        let xx = x + 1e-5 * (k % 2) as f64;
        e.intake(from(), &packet(k, xx), 0);
        k += 1;
        e.step(0, 0, false)
    });
}

/// An engine at `rate` [Hz] whose driver has walked the device to `x_target` [m] and held it.
fn engine_at(rate: f64, x_target: f64) -> (Engine<AfmEnvironment>, u64, f64) {
    engine_at_with(rate, x_target, Scenario::default().sampling.long_substep_s)
}

/// [`engine_at`] with the slave side's `sampling.long_substep_s` = `long` [s].
fn engine_at_with(rate: f64, x_target: f64, long: f64) -> (Engine<AfmEnvironment>, u64, f64) {
    let mut s = Scenario::default();
    s.sampling.rate_hz = rate;
    s.sampling.long_substep_s = long;
    s.validate().unwrap();
    let mut e = Engine::new(&s, AfmEnvironment::new(&s));
    let n = (2.0 * rate) as u64;
    let mut x = 0.0;
    for k in 0..n {
        x = x_target * (k as f64 / (0.75 * n as f64)).min(1.0);
        e.intake(from(), &packet(k, x), 0);
        e.step(0, 0, false);
    }
    (e, n, x)
}

fn from() -> SocketAddr {
    "127.0.0.1:40000".parse().unwrap()
}

fn packet(k: u64, x: f64) -> [u8; 40] {
    StatePacket {
        sequence: k,
        driver_time_ns: k,
        position_m: x,
        velocity_m_per_s: None,
    }
    .encode()
}

fn bench_period(bencher: divan::Bencher, rate: f64, x_target: f64, contact: bool) {
    let (mut e, mut k, x) = engine_at(rate, x_target);
    assert_eq!(e.haptic_loop().env.penetration() > 0.0, contact);
    // the hand trembles by one encoder count around the held position
    bencher.bench_local(|| {
        let xx = x + 1e-5 * (k % 2) as f64;
        e.intake(from(), &packet(k, xx), 0);
        k += 1;
        e.step(0, 0, false)
    });
}

#[divan::bench(args = [1000.0, 10000.0], sample_count = 100, sample_size = 100)]
fn engine_period_free_motion(bencher: divan::Bencher, rate: f64) {
    bench_period(bencher, rate, 0.005, false);
}

#[divan::bench(args = [1000.0, 10000.0], sample_count = 100, sample_size = 100)]
fn engine_period_in_contact(bencher: divan::Bencher, rate: f64) {
    bench_period(bencher, rate, 0.029, true);
}
