//! The real-time engine without sockets: the deadline runner on a mock clock and an in-memory
//! transport. Offline and real-time paths share the loop (same forces, bit for bit, for the
//! same device trajectory; the emulated driver in lockstep reproduces the offline run), bad
//! packets never move the force, the watchdog and the stop ramp.

use nanotele_core::environment::afm::AfmEnvironment;
use nanotele_core::scenario::Scenario;
use nanotele_core::sim::HapticLoop;
use nanotele_rt::clock::{Clock, MockClock};
use nanotele_rt::emulator::EmulatedDevice;
use nanotele_rt::engine::{Engine, SessionRecord, TimingContext};
use nanotele_rt::protocol::{ForcePacket, STATE_LEN, StatePacket, Status};
use nanotele_rt::runner::{RunOutcome, RunnerTiming, run};
use nanotele_rt::safety::EndReason;
use nanotele_rt::transport::MemoryTransport;
use std::cell::RefCell;
use std::net::SocketAddr;
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

mod common;
use common::{START_NS, driver, neutral, period_ns, state};

fn stranger() -> SocketAddr {
    "127.0.0.2:40002".parse().unwrap()
}

/// Run a session on the mock clock with what is already scripted in `t`.
fn session(s: &Scenario, clock: &Rc<MockClock>, t: &mut MemoryTransport) -> SessionRecord {
    session_with_stop(s, clock, t, &AtomicBool::new(false))
}

fn session_with_stop(
    s: &Scenario,
    clock: &Rc<MockClock>,
    t: &mut MemoryTransport,
    stop: &AtomicBool,
) -> SessionRecord {
    let mut engine = Engine::new(s, AfmEnvironment::new(s));
    let outcome = run(&mut engine, &**clock, t, RunnerTiming::new(s), stop);
    assert!(matches!(outcome, RunOutcome::Finished), "{outcome:?}");
    engine.finish(
        None,
        TimingContext {
            spin_s: 0.0,
            timer_slack_ns: None,
            clock: "mock".into(),
        },
    )
}

/// Replay `positions` as the driver's packets, packet k arriving at START + k T + delay(k).
fn replay(s: &Scenario, positions: &[f64], delay: impl Fn(usize) -> u64) -> SessionRecord {
    let clock = Rc::new(MockClock::at(0));
    let mut t = MemoryTransport::new(clock.clone());
    let p = period_ns(s);
    for (k, &x) in positions.iter().enumerate() {
        t.deliver(
            START_NS + k as u64 * p + delay(k),
            driver(),
            state(k as u64, x),
        );
    }
    session(s, &clock, &mut t)
}

fn assert_same_forces_as_offline(s: &Scenario) {
    let off = nanotele_core::sim::run(s).unwrap();
    assert!(off.summary.complete && off.summary.first_contact_s.is_some());
    let xs: Vec<f64> = off.rows.iter().map(|r| r.encoder_position_m).collect();
    let rt = replay(s, &xs, |_| 0);
    assert_eq!(rt.rows.len(), xs.len() + 1, "n periods and the stop period");
    for (k, (a, b)) in rt.rows.iter().zip(&off.rows).enumerate() {
        assert!(a.fresh, "period {k}");
        assert_eq!(a.encoder_position_m, b.encoder_position_m, "period {k}");
        assert_eq!(a.loop_force_n, b.device_force_n, "loop force, period {k}");
        assert_eq!(a.device_force_n, b.device_force_n, "sent force, period {k}");
        assert_eq!(a.tip_force_n, b.tip_force_n, "tip force, period {k}");
    }
    let last = rt.rows.last().unwrap();
    assert_eq!(last.device_force_n, 0.0);
    assert!(Status(last.status).has(Status::ENDED));
    assert_eq!(rt.summary.ended_by, Some(EndReason::Duration));
    assert!(rt.summary.complete && !rt.summary.faulted);
}

#[test]
fn offline_trajectory_replayed_gives_the_offline_forces_at_1_khz() {
    assert_same_forces_as_offline(&neutral(&[]));
}

#[test]
fn offline_trajectory_replayed_gives_the_offline_forces_at_10_khz() {
    assert_same_forces_as_offline(&neutral(&[
        "sampling.rate_hz=10000",
        "task.duration_s=1.0",
        "damping.mode=adaptive",
    ]));
}

