//! Typed, validated scenario parameters: one section per block of the paper's diagram (Fig. 7).
//!
//! Every field is in SI units, named with its unit, and documented with its source: the paper's
//! section 5 list (read through `shared/docs/reading-notes.md`), or "our default" with a reason.
//! Scenario files are TOML; unknown keys, wrong types and out-of-range values are errors that
//! name the key, the value and what is allowed.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;

/// Errors in reading, overriding or validating a scenario.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario file {path}: {source}")]
    Io {
        /// Path of the file.
        path: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// TOML syntax error, unknown key or wrong type.
    #[error("{0}")]
    Parse(String),
    /// A `--set` override that names no parameter or has a malformed value.
    #[error("{0}")]
    Override(String),
    /// A value outside its allowed range.
    #[error("{key} = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// `section.key` of the parameter.
        key: String,
        /// The offending value as written.
        value: String,
        /// The allowed range, in words.
        allowed: String,
    },
}

/// Damping mode of the local controller (`control::damping`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum DampingMode {
    /// No injected damping.
    None,
    /// Constant injected damping.
    Fixed,
    /// Adaptive damping from Miller's alpha at every sample.
    Adaptive,
}

/// Which velocity estimate the loop uses (`control::velocity`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VelocityMethod {
    /// v_k = (x_k - x_{k-1}) / T.
    BackwardDifference,
    /// The two-state high-gain observer (`control::velocity` module doc), with the
    /// `[velocity] observer_*` parameters.
    HighGainObserver,
}

/// AFM cantilever, eq. 1: m_c xi'' + b_c xi' + k_c xi = -F_e.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CantileverParams {
    /// Effective mass m_c [kg]. Paper, section 5: 4.5e-11.
    pub mass_kg: f64,
    /// Stiffness k_c [N/m]. Paper, section 5: 40.
    pub stiffness_n_per_m: f64,
    /// Viscous damping b_c [N s/m]. Paper prints 1.4e3, read as the rate b_c/m_c = 1.4e3 1/s
    /// (reading notes), so b_c = 6.3e-8 N s/m and Q ~ 673 at 150 kHz.
    pub damping_n_s_per_m: f64,
}

impl Default for CantileverParams {
    fn default() -> Self {
        Self {
            mass_kg: 4.5e-11,
            stiffness_n_per_m: 40.0,
            damping_n_s_per_m: 1.4e3 * 4.5e-11,
        }
    }
}

/// Tip-sample interaction, eq. 2 (DMT with van der Waals attraction) and an optional meniscus.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TipSampleParams {
    /// Hamaker constant H [J]. Paper, section 5: 1e-19.
    pub hamaker_j: f64,
    /// Tip radius R [m]. Paper, section 5: 20 nm.
    pub tip_radius_m: f64,
    /// Intermolecular distance a0 [m] (contact begins at h = a0). Paper, section 5: 1 Angstrom.
    pub intermolecular_distance_m: f64,
    /// Sample Young's modulus E [Pa]. Paper, section 5: 10 GPa (also 1 GPa; notes read GPa).
    pub youngs_modulus_pa: f64,
    /// Sample Poisson ratio nu [-]. Paper, section 5: 0.2.
    pub poisson_ratio: f64,
    /// Tip-sample gap at rest g0 [m] (h = g0 - x_s - xi). Paper, section 5: 10 nm.
    pub initial_gap_m: f64,
    /// Solid-liquid surface energy gamma_sl [J/m^2] of the capillary meniscus; the meniscus
    /// force is 4 pi R gamma_sl. Paper gives no value: our default 0 (meniscus off).
    pub surface_energy_j_per_m2: f64,
    /// Separation h [m] at which a formed meniscus breaks on retraction. Our default 2 nm:
    /// a water neck of a few molecular layers (must exceed a0).
    pub meniscus_rupture_m: f64,
}

impl Default for TipSampleParams {
    fn default() -> Self {
        Self {
            hamaker_j: 1e-19,
            tip_radius_m: 20e-9,
            intermolecular_distance_m: 0.1e-9,
            youngs_modulus_pa: 10e9,
            poisson_ratio: 0.2,
            initial_gap_m: 10e-9,
            surface_energy_j_per_m2: 0.0,
            meniscus_rupture_m: 2e-9,
        }
    }
}

/// What load the piezo stage feels from the tip (eq. 3 as printed, or via the cantilever).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StageLoad {
    /// -F_e directly, as eq. 3 is printed (default).
    TipForce,
    /// The cantilever's reaction k_c xi + b_c xi' (the tip force as transmitted by the beam).
    CantileverReaction,
}

/// Piezo stage, eq. 3: x_s''/(2 pi f_p)^2 + x_s'/(2 pi f_p Q) + k_p x_s = tau_s - F_e.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StageParams {
    /// Resonance frequency f_p [Hz]. Paper, section 5: 450.
    pub resonance_hz: f64,
    /// Quality factor Q [-]. Paper, section 5: 20.
    pub quality_factor: f64,
    /// Stiffness k_p [N/m]. Paper, section 5: 1.
    pub stiffness_n_per_m: f64,
    /// Load felt by the stage. Reading notes: -F_e as printed is the default.
    pub load: StageLoad,
}

impl Default for StageParams {
    fn default() -> Self {
        Self {
            resonance_hz: 450.0,
            quality_factor: 20.0,
            stiffness_n_per_m: 1.0,
            load: StageLoad::TipForce,
        }
    }
}

/// Slave P controller (eq. 4) and the scaling factors (eq. 4 and 8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlaveControllerParams {
    /// Proportional gain K [N/m]: tau_s = K (alpha_p x_m - x_s). Paper, section 5: 150.
    pub gain_n_per_m: f64,
}

impl Default for SlaveControllerParams {
    fn default() -> Self {
        Self {
            gain_n_per_m: 150.0,
        }
    }
}

/// Position and force scaling (eq. 4 and 8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScalingParams {
    /// Position scaling alpha_p [m/m]: slave command = alpha_p x_m. Paper, section 5: 0.6e-6.
    pub position: f64,
    /// Force scaling alpha_f [N/N]: tau_m = -alpha_f F_ct. Paper, section 5: 6e6.
    pub force: f64,
}

impl Default for ScalingParams {
    fn default() -> Self {
        Self {
            position: 0.6e-6,
            force: 6e6,
        }
    }
}

