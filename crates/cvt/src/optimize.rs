//! Minimisation of the CVT energy: L-BFGS with one combined energy-and-gradient evaluation
//! per trial point, or Lloyd's relaxation.
//!
//! L-BFGS (Liu and Nocedal) keeps the last `history` step and gradient-change pairs. Its
//! initial inverse Hessian is the per-site preconditioner `1 / (2 m_i)`: the CVT energy's
//! Hessian is close to `2 m_i` per site, so the first step (and any restart) is exactly a
//! Lloyd step, moving every site to its cell's centroid. A trial point is accepted when the
//! energy decreases enough (Armijo); otherwise the step is halved. When no halving helps, the
//! history is dropped and a Lloyd step is taken, which never increases the energy, so every
//! iteration decreases it.

use std::time::Instant;

use glam::DVec3;

use crate::CvtError;
use crate::evaluate::{Evaluation, Evaluator};
use crate::settings::STALL_WINDOW;
pub use crate::settings::{Method, OptimizeSettings};

/// What one iteration reached, reported through the callback.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationReport {
    /// Iteration number, from 1 (0 is the starting point).
    pub iteration: usize,
    /// CVT energy after the iteration, m^5.
    pub energy: f64,
    /// Euclidean norm of the gradient after the iteration.
    pub gradient_norm: f64,
    /// Seconds since the optimisation started.
    pub seconds: f64,
    /// Energy-and-gradient evaluations so far.
    pub evaluations: usize,
    /// Length of the accepted step along the search direction (1 = full step).
    pub step: f64,
}

fn dot(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x.dot(*y)).sum()
}

