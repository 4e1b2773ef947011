//! Heat diffusion (paper section 7.1.2): a temperature spreads over the cell adjacency graph,
//! `F_t = exp(-t L) F_0` with `L` the graph Laplacian, and a cell is released when its
//! temperature passes a threshold.
//!
//! # The kernel
//!
//! [`HeatKernel`] applies `exp(-tau L)` to a vector by its Chebyshev expansion. The spectrum
//! of `L` lies in `[0, b]` with `b` the Gershgorin bound (twice the largest weighted degree);
//! with `X = 2 L / b - I`, whose spectrum lies in `[-1, 1]`,
//!
//! `exp(-tau L) = e^-a (I_0(a) + 2 sum_k (-1)^k I_k(a) T_k(X))`, `a = tau b / 2`,
//!
//! where `I_k` are the modified Bessel functions (computed by Miller's backward recurrence,
//! normalised by `I_0 + 2 sum I_k = e^a`) and `T_k(X) f` follows the three-term recurrence, one
//! sparse product per term. The series is cut where the remaining coefficients sum below the
//! tolerance (default 1e-12 of the vector's norm, since `|T_k(X)| <= 1`); about
//! `sqrt(2 a ln(1/tol))` terms for large `a`. The effect applies the kernel of one step to the
//! current temperatures at every step, so a shot of any length costs the same per step and no
//! eigendecomposition is ever formed. Heat cannot cross between connected components: `L` has
//! no entry between them, so every product keeps a component that starts cold exactly at zero.
//!
//! # Units
//!
//! The paper's combinatorial Laplacian measures distance in cells. The rate is given as a
//! diffusivity `D` in square metres per second and turned into graph time with the mean cell
//! size `s`: `t_graph = D t / s^2`, so the same setting spreads the same distance whatever the
//! cell count. With a held source and a threshold of half the source temperature, the release
//! front of a flat source is at about `sqrt(D t)` metres after `t` seconds.

use serde::{Deserialize, Serialize};
use tessera_core::Adjacency;
use tessera_core::settings::{SettingVisitor, Walk, choice_of, table};
use tessera_sim::SimWorld;

use crate::error::{check, check_nonneg, check_time};
use crate::select::{Region, Selection};
use crate::{Effect, EffectContext, EffectError};

/// Edge weights of the Laplacian (serde: `"combinatorial"`, `"facet_area"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeatWeighting {
    /// Every shared facet counts 1 (the paper's combinatorial Laplacian; default).
    #[default]
    Combinatorial,
    /// Each shared facet counts its area over the mean facet area: heat flows more through
    /// large facets, which makes the spread rounder on irregular cells.
    FacetArea,
}

/// `exp(-tau L)` for a graph Laplacian, applied by a Chebyshev expansion (see the module docs).
#[derive(Debug, Clone)]
pub struct HeatKernel {
    offsets: Vec<u32>,
    neighbors: Vec<u32>,
    /// Edge weights, or `None` for the combinatorial Laplacian (all 1).
    weights: Option<Vec<f64>>,
    degree: Vec<f64>,
    bound: f64,
    tau: f64,
    /// Chebyshev coefficients `c_0 .. c_m` (the halved `c_0` included).
    coeffs: Vec<f64>,
    prev: Vec<f64>,
    cur: Vec<f64>,
    sum: Vec<f64>,
}

/// `e^-a I_k(a)` for `k = 0 ..= m`, by Miller's backward recurrence from `start > m`.
fn scaled_bessel(a: f64, m: usize) -> Vec<f64> {
    if a <= 0.0 {
        let mut v = vec![0.0; m + 1];
        v[0] = 1.0;
        return v;
    }
    // Start far enough above m that the recurrence has forgotten its arbitrary start.
    let start = m + 30 + (10.0 * a.sqrt()) as usize;
    let mut vals = vec![0.0; start + 2];
    let (mut next, mut cur) = (0.0f64, 1e-300f64);
    vals[start] = cur;
    for k in (1..=start).rev() {
        // I_{k-1} = I_{k+1} + (2k / a) I_k
        let prev = next + (2.0 * k as f64 / a) * cur;
        next = cur;
        cur = prev;
        vals[k - 1] = cur;
        if cur > 1e250 {
            for v in &mut vals[k - 1..=start] {
                *v *= 1e-250;
            }
            next *= 1e-250;
            cur *= 1e-250;
        }
    }
    // e^a = I_0 + 2 sum_{k >= 1} I_k: normalise by it. Sum from the small end for accuracy.
    let mut s = 0.0;
    for k in (1..=start).rev() {
        s += 2.0 * vals[k];
    }
    s += vals[0];
    vals.truncate(m + 1);
    for v in &mut vals {
        *v /= s;
    }
    vals
}