/// Force modification, eq. 6 (transparency) and eq. 7 (comfortable stiffness).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ForceModificationParams {
    /// Apply eq. 6 (remove the cantilever's compliance). Paper: on.
    pub transparency: bool,
    /// Apply eq. 7 (map the surface stiffness into the comfortable range). Paper: on.
    pub comfort_map: bool,
    /// Penetration depth [m] at which the surface stiffness K_s is taken. Paper, section 5: 2.5 nm.
    pub reference_penetration_m: f64,
    /// Lowest comfortable stiffness k_min [N/m]. Paper, section 5: 40.
    pub k_min_n_per_m: f64,
    /// Highest comfortable stiffness k_max [N/m]. Paper, section 5: 200.
    pub k_max_n_per_m: f64,
    /// Smallest surface stiffness encountered k_e_min [N/m]. Paper, section 5: 2e-3.
    pub k_e_min_n_per_m: f64,
    /// Largest surface stiffness encountered k_e_max [N/m]. Paper, section 5: 2e3.
    pub k_e_max_n_per_m: f64,
}

impl Default for ForceModificationParams {
    fn default() -> Self {
        Self {
            transparency: true,
            comfort_map: true,
            reference_penetration_m: 2.5e-9,
            k_min_n_per_m: 40.0,
            k_max_n_per_m: 200.0,
            k_e_min_n_per_m: 2e-3,
            k_e_max_n_per_m: 2e3,
        }
    }
}

/// Haptic device (master), eq. 5: m_m x_m'' + b_m x_m' = tau_m + F_h, read through an encoder.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeviceParams {
    /// Moving mass m_m [kg]. Paper gives none. Our default 0.075 kg: the apparent tip mass of a
    /// desktop impedance device (Phantom Premium 1.5 specification, < 75 g).
    pub mass_kg: f64,
    /// Viscous damping b_m [N s/m]. Paper gives none. Our default 0.01 N s/m, within the
    /// 0.002-0.02 N s/m identified for desktop impedance devices (Colgate & Schenkel 1997;
    /// Diolaiti et al. 2006).
    pub damping_n_s_per_m: f64,
    /// Encoder quantisation step [m]; 0 means an ideal sensor. Our default 10 um, the
    /// translational resolution of a Force Dimension omega.x class device (< 0.01 mm).
    pub encoder_step_m: f64,
    /// Initial position x_m(0) [m]. Our default 0 (gap g0 at rest).
    pub initial_position_m: f64,
}

impl Default for DeviceParams {
    fn default() -> Self {
        Self {
            mass_kg: 0.075,
            damping_n_s_per_m: 0.01,
            encoder_step_m: 10e-6,
            initial_position_m: 0.0,
        }
    }
}

/// Passive human operator: the hand (mass m_h) grips the device and is pulled by a
/// spring-damper (k_h, b_h) toward the intended hand trajectory x_d(t):
/// F_h = k_h (x_d - x_m) + b_h (v_d - v_m) - m_h x_m''.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OperatorParams {
    /// Hand mass m_h moving with the device [kg]. Paper gives none. Our default 0.2 kg: a
    /// hand and forearm segment in a precision grip (Kuchenbecker, Park & Niemeyer 2003 report
    /// 0.1-0.5 kg effective masses for wrist and hand grips).
    pub mass_kg: f64,
    /// Grip damping b_h [N s/m]. Our default 5 N s/m, inside the 2-20 N s/m reported for hand
    /// and arm endpoint impedance at low co-contraction (Hogan 1989; Tsuji et al. 1995).
    pub damping_n_s_per_m: f64,
    /// Grip stiffness k_h [N/m]. Our default 200 N/m, at the low end of the 200-800 N/m
    /// reported for relaxed hand and arm endpoint stiffness (Tsuji et al. 1995).
    pub stiffness_n_per_m: f64,
    /// Constant push the hand adds toward the sample [N]. Our default 0; with mass, damping
    /// and stiffness 0 it replaces the operator by a constant force (Miller's wall analysis).
    pub push_n: f64,
}

impl Default for OperatorParams {
    fn default() -> Self {
        Self {
            mass_kg: 0.2,
            damping_n_s_per_m: 5.0,
            stiffness_n_per_m: 200.0,
            push_n: 0.0,
        }
    }
}

/// What the operator does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TaskKind {
    /// Approach, indent to the target depth, dwell, retract, hold.
    Indentation,
    /// Keep the intent at the start position (with `operator.push_n`, a constant push).
    Hold,
}

/// The indentation task performed by the operator (approach, indent, dwell, retract, hold).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskParams {
    /// indentation | hold. Our default indentation (the paper's task).
    pub kind: TaskKind,
    /// Target penetration depth [m]; the operator stops indenting when the displayed depth
    /// a0 - h reaches it (for a wall or a curve: the device position past the surface). Our
    /// default 2.5 nm (the paper's K_s reference; it reports 2.7 nm).
    pub target_depth_m: f64,
    /// Intended hand speed toward the sample before contact [m/s]. Our default 25 mm/s, which
    /// puts the snap-in near 0.6 s as in the paper's Fig. 11-13.
    pub approach_speed_m_per_s: f64,
    /// Intended hand speed while indenting [m/s]. Our default 25 mm/s (the approach speed).
    pub indent_speed_m_per_s: f64,
    /// Dwell at the target depth [s]. Our default 0.1 s.
    pub dwell_s: f64,
    /// Intended hand speed on retraction [m/s]. Our default 30 mm/s, which puts the pull-off
    /// near 2.6 s as in the paper's Fig. 13.
    pub retract_speed_m_per_s: f64,
    /// How far behind the start the intent retracts to [m] (intent stops at
    /// initial_position - retract_overshoot). Our default 0 (back to the start).
    pub retract_overshoot_m: f64,
    /// Total simulated time [s]. Our default 3 s (the paper's plots span about 3 s).
    pub duration_s: f64,
}

impl Default for TaskParams {
    fn default() -> Self {
        Self {
            kind: TaskKind::Indentation,
            target_depth_m: 2.5e-9,
            approach_speed_m_per_s: 0.025,
            indent_speed_m_per_s: 0.025,
            dwell_s: 0.1,
            retract_speed_m_per_s: 0.03,
            retract_overshoot_m: 0.0,
            duration_s: 3.0,
        }
    }
}

