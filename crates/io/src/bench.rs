//! A fixed PLY workload for benchmarks: write and read a point cloud with normals, binary
//! and ASCII, several times, and report median and minimum times. `benches/ply.rs` prints
//! it; a command line can run it too.

use std::path::Path;
use std::time::Instant;

use glam::Vec3;
use tessera_core::{PointCloud, Rng};

use crate::IoError;
use crate::ply::{PlyFormat, read_ply_cloud, write_ply_cloud};

/// Median and minimum of repeated timings, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Timing {
    /// Median, milliseconds.
    pub median_ms: f64,
    /// Minimum, milliseconds.
    pub min_ms: f64,
}

impl Timing {
    /// The median and minimum of these samples (milliseconds).
    pub fn from_samples(samples: &mut [f64]) -> Timing {
        if samples.is_empty() {
            return Timing::default();
        }
        samples.sort_by(f64::total_cmp);
        let m = samples.len() / 2;
        let median =
            if samples.len() % 2 == 1 { samples[m] } else { 0.5 * (samples[m - 1] + samples[m]) };
        Timing { median_ms: median, min_ms: samples[0] }
    }
}

/// What [`ply_benchmark`] measured.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlyBenchFigures {
    /// Points in the cloud.
    pub points: usize,
    /// Repetitions of each measurement.
    pub runs: usize,
    /// Size of the binary file, bytes.
    pub binary_bytes: u64,
    /// Size of the ASCII file, bytes.
    pub ascii_bytes: u64,
    /// Reading the binary file (whole file into memory, then decoding).
    pub read_binary: Timing,
    /// Reading the ASCII file.
    pub read_ascii: Timing,
    /// Writing the binary file.
    pub write_binary: Timing,
    /// Writing the ASCII file.
    pub write_ascii: Timing,
}

/// A deterministic cloud of `points` points on a unit sphere with outward normals.
pub fn sphere_cloud(points: usize, seed: u64) -> PointCloud {
    let mut rng = Rng::new(seed);
    let normals: Vec<Vec3> = (0..points).map(|_| rng.unit_vec3()).collect();
    PointCloud { positions: normals.clone(), normals: Some(normals), colors: None }
}

fn time(runs: usize, mut f: impl FnMut() -> Result<(), IoError>) -> Result<Timing, IoError> {
    let mut samples = Vec::with_capacity(runs);
    for _ in 0..runs.max(1) {
        let t = Instant::now();
        f()?;
        samples.push(t.elapsed().as_secs_f64() * 1e3);
    }
    Ok(Timing::from_samples(&mut samples))
}

/// Writes a `points`-point cloud with normals as binary and ASCII PLY in `dir`, then times
/// `runs` writes and reads of each. Checks that every read gives the cloud back exactly.
pub fn ply_benchmark(points: usize, runs: usize, dir: &Path) -> Result<PlyBenchFigures, IoError> {
    let cloud = sphere_cloud(points, 1);
    let bin = dir.join("bench_binary.ply");
    let ascii = dir.join("bench_ascii.ply");
    let check = |read: PointCloud, path: &Path| {
        if read == cloud {
            Ok(())
        } else {
            Err(IoError::Inconsistent {
                path: path.to_path_buf(),
                message: "the cloud read back differs from the one written".into(),
            })
        }
    };
    let write_binary = time(runs, || write_ply_cloud(&bin, &cloud, PlyFormat::BinaryLittleEndian))?;
    let write_ascii = time(runs, || write_ply_cloud(&ascii, &cloud, PlyFormat::Ascii))?;
    // The check runs outside the timed part.
    let mut last = PointCloud::default();
    let read_binary = time(runs, || {
        last = read_ply_cloud(&bin)?;
        Ok(())
    })?;
    check(std::mem::take(&mut last), &bin)?;
    let read_ascii = time(runs, || {
        last = read_ply_cloud(&ascii)?;
        Ok(())
    })?;
    check(last, &ascii)?;
    let size = |p: &Path| {
        std::fs::metadata(p)
            .map(|m| m.len())
            .map_err(|source| IoError::Read { path: p.to_path_buf(), source })
    };
    Ok(PlyBenchFigures {
        points,
        runs,
        binary_bytes: size(&bin)?,
        ascii_bytes: size(&ascii)?,
        read_binary,
        read_ascii,
        write_binary,
        write_ascii,
    })
}

/// CPU time of this process (user + system, all threads), seconds, from `/proc/self/stat`
/// (its 14th and 15th fields, in the kernel's USER_HZ ticks of 1/100 s); `None` where there
/// is no such file (not Linux). On a shared machine this is disturbed much less by other
/// processes than wall time, so the benchmarks print it beside their wall times.
pub fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    parse_cpu_seconds(&stat)
}

/// [`process_cpu_seconds`] as the clock the simulation and effects benchmarks take
/// (`BenchSettings::cpu_clock`), or `None` where this system does not give it.
pub fn cpu_clock() -> Option<fn() -> f64> {
    process_cpu_seconds().map(|_| (|| process_cpu_seconds().unwrap_or(0.0)) as fn() -> f64)
}

/// utime + stime of a `/proc/PID/stat` line, seconds.
fn parse_cpu_seconds(stat: &str) -> Option<f64> {
    // The command name may hold spaces and parentheses: the fields after it start after the
    // last ')'; utime and stime are then the 12th and 13th.
    let rest = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

#[cfg(test)]
mod cpu_tests {
    use super::*;

    #[test]
    fn stat_lines_give_utime_plus_stime() {
        let line = "1234 (a (weird) name) R 1 2 3 4 5 6 7 8 9 10 250 50 0 0 20 0 4 0 100";
        assert_eq!(parse_cpu_seconds(line), Some(3.0));
        assert_eq!(parse_cpu_seconds("garbage"), None);
        assert_eq!(parse_cpu_seconds("1 (x) R 1 2"), None);
        if std::path::Path::new("/proc/self/stat").exists() {
            assert!(process_cpu_seconds().is_some_and(|s| s >= 0.0));
        }
    }
}