impl HeatKernel {
    /// The kernel `exp(-tau L)` of the graph `adjacency` with the given weighting; the series is
    /// cut at `tolerance` (relative to the vector's norm; 1e-12 is a good value).
    pub fn new(
        adjacency: &Adjacency,
        weighting: HeatWeighting,
        tau: f64,
        tolerance: f64,
    ) -> Result<Self, EffectError> {
        check_nonneg("heat", "graph time (tau)", tau, false)?;
        check(
            tolerance.is_finite() && tolerance > 0.0 && tolerance < 1.0,
            "heat",
            "tolerance",
            tolerance,
            "in (0, 1)",
        )?;
        let n = adjacency.len();
        let weights = match weighting {
            HeatWeighting::Combinatorial => None,
            HeatWeighting::FacetArea => {
                let finite: Vec<f64> =
                    adjacency.areas.iter().copied().filter(|a| a.is_finite() && *a > 0.0).collect();
                let mean = if finite.is_empty() {
                    1.0
                } else {
                    finite.iter().sum::<f64>() / finite.len() as f64
                };
                Some(
                    adjacency
                        .areas
                        .iter()
                        .map(|&a| if a.is_finite() && a > 0.0 { a / mean } else { 0.0 })
                        .collect::<Vec<f64>>(),
                )
            }
        };
        let degree: Vec<f64> = (0..n)
            .map(|c| {
                let (a, b) = (adjacency.offsets[c] as usize, adjacency.offsets[c + 1] as usize);
                match &weights {
                    None => (b - a) as f64,
                    Some(w) => w[a..b].iter().sum(),
                }
            })
            .collect();
        // Gershgorin: every eigenvalue of L lies within d_i of d_i for some row i.
        let bound = 2.0 * degree.iter().copied().fold(0.0f64, f64::max);
        let a = tau * bound / 2.0;
        // Enough terms for the coefficients (decreasing in k beyond a) to sum below the
        // tolerance: grow the computed range until the tail is small.
        let mut m = (a + 6.0 * (a + 1.0).sqrt() + 10.0) as usize;
        let coeffs = loop {
            let bessel = scaled_bessel(a, m + 20);
            let tail: f64 = bessel[m..].iter().map(|v| 2.0 * v).sum();
            if tail < tolerance || m > 100_000 {
                // Cut as early as the tolerance allows.
                let mut keep = m;
                let mut acc = tail;
                while keep > 1 && acc + 2.0 * bessel[keep - 1] < tolerance {
                    acc += 2.0 * bessel[keep - 1];
                    keep -= 1;
                }
                let mut c: Vec<f64> = (0..keep)
                    .map(|k| if k % 2 == 0 { 2.0 * bessel[k] } else { -2.0 * bessel[k] })
                    .collect();
                c[0] = bessel[0];
                break c;
            }
            m *= 2;
        };
        Ok(HeatKernel {
            offsets: adjacency.offsets.clone(),
            neighbors: adjacency.neighbors.clone(),
            weights,
            degree,
            bound,
            tau,
            coeffs,
            prev: vec![0.0; n],
            cur: vec![0.0; n],
            sum: vec![0.0; n],
        })
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.degree.len()
    }

    /// Whether the graph has no cell.
    pub fn is_empty(&self) -> bool {
        self.degree.is_empty()
    }

    /// The graph time `tau` of one application.
    pub fn tau(&self) -> f64 {
        self.tau
    }