/// The sampled-data loop and the integration of the continuous side.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SamplingParams {
    /// Sample rate 1/T of the environment and coupling [Hz]. Paper, section 5: 1000 Hz.
    /// Allowed 10 Hz .. 10 kHz.
    pub rate_hz: f64,
    /// Largest fine integration sub-step of the slave side [s], used where the tip force
    /// changes fast (snap-in, bouncing, pull-off). Our default 25 ns, from the measured
    /// convergence study in `docs/model.md`.
    pub max_substep_s: f64,
    /// Largest coarse sub-step near or in contact [s], used while the local tip-sample
    /// stiffness stays within `stiffness_tolerance_n_per_m` of the tabulated reference. Our
    /// default 10 us, from the convergence study in `docs/model.md`.
    pub coarse_substep_s: f64,
    /// Largest change of the local tip-sample stiffness dF_e/dh [N/m] over a coarse sub-step
    /// before it is redone with fine sub-steps. Our default 2 N/m (5 % of k_c).
    pub stiffness_tolerance_n_per_m: f64,
    /// Spacing of the reference stiffness table [N/m]: the linear part of each coarse step
    /// includes the nearest tabulated stiffness. Our default 0.5 N/m.
    pub stiffness_grid_n_per_m: f64,
    /// Out of contact, tip-surface distance h - a0 [m] below which every step is fine: the
    /// approach to the snap-in instability (van der Waals gradient above a third of k_c for
    /// the defaults). Our default 0.3 nm, measured in `docs/model.md`.
    pub fine_zone_m: f64,
    /// Tip-surface distance h - a0 [m] beyond which a whole sample is propagated in one
    /// exponential step (the tip force is nearly constant there). Our default 2 nm (force
    /// gradient 0.2 % of k_c), measured in `docs/model.md`.
    pub far_field_m: f64,
}

impl Default for SamplingParams {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            max_substep_s: 25e-9,
            coarse_substep_s: 10e-6,
            stiffness_tolerance_n_per_m: 2.0,
            stiffness_grid_n_per_m: 0.5,
            fine_zone_m: 0.3e-9,
            far_field_m: 2e-9,
        }
    }
}

/// Which environment the device touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum EnvironmentKind {
    /// The augmented AFM environment (eq. 1-8).
    Afm,
    /// A linear virtual wall (section `[wall]`).
    Wall,
    /// A tabulated force-position curve from a CSV file (section `[curve]`).
    Curve,
}

/// The environment selection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvironmentParams {
    /// Which environment. Default: the AFM chain of the paper.
    pub kind: EnvironmentKind,
}

impl Default for EnvironmentParams {
    fn default() -> Self {
        Self {
            kind: EnvironmentKind::Afm,
        }
    }
}

/// Linear virtual wall: inside (x > x_w) the force on the device is -K (x - x_w) - B v, with v
/// the loop's velocity estimate (backward difference by default); zero outside.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WallParams {
    /// Wall stiffness K [N/m]. Our default 150 N/m, about what the AFM chain renders at the
    /// device in contact with the paper's gains.
    pub stiffness_n_per_m: f64,
    /// Wall damping B [N s/m]; negative values make an active wall. Our default 0.
    pub damping_n_s_per_m: f64,
    /// Wall position x_w [m]. Our default 16.1 mm, where the AFM default task snaps in.
    pub position_m: f64,
}

impl Default for WallParams {
    fn default() -> Self {
        Self {
            stiffness_n_per_m: 150.0,
            damping_n_s_per_m: 0.0,
            position_m: 0.0161,
        }
    }
}

/// Tabulated force-position curve: force on the device along +x [N] against device position
/// [m], linearly interpolated, held constant beyond the ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CurveParams {
    /// CSV file with a header row. Required when `environment.kind = "curve"`.
    pub file: String,
    /// Column of device positions [m], strictly increasing.
    pub position_column: String,
    /// Column of forces on the device [N].
    pub force_column: String,
}

impl Default for CurveParams {
    fn default() -> Self {
        Self {
            file: String::new(),
            position_column: "position_m".into(),
            force_column: "force_n".into(),
        }
    }
}

/// The local controller's injected damping (section 4.2.3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DampingParams {
    /// none | fixed | adaptive. Our default none (the paper's loop without the controller).
    pub mode: DampingMode,
    /// Injected damping in `fixed` mode [N s/m]. Our default 0.1 N s/m (above the largest
    /// alpha of the default task, about 0.08 N s/m).
    pub fixed_n_s_per_m: f64,
    /// Margin added to the deficit alpha - delta_available, as a fraction of alpha [-]: where
    /// damping is injected, the total dissipation is (1 + margin) alpha. Our default 0.1 (the
    /// wall tests show a 10 % excess over alpha decays reliably).
    pub margin_fraction: f64,
    /// Largest damping the controller injects [N s/m]. Our default 5 N s/m, the order of the
    /// largest damping desktop devices render stably at 1 kHz.
    pub max_n_s_per_m: f64,
    /// Conservative lower bound of the operator's damping counted as available dissipation
    /// [N s/m]. Our default 0: only the device's own damping b_m is counted.
    pub operator_lower_bound_n_s_per_m: f64,
    /// Half-width of the position difference of Miller's sigma [m]. Our default 1 um (1 % of
    /// the 0.1 mm features the AFM chain has at the device; docs/model.md).
    pub fd_position_m: f64,
    /// Half-width of the velocity difference of Miller's beta [m/s]. Our default 1e-4 m/s,
    /// well below operator speeds. A learned psi is smooth only at the scale of its training
    /// data; the demo uses 5 mm/s there.
    pub fd_velocity_m_per_s: f64,
}

impl Default for DampingParams {
    fn default() -> Self {
        Self {
            mode: DampingMode::None,
            fixed_n_s_per_m: 0.1,
            margin_fraction: 0.1,
            max_n_s_per_m: 5.0,
            operator_lower_bound_n_s_per_m: 0.0,
            fd_position_m: 1e-6,
            fd_velocity_m_per_s: 1e-4,
        }
    }
}

/// The virtual coupling (section 4.2.2): a spring K_vc = 2 delta / T with zero damping between
/// the device and the environment's input, delta = b_m + the counted operator damping.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CouplingParams {
    /// Whether the coupling is in the loop. Our default false: with delta = 0.01 N s/m,
    /// K_vc = 20 N/m would hide most of the surface (see docs/model.md).
    pub enabled: bool,
    /// Iterations of the bounded proxy solve per sample. Our default 40.
    pub max_iterations: u32,
}

impl Default for CouplingParams {
    fn default() -> Self {
        Self {
            enabled: false,
            max_iterations: 40,
        }
    }
}

