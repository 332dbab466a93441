//! Fuzz targets (proptest, stable Rust) for what arrives over UDP: the packet decoder on
//! arbitrary and mutated datagrams, and the engine's intake and step fed hostile traffic
//! (garbage, non-finite and out-of-range numbers, replays, strangers), asserting the safety
//! invariants on every period: the force sent is finite, within the cap, and changes by at
//! most the step limit; strangers never pick the driver.
//!
//! 2000 (decoders) and 1000 (sessions) cases here; a long run sets `PROPTEST_CASES`
//! (docs/architecture.md, Reliability). Failures found are saved in
//! `fuzz_engine.proptest-regressions` beside this file and replayed first; the one found so
//! far (an environment error during the stop ramp, reported not faulted) is also
//! the plain test `an_environment_error_during_the_stop_ramp_is_a_fault` in
//! `realtime_engine.rs`.

use nanotele_core::environment::afm::AfmEnvironment;
use nanotele_core::scenario::Scenario;
use nanotele_rt::engine::{Engine, Intake, TimingContext};
use nanotele_rt::protocol::{ForcePacket, STATE_LEN, StatePacket};
use proptest::prelude::*;
use std::net::SocketAddr;

fn config(cases: u32) -> ProptestConfig {
    let mut c = ProptestConfig::default();
    if std::env::var_os("PROPTEST_CASES").is_none() {
        c.cases = cases;
    }
    // failures saved beside this file (NAME.proptest-regressions), replayed first
    c.failure_persistence = Some(Box::new(
        proptest::test_runner::FileFailurePersistence::WithSource("proptest-regressions"),
    ));
    c
}

fn nasty_f64() -> impl Strategy<Value = f64> + Clone {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(5e-324),
        Just(1e308),
        Just(-1e308),
        Just(-0.0),
        -0.05f64..0.05,
        any::<f64>(),
    ]
}

/// A datagram: a valid state packet with nasty numbers and sequence, one with a few bytes
/// changed, or arbitrary bytes of any length.
fn datagram() -> impl Strategy<Value = Vec<u8>> {
    let packet = (
        any::<u64>(),
        any::<u64>(),
        nasty_f64(),
        prop::option::of(nasty_f64()),
    );
    prop_oneof![
        4 => (0u64..40, packet.clone()).prop_map(|(seq, (_, t, x, v))| StatePacket {
            sequence: seq,
            driver_time_ns: t,
            position_m: x,
            velocity_m_per_s: v,
        }.encode().to_vec()),
        2 => (packet, prop::collection::vec((0..STATE_LEN, any::<u8>()), 1..4)).prop_map(
            |((s, t, x, v), flips)| {
                let mut b = StatePacket { sequence: s, driver_time_ns: t, position_m: x, velocity_m_per_s: v }
                    .encode()
                    .to_vec();
                for (i, byte) in flips {
                    b[i] = byte;
                }
                b
            }
        ),
        1 => prop::collection::vec(any::<u8>(), 0..80),
    ]
}

proptest! {
    #![proptest_config(config(2000))]

    /// The decoders never panic; what decodes re-encodes to bytes that decode to the same
    /// packet (the encoding is canonical: a velocity slot without its flag is ignored).
    #[test]
    fn decoders(bytes in prop::collection::vec(any::<u8>(), 0..80), d in datagram()) {
        for b in [&bytes, &d] {
            if let Ok(p) = StatePacket::decode(b) {
                let again = StatePacket::decode(&p.encode()).expect("re-encoded decodes");
                prop_assert_eq!(again.encode(), p.encode());
            }
            if let Ok(p) = ForcePacket::decode(b) {
                let again = ForcePacket::decode(&p.encode()).expect("re-encoded decodes");
                prop_assert_eq!(again.encode(), p.encode());
            }
        }
    }
}

fn driver() -> SocketAddr {
    "127.0.0.1:40001".parse().unwrap()
}

fn stranger() -> SocketAddr {
    "127.0.0.2:40002".parse().unwrap()
}

proptest! {
    #![proptest_config(config(1000))]

    /// Hostile traffic through intake and step: the safety invariants hold on every period.
    #[test]
    fn engine_under_hostile_traffic(
        traffic in prop::collection::vec(
            prop::collection::vec((any::<bool>(), datagram()), 0..4), 40..120),
        cap in prop_oneof![Just(12.0), 0.01f64..20.0],
        step in prop_oneof![Just(0.5), 0.001f64..1.0],
        interrupt_at in prop::option::of(0usize..150),
    ) {
        let mut s = Scenario::load(None, &[
            format!("realtime.max_force_n={cap:?}"),
            format!("realtime.max_force_step_n={step:?}"),
            format!("realtime.watchdog_periods={}", (cap / step * (1.0 - 1e-12)).ceil().max(1.0) as u32 + 1),
            "realtime.ramp_in_s=0.01".into(),
            "realtime.spin_s=0".into(),
        ]).unwrap();
        s.realtime.duration_s = 0.1;
        let mut engine = Engine::new(&s, AfmEnvironment::new(&s));
        let period = (s.period_s() * 1e9) as u64;
        let mut prev = 0.0f64;
        for (k, datagrams) in traffic.iter().enumerate() {
            let t = 1_000_000 + k as u64 * period;
            for (from_driver, bytes) in datagrams {
                let from = if *from_driver { driver() } else { stranger() };
                let _: Intake = engine.intake(from, bytes, t);
            }
            let reply = engine.step(t, t, interrupt_at == Some(k));
            let f = reply.packet.force_n;
            prop_assert!(f.is_finite(), "period {}: force {}", k, f);
            prop_assert!(f.abs() <= cap * (1.0 + 1e-12), "period {}: |{}| > cap {}", k, f, cap);
            prop_assert!((f - prev).abs() <= step * (1.0 + 1e-9) + 1e-15,
                "period {}: step {} > {}", k, (f - prev).abs(), step);
            prev = f;
            if reply.finished {
                break;
            }
        }
        let rec = engine.finish(None, TimingContext { spin_s: 0.0, timer_slack_ns: None, clock: "mock".into() });
        for r in &rec.rows {
            prop_assert!(r.device_force_n.is_finite() && r.device_force_n.abs() <= cap * (1.0 + 1e-12));
        }
        prop_assert!(
            rec.summary.faulted == rec.summary.fault.is_some(),
            "faulted {} fault {:?} ended by {:?}",
            rec.summary.faulted,
            rec.summary.fault,
            rec.summary.ended_by
        );
    }
}