    /// The Gershgorin bound on the Laplacian's largest eigenvalue.
    pub fn spectral_bound(&self) -> f64 {
        self.bound
    }

    /// Degree of the polynomial: sparse products per application.
    pub fn degree(&self) -> usize {
        self.coeffs.len().saturating_sub(1)
    }

    /// `y = L x` (for tests and other uses of the Laplacian).
    ///
    /// # Panics
    /// If `x` or `y` does not have one entry per cell.
    pub fn laplacian(&self, x: &[f64], y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate() {
            let (a, b) = (self.offsets[i] as usize, self.offsets[i + 1] as usize);
            let s = self.row_sum(a, b, x);
            *yi = self.degree[i] * x[i] - s;
        }
    }

    #[inline]
    fn row_sum(&self, a: usize, b: usize, x: &[f64]) -> f64 {
        let nb = &self.neighbors[a..b];
        match &self.weights {
            None => nb.iter().map(|&j| x[j as usize]).sum(),
            Some(w) => nb.iter().zip(&w[a..b]).map(|(&j, &wj)| wj * x[j as usize]).sum(),
        }
    }

    /// `f = exp(-tau L) f`.
    ///
    /// # Panics
    /// If `f` does not have one entry per cell.
    pub fn apply(&mut self, f: &mut [f64]) {
        let n = self.len();
        assert_eq!(f.len(), n, "one temperature per cell");
        let m = self.coeffs.len();
        if m <= 1 || self.bound == 0.0 {
            let c0 = self.coeffs.first().copied().unwrap_or(1.0);
            if self.bound == 0.0 {
                return; // no edges: nothing moves
            }
            f.iter_mut().for_each(|v| *v *= c0);
            return;
        }
        let scale = 2.0 / self.bound;
        let mut prev = std::mem::take(&mut self.prev);
        let mut cur = std::mem::take(&mut self.cur);
        let mut sum = std::mem::take(&mut self.sum);
        // T_0 f = f, T_1 f = X f.
        prev.copy_from_slice(f);
        let (c0, c1) = (self.coeffs[0], self.coeffs[1]);
        for i in 0..n {
            let (a, b) = (self.offsets[i] as usize, self.offsets[i + 1] as usize);
            let lx = self.degree[i] * f[i] - self.row_sum(a, b, f);
            cur[i] = scale * lx - f[i];
            sum[i] = c0 * f[i] + c1 * cur[i];
        }
        // T_{k+1} = 2 X T_k - T_{k-1}, written over T_{k-1} (each entry is read once first).
        for &ck in &self.coeffs[2..] {
            for i in 0..n {
                let (a, b) = (self.offsets[i] as usize, self.offsets[i + 1] as usize);
                let lx = self.degree[i] * cur[i] - self.row_sum(a, b, &cur);
                let next = 2.0 * (scale * lx - cur[i]) - prev[i];
                prev[i] = next;
                sum[i] += ck * next;
            }
            std::mem::swap(&mut prev, &mut cur);
        }
        f.copy_from_slice(&sum);
        self.prev = prev;
        self.cur = cur;
        self.sum = sum;
    }
}

/// Settings of [`HeatDiffusion`]. The serde form is the scene file's `kind = "heat"` table;
/// missing keys keep their defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HeatSettings {
    /// The cells heated at the start (default the top 10% of the shape along +Y in the rest
    /// frame, the head: the paper's example). It must select at least one cell.
    pub source: Selection,
    /// Temperature of the source cells, dimensionless, finite (default 1); every other cell
    /// starts at 0.
    pub source_temperature: f64,
    /// Whether the source cells are held at their temperature (default true: a fire that
    /// keeps burning, so the release front keeps advancing). False is the paper's one-off
    /// initial distribution, which spreads and cools: releases stop once every cell is below
    /// the threshold.
    pub hold_source: bool,
    /// A cell is released when its temperature reaches this, dimensionless (the source's
    /// temperature is the scale), finite (default 0.5).
    pub threshold: f64,
    /// Diffusivity `D`, square metres per second, `>= 0` (default 0.05: the front of a held
    /// flat source is about `sqrt(D t)` away, 0.22 m after 1 s, 0.5 m after 5 s, 1.7 m after
    /// 56 s). Each step of `dt` seconds applies the graph time `D dt / cell_size^2`, so the
    /// spread in metres does not depend on the cell count (module docs).
    pub diffusivity: f64,
    /// When the heat starts to spread, seconds (default 0). It starts at the first step at or
    /// after this time; before it, nothing happens.
    pub start_time: f64,
    /// Edge weights (default combinatorial, as in the paper).
    pub weighting: HeatWeighting,
    /// Truncation of the Chebyshev series, relative to the temperatures' norm, in (0, 1)
    /// (default 1e-12).
    pub tolerance: f64,
    /// The cells that may be released (default all, in the rest frame). Heat still flows
    /// through the others.
    pub cells: Selection,
}

