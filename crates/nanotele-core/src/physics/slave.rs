//! The slave side assembled: piezo stage under the P controller (eq. 3, 4), cantilever (eq. 1)
//! and the tip-sample force (eq. 2), with state z = (x_s, x_s', xi, xi') and the separation
//! h = g0 - x_s - xi.
//!
//! The linear part (stage, controller, cantilever) is propagated exactly; the tip force enters
//! as an input treated by ETD2 (see [`crate::integrate`]). Every step's linear part also
//! contains a reference tip-sample stiffness g_i, the tabulated value nearest the local
//! dF_e/dh, so only the small residual F_e - g_i h is treated explicitly (and the 325 kHz
//! cantilever-on-surface mode is propagated exactly). The regimes, chosen per step:
//!
//! - far field (h - a0 > `far_field_m`): the tip force is nearly constant over a sample, and a
//!   whole sample is one step with the van der
//!   Waals stiffness folded in from a finer table (every [`FAR_FIELD_GRID_N_PER_M`]): without
//!   it the stage's 5.5 kHz ringing runs at a slightly wrong frequency and x_s drifts by pm;
//! - near field and smooth contact: long steps (`long_substep_s`), each kept when nothing happens inside it (the
//!   contact state and the local stiffness at its ends and over the ringing amplitude of the
//!   stage and the tip agree within `stiffness_tolerance_n_per_m`);
//! - otherwise coarse sub-steps (`coarse_substep_s`) with the tabulated stiffness, the same
//!   tests at their ends;
//! - events (the contact state changes, or the local stiffness moves by more than
//!   `stiffness_tolerance_n_per_m` within a coarse step): that coarse step is redone with
//!   tabulated fine steps (`fine_table_substep_s`, the local stiffness folded in from a table of
//!   their own), each redone as two tabulated half steps when something happens in it, and
//!   a refused half step with explicit fine sub-steps (`max_substep_s`, the force fully
//!   explicit). With tabulated fine steps a coarse step also needs
//!   the stiffness over the tip's ringing within the tolerance, and long steps are taken in
//!   contact only.
//!
//! `long_substep_s <= coarse_substep_s` selects no long steps (the far field one step with the
//! force fully explicit), `fine_table_substep_s <= max_substep_s` explicit fine steps only;
//! both together are the integrator before issue 14, kept for comparison.

use super::{
    cantilever::Cantilever,
    stage::Stage,
    tip_sample::{ContactLaw, Meniscus, TipSampleForce},
};
use crate::integrate::{Discretisation, Etd2, StiffnessTable};
use crate::scenario::{Scenario, StageLoad};
use nalgebra::{Matrix4, SMatrix, Vector2, Vector4};

/// Which quantity of the slave side left its physical bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlaveBlock {
    /// The piezo stage position or velocity.
    Stage,
    /// The cantilever deflection or its rate.
    Cantilever,
    /// The tip-sample contact: penetration beyond the tip radius, where the DMT model (a
    /// sphere on a half-space) no longer holds.
    TipSample,
}

impl std::fmt::Display for SlaveBlock {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SlaveBlock::Stage => "piezo stage",
            SlaveBlock::Cantilever => "cantilever",
            SlaveBlock::TipSample => "tip-sample contact",
        })
    }
}

/// Bound beyond which a slave position is unphysical [m]: a thousand times the 10 nm gap.
pub const POSITION_BOUND_M: f64 = 1e-5;

/// Spacing of the reference stiffness of the far-field long steps [N/m]: the stage's ringing
/// frequency is then right to 1.6e-6 of 5.5 kHz (a stiffness error of at most half of it on
/// the 151 N/m of the stage and controller), x_s within a hundredth of a pm of fine steps.
pub const FAR_FIELD_GRID_N_PER_M: f64 = 1e-3;

/// Range of the finer far-field table [N/m] (beyond it, the far-field shortcut is not taken).
pub const FAR_FIELD_RANGE_N_PER_M: f64 = 1.0;

/// Which tabulated step [`SlaveSide::tabulated_step`] takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Step {
    /// A long step (`long_substep_s`).
    Long,
    /// A coarse sub-step (`coarse_substep_s`).
    Coarse,
    /// A tabulated fine step (`fine_table_substep_s`).
    Fine,
    /// Half a tabulated fine step, where a whole one was refused.
    Half,
}

/// What happened inside one sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SampleReport {
    /// Tip force F_e at the end of the sample [N].
    pub tip_force: f64,
    /// Smallest tip force over the sub-steps [N].
    pub min_tip_force: f64,
    /// Largest tip force over the sub-steps [N].
    pub max_tip_force: f64,
    /// Number of changes between contact (h <= a0) and no contact inside the sample.
    pub contact_changes: u32,
    /// Work done by the commanded part of the controller force, K u dx_s [J].
    pub supplied_j: f64,
    /// Sub-steps used (1 for a far-field sample).
    pub substeps: u32,
}

/// The slave side: stage + controller + cantilever + tip-sample force.
#[derive(Debug, Clone)]
pub struct SlaveSide<L: TipSampleForce + Clone = ContactLaw> {
    /// Piezo stage and controller.
    pub stage: Stage,
    /// Cantilever.
    pub cantilever: Cantilever,
    /// Tip-sample force law.
    pub law: L,
    /// Optional capillary meniscus.
    pub meniscus: Meniscus,
    /// Gap at rest g0 [m].
    pub gap: f64,
    /// State (x_s [m], x_s' [m/s], xi [m], xi' [m/s]).
    pub state: Vector4<f64>,
    fine: Discretisation<4, 2>,
    fine_dt: f64,
    coarse_dt: f64,
    n_fine: u32,
    n_coarse: u32,
    whole: Discretisation<4, 2>,
    table: StiffnessTable<4>,
    /// Long steps: their table (None: the integrator before issue 14), length, count per
    /// sample and coarse steps per long step.
    long_table: Option<StiffnessTable<4>>,
    /// Whole-sample steps of the far field, with the finer core (None: before issue 14).
    far_table: Option<StiffnessTable<4>>,
    long_dt: f64,
    n_long: u32,
    coarse_per_long: u32,
    /// Tabulated fine steps: their table (None: explicit fine steps only, before issue 14b),
    /// length, count per coarse step and explicit fine steps per tabulated one.
    fine_table: Option<StiffnessTable<4>>,
    fine_table_dt: f64,
    n_fine_table: u32,
    fine_per_table: u32,
    /// Half steps of a refused tabulated fine step, each redone with half the explicit fine
    /// steps when refused in turn (None without tabulated fine steps or with an odd number of
    /// explicit fine steps per tabulated one).
    half_table: Option<StiffnessTable<4>>,
    settings: Integration,
    max_penetration: f64,
}

