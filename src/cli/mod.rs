//! Command-line interface: `demo`, `run`, `passivity`, `force-curve`, `velocity`, `collect`,
//! `train`, `eval`, `serve`.
//!
//! Exit status: 0 on success, 2 for bad input (arguments, scenario, overrides), 1 when a run
//! fails (divergence, output error). Every error is one line on standard error.

mod collect;
mod demo;
mod eval;
mod force_curve;
mod passivity;
mod run;
mod serve;
mod sweep;
mod train;
mod velocity;

use clap::{Parser, Subcommand};
use nanotele_core::scenario::Scenario;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "nanotele",
    version,
    about = "AFM-based nano-telemanipulation: simulate the haptic loop, analyse and stabilise it",
    long_about = None
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args)]
pub struct ScenarioArgs {
    /// Scenario file (TOML, one section per block); defaults to the paper's parameters.
    pub scenario: Option<PathBuf>,
    /// Override one parameter, e.g. --set tip_sample.youngs_modulus_pa=1e9 (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub set: Vec<String>,
}

#[derive(Subcommand)]
enum Command {
    Run(run::Args),
    Demo(demo::Args),
    Passivity(passivity::Args),
    ForceCurve(force_curve::Args),
    Velocity(velocity::Args),
    Collect(collect::Args),
    Train(train::Args),
    Eval(eval::Args),
    Serve(serve::Args),
    Sweep(sweep::Args),
    SweepMerge(sweep::MergeArgs),
    PlotSweep(sweep::PlotArgs),
}

/// An error with its exit status.
pub struct Failure {
    pub code: u8,
    pub error: anyhow::Error,
}

pub fn bad_input(e: impl Into<anyhow::Error>) -> Failure {
    Failure {
        code: 2,
        error: e.into(),
    }
}

pub fn failed(e: impl Into<anyhow::Error>) -> Failure {
    Failure {
        code: 1,
        error: e.into(),
    }
}

impl ScenarioArgs {
    /// The scenario file (or the defaults) with the `--set` overrides, validated.
    fn load(&self) -> Result<Scenario, Failure> {
        Scenario::load(self.scenario.as_deref(), &self.set).map_err(bad_input)
    }
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            let msg = format!("{:#}", f.error).replace('\n', " ");
            eprintln!("error: {msg}");
            ExitCode::from(f.code)
        }
    }
}

/// The kebab-case name clap gives a value.
pub fn kebab(v: &impl clap::ValueEnum) -> String {
    v.to_possible_value()
        .map(|p| p.get_name().to_string())
        .unwrap_or_default()
}

/// One function per command.
fn dispatch(cli: Cli) -> Result<(), Failure> {
    match cli.command {
        Command::Run(a) => run::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Passivity(a) => passivity::run(a),
        Command::ForceCurve(a) => force_curve::run(a),
        Command::Velocity(a) => velocity::run(a),
        Command::Collect(a) => collect::run(a),
        Command::Train(a) => train::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Serve(a) => serve::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::SweepMerge(a) => sweep::merge(a),
        Command::PlotSweep(a) => sweep::plot(a),
    }
}