impl Default for HeatSettings {
    fn default() -> Self {
        HeatSettings {
            source: Selection::rest(Region::Top { axis: glam::Vec3::Y, fraction: 0.1 }),
            source_temperature: 1.0,
            hold_source: true,
            threshold: 0.5,
            diffusivity: 0.05,
            start_time: 0.0,
            weighting: HeatWeighting::Combinatorial,
            tolerance: 1e-12,
            cells: Selection::default(),
        }
    }
}

impl HeatSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), EffectError> {
        check(
            self.source_temperature.is_finite(),
            "heat",
            "source_temperature",
            self.source_temperature,
            "finite",
        )?;
        check(self.threshold.is_finite(), "heat", "threshold", self.threshold, "finite")?;
        check_nonneg("heat", "diffusivity", self.diffusivity, false)?;
        check_time("heat", "start_time", self.start_time)?;
        check(
            self.tolerance.is_finite() && self.tolerance > 0.0 && self.tolerance < 1.0,
            "heat",
            "tolerance",
            self.tolerance,
            "in (0, 1)",
        )?;
        self.source.validate_in("heat", "source")?;
        self.cells.validate_in("heat", "cells")
    }
}

impl Walk for HeatSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        table(v, "source", &mut self.source);
        v.number("source_temperature", &mut self.source_temperature, 0.0..=5.0, "");
        v.switch("hold_source", &mut self.hold_source);
        v.number("threshold", &mut self.threshold, 0.0..=2.0, "");
        v.number("diffusivity", &mut self.diffusivity, 0.0..=0.5, "m²/s");
        v.number("start_time", &mut self.start_time, 0.0..=5.0, "s");
        choice_of(
            v,
            "weighting",
            &mut self.weighting,
            &[
                ("combinatorial", HeatWeighting::Combinatorial),
                ("facet_area", HeatWeighting::FacetArea),
            ],
        );
        v.number("tolerance", &mut self.tolerance, 1e-15..=1e-3, "");
        table(v, "cells", &mut self.cells);
    }
}

/// Spreads heat from the source over the cell graph and releases cells that get hot.
#[derive(Debug, Clone)]
pub struct HeatDiffusion {
    settings: HeatSettings,
    kernel: Option<HeatKernel>,
    temperature: Vec<f64>,
    source: Vec<u32>,
    releasable: Vec<bool>,
    crossed: Vec<Option<f64>>,
    started: bool,
}