/// The long step measured in `docs/model.md` [s] (`sampling.long_substep_s`, the default since
/// issue 14b): a contact sample about 9 times cheaper; with the tabulated fine steps (long
/// steps in contact only) the default run's median RMS force error outside the samples beyond
/// 0.5 % is 4.3e-5 of the peak (1.9e-5 without long steps, 7.3e-5 before issue 14).
pub const LONG_SUBSTEP_S: f64 = 100e-6;

/// The tabulated fine step measured in `docs/model.md` [s] (`sampling.fine_table_substep_s`).
pub const FINE_TABLE_SUBSTEP_S: f64 = 250e-9;

/// Spacing of the tabulated fine steps' reference stiffness, in units of
/// `stiffness_grid_n_per_m` (4 N/m by default): over a 250 ns step a mismatch of half of it
/// is a small explicit residual, and a contact bounce visits 70 entries (294 on the 0.5 N/m
/// grid, each a matrix exponential of about 5.6 us).
pub const FINE_TABLE_GRID_FACTOR: f64 = 8.0;

/// Integration settings of the slave side (see [`crate::scenario::SamplingParams`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Integration {
    /// Sample period T [s].
    pub period: f64,
    /// Largest fine sub-step [s].
    pub max_substep: f64,
    /// Largest coarse sub-step [s].
    pub coarse_substep: f64,
    /// Stiffness change that sends a coarse step to fine sub-steps [N/m].
    pub stiffness_tolerance: f64,
    /// Spacing of the reference stiffness table [N/m].
    pub stiffness_grid: f64,
    /// Out-of-contact distance h - a0 [m] below which every step is fine.
    pub fine_zone: f64,
    /// Far-field distance h - a0 [m] (INFINITY: never one step per sample).
    pub far_field: f64,
    /// Longest step [s], clamped to the period; at most `coarse_substep`: no long steps.
    pub long_substep: f64,
    /// Tabulated fine step [s] (the local stiffness folded in, redone with explicit fine
    /// steps at an event); at most `max_substep`: explicit fine steps only.
    pub fine_table_substep: f64,
}

impl Integration {
    /// Settings from a scenario.
    pub fn from_scenario(s: &Scenario) -> Self {
        let p = &s.sampling;
        Self {
            period: s.period_s(),
            max_substep: p.max_substep_s,
            coarse_substep: p.coarse_substep_s,
            stiffness_tolerance: p.stiffness_tolerance_n_per_m,
            stiffness_grid: p.stiffness_grid_n_per_m,
            fine_zone: p.fine_zone_m,
            far_field: p.far_field_m,
            long_substep: p.long_substep_s,
            fine_table_substep: p.fine_table_substep_s,
        }
    }
}

impl SlaveSide<ContactLaw> {
    /// Build from a scenario with the force law of `tip_sample.model`, at rest (x_s = 0, xi at
    /// its static deflection). A penetration beyond the tip radius stops the run (the
    /// sphere-on-half-space models end there).
    pub fn from_scenario(s: &Scenario) -> Self {
        let stage = Stage::new(&s.stage, &s.slave_controller);
        let cantilever = Cantilever::new(&s.cantilever);
        let law = ContactLaw::new(&s.tip_sample);
        let meniscus = Meniscus::new(&s.tip_sample);
        let mut side = Self::new(
            stage,
            cantilever,
            law,
            meniscus,
            s.tip_sample.initial_gap_m,
            Integration::from_scenario(s),
        );
        side.max_penetration = s.tip_sample.tip_radius_m;
        side
    }
}

impl<L: TipSampleForce + Clone> SlaveSide<L> {
    /// Assemble the slave side with integration settings `settings`.
    pub fn new(
        stage: Stage,
        cantilever: Cantilever,
        law: L,
        meniscus: Meniscus,
        gap: f64,
        settings: Integration,
    ) -> Self {
        let (a, b) = Self::matrices(&stage, &cantilever);
        let t = settings.period;
        let steps = |span: f64, step: f64| (span / step - 1e-9).ceil().max(1.0) as u32;
        let long = settings.long_substep.min(t) > settings.coarse_substep;
        let (n_long, coarse_per_long) = if long {
            let n_long = steps(t, settings.long_substep.min(t));
            (n_long, steps(t / n_long as f64, settings.coarse_substep))
        } else {
            (steps(t, settings.coarse_substep), 1)
        };
        let n_coarse = n_long * coarse_per_long;
        let h_coarse = t / n_coarse as f64;
        let h_long = t / n_long as f64;
        let tabulated_fine = settings.fine_table_substep.min(h_coarse) > settings.max_substep;
        let (n_fine_table, fine_per_table) = if tabulated_fine {
            let n = steps(h_coarse, settings.fine_table_substep.min(h_coarse));
            (n, steps(h_coarse / n as f64, settings.max_substep))
        } else {
            (1, steps(h_coarse, settings.max_substep))
        };
        let h_fine_table = h_coarse / n_fine_table as f64;
        // explicit fine steps per coarse step
        let n_fine = n_fine_table * fine_per_table;
        let mut s = Self {
            stage,
            cantilever,
            law,
            meniscus,
            gap,
            state: Vector4::zeros(),
            fine: Discretisation::new(&a, &b, h_coarse / n_fine as f64),
            fine_dt: h_coarse / n_fine as f64,
            coarse_dt: h_coarse,
            n_fine,
            n_coarse,
            whole: Discretisation::new(&a, &b, t),
            // F_e ~ g h = g (g0 - x_s - xi): the force couples to x_s and xi
            table: StiffnessTable::new(
                a,
                b,
                Vector4::new(1.0, 0.0, 1.0, 0.0),
                h_coarse,
                settings.stiffness_grid,
            ),
            long_table: long.then(|| {
                StiffnessTable::new(
                    a,
                    b,
                    Vector4::new(1.0, 0.0, 1.0, 0.0),
                    h_long,
                    settings.stiffness_grid,
                )
            }),
            far_table: long.then(|| {
                StiffnessTable::new_with_fine_core(
                    a,
                    b,
                    Vector4::new(1.0, 0.0, 1.0, 0.0),
                    t,
                    (
                        settings.stiffness_grid,
                        FAR_FIELD_GRID_N_PER_M,
                        FAR_FIELD_RANGE_N_PER_M,
                    ),
                )
            }),
            long_dt: h_long,
            n_long,
            coarse_per_long,
            fine_table: tabulated_fine.then(|| {
                StiffnessTable::new(
                    a,
                    b,
                    Vector4::new(1.0, 0.0, 1.0, 0.0),
                    h_fine_table,
                    settings.stiffness_grid * FINE_TABLE_GRID_FACTOR,
                )
            }),
            fine_table_dt: h_fine_table,
            n_fine_table,
            fine_per_table,
            half_table: (tabulated_fine && fine_per_table % 2 == 0).then(|| {
                StiffnessTable::new(
                    a,
                    b,
                    Vector4::new(1.0, 0.0, 1.0, 0.0),
                    h_fine_table / 2.0,
                    settings.stiffness_grid * FINE_TABLE_GRID_FACTOR,
                )
            }),
            settings,
            max_penetration: f64::INFINITY,
        };
        // start at rest in static equilibrium of the cantilever with the far-field force
        s.settle(0.0);
        s
    }