/// Velocity estimation from the encoder (`control::velocity`): the loop's method, and the
/// high-gain observer's parameters (also used by `collect` and `velocity` for the observed
/// velocity, whatever the loop's method).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VelocityParams {
    /// backward-difference | high-gain-observer. Our default backward-difference (the classic
    /// haptic estimate, and the one Miller's wall analysis assumes).
    pub method: VelocityMethod,
    /// High-gain observer gain eps [s] (poles: roots of eps^2 s^2 + alpha1 eps s + alpha2).
    /// Paper gives none ("a high-gain observer", section 5). Our default 1.5 ms for the 1 kHz
    /// loop and the 10 um encoder: quantisation noise against lag (docs/model.md).
    ///
    /// Why 1.5 ms at T = 1 ms with a 10 um encoder: the quantisation error (variance
    /// q^2 / 12, white up to pi / T) reaches the velocity estimate with a variance of about
    /// q^2 T / (48 eps^3) (integral of `w^2 / (1 + eps^2 w^2)^2`), 0.8 mm/s RMS at
    /// eps = 1.5 ms against q / (T sqrt 6) = 4 mm/s for the backward difference, while the
    /// lag error 2 eps a is 3 mm/s at the 1 m/s^2 accelerations of the snap-in and pull-off.
    /// On the default run (10 GPa) the RMS error against the true velocity is smallest at
    /// 1.5 ms (0.75 mm/s; 0.95 at 1 ms, 0.80 at 2 ms, 1.09 at 3 ms); on the 1 GPa run, whose
    /// transitions are sharper, at 1 ms (1.09 mm/s; 1.30 at 1.5 ms). The discrete poles
    /// e^{-T/eps} = 0.51 are well inside the unit circle, and the bandwidth 1/eps is a fifth
    /// of the Nyquist frequency pi / T.
    pub observer_epsilon_s: f64,
    /// High-gain observer alpha1 [-]. Our default 2 (Khalil's usual gains; with alpha2 = 1 a
    /// double pole at -1/eps, -667 rad/s or 106 Hz at the default eps).
    pub observer_alpha1: f64,
    /// High-gain observer alpha2 [-]. Our default 1.
    pub observer_alpha2: f64,
}

impl Default for VelocityParams {
    fn default() -> Self {
        Self {
            method: VelocityMethod::BackwardDifference,
            observer_epsilon_s: 1.5e-3,
            observer_alpha1: 2.0,
            observer_alpha2: 1.0,
        }
    }
}

/// Recording training data for the neural surrogate (`nanotele collect`, paper section
/// 4.2.1): the samples, the design of experiments over target depth and operator speed, and
/// the split of whole runs into training, validation and test sets (docs/model.md, "Learning
/// the environment").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CollectParams {
    /// Young's moduli of the samples recorded, one material each [Pa]; each gets the same
    /// design of runs. Paper, section 5: E = 10 GPa and 1 GPa (read as GPa, notes).
    pub youngs_moduli_pa: Vec<f64>,
    /// Smallest target penetration depth of the design [m]. Our default 1 nm: past the
    /// 0.66 nm at which the 10 GPa contact turns repulsive, so every run indents.
    pub depth_min_m: f64,
    /// Largest target penetration depth of the design [m]. Our default 3.5 nm: beyond the
    /// paper's 2.7 nm and past the 3.06 nm at which the 1 GPa contact turns repulsive.
    pub depth_max_m: f64,
    /// Smallest factor on the task's approach, indent and retract speeds [-]. Our default 0.5.
    pub speed_factor_min: f64,
    /// Largest factor on the task's speeds [-]. Our default 2 (12.5 to 50 mm/s approach).
    pub speed_factor_max: f64,
    /// Each run lasts duration_factor * task.duration_s / speed factor before it is cut
    /// [-]. Our default 1.5, enough for the slowest, deepest run to return to the start.
    pub duration_factor: f64,
    /// Recording kept after the operator is back at the start (task phase hold) [s]. Our
    /// default 0.1 s.
    pub hold_s: f64,
    /// Fraction of the runs of each material held out for validation (early stopping) [-].
    /// Our default 0.15 (MATLAB's dividerand default).
    pub validation_fraction: f64,
    /// Fraction of the runs of each material held out for the test [-]. Our default 0.15
    /// (MATLAB's dividerand default).
    pub test_fraction: f64,
}

impl Default for CollectParams {
    fn default() -> Self {
        Self {
            youngs_moduli_pa: vec![1e10, 1e9],
            depth_min_m: 1e-9,
            depth_max_m: 3.5e-9,
            speed_factor_min: 0.5,
            speed_factor_max: 2.0,
            duration_factor: 1.5,
            hold_s: 0.1,
            validation_fraction: 0.15,
            test_fraction: 0.15,
        }
    }
}

/// The documented stability criterion of a run (see docs/model.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StabilityParams {
    /// Largest net energy the environment may put out [J]. Our default 0.05 J, about ten
    /// times the work the operator does on the sample in the default task.
    pub energy_bound_j: f64,
    /// RMS of the device velocity about its 20 ms moving average, in the last 100 ms window
    /// of the run, above which an oscillation that has not decayed to half its early size
    /// counts as sustained [m/s]. Our default 2 mm/s.
    pub oscillation_threshold_m_per_s: f64,
}

impl Default for StabilityParams {
    fn default() -> Self {
        Self {
            energy_bound_j: 0.05,
            oscillation_threshold_m_per_s: 2e-3,
        }
    }
}

