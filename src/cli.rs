//! Command-line interface: `run`, `passivity`, `force-curve`, `serve`.
//!
//! Exit status: 0 on success, 2 for bad input (arguments, scenario, overrides), 1 when a run
//! fails (divergence, output error). Every error is one line on standard error.

use anyhow::Context;
use clap::{Parser, Subcommand};
use nanotele::scenario::Scenario;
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
struct ScenarioArgs {
    /// Scenario file (TOML, one section per block); defaults to the paper's parameters.
    scenario: Option<PathBuf>,
    /// Override one parameter, e.g. --set tip_sample.youngs_modulus_pa=1e9 (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    set: Vec<String>,
}

#[derive(Subcommand)]
enum Command {
    /// Perform the indentation task through the sampled haptic loop.
    #[command(
        after_help = "Example:\n  nanotele run scenarios/paper-10gpa.toml --set task.target_depth_m=2e-9 --out out/run\n\nWrites DIR/timeseries.csv (one row per sample) and DIR/summary.json."
    )]
    Run {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Environment (overrides `environment.kind`).
        #[arg(long, value_enum)]
        environment: Option<nanotele::scenario::EnvironmentKind>,
        /// Injected damping of the local controller (overrides `damping.mode`).
        #[arg(long, value_enum)]
        damping: Option<nanotele::control::damping::DampingMode>,
        /// Output folder.
        #[arg(long, default_value = "out/run")]
        out: PathBuf,
    },
    /// Passivity indices (OSP rho, ISP phi) of an input/output record (eq. 10).
    #[command(
        after_help = "Example:\n  nanotele passivity out/run/timeseries.csv --input master_velocity_m_per_s --output rendered_force_n\n\nPrints the largest rho and phi for which eq. 10 holds with a storage that starts at zero."
    )]
    Passivity {
        /// CSV file with a header row.
        file: PathBuf,
        /// Column of the input u.
        #[arg(long)]
        input: String,
        /// Column of the output y.
        #[arg(long)]
        output: String,
        /// Sample step [s]; default: from a `time_s` column.
        #[arg(long)]
        dt: Option<f64>,
        /// Bound on the storage at the start of the record [J].
        #[arg(long, default_value_t = 0.0)]
        initial_storage: f64,
    },
    /// Quasi-static force-distance curve of the tip (Fig. 3), approach and retract.
    #[command(
        after_help = "Example:\n  nanotele force-curve --set tip_sample.youngs_modulus_pa=1e9 --out out/force-curve\n\nWrites DIR/force_curve.csv and DIR/force_curve.json."
    )]
    ForceCurve {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Output folder.
        #[arg(long, default_value = "out/force-curve")]
        out: PathBuf,
        /// Stage positions per branch.
        #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u32).range(10..=1_000_000))]
        points: u32,
    },
    /// Run the loop in real time against a device driver over UDP (docs/protocol.md).
    #[command(
        after_help = "Example:\n  nanotele serve --listen 127.0.0.1:47000 --rate 1000 --duration 10 --out out/serve\n  cargo run --release --example driver -- --connect 127.0.0.1:47000 --rate 1000\n\nPrints `listening on ADDR`, waits for the driver's first packet, runs until the duration, a fault or Ctrl-C, then writes DIR/timeseries.csv (one row per period), DIR/summary.json and DIR/timing.json. Exit 1 if the session faulted (files still written)."
    )]
    Serve {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// UDP address to bind (overrides `realtime.listen`; loopback unless named here).
        #[arg(long, value_name = "ADDR:PORT")]
        listen: Option<String>,
        /// Loop rate [Hz] (overrides `sampling.rate_hz`).
        #[arg(long, value_name = "HZ")]
        rate: Option<f64>,
        /// Session length from the driver's first packet [s] (overrides `realtime.duration_s`).
        #[arg(long, value_name = "S")]
        duration: Option<f64>,
        /// Output folder.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
}

/// An error with its exit status.
struct Failure {
    code: u8,
    error: anyhow::Error,
}

fn bad_input(e: impl Into<anyhow::Error>) -> Failure {
    Failure {
        code: 2,
        error: e.into(),
    }
}

fn failed(e: impl Into<anyhow::Error>) -> Failure {
    Failure {
        code: 1,
        error: e.into(),
    }
}