    /// Put the side at rest in static equilibrium under the commanded position `u` [m],
    /// following the far (non-contact) branch: (k_p + K) x_s = K u - F_e, k_c xi = -F_e.
    /// Converges when the tip is out of contact and away from the jump to contact.
    pub fn settle(&mut self, u: f64) {
        let (mut x_s, mut xi) = (self.stage.static_gain() * u, 0.0);
        for _ in 0..200 {
            let f = self.law.force(self.gap - x_s - xi) + self.meniscus.force();
            // statically the beam transmits the tip force, so both stage loads agree
            x_s = (self.stage.gain * u - f) / (self.stage.gain + self.stage.stiffness);
            xi = -f / self.cantilever.stiffness;
        }
        self.state = Vector4::new(x_s, 0.0, xi, 0.0);
    }

    /// Tip force [N] of the static equilibrium under command `u` [m] on the branch of the
    /// current state: Newton on h - g0 + (K u - F)/(K + k_p) - F/k_c = 0 from the current
    /// separation, at most 30 iterations. Where that branch has no equilibrium (the unstable
    /// run-up to the snap-in) it returns the current force, so the local stiffness reads 0.
    pub fn static_tip_force(&self, u: f64) -> f64 {
        let fm = self.meniscus.force();
        let ks = self.stage.gain + self.stage.stiffness;
        let kc = self.cantilever.stiffness;
        let g = |h: f64| {
            let f = self.law.force(h) + fm;
            h - self.gap + (self.stage.gain * u - f) / ks - f / kc
        };
        let h_now = self.separation();
        let mut h = h_now;
        for _ in 0..30 {
            let dg = 1.0 - self.law.gradient(h) * (1.0 / ks + 1.0 / kc);
            if dg <= 0.0 || !dg.is_finite() {
                break;
            }
            let step = g(h) / dg;
            // keep Newton on the branch: no step across the contact edge in one go
            let a0 = self.law.contact_separation();
            let next = h - step;
            let next = if (h > a0) != (next > a0) {
                0.5 * (h + a0)
            } else {
                next
            };
            if (next - h).abs() < 1e-18 {
                return self.law.force(next) + fm;
            }
            h = next;
        }
        if g(h).abs() < 1e-15 {
            self.law.force(h) + fm
        } else {
            self.law.force(h_now) + fm
        }
    }

    /// Linear model z' = A z + B u, u = (commanded position alpha_p x_m [m], tip force F_e [N]).
    pub fn matrices(stage: &Stage, c: &Cantilever) -> (Matrix4<f64>, SMatrix<f64, 4, 2>) {
        let mp = stage.mass;
        let (load_xi, load_w, load_f) = match stage.load {
            StageLoad::TipForce => (0.0, 0.0, -1.0 / mp),
            StageLoad::CantileverReaction => (c.stiffness / mp, c.damping / mp, 0.0),
        };
        #[rustfmt::skip]
        let a = Matrix4::new(
            0.0, 1.0, 0.0, 0.0,
            -(stage.stiffness + stage.gain) / mp, -stage.damping / mp, load_xi, load_w,
            0.0, 0.0, 0.0, 1.0,
            0.0, 0.0, -c.stiffness / c.mass, -c.damping / c.mass,
        );
        #[rustfmt::skip]
        let b = SMatrix::<f64, 4, 2>::new(
            0.0, 0.0,
            stage.gain / mp, load_f,
            0.0, 0.0,
            0.0, -1.0 / c.mass,
        );
        (a, b)
    }

    /// Tip-sample separation h = g0 - x_s - xi [m] of a state.
    #[inline]
    pub fn separation_of(&self, z: &Vector4<f64>) -> f64 {
        self.gap - z[0] - z[2]
    }

    /// Contact separation a0 of the force law [m].
    #[inline]
    pub fn law_contact_separation(&self) -> f64 {
        self.law.contact_separation()
    }

    /// Current separation h [m].
    #[inline]
    pub fn separation(&self) -> f64 {
        self.separation_of(&self.state)
    }

    /// Total tip force F_e [N] at separation `h` (force law plus meniscus).
    #[inline]
    pub fn tip_force_at(&self, h: f64) -> f64 {
        self.law.force(h) + self.meniscus.force()
    }

    /// Current tip force F_e [N].
    #[inline]
    pub fn tip_force(&self) -> f64 {
        self.tip_force_at(self.separation())
    }

    /// Right-hand side z' for commanded position `u` (for reference integrators and tests).
    pub fn rhs(&self, z: &Vector4<f64>, u: f64) -> Vector4<f64> {
        let (a, b) = Self::matrices(&self.stage, &self.cantilever);
        let f = self.tip_force_at(self.separation_of(z));
        a * z + b * Vector2::new(u, f)
    }

    /// Stored energy [J]: stage kinetic and spring (k_p + K) energy, cantilever kinetic and
    /// spring energy, and the tip-sample potential (meniscus excluded).
    pub fn stored_energy(&self) -> f64 {
        let z = &self.state;
        0.5 * self.stage.mass * z[1] * z[1]
            + 0.5 * (self.stage.stiffness + self.stage.gain) * z[0] * z[0]
            + 0.5 * self.cantilever.mass * z[3] * z[3]
            + 0.5 * self.cantilever.stiffness * z[2] * z[2]
            + self.law.potential(self.separation())
    }