/// The real-time engine (`nanotele serve`, `docs/protocol.md`): its socket, session length,
/// timing and the safety layer between the loop and the device.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeParams {
    /// UDP address the engine binds [host:port]. Our default 127.0.0.1:47000: loopback only,
    /// any other interface must be named explicitly (`--listen`).
    pub listen: String,
    /// Session length, counted from the driver's first packet [s]; the force then ramps to
    /// zero over the watchdog's periods. Our default 60 s. Allowed (0, 3600] and at most
    /// 1e7 periods.
    pub duration_s: f64,
    /// Largest force magnitude commanded to the device [N]: the device's maximum continuous
    /// force. Our default 12 N, the continuous force of a Force Dimension omega.3 (the
    /// omega.x class of the encoder default); the default task needs at most 2.13 N.
    pub max_force_n: f64,
    /// Largest change of the commanded force from one period to the next [N]. Our default
    /// 0.5 N: above the largest step of the default task at 1 and 10 kHz (0.33 N, at the
    /// snap-in and the pull-off), so only a fault or a glitch meets it.
    pub max_force_step_n: f64,
    /// Ramp-in time [s]: the loop's force is scaled by min(1, (k + 1) T / ramp) from the
    /// session start (0: no ramp). Our default 0.2 s, over before the default task's snap-in
    /// (0.64 s).
    pub ramp_in_s: f64,
    /// Watchdog N [periods]: after a period without a new packet the force ramps linearly
    /// from its last value to zero over N periods; the N-th silent period marks the session
    /// faulted and ends it. The same ramp ends a session (duration, Ctrl-C, environment
    /// failure). At least max_force_n / max_force_step_n, so the ramp obeys the step limit.
    /// Our default 50 (50 ms at 1 kHz).
    pub watchdog_periods: u32,
    /// How long the engine waits for the driver's first packet [s]. Our default 30 s.
    pub connect_timeout_s: f64,
    /// Phase of the engine's deadlines: period k ends at the first packet's arrival plus
    /// (k + offset) T [periods]. Our default 0.5: a driver ticking at the same rate lands its
    /// packets half a period before each deadline, the largest margin for jitter both ways.
    pub deadline_offset_periods: f64,
    /// Busy-wait before each deadline [s]: the engine sleeps (waking for packets) until this
    /// long before the deadline, then polls the socket. Our default 30 us, above the sleep
    /// overshoot measured on the 2-core CI machine with 1 ns timer slack (docs/protocol.md).
    pub spin_s: f64,
}

impl Default for RealtimeParams {
    fn default() -> Self {
        Self {
            listen: "127.0.0.1:47000".into(),
            duration_s: 60.0,
            max_force_n: 12.0,
            max_force_step_n: 0.5,
            ramp_in_s: 0.2,
            watchdog_periods: 50,
            connect_timeout_s: 30.0,
            deadline_offset_periods: 0.5,
            spin_s: 30e-6,
        }
    }
}

impl RealtimeParams {
    /// Periods of the ramp-in at sample period `t` [s].
    pub fn ramp_in_periods(&self, t: f64) -> u64 {
        (self.ramp_in_s / t - 1e-9).ceil().max(0.0) as u64
    }

    /// Periods of the session at sample period `t` [s].
    pub fn duration_periods(&self, t: f64) -> u64 {
        (self.duration_s / t).round().max(1.0) as u64
    }

    /// Smallest watchdog that lets the force ramp from the cap to zero within the step limit.
    pub fn min_watchdog_periods(&self) -> u32 {
        let r = (self.max_force_n / self.max_force_step_n * (1.0 - 1e-12)).ceil();
        if r.is_finite() {
            r.clamp(1.0, 4e9) as u32
        } else {
            u32::MAX
        }
    }
}

/// A whole scenario: one section per block.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// AFM cantilever (eq. 1).
    pub cantilever: CantileverParams,
    /// Tip-sample force (eq. 2).
    pub tip_sample: TipSampleParams,
    /// Piezo stage (eq. 3).
    pub stage: StageParams,
    /// Slave P controller (eq. 4).
    pub slave_controller: SlaveControllerParams,
    /// Scaling factors (eq. 4, 8).
    pub scaling: ScalingParams,
    /// Force modification (eq. 6, 7).
    pub force_modification: ForceModificationParams,
    /// Haptic device (eq. 5).
    pub device: DeviceParams,
    /// Human operator model.
    pub operator: OperatorParams,
    /// Indentation task.
    pub task: TaskParams,
    /// Sampling and integration.
    pub sampling: SamplingParams,
    /// Environment selection.
    pub environment: EnvironmentParams,
    /// Linear wall parameters.
    pub wall: WallParams,
    /// Tabulated curve parameters.
    pub curve: CurveParams,
    /// Velocity estimation.
    pub velocity: VelocityParams,
    /// Local controller (injected damping).
    pub damping: DampingParams,
    /// Virtual coupling.
    pub coupling: CouplingParams,
    /// Stability criterion.
    pub stability: StabilityParams,
    /// Recording of training data (`nanotele collect`).
    pub collect: CollectParams,
    /// Real-time engine and its safety layer.
    pub realtime: RealtimeParams,
}

/// A range check for one parameter.
enum Range {
    Positive,
    NonNegative,
    Between(f64, f64),
    Any,
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Range::Positive => write!(f, "a finite number > 0"),
            Range::NonNegative => write!(f, "a finite number >= 0"),
            Range::Between(a, b) => write!(f, "a finite number in [{a}, {b}]"),
            Range::Any => write!(f, "a finite number"),
        }
    }
}

impl Range {
    fn holds(&self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Range::Positive => v > 0.0,
                Range::NonNegative => v >= 0.0,
                Range::Between(a, b) => v >= *a && v <= *b,
                Range::Any => true,
            }
    }
}

fn check(key: &str, value: f64, range: Range) -> Result<(), ScenarioError> {
    if range.holds(value) {
        Ok(())
    } else {
        Err(ScenarioError::OutOfRange {
            key: key.to_string(),
            value: format!("{value}"),
            allowed: range.to_string(),
        })
    }
}

