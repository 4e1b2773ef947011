//! Which device evaluates the CVT energy and gradient: the CPU path ([`CpuEvaluator`]) or
//! the wgpu compute path ([`crate::gpu::GpuEvaluator`], `gpu` cargo feature), chosen by
//! [`Device`] in [`crate::CvtSettings`] (both in [`crate::settings`], re-exported here for
//! the old paths).
//!
//! The choice only moves where the per-cell integrals are computed: the optimiser drives
//! either path through the one [`Evaluator`] interface, and the output tessellation is built
//! from the final sites by the CPU code in both cases. The CPU path is the fallback: `Auto`
//! takes it when there is no hardware adapter, and only an explicit `Gpu` fails without one.

use glam::DVec3;

pub use crate::settings::{GPU_MAX_NEIGHBORS, GPU_MAX_PLANES, GPU_MAX_VERTICES, GpuSettings};

use crate::CvtError;
use crate::evaluate::{CpuEvaluator, Evaluation, Evaluator};
use crate::settings::{CvtSettings, Device};
use crate::shape::Shape;

/// The evaluator a [`crate::tessellate`] run uses.
pub(crate) enum AnyEvaluator<'a> {
    Cpu(CpuEvaluator<'a>),
    #[cfg(feature = "gpu")]
    Gpu(Box<crate::gpu::GpuEvaluator<'a>>),
}

impl<'a> AnyEvaluator<'a> {
    /// The evaluator `settings.device` asks for.
    ///
    /// # Errors
    /// [`CvtError::GpuUnavailable`] for [`Device::Gpu`] without an adapter or without the
    /// `gpu` feature; [`CvtError::Gpu`] when the adapter fails to open.
    pub(crate) fn new(shape: &'a Shape, settings: &CvtSettings) -> Result<Self, CvtError> {
        let cpu = || AnyEvaluator::Cpu(CpuEvaluator::new(shape, &settings.voronoi));
        match settings.device {
            Device::Cpu => Ok(cpu()),
            #[cfg(feature = "gpu")]
            Device::Gpu | Device::Auto => {
                use crate::gpu::{AdapterChoice, GpuContext, GpuEvaluator};
                let choice = if settings.device == Device::Gpu {
                    AdapterChoice::PreferHardware
                } else {
                    AdapterChoice::HardwareOnly
                };
                match GpuContext::shared(choice) {
                    Ok(context) => Ok(AnyEvaluator::Gpu(Box::new(GpuEvaluator::new(
                        context,
                        shape,
                        &settings.voronoi,
                        &settings.gpu,
                    )?))),
                    Err(_) if settings.device == Device::Auto => Ok(cpu()),
                    Err(e) => Err(e),
                }
            }
            #[cfg(not(feature = "gpu"))]
            Device::Gpu => Err(CvtError::GpuUnavailable {
                reason: "tessera-cvt was built without its `gpu` feature".to_owned(),
            }),
            #[cfg(not(feature = "gpu"))]
            Device::Auto => Ok(cpu()),
        }
    }

    /// The per-site local box sizes learnt so far (for the output pass).
    pub(crate) fn hints(&self) -> &[f64] {
        match self {
            AnyEvaluator::Cpu(e) => e.hints(),
            #[cfg(feature = "gpu")]
            AnyEvaluator::Gpu(e) => e.hints(),
        }
    }

    /// What evaluates: `cpu`, or `gpu: ` and the adapter.
    pub(crate) fn describe(&self) -> String {
        match self {
            AnyEvaluator::Cpu(_) => "cpu".to_owned(),
            #[cfg(feature = "gpu")]
            AnyEvaluator::Gpu(e) => format!("gpu: {}", e.context().describe()),
        }
    }
}

impl Evaluator for AnyEvaluator<'_> {
    fn evaluate(&mut self, sites: &[DVec3], out: &mut Evaluation) -> Result<(), CvtError> {
        match self {
            AnyEvaluator::Cpu(e) => e.evaluate(sites, out),
            #[cfg(feature = "gpu")]
            AnyEvaluator::Gpu(e) => e.evaluate(sites, out),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives;
    use crate::shape::{Shape, ShapeSettings};

    #[test]
    fn names_round_trip() {
        for d in [Device::Cpu, Device::Gpu, Device::Auto] {
            assert_eq!(Device::from_name(d.name()), Some(d));
            assert_eq!(d.to_string(), d.name());
        }
        assert_eq!(Device::from_name("cuda"), None);
        assert_eq!(Device::default(), Device::Cpu);
    }

    /// Without the `gpu` feature, `Gpu` is a clear error and `Auto` is the CPU path.
    #[cfg(not(feature = "gpu"))]
    #[test]
    fn without_the_feature_gpu_fails_and_auto_is_the_cpu() {
        let shape = Shape::from_mesh(&primitives::unit_cube(), &ShapeSettings::default())
            .expect("the unit cube is a valid shape");
        let mut settings = CvtSettings { cells: 50, device: Device::Gpu, ..Default::default() };
        settings.optimizer.iterations = 1;
        let e = crate::tessellate(&shape, &settings).expect_err("no gpu feature");
        assert!(matches!(e, CvtError::GpuUnavailable { .. }), "{e}");
        assert!(e.to_string().contains("`gpu` feature"), "{e}");
        settings.device = Device::Auto;
        let auto = crate::tessellate(&shape, &settings).expect("auto falls back");
        assert_eq!(auto.evaluator, "cpu");
    }

    /// `Cpu` never opens an adapter.
    #[test]
    fn cpu_is_the_cpu_evaluator() {
        let shape = Shape::from_mesh(&primitives::unit_cube(), &ShapeSettings::default())
            .expect("the unit cube is a valid shape");
        let settings = CvtSettings::default();
        let e = AnyEvaluator::new(&shape, &settings).expect("the CPU evaluator always opens");
        assert_eq!(e.describe(), "cpu");
        assert!(matches!(e, AnyEvaluator::Cpu(_)));
    }
}