/// The emulated driver (the example driver's device) answering each reply: the whole
/// closed loop through the engine is the offline run.
#[test]
fn emulated_driver_in_lockstep_reproduces_the_offline_run() {
    let s = neutral(&["task.duration_s=1.5"]);
    let off = nanotele_core::sim::run(&s).unwrap();
    let n = off.rows.len() as u64;
    let clock = Rc::new(MockClock::at(0));
    let mut t = MemoryTransport::new(clock.clone());
    let p = period_ns(&s);
    let dev = Rc::new(RefCell::new(EmulatedDevice::new(&s)));
    t.deliver(START_NS, driver(), state(0, dev.borrow_mut().measure()));
    let d = dev.clone();
    let mut answered = None;
    t.respond_with(Box::new(move |_now, bytes| {
        let r = ForcePacket::decode(bytes).unwrap();
        if answered == Some(r.sequence) {
            return vec![]; // a stale reply: the driver already holds this force
        }
        answered = Some(r.sequence);
        let mut d = d.borrow_mut();
        d.advance(Some((r.force_n, r.penetration_m)));
        let k = r.sequence + 1;
        if k >= n {
            return vec![];
        }
        vec![(START_NS + k * p, driver(), state(k, d.measure()))]
    }));
    let rt = session(&s, &clock, &mut t);
    for (k, (a, b)) in rt.rows.iter().zip(&off.rows).enumerate() {
        assert!(a.fresh, "period {k}");
        assert_eq!(a.encoder_position_m, b.encoder_position_m, "period {k}");
        assert_eq!(a.device_force_n, b.device_force_n, "period {k}");
    }
    assert_eq!(dev.borrow().ticks(), n);
    assert!(rt.summary.first_contact_s.is_some());
}

/// Late packets (stale periods, then two packets in one period): the forces are the loop's
/// for the positions the engine held, i.e. the offline loop fed the same held samples.
#[test]
fn late_packets_hold_the_last_position_and_the_loop_sees_exactly_that() {
    let s = neutral(&["task.duration_s=1.5", "realtime.watchdog_periods=5"]);
    let off = nanotele_core::sim::run(&s).unwrap();
    let xs: Vec<f64> = off.rows.iter().map(|r| r.encoder_position_m).collect();
    let p = period_ns(&s);
    // one packet in 13 arrives 0.8 T late: after its deadline
    let rt = replay(&s, &xs, |k| if k % 13 == 5 { p * 8 / 10 } else { 0 });
    let sm = &rt.summary;
    assert!(
        sm.stale_periods >= 100 && sm.packets.superseded >= 100,
        "{sm:?}"
    );
    let mut lp = HapticLoop::new(&s, AfmEnvironment::new(&s));
    for r in &rt.rows[..xs.len()] {
        let o = lp.sample(r.encoder_position_m).unwrap();
        assert_eq!(r.loop_force_n, o.force, "period {}", r.period);
        assert_eq!(r.fresh, r.period % 13 != 5, "period {}", r.period);
    }
    assert_eq!(sm.dropped, 0);
}

#[derive(Clone, Copy, Debug)]
enum Bad {
    Truncated,
    Empty,
    Oversized,
    Huge,
    WrongMagic,
    WrongVersion,
    Malformed,
    NanPosition,
    InfVelocity,
    OutOfRange,
    Duplicate,
    OutOfOrder,
    Foreign,
}

const ALL_BAD: [Bad; 13] = [
    Bad::Truncated,
    Bad::Empty,
    Bad::Oversized,
    Bad::Huge,
    Bad::WrongMagic,
    Bad::WrongVersion,
    Bad::Malformed,
    Bad::NanPosition,
    Bad::InfVelocity,
    Bad::OutOfRange,
    Bad::Duplicate,
    Bad::OutOfOrder,
    Bad::Foreign,
];

/// A bad datagram for period k whose legitimate packet had sequence k; every kind that
/// carries numbers carries a position far from the driver's (0.5 m).
fn bad(kind: Bad, k: u64) -> (SocketAddr, Vec<u8>) {
    let good = state(k, 0.5);
    let mut b = good.clone();
    match kind {
        Bad::Truncated => b.truncate(STATE_LEN - 3),
        Bad::Empty => b.clear(),
        Bad::Oversized => b.push(0),
        Bad::Huge => b.resize(60_000, 7),
        Bad::WrongMagic => b[0..4].copy_from_slice(b"NTLF"),
        Bad::WrongVersion => b[4] = 9,
        Bad::Malformed => b[7] = 0x40,
        Bad::NanPosition => return (driver(), state(k + 1, f64::NAN)),
        Bad::InfVelocity => {
            let p = StatePacket {
                sequence: k + 1,
                driver_time_ns: 0,
                position_m: 0.5,
                velocity_m_per_s: Some(f64::INFINITY),
            };
            return (driver(), p.encode().to_vec());
        }
        Bad::OutOfRange => return (driver(), state(k + 1, 5.0)),
        Bad::Duplicate => return (driver(), good),
        Bad::OutOfOrder => return (driver(), state(k.saturating_sub(3), 0.5)),
        Bad::Foreign => return (stranger(), state(k + 1_000_000, 0.5)),
    }
    (driver(), b)
}

