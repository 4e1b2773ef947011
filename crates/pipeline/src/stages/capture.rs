//! The capture stage: the input (a virtual capture of a source, or a pattern of cloud files)
//! and each frame's oriented cloud. Clouds are not cached: the CVT stage captures a frame
//! when it has to tessellate it, and the tracking when it builds the template.

use std::cell::OnceCell;

use tessera_capture::{AnimatedSource, CaptureSettings, SourceSpec, capture_frame, open_source};
use tessera_core::PointCloud;
use tessera_io::FramePattern;

use crate::PipelineError;
use crate::scene::InputSection;

/// What the scene's input names.
pub(crate) enum InputKind {
    /// A capture source (`builtin:runner`, a glTF clip).
    Source(String),
    /// A frame pattern of cloud files.
    Pattern(FramePattern),
}

/// An opened input.
pub(crate) enum Input {
    Source(Box<dyn AnimatedSource>),
    Pattern(FramePattern),
}

/// The input of a run, opened when a frame is first needed.
pub(crate) struct Capture {
    /// What the scene names.
    pub kind: InputKind,
    /// The capture settings of the whole shot.
    pub settings: CaptureSettings,
    opened: OnceCell<Input>,
}

impl Capture {
    /// The capture of the scene's `input`.
    ///
    /// # Errors
    /// An input with neither a source nor a pattern, or a pattern that does not parse.
    pub(crate) fn new(
        input: &InputSection,
        settings: CaptureSettings,
    ) -> Result<Capture, PipelineError> {
        let kind = match (&input.source, &input.pattern) {
            (Some(s), _) => InputKind::Source(s.clone()),
            (None, Some(p)) => InputKind::Pattern(
                FramePattern::parse(p).map_err(|e| PipelineError::Options(e.to_string()))?,
            ),
            (None, None) => {
                return Err(PipelineError::Options("the scene has no input".into()));
            }
        };
        Ok(Capture { kind, settings, opened: OnceCell::new() })
    }

    /// The opened input (opened on the first call).
    ///
    /// # Errors
    /// A source that does not parse or cannot be opened.
    pub(crate) fn input(&self) -> Result<&Input, PipelineError> {
        if let Some(input) = self.opened.get() {
            return Ok(input);
        }
        let input = match &self.kind {
            InputKind::Source(s) => {
                let spec = SourceSpec::parse(s)
                    .map_err(|e| PipelineError::Capture { frame: 0, source: e })?;
                Input::Source(
                    open_source(&spec, &self.settings)
                        .map_err(|e| PipelineError::Capture { frame: 0, source: e })?,
                )
            }
            InputKind::Pattern(p) => Input::Pattern(p.clone()),
        };
        Ok(self.opened.get_or_init(|| input))
    }
}

/// The oriented cloud of `frame`: captured from a source, or read from the pattern's file.
///
/// # Errors
/// A failing capture, an unreadable file, or a cloud without normals.
pub(crate) fn frame_cloud(
    input: &Input,
    capture: &CaptureSettings,
    frame: i64,
) -> Result<PointCloud, PipelineError> {
    match input {
        Input::Source(source) => Ok(capture_frame(source.as_ref(), frame, capture)
            .map_err(|e| PipelineError::Capture { frame, source: e })?
            .cloud),
        Input::Pattern(p) => {
            let path = p.path(frame);
            let cloud = tessera_io::read_point_cloud(&path)?;
            if cloud.normals.is_none() {
                return Err(PipelineError::Options(format!(
                    "{}: the cloud has no normals (the CVT needs oriented points)",
                    path.display()
                )));
            }
            Ok(cloud)
        }
    }
}