    /// Energy the force law has booked as dissipated in the sample so far [J] (JKR and
    /// Maugis-Dugdale snap-on and snap-off, viscous losses; 0 for DMT and Hertz).
    pub fn sample_dissipated_j(&self) -> f64 {
        self.law.dissipated_j()
    }

    /// Power dissipated by the stage and cantilever dampers in state `z` [W].
    #[inline]
    pub fn dissipation_rate(&self, z: &Vector4<f64>) -> f64 {
        self.stage.damping * z[1] * z[1] + self.cantilever.damping * z[3] * z[3]
    }

    /// Coarse sub-steps per sample and fine sub-steps per coarse step.
    pub fn substeps(&self) -> (u32, u32) {
        (self.n_coarse, self.n_fine)
    }

    /// Long steps per sample (0: the integrator before issue 14, no long steps).
    pub fn long_steps(&self) -> u32 {
        if self.long_table.is_some() {
            self.n_long
        } else {
            0
        }
    }

    /// The side's stiffness tables (coarse, then long, far-field, tabulated fine and half
    /// steps where present).
    fn tables(&self) -> impl Iterator<Item = &StiffnessTable<4>> {
        std::iter::once(&self.table).chain(
            [
                &self.long_table,
                &self.far_table,
                &self.fine_table,
                &self.half_table,
            ]
            .into_iter()
            .flatten(),
        )
    }

    /// Entries built so far in the side's stiffness tables (by it, its clones, or any side
    /// sharing them, see [`StiffnessTable`]).
    pub fn table_entries_built(&self) -> usize {
        self.tables().map(StiffnessTable::built).sum()
    }

    /// Range of the force law's stiffness dF_e/dh [N/m] over the separations a run can reach:
    /// from the deepest penetration the side allows (the tip radius from a scenario; else 1 um)
    /// to 1 um out of contact, on a geometric grid of 2000 distances either side of the contact
    /// separation a0 (and a0 itself, the deepest point and the far field's edge), with the
    /// far-field part (h - a0 beyond `far_field_m`) apart: ((lo, hi), (far lo, far hi)). For a law with a memory (JKR, Maugis-Dugdale,
    /// viscoelastic) the stiffness of its present state.
    pub fn stiffness_range(&self) -> ((f64, f64), (f64, f64)) {
        let a0 = self.law.contact_separation();
        let depth = self.max_penetration.min(1e-6);
        let (mut all, mut far) = ((f64::INFINITY, f64::NEG_INFINITY), (0.0f64, 0.0f64));
        let n = 2000;
        let mut visit = |h: f64| {
            let g = self.law.gradient(h);
            if !g.is_finite() {
                return;
            }
            all = (all.0.min(g), all.1.max(g));
            if h - a0 > self.settings.far_field {
                far = (far.0.min(g), far.1.max(g));
            }
        };
        visit(a0);
        for k in 0..=n {
            let d = 1e-15 * (1e9f64).powf(k as f64 / n as f64); // 1 fm to 1 um
            visit(a0 + d);
            if d <= depth {
                visit(a0 - d);
            }
        }
        visit(a0 - depth);
        // the far field's edge (its largest van der Waals stiffness), just beyond it
        let edge = a0 + self.settings.far_field;
        if edge.is_finite() {
            visit(edge + edge * 4.0 * f64::EPSILON);
        }
        (all, far)
    }

    /// Build every stiffness-table entry over [`SlaveSide::stiffness_range`] (with a margin of
    /// 1 % of it), so that a run inside that range builds none (the real-time engine calls it
    /// before its loop starts: an entry costs about 1 us, a contact bounce visits tens).
    /// Returns the entries built now.
    pub fn prefill_tables(&self) -> usize {
        let ((lo, hi), (far_lo, far_hi)) = self.stiffness_range();
        if lo > hi {
            return 0;
        }
        let m = 0.01 * (hi - lo);
        let mut built = 0;
        // (the long steps are taken in contact only with tabulated fine steps, but out of
        // contact too without them: the whole range for every table but the far field's)
        for t in [
            Some(&self.table),
            self.long_table.as_ref(),
            self.fine_table.as_ref(),
            self.half_table.as_ref(),
        ]
        .into_iter()
        .flatten()
        {
            built += t.prefill(lo - m, hi + m);
        }
        if let Some(t) = &self.far_table {
            let mf = 0.01 * (far_hi - far_lo);
            built += t.prefill(far_lo - mf, far_hi + mf);
        }
        built
    }

    /// Integration settings.
    pub fn settings(&self) -> &Integration {
        &self.settings
    }

    /// Advance one sample under the commanded position `u` [m] (held over the sample).
    pub fn advance(&mut self, u: f64) -> Result<SampleReport, SlaveBlock> {
        let a0 = self.law.contact_separation();
        let x_s0 = self.state[0];
        let h0 = self.separation();
        let f_start = self.tip_force_at(h0);
        let mut r = SampleReport {
            tip_force: f_start,
            min_tip_force: f_start,
            max_tip_force: f_start,
            ..SampleReport::default()
        };
        let mut done = false;
        if h0 - a0 > self.settings.far_field && !self.meniscus.formed && self.far_table.is_some() {
            done = self.far_field_steps(u, &mut r);
        } else if h0 - a0 > self.settings.far_field && !self.meniscus.formed {
            // one ETD2 step for the whole sample, kept if it ends in the far field too (the
            // law's state is only advanced then)
            let gap = self.gap;
            let fm = self.meniscus.force();
            let law = &self.law;
            let z1 = Etd2::new(&self.whole, u).step(&self.state, law.force(h0) + fm, |p| {
                law.force(gap - p[0] - p[2]) + fm
            });
            let h1 = gap - z1[0] - z1[2];
            if self.meniscus.enabled() {
                self.meniscus.update(h1);
            }
            if h1 - a0 > self.settings.far_field {
                self.state = z1;
                self.law.update(h1, self.settings.period);
                let f = self.law.force(h1) + self.meniscus.force();
                r.min_tip_force = r.min_tip_force.min(f);
                r.max_tip_force = r.max_tip_force.max(f);
                r.tip_force = f;
                r.substeps += 1;
                done = true;
            }
        }
        if !done && self.long_table.is_some() {
            for _ in 0..self.n_long {
                if !self.tabulated_step(Step::Long, u, &mut r) {
                    for _ in 0..self.coarse_per_long {
                        self.coarse_step(u, &mut r);
                    }
                }
            }
        } else if !done {
            for _ in 0..self.n_coarse {
                self.coarse_step(u, &mut r);
            }
        }
        r.supplied_j = self.stage.gain * u * (self.state[0] - x_s0);
        self.check()?;
        Ok(r)
    }