#[test]
fn bad_packets_are_dropped_counted_and_never_move_the_force() {
    // default safety layer, so the cap, ramp-in and step limit are in the path too
    let mut s = Scenario::load(
        None,
        &["task.duration_s=1.2".into(), "realtime.spin_s=0".into()],
    )
    .unwrap();
    s.realtime.duration_s = 1.2;
    let off = nanotele_core::sim::run(&s).unwrap();
    let xs: Vec<f64> = off.rows.iter().map(|r| r.encoder_position_m).collect();
    let p = period_ns(&s);
    let clean = replay(&s, &xs, |_| 0);

    let clock = Rc::new(MockClock::at(0));
    let mut t = MemoryTransport::new(clock.clone());
    let mut expected = [0u64; 13];
    for (k, &x) in xs.iter().enumerate() {
        let k = k as u64;
        let at = START_NS + k * p;
        t.deliver(at, driver(), state(k, x));
        if k == 0 {
            continue; // the first packet opens the session
        }
        // after the good packet, before and after the deadline (START + (k + 1/2) T)
        let i = (k as usize) % 13;
        let (from, bytes) = bad(ALL_BAD[i], k);
        expected[i] += 1;
        t.deliver(at + p / 4, from, bytes);
        let (from, bytes) = bad(ALL_BAD[(i + 5) % 13], k);
        expected[(i + 5) % 13] += 1;
        t.deliver(at + p * 3 / 4, from, bytes);
        // a flood from a second address through 200 ms of the session
        if (300..500).contains(&k) {
            for j in 0..20 {
                t.deliver(at + j * p / 20, stranger(), state(k + 7, -0.9));
            }
            expected[12] += 20;
        }
    }
    let dirty = session(&s, &clock, &mut t);
    assert_eq!(dirty.rows.len(), clean.rows.len());
    for (a, b) in dirty.rows.iter().zip(&clean.rows) {
        assert_eq!(a.device_force_n, b.device_force_n, "period {}", a.period);
        assert_eq!(a.loop_force_n, b.loop_force_n, "period {}", a.period);
        assert_eq!(a.encoder_position_m, b.encoder_position_m);
        assert_eq!(a.sequence, b.sequence);
        assert_eq!(a.fresh, b.fresh);
    }
    assert!(
        clean.summary.max_device_force_n > 0.3,
        "the force is not trivially zero"
    );
    let c = dirty.summary.packets;
    let n = |b: Bad| expected[b as usize];
    assert_eq!(c.truncated, n(Bad::Truncated) + n(Bad::Empty));
    assert_eq!(c.oversized, n(Bad::Oversized) + n(Bad::Huge));
    assert_eq!(c.wrong_magic, n(Bad::WrongMagic));
    assert_eq!(c.wrong_version, n(Bad::WrongVersion));
    assert_eq!(c.malformed, n(Bad::Malformed));
    assert_eq!(c.non_finite, n(Bad::NanPosition) + n(Bad::InfVelocity));
    assert_eq!(c.out_of_range, n(Bad::OutOfRange));
    assert_eq!(c.duplicate, n(Bad::Duplicate));
    assert_eq!(c.out_of_order, n(Bad::OutOfOrder));
    assert_eq!(c.foreign_source, n(Bad::Foreign));
    assert_eq!(c.accepted, xs.len() as u64);
    assert_eq!(c.superseded, 0);
    assert_eq!(dirty.summary.dropped, expected.iter().sum::<u64>());
    assert!(dirty.summary.complete && !dirty.summary.faulted);
    assert_eq!(dirty.summary.driver.as_deref(), Some("127.0.0.1:40001"));
}

