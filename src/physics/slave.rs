//! The slave side assembled: piezo stage under the P controller (eq. 3, 4), cantilever (eq. 1)
//! and the tip-sample force (eq. 2), with state z = (x_s, x_s', xi, xi') and the separation
//! h = g0 - x_s - xi.
//!
//! The linear part (stage, controller, cantilever) is propagated exactly; the tip force enters
//! as an input treated by ETD2 (see [`crate::integrate`]). Far from the surface the tip force is
//! nearly constant over a sample, and a whole sample is one exponential step; near or in
//! contact the sample is split into equal sub-steps no longer than `max_substep_s`.

use super::{
    cantilever::Cantilever,
    stage::Stage,
    tip_sample::{Dmt, Meniscus, TipSampleForce},
};
use crate::integrate::Discretisation;
use crate::scenario::{Scenario, StageLoad};
use nalgebra::{Matrix4, SMatrix, Vector2, Vector4};

/// Which quantity of the slave side left its physical bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlaveBlock {
    /// The piezo stage position or velocity.
    Stage,
    /// The cantilever deflection or its rate.
    Cantilever,
}

impl std::fmt::Display for SlaveBlock {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SlaveBlock::Stage => "piezo stage",
            SlaveBlock::Cantilever => "cantilever",
        })
    }
}

/// Bound beyond which a slave position is unphysical [m]: a thousand times the 10 nm gap.
pub const POSITION_BOUND_M: f64 = 1e-5;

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
pub struct SlaveSide<L: TipSampleForce = Dmt> {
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
    sub: Discretisation<4, 2>,
    n_sub: u32,
    whole: Discretisation<4, 2>,
    far_field: f64,
}

impl SlaveSide<Dmt> {
    /// Build from a scenario, at rest (x_s = 0, xi at its static deflection).
    pub fn from_scenario(s: &Scenario) -> Self {
        let stage = Stage::new(&s.stage, &s.slave_controller);
        let cantilever = Cantilever::new(&s.cantilever);
        let law = Dmt::new(&s.tip_sample);
        let meniscus = Meniscus::new(&s.tip_sample);
        Self::new(
            stage,
            cantilever,
            law,
            meniscus,
            s.tip_sample.initial_gap_m,
            s.period_s(),
            s.sampling.max_substep_s,
            s.sampling.far_field_m,
        )
    }
}

impl<L: TipSampleForce> SlaveSide<L> {
    /// Assemble the slave side for sample period `t`, sub-steps of at most `max_substep` and
    /// a far-field distance `far_field` (h - a0 beyond which a sample is one step; use
    /// `f64::INFINITY` to always sub-step).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        stage: Stage,
        cantilever: Cantilever,
        law: L,
        meniscus: Meniscus,
        gap: f64,
        t: f64,
        max_substep: f64,
        far_field: f64,
    ) -> Self {
        let (a, b) = Self::matrices(&stage, &cantilever);
        let n_sub = (t / max_substep - 1e-9).ceil().max(1.0) as u32;
        let mut s = Self {
            stage,
            cantilever,
            law,
            meniscus,
            gap,
            state: Vector4::zeros(),
            sub: Discretisation::new(&a, &b, t / n_sub as f64),
            n_sub,
            whole: Discretisation::new(&a, &b, t),
            far_field,
        };
        // start at rest in static equilibrium of the cantilever with the far-field force
        let mut xi = 0.0;
        for _ in 0..50 {
            xi = -s.law.force(gap - xi) / cantilever.stiffness;
        }
        s.state[2] = xi;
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

    /// Power dissipated by the stage and cantilever dampers in state `z` [W].
    #[inline]
    pub fn dissipation_rate(&self, z: &Vector4<f64>) -> f64 {
        self.stage.damping * z[1] * z[1] + self.cantilever.damping * z[3] * z[3]
    }

    /// Number of sub-steps a near-field sample uses.
    pub fn substeps_per_sample(&self) -> u32 {
        self.n_sub
    }

    /// Advance one sample under the commanded position `u` [m] (held over the sample).
    pub fn advance(&mut self, u: f64) -> Result<SampleReport, SlaveBlock> {
        let a0 = self.law.contact_separation();
        let x_s0 = self.state[0];
        let h0 = self.separation();
        let mut report = None;
        if h0 - a0 > self.far_field && !self.meniscus.formed {
            let saved = self.state;
            let r = Self::etd2(
                &self.whole,
                1,
                &mut self.state,
                u,
                &self.law,
                &mut self.meniscus,
                self.gap,
            );
            if self.separation() - a0 > self.far_field {
                report = Some(r);
            } else {
                self.state = saved;
            }
        }
        let mut r = match report {
            Some(r) => r,
            None => Self::etd2(
                &self.sub,
                self.n_sub,
                &mut self.state,
                u,
                &self.law,
                &mut self.meniscus,
                self.gap,
            ),
        };
        r.supplied_j = self.stage.gain * u * (self.state[0] - x_s0);
        self.check()?;
        Ok(r)
    }

    /// `n` ETD2 steps with discretisation `d` under commanded position `u`.
    #[inline]
    fn etd2(
        d: &Discretisation<4, 2>,
        n: u32,
        z: &mut Vector4<f64>,
        u: f64,
        law: &L,
        meniscus: &mut Meniscus,
        gap: f64,
    ) -> SampleReport {
        let a0 = law.contact_separation();
        let c: Vector4<f64> = d.gamma0.column(0) * u;
        let g0f: Vector4<f64> = d.gamma0.column(1).into();
        let g1f: Vector4<f64> = d.gamma1.column(1).into();
        let sep = |z: &Vector4<f64>| gap - z[0] - z[2];
        let mut h = sep(z);
        let mut f0 = law.force(h) + meniscus.force();
        let (mut fmin, mut fmax) = (f0, f0);
        let mut contact = h <= a0;
        let mut changes = 0;
        for _ in 0..n {
            let pred = d.phi * *z + c + g0f * f0;
            let f1 = law.force(sep(&pred)) + meniscus.force();
            *z = pred + g1f * (f1 - f0);
            h = sep(z);
            if meniscus.enabled() {
                meniscus.update(h);
            }
            f0 = law.force(h) + meniscus.force();
            fmin = fmin.min(f0);
            fmax = fmax.max(f0);
            let now = h <= a0;
            changes += u32::from(now != contact);
            contact = now;
        }
        SampleReport {
            tip_force: f0,
            min_tip_force: fmin,
            max_tip_force: fmax,
            contact_changes: changes,
            supplied_j: 0.0,
            substeps: n,
        }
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
        Ok(())
    }
}