    /// The far field: one step over the whole sample with the local (van der Waals) stiffness
    /// folded in from the finer core of the table, kept if it ends in the far field too (the
    /// law's state is only advanced then). False (nothing changed) otherwise.
    fn far_field_steps(&mut self, u: f64, r: &mut SampleReport) -> bool {
        let a0 = self.law.contact_separation();
        let (gap, fm) = (self.gap, self.meniscus.force());
        let Some(table) = self.far_table.as_ref() else {
            return false;
        };
        let law = &self.law;
        let h0 = gap - self.state[0] - self.state[2];
        let (f_h, g_local) = law.force_and_gradient(h0);
        let Some((i, g)) = table.index(g_local) else {
            return false;
        };
        let d = table.get(i, g);
        let q = |h: f64| law.force(h) + fm + g * (gap - h);
        let z = Etd2::new(d, u).step(&self.state, f_h + fm + g * (gap - h0), |p| {
            q(gap - p[0] - p[2])
        });
        let h = gap - z[0] - z[2];
        if h - a0 <= self.settings.far_field {
            return false;
        }
        self.state = z;
        self.law.update(h, self.settings.period);
        let f = self.law.force(h) + fm;
        r.min_tip_force = r.min_tip_force.min(f);
        r.max_tip_force = r.max_tip_force.max(f);
        r.tip_force = f;
        r.substeps += 1;
        true
    }

    /// One coarse sub-step with the tabulated reference stiffness nearest the local one;
    /// redone with fine sub-steps when the contact state or the meniscus changes, or the local
    /// stiffness moves by more than the tolerance.
    #[inline]
    fn coarse_step(&mut self, u: f64, r: &mut SampleReport) {
        if self.tabulated_step(Step::Coarse, u, r) {
            return;
        }
        if self.fine_table.is_some() {
            for _ in 0..self.n_fine_table {
                if self.tabulated_step(Step::Fine, u, r) {
                    continue;
                }
                if self.half_table.is_some() {
                    for _ in 0..2 {
                        if !self.tabulated_step(Step::Half, u, r) {
                            self.explicit_fine(self.fine_per_table / 2, u, r);
                        }
                    }
                } else {
                    self.explicit_fine(self.fine_per_table, u, r);
                }
            }
        } else {
            self.explicit_fine(self.n_fine, u, r);
        }
    }

    /// `n` explicit fine steps (F_e fully explicit) under the command `u`.
    #[inline]
    fn explicit_fine(&mut self, n: u32, u: f64, r: &mut SampleReport) {
        Self::etd2(
            &self.fine,
            n,
            self.fine_dt,
            &mut self.state,
            u,
            &mut self.law,
            &mut self.meniscus,
            self.gap,
            r,
        );
    }

    /// Whether a coarse or long step (`kind`) from `z0` (separation `h0`, law force `f_h0`,
    /// local stiffness `g_local`) under the command `u` may be tried: the ringing cannot reach
    /// the contact edge (out of contact: the fine zone) within it, and for a long step (with
    /// tabulated fine steps for a coarse one too) the local stiffness over that ringing stays
    /// within the tolerance.
    #[inline]
    fn room_for(
        &self,
        kind: Step,
        u: f64,
        z0: Vector4<f64>,
        h0: f64,
        f_h0: f64,
        g_local: f64,
    ) -> bool {
        let a0 = self.law.contact_separation();
        let long = kind == Step::Long;
        // The cantilever's ringing about its local equilibrium (amplitude of the linearised
        // tip mode): a coarse step is only taken when that excursion cannot reach the contact
        // edge (out of contact: the fine zone) within the step, since the step's ends alone
        // would not see a bounce of the 150-325 kHz mode inside it.
        let kc = self.cantilever.stiffness;
        let k_eff = kc - g_local;
        let fm = self.meniscus.force();
        let excursion = if k_eff > 0.0 {
            let dxi = (kc * z0[2] + f_h0 + fm) / k_eff;
            (dxi * dxi + z0[3] * z0[3] * self.cantilever.mass / k_eff).sqrt()
        } else {
            f64::INFINITY
        };
        let room = if h0 > a0 {
            h0 - a0 - self.settings.fine_zone
        } else {
            a0 - h0
        };
        let excursion = if long {
            let ks = self.stage.gain + self.stage.stiffness;
            let dx = z0[0] - (self.stage.gain * u - f_h0 - fm) / ks;
            // the tip follows the stage through the cantilever in series with the local
            // stiffness: a stage swing moves h by k_c / (k_c - g) of it
            excursion + (dx * dx + z0[1] * z0[1] * self.stage.mass / ks).sqrt() * kc / k_eff
        } else {
            excursion
        };
        if excursion >= room {
            return false;
        }
        // A long step, and with tabulated fine steps a coarse one too, is kept only while the
        // local stiffness over the ringing stays within the tolerance: a 10 us step over a few
        // periods of a 325 kHz bounce in contact would run the bounce on one tabulated
        // stiffness (before issue 14b the coarse steps did, since explicit fine steps cost 40
        // times more; that error, up to 0.8 % of the peak, was most of the snap-in's
        // "lottery" in docs/model.md).
        if long || (kind == Step::Coarse && self.fine_table.is_some()) {
            let tol = self.settings.stiffness_tolerance;
            let moved = |h: f64| (self.law.gradient(h) - g_local).abs() > tol;
            if moved(h0 - excursion) || moved(h0 + excursion) {
                return false;
            }
        }
        true
    }