#[test]
fn the_first_valid_packet_picks_the_driver() {
    let s = neutral(&["task.duration_s=0.05"]);
    let clock = Rc::new(MockClock::at(0));
    let mut t = MemoryTransport::new(clock.clone());
    let p = period_ns(&s);
    // garbage from the stranger first does not claim the session; its valid packet later
    // is foreign
    t.deliver(START_NS - 10, stranger(), vec![1, 2, 3]);
    for k in 0..50u64 {
        t.deliver(START_NS + k * p, driver(), state(k, 1e-3));
        t.deliver(START_NS + k * p + 1, stranger(), state(k + 1, 2e-3));
    }
    let rt = session(&s, &clock, &mut t);
    assert_eq!(rt.summary.driver.as_deref(), Some("127.0.0.1:40001"));
    assert_eq!(rt.summary.packets.truncated, 1);
    assert_eq!(rt.summary.packets.foreign_source, 50);
    assert!(rt.rows.iter().all(|r| r.encoder_position_m == 1e-3));
    assert!(t.sent.iter().all(|(_, to, _)| *to == driver()));
}

#[test]
fn silence_ramps_the_force_to_zero_within_the_watchdog_and_faults() {
    let s = Scenario::load(
        None,
        &[
            "realtime.max_force_n=1.0".into(),
            "realtime.max_force_step_n=0.1".into(),
            "realtime.watchdog_periods=20".into(),
            "realtime.spin_s=0".into(),
        ],
    )
    .unwrap();
    let off = nanotele_core::sim::run(&s).unwrap();
    // the driver stops at 1.3 s, in contact with the cap binding
    let stop = 1300;
    let xs: Vec<f64> = off.rows[..stop]
        .iter()
        .map(|r| r.encoder_position_m)
        .collect();
    let rt = replay(&s, &xs, |_| 0);
    let n = 20;
    assert_eq!(rt.rows.len(), stop + n);
    let f0 = rt.rows[stop - 1].device_force_n;
    assert!(f0.abs() > 0.5, "in contact: {f0}");
    assert!(rt.rows.iter().any(|r| r.saturated));
    for (m, r) in rt.rows[stop..].iter().enumerate() {
        let m = m + 1;
        assert!(!r.fresh && r.silent_periods as usize == m);
        let want = f0 * (1.0 - m as f64 / n as f64);
        assert!((r.device_force_n - want).abs() < 1e-12, "m = {m}");
        assert_eq!(r.faulted, m == n);
    }
    let last = rt.rows.last().unwrap();
    assert_eq!(last.device_force_n, 0.0);
    assert!(Status(last.status).has(Status::ENDED) && Status(last.status).has(Status::FAULTED));
    assert!(rt.summary.faulted && !rt.summary.complete);
    assert_eq!(rt.summary.ended_by, Some(EndReason::Watchdog));
    assert!(rt.summary.max_device_force_n <= 1.0);
    assert!(rt.summary.max_force_step_n <= 0.1 + 1e-12);
    assert!(rt.summary.fault.as_deref().unwrap().contains("20 periods"));
}

#[test]
fn a_stop_request_ramps_down_and_ends_cleanly() {
    let mut s = Scenario::default();
    s.realtime.spin_s = 0.0;
    let off = nanotele_core::sim::run(&s).unwrap();
    let clock = Rc::new(MockClock::at(0));
    let mut t = MemoryTransport::new(clock.clone());
    let p = period_ns(&s);
    for (k, r) in off.rows.iter().enumerate() {
        t.deliver(
            START_NS + k as u64 * p,
            driver(),
            state(k as u64, r.encoder_position_m),
        );
    }
    // Ctrl-C arrives while the reply to period 1500 goes out
    let stop = Arc::new(AtomicBool::new(false));
    let st = stop.clone();
    t.respond_with(Box::new(move |_, b| {
        if ForcePacket::decode(b).unwrap().period == 1500 {
            st.store(true, Ordering::Relaxed);
        }
        vec![]
    }));
    let rt = session_with_stop(&s, &clock, &mut t, &stop);
    let n = s.realtime.watchdog_periods as usize;
    assert_eq!(rt.rows.len(), 1501 + n);
    let f0 = rt.rows[1500].device_force_n;
    assert!(f0.abs() > 0.5);
    for w in rt.rows[1500..].windows(2) {
        assert!(w[1].device_force_n.abs() <= w[0].device_force_n.abs());
        assert!(w[1].ramping && w[1].fresh && !w[1].faulted);
    }
    assert_eq!(rt.rows.last().unwrap().device_force_n, 0.0);
    assert_eq!(rt.summary.ended_by, Some(EndReason::Interrupted));
    assert!(rt.summary.complete && !rt.summary.faulted);
    let (_, _, last) = t.sent.last().unwrap();
    assert!(ForcePacket::decode(last).unwrap().status.has(Status::ENDED));
}

