//! `nanotele passivity`: OSP and ISP indices of a recorded input/output pair.

use super::{Failure, bad_input};
use std::path::PathBuf;

/// Passivity indices (OSP rho, ISP phi) of an input/output record (eq. 10).
#[derive(clap::Args)]
#[command(
    after_help = "Example:\n  nanotele passivity out/run/timeseries.csv --input master_velocity_m_per_s --output rendered_force_n\n\nPrints the largest rho and phi for which eq. 10 holds with a storage that starts at zero."
)]
pub struct Args {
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
}

pub fn run(a: Args) -> Result<(), Failure> {
    let r = nanotele_lab::record::indices_from_csv(
        &a.file,
        &a.input,
        &a.output,
        a.dt,
        a.initial_storage,
    )
    .map_err(bad_input)?;
    println!("{r}");
    Ok(())
}