    /// One step with the tabulated reference stiffness nearest the local one, long, coarse,
    /// tabulated fine or half (`kind`, each from its own table), kept when smooth (true); false and nothing changed when the step is refused
    /// beforehand (the ringing could reach the contact edge or the fine zone, the stiffness
    /// is off the table) or afterwards (the contact state, the meniscus or the law's state
    /// changed, the step ended in the fine zone, or the stiffness moved beyond the tolerance).
    /// A long step also counts the stage's ringing about its equilibrium in the excursion and
    /// checks the stiffness over that excursion, since its ends alone would not see the 5.5
    /// kHz stage swing the tip inside it.
    #[inline]
    fn tabulated_step(&mut self, kind: Step, u: f64, r: &mut SampleReport) -> bool {
        let a0 = self.law.contact_separation();
        let z0 = self.state;
        let h0 = self.separation_of(&z0);
        // With tabulated fine steps, long steps are taken in contact only: out of contact, in
        // the near field before the snap-in, they moved its instant (the snap-in sample 2.4 %
        // of the peak off the run 10x finer, docs/model.md), and coarse steps there are few.
        // (Refused before the force law is evaluated: the coarse steps that follow evaluate it.)
        if kind == Step::Long && h0 > a0 && self.fine_table.is_some() {
            return false;
        }
        let (f_h0, g_local) = self.law.force_and_gradient(h0);
        let formed = self.meniscus.formed;
        let fm = self.meniscus.force();
        // A tabulated fine step is far shorter than the tip mode's half period: its ends see
        // a bounce, and it neither needs room nor avoids the fine zone.
        let fine = matches!(kind, Step::Fine | Step::Half);
        if !fine && !self.room_for(kind, u, z0, h0, f_h0, g_local) {
            return false;
        }
        let (table, dt) = match kind {
            Step::Long => match self.long_table.as_ref() {
                Some(t) => (t, self.long_dt),
                None => return false,
            },
            Step::Fine => match self.fine_table.as_ref() {
                Some(t) => (t, self.fine_table_dt),
                None => return false,
            },
            Step::Half => match self.half_table.as_ref() {
                Some(t) => (t, 0.5 * self.fine_table_dt),
                None => return false,
            },
            Step::Coarse => (&self.table, self.coarse_dt),
        };
        if let Some((i, g)) = table.index(g_local) {
            let d = table.get(i, g);
            let q = |h: f64| self.law.force(h) + fm + g * (self.gap - h);
            let sep = |z: &Vector4<f64>| self.gap - z[0] - z[2];
            let q0 = f_h0 + fm + g * (self.gap - h0);
            let z1 = Etd2::new(d, u).step(&z0, q0, |p| q(sep(p)));
            let h1 = sep(&z1);
            let (f_h1, g_h1) = self.law.force_and_gradient(h1);
            let smooth = (h0 <= a0) == (h1 <= a0)
                && (fine || !(h1 > a0 && h1 - a0 < self.settings.fine_zone))
                && (g_h1 - g_local).abs() <= self.settings.stiffness_tolerance
                && !self.law.event_at(h1);
            let mut m = self.meniscus;
            if m.enabled() {
                m.update(h1);
            }
            if smooth && m.formed == formed {
                self.state = z1;
                self.meniscus = m;
                self.law.update(h1, dt);
                // no event in a smooth step: only a law with a memory changed its force
                let f_law = if self.law.has_memory() {
                    self.law.force(h1)
                } else {
                    f_h1
                };
                let f = f_law + m.force();
                r.tip_force = f;
                r.min_tip_force = r.min_tip_force.min(f);
                r.max_tip_force = r.max_tip_force.max(f);
                r.substeps += 1;
                return true;
            }
        }
        false
    }