#[test]
fn no_driver_times_out() {
    let mut s = Scenario::default();
    s.realtime.connect_timeout_s = 0.3;
    let clock = Rc::new(MockClock::at(0));
    let mut t = MemoryTransport::new(clock.clone());
    let mut engine = Engine::new(&s, AfmEnvironment::new(&s));
    let out = run(
        &mut engine,
        &*clock,
        &mut t,
        RunnerTiming::new(&s),
        &AtomicBool::new(false),
    );
    assert!(matches!(out, RunOutcome::NoDriver));
    assert!(clock.now_ns() >= 300_000_000);
    assert!(engine.rows().is_empty());
}

/// The timing record on the mock clock: deadlines are met exactly, round trip is the wait
/// from arrival to the deadline (the offset, half a period).
#[test]
fn timing_on_the_mock_clock_is_the_designed_phase() {
    let s = neutral(&["task.duration_s=0.2"]);
    let xs = vec![0.0; 200];
    let rt = replay(&s, &xs, |_| 0);
    assert_eq!(rt.timing.jitter.max_us, 0.0);
    assert_eq!(rt.timing.round_trip.p50_us, 500.0);
    assert_eq!(rt.timing.round_trip.max_us, 500.0);
    assert_eq!(rt.timing.overruns, 0);
    assert!(rt.rows.iter().all(|r| r.reply_sent));
}

/// A first packet 200 us late anchors the schedule badly; the phase tracking brings the wait
/// from arrival to deadline back to the offset (500 us at 1 kHz) within 100 periods.
#[test]
fn phase_tracking_corrects_a_late_first_packet() {
    let s = neutral(&["task.duration_s=0.3", "realtime.watchdog_periods=5"]);
    let xs = vec![0.0; 300];
    let rt = replay(&s, &xs, |k| if k == 0 { 200_000 } else { 0 });
    let wait: Vec<f64> = rt.rows[..300].iter().map(|r| r.round_trip_us).collect();
    assert_eq!(wait[0], 500.0);
    assert!((wait[1] - 700.0).abs() < 1e-9, "{}", wait[1]);
    assert!(wait.windows(2).skip(1).all(|w| w[1] <= w[0]), "monotone");
    assert!(
        wait[100..].iter().all(|w| (w - 500.0).abs() < 1.0),
        "{:?}",
        &wait[95..105]
    );
    assert!(rt.rows[..300].iter().all(|r| r.fresh));
}

/// An environment whose force turns NaN after `after` steps without reporting an error (what
/// an overflowing curve table did).
struct TurnsNan {
    steps: usize,
    after: usize,
}

impl nanotele_core::environment::Environment for TurnsNan {
    fn step(
        &mut self,
        _x: f64,
        _v: f64,
    ) -> Result<f64, nanotele_core::environment::EnvironmentError> {
        self.steps += 1;
        Ok(if self.steps > self.after {
            f64::NAN
        } else {
            0.0
        })
    }
    fn probe(&self, _x: f64, _v: f64) -> f64 {
        0.0
    }
    fn penetration(&self) -> f64 {
        -1.0
    }
    fn record(&self) -> nanotele_core::environment::EnvironmentRecord {
        nanotele_core::environment::EnvironmentRecord::empty(0.0, 1.0)
    }
}

