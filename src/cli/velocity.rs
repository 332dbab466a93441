//! `nanotele velocity`: Fig. 10, differentiation against the high-gain observer.

use super::{Failure, ScenarioArgs};
use nanotele_lab::experiment::velocity_study::{velocity_study, write};
use std::path::PathBuf;

/// Fig. 10: device velocity by backward differentiation and by the high-gain observer.
#[derive(clap::Args)]
#[command(
    after_help = "Example:\n  nanotele velocity --set velocity.observer_epsilon_s=1e-3 --out out/velocity\n\nWrites DIR/velocity.csv (true, differentiated, observed velocity per sample), DIR/velocity.json (RMS and peak errors) and DIR/velocity.png, DIR/velocity.svg."
)]
pub struct Args {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Output folder.
    #[arg(long, default_value = "out/velocity")]
    out: PathBuf,
}

pub fn run(a: Args) -> Result<(), Failure> {
    let s = a.scenario.load()?;
    let study = velocity_study(&s);
    super::commit_outputs(&a.out, "velocity.json", |dir| Ok(write(dir, &study)?))?;
    println!("{} -> {}", study.summary, a.out.display());
    Ok(())
}
