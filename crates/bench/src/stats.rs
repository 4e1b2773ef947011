//! Summaries of repeated timings: the median every benchmark prints (and the minimum beside
//! it), and the per-step statistics of the simulation ([`StepStats`], defined by
//! `tessera-sim` because its shots report them too).

pub use tessera_sim::StepStats;
pub use tessera_sim::timing::quantile;

/// Median and minimum of repeated timings, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Timing {
    /// Median, milliseconds (the mean of the two middle samples for an even count).
    pub median_ms: f64,
    /// Minimum, milliseconds.
    pub min_ms: f64,
}

impl Timing {
    /// The median and minimum of these samples (milliseconds; zeros when empty).
    pub fn of(samples: &[f64]) -> Timing {
        let mut sorted = samples.to_vec();
        sorted.sort_by(f64::total_cmp);
        Timing {
            median_ms: median_of_sorted(&sorted),
            min_ms: sorted.first().copied().unwrap_or(0.0),
        }
    }
}

/// The median of these samples, in their own unit (0 when empty; the mean of the two middle
/// samples for an even count).
pub fn median(samples: &[f64]) -> f64 {
    let mut sorted = samples.to_vec();
    sorted.sort_by(f64::total_cmp);
    median_of_sorted(&sorted)
}

/// The mean of these samples (0 when empty).
pub fn mean(samples: &[f64]) -> f64 {
    if samples.is_empty() { 0.0 } else { samples.iter().sum::<f64>() / samples.len() as f64 }
}

fn median_of_sorted(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    match n {
        0 => 0.0,
        _ if n % 2 == 1 => sorted[n / 2],
        _ => 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]),
    }
}

/// Times `f` `runs` times (at least once), seconds per run, and keeps its last result.
///
/// # Errors
/// The first error of `f`.
pub fn time_runs<T, E>(
    runs: usize,
    mut f: impl FnMut() -> Result<T, E>,
) -> Result<(Vec<f64>, T), E> {
    let mut seconds = Vec::with_capacity(runs.max(1));
    let mut run = || -> Result<T, E> {
        let start = std::time::Instant::now();
        let value = f()?;
        seconds.push(start.elapsed().as_secs_f64());
        Ok(value)
    };
    let mut last = run()?;
    for _ in 1..runs {
        last = run()?;
    }
    Ok((seconds, last))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn medians_of_odd_and_even_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&[]), 0.0);
        assert_eq!(Timing::of(&[5.0, 2.0, 9.0]), Timing { median_ms: 5.0, min_ms: 2.0 });
        assert_eq!(mean(&[1.0, 2.0, 6.0]), 3.0);
        let mut calls = 0;
        let (times, last) = time_runs(0, || -> Result<i32, ()> {
            calls += 1;
            Ok(calls)
        })
        .unwrap_or_default();
        assert_eq!((times.len(), last), (1, 1));
    }
}
