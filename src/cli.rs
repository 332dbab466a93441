//! Command-line interface: `demo`, `run`, `passivity`, `force-curve`, `velocity`, `collect`,
//! `train`, `eval`, `serve`.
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
    /// The paper end to end (Fig. 9): collect, train both networks, run the four cases on both
    /// samples and the setting where the stability margin is gone; report, figures, summary.
    #[command(
        after_help = "Example:\n  nanotele demo --out out/demo\n  nanotele demo --quick --out out/demo-quick\n\nWrites DIR/report.html (self-contained), DIR/summary.json, DIR/figures/*.png|svg, DIR/dataset and DIR/models."
    )]
    Demo {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Output folder.
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Fewer runs, thinner training data, one restart: a few seconds.
        #[arg(long)]
        quick: bool,
        /// Seed of the design of experiments and of the training.
        #[arg(long, default_value_t = 1)]
        seed: u64,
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
    /// Fig. 10: device velocity by backward differentiation and by the high-gain observer.
    #[command(
        after_help = "Example:\n  nanotele velocity --set velocity.observer_epsilon_s=1e-3 --out out/velocity\n\nWrites DIR/velocity.csv (true, differentiated, observed velocity per sample), DIR/velocity.json (RMS and peak errors) and DIR/velocity.png, DIR/velocity.svg."
    )]
    Velocity {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Output folder.
        #[arg(long, default_value = "out/velocity")]
        out: PathBuf,
    },
    /// Record training data: the indentation task with varied depth and speed on each material.
    #[command(
        after_help = "Example:\n  nanotele collect --runs 30 --seed 1 --out out/dataset\n  nanotele collect --set collect.youngs_moduli_pa=[1.2e10] --out out/dataset-12gpa\n\nWrites DIR/data.csv (one row per sample: run, material, time, phase, position, observed velocity and acceleration, rendered force, tip-surface distance, tip force, true velocity) and DIR/metadata.json (scenario, seed, version, units, design, runs, split)."
    )]
    Collect {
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
    },
    /// Train a network psi on a dataset by Levenberg-Marquardt (trainlm's schedule).
    #[command(
        after_help = "Example:\n  nanotele train --data out/dataset --inputs position-velocity --out out/pv.json\n  nanotele train --data out/dataset-12gpa --inputs position-velocity --init out/pv.json --out out/pv-12gpa.json\n\nFits on the training runs of one material, stops on its validation runs, and writes the model file atomically. Progress goes to a terminal only."
    )]
    Train {
        /// Dataset folder (from `nanotele collect`).
        #[arg(long)]
        data: PathBuf,
        /// Network inputs.
        #[arg(long, value_enum)]
        inputs: nanotele::experiment::learn::Inputs,
        /// Model file to write.
        #[arg(long)]
        out: PathBuf,
        /// Hidden tansig neurons (one hidden layer; ignored with --init).
        #[arg(long, default_value_t = 10)]
        hidden: u32,
        /// Base seed of the Nguyen-Widrow initialisations.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Warm start from this model file (same inputs).
        #[arg(long)]
        init: Option<PathBuf>,
        /// Material of the dataset to train on [default: the dataset's first].
        #[arg(long)]
        material: Option<String>,
        /// Training runs from different initialisations, best on validation kept [default: 3, or 1 with --init].
        #[arg(long)]
        restarts: Option<u32>,
        /// Largest number of epochs per run (trainlm's epochs).
        #[arg(long, default_value_t = 1000)]
        max_epochs: u32,
        /// Train on every N-th sample of the training and validation runs.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
        stride: u32,
    },
    /// Evaluate a network on the held-out (test) runs of a dataset, overall and per phase.
    #[command(
        after_help = "Example:\n  nanotele eval --model out/pv.json --data out/dataset --out out/eval-pv\n\nWrites DIR/eval.json (errors overall and per phase), DIR/eval.csv (network and recorded force per test sample) and DIR/eval_run_<id>.png/.svg (one test run)."
    )]
    Eval {
        /// Model file.
        #[arg(long)]
        model: PathBuf,
        /// Dataset folder.
        #[arg(long)]
        data: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "out/eval")]
        out: PathBuf,
        /// Material [default: the model's, else the dataset's first].
        #[arg(long)]
        material: Option<String>,
        /// Inputs expected of the model (checked against it).
        #[arg(long, value_enum)]
        inputs: Option<nanotele::experiment::learn::Inputs>,
        /// Test run to plot [default: the first].
        #[arg(long)]
        run: Option<u32>,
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
        /// A trained network (`nanotele train`): it renders the environment, with the physics
        /// alongside for the display (the paper's Fig. 8); the velocity estimate becomes the
        /// high-gain observer the network was trained on unless `velocity.method` is set.
        #[arg(long, value_name = "MODEL.json")]
        model: Option<PathBuf>,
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
        Command::Demo {
            scenario,
            out,
            quick,
            seed,
        } => {
            let s = load(&scenario)?;
            let start = std::time::Instant::now();
            let opts = nanotele::experiment::demo::DemoOptions { quick, seed };
            let summary = nanotele::experiment::demo::run_demo(&s, &out, opts, |step| {
                eprintln!("[{:5.1} s] {step}", start.elapsed().as_secs_f64());
            })
            .map_err(failed)?;
            print!("{}", nanotele::experiment::demo::table(&summary));
            println!(
                "report: {} ({:.1} s)",
                out.join("report.html").display(),
                start.elapsed().as_secs_f64()
            );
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
        Command::Velocity { scenario, out } => {
            let s = load(&scenario)?;
            let study = nanotele::experiment::velocity_study::velocity_study(&s);
            nanotele::experiment::velocity_study::write(&out, &study)
                .context("writing outputs")
                .map_err(failed)?;
            let sm = &study.summary;
            println!(
                "{} samples: differentiated RMS error {:.3} mm/s (peak {:.3}), observed (eps {} ms) RMS error {:.3} mm/s (peak {:.3}) -> {}",
                sm.samples,
                sm.differentiated.rms_m_per_s * 1e3,
                sm.differentiated.peak_m_per_s * 1e3,
                sm.observer.epsilon_s * 1e3,
                sm.observed.rms_m_per_s * 1e3,
                sm.observed.peak_m_per_s * 1e3,
                out.display()
            );
            Ok(())
        }
        Command::Collect {
            scenario,
            out,
            runs,
            seed,
            from_recording,
        } => {
            use nanotele::experiment::collect::{CollectError, collect, write};
            let s = load(&scenario)?;
            let mut c = if from_recording.is_empty() {
                collect(&s, runs, seed).map_err(|e| match e {
                    CollectError::TooFewRuns(_) => bad_input(e),
                    _ => failed(e),
                })?
            } else {
                nanotele::experiment::recording::from_recordings(&s, &from_recording)
                    .map_err(bad_input)?
            };
            write(&out, &mut c)
                .context("writing outputs")
                .map_err(failed)?;
            let m = &c.metadata;
            let hold = m.runs.iter().filter(|r| !r.reached_hold).count();
            println!(
                "{} runs ({} per material: {}), {} samples; split {} training, {} validation, {} test runs{} -> {}",
                m.runs.len(),
                m.runs.len() / m.materials.len().max(1),
                m.material_names(),
                c.rows.len(),
                m.split.training.len(),
                m.split.validation.len(),
                m.split.test.len(),
                if hold > 0 {
                    format!("; {hold} runs did not get back to the start")
                } else {
                    String::new()
                },
                out.display()
            );
            Ok(())
        }
        Command::Train {
            data,
            inputs,
            out,
            hidden,
            seed,
            init,
            material,
            restarts,
            max_epochs,
            stride,
        } => {
            use nanotele::experiment::learn::{TrainRequest, train_network};
            use nanotele::surrogate::model_file::ModelFile;
            use std::io::IsTerminal;
            let ds = nanotele::experiment::dataset::Dataset::load(&data).map_err(bad_input)?;
            let init_path = init.as_ref().map(|p| p.display().to_string());
            let init_model =
                match &init {
                    Some(p) => Some(ModelFile::load(p).map_err(|e| {
                        bad_input(anyhow::anyhow!("model file {}: {e}", p.display()))
                    })?),
                    None => None,
                };
            let req = TrainRequest {
                inputs,
                material: material.as_deref(),
                hidden: hidden as usize,
                restarts: restarts.map_or(if init.is_some() { 1 } else { 3 }, |r| r as usize),
                seed,
                init: init_model.as_ref().zip(init_path.as_deref()),
                lm: nanotele::surrogate::lm::LmOptions {
                    max_epochs: max_epochs as usize,
                    ..Default::default()
                },
                stride: stride as usize,
            };
            let terminal = std::io::stderr().is_terminal();
            let trained = train_network(&ds, &req, |p| {
                if terminal {
                    let r = p.record;
                    eprintln!(
                        "restart {}/{} epoch {:4} mu {:.1e} training mse {:.4e} validation mse {}",
                        p.restart + 1,
                        p.restarts,
                        r.epoch,
                        r.mu,
                        r.train_mse,
                        r.validation_mse
                            .map_or("-".to_string(), |v| format!("{v:.4e}"))
                    );
                }
            })
            .map_err(|e| {
                if e.is_bad_input() {
                    bad_input(e)
                } else {
                    failed(e)
                }
            })?;
            trained
                .model
                .save(&out)
                .context("writing the model file")
                .map_err(failed)?;
            let b = trained.outcome.best();
            println!(
                "{} network ({} hidden) on {}: {} training runs ({} samples), {} validation runs ({} samples); kept run {} of {} ({}): {} epochs (best {}), {}, validation RMS error {:.4e} N -> {}",
                inputs.name(),
                trained.model.layers[1..trained.model.layers.len() - 1]
                    .iter()
                    .map(|h| h.to_string())
                    .collect::<Vec<_>>()
                    .join("+"),
                trained.material,
                trained.training_runs.len(),
                trained.training_samples,
                trained.validation_runs.len(),
                trained.validation_samples,
                trained.outcome.best_restart + 1,
                trained.outcome.restarts.len(),
                b.seed
                    .map_or("warm start".to_string(), |s| format!("seed {s}")),
                b.epochs,
                b.best_epoch,
                b.stop,
                b.validation_rmse.unwrap_or(f64::NAN),
                out.display()
            );
            Ok(())
        }
        Command::Eval {
            model,
            data,
            out,
            material,
            inputs,
            run,
        } => {
            use nanotele::experiment::learn::{evaluate, write_evaluation};
            let ds = nanotele::experiment::dataset::Dataset::load(&data).map_err(bad_input)?;
            let path = model.display().to_string();
            let m = nanotele::surrogate::model_file::ModelFile::load(&model)
                .map_err(|e| bad_input(anyhow::anyhow!("model file {path}: {e}")))?;
            let classify = |e: nanotele::experiment::learn::LearnError| {
                if e.is_bad_input() {
                    bad_input(e)
                } else {
                    failed(e)
                }
            };
            let (ev, rows) =
                evaluate(&ds, &m, &path, material.as_deref(), inputs).map_err(classify)?;
            if let Some(r) = run {
                if !ev.test_runs.contains(&r) {
                    return Err(bad_input(
                        nanotele::experiment::learn::LearnError::NotATestRun {
                            run: r,
                            material: ev.material.clone(),
                            available: ev
                                .test_runs
                                .iter()
                                .map(u32::to_string)
                                .collect::<Vec<_>>()
                                .join(", "),
                        },
                    ));
                }
            }
            let plotted = write_evaluation(&out, &ev, &rows, run).map_err(failed)?;
            println!(
                "inputs [{}], material {}, test runs {:?} ({} samples), true force {:.4} .. {:.4} N",
                ev.inputs.join(", "),
                ev.material,
                ev.test_runs,
                ev.overall.samples,
                ev.force_range_n.0,
                ev.force_range_n.1
            );
            println!(
                "phase                   samples   RMS error [N]   normalised RMS   max |error| [N]"
            );
            for r in std::iter::once(&ev.overall).chain(&ev.phases) {
                println!(
                    "{:22} {:8}   {:13.4e}   {:12.3} %   {:15.4e}",
                    r.phase,
                    r.samples,
                    r.rms_n,
                    100.0 * r.normalised_rms,
                    r.max_abs_n
                );
            }
            println!("plot of test run {plotted} -> {}", out.display());
            Ok(())
        }
        Command::Serve {
            scenario,
            listen,
            rate,
            duration,
            model,
            out,
        } => serve(scenario, listen, rate, duration, model, out),
    }
}

/// Set by Ctrl-C (SIGINT) or SIGTERM: the session ramps its force down and ends.
static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn serve(
    mut args: ScenarioArgs,
    listen: Option<String>,
    rate: Option<f64>,
    duration: Option<f64>,
    model: Option<PathBuf>,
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
    if model.is_some()
        && !args
            .set
            .iter()
            .any(|o| o.trim_start().starts_with("velocity.method"))
    {
        // the network was trained on observed velocities (`nanotele collect`)
        args.set.push("velocity.method=high-gain-observer".into());
    }
    let s = load(&args)?;
    let model = model
        .map(|p| {
            nanotele::surrogate::model_file::ModelFile::load(&p)
                .map_err(|e| anyhow::anyhow!("--model {}: {e}", p.display()))
        })
        .transpose()
        .map_err(bad_input)?;
    if let Some(m) = &model {
        nanotele::environment::neural::NeuralEnvironment::new(m, &s).map_err(bad_input)?;
    }
    ctrlc::set_handler(|| STOP.store(true, std::sync::atomic::Ordering::Relaxed))
        .context("installing the Ctrl-C handler")
        .map_err(failed)?;
    let rec = nanotele::realtime::serve_with_model(&s, model.as_ref(), &STOP, |a| {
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