    /// `n` ETD2 steps ([`Etd2`]) of length `dt` with discretisation `d` under commanded
    /// position `u`, the tip force fully explicit, the law's state updated after each; updates
    /// the report's extremes, contact changes and step count.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn etd2(
        d: &Discretisation<4, 2>,
        n: u32,
        dt: f64,
        z: &mut Vector4<f64>,
        u: f64,
        law: &mut L,
        meniscus: &mut Meniscus,
        gap: f64,
        r: &mut SampleReport,
    ) {
        let step = Etd2::new(d, u);
        let sep = |z: &Vector4<f64>| gap - z[0] - z[2];
        let mut h = sep(z);
        let mut f0 = law.force(h) + meniscus.force();
        let mut contact = h <= law.contact_separation();
        for _ in 0..n {
            *z = step.step(z, f0, |p| law.force(sep(p)) + meniscus.force());
            h = sep(z);
            if meniscus.enabled() {
                meniscus.update(h);
            }
            law.update(h, dt);
            f0 = law.force(h) + meniscus.force();
            r.min_tip_force = r.min_tip_force.min(f0);
            r.max_tip_force = r.max_tip_force.max(f0);
            let now = h <= law.contact_separation();
            r.contact_changes += u32::from(now != contact);
            contact = now;
        }
        r.tip_force = f0;
        r.substeps += n;
    }

    fn check(&self) -> Result<(), SlaveBlock> {
        let z = &self.state;
        let ok = |x: f64, bound: f64| x.is_finite() && x.abs() < bound;
        // velocity bound: the position bound crossed in a microsecond
        let vb = POSITION_BOUND_M / 1e-6;
        if !ok(z[0], POSITION_BOUND_M) || !ok(z[1], vb) {
            return Err(SlaveBlock::Stage);
        }
        if !ok(z[2], POSITION_BOUND_M) || !ok(z[3], vb) {
            return Err(SlaveBlock::Cantilever);
        }
        if self.law.contact_separation() - self.separation() > self.max_penetration {
            return Err(SlaveBlock::TipSample);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn fine_everywhere(period: f64, dt: f64) -> Integration {
        Integration {
            period,
            max_substep: dt,
            coarse_substep: dt,
            stiffness_tolerance: -1.0,
            stiffness_grid: 0.5,
            fine_zone: 0.0,
            far_field: f64::INFINITY,
            long_substep: 0.0,
            fine_table_substep: 0.0,
        }
    }

    fn with(s: &Scenario, settings: Integration) -> SlaveSide {
        let sl = SlaveSide::from_scenario(s);
        SlaveSide::new(
            sl.stage,
            sl.cantilever,
            sl.law,
            sl.meniscus,
            sl.gap,
            settings,
        )
    }

    /// Free cantilever: rings at sqrt(k_c/m_c)/2pi = 150 kHz and decays with Q = 673
    /// (independent of the integrator: from the parameters alone).
    #[test]
    fn free_cantilever_rings_at_150_khz_with_q_673() {
        let mut s = Scenario::default();
        s.tip_sample.initial_gap_m = 1e-6; // far from the surface: F_e ~ 0
        let dt = 0.25e-6;
        let mut sl = with(&s, fine_everywhere(dt, dt / 4.0));
        sl.state = Vector4::new(0.0, 0.0, 1e-9, 0.0);
        let mut crossings = vec![];
        let mut peaks: Vec<(f64, f64)> = vec![];
        let (mut prev, mut prev2) = (sl.state[2], sl.state[2]);
        for k in 1..=8000 {
            sl.advance(0.0).unwrap();
            let xi = sl.state[2];
            if prev > 0.0 && xi <= 0.0 {
                // linear interpolation of the crossing
                crossings.push((k as f64 - 1.0 + prev / (prev - xi)) * dt);
            }
            if prev > prev2 && prev > xi {
                peaks.push(((k - 1) as f64 * dt, prev));
            }
            prev2 = prev;
            prev = xi;
        }
        let n = crossings.len() - 1;
        let f = n as f64 / (crossings[n] - crossings[0]);
        let c = &sl.cantilever;
        let wn = c.natural_angular_frequency();
        let zeta = 1.0 / (2.0 * c.quality_factor());
        let fd = wn * (1.0 - zeta * zeta).sqrt() / (2.0 * std::f64::consts::PI);
        assert_relative_eq!(f, fd, max_relative = 2e-4);
        assert!((f - 150e3).abs() < 0.5e3, "f = {f}");
        // Q from the envelope: x(t) ~ exp(-pi f t / Q)
        let (t0, a0) = peaks[5];
        let (t1, a1) = peaks[peaks.len() - 5];
        let q = std::f64::consts::PI * fd * (t1 - t0) / (a0 / a1).ln();
        assert!((q - 673.0).abs() < 0.02 * 673.0, "Q = {q}");
    }

    /// The far-field shortcut (one step per sample) keeps the stage position x_s within 0.1 pm
    /// of coarse 10 us steps everywhere (the shortcut off) while encoder-like alternating
    /// command steps keep the 5.5 kHz stage ringing; the shortcut before issue 14, with the van
    /// der Waals force fully explicit, drifted by about a pm there (so this test can fail).
    #[test]
    fn far_field_shortcut_keeps_the_stage_position() {
        let s = Scenario::default();
        let base = Integration {
            long_substep: LONG_SUBSTEP_S,
            ..Integration::from_scenario(&s)
        };
        let worst = |shortcut: Integration| {
            let off = Integration {
                far_field: f64::INFINITY,
                long_substep: 0.0,
                ..base
            };
            let (mut a, mut b) = (with(&s, shortcut), with(&s, off));
            a.settle(7.4e-9);
            b.settle(7.4e-9);
            let (mut worst, mut ring) = (0.0f64, 0.0f64);
            for k in 0..400 {
                // h - a0 about 2.6 nm; a 10 um encoder step times alpha_p is 6 pm
                let u = 7.4e-9 + 6e-12 * ((k / 3) % 2) as f64;
                let ra = a.advance(u).unwrap();
                b.advance(u).unwrap();
                assert_eq!(ra.substeps, 1, "the shortcut at k = {k}");
                worst = worst.max((a.state[0] - b.state[0]).abs());
                ring = ring.max((b.state[0] - u * b.stage.static_gain()).abs());
            }
            (worst, ring)
        };
        let (new, ring) = worst(base);
        assert!(ring > 5e-12, "the stage rings: {ring:e}");
        assert!(new < 0.1e-12, "x_s off by {new:e} m");
        let (old, _) = worst(Integration {
            long_substep: 0.0,
            ..base
        });
        eprintln!("far-field x_s error: {new:e} m (before issue 14 {old:e} m), ringing {ring:e} m");
        assert!(old > 0.3e-12, "before issue 14: {old:e} m");
    }

    /// Through the snap-in and its bounce (the `convergence` example's staircase, 15 nm/s from
    /// 9 nm, 1 kHz), the default tabulated fine steps stay within 0.2 % of 180.7 nN (the
    /// staircase's peak force) of fine steps of 5 ns everywhere, with fewer sub-steps than the
    /// explicit fine steps of before issue 14b, which were 0.8 % off there (docs/model.md).
    #[test]
    fn tabulated_fine_steps_follow_the_snap_in() {
        let s = Scenario::default();
        let base = Integration::from_scenario(&s);
        assert_eq!(base.fine_table_substep, FINE_TABLE_SUBSTEP_S);
        let run = |set: Integration| {
            let mut sl = with(&s, set);
            let u = |k: usize| 9e-9 + 15e-9 * k as f64 * set.period;
            sl.settle(u(0));
            let (mut f, mut steps) = (vec![], 0);
            for k in 0..60 {
                let r = sl.advance(u(k)).unwrap();
                f.push(r.tip_force);
                steps += r.substeps;
            }
            assert!(sl.separation() < sl.law_contact_separation(), "in contact");
            (f, steps)
        };
        let (reference, _) = run(fine_everywhere(base.period, 5e-9));
        let worst = |f: &[f64]| {
            f.iter()
                .zip(&reference)
                .map(|(a, b)| (a - b).abs() / 180.7e-9)
                .fold(0.0f64, f64::max)
        };
        let (tabulated, n_tab) = run(base);
        let (explicit, n_exp) = run(Integration {
            fine_table_substep: 0.0,
            ..base
        });
        let (e_tab, e_exp) = (worst(&tabulated), worst(&explicit));
        eprintln!("tabulated {e_tab:e} ({n_tab} sub-steps), explicit {e_exp:e} ({n_exp})");
        assert!(e_tab < 2e-3, "tabulated fine steps: {e_tab:e}");
        assert!(e_exp > 4e-3, "explicit fine steps: {e_exp:e}");
        assert!(n_tab < n_exp, "{n_tab} sub-steps against {n_exp}");
    }

    /// The tables' entries (the fixed-size exponential where the CPU allows) have the bits of
    /// the reference dynamic path, for every step length of the default integrator and
    /// stiffnesses across the table.
    #[test]
    fn table_entries_have_the_bits_of_the_dynamic_exponential() {
        let s = Scenario::default();
        let sl = SlaveSide::from_scenario(&s);
        let (a, b) = SlaveSide::<ContactLaw>::matrices(&sl.stage, &sl.cantilever);
        let bits = |d: &Discretisation<4, 2>| d.bits();
        for h in [1e-3, 100e-6, 10e-6, 250e-9, 125e-9, 5e-9] {
            for g in [-700.0, -3.5, -1e-3, 0.0, 0.5, 40.0, 288.0, 4000.0] {
                let mut ag = a;
                for j in [0, 2] {
                    for r in 0..4 {
                        ag[(r, j)] -= g * b[(r, 1)];
                    }
                }
                let fixed = Discretisation::new(&ag, &b, h);
                let dynamic = Discretisation::new_dynamic(&ag, &b, h);
                assert_eq!(bits(&fixed), bits(&dynamic), "h = {h:e}, g = {g}");
            }
        }
    }

    /// After [`SlaveSide::prefill_tables`], a run through the snap-in, a bounce and a press
    /// into the sample (the staircase of `tabulated_fine_steps_follow_the_snap_in`, then a
    /// faster press) builds no table entry; without the prefill it builds some. (A cantilever
    /// mass of its own: stores no other test shares.)
    #[test]
    fn prefilled_tables_build_nothing_in_the_loop() {
        let mut s = Scenario::default();
        s.cantilever.mass_kg = 4.5e-11 * (1.0 + 1e-9);
        let run = |sl: &mut SlaveSide| {
            let u = |k: usize| {
                9e-9 + 15e-9 * k as f64 * 1e-3 + 2e-9 * (k.saturating_sub(60)) as f64 * 0.05
            };
            sl.settle(u(0));
            for k in 0..200 {
                sl.advance(u(k)).unwrap();
            }
            assert!(
                sl.separation() < sl.law_contact_separation() - 1e-9,
                "pressed in"
            );
        };
        let mut cold = SlaveSide::from_scenario(&s);
        assert_eq!(cold.table_entries_built(), 0);
        s.cantilever.mass_kg = 4.5e-11 * (1.0 + 2e-9);
        let mut sl = SlaveSide::from_scenario(&s);
        let n = sl.prefill_tables();
        assert!(n > 100, "{n} entries");
        assert_eq!(sl.table_entries_built(), n);
        assert_eq!(sl.prefill_tables(), 0);
        run(&mut sl);
        assert_eq!(sl.table_entries_built(), n, "entries built in the loop");
        run(&mut cold);
        assert!(cold.table_entries_built() > 0);
        let ((lo, hi), (far_lo, far_hi)) = sl.stiffness_range();
        eprintln!(
            "prefilled {n} entries over {lo:.1}..{hi:.1} N/m (far field {far_lo:.2e}..{far_hi:.2e}); cold run built {}",
            cold.table_entries_built()
        );
    }

    /// Static slave gain K / (K + k_p) in free motion.
    #[test]
    fn static_slave_gain() {
        let mut s = Scenario::default();
        s.tip_sample.initial_gap_m = 1e-6;
        let mut sl = SlaveSide::from_scenario(&s);
        let u = 5e-9;
        for _ in 0..300 {
            sl.advance(u).unwrap();
        }
        assert_relative_eq!(sl.state[0] / u, 150.0 / 151.0, max_relative = 1e-3);
        assert_relative_eq!(sl.stage.static_gain(), 150.0 / 151.0, max_relative = 1e-12);
        // the stage under the controller: 5.5 kHz, damping ratio about 0.002 (reading notes)
        let f = sl.stage.closed_loop_angular_frequency() / (2.0 * std::f64::consts::PI);
        assert!((f - 5530.0).abs() < 20.0, "{f}");
        assert!((sl.stage.closed_loop_damping_ratio() - 0.002).abs() < 0.0003);
    }

    /// ETD2 is second order where the force is smooth (van der Waals region, no contact).
    #[test]
    fn integrator_is_second_order() {
        let s = Scenario::default();
        let t = 2e-6;
        let run = |dt: f64| {
            let mut sl = with(&s, fine_everywhere(t, dt));
            // at rest about 0.6 nm from the surface, then the cantilever is kicked so that it
            // rings by about 0.15 nm through the steep van der Waals field
            sl.settle(9.0e-9);
            sl.state[3] = 0.15e-9 * sl.cantilever.natural_angular_frequency();
            let mut f = 0.0;
            for _ in 0..10 {
                f = sl.advance(9.0e-9).unwrap().tip_force;
                assert!(sl.separation() > 0.2e-9, "{}", sl.separation());
            }
            f
        };
        let reference = run(t / 512.0);
        let e1 = (run(t / 4.0) - reference).abs();
        let e2 = (run(t / 8.0) - reference).abs();
        let order = (e1 / e2).log2();
        assert!(
            (1.7..2.4).contains(&order),
            "order {order} ({e1:e}, {e2:e})"
        );
    }

    /// Energy balance of the continuous slave side through snap-in, contact and back, for
    /// each force law: the work of the commanded controller force equals the change of stored
    /// energy plus what the dampers dissipated plus what the law booked as dissipated in the
    /// sample (JKR and MD snap-on and snap-off, the viscoelastic losses; zero for DMT and Hertz).
    #[test]
    fn energy_balance_through_contact() {
        for model in crate::scenario::ContactModel::ALL {
            let mut s = Scenario::default();
            s.tip_sample.model = model;
            // a relaxation time of the order of the 300 us cycle, so that it dissipates
            s.tip_sample.viscoelastic_relaxation_time_s = 1e-4;
            let (imbalance, scale, sample) = balance(&s);
            eprintln!(
                "{}: imbalance {imbalance:e} of {scale:e}, sample dissipated {sample:e}",
                model.name()
            );
            assert!(
                imbalance.abs() < 1e-3 * scale,
                "{}: imbalance {imbalance:e} of {scale:e}",
                model.name()
            );
            match model {
                crate::scenario::ContactModel::Dmt | crate::scenario::ContactModel::Hertz => {
                    assert_eq!(sample, 0.0)
                }
                _ => assert!(sample > 1e-3 * scale, "{}: {sample:e}", model.name()),
            }
        }
    }

    /// (supplied - stored - dissipated, the largest of the three, booked in the sample) over
    /// 300 us in and back out at 20 um/s, 5 ns steps.
    fn balance(s: &Scenario) -> (f64, f64, f64) {
        let dt = 5e-9;
        let mut sl = with(s, fine_everywhere(dt, dt));
        let u0 = 9.6e-9;
        sl.settle(u0);
        let e0 = sl.stored_energy();
        let (mut supplied, mut dissipated) = (0.0, 0.0);
        let n = 60_000;
        let mut contact_seen = false;
        for k in 0..n {
            // 300 us in at 20 um/s, back out at the same speed
            let tk = k as f64 * dt;
            let u = u0 + 2e-5 * if k < n / 2 { tk } else { (n as f64 * dt) - tk };
            let p0 = sl.dissipation_rate(&sl.state);
            let r = sl.advance(u).unwrap();
            let p1 = sl.dissipation_rate(&sl.state);
            supplied += r.supplied_j;
            dissipated += 0.5 * (p0 + p1) * dt;
            contact_seen |= sl.separation() <= 0.1e-9;
        }
        assert!(contact_seen);
        let sample = sl.sample_dissipated_j();
        let stored = sl.stored_energy() - e0;
        let scale = supplied.abs().max(dissipated).max(stored.abs());
        (supplied - stored - dissipated - sample, scale, sample)
    }
}
