//! The indentation task: the operator's intended hand trajectory x_d(t), decided at each
//! sample from what the operator sees (the displayed penetration depth, as on the virtual
//! reality display of a nano-telemanipulation station).
//!
//! Phases, in order: approach toward the sample until contact; indent until the penetration
//! reaches the target depth; dwell; retract back to the start (minus an optional overshoot);
//! hold. The intent moves at a constant speed within a sample (first-order hold).

use crate::scenario::TaskParams;
use serde::Serialize;

/// Phase of the indentation task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// Moving toward the sample, not yet in contact.
    Approach,
    /// In contact, pushing to the target depth.
    Indent,
    /// Holding at the target depth.
    Dwell,
    /// Moving back to the start.
    Retract,
    /// Back at the start, holding.
    Hold,
}

impl Phase {
    /// Name as written in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Approach => "approach",
            Phase::Indent => "indent",
            Phase::Dwell => "dwell",
            Phase::Retract => "retract",
            Phase::Hold => "hold",
        }
    }
}

/// The indentation task's state machine.
#[derive(Debug, Clone, PartialEq)]
pub struct IndentationTask {
    params: TaskParams,
    start: f64,
    /// Current phase.
    pub phase: Phase,
    /// Intended hand position x_d at the current sample [m].
    pub intent: f64,
    dwell_started: f64,
    /// Start times of the phases entered so far [s].
    pub transitions: Vec<(Phase, f64)>,
}

impl IndentationTask {
    /// A task starting at device position `x0` [m].
    pub fn new(params: TaskParams, x0: f64) -> Self {
        Self {
            params,
            start: x0,
            phase: Phase::Approach,
            intent: x0,
            dwell_started: 0.0,
            transitions: vec![(Phase::Approach, 0.0)],
        }
    }

    fn enter(&mut self, p: Phase, t: f64) {
        self.phase = p;
        self.transitions.push((p, t));
    }

    /// Decide the intent's speed over the sample starting at `t` [s], given the penetration
    /// depth the operator sees [m] (positive in contact). Returns (x_d at t, x_d at t + T, v_d).
    pub fn update(&mut self, t: f64, period: f64, penetration: f64) -> (f64, f64, f64) {
        let p = self.params;
        if self.phase == Phase::Approach && penetration >= 0.0 {
            self.enter(Phase::Indent, t);
        }
        if self.phase == Phase::Indent && penetration >= p.target_depth_m {
            self.dwell_started = t;
            self.enter(Phase::Dwell, t);
        }
        if self.phase == Phase::Dwell && t - self.dwell_started >= p.dwell_s {
            self.enter(Phase::Retract, t);
        }
        let end = self.start - p.retract_overshoot_m;
        if self.phase == Phase::Retract && self.intent <= end {
            self.enter(Phase::Hold, t);
        }
        let v = match self.phase {
            Phase::Approach => p.approach_speed_m_per_s,
            Phase::Indent => p.indent_speed_m_per_s,
            Phase::Dwell | Phase::Hold => 0.0,
            Phase::Retract => -p.retract_speed_m_per_s,
        };
        let x0 = self.intent;
        let mut x1 = x0 + v * period;
        if self.phase == Phase::Retract && x1 < end {
            x1 = end;
        }
        self.intent = x1;
        (x0, x1, (x1 - x0) / period)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phases_follow_the_displayed_depth() {
        let p = TaskParams::default();
        let mut task = IndentationTask::new(p, 0.0);
        let t = 1e-3;
        // a fake surface: penetration grows with the intent beyond 10 mm
        let mut seen = vec![];
        for k in 0..10_000 {
            let pen = (task.intent - 0.010) * 1e-7;
            task.update(k as f64 * t, t, pen);
            if seen.last() != Some(&task.phase) {
                seen.push(task.phase);
            }
        }
        assert_eq!(
            seen,
            vec![
                Phase::Approach,
                Phase::Indent,
                Phase::Dwell,
                Phase::Retract,
                Phase::Hold
            ]
        );
        assert!(task.intent.abs() < 1e-12, "returns to the start");
        let times: Vec<f64> = task.transitions.iter().map(|x| x.1).collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]));
    }
}
