//! Summaries of per-step times: what a shot reports about where its time went (the effects'
//! costs, the simulation's phases), and what the benchmarks print.

use crate::{RapierPhases, StepReport};

/// Statistics of per-step times, milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepStats {
    /// Median (the nearest rank).
    pub median: f64,
    /// 90th percentile (the nearest rank).
    pub p90: f64,
    /// Slowest step.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl StepStats {
    /// Statistics of a list of times (zeros when empty).
    pub fn of(times: &[f64]) -> StepStats {
        if times.is_empty() {
            return StepStats::default();
        }
        let mut t = times.to_vec();
        t.sort_by(f64::total_cmp);
        StepStats {
            median: quantile(&t, 0.5),
            p90: quantile(&t, 0.9),
            max: quantile(&t, 1.0),
            mean: t.iter().sum::<f64>() / t.len() as f64,
        }
    }
}

impl StepReport {
    /// The median of each field over these steps (zeros when empty).
    pub fn median_of(steps: &[StepReport]) -> StepReport {
        let median = |f: fn(&StepReport) -> f64| {
            StepStats::of(&steps.iter().map(f).collect::<Vec<_>>()).median
        };
        StepReport {
            recall_ms: median(|s| s.recall_ms),
            physics_ms: median(|s| s.physics_ms),
            readback_ms: median(|s| s.readback_ms),
            pairs: median(|s| s.pairs as f64) as usize,
            touching: median(|s| s.touching as f64) as usize,
            rapier: RapierPhases {
                broad_phase_ms: median(|s| s.rapier.broad_phase_ms),
                narrow_phase_ms: median(|s| s.rapier.narrow_phase_ms),
                islands_ms: median(|s| s.rapier.islands_ms),
                solver_ms: median(|s| s.rapier.solver_ms),
                integrate_ms: median(|s| s.rapier.integrate_ms),
                ccd_ms: median(|s| s.rapier.ccd_ms),
            },
        }
    }
}

/// The value at fraction `q` (0 to 1) of sorted `values`, the nearest rank (0 when empty).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let last = sorted.len().saturating_sub(1);
    sorted.get((last as f64 * q).round() as usize).copied().unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_statistics() {
        let s = StepStats::of(&[4.0, 1.0, 3.0, 2.0, 10.0]);
        assert_eq!((s.median, s.p90, s.max, s.mean), (3.0, 10.0, 10.0, 4.0));
        assert_eq!(StepStats::of(&[]), StepStats::default());
        let r = StepReport::median_of(&[
            StepReport { physics_ms: 2.0, pairs: 5, ..Default::default() },
            StepReport { physics_ms: 6.0, pairs: 9, ..Default::default() },
            StepReport { physics_ms: 4.0, pairs: 7, ..Default::default() },
        ]);
        assert_eq!((r.physics_ms, r.pairs), (4.0, 7));
    }
}
