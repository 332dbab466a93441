//! Typed, validated scenario parameters: one section per block of the paper's diagram (Fig. 7).
//!
//! Every field is in SI units, named with its unit, and documented with its source: the paper's
//! section 5 list (read through `shared/docs/reading-notes.md`), or "our default" with a reason.
//! Scenario files are TOML; unknown keys, wrong types and out-of-range values are errors that
//! name the key, the value and what is allowed.
//!
//! Each section is written once, with `section!`: every field with its doc, its default and
//! the values it allows, one beside the other. This is the bottom layer: it imports nothing
//! from the rest of the crate, and the parameter types of its fields (such as [`DampingMode`]
//! and [`VelocityMethod`]) are defined here and re-exported where they are used.

use Range::{Any, AtLeast, Between, NonNegative, Positive};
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
    /// The scenario could not be written as TOML.
    #[error("cannot write the scenario as TOML: {0}")]
    Write(#[from] toml::ser::Error),
}

/// One scenario section from one list: each field with its doc (unit and source), its default
/// and, optionally, the values it allows.
///
/// ```text
/// section! {
///     /// Section doc.
///     #[derive(Copy)]
///     pub struct NameParams |this, scenario| {
///         /// Field doc [unit]. Source: default.
///         pub field_si: f64 = 1.0, allowed Positive;
///         pub other_si: f64 = 2.0, allowed Between(this.field_si, 10.0);
///         pub flag: bool = true;
///     }
/// }
/// ```
///
/// It writes the struct (`Debug, Clone, PartialEq`, serde with every key optional and unknown
/// keys rejected), its `Default` from the listed defaults, and `check`, which tests the fields
/// that name a rule in their order and names a failing one `section.field` from the field
/// itself. A rule is an expression (a `Rule` for the field's type); rules that depend on other
/// values name the section and the whole scenario between bars after the struct name, like a
/// closure's parameters. Fields without a rule (switches and choices) are checked by their type.
macro_rules! section {
    (
        $(#[$meta:meta])*
        pub struct $name:ident $(| $this:tt, $scenario:tt |)? {
            $(
                $(#[$field_meta:meta])*
                pub $field:ident: $ty:ty = $default:expr $(, allowed $rule:expr)?;
            )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            $(
                $(#[$field_meta])*
                pub $field: $ty,
            )*
        }

        impl Default for $name {
            fn default() -> Self {
                Self {
                    $($field: $default,)*
                }
            }
        }

        impl $name {
            /// Check every field that has a rule, naming it `{section}.{field}`.
            fn check(&self, section: &str, scenario: &Scenario) -> Result<(), ScenarioError> {
                $(
                    let $this: &Self = self;
                    let $scenario: &Scenario = scenario;
                )?
                let _ = (section, scenario); // for a section without rules
                $($(
                    check_rule(section, stringify!($field), &self.$field, $rule)?;
                )?)*
                Ok(())
            }
        }
    };
}

/// Damping mode of the local controller (`control::damping`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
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

section! {
    /// AFM cantilever, eq. 1: m_c xi'' + b_c xi' + k_c xi = -F_e.
    #[derive(Copy)]
    pub struct CantileverParams {
        /// Effective mass m_c [kg]. Paper, section 5: 4.5e-11.
        pub mass_kg: f64 = 4.5e-11, allowed Positive;
        /// Stiffness k_c [N/m]. Paper, section 5: 40.
        pub stiffness_n_per_m: f64 = 40.0, allowed Positive;
        /// Viscous damping b_c [N s/m]. Paper prints 1.4e3, read as the rate b_c/m_c = 1.4e3 1/s
        /// (reading notes), so b_c = 6.3e-8 N s/m and Q ~ 673 at 150 kHz.
        pub damping_n_s_per_m: f64 = 1.4e3 * 4.5e-11, allowed NonNegative;
    }
}

/// Which tip-sample force law the slave side uses (`physics::tip_sample`, docs/model.md
/// "Contact mechanics").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum ContactModel {
    /// DMT with van der Waals attraction, eq. 2 of the paper (default).
    Dmt,
    /// Hertz: elastic sphere on a half-space, no adhesion.
    Hertz,
    /// Johnson-Kendall-Roberts: adhesion inside the contact, with its hysteresis.
    Jkr,
    /// Maugis-Dugdale: the DMT-JKR transition, lambda = `maugis_lambda_per_tabor` mu.
    MaugisDugdale,
    /// Hertzian contact on a standard linear solid (Lee-Radok / Ting), no adhesion.
    Viscoelastic,
}

impl ContactModel {
    /// Every model, in the order of the figures.
    pub const ALL: [ContactModel; 5] = [
        ContactModel::Dmt,
        ContactModel::Hertz,
        ContactModel::Jkr,
        ContactModel::MaugisDugdale,
        ContactModel::Viscoelastic,
    ];

    /// The model's name as written in a scenario.
    pub fn name(self) -> &'static str {
        match self {
            ContactModel::Dmt => "dmt",
            ContactModel::Hertz => "hertz",
            ContactModel::Jkr => "jkr",
            ContactModel::MaugisDugdale => "maugis-dugdale",
            ContactModel::Viscoelastic => "viscoelastic",
        }
    }
}

section! {
    /// Tip-sample interaction, eq. 2 (DMT with van der Waals attraction) or another contact
    /// law (`model`), and an optional meniscus.
    #[derive(Copy)]
    pub struct TipSampleParams |t, _| {
        /// Force law: dmt | hertz | jkr | maugis-dugdale | viscoelastic. Paper: DMT (eq. 2), the
        /// default.
        pub model: ContactModel = ContactModel::Dmt;
        /// Hamaker constant H [J]. Paper, section 5: 1e-19.
        pub hamaker_j: f64 = 1e-19, allowed NonNegative;
        /// Tip radius R [m]. Paper, section 5: 20 nm.
        pub tip_radius_m: f64 = 20e-9, allowed Positive;
        /// Intermolecular distance a0 [m] (contact begins at h = a0). Paper, section 5: 1 Angstrom.
        pub intermolecular_distance_m: f64 = 0.1e-9, allowed Positive;
        /// Sample Young's modulus E [Pa]. Paper, section 5: 10 GPa (also 1 GPa; notes read GPa).
        pub youngs_modulus_pa: f64 = 10e9, allowed Positive;
        /// Sample Poisson ratio nu [-]. Paper, section 5: 0.2.
        pub poisson_ratio: f64 = 0.2, allowed Between(-1.0, 0.4999);
        /// Tip-sample gap at rest g0 [m] (h = g0 - x_s - xi). Paper, section 5: 10 nm.
        pub initial_gap_m: f64 = 10e-9, allowed Between(t.intermolecular_distance_m, 1e-6);
        /// Solid-liquid surface energy gamma_sl [J/m^2] of the capillary meniscus; the meniscus
        /// force is 4 pi R gamma_sl. Paper gives no value: our default 0 (meniscus off).
        pub surface_energy_j_per_m2: f64 = 0.0, allowed Between(0.0, 1.0);
        /// Separation h [m] at which a formed meniscus breaks on retraction. Our default 2 nm:
        /// a water neck of a few molecular layers (must exceed a0). Checked also while the
        /// meniscus is off.
        pub meniscus_rupture_m: f64 = 2e-9,
            allowed Between(t.intermolecular_distance_m * (1.0 + 1e-9), 1e-6);
        /// Maugis-Dugdale lambda over Tabor's mu [-]: lambda = this * mu, with mu from H, R,
        /// a0, E*. Johnson & Greenwood (1997): 1.16, for a Dugdale stress equal to the
        /// Lennard-Jones maximum stress 1.03 w / z0 (Dugdale range 0.97 a0). Allowed
        /// [0.1, 10]: a Dugdale range from 0.11 to 11 a0.
        pub maugis_lambda_per_tabor: f64 = 1.16, allowed Between(0.1, 10.0);
        /// Viscoelastic sample: instantaneous over relaxed modulus E_0 / E_inf [-] of the
        /// standard linear solid; `youngs_modulus_pa` is the relaxed modulus E_inf. Our
        /// default 2 (a polymer above its glass transition; the paper has no viscous sample).
        pub viscoelastic_modulus_ratio: f64 = 2.0, allowed Between(1.0, 1e3);
        /// Viscoelastic sample: relaxation time tau [s] of the standard linear solid at
        /// constant indentation. Our default 0.1 s, the time the default task takes to
        /// indent (2.5 nm at 15 nm/s), where the rate dependence is largest.
        pub viscoelastic_relaxation_time_s: f64 = 0.1, allowed Between(1e-9, 1e3);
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

section! {
    /// Piezo stage, eq. 3: x_s''/(2 pi f_p)^2 + x_s'/(2 pi f_p Q) + k_p x_s = tau_s - F_e.
    #[derive(Copy)]
    pub struct StageParams {
        /// Resonance frequency f_p [Hz]. Paper, section 5: 450.
        pub resonance_hz: f64 = 450.0, allowed Positive;
        /// Quality factor Q [-]. Paper, section 5: 20.
        pub quality_factor: f64 = 20.0, allowed Positive;
        /// Stiffness k_p [N/m]. Paper, section 5: 1.
        pub stiffness_n_per_m: f64 = 1.0, allowed NonNegative;
        /// Load felt by the stage. Reading notes: -F_e as printed is the default.
        pub load: StageLoad = StageLoad::TipForce;
    }
}

section! {
    /// Slave P controller (eq. 4) and the scaling factors (eq. 4 and 8).
    #[derive(Copy)]
    pub struct SlaveControllerParams {
        /// Proportional gain K [N/m]: tau_s = K (alpha_p x_m - x_s). Paper, section 5: 150.
        pub gain_n_per_m: f64 = 150.0, allowed NonNegative;
    }
}

section! {
    /// Position and force scaling (eq. 4 and 8).
    #[derive(Copy)]
    pub struct ScalingParams {
        /// Position scaling alpha_p [m/m]: slave command = alpha_p x_m. Paper, section 5: 0.6e-6.
        pub position: f64 = 0.6e-6, allowed Positive;
        /// Force scaling alpha_f [N/N]: tau_m = -alpha_f F_ct. Paper, section 5: 6e6.
        pub force: f64 = 6e6, allowed NonNegative;
    }
}

section! {
    /// Force modification, eq. 6 (transparency) and eq. 7 (comfortable stiffness).
    #[derive(Copy)]
    pub struct ForceModificationParams |m, _| {
        /// Apply eq. 6 (remove the cantilever's compliance). Paper: on.
        pub transparency: bool = true;
        /// Apply eq. 7 (map the surface stiffness into the comfortable range). Paper: on.
        pub comfort_map: bool = true;
        /// Penetration depth [m] at which the surface stiffness K_s is taken. Paper, section 5:
        /// 2.5 nm.
        pub reference_penetration_m: f64 = 2.5e-9, allowed Positive;
        /// Lowest comfortable stiffness k_min [N/m]. Paper, section 5: 40.
        pub k_min_n_per_m: f64 = 40.0, allowed Positive;
        /// Highest comfortable stiffness k_max [N/m]. Paper, section 5: 200.
        pub k_max_n_per_m: f64 = 200.0, allowed AtLeast(m.k_min_n_per_m);
        /// Smallest surface stiffness encountered k_e_min [N/m]. Paper, section 5: 2e-3.
        pub k_e_min_n_per_m: f64 = 2e-3, allowed NonNegative;
        /// Largest surface stiffness encountered k_e_max [N/m]. Paper, section 5: 2e3.
        pub k_e_max_n_per_m: f64 = 2e3,
            allowed AtLeast(m.k_e_min_n_per_m * (1.0 + 1e-12) + 1e-300);
    }
}

section! {
    /// Haptic device (master), eq. 5: m_m x_m'' + b_m x_m' = tau_m + F_h, read through an encoder.
    #[derive(Copy)]
    pub struct DeviceParams {
        /// Moving mass m_m [kg]. Paper gives none. Our default 0.075 kg: the apparent tip mass of
        /// a desktop impedance device (Phantom Premium 1.5 specification, < 75 g).
        pub mass_kg: f64 = 0.075, allowed Positive;
        /// Viscous damping b_m [N s/m]. Paper gives none. Our default 0.01 N s/m, within the
        /// 0.002-0.02 N s/m identified for desktop impedance devices (Colgate & Schenkel 1997;
        /// Diolaiti et al. 2006).
        pub damping_n_s_per_m: f64 = 0.01, allowed NonNegative;
        /// Encoder quantisation step [m]; 0 means an ideal sensor. Our default 10 um, the
        /// translational resolution of a Force Dimension omega.x class device (< 0.01 mm).
        pub encoder_step_m: f64 = 10e-6, allowed Between(0.0, 1e-2);
        /// Initial position x_m(0) [m]. Our default 0 (gap g0 at rest).
        pub initial_position_m: f64 = 0.0, allowed Between(-1.0, 1.0);
    }
}

section! {
    /// Passive human operator: the hand (mass m_h) grips the device and is pulled by a
    /// spring-damper (k_h, b_h) toward the intended hand trajectory x_d(t):
    /// F_h = k_h (x_d - x_m) + b_h (v_d - v_m) - m_h x_m''.
    #[derive(Copy)]
    pub struct OperatorParams {
        /// Hand mass m_h moving with the device [kg]. Paper gives none. Our default 0.2 kg: a
        /// hand and forearm segment in a precision grip (Kuchenbecker, Park & Niemeyer 2003
        /// report 0.1-0.5 kg effective masses for wrist and hand grips).
        pub mass_kg: f64 = 0.2, allowed NonNegative;
        /// Grip damping b_h [N s/m]. Our default 5 N s/m, inside the 2-20 N s/m reported for
        /// hand and arm endpoint impedance at low co-contraction (Hogan 1989; Tsuji et al. 1995).
        pub damping_n_s_per_m: f64 = 5.0, allowed NonNegative;
        /// Grip stiffness k_h [N/m]. Our default 200 N/m, at the low end of the 200-800 N/m
        /// reported for relaxed hand and arm endpoint stiffness (Tsuji et al. 1995).
        pub stiffness_n_per_m: f64 = 200.0, allowed NonNegative;
        /// Constant push the hand adds toward the sample [N]. Our default 0; with mass, damping
        /// and stiffness 0 it replaces the operator by a constant force (Miller's wall analysis).
        pub push_n: f64 = 0.0, allowed Between(-100.0, 100.0);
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

section! {
    /// The indentation task performed by the operator (approach, indent, dwell, retract, hold).
    #[derive(Copy)]
    pub struct TaskParams {
        /// indentation | hold. Our default indentation (the paper's task).
        pub kind: TaskKind = TaskKind::Indentation;
        /// Target penetration depth [m]; the operator stops indenting when the displayed depth
        /// a0 - h reaches it (for a wall or a curve: the device position past the surface). Our
        /// default 2.5 nm (the paper's K_s reference; it reports 2.7 nm).
        pub target_depth_m: f64 = 2.5e-9, allowed Between(0.0, 1.0);
        /// Intended hand speed toward the sample before contact [m/s]. Our default 25 mm/s,
        /// which puts the snap-in near 0.6 s as in the paper's Fig. 11-13.
        pub approach_speed_m_per_s: f64 = 0.025, allowed Between(1e-6, 10.0);
        /// Intended hand speed while indenting [m/s]. Our default 25 mm/s (the approach speed).
        pub indent_speed_m_per_s: f64 = 0.025, allowed Between(1e-6, 10.0);
        /// Dwell at the target depth [s]. Our default 0.1 s.
        pub dwell_s: f64 = 0.1, allowed NonNegative;
        /// Intended hand speed on retraction [m/s]. Our default 30 mm/s, which puts the
        /// pull-off near 2.6 s as in the paper's Fig. 13.
        pub retract_speed_m_per_s: f64 = 0.03, allowed Between(1e-6, 10.0);
        /// How far behind the start the intent retracts to [m] (intent stops at
        /// initial_position - retract_overshoot). Our default 0 (back to the start).
        pub retract_overshoot_m: f64 = 0.0, allowed Between(0.0, 1.0);
        /// Total simulated time [s]. Our default 3 s (the paper's plots span about 3 s).
        pub duration_s: f64 = 3.0, allowed Between(1e-3, 3600.0);
    }
}

section! {
    /// The sampled-data loop and the integration of the continuous side.
    #[derive(Copy)]
    pub struct SamplingParams |p, _| {
        /// Sample rate 1/T of the environment and coupling [Hz]. Paper, section 5: 1000 Hz.
        /// Allowed 10 Hz .. 10 kHz.
        pub rate_hz: f64 = 1000.0, allowed Between(10.0, 10_000.0);
        /// Largest fine integration sub-step of the slave side [s], used where the tip force
        /// changes fast (snap-in, bouncing, pull-off). Our default 25 ns, from the measured
        /// convergence study in `docs/model.md`.
        pub max_substep_s: f64 = 25e-9, allowed Between(1e-10, 1.0 / p.rate_hz);
        /// Largest coarse sub-step near or in contact [s], used while the local tip-sample
        /// stiffness stays within `stiffness_tolerance_n_per_m` of the tabulated reference. Our
        /// default 10 us, from the convergence study in `docs/model.md`.
        pub coarse_substep_s: f64 = 10e-6, allowed Between(p.max_substep_s, 1.0 / p.rate_hz);
        /// Largest change of the local tip-sample stiffness dF_e/dh [N/m] over a coarse sub-step
        /// before it is redone with fine sub-steps. Our default 2 N/m (5 % of k_c).
        pub stiffness_tolerance_n_per_m: f64 = 2.0, allowed NonNegative;
        /// Spacing of the reference stiffness table [N/m]: the linear part of each coarse step
        /// includes the nearest tabulated stiffness. Our default 0.5 N/m.
        pub stiffness_grid_n_per_m: f64 = 0.5, allowed Between(1e-3, 1e3);
        /// Out of contact, tip-surface distance h - a0 [m] below which every step is fine: the
        /// approach to the snap-in instability (van der Waals gradient above a third of k_c for
        /// the defaults). Our default 0.3 nm, measured in `docs/model.md`.
        pub fine_zone_m: f64 = 0.3e-9, allowed NonNegative;
        /// Tip-surface distance h - a0 [m] beyond which a whole sample is propagated in one
        /// exponential step (the tip force is nearly constant there). Our default 2 nm (force
        /// gradient 0.2 % of k_c), measured in `docs/model.md`.
        pub far_field_m: f64 = 2e-9, allowed NonNegative;
        /// Long integration step of the slave side near and in contact [s], clamped to the
        /// period: smooth motion takes steps this long (their linear part with the tabulated
        /// local tip-sample stiffness folded in); a step where something happens falls back to
        /// coarse and fine sub-steps; the far field then also folds in the van der Waals
        /// stiffness; with tabulated fine steps (`fine_table_substep_s`) long steps are taken in
        /// contact only. Our default 100 us (`physics::slave::LONG_SUBSTEP_S`, since issue 14b):
        /// a contact sample about 9 times cheaper; with the tabulated fine steps its median RMS
        /// force error over the whole default run is 4.3e-5 of the peak and no sample is beyond
        /// 0.5 % (2e-5 without long steps, 7.3e-5 and 3 samples beyond for the integrator before
        /// issue 14; convergence study in `docs/model.md`). Anything up to `coarse_substep_s`
        /// (e.g. 0) selects coarse sub-steps only and the far field with the force fully
        /// explicit, as when the paper's numbers were checked.
        pub long_substep_s: f64 = 1e-4, allowed Between(0.0, 1.0);
        /// Tabulated fine step of the slave side [s] (issue 14b): where a coarse sub-step is
        /// redone finely, it is redone with steps this long whose linear part contains the
        /// tabulated local tip-sample stiffness (as the coarse steps do), each redone as two
        /// such half steps, and a refused half step with `max_substep_s` steps and the force
        /// fully explicit, when something happens in it
        /// (the contact state, the meniscus or the law's state changes, or the stiffness moves
        /// by more than `stiffness_tolerance_n_per_m`); a coarse step is then also refused
        /// while the stiffness over the tip's ringing moves by more than that. Our default
        /// 250 ns (`physics::slave::FINE_TABLE_SUBSTEP_S`), from the convergence study in
        /// `docs/model.md`; anything up to `max_substep_s` (e.g. 0) selects explicit fine
        /// steps only, the integrator before issue 14b.
        pub fine_table_substep_s: f64 = 250e-9, allowed Between(0.0, p.coarse_substep_s);
    }
}

/// Which environment the device touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum EnvironmentKind {
    /// The augmented AFM environment (eq. 1-8).
    Afm,
    /// A linear virtual wall (section `[wall]`).
    Wall,
    /// A tabulated force-position curve from a CSV file (section `[curve]`).
    Curve,
}

section! {
    /// The environment selection.
    #[derive(Copy)]
    pub struct EnvironmentParams {
        /// Which environment. Default: the AFM chain of the paper.
        pub kind: EnvironmentKind = EnvironmentKind::Afm;
    }
}

section! {
    /// Linear virtual wall: inside (x > x_w) the force on the device is -K (x - x_w) - B v, with
    /// v the loop's velocity estimate (backward difference by default); zero outside.
    #[derive(Copy)]
    pub struct WallParams {
        /// Wall stiffness K [N/m]. Our default 150 N/m, about what the AFM chain renders at the
        /// device in contact with the paper's gains.
        pub stiffness_n_per_m: f64 = 150.0, allowed NonNegative;
        /// Wall damping B [N s/m]; negative values make an active wall. Our default 0.
        pub damping_n_s_per_m: f64 = 0.0, allowed Any;
        /// Wall position x_w [m]. Our default 16.1 mm, where the AFM default task snaps in.
        pub position_m: f64 = 0.0161, allowed Between(-1.0, 1.0);
    }
}

section! {
    /// Tabulated force-position curve: force on the device along +x [N] against device position
    /// [m], linearly interpolated, held constant beyond the ends.
    pub struct CurveParams |_, scenario| {
        /// CSV file with a header row. Required when `environment.kind = "curve"`.
        pub file: String = String::new(), allowed RequiredWhen(
            scenario.environment.kind == EnvironmentKind::Curve,
            "the path of a CSV file when environment.kind = \"curve\"",
        );
        /// Column of device positions [m], strictly increasing.
        pub position_column: String = "position_m".into();
        /// Column of forces on the device [N].
        pub force_column: String = "force_n".into();
    }
}

section! {
    /// Velocity estimation from the encoder (`control::velocity`): the loop's method, and the
    /// high-gain observer's parameters (also used by `collect` and `velocity` for the observed
    /// velocity, whatever the loop's method).
    #[derive(Copy)]
    pub struct VelocityParams {
        /// backward-difference | high-gain-observer. Our default backward-difference (the
        /// classic haptic estimate, and the one Miller's wall analysis assumes).
        pub method: VelocityMethod = VelocityMethod::BackwardDifference;
        /// High-gain observer gain eps [s] (poles: roots of eps^2 s^2 + alpha1 eps s + alpha2).
        /// Paper gives none ("a high-gain observer", section 5). Our default 1.5 ms for the
        /// 1 kHz loop and the 10 um encoder: quantisation noise against lag (docs/model.md).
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
        pub observer_epsilon_s: f64 = 1.5e-3, allowed Between(1e-6, 10.0);
        /// High-gain observer alpha1 [-]. Our default 2 (Khalil's usual gains; with alpha2 = 1
        /// a double pole at -1/eps, -667 rad/s or 106 Hz at the default eps).
        pub observer_alpha1: f64 = 2.0, allowed Positive;
        /// High-gain observer alpha2 [-]. Our default 1.
        pub observer_alpha2: f64 = 1.0, allowed Positive;
    }
}

section! {
    /// The local controller's injected damping (section 4.2.3).
    #[derive(Copy)]
    pub struct DampingParams |_, scenario| {
        /// none | fixed | adaptive. Our default none (the paper's loop without the controller).
        pub mode: DampingMode = DampingMode::None;
        /// Injected damping in `fixed` mode [N s/m]. Our default 0.1 N s/m (above the largest
        /// alpha of the default task, about 0.08 N s/m).
        pub fixed_n_s_per_m: f64 = 0.1, allowed NonNegative;
        /// Margin added to the deficit alpha - delta_available, as a fraction of alpha [-]:
        /// where damping is injected, the total dissipation is (1 + margin) alpha. Our default
        /// 0.1 (the wall tests show a 10 % excess over alpha decays reliably).
        pub margin_fraction: f64 = 0.1, allowed Between(0.0, 10.0);
        /// Largest damping the controller injects [N s/m]. Our default 5 N s/m, the order of the
        /// largest damping desktop devices render stably at 1 kHz.
        pub max_n_s_per_m: f64 = 5.0, allowed NonNegative;
        /// Conservative lower bound of the operator's damping counted as available dissipation
        /// [N s/m], at most `operator.damping_n_s_per_m`. Our default 0: only the device's own
        /// damping b_m is counted.
        pub operator_lower_bound_n_s_per_m: f64 = 0.0,
            allowed Between(0.0, scenario.operator.damping_n_s_per_m);
        /// Half-width of the position difference of Miller's sigma [m]. Our default 1 um (1 % of
        /// the 0.1 mm features the AFM chain has at the device; docs/model.md).
        pub fd_position_m: f64 = 1e-6, allowed Between(1e-12, 1e-2);
        /// Half-width of the velocity difference of Miller's beta [m/s]. Our default 1e-4 m/s,
        /// well below operator speeds. A learned psi is smooth only at the scale of its training
        /// data; the demo uses 5 mm/s there.
        pub fd_velocity_m_per_s: f64 = 1e-4, allowed Between(1e-9, 1.0);
        /// Identify Miller's alpha from the environment's own response at every sample, on
        /// copies of it (the ground truth `alpha_identified` beside the alpha in use; AFM and
        /// wall; `passivity::identify`, docs/model.md). Our default false: it costs
        /// 2 x `identify_samples` environment steps per sample.
        pub identify_alpha: bool = false;
        /// Samples of response recorded per identification [-]. Our default 24: 18 samples
        /// more than the 9 coefficients of the largest model (order 4: the stage and the
        /// cantilever, two modes).
        pub identify_samples: u32 = 24, allowed Integers::new(12, 1000);
        /// Amplitude of the identification's position perturbation at the device [m]. Our
        /// default 1 um (0.6 pm at the tip, 1 % of the 0.1 mm features at the device: linear
        /// there, far above rounding).
        pub identify_amplitude_m: f64 = 1e-6, allowed Between(1e-12, 1e-3);
        /// Identify every this many samples (NaN between) [-]. Our default 1.
        pub identify_every: u32 = 1, allowed Integers::new(1, 1_000_000);
    }
}

section! {
    /// The virtual coupling (section 4.2.2): a spring K_vc = 2 delta / T with zero damping
    /// between the device and the environment's input, delta = b_m + the counted operator
    /// damping.
    #[derive(Copy)]
    pub struct CouplingParams {
        /// Whether the coupling is in the loop. Our default false: with delta = 0.01 N s/m,
        /// K_vc = 20 N/m would hide most of the surface (see docs/model.md).
        pub enabled: bool = false;
        /// Iterations of the bounded proxy solve per sample. Our default 40.
        pub max_iterations: u32 = 40, allowed Integers::new(1, 1000);
    }
}

/// Which stabiliser acts at the device (`control::stabiliser`, docs/model.md "Stabilisers").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StabiliserKind {
    /// The injected damping of `[damping] mode` alone (none, fixed or adaptive): the default,
    /// so `damping.mode` keeps its meaning.
    Damping,
    /// No stabiliser (`damping.mode` ignored).
    None,
    /// Constant damping `damping.fixed_n_s_per_m` (`damping.mode` ignored).
    Fixed,
    /// Miller's adaptive damping, the paper's (`damping.mode` ignored).
    Adaptive,
    /// One-port time-domain passivity: observer and controller at the device-environment port.
    Tdpa,
    /// Two-port time-domain passivity across the channel (energy-reference, Ryu, Artigas and
    /// Preusche 2010); needs the channel.
    #[serde(rename = "tdpa-2port")]
    Tdpa2Port,
    /// Adaptive damping, then the one-port TDPA on what remains.
    #[serde(rename = "adaptive+tdpa")]
    AdaptiveTdpa,
    /// Adaptive damping, then the two-port TDPA; needs the channel.
    #[serde(rename = "adaptive+tdpa-2port")]
    AdaptiveTdpa2Port,
}

impl StabiliserKind {
    /// Every kind, in the order of the study's tables.
    pub const ALL: [StabiliserKind; 8] = [
        StabiliserKind::Damping,
        StabiliserKind::None,
        StabiliserKind::Fixed,
        StabiliserKind::Adaptive,
        StabiliserKind::Tdpa,
        StabiliserKind::Tdpa2Port,
        StabiliserKind::AdaptiveTdpa,
        StabiliserKind::AdaptiveTdpa2Port,
    ];

    /// The name as written in a scenario and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            StabiliserKind::Damping => "damping",
            StabiliserKind::None => "none",
            StabiliserKind::Fixed => "fixed",
            StabiliserKind::Adaptive => "adaptive",
            StabiliserKind::Tdpa => "tdpa",
            StabiliserKind::Tdpa2Port => "tdpa-2port",
            StabiliserKind::AdaptiveTdpa => "adaptive+tdpa",
            StabiliserKind::AdaptiveTdpa2Port => "adaptive+tdpa-2port",
        }
    }

    /// Whether it needs the channel (the two-port observers exchange energies over it).
    pub fn needs_channel(self) -> bool {
        matches!(
            self,
            StabiliserKind::Tdpa2Port | StabiliserKind::AdaptiveTdpa2Port
        )
    }
}

/// A stabiliser kind allowed only with the channel on (`.0`: the channel is on).
struct ChannelFor(bool);

impl Rule<StabiliserKind> for ChannelFor {
    fn violation(&self, v: &StabiliserKind) -> Option<(String, String)> {
        (v.needs_channel() && !self.0).then(|| {
            (
                v.name().to_string(),
                "a stabiliser that needs no channel (damping, none, fixed, adaptive, tdpa, \
                 adaptive+tdpa) while channel.enabled = false; tdpa-2port and \
                 adaptive+tdpa-2port need channel.enabled = true"
                    .to_string(),
            )
        })
    }
}

section! {
    /// The communication channel between the device side and the slave side, both directions
    /// (`channel`, docs/model.md "The channel"): one time-stamped packet per sample each way,
    /// a constant delay with bounded seeded jitter, independent and bursty (Gilbert-Elliott)
    /// seeded loss, out-of-order arrivals dropped, the last packet held.
    #[derive(Copy)]
    pub struct ChannelParams |c, _| {
        /// Whether the channel is in the loop. Our default false: the paper's loop, the slave
        /// side next to the device.
        pub enabled: bool = false;
        /// One-way constant delay [s], each direction. Allowed 0 to 0.5 s (the issue's range;
        /// intercontinental links are below 0.3 s). Our default 0.
        pub delay_s: f64 = 0.0, allowed Between(0.0, 0.5);
        /// Jitter bound [s]: each packet's delay is delay_s + u, u uniform in
        /// [-jitter_s, jitter_s], seeded; at most delay_s (no packet arrives before it is sent).
        /// Our default 0.
        pub jitter_s: f64 = 0.0, allowed Between(0.0, c.delay_s);
        /// Probability that a packet is lost in the good state of the Gilbert-Elliott chain
        /// (independent loss when the chain never enters the bad state) [-]. Our default 0.
        pub loss_probability: f64 = 0.0, allowed Between(0.0, 1.0);
        /// Probability per packet of a good-to-bad transition of the Gilbert-Elliott chain
        /// [-]. Our default 0 (no bursts).
        pub burst_start_probability: f64 = 0.0, allowed Between(0.0, 1.0);
        /// Probability per packet of a bad-to-good transition [-]; the mean burst is 1 / this
        /// many packets. Our default 0.5 (bursts of two packets on average).
        pub burst_end_probability: f64 = 0.5, allowed Between(0.0, 1.0);
        /// Probability that a packet is lost in the bad state [-]. Our default 1 (Gilbert's
        /// original model: the bad state loses every packet).
        pub burst_loss_probability: f64 = 1.0, allowed Between(0.0, 1.0);
        /// Seed of the jitter and loss draws [-]. A sweep point uses its own seed (the
        /// `seed` column of points.csv) in place of this one. Our default 0.
        pub seed: u64 = 0;
        /// Whether a second, undelayed copy of the environment is run on the device's own
        /// position for the force error against the delay-free physics (it doubles the
        /// environment's cost). Our default true.
        pub delay_free_reference: bool = true;
    }
}

section! {
    /// The stabiliser at the device (`control::stabiliser`).
    #[derive(Copy)]
    pub struct StabiliserParams |_, scenario| {
        /// damping | none | fixed | adaptive | tdpa | tdpa-2port | adaptive+tdpa |
        /// adaptive+tdpa-2port. Our default damping: the injected damping `[damping] mode`
        /// chooses, as before this section existed (`--damping M` is `--stabiliser M` for the
        /// three damping modes).
        pub kind: StabiliserKind = StabiliserKind::Damping,
            allowed ChannelFor(scenario.channel.enabled);
        /// Whether the passivity controller's force is bounded by the device's force cap
        /// `realtime.max_force_n` (energy it could not remove stays in the observer). Our
        /// default true.
        pub bound_by_device_cap: bool = true;
        /// Largest damping of the passivity controller, as a multiple of m_m / T (device mass
        /// over the period) [-]: a sampled damper on the device mass with the backward
        /// difference velocity is itself unstable beyond about 2 m_m / T, and a controller
        /// that asks for more chatters at the cap where the velocity turns. Our default 0.5
        /// (b_pc <= m_m / 2T: 100 N s/m for the delay study's 0.2 kg at 1 kHz).
        pub max_damping_periods: f64 = 0.5, allowed Between(0.0, 2.0);
    }
}

section! {
    /// The documented stability criterion of a run (see docs/model.md).
    #[derive(Copy)]
    pub struct StabilityParams {
        /// Largest net energy the environment may put out [J]; more is a verdict of
        /// `unstable`. Our default 0.05 J, about ten times the work the operator does on the
        /// sample in the default task (a study of large oscillations raises it).
        pub energy_bound_j: f64 = 0.05, allowed Positive;
        /// Envelope of the detrended device velocity below which an oscillation no longer
        /// matters [m/s]: a record whose last envelope window is under it is `stable` (the
        /// oscillation has died down). Our default 5 mm/s: under 30 um of motion at the device
        /// above 25 Hz, and above the 3 mm/s that the pull-off at the end of the default task
        /// leaves in the last window.
        pub oscillation_threshold_m_per_s: f64 = 5e-3, allowed Positive;
        /// Length of the centred moving average subtracted from the device velocity to remove
        /// the operator's own motion (the hand's 4 Hz response to the task) [s]. Our default
        /// 20 ms: it keeps contact oscillations above about 25 Hz at full size and those
        /// below in proportion, which leaves their growth rate unchanged; 0 subtracts nothing
        /// (a study of slow oscillations without operator motion, such as the Z-width map).
        pub detrend_window_s: f64 = 0.02, allowed Between(0.0, 10.0);
        /// Length of the windows whose largest |detrended velocity| is the envelope [s]. Our
        /// default 0.2 s: at least one full period of the slowest contact oscillation of the
        /// Z-width study (5 Hz).
        pub envelope_window_s: f64 = 0.2, allowed Between(1e-6, 10.0);
        /// Span of the record after the first contact that the verdict reads [s]: the
        /// contact oscillation right after it is excited, before a growing one saturates
        /// against the contact's nonlinearity; a longer record gives the same verdict. Our
        /// default 1.5 s (the default task is in contact for 2.1 s).
        pub analysis_s: f64 = 1.5, allowed Between(1e-3, 1e6);
        /// Fewest envelope windows after the first contact for a verdict other than
        /// `undetermined` [-]. Our default 5 (1 s with the default windows).
        pub min_windows: u32 = 5, allowed Integers::new(3, 1_000_000);
        /// Growth rates within this band around zero are too close to call [1/s]. Our default
        /// 0.01 1/s: a 2 % change over the 2 s of a short run.
        pub rate_floor_per_s: f64 = 0.01, allowed Between(0.0, 1e3);
        /// Growth of the envelope from its first window to its largest that, with the last
        /// window still at half the largest, is a verdict of `unstable` whatever the fitted
        /// rate [-] (an oscillation that grew and saturated in a limit cycle; a decaying
        /// linear oscillation never exceeds its first window). Our default 1.25.
        pub growth_factor: f64 = 1.25, allowed Between(1.0, 1e6);
    }
}

section! {
    /// Recording training data for the neural surrogate (`nanotele collect`, paper section
    /// 4.2.1): the samples, the design of experiments over target depth and operator speed, and
    /// the split of whole runs into training, validation and test sets (docs/model.md,
    /// "Learning the environment").
    pub struct CollectParams |c, _| {
        /// Young's moduli of the samples recorded, one material each [Pa]; each gets the same
        /// design of runs. Paper, section 5: E = 10 GPa and 1 GPa (read as GPa, notes).
        pub youngs_moduli_pa: Vec<f64> = vec![1e10, 1e9],
            allowed ListOf(Positive, "Young's modulus [Pa]");
        /// Smallest target penetration depth of the design [m]. Our default 1 nm: past the
        /// 0.66 nm at which the 10 GPa contact turns repulsive, so every run indents.
        pub depth_min_m: f64 = 1e-9, allowed Between(0.0, 1e-6);
        /// Largest target penetration depth of the design [m]. Our default 3.5 nm: beyond the
        /// paper's 2.7 nm and past the 3.06 nm at which the 1 GPa contact turns repulsive.
        pub depth_max_m: f64 = 3.5e-9, allowed Between(c.depth_min_m, 1e-6);
        /// Smallest factor on the task's approach, indent and retract speeds [-]. Our default
        /// 0.5.
        pub speed_factor_min: f64 = 0.5, allowed Between(1e-3, 1e3);
        /// Largest factor on the task's speeds [-]. Our default 2 (12.5 to 50 mm/s approach).
        pub speed_factor_max: f64 = 2.0, allowed Between(c.speed_factor_min, 1e3);
        /// Each run lasts duration_factor * task.duration_s / speed factor before it is cut
        /// [-]. Our default 1.5, enough for the slowest, deepest run to return to the start.
        pub duration_factor: f64 = 1.5, allowed Between(0.01, 100.0);
        /// Recording kept after the operator is back at the start (task phase hold) [s]. Our
        /// default 0.1 s.
        pub hold_s: f64 = 0.1, allowed Between(0.0, 100.0);
        /// Fraction of the runs of each material held out for validation (early stopping) [-].
        /// Our default 0.15 (MATLAB's dividerand default).
        pub validation_fraction: f64 = 0.15, allowed Between(0.0, 0.45);
        /// Fraction of the runs of each material held out for the test [-]. Our default 0.15
        /// (MATLAB's dividerand default).
        pub test_fraction: f64 = 0.15, allowed Between(0.0, 0.45);
    }
}

section! {
    /// The real-time engine (`nanotele serve`, `docs/protocol.md`): its socket, session length,
    /// timing and the safety layer between the loop and the device.
    pub struct RealtimeParams |r, scenario| {
        /// UDP address the engine binds [host:port]. Our default 127.0.0.1:47000: loopback only,
        /// any other interface must be named explicitly (`--listen`).
        pub listen: String = "127.0.0.1:47000".into(), allowed SocketAddress;
        /// Session length, counted from the driver's first packet [s]; the force then ramps to
        /// zero over the watchdog's periods. Our default 60 s. Allowed (0, 3600] and at most
        /// 1e7 periods.
        pub duration_s: f64 = 60.0, allowed Between(
            1.0 / scenario.sampling.rate_hz,
            3600f64.min(1e7 / scenario.sampling.rate_hz),
        );
        /// Largest force magnitude commanded to the device [N]: the device's maximum continuous
        /// force. Our default 12 N, the continuous force of a Force Dimension omega.3 (the
        /// omega.x class of the encoder default); the default task needs at most 2.13 N.
        pub max_force_n: f64 = 12.0, allowed Between(1e-9, 1e4);
        /// Largest change of the commanded force from one period to the next [N]. Our default
        /// 0.5 N: above the largest step of the default task at 1 and 10 kHz (0.33 N, at the
        /// snap-in and the pull-off), so only a fault or a glitch meets it.
        pub max_force_step_n: f64 = 0.5, allowed Between(1e-12, 1e4);
        /// Ramp-in time [s]: the loop's force is scaled by min(1, (k + 1) T / ramp) from the
        /// session start (0: no ramp). Our default 0.2 s, over before the default task's
        /// snap-in (0.64 s).
        pub ramp_in_s: f64 = 0.2, allowed Between(0.0, 3600.0);
        /// Watchdog N [periods]: after a period without a new packet the force ramps linearly
        /// from its last value to zero over N periods; the N-th silent period marks the session
        /// faulted and ends it. The same ramp ends a session (duration, Ctrl-C, environment
        /// failure). At least max_force_n / max_force_step_n, so the ramp obeys the step limit.
        /// Our default 50 (50 ms at 1 kHz).
        pub watchdog_periods: u32 = 50, allowed Integers::new(r.min_watchdog_periods(), 1_000_000)
            .because(
                "at least realtime.max_force_n / realtime.max_force_step_n, \
                 so the force can ramp to zero within it",
            );
        /// How long the engine waits for the driver's first packet [s]. Our default 30 s.
        pub connect_timeout_s: f64 = 30.0, allowed Between(1e-3, 86400.0);
        /// Phase of the engine's deadlines: period k ends at the first packet's arrival plus
        /// (k + offset) T [periods]. Our default 0.5: a driver ticking at the same rate lands its
        /// packets half a period before each deadline, the largest margin for jitter both ways.
        pub deadline_offset_periods: f64 = 0.5, allowed Between(0.0, 0.999);
        /// Busy-wait before each deadline [s]: the engine sleeps (waking for packets) until this
        /// long before the deadline, then polls the socket. Our default 30 us, above the sleep
        /// overshoot measured on the 2-core CI machine with 1 ns timer slack (docs/protocol.md).
        pub spin_s: f64 = 30e-6, allowed Between(0.0, 1.0 / scenario.sampling.rate_hz);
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

section! {
    /// The trained network as a local model under delay (`HapticLoop::with_local_model`,
    /// docs/model.md "The network as a local model"): its optional online update from the
    /// slave's delayed samples (`sim::online`). Read only where a local model is attached
    /// (the library's `sim::online::OnlineUpdate::from_scenario`); runs without one ignore it.
    #[derive(Copy)]
    pub struct LocalModelParams {
        /// Time between two online updates of the local network [s]: every this long, the
        /// network is refitted by `update_epochs` Levenberg-Marquardt epochs, warm-started from
        /// its current weights, on the buffered slave samples, and the new weights replace the
        /// old at the next sample. 0 turns the update off (the network stays as trained). Our
        /// default 0 (off; the issue makes the update optional).
        pub update_every_s: f64 = 0.0, allowed Between(0.0, 3600.0);
        /// Length of the buffer of slave samples (x, v, F as they arrive over the channel) an
        /// update fits [s of arrivals]: the newest update_buffer_s / T samples are kept. Our
        /// default 1 s (1000 samples at 1 kHz: the contact of one indentation).
        pub update_buffer_s: f64 = 1.0, allowed Between(1e-3, 60.0);
        /// Levenberg-Marquardt epochs per update [-] (the `trainlm` schedule of
        /// `surrogate::lm`, no validation stop). Our default 3: a few epochs move the weights
        /// toward the new data without refitting from scratch.
        pub update_epochs: u32 = 3, allowed Integers::new(1, 1000);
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
    /// Communication channel between the device and slave sides.
    pub channel: ChannelParams,
    /// Stabiliser at the device.
    pub stabiliser: StabiliserParams,
    /// Stability criterion.
    pub stability: StabilityParams,
    /// Recording of training data (`nanotele collect`).
    pub collect: CollectParams,
    /// Real-time engine and its safety layer.
    pub realtime: RealtimeParams,
    /// The local model's online update.
    pub local_model: LocalModelParams,
}

/// The values one parameter of type `T` allows.
trait Rule<T: ?Sized> {
    /// `None` when `value` is allowed; else the offending value as written and what is
    /// allowed, in words.
    fn violation(&self, value: &T) -> Option<(String, String)>;
}

/// `Err(OutOfRange)` naming `section.field` when `value` breaks `rule`.
fn check_rule<T: ?Sized>(
    section: &str,
    field: &str,
    value: &T,
    rule: impl Rule<T>,
) -> Result<(), ScenarioError> {
    match rule.violation(value) {
        None => Ok(()),
        Some((value, allowed)) => Err(ScenarioError::OutOfRange {
            key: format!("{section}.{field}"),
            value,
            allowed,
        }),
    }
}

/// A range of finite numbers.
#[derive(Debug, Clone, Copy)]
enum Range {
    Positive,
    NonNegative,
    Between(f64, f64),
    AtLeast(f64),
    Any,
}

/// Smallest magnitude of a non-zero parameter. Below it the numerics leave the normal floating
/// point range: a subnormal damping puts a pole at a frequency whose logarithmic grid has no
/// representable lower end, products of two parameters underflow to 0 and quotients overflow.
/// No block of this model has a physical parameter within 40 decades of it (the smallest,
/// the Hamaker constant, is about 1e-19 J).
pub const MIN_MAGNITUDE: f64 = 1e-60;
/// Largest magnitude of a parameter: products of a few parameters stay finite.
pub const MAX_MAGNITUDE: f64 = 1e60;

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (lo, hi) = (MIN_MAGNITUDE, MAX_MAGNITUDE);
        match self {
            Positive => write!(f, "a finite number in [{lo:e}, {hi:e}]"),
            NonNegative => write!(f, "0 or a finite number in [{lo:e}, {hi:e}]"),
            // the magnitude floor only matters when the range reaches across it
            Between(a, b) if *a < lo && *b > -lo => write!(
                f,
                "a finite number in [{a}, {b}], 0 or of magnitude at least {lo:e}"
            ),
            Between(a, b) => write!(f, "a finite number in [{a}, {b}]"),
            AtLeast(a) => write!(f, "a finite number in [{a}, {hi:e}]"),
            Any => write!(f, "0 or a finite number of magnitude in [{lo:e}, {hi:e}]"),
        }
    }
}

impl Range {
    fn holds(&self, v: f64) -> bool {
        let magnitude = v == 0.0 || (MIN_MAGNITUDE..=MAX_MAGNITUDE).contains(&v.abs());
        v.is_finite()
            && magnitude
            && match self {
                Positive => v > 0.0,
                NonNegative => v >= 0.0,
                Between(a, b) => v >= *a && v <= *b,
                AtLeast(a) => v >= *a,
                Any => true,
            }
    }
}

impl Rule<f64> for Range {
    fn violation(&self, &v: &f64) -> Option<(String, String)> {
        // exponent form for the values the magnitude bounds exclude (no 300-digit decimals)
        let shown = if v != 0.0 && !(MIN_MAGNITUDE..=MAX_MAGNITUDE).contains(&v.abs()) {
            format!("{v:e}")
        } else {
            format!("{v}")
        };
        (!self.holds(v)).then(|| (shown, self.to_string()))
    }
}

/// A non-empty list whose every element is in a range; `.1` names one element, in words.
struct ListOf(Range, &'static str);

impl Rule<Vec<f64>> for ListOf {
    fn violation(&self, list: &Vec<f64>) -> Option<(String, String)> {
        if list.is_empty() {
            return Some(("[]".into(), format!("a list of at least one {}", self.1)));
        }
        list.iter().find_map(|v| self.0.violation(v))
    }
}

/// An integer in [lo, hi], with an optional reason for the bounds.
struct Integers {
    lo: u32,
    hi: u32,
    why: Option<&'static str>,
}

impl Integers {
    fn new(lo: u32, hi: u32) -> Self {
        Self { lo, hi, why: None }
    }

    fn because(self, why: &'static str) -> Self {
        Self {
            why: Some(why),
            ..self
        }
    }
}

impl Rule<u32> for Integers {
    fn violation(&self, &v: &u32) -> Option<(String, String)> {
        let Integers { lo, hi, why } = *self;
        (v < lo || v > hi).then(|| {
            let allowed = format!("an integer in [{lo}, {hi}]");
            let allowed = match why {
                Some(why) => format!("{allowed} ({why})"),
                None => allowed,
            };
            (v.to_string(), allowed)
        })
    }
}

/// An IP address and port.
struct SocketAddress;

impl Rule<String> for SocketAddress {
    fn violation(&self, v: &String) -> Option<(String, String)> {
        v.parse::<std::net::SocketAddr>().is_err().then(|| {
            (
                format!("{v:?}"),
                "an IP address and port, e.g. 127.0.0.1:47000".into(),
            )
        })
    }
}

/// A non-empty string while `.0` holds; `.1` says what is required, in words.
struct RequiredWhen(bool, &'static str);

impl Rule<String> for RequiredWhen {
    fn violation(&self, v: &String) -> Option<(String, String)> {
        (self.0 && v.is_empty()).then(|| (format!("{v:?}"), self.1.into()))
    }
}

/// Check each section, named from its field; a section left out of the list does not compile.
macro_rules! check_sections {
    ($scenario:expr; $($section:ident),* $(,)?) => {{
        let scenario: &Scenario = $scenario;
        let Scenario { $($section),* } = scenario;
        $($section.check(stringify!($section), scenario)?;)*
    }};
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
        let mut table = toml::Table::try_from(self)?;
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

    /// Check every parameter against its allowed values, section by section in file order
    /// (a rule that depends on other values comes after them). The first error is returned.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        check_sections!(self;
            cantilever, tip_sample, stage, slave_controller, scaling, force_modification, device,
            operator, task, sampling, environment, wall, curve, velocity, damping, coupling,
            channel, stabiliser, stability, collect, realtime, local_model,
        );
        Ok(())
    }

    /// Sample period T [s].
    pub fn period_s(&self) -> f64 {
        1.0 / self.sampling.rate_hz
    }

    /// The scenario as TOML text (every parameter, resolved).
    pub fn to_toml_string(&self) -> Result<String, ScenarioError> {
        Ok(toml::to_string(self)?)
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
    let defaults = toml::Table::try_from(Scenario::default())?;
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
    let default = &sec[name];
    let value = match (default, parse_value(raw)) {
        // a string-typed key takes the text as it is (a path such as /tmp/x.csv is no TOML)
        (toml::Value::String(_), v) => match v {
            Some(v @ toml::Value::String(_)) => v,
            _ => toml::Value::String(raw.to_string()),
        },
        // a number where a number belongs (an integer for a float is fine)
        (toml::Value::Float(_), Some(v @ (toml::Value::Float(_) | toml::Value::Integer(_)))) => v,
        (toml::Value::Float(_), _) => {
            return Err(ScenarioError::Override(format!(
                "--set {key}={raw}: not a number; allowed: {}",
                allowed_text(section, name).unwrap_or_else(|| "a finite number".into())
            )));
        }
        (toml::Value::Integer(_), Some(v @ toml::Value::Integer(_))) => v,
        (toml::Value::Integer(_), _) => {
            return Err(ScenarioError::Override(format!(
                "--set {key}={raw}: not a whole number; allowed: {}",
                allowed_text(section, name).unwrap_or_else(|| "a whole number".into())
            )));
        }
        (toml::Value::Boolean(_), Some(v @ toml::Value::Boolean(_))) => v,
        (toml::Value::Boolean(_), _) => {
            return Err(ScenarioError::Override(format!(
                "--set {key}={raw}: allowed: true or false"
            )));
        }
        (_, Some(v)) => v,
        (_, None) => {
            return Err(ScenarioError::Override(format!(
                "--set {key}={raw}: not a valid value"
            )));
        }
    };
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

/// What parameter `section.name` allows, in the words of its rule: read from the error the
/// defaults give with the parameter set to a value no rule allows (NaN for a number, -1 for
/// a count, which no unsigned field can hold: then the type's own words).
fn allowed_text(section: &str, name: &str) -> Option<String> {
    for probe in ["nan", "[nan]", "0", "4294967295"] {
        let mut table = toml::Table::try_from(Scenario::default()).ok()?;
        let Some(toml::Value::Table(sec)) = table.get_mut(section) else {
            return None;
        };
        sec.insert(name.to_string(), parse_value(probe)?);
        if let Err(ScenarioError::OutOfRange { key, allowed, .. }) = Scenario::from_table(table) {
            if key == format!("{section}.{name}") {
                return Some(allowed);
            }
        }
    }
    None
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
        .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '+')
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
        let text = s.to_toml_string().unwrap();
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
            m.contains("cantilever.mass_kg") && m.contains("-1") && m.contains("[1e-60, 1e60]"),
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

    /// The error of loading the defaults with one `--set`, as the key it names and its text.
    fn rejection(o: &str) -> (String, String) {
        match Scenario::load(None, &[o.to_string()]) {
            Err(e @ ScenarioError::OutOfRange { .. }) => {
                let ScenarioError::OutOfRange { ref key, .. } = e else {
                    unreachable!()
                };
                (key.clone(), e.to_string())
            }
            Err(e) => (String::new(), format!("not OutOfRange: {e}")),
            Ok(_) => (String::new(), "accepted".into()),
        }
    }

    #[test]
    fn every_key_of_the_defaults_is_validated_whatever_the_others_say() {
        let defaults = toml::Table::try_from(Scenario::default()).unwrap();
        let mut failures = Vec::new();
        let mut checked = 0;
        for (section, keys) in &defaults {
            let toml::Value::Table(keys) = keys else {
                panic!("{section} is not a section")
            };
            for (name, value) in keys {
                let key = format!("{section}.{name}");
                if key == "channel.seed" {
                    continue; // every u64 is a seed
                }
                let bad: &[&str] = match value {
                    toml::Value::Float(_) => &["nan", "inf", "-inf"],
                    toml::Value::Integer(_) => &["0", "4294967295"],
                    toml::Value::Array(_) => &["[nan]", "[]"],
                    _ => continue,
                };
                for b in bad {
                    checked += 1;
                    let (named, text) = rejection(&format!("{key}={b}"));
                    if named != key || !text.starts_with(&format!("{key} = ")) {
                        failures.push(format!("{key}={b}: {text}"));
                    }
                }
            }
        }
        assert!(failures.is_empty(), "{}", failures.join("\n"));
        // 93 floats (3 values each; 7 of them in [channel] and [stabiliser], 1 in issue 17's
        // identification, 2 in [local_model], 1 issue 14b's sampling.fine_table_substep_s),
        // 6 integers (2 of them damping.identify_samples,
        // identify_every; 1 local_model.update_epochs) and 1 list (2 values each).
        assert_eq!(checked, 93 * 3 + 6 * 2 + 2);
    }

    #[test]
    fn meniscus_rupture_is_checked_while_the_meniscus_is_off() {
        assert_eq!(Scenario::default().tip_sample.surface_energy_j_per_m2, 0.0);
        for v in ["nan", "1e-10", "1e-3"] {
            let (key, text) = rejection(&format!("tip_sample.meniscus_rupture_m={v}"));
            assert_eq!(key, "tip_sample.meniscus_rupture_m", "{v}: {text}");
        }
    }

    #[test]
    fn messages_of_every_kind_of_rule() {
        let cases = [
            (
                "coupling.max_iterations=0",
                "coupling.max_iterations = 0 is out of range: allowed an integer in [1, 1000]",
            ),
            (
                "realtime.watchdog_periods=10",
                "realtime.watchdog_periods = 10 is out of range: allowed an integer in \
                 [24, 1000000] (at least realtime.max_force_n / realtime.max_force_step_n, so \
                 the force can ramp to zero within it)",
            ),
            (
                "environment.kind=curve",
                "curve.file = \"\" is out of range: allowed the path of a CSV file when \
                 environment.kind = \"curve\"",
            ),
            (
                "collect.youngs_moduli_pa=[]",
                "collect.youngs_moduli_pa = [] is out of range: allowed a list of at least one \
                 Young's modulus [Pa]",
            ),
            (
                "collect.youngs_moduli_pa=[1e9,-1]",
                "collect.youngs_moduli_pa = -1 is out of range: allowed a finite number in \
                 [1e-60, 1e60]",
            ),
            (
                "realtime.listen=\"localhost\"",
                "realtime.listen = \"localhost\" is out of range: allowed an IP address and \
                 port, e.g. 127.0.0.1:47000",
            ),
            (
                "tip_sample.initial_gap_m=5e-11",
                "tip_sample.initial_gap_m = 0.00000000005 is out of range: allowed a finite \
                 number in [0.0000000001, 0.000001]",
            ),
            (
                "force_modification.k_e_max_n_per_m=1e-3",
                "force_modification.k_e_max_n_per_m = 0.001 is out of range: allowed a finite \
                 number in [0.002000000000002, 1e60]",
            ),
            (
                "sampling.fine_table_substep_s=2e-5",
                "sampling.fine_table_substep_s = 0.00002 is out of range: allowed a finite \
                 number in [0, 0.00001], 0 or of magnitude at least 1e-60",
            ),
            (
                "sampling.max_substep_s=0.01",
                "sampling.max_substep_s = 0.01 is out of range: allowed a finite number in \
                 [0.0000000001, 0.001]",
            ),
            (
                "damping.operator_lower_bound_n_s_per_m=6",
                "damping.operator_lower_bound_n_s_per_m = 6 is out of range: allowed a finite \
                 number in [0, 5], 0 or of magnitude at least 1e-60",
            ),
            (
                "wall.damping_n_s_per_m=nan",
                "wall.damping_n_s_per_m = NaN is out of range: allowed 0 or a finite number of \
                 magnitude in [1e-60, 1e60]",
            ),
            (
                "stage.stiffness_n_per_m=-1",
                "stage.stiffness_n_per_m = -1 is out of range: allowed 0 or a finite number in \
                 [1e-60, 1e60]",
            ),
            (
                "device.damping_n_s_per_m=5e-324",
                "device.damping_n_s_per_m = 5e-324 is out of range: allowed 0 or a finite \
                 number in [1e-60, 1e60]",
            ),
            (
                "tip_sample.hamaker_j=1e61",
                "tip_sample.hamaker_j = 1e61 is out of range: allowed 0 or a finite number in \
                 [1e-60, 1e60]",
            ),
            (
                "tip_sample.poisson_ratio=-1e-300",
                "tip_sample.poisson_ratio = -1e-300 is out of range: allowed a finite number in \
                 [-1, 0.4999], 0 or of magnitude at least 1e-60",
            ),
        ];
        for (o, expected) in cases {
            assert_eq!(rejection(o).1, expected, "{o}");
        }
    }

    #[test]
    fn defaults_are_the_documented_values() {
        let s = Scenario::default();
        // Paper, section 5.
        assert_eq!(s.cantilever.mass_kg, 4.5e-11);
        assert_eq!(s.cantilever.stiffness_n_per_m, 40.0);
        assert_eq!(s.cantilever.damping_n_s_per_m, 6.3e-8);
        assert_eq!(s.tip_sample.hamaker_j, 1e-19);
        assert_eq!(s.tip_sample.tip_radius_m, 20e-9);
        assert_eq!(s.tip_sample.intermolecular_distance_m, 1e-10);
        assert_eq!(s.tip_sample.youngs_modulus_pa, 10e9);
        assert_eq!(s.tip_sample.poisson_ratio, 0.2);
        assert_eq!(s.tip_sample.initial_gap_m, 10e-9);
        assert_eq!(s.stage.resonance_hz, 450.0);
        assert_eq!(s.stage.quality_factor, 20.0);
        assert_eq!(s.stage.stiffness_n_per_m, 1.0);
        assert_eq!(s.stage.load, StageLoad::TipForce);
        assert_eq!(s.slave_controller.gain_n_per_m, 150.0);
        assert_eq!(s.scaling.position, 0.6e-6);
        assert_eq!(s.scaling.force, 6e6);
        let m = s.force_modification;
        assert!(m.transparency && m.comfort_map);
        assert_eq!(m.reference_penetration_m, 2.5e-9);
        assert_eq!((m.k_min_n_per_m, m.k_max_n_per_m), (40.0, 200.0));
        assert_eq!((m.k_e_min_n_per_m, m.k_e_max_n_per_m), (2e-3, 2e3));
        assert_eq!(s.sampling.rate_hz, 1000.0);
        assert_eq!(s.collect.youngs_moduli_pa, vec![10e9, 1e9]);
        // Ours, with the reasons in the docs.
        assert_eq!(s.tip_sample.surface_energy_j_per_m2, 0.0);
        assert_eq!(s.tip_sample.meniscus_rupture_m, 2e-9);
        assert_eq!(s.device.mass_kg, 0.075);
        assert_eq!(s.device.encoder_step_m, 10e-6);
        assert_eq!(s.velocity.method, VelocityMethod::BackwardDifference);
        assert_eq!(s.velocity.observer_epsilon_s, 1.5e-3);
        assert_eq!(s.damping.mode, DampingMode::None);
        assert_eq!(s.curve.position_column, "position_m");
        assert_eq!(s.realtime.listen, "127.0.0.1:47000");
        assert_eq!(s.realtime.watchdog_periods, 50);
    }

    #[test]
    fn toml_text_lists_every_section_and_enums_in_kebab_case() {
        let text = Scenario::default().to_toml_string().unwrap();
        let defaults = toml::Table::try_from(Scenario::default()).unwrap();
        assert_eq!(defaults.len(), 22);
        for section in defaults.keys() {
            let header = format!("\n[{section}]\n");
            assert!(format!("\n{text}").contains(&header), "{section}");
        }
        for line in [
            "load = \"tip-force\"",
            "method = \"backward-difference\"",
            "mode = \"none\"",
            "kind = \"afm\"",
        ] {
            assert!(text.contains(line), "{line}");
        }
    }
}