/// Regression found by `tests/fuzz_engine.rs`: an environment error while the stop ramp of
/// a stop request runs was reported `faulted: false` with a fault text.
#[test]
fn an_environment_error_during_the_stop_ramp_is_a_fault() {
    struct FailsAt(usize, usize);
    impl nanotele_core::environment::Environment for FailsAt {
        fn step(
            &mut self,
            _x: f64,
            _v: f64,
        ) -> Result<f64, nanotele_core::environment::EnvironmentError> {
            self.0 += 1;
            if self.0 > self.1 {
                Err(nanotele_core::environment::EnvironmentError {
                    block: nanotele_core::physics::Block::Network,
                    detail: "test failure".into(),
                })
            } else {
                Ok(1.0)
            }
        }
        fn probe(&self, _x: f64, _v: f64) -> f64 {
            1.0
        }
        fn penetration(&self) -> f64 {
            -1.0
        }
        fn record(&self) -> nanotele_core::environment::EnvironmentRecord {
            nanotele_core::environment::EnvironmentRecord::empty(0.0, 1.0)
        }
    }
    // the stop request at period 5 starts the end ramp; the environment fails during it
    let mut s = Scenario::load(None, &["realtime.spin_s=0".into()]).unwrap();
    s.realtime.duration_s = 0.2;
    let mut engine = Engine::new(&s, FailsAt(0, 8));
    let p = period_ns(&s);
    for k in 0..40u64 {
        let t = START_NS + k * p;
        engine.intake(driver(), &state(k, 0.0), t);
        if engine.step(t, t, k >= 5).finished {
            break;
        }
    }
    let rt = engine.finish(
        None,
        TimingContext {
            spin_s: 0.0,
            timer_slack_ns: None,
            clock: "mock".into(),
        },
    );
    assert!(rt.summary.faulted, "{:?}", rt.summary.fault);
    assert!(!rt.summary.complete);
    assert!(
        rt.summary
            .fault
            .as_deref()
            .unwrap()
            .contains("test failure")
    );
}

#[test]
fn a_non_finite_force_faults_the_session_and_names_the_fault() {
    let s = neutral(&["task.duration_s=0.2"]);
    let clock = Rc::new(MockClock::at(0));
    let mut t = MemoryTransport::new(clock.clone());
    let p = period_ns(&s);
    for k in 0..200u64 {
        t.deliver(START_NS + k * p, driver(), state(k, 0.0));
    }
    let mut engine = Engine::new(
        &s,
        TurnsNan {
            steps: 0,
            after: 50,
        },
    );
    let outcome = run(
        &mut engine,
        &*clock,
        &mut t,
        RunnerTiming::new(&s),
        &AtomicBool::new(false),
    );
    assert!(matches!(outcome, RunOutcome::Finished), "{outcome:?}");
    let rt = engine.finish(
        None,
        TimingContext {
            spin_s: 0.0,
            timer_slack_ns: None,
            clock: "mock".into(),
        },
    );
    assert!(rt.summary.faulted && !rt.summary.complete);
    let fault = rt
        .summary
        .fault
        .as_deref()
        .expect("a faulted session names its fault");
    assert!(
        fault.contains("non-finite") && fault.contains("50"),
        "{fault}"
    );
    assert!(rt.rows.iter().all(|r| r.device_force_n.is_finite()));
}

/// The engine builds the slave side's stiffness-table entries before its loop starts: a
/// session at 10 kHz through the snap-in and the bounces builds none inside a period (before,
/// the first bounce built tens, one ~0.8 ms overrun). A cantilever mass of its own, so that no
/// other test fills the same tables meanwhile.
#[test]
fn no_table_entry_is_built_inside_the_loop() {
    let set = ["sampling.rate_hz=10000", "task.duration_s=1.0"];
    // the trajectory from the default cantilever (its tables are not the session's)
    let off = nanotele_core::sim::run(&neutral(&set)).unwrap();
    let s = neutral(&[set[0], set[1], "cantilever.mass_kg=4.5000000001e-11"]);
    assert!(off.summary.first_contact_s.is_some());
    let xs: Vec<f64> = off.rows.iter().map(|r| r.encoder_position_m).collect();
    let clock = Rc::new(MockClock::at(0));
    let mut t = MemoryTransport::new(clock.clone());
    let p = period_ns(&s);
    for (k, &x) in xs.iter().enumerate() {
        t.deliver(START_NS + k as u64 * p, driver(), state(k as u64, x));
    }
    let mut engine = Engine::new(&s, AfmEnvironment::new(&s));
    let built = engine.haptic_loop().env.slave.table_entries_built();
    assert_eq!(engine.prefilled(), built);
    let outcome = run(
        &mut engine,
        &*clock,
        &mut t,
        RunnerTiming::new(&s),
        &AtomicBool::new(false),
    );
    assert!(matches!(outcome, RunOutcome::Finished), "{outcome:?}");
    assert_eq!(
        engine.haptic_loop().env.slave.table_entries_built(),
        built,
        "entries built inside the loop"
    );
    assert!(
        engine.rows().iter().any(|r| r.tip_force_n > 0.0),
        "in contact"
    );
    assert!(built > 100, "{built}");
    assert_eq!(engine.haptic_loop().env.slave.prefill_tables(), 0);
}