impl Scenario {
    /// Parse a scenario from TOML text (missing keys take their defaults) and validate it.
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            ScenarioError::Parse(one_line_toml_error(text, &e, "scenario"))
        })?;
        Self::from_table(table)
    }

    /// Read a scenario file (TOML) and validate it.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            ScenarioError::Parse(one_line_toml_error(&text, &e, &path.display().to_string()))
        })?;
        Self::from_table(table)
    }

    /// Load an optional file, apply `section.key=value` overrides, and validate.
    pub fn load(path: Option<&Path>, overrides: &[String]) -> Result<Self, ScenarioError> {
        let mut table = match path {
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|source| ScenarioError::Io {
                    path: p.display().to_string(),
                    source,
                })?;
                text.parse::<toml::Table>().map_err(|e| {
                    ScenarioError::Parse(one_line_toml_error(&text, &e, &p.display().to_string()))
                })?
            }
            None => toml::Table::new(),
        };
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        Self::from_table(table)
    }

    /// This scenario with `section.key=value` overrides applied, validated.
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Self, ScenarioError> {
        let mut table = toml::Table::try_from(self)
            .map_err(|e| ScenarioError::Parse(format!("internal: {e}")))?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        Self::from_table(table)
    }

    fn from_table(table: toml::Table) -> Result<Self, ScenarioError> {
        let scenario: Scenario = serde_path_to_error::deserialize(toml::Value::Table(table))
            .map_err(|e| {
                let path = e.path().to_string();
                let inner = e.into_inner().message().to_string();
                let inner = inner.lines().next().unwrap_or("").trim().to_string();
                ScenarioError::Parse(format!("scenario key {path}: {inner}"))
            })?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Check every parameter against its allowed range.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        use Range::*;
        let c = &self.cantilever;
        check("cantilever.mass_kg", c.mass_kg, Positive)?;
        check(
            "cantilever.stiffness_n_per_m",
            c.stiffness_n_per_m,
            Positive,
        )?;
        check(
            "cantilever.damping_n_s_per_m",
            c.damping_n_s_per_m,
            NonNegative,
        )?;
        let t = &self.tip_sample;
        check("tip_sample.hamaker_j", t.hamaker_j, NonNegative)?;
        check("tip_sample.tip_radius_m", t.tip_radius_m, Positive)?;
        check(
            "tip_sample.intermolecular_distance_m",
            t.intermolecular_distance_m,
            Positive,
        )?;
        check(
            "tip_sample.youngs_modulus_pa",
            t.youngs_modulus_pa,
            Positive,
        )?;
        check(
            "tip_sample.poisson_ratio",
            t.poisson_ratio,
            Between(-1.0, 0.4999),
        )?;
        check(
            "tip_sample.initial_gap_m",
            t.initial_gap_m,
            Between(t.intermolecular_distance_m, 1e-6),
        )?;
        check(
            "tip_sample.surface_energy_j_per_m2",
            t.surface_energy_j_per_m2,
            Between(0.0, 1.0),
        )?;
        if t.surface_energy_j_per_m2 > 0.0 {
            check(
                "tip_sample.meniscus_rupture_m",
                t.meniscus_rupture_m,
                Between(t.intermolecular_distance_m * (1.0 + 1e-9), 1e-6),
            )?;
        }
        let s = &self.stage;
        check("stage.resonance_hz", s.resonance_hz, Positive)?;
        check("stage.quality_factor", s.quality_factor, Positive)?;
        check("stage.stiffness_n_per_m", s.stiffness_n_per_m, NonNegative)?;
        check(
            "slave_controller.gain_n_per_m",
            self.slave_controller.gain_n_per_m,
            NonNegative,
        )?;
        check("scaling.position", self.scaling.position, Positive)?;
        check("scaling.force", self.scaling.force, NonNegative)?;
        let m = &self.force_modification;
        check(
            "force_modification.reference_penetration_m",
            m.reference_penetration_m,
            Positive,
        )?;
        check(
            "force_modification.k_min_n_per_m",
            m.k_min_n_per_m,
            Positive,
        )?;
        check(
            "force_modification.k_max_n_per_m",
            m.k_max_n_per_m,
            Between(m.k_min_n_per_m, f64::MAX),
        )?;
        check(
            "force_modification.k_e_min_n_per_m",
            m.k_e_min_n_per_m,
            NonNegative,
        )?;
        check(
            "force_modification.k_e_max_n_per_m",
            m.k_e_max_n_per_m,
            Between(m.k_e_min_n_per_m * (1.0 + 1e-12) + 1e-300, f64::MAX),
        )?;
        let d = &self.device;
        check("device.mass_kg", d.mass_kg, Positive)?;
        check("device.damping_n_s_per_m", d.damping_n_s_per_m, NonNegative)?;
        check(
            "device.encoder_step_m",
            d.encoder_step_m,
            Between(0.0, 1e-2),
        )?;
        check(
            "device.initial_position_m",
            d.initial_position_m,
            Between(-1.0, 1.0),
        )?;
        let o = &self.operator;
        check("operator.mass_kg", o.mass_kg, NonNegative)?;
        check(
            "operator.damping_n_s_per_m",
            o.damping_n_s_per_m,
            NonNegative,
        )?;
        check(
            "operator.stiffness_n_per_m",
            o.stiffness_n_per_m,
            NonNegative,
        )?;
        let k = &self.task;
        check("task.target_depth_m", k.target_depth_m, Between(0.0, 1.0))?;
        check(
            "task.approach_speed_m_per_s",
            k.approach_speed_m_per_s,
            Between(1e-6, 10.0),
        )?;
        check(
            "task.indent_speed_m_per_s",
            k.indent_speed_m_per_s,
            Between(1e-6, 10.0),
        )?;
        check("task.dwell_s", k.dwell_s, NonNegative)?;
        check(
            "task.retract_speed_m_per_s",
            k.retract_speed_m_per_s,
            Between(1e-6, 10.0),
        )?;
        check(
            "task.retract_overshoot_m",
            k.retract_overshoot_m,
            Between(0.0, 1.0),
        )?;
        check("task.duration_s", k.duration_s, Between(1e-3, 3600.0))?;
        let p = &self.sampling;
        check("sampling.rate_hz", p.rate_hz, Between(10.0, 10_000.0))?;
        check(
            "sampling.max_substep_s",
            p.max_substep_s,
            Between(1e-10, 1.0 / p.rate_hz),
        )?;
        check(
            "sampling.coarse_substep_s",
            p.coarse_substep_s,
            Between(p.max_substep_s, 1.0 / p.rate_hz),
        )?;
        check(
            "sampling.stiffness_tolerance_n_per_m",
            p.stiffness_tolerance_n_per_m,
            NonNegative,
        )?;
        check(
            "sampling.stiffness_grid_n_per_m",
            p.stiffness_grid_n_per_m,
            Between(1e-3, 1e3),
        )?;
        check("sampling.fine_zone_m", p.fine_zone_m, NonNegative)?;
        check("sampling.far_field_m", p.far_field_m, NonNegative)?;
        check("operator.push_n", o.push_n, Between(-100.0, 100.0))?;
        let w = &self.wall;
        check("wall.stiffness_n_per_m", w.stiffness_n_per_m, NonNegative)?;
        check("wall.damping_n_s_per_m", w.damping_n_s_per_m, Any)?;
        check("wall.position_m", w.position_m, Between(-1.0, 1.0))?;
        if self.environment.kind == EnvironmentKind::Curve && self.curve.file.is_empty() {
            return Err(ScenarioError::OutOfRange {
                key: "curve.file".into(),
                value: "\"\"".into(),
                allowed: "the path of a CSV file when environment.kind = \"curve\"".into(),
            });
        }
        let d = &self.damping;
        check("damping.fixed_n_s_per_m", d.fixed_n_s_per_m, NonNegative)?;
        check(
            "damping.margin_fraction",
            d.margin_fraction,
            Between(0.0, 10.0),
        )?;
        check("damping.max_n_s_per_m", d.max_n_s_per_m, NonNegative)?;
        check(
            "damping.fd_position_m",
            d.fd_position_m,
            Between(1e-12, 1e-2),
        )?;
        check(
            "damping.fd_velocity_m_per_s",
            d.fd_velocity_m_per_s,
            Between(1e-9, 1.0),
        )?;
        check(
            "damping.operator_lower_bound_n_s_per_m",
            d.operator_lower_bound_n_s_per_m,
            Between(0.0, o.damping_n_s_per_m),
        )?;
        if self.coupling.max_iterations == 0 || self.coupling.max_iterations > 1000 {
            return Err(ScenarioError::OutOfRange {
                key: "coupling.max_iterations".into(),
                value: self.coupling.max_iterations.to_string(),
                allowed: "an integer in [1, 1000]".into(),
            });
        }
        let v = &self.velocity;
        check(
            "velocity.observer_epsilon_s",
            v.observer_epsilon_s,
            Between(1e-6, 10.0),
        )?;
        check("velocity.observer_alpha1", v.observer_alpha1, Positive)?;
        check("velocity.observer_alpha2", v.observer_alpha2, Positive)?;
        let cl = &self.collect;
        if cl.youngs_moduli_pa.is_empty() {
            return Err(ScenarioError::OutOfRange {
                key: "collect.youngs_moduli_pa".into(),
                value: "[]".into(),
                allowed: "a list of at least one Young's modulus [Pa]".into(),
            });
        }
        for e in &cl.youngs_moduli_pa {
            check("collect.youngs_moduli_pa", *e, Positive)?;
        }
        check("collect.depth_min_m", cl.depth_min_m, Between(0.0, 1e-6))?;
        check(
            "collect.depth_max_m",
            cl.depth_max_m,
            Between(cl.depth_min_m, 1e-6),
        )?;
        check(
            "collect.speed_factor_min",
            cl.speed_factor_min,
            Between(1e-3, 1e3),
        )?;
        check(
            "collect.speed_factor_max",
            cl.speed_factor_max,
            Between(cl.speed_factor_min, 1e3),
        )?;
        check(
            "collect.duration_factor",
            cl.duration_factor,
            Between(0.01, 100.0),
        )?;
        check("collect.hold_s", cl.hold_s, Between(0.0, 100.0))?;
        check(
            "collect.validation_fraction",
            cl.validation_fraction,
            Between(0.0, 0.45),
        )?;
        check(
            "collect.test_fraction",
            cl.test_fraction,
            Between(0.0, 0.45),
        )?;
        let st = &self.stability;
        check("stability.energy_bound_j", st.energy_bound_j, Positive)?;
        check(
            "stability.oscillation_threshold_m_per_s",
            st.oscillation_threshold_m_per_s,
            Positive,
        )?;
        self.validate_realtime()
    }

    fn validate_realtime(&self) -> Result<(), ScenarioError> {
        use Range::*;
        let r = &self.realtime;
        if r.listen.parse::<std::net::SocketAddr>().is_err() {
            return Err(ScenarioError::OutOfRange {
                key: "realtime.listen".into(),
                value: format!("{:?}", r.listen),
                allowed: "an IP address and port, e.g. 127.0.0.1:47000".into(),
            });
        }
        let rate = self.sampling.rate_hz;
        check(
            "realtime.duration_s",
            r.duration_s,
            Between(1.0 / rate, 3600f64.min(1e7 / rate)),
        )?;
        check("realtime.max_force_n", r.max_force_n, Between(1e-9, 1e4))?;
        check(
            "realtime.max_force_step_n",
            r.max_force_step_n,
            Between(1e-12, 1e4),
        )?;
        check("realtime.ramp_in_s", r.ramp_in_s, Between(0.0, 3600.0))?;
        let min_n = r.min_watchdog_periods();
        if r.watchdog_periods < min_n || r.watchdog_periods > 1_000_000 {
            return Err(ScenarioError::OutOfRange {
                key: "realtime.watchdog_periods".into(),
                value: r.watchdog_periods.to_string(),
                allowed: format!(
                    "an integer in [{min_n}, 1000000] (at least realtime.max_force_n / realtime.max_force_step_n, so the force can ramp to zero within it)"
                ),
            });
        }
        check(
            "realtime.connect_timeout_s",
            r.connect_timeout_s,
            Between(1e-3, 86400.0),
        )?;
        check(
            "realtime.deadline_offset_periods",
            r.deadline_offset_periods,
            Between(0.0, 0.999),
        )?;
        check("realtime.spin_s", r.spin_s, Between(0.0, 1.0 / rate))?;
        Ok(())
    }

    /// Sample period T [s].
    pub fn period_s(&self) -> f64 {
        1.0 / self.sampling.rate_hz
    }

    /// The scenario as TOML text (every parameter, resolved).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