impl HeatDiffusion {
    /// The effect, with its settings checked.
    pub fn new(settings: HeatSettings) -> Result<Self, EffectError> {
        settings.validate()?;
        Ok(HeatDiffusion {
            settings,
            kernel: None,
            temperature: Vec::new(),
            source: Vec::new(),
            releasable: Vec::new(),
            crossed: Vec::new(),
            started: false,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &HeatSettings {
        &self.settings
    }

    /// Current temperature of every template cell.
    pub fn temperatures(&self) -> &[f64] {
        &self.temperature
    }

    /// When each template cell first reached the threshold, seconds (`None`: not yet), whether
    /// or not it was released by this effect (another effect may have released it first, or it
    /// is not among the releasable cells).
    pub fn crossing_times(&self) -> &[Option<f64>] {
        &self.crossed
    }

    /// The kernel of one step (after `begin`).
    pub fn kernel(&self) -> Option<&HeatKernel> {
        self.kernel.as_ref()
    }

    fn heat_sources(&mut self) {
        for &c in &self.source {
            self.temperature[c as usize] = self.settings.source_temperature;
        }
    }
}

impl Effect for HeatDiffusion {
    fn name(&self) -> &str {
        "heat"
    }

    fn begin(&mut self, ctx: &EffectContext<'_>, world: &mut SimWorld) -> Result<(), EffectError> {
        let tess = ctx.tessellation;
        let mask = self.settings.source.mask("heat", tess, Some(world))?;
        self.source = (0..tess.len() as u32).filter(|&c| mask[c as usize]).collect();
        if self.source.is_empty() {
            return Err(EffectError::EmptySelection { effect: "heat", what: "the source" });
        }
        self.releasable = self.settings.cells.mask("heat", tess, Some(world))?;
        let size = ctx.cell_size.max(1e-9);
        let tau = self.settings.diffusivity * ctx.dt / (size * size);
        self.kernel = Some(HeatKernel::new(
            &tess.adjacency,
            self.settings.weighting,
            tau,
            self.settings.tolerance,
        )?);
        self.temperature = vec![0.0; tess.len()];
        self.crossed = vec![None; tess.len()];
        self.started = false;
        Ok(())
    }

    fn before_step(
        &mut self,
        ctx: &EffectContext<'_>,
        world: &mut SimWorld,
    ) -> Result<(), EffectError> {
        if ctx.time + 1e-9 * ctx.dt < self.settings.start_time {
            return Ok(());
        }
        if !self.started {
            self.started = true;
            self.heat_sources();
        } else if let Some(k) = self.kernel.as_mut() {
            k.apply(&mut self.temperature);
            if self.settings.hold_source {
                self.heat_sources();
            }
        }
        let threshold = self.settings.threshold;
        let controls = world.controls_mut();
        for (c, &t) in self.temperature.iter().enumerate() {
            if t >= threshold && self.crossed[c].is_none() {
                self.crossed[c] = Some(ctx.time);
                if self.releasable[c] {
                    controls.attached[c] = false;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bessel_coefficients_sum_to_one_and_match_known_values() {
        // e^-a (I_0 + 2 sum I_k) = 1, and I_0(1) = 1.2660658777520082, I_1(1) = 0.565159103992485.
        let v = scaled_bessel(1.0, 30);
        let e = (-1.0f64).exp();
        assert!((v[0] - e * 1.266_065_877_752_008_2).abs() < 1e-15);
        assert!((v[1] - e * 0.565_159_103_992_485).abs() < 1e-15);
        let s: f64 = v[0] + 2.0 * v[1..].iter().sum::<f64>();
        assert!((s - 1.0).abs() < 1e-14);
        // Large arguments do not overflow.
        let big = scaled_bessel(500.0, 400);
        assert!(big.iter().all(|x| x.is_finite() && *x >= 0.0));
        assert!((big[0] - 1.0 / (2.0 * std::f64::consts::PI * 500.0).sqrt()).abs() < 1e-4);
    }

    #[test]
    fn kernel_of_a_two_cell_graph_is_exact() {
        // L = [[1, -1], [-1, 1]]: exp(-tL) [1, 0] = [(1 + e^-2t) / 2, (1 - e^-2t) / 2].
        let adj = Adjacency::from_pairs(2, &[(0, 1, 1.0)]);
        for tau in [0.0, 0.01, 0.7, 5.0, 60.0] {
            let mut k = HeatKernel::new(&adj, HeatWeighting::Combinatorial, tau, 1e-14).unwrap();
            let mut f = vec![1.0, 0.0];
            k.apply(&mut f);
            let e = (-2.0 * tau).exp();
            assert!((f[0] - (1.0 + e) / 2.0).abs() < 1e-13, "{tau}: {f:?}");
            assert!((f[1] - (1.0 - e) / 2.0).abs() < 1e-13, "{tau}: {f:?}");
        }
    }
}
