//! `tessera bench cvt`: times the whole CVT from a mesh (shape build, random sites,
//! optimisation, output cells) for 5000 and 14455 cells, 0 and 10 iterations, on the built-in
//! runner and on `spot_triangulated.obj` (skipped with a message when the data folder is
//! absent), with the quality figures of the last run, and the marching-cubes voxel baseline at
//! the same cell counts (Table 1 of the paper). `--smoke` runs a tiny size once, so CI keeps
//! the benchmark from rotting.

use std::path::PathBuf;

use anyhow::Result;
use tessera_bench::cvt::{self, CvtBenchSettings, CvtRow};
use tessera_cvt::Device;

/// Arguments of `tessera bench cvt`.
#[derive(Debug, clap::Args)]
pub struct CvtArgs {
    /// Runs per configuration (the median is printed).
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// A tiny size, once (for CI).
    #[arg(long)]
    pub smoke: bool,
    /// The data folder holding static/spot_triangulated.obj.
    #[arg(long, default_value = "../shared/data")]
    pub data: PathBuf,
    /// Surface points sampled for the input-to-boundary distance.
    #[arg(long, default_value_t = 50_000)]
    pub points: usize,
    /// Where the energy and gradient are evaluated: cpu, gpu or auto (as `tessera cvt`).
    #[arg(long, default_value = "cpu")]
    pub device: String,
}

/// Runs `tessera bench cvt`. Prints even under `--quiet`: the table is the output.
pub fn run(args: &CvtArgs) -> Result<()> {
    let Some(device) = Device::from_name(&args.device) else {
        return Err(super::bad_input(format!("--device {}: use cpu, gpu or auto", args.device)));
    };
    let settings = if args.smoke {
        CvtBenchSettings { device, ..CvtBenchSettings::smoke() }
    } else {
        CvtBenchSettings {
            runs: args.runs.max(1),
            data: Some(args.data.clone()),
            points: args.points,
            device,
            ..Default::default()
        }
    };
    crate::outln!("tessera bench cvt: {}, device {device}", tessera_bench::clock::machine_line());
    let (shapes, skipped) = cvt::shapes(&settings)?;
    for line in &skipped {
        crate::outln!("{line}");
    }
    crate::outln!("{}", CvtRow::header());
    cvt::run(&settings, &shapes, &mut |row| crate::outln!("{row}"))?;
    crate::outln!(
        "mean dist: mean distance from {} surface samples to the cells' boundary surface (m)",
        settings.points
    );
    Ok(())
}
