//! `nanotele force-curve`: the quasi-static force-distance curve (Fig. 3).

use super::{Failure, ScenarioArgs};
use nanotele_core::physics::tip_sample::ContactRegime;
use nanotele_lab::experiment::force_curve::{all_models, force_curve, write};
use nanotele_lab::figure::render;
use nanotele_lab::report::run_figures::force_curve_models;
use std::path::PathBuf;

/// Quasi-static force-distance curve of the tip (Fig. 3), approach and retract.
#[derive(clap::Args)]
#[command(
    after_help = "Example:\n  nanotele force-curve --set tip_sample.youngs_modulus_pa=1e9 --out out/force-curve\n\nWrites DIR/force_curve.csv (the scenario's tip_sample.model), DIR/force_curve_models.csv and DIR/force_curve_models.png/.svg (every model on the same sample), and DIR/force_curve.json (landmarks, Tabor's parameter, the regime note)."
)]
pub struct Args {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Output folder.
    #[arg(long, default_value = "out/force-curve")]
    out: PathBuf,
    /// Stage positions per branch.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u32).range(10..=1_000_000))]
    points: u32,
}

pub fn run(a: Args) -> Result<(), Failure> {
    let s = a.scenario.load()?;
    let curve = force_curve(&s, a.points as usize);
    let models = all_models(&s, a.points as usize);
    let regime = ContactRegime::of(&s.tip_sample);
    let caption = format!(
        "E = {} GPa, Tabor mu = {:.2} (DMT for mu < 0.1, JKR for mu > 5); quasi-static, the viscoelastic sample at the loop's slave speed; F_e > 0 is repulsive",
        s.tip_sample.youngs_modulus_pa / 1e9,
        regime.tabor_parameter
    );
    let fig = force_curve_models(
        "force_curve_models",
        "Force curves of every contact model on one sample",
        &models,
        &caption,
    );
    super::commit_outputs(&a.out, "force_curve.json", |dir| {
        write(dir, &curve, &models, &s)?;
        render(&fig, dir)?;
        Ok(())
    })?;
    println!(
        "{curve}, Tabor mu = {:.3} -> {}",
        regime.tabor_parameter,
        a.out.display()
    );
    if let Some(note) = regime.regime_note {
        eprintln!("{note}");
    }
    Ok(())
}