fn load(args: &ScenarioArgs) -> Result<Scenario, Failure> {
    Scenario::load(args.scenario.as_deref(), &args.set).map_err(bad_input)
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
fn kebab(v: &impl clap::ValueEnum) -> String {
    v.to_possible_value()
        .map(|p| p.get_name().to_string())
        .unwrap_or_default()
}

fn dispatch(cli: Cli) -> Result<(), Failure> {
    match cli.command {
        Command::Run {
            scenario,
            environment,
            damping,
            out,
        } => {
            let mut args = scenario;
            if let Some(e) = environment {
                args.set.push(format!("environment.kind={}", kebab(&e)));
            }
            if let Some(d) = damping {
                args.set.push(format!("damping.mode={}", kebab(&d)));
            }
            let s = load(&args)?;
            let run = nanotele::sim::run(&s).map_err(bad_input)?;
            nanotele::report::write_run(&out, &run, &s)
                .context("writing outputs")
                .map_err(failed)?;
            let sm = &run.summary;
            println!(
                "{} samples, {}, max penetration {:.3} nm, max device force {:.3} N, energy generated {:.3e} J, alpha max {:.4} N s/m, b* max {:.4} N s/m, injection dissipated {:.3e} J -> {}",
                sm.samples,
                if sm.stable { "stable" } else { "UNSTABLE" },
                sm.max_penetration_m * 1e9,
                sm.max_device_force_n,
                sm.energy_generated_j,
                sm.alpha_max,
                sm.injected_damping_max,
                sm.dissipated_by_injection_j,
                out.display()
            );
            if let Some(f) = &sm.failure {
                return Err(failed(anyhow::anyhow!(
                    "{f} (outputs up to there written, marked incomplete)"
                )));
            }
            Ok(())
        }
        Command::Passivity {
            file,
            input,
            output,
            dt,
            initial_storage,
        } => {
            let r = nanotele::passivity::record::indices_from_csv(
                &file,
                &input,
                &output,
                dt,
                initial_storage,
            )
            .map_err(bad_input)?;
            println!("{r}");
            Ok(())
        }
        Command::ForceCurve {
            scenario,
            out,
            points,
        } => {
            let s = load(&scenario)?;
            let curve = nanotele::experiment::force_curve::force_curve(&s, points as usize);
            nanotele::experiment::force_curve::write(&out, &curve, &s)
                .context("writing outputs")
                .map_err(failed)?;
            println!(
                "jump to contact at h = {:.4} nm, pull-off at h = {:.4} nm with F_e = {:.2} nN -> {}",
                curve.jump_to_contact_separation_m * 1e9,
                curve.pull_off_separation_m * 1e9,
                curve.pull_off_force_n * 1e9,
                out.display()
            );
            Ok(())
        }
        Command::Serve {
            scenario,
            listen,
            rate,
            duration,
            out,
        } => serve(scenario, listen, rate, duration, out),
    }
}

/// Set by Ctrl-C (SIGINT) or SIGTERM: the session ramps its force down and ends.
static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn serve(
    mut args: ScenarioArgs,
    listen: Option<String>,
    rate: Option<f64>,
    duration: Option<f64>,
    out: PathBuf,
) -> Result<(), Failure> {
    if let Some(l) = listen {
        args.set.push(format!("realtime.listen={l:?}"));
    }
    if let Some(r) = rate {
        args.set.push(format!("sampling.rate_hz={r:?}"));
    }
    if let Some(d) = duration {
        args.set.push(format!("realtime.duration_s={d:?}"));
    }
    let s = load(&args)?;
    ctrlc::set_handler(|| STOP.store(true, std::sync::atomic::Ordering::Relaxed))
        .context("installing the Ctrl-C handler")
        .map_err(failed)?;
    let rec = nanotele::realtime::serve(&s, &STOP, |a| {
        use std::io::Write;
        println!("listening on {a}");
        let _ = std::io::stdout().flush();
    })
    .map_err(failed)?;
    nanotele::realtime::write_session(&out, &rec, &s)
        .context("writing outputs")
        .map_err(failed)?;
    let (sm, t) = (&rec.summary, &rec.timing);
    println!(
        "{} periods ({} stale), {} packets dropped, max force {:.3} N, jitter {}, round trip p50 {:.1} us p99.9 {:.1} us -> {}",
        sm.periods,
        sm.stale_periods,
        sm.dropped,
        sm.max_device_force_n,
        t.jitter,
        t.round_trip.p50_us,
        t.round_trip.p999_us,
        out.display()
    );
    if let Some(f) = &sm.fault {
        return Err(failed(anyhow::anyhow!(
            "session faulted: {f} (outputs written)"
        )));
    }
    Ok(())
}
