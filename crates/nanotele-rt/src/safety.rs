//! The safety layer between the loop's force and the device, as device SDKs do it: ramp-in,
//! force cap, limit on the change per period, and a watchdog.
//!
//! Per period, in this order:
//! - a session that is over (faulted or stopped) commands 0;
//! - an ending (environment failure: faulted; stop request: not) ramps the last commanded
//!   force f0 linearly to zero, f0 (1 - m / N) at its m-th period, and the session is over
//!   when it reaches 0;
//! - silence (no new packet) ramps the same way from the force commanded before the first
//!   silent period; a packet before the N-th silent period resumes the loop's force, the N-th
//!   marks the session faulted;
//! - otherwise the loop's force times the ramp-in factor min(1, (k + 1) / K), clamped to
//!   [-cap, cap], then to within `step` of the last commanded force.
//!
//! The ramps change the force by at most f0 / N <= cap / N per period, so with N >= cap / step
//! (checked by `Scenario::validate`) every commanded force obeys both limits.

use nanotele_core::scenario::RealtimeParams;
use serde::Serialize;

/// Limits of the safety layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyLimits {
    /// Force cap [N].
    pub max_force_n: f64,
    /// Largest change per period [N].
    pub max_step_n: f64,
    /// Ramp-in periods K (0: none).
    pub ramp_in_periods: u64,
    /// Watchdog periods N (also the length of the ending ramps).
    pub watchdog_periods: u32,
}

impl SafetyLimits {
    /// From the scenario's `[realtime]` section at sample period `t` [s].
    pub fn new(r: &RealtimeParams, t: f64) -> Self {
        Self {
            max_force_n: r.max_force_n,
            max_step_n: r.max_force_step_n,
            ramp_in_periods: r.ramp_in_periods(t),
            watchdog_periods: r.watchdog_periods.max(1),
        }
    }
}

/// Why a session ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum EndReason {
    /// Its duration was reached.
    Duration,
    /// A stop was requested (Ctrl-C).
    Interrupted,
    /// The driver fell silent for N periods.
    Watchdog,
    /// The environment failed (diverged, or gave a non-finite force).
    Environment,
}

impl EndReason {
    /// Whether this end faults the session.
    pub fn faults(self) -> bool {
        matches!(self, EndReason::Watchdog | EndReason::Environment)
    }
}

/// What the safety layer is told each period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyInput {
    /// A new packet arrived for this period.
    pub fresh: bool,
    /// The loop's force [N]; `None` when the environment failed (or its force is not finite).
    pub loop_force_n: Option<f64>,
    /// End the session now (duration or interrupt), with this reason.
    pub stop: Option<EndReason>,
}

/// What it commands.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SafetyOutput {
    /// Force to command [N].
    pub force_n: f64,
    /// The cap or the step limit changed the force.
    pub saturated: bool,
    /// A ramp (in, silence, ending) shaped the force.
    pub ramping: bool,
    /// The session is faulted.
    pub faulted: bool,
    /// The session is over: this is its last period.
    pub finished: bool,
    /// Consecutive periods without a new packet, this one included.
    pub silent_periods: u32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Ramp {
    from: f64,
    m: u32,
    reason: EndReason,
}

/// The safety layer's state.
#[derive(Debug, Clone, PartialEq)]
pub struct Safety {
    limits: SafetyLimits,
    k: u64,
    last: f64,
    silent: u32,
    silence_from: f64,
    ending: Option<Ramp>,
    end: Option<EndReason>,
}

impl Safety {
    /// A session about to start, with zero force commanded.
    pub fn new(limits: SafetyLimits) -> Self {
        Self {
            limits,
            k: 0,
            last: 0.0,
            silent: 0,
            silence_from: 0.0,
            ending: None,
            end: None,
        }
    }

    /// The limits.
    pub fn limits(&self) -> &SafetyLimits {
        &self.limits
    }

