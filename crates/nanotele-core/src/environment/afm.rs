//! The augmented AFM environment (Fig. 7): position scaling alpha_p, the virtual slave side
//! (stage, controller, cantilever, tip-sample force) and the force modification of eq. 6-8.
//!
//! At each sample the slave side is advanced by one period under the command
//! alpha_p x (the measured device position, held), and the force at the end of that period is
//! returned and held: the virtual slave runs one period ahead of the device, so the rendered
//! force answers the newest input without an extra sample of delay.

use super::{
    Environment, EnvironmentError, EnvironmentRecord, force_modification::ForceModification,
};
use crate::physics::slave::{SampleReport, SlaveSide};
use crate::scenario::Scenario;

/// The augmented AFM environment.
#[derive(Debug, Clone)]
pub struct AfmEnvironment {
    /// The virtual slave side.
    pub slave: SlaveSide,
    /// Force modification gains.
    pub modification: ForceModification,
    /// Position scaling alpha_p [-].
    pub position_scaling: f64,
    command: f64,
    last: SampleReport,
}

impl AfmEnvironment {
    /// Build from a scenario, with the slave at rest under the command of the initial device
    /// position.
    pub fn new(s: &Scenario) -> Self {
        let mut slave = SlaveSide::from_scenario(s);
        let command = s.scaling.position * s.device.initial_position_m;
        slave.settle(command);
        let f = slave.tip_force();
        Self {
            slave,
            modification: ForceModification::new(s),
            position_scaling: s.scaling.position,
            command,
            last: SampleReport {
                tip_force: f,
                min_tip_force: f,
                max_tip_force: f,
                ..SampleReport::default()
            },
        }
    }

    /// Report of the last sample.
    pub fn last_sample(&self) -> &SampleReport {
        &self.last
    }
}

impl Environment for AfmEnvironment {
    fn step(&mut self, x: f64, _v: f64) -> Result<f64, EnvironmentError> {
        self.command = self.position_scaling * x;
        self.last = self.slave.advance(self.command).map_err(|b| EnvironmentError {
            block: crate::physics::Block::Slave(b),
            detail: format!(
                "slave state (x_s, x_s', xi, xi') = ({:.3e} m, {:.3e} m/s, {:.3e} m, {:.3e} m/s), penetration {:.3e} m (bounds: positions 1e-5 m, penetration the tip radius)",
                self.slave.state[0],
                self.slave.state[1],
                self.slave.state[2],
                self.slave.state[3],
                self.slave.law_contact_separation() - self.slave.separation()
            ),
        })?;
        Ok(self.modification.rendered(self.last.tip_force))
    }

    /// The quasi-static response: the rendered force of the slave's static equilibrium under
    /// command alpha_p x on the current branch. The slave's dynamics (stage ringing, bounces)
    /// are not seen by this probe, and the force does not depend on v (beta = 0): a memoryless
    /// psi(x, v) of the augmented environment is what the paper's network learns (issue 5).
    fn probe(&self, x: f64, _v: f64) -> f64 {
        self.modification
            .rendered(self.slave.static_tip_force(self.position_scaling * x))
    }

    crate::identify_by_copy!();

    fn prefill(&self) -> usize {
        self.slave.prefill_tables()
    }

    fn penetration(&self) -> f64 {
        self.slave.law_contact_separation() - self.slave.separation()
    }

    fn record(&self) -> EnvironmentRecord {
        EnvironmentRecord {
            command_m: self.command,
            slave_position_m: self.slave.state[0],
            deflection_m: self.slave.state[2],
            tip_surface_distance_m: -self.penetration(),
            tip_force_n: self.last.tip_force,
            tip_force_range_n: (self.last.min_tip_force, self.last.max_tip_force),
            contact_changes: self.last.contact_changes,
            reference_force_n: self.modification.rendered(self.last.tip_force),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::velocity::{VelocityEstimator, VelocityMethod};
    use crate::passivity::identify::{Identification, identify};

    /// The identification's short ARX fit (24 samples) against an independent reading of the
    /// same physics: the response to a held step of the command over 150 samples (ten decay
    /// times of the stage's ringing), whose final value is -sigma and whose first moment
    /// sum_j (s_inf - s_j) is -beta / T (summation by parts of -T sum_j j g_j). Pressed about
    /// 2 nm into both samples, at rest.
    #[test]
    fn identified_alpha_matches_the_long_step_response_in_contact() {
        for e in [10e9, 1e9] {
            let mut s = Scenario::default();
            s.tip_sample.youngs_modulus_pa = e;
            let mut env = AfmEnvironment::new(&s);
            let x = if e > 5e9 { 0.029 } else { 0.026 };
            for k in 0..3000 {
                env.step(x * (k as f64 / 1500.0).min(1.0), 0.0).unwrap();
            }
            assert!(env.penetration() > 1e-9, "{}", env.penetration());
            let t = s.period_s();
            let est = VelocityEstimator::new(VelocityMethod::BackwardDifference, t);
            let id = Identification {
                samples: 24,
                amplitude_m: 1e-6,
                every: 1,
            };
            let r = identify(&env, &est, x, 0.0, t, &id).unwrap();
            // the long step response, +-a
            let a = 1e-6;
            let resp = |sign: f64| {
                let mut c = env.clone();
                (0..150)
                    .map(|_| c.step(x + sign * a, 0.0).unwrap())
                    .collect::<Vec<f64>>()
            };
            let (up, down) = (resp(1.0), resp(-1.0));
            let s_j: Vec<f64> = up
                .iter()
                .zip(&down)
                .map(|(u, d)| 0.5 * (u - d) / a)
                .collect();
            let s_inf = s_j[140..].iter().sum::<f64>() / 10.0;
            let sigma = -s_inf;
            let moment: f64 = s_j.iter().map(|sj| s_inf - sj).sum();
            let beta = -t * moment;
            let alpha = sigma * t / 2.0 + beta;
            assert!(
                (r.sigma_n_per_m - sigma).abs() < 0.01 * sigma.abs(),
                "E {e}: sigma {} vs {sigma}",
                r.sigma_n_per_m
            );
            assert!(
                (r.alpha_n_s_per_m - alpha).abs() < 0.05 * (sigma * t / 2.0),
                "E {e}: alpha {} (beta {}) vs {alpha} (beta {beta})",
                r.alpha_n_s_per_m,
                r.beta_n_s_per_m
            );
        }
    }
}
