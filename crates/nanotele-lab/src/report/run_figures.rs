//! The figures of a run, as in the paper's Fig. 11-17: master and scaled slave positions, the
//! tip-surface distance, the force reflected to the operator with its van der Waals, contact and
//! adhesion phases marked, and the adaptive damping; and the force curve of Fig. 3.

use crate::experiment::force_curve::ForceCurve;
use crate::experiment::learn::EvalPhase;
use crate::figure::{Figure, Series, Span};
use nanotele_core::sim::Row;

/// The phase of each row, as the network evaluation defines it
/// ([`crate::experiment::learn::EvalPhase`]: free motion beyond 1 nm, van der Waals within 1 nm
/// out of contact, adhesion in contact with an attractive force while retracting, contact
/// otherwise).
pub fn force_phases(rows: &[Row]) -> Vec<EvalPhase> {
    rows.iter()
        .map(|r| EvalPhase::of(r.tip_surface_distance_m, r.tip_force_n, r.phase))
        .collect()
}

fn phase_label(p: EvalPhase) -> &'static str {
    match p {
        EvalPhase::FreeMotion => "free motion",
        EvalPhase::VanDerWaals => "van der Waals",
        EvalPhase::Contact => "contact",
        EvalPhase::AdhesionOnRetraction => "adhesion",
    }
}

/// Spans of the non-free phases (contiguous runs of samples).
pub fn phase_spans(rows: &[Row]) -> Vec<Span> {
    let phases = force_phases(rows);
    let mut spans: Vec<Span> = Vec::new();
    let mut start = 0;
    for i in 1..=phases.len() {
        if i == phases.len() || phases[i] != phases[start] {
            let p = phases[start];
            if p != EvalPhase::FreeMotion {
                let t0 = rows[start].time_s;
                let t1 = rows[i - 1].time_s;
                // merge with the previous span of the same phase when only free samples lie between
                match spans.last_mut() {
                    Some(last) if last.label == phase_label(p) && t0 - last.to < 0.02 => {
                        last.to = t1
                    }
                    _ => spans.push(Span {
                        label: phase_label(p).into(),
                        from: t0,
                        to: t1,
                        colour: p as usize,
                    }),
                }
            }
            start = i;
        }
    }
    spans
}

fn series(label: &str, rows: &[Row], y: impl Fn(&Row) -> f64) -> Series {
    Series {
        label: label.into(),
        points: rows.iter().map(|r| (r.time_s, y(r))).collect(),
    }
}

/// Master (scaled by alpha_p) and slave positions [nm].
pub fn positions(name: &str, title: &str, rows: &[Row], alpha_p: f64) -> Figure {
    Figure {
        name: name.into(),
        title: title.into(),
        x_label: "time [s]".into(),
        y_label: "position [nm]".into(),
        series: vec![
            series("scaled master alpha_p x_m", rows, |r| r.master_position_m * alpha_p * 1e9),
            series("slave x_s", rows, |r| r.slave_position_m * 1e9),
        ],
        spans: phase_spans(rows),
        caption: "Positions toward the sample are positive. The slave tracks the scaled master in free motion (static gain K/(K + k_p)) and drifts from it in contact, where the tip force loads the stage.".into(),
    }
}

/// Tip-surface distance h - a0 [nm] for several runs.
pub fn distance(name: &str, title: &str, runs: &[(&str, &[Row])]) -> Figure {
    Figure {
        name: name.into(),
        title: title.into(),
        x_label: "time [s]".into(),
        y_label: "tip-surface distance h - a0 [nm]".into(),
        series: runs
            .iter()
            .map(|(l, rows)| series(l, rows, |r| r.tip_surface_distance_m * 1e9))
            .collect(),
        spans: runs
            .first()
            .map(|(_, r)| phase_spans(r))
            .unwrap_or_default(),
        caption: "Negative values are the penetration depth in the sample.".into(),
    }
}

/// Force reflected to the operator [N] for several runs, phases of the first marked.
pub fn reflected_force(name: &str, title: &str, runs: &[(&str, &[Row])]) -> Figure {
    Figure {
        name: name.into(),
        title: title.into(),
        x_label: "time [s]".into(),
        y_label: "force on the device [N]".into(),
        series: runs.iter().map(|(l, rows)| series(l, rows, |r| r.device_force_n)).collect(),
        spans: runs.first().map(|(_, r)| phase_spans(r)).unwrap_or_default(),
        caption: "Force on the device along +x (toward the sample), including any injected damping force. The van der Waals pull and the adhesion on retraction are positive (they pull the hand in); contact repulsion is negative (it pushes the hand back). Shaded: phases of the tip force.".into(),
    }
}

/// Injected damping b* [N s/m] for several runs.
pub fn damping(name: &str, title: &str, runs: &[(&str, &[Row])]) -> Figure {
    Figure {
        name: name.into(),
        title: title.into(),
        x_label: "time [s]".into(),
        y_label: "injected damping b* [N s/m]".into(),
        series: runs.iter().map(|(l, rows)| series(l, rows, |r| r.injected_damping_n_s_per_m)).collect(),
        spans: runs.first().map(|(_, r)| phase_spans(r)).unwrap_or_default(),
        caption: "Zero where the device's own dissipation covers Miller's alpha; b* = alpha - b_m + 0.1 alpha where it does not.".into(),
    }
}

/// The quasi-static force curve (Fig. 3): tip force [nN] against the cantilever base (stage)
/// position [nm], the usual AFM force-distance plot, down to 3 nm of penetration.
pub fn force_curve(name: &str, title: &str, curves: &[(&str, &ForceCurve)]) -> Figure {
    let mut s = Vec::new();
    for (label, c) in curves {
        for branch in ["approach", "retract"] {
            s.push(Series {
                label: format!("{label}, {branch}"),
                points: c
                    .points
                    .iter()
                    .filter(|p| p.branch == branch && p.tip_surface_distance_m > -3e-9)
                    .map(|p| (p.base_position_m * 1e9, p.tip_force_n * 1e9))
                    .collect(),
            });
        }
    }
    Figure {
        name: name.into(),
        title: title.into(),
        x_label: "cantilever base (stage) position x_s [nm]".into(),
        y_label: "tip force F_e [nN]".into(),
        series: s,
        spans: vec![],
        caption: "Quasi-static, the base moving toward the sample (x_s > 0) and back; F_e > 0 is repulsive. On approach the tip jumps to contact where the van der Waals gradient reaches k_c (h = 0.255 nm); on retraction it holds on until h = a0 with the adhesion force -H R / (6 a0^2) = -33.3 nN.".into(),
    }
}

/// Every force law's quasi-static curve on one sample: tip force [nN] against the cantilever
/// base position [nm], one line per model, approach then retraction (jumps drawn straight).
pub fn force_curve_models(name: &str, title: &str, curves: &[ForceCurve], caption: &str) -> Figure {
    Figure {
        name: name.into(),
        title: title.into(),
        x_label: "cantilever base (stage) position x_s [nm]".into(),
        y_label: "tip force F_e [nN]".into(),
        series: curves
            .iter()
            .map(|c| Series {
                label: c.model.to_string(),
                points: c
                    .points
                    .iter()
                    .map(|p| (p.base_position_m * 1e9, p.tip_force_n * 1e9))
                    .collect(),
            })
            .collect(),
        spans: vec![],
        caption: caption.into(),
    }
}