    /// Why the session ended, once it has.
    pub fn end(&self) -> Option<EndReason> {
        self.end
    }

    /// Whether the session is faulted (also while its fault ramp runs).
    pub fn faulted(&self) -> bool {
        self.end.is_some_and(EndReason::faults) || self.ending.is_some_and(|r| r.reason.faults())
    }

    /// One period.
    pub fn step(&mut self, input: SafetyInput) -> SafetyOutput {
        let n = self.limits.watchdog_periods;
        self.silent = if input.fresh {
            0
        } else {
            self.silent.saturating_add(1)
        };
        let mut out = SafetyOutput {
            silent_periods: self.silent,
            ..SafetyOutput::default()
        };
        if self.end.is_some() {
            out.faulted = self.faulted();
            out.finished = true;
            self.last = 0.0;
            return out;
        }
        if self.ending.is_none() {
            let failed = !input.loop_force_n.is_some_and(f64::is_finite);
            let reason = if failed {
                Some(EndReason::Environment)
            } else {
                input.stop
            };
            if let Some(reason) = reason {
                self.ending = Some(Ramp {
                    from: self.last,
                    m: 0,
                    reason,
                });
            }
        }
        let ramp = |from: f64, m: u32| {
            if m >= n {
                0.0
            } else {
                from * (1.0 - f64::from(m) / f64::from(n))
            }
        };
        if let Some(r) = self.ending.as_mut() {
            r.m += 1;
            out.force_n = ramp(r.from, r.m);
            out.ramping = true;
            if out.force_n == 0.0 {
                self.end = Some(r.reason);
                out.finished = true;
            }
        } else if self.silent > 0 {
            if self.silent == 1 {
                self.silence_from = self.last;
            }
            out.force_n = ramp(self.silence_from, self.silent);
            out.ramping = true;
            if self.silent >= n {
                self.end = Some(EndReason::Watchdog);
                out.finished = true;
            }
        } else {
            let f = input.loop_force_n.unwrap_or(0.0);
            let k = self.limits.ramp_in_periods;
            let scale = if self.k + 1 >= k {
                1.0
            } else {
                (self.k + 1) as f64 / k as f64
            };
            out.ramping = scale < 1.0;
            let target = f * scale;
            let cap = self.limits.max_force_n;
            let capped = target.clamp(-cap, cap);
            let step = self.limits.max_step_n;
            let limited = capped.clamp(self.last - step, self.last + step);
            out.saturated = capped != target || limited != capped;
            out.force_n = limited;
        }
        out.faulted = self.faulted();
        self.last = out.force_n;
        self.k += 1;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> SafetyLimits {
        SafetyLimits {
            max_force_n: 2.0,
            max_step_n: 0.25,
            ramp_in_periods: 4,
            watchdog_periods: 10,
        }
    }

    fn fresh(f: f64) -> SafetyInput {
        SafetyInput {
            fresh: true,
            loop_force_n: Some(f),
            stop: None,
        }
    }

    fn silent(f: f64) -> SafetyInput {
        SafetyInput {
            fresh: false,
            ..fresh(f)
        }
    }

    #[test]
    fn ramp_in_scales_the_force() {
        let mut s = Safety::new(SafetyLimits {
            max_step_n: 10.0,
            ..limits()
        });
        let f: Vec<f64> = (0..6).map(|_| s.step(fresh(1.0)).force_n).collect();
        assert_eq!(f, vec![0.25, 0.5, 0.75, 1.0, 1.0, 1.0]);
        let mut s = Safety::new(SafetyLimits {
            ramp_in_periods: 0,
            ..limits()
        });
        let o = s.step(fresh(0.1));
        assert_eq!(o.force_n, 0.1);
        assert!(!o.ramping && !o.saturated);
    }

    #[test]
    fn cap_and_step_limit_bind_and_say_so() {
        let mut s = Safety::new(SafetyLimits {
            ramp_in_periods: 0,
            ..limits()
        });
        let mut last = 0.0;
        for k in 0..30 {
            let target = if k < 10 { 5.0 } else { -5.0 };
            let o = s.step(fresh(target));
            assert!(o.force_n.abs() <= 2.0);
            assert!((o.force_n - last).abs() <= 0.25 + 1e-15);
            assert!(o.saturated);
            last = o.force_n;
        }
        assert_eq!(last, -2.0);
        // a small change inside the limits passes untouched
        let o = s.step(fresh(-1.9));
        assert_eq!(o.force_n, -1.9);
        assert!(!o.saturated);
    }

    #[test]
    fn watchdog_ramps_to_zero_in_n_silent_periods_then_faults() {
        let mut s = Safety::new(SafetyLimits {
            ramp_in_periods: 0,
            max_step_n: 1.0,
            ..limits()
        });
        for _ in 0..5 {
            s.step(fresh(1.5));
        }
        let mut f = vec![];
        for m in 1..=10 {
            let o = s.step(silent(1.5));
            assert_eq!(o.silent_periods, m);
            assert_eq!(o.finished, m == 10);
            assert_eq!(o.faulted, m == 10);
            f.push(o.force_n);
        }
        for (m, v) in f.iter().enumerate() {
            assert!((v - 1.5 * (1.0 - (m + 1) as f64 / 10.0)).abs() < 1e-12);
        }
        assert_eq!(*f.last().unwrap(), 0.0);
        assert_eq!(s.end(), Some(EndReason::Watchdog));
        // once over, always zero, even if the driver comes back
        let o = s.step(fresh(1.5));
        assert_eq!((o.force_n, o.faulted, o.finished), (0.0, true, true));
    }

    #[test]
    fn a_packet_before_the_watchdog_resumes_within_the_step_limit() {
        let mut s = Safety::new(SafetyLimits {
            ramp_in_periods: 0,
            max_step_n: 0.3,
            ..limits()
        });
        for _ in 0..10 {
            s.step(fresh(2.0));
        }
        for _ in 0..5 {
            s.step(silent(2.0));
        }
        let o = s.step(fresh(2.0));
        assert!(!o.faulted && !o.finished && o.saturated);
        assert!((o.force_n - 1.3).abs() < 1e-12, "{}", o.force_n);
        assert_eq!(o.silent_periods, 0);
    }

    #[test]
    fn stop_and_environment_failure_ramp_down() {
        let base = SafetyLimits {
            ramp_in_periods: 0,
            max_step_n: 1.0,
            ..limits()
        };
        for (input, reason) in [
            (
                SafetyInput {
                    stop: Some(EndReason::Interrupted),
                    ..fresh(1.0)
                },
                EndReason::Interrupted,
            ),
            (
                SafetyInput {
                    loop_force_n: None,
                    ..fresh(1.0)
                },
                EndReason::Environment,
            ),
            (
                SafetyInput {
                    loop_force_n: Some(f64::NAN),
                    ..fresh(1.0)
                },
                EndReason::Environment,
            ),
        ] {
            let mut s = Safety::new(base);
            for _ in 0..3 {
                s.step(fresh(1.0));
            }
            let mut n = 0;
            let mut last = 1.0;
            loop {
                let o = s.step(input);
                n += 1;
                assert!(o.ramping);
                assert!(o.force_n <= last && last - o.force_n <= 0.1 + 1e-12);
                assert_eq!(o.faulted, reason.faults());
                last = o.force_n;
                if o.finished {
                    break;
                }
                assert!(n < 10);
            }
            assert_eq!((n, last), (10, 0.0));
            assert_eq!(s.end(), Some(reason));
        }
        // a stop with no force commanded ends at once
        let mut s = Safety::new(base);
        let o = s.step(SafetyInput {
            stop: Some(EndReason::Duration),
            ..fresh(0.0)
        });
        assert!(o.finished && !o.faulted);
    }
}