/// Render a TOML parse error on one line: what, where.
fn one_line_toml_error(text: &str, e: &toml::de::Error, origin: &str) -> String {
    let msg = e.message().lines().next().unwrap_or("").trim();
    match e.span() {
        Some(span) => {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            format!("{origin}: line {line}: {msg}")
        }
        None => format!("{origin}: {msg}"),
    }
}

/// Apply one `section.key=value` override to the TOML table, checking that the key names a
/// parameter. The value is parsed as a TOML value (a bare word is taken as a string).
fn apply_override(table: &mut toml::Table, o: &str) -> Result<(), ScenarioError> {
    let Some((key, raw)) = o.split_once('=') else {
        return Err(ScenarioError::Override(format!(
            "--set {o}: expected section.key=value"
        )));
    };
    let key = key.trim();
    let raw = raw.trim();
    let Some((section, name)) = key.split_once('.') else {
        return Err(ScenarioError::Override(format!(
            "--set {o}: expected section.key=value, with a section such as cantilever or task"
        )));
    };
    let defaults = toml::Table::try_from(Scenario::default())
        .map_err(|e| ScenarioError::Override(format!("internal: {e}")))?;
    let Some(toml::Value::Table(sec)) = defaults.get(section) else {
        let sections: Vec<&str> = defaults.keys().map(String::as_str).collect();
        return Err(ScenarioError::Override(format!(
            "--set {key}: no section `{section}`; allowed sections: {}",
            sections.join(", ")
        )));
    };
    if !sec.contains_key(name) {
        let keys: Vec<&str> = sec.keys().map(String::as_str).collect();
        return Err(ScenarioError::Override(format!(
            "--set {key}: `{section}` has no parameter `{name}`; allowed: {}",
            keys.join(", ")
        )));
    }
    let value = parse_value(raw)
        .ok_or_else(|| ScenarioError::Override(format!("--set {key}={raw}: not a valid value")))?;
    let entry = table
        .entry(section.to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    match entry {
        toml::Value::Table(t) => {
            t.insert(name.to_string(), value);
            Ok(())
        }
        _ => Err(ScenarioError::Override(format!(
            "--set {key}: `{section}` in the scenario file is not a section"
        ))),
    }
}

fn parse_value(raw: &str) -> Option<toml::Value> {
    if raw.is_empty() {
        return None;
    }
    let doc = format!("v = {raw}");
    if let Ok(t) = doc.parse::<toml::Table>() {
        return t.get("v").cloned();
    }
    // Bare words (for enums such as `tip-force`), and numbers written like 1e9 that TOML
    // rejects (TOML requires a fractional part or exponent on floats: 1e9 is fine, but
    // `inf`/`nan` literals are read as floats and rejected by validation later).
    if raw
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Some(toml::Value::String(raw.to_string()));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_round_trip() {
        let s = Scenario::default();
        s.validate().unwrap();
        let text = s.to_toml_string();
        let back = Scenario::from_toml_str(&text).unwrap();
        assert_eq!(s, back);
    }

    #[test]
    fn cantilever_quality_factor_reading() {
        let c = CantileverParams::default();
        let w = (c.stiffness_n_per_m / c.mass_kg).sqrt();
        let q = c.mass_kg * w / c.damping_n_s_per_m;
        assert!((q - 673.0).abs() < 2.0, "Q = {q}");
        assert!((w / (2.0 * std::f64::consts::PI) - 150e3).abs() < 1e3);
    }

    #[test]
    fn unknown_key_is_named() {
        let e = Scenario::from_toml_str("[cantilever]\nmass = 1.0\n").unwrap_err();
        let m = e.to_string();
        assert!(m.contains("cantilever.mass"), "{m}");
        assert!(!m.contains('\n'));
    }

    #[test]
    fn wrong_type_is_named() {
        let e = Scenario::from_toml_str("[cantilever]\nmass_kg = \"heavy\"\n").unwrap_err();
        assert!(e.to_string().contains("cantilever.mass_kg"), "{e}");
    }

    #[test]
    fn out_of_range_names_key_value_range() {
        let e = Scenario::load(None, &["cantilever.mass_kg=-1".into()]).unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("cantilever.mass_kg") && m.contains("-1") && m.contains("> 0"),
            "{m}"
        );
        let e = Scenario::load(None, &["sampling.rate_hz=20000".into()]).unwrap_err();
        assert!(e.to_string().contains("sampling.rate_hz"));
        let e = Scenario::load(None, &["device.mass_kg=nan".into()]).unwrap_err();
        assert!(e.to_string().contains("device.mass_kg"), "{e}");
        let e = Scenario::load(None, &["device.mass_kg=inf".into()]).unwrap_err();
        assert!(e.to_string().contains("device.mass_kg"), "{e}");
    }

    #[test]
    fn override_unknown_parameter() {
        let e = Scenario::load(None, &["cantilever.colour=3".into()]).unwrap_err();
        assert!(e.to_string().contains("no parameter `colour`"), "{e}");
        let e = Scenario::load(None, &["nosuch.key=3".into()]).unwrap_err();
        assert!(e.to_string().contains("no section `nosuch`"), "{e}");
        let e = Scenario::load(None, &["mass=3".into()]).unwrap_err();
        assert!(e.to_string().contains("section.key=value"), "{e}");
    }

    #[test]
    fn override_applies() {
        let s = Scenario::load(
            None,
            &[
                "tip_sample.youngs_modulus_pa=1e9".into(),
                "stage.load=cantilever-reaction".into(),
                "force_modification.comfort_map=false".into(),
            ],
        )
        .unwrap();
        assert_eq!(s.tip_sample.youngs_modulus_pa, 1e9);
        assert_eq!(s.stage.load, StageLoad::CantileverReaction);
        assert!(!s.force_modification.comfort_map);
        // Integers are accepted where floats are expected.
        let s = Scenario::load(None, &["sampling.rate_hz=2000".into()]).unwrap();
        assert_eq!(s.sampling.rate_hz, 2000.0);
    }

    #[test]
    fn realtime_section_is_checked() {
        let s = Scenario::default();
        assert_eq!(s.realtime.min_watchdog_periods(), 24);
        assert_eq!(s.realtime.ramp_in_periods(1e-3), 200);
        assert_eq!(s.realtime.duration_periods(1e-4), 600_000);
        let cases: &[(&str, &str)] = &[
            ("realtime.listen=\"localhost\"", "realtime.listen"),
            ("realtime.max_force_n=0", "realtime.max_force_n"),
            ("realtime.max_force_step_n=-1", "realtime.max_force_step_n"),
            ("realtime.watchdog_periods=10", "[24, 1000000]"),
            ("realtime.duration_s=nan", "realtime.duration_s"),
            ("realtime.duration_s=5000", "realtime.duration_s"),
            (
                "realtime.deadline_offset_periods=1",
                "realtime.deadline_offset_periods",
            ),
            ("realtime.spin_s=0.01", "realtime.spin_s"),
            ("realtime.colour=1", "no parameter `colour`"),
        ];
        for (o, needle) in cases {
            let e = Scenario::load(None, &[o.to_string()])
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle) && !e.contains('\n'), "{o}: {e}");
        }
        let s = Scenario::load(
            None,
            &[
                "realtime.listen=\"0.0.0.0:9\"".into(),
                "realtime.watchdog_periods=24".into(),
            ],
        )
        .unwrap();
        assert_eq!(s.realtime.listen, "0.0.0.0:9");
    }

    #[test]
    fn malformed_toml_is_one_line() {
        let e = Scenario::from_toml_str("[cantilever\nmass_kg = 1").unwrap_err();
        let m = e.to_string();
        assert!(!m.contains('\n') && m.contains("line 1"), "{m}");
    }
}