/// Moves `sites` to lower the CVT energy. `current` must hold the evaluation at `sites` (or
/// be empty: it is computed first) and holds the evaluation at the returned sites.
/// `callback` is called after every iteration, and once with iteration 0 at the start.
///
/// # Errors
/// [`CvtError::InvalidSetting`] for bad settings ([`OptimizeSettings::validate`]), or when
/// the evaluator fails.
pub fn optimize(
    evaluator: &mut dyn Evaluator,
    sites: &mut [DVec3],
    current: &mut Evaluation,
    settings: &OptimizeSettings,
    callback: &mut dyn FnMut(&IterationReport),
) -> Result<Vec<IterationReport>, CvtError> {
    settings.validate()?;
    let start = Instant::now();
    let n = sites.len();
    let mut evaluations = 0;
    if current.gradient.len() != n {
        evaluator.evaluate(sites, current)?;
        evaluations += 1;
    }
    let mut history = Vec::with_capacity(settings.iterations + 1);
    let g0 = dot(&current.gradient, &current.gradient).sqrt();
    let report0 = IterationReport {
        iteration: 0,
        energy: current.energy,
        gradient_norm: g0,
        seconds: start.elapsed().as_secs_f64(),
        evaluations,
        step: 0.0,
    };
    callback(&report0);
    history.push(report0);
    if n == 0 {
        return Ok(history);
    }

    let m = settings.history.max(1);
    let mut s_hist: Vec<Vec<DVec3>> = Vec::with_capacity(m);
    let mut y_hist: Vec<Vec<DVec3>> = Vec::with_capacity(m);
    let mut rho: Vec<f64> = Vec::with_capacity(m);
    let mut dir = vec![DVec3::ZERO; n];
    let mut trial_sites = vec![DVec3::ZERO; n];
    let mut trial = Evaluation::default();
    let mut alpha_buf = vec![0.0; m];

    for it in 1..=settings.iterations {
        let gnorm = dot(&current.gradient, &current.gradient).sqrt();
        if gnorm == 0.0
            || (settings.relative_tolerance > 0.0 && gnorm <= settings.relative_tolerance * g0)
        {
            break;
        }
        // Preconditioner: 1 / (2 m_i), with the mean mass for empty cells.
        let mean_mass = current.volumes.iter().sum::<f64>() / n as f64;
        let precond = |i: usize| -> f64 {
            let mi = current.volumes[i];
            0.5 / if mi > 1e-12 * mean_mass { mi } else { mean_mass.max(1e-300) }
        };
        let lloyd_dir = |dir: &mut [DVec3]| {
            for (i, d) in dir.iter_mut().enumerate() {
                *d = -current.gradient[i] * precond(i);
            }
        };
        match settings.method {
            Method::Lloyd => lloyd_dir(&mut dir),
            Method::Lbfgs => {
                // Two-loop recursion.
                let k = s_hist.len();
                dir.copy_from_slice(&current.gradient);
                for j in (0..k).rev() {
                    let a = rho[j] * dot(&s_hist[j], &dir);
                    alpha_buf[j] = a;
                    for (d, y) in dir.iter_mut().zip(&y_hist[j]) {
                        *d -= *y * a;
                    }
                }
                let gamma = if k > 0 {
                    let y = &y_hist[k - 1];
                    let yhy: f64 =
                        y.iter().enumerate().map(|(i, v)| v.length_squared() * precond(i)).sum();
                    if yhy > 0.0 { 1.0 / (rho[k - 1] * yhy) } else { 1.0 }
                } else {
                    1.0
                };
                for (i, d) in dir.iter_mut().enumerate() {
                    *d *= gamma * precond(i);
                }
                for j in 0..k {
                    let b = rho[j] * dot(&y_hist[j], &dir);
                    let c = alpha_buf[j] - b;
                    for (d, s) in dir.iter_mut().zip(&s_hist[j]) {
                        *d += *s * c;
                    }
                }
                for d in dir.iter_mut() {
                    *d = -*d;
                }
                if dot(&dir, &current.gradient) >= 0.0 {
                    s_hist.clear();
                    y_hist.clear();
                    rho.clear();
                    lloyd_dir(&mut dir);
                }
            }
        }

        // Line search (Armijo, halving), then the Lloyd fallback.
        let slope = dot(&dir, &current.gradient);
        let mut step = 1.0;
        let mut accepted = false;
        let tries = if settings.method == Method::Lloyd { 1 } else { 8 };
        for attempt in 0..=tries {
            let lloyd_fallback = attempt == tries && settings.method == Method::Lbfgs;
            if lloyd_fallback {
                s_hist.clear();
                y_hist.clear();
                rho.clear();
                lloyd_dir(&mut dir);
                step = 1.0;
            }
            for i in 0..n {
                trial_sites[i] = sites[i] + dir[i] * step;
            }
            evaluator.evaluate(&trial_sites, &mut trial)?;
            evaluations += 1;
            let armijo = trial.energy <= current.energy + 1e-4 * step * slope.min(0.0);
            if settings.method == Method::Lloyd || lloyd_fallback || armijo {
                accepted = lloyd_fallback || armijo || trial.energy <= current.energy;
                break;
            }
            step *= 0.5;
        }
        if !accepted && trial.energy > current.energy {
            // Even Lloyd's step went up (it cannot for exact integrals: rounding at a
            // converged point). Stop here.
            break;
        }
        // Update the history with s = step, y = change of gradient.
        if settings.method == Method::Lbfgs {
            let s: Vec<DVec3> = (0..n).map(|i| trial_sites[i] - sites[i]).collect();
            let y: Vec<DVec3> = (0..n).map(|i| trial.gradient[i] - current.gradient[i]).collect();
            let sy = dot(&s, &y);
            if sy > 1e-12 * dot(&s, &s).sqrt() * dot(&y, &y).sqrt() {
                if s_hist.len() == m {
                    s_hist.remove(0);
                    y_hist.remove(0);
                    rho.remove(0);
                }
                s_hist.push(s);
                y_hist.push(y);
                rho.push(1.0 / sy);
            }
        }
        sites.copy_from_slice(&trial_sites);
        std::mem::swap(current, &mut trial);
        let report = IterationReport {
            iteration: it,
            energy: current.energy,
            gradient_norm: dot(&current.gradient, &current.gradient).sqrt(),
            seconds: start.elapsed().as_secs_f64(),
            evaluations,
            step,
        };
        callback(&report);
        history.push(report);
        // Converged: the last STALL_WINDOW iterations together gained almost nothing.
        if settings.stall_tolerance > 0.0
            && let Some(before) =
                history.len().checked_sub(STALL_WINDOW + 1).map(|k| history[k].energy)
            && before - current.energy <= settings.stall_tolerance * current.energy.abs()
        {
            break;
        }
    }
    Ok(history)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A separable quadratic with known minimum, as an evaluator.
    struct Quadratic {
        target: Vec<DVec3>,
        weight: Vec<f64>,
    }

    impl Evaluator for Quadratic {
        fn evaluate(&mut self, sites: &[DVec3], out: &mut Evaluation) -> Result<(), CvtError> {
            out.energy = 0.0;
            out.gradient.clear();
            out.volumes.clear();
            for (i, &x) in sites.iter().enumerate() {
                let d = x - self.target[i];
                out.energy += self.weight[i] * d.length_squared();
                out.gradient.push(2.0 * self.weight[i] * d);
                out.volumes.push(1.0);
            }
            Ok(())
        }
    }

    #[test]
    fn lbfgs_minimises_an_ill_scaled_quadratic() {
        let n = 20;
        let target: Vec<DVec3> = (0..n).map(|i| DVec3::splat(i as f64)).collect();
        let weight: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
        let mut q = Quadratic { target: target.clone(), weight };
        let mut sites = vec![DVec3::ZERO; n];
        let mut cur = Evaluation::default();
        let mut last = f64::INFINITY;
        let settings = OptimizeSettings { iterations: 40, ..Default::default() };
        let hist = optimize(&mut q, &mut sites, &mut cur, &settings, &mut |r| {
            assert!(r.energy <= last);
            last = r.energy;
        })
        .unwrap();
        assert!(hist.last().unwrap().energy < 1e-10 * hist[0].energy, "{:?}", hist.last());
    }
}
