//! The PLY workload: write and read a point cloud with normals, binary and ASCII, several
//! times, and report median and minimum times (`benches/ply.rs` prints it).

use std::path::Path;
use std::time::Instant;

use glam::Vec3;
use tessera_core::{PointCloud, Rng};

use tessera_io::IoError;
use tessera_io::ply::{PlyFormat, read_ply_cloud, write_ply_cloud};

use crate::stats::Timing;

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
    Ok(Timing::of(&samples))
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
