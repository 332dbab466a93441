//! `nanotele collect`: training data, simulated or from recorded sessions.

use super::{Failure, ScenarioArgs, bad_input, failed, interrupted};
use nanotele_lab::experiment::collect::{CollectError, collect_until, write};
use std::path::PathBuf;

/// Record training data: the indentation task with varied depth and speed on each material.
#[derive(clap::Args)]
#[command(
    after_help = "Example:\n  nanotele collect --runs 30 --seed 1 --out out/dataset\n  nanotele collect --set collect.youngs_moduli_pa=[1.2e10] --out out/dataset-12gpa\n\nWrites DIR/data.csv (one row per sample: run, material, time, phase, position, observed velocity and acceleration, rendered force, tip-surface distance, tip force, true velocity) and DIR/metadata.json (scenario, seed, version, units, design, runs, split)."
)]
pub struct Args {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Output folder.
    #[arg(long, default_value = "out/dataset")]
    out: PathBuf,
    /// Runs per material (the points of the Latin hypercube design).
    #[arg(long, default_value_t = 30)]
    runs: u32,
    /// Seed of the design and of the split.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Build the dataset from recorded session folders (`serve` or `run` outputs:
    /// timeseries.csv + summary.json) instead of simulating; repeatable, at least 3 per
    /// material.
    #[arg(long = "from-recording", value_name = "DIR")]
    from_recording: Vec<PathBuf>,
}

pub fn run(a: Args) -> Result<(), Failure> {
    let stop = super::stop_on_signal()?;
    // the same recording twice would put the same runs in training, validation and test
    for (i, d) in a.from_recording.iter().enumerate() {
        let same = |x: &std::path::PathBuf| {
            x == d || matches!((x.canonicalize(), d.canonicalize()), (Ok(p), Ok(q)) if p == q)
        };
        if let Some(j) = a.from_recording[..i].iter().position(same) {
            return Err(super::bad_input(anyhow::anyhow!(
                "--from-recording {} is given twice (arguments {} and {}): each recording may be used once",
                d.display(),
                j + 1,
                i + 1
            )));
        }
    }
    let s = a.scenario.load()?;
    let mut c = if a.from_recording.is_empty() {
        collect_until(&s, a.runs, a.seed, stop).map_err(|e| match e {
            CollectError::TooFewRuns(_) => bad_input(e),
            _ => failed(e),
        })?
    } else {
        nanotele_lab::experiment::recording::from_recordings(&s, &a.from_recording)
            .map_err(bad_input)?
    };
    super::commit_outputs(&a.out, "metadata.json", |dir| Ok(write(dir, &mut c)?))?;
    println!("{c} -> {}", a.out.display());
    if super::stopped() {
        return Err(interrupted(format!(
            "{} finished runs written to {}, \"complete\": {}",
            c.metadata.runs.len(),
            a.out.display(),
            c.metadata.complete
        )));
    }
    Ok(())
}
