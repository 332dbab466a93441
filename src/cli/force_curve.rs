//! `nanotele force-curve`: the quasi-static force-distance curve (Fig. 3).

use super::{Failure, ScenarioArgs};
use nanotele_lab::experiment::force_curve::{force_curve, write};
use std::path::PathBuf;

/// Quasi-static force-distance curve of the tip (Fig. 3), approach and retract.
#[derive(clap::Args)]
#[command(
    after_help = "Example:\n  nanotele force-curve --set tip_sample.youngs_modulus_pa=1e9 --out out/force-curve\n\nWrites DIR/force_curve.csv and DIR/force_curve.json."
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
    super::commit_outputs(&a.out, "force_curve.json", |dir| {
        Ok(write(dir, &curve, &s)?)
    })?;
    println!("{curve} -> {}", a.out.display());
    Ok(())
}
