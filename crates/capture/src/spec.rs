//! Naming a source: [`SourceSpec`] parses the command-line spelling of a source
//! (`builtin:runner`, `FILE.glb`, `FILE.glb#clip`, `FILE.glb#2`, `seq/mesh_####.obj`) and
//! [`open_source`] builds it.
//! A module of its own, above both kinds of source, so that `source` (the interface) does not
//! depend on `gltf` (one implementation of it).

use std::fmt;
use std::path::PathBuf;

use crate::actor::ProceduralActor;
use crate::gltf::GltfSource;
use crate::sequence::MeshSequenceSource;
use crate::{AnimatedSource, CaptureError, CaptureSettings, Motion};

/// Where a source comes from, as written on a command line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SourceSpec {
    /// A built-in procedural motion: `builtin:runner`, `builtin:jumper`, `builtin:rest`,
    /// `builtin:dancer`.
    Builtin(Motion),
    /// A glTF file (`.glb` / `.gltf`) and, optionally, a clip name or index after `#`. Without
    /// a clip, the first one (or the static pose when there is none).
    Gltf {
        /// The file.
        path: PathBuf,
        /// The clip, by name or index, as written after `#`.
        clip: Option<String>,
    },
    /// A fixed-topology mesh sequence: a file pattern with a frame token whose files are
    /// meshes (`seq/mesh_####.obj`, `.ply`, `.off`, `.glb`, `.gltf`), vertex `i` the same
    /// surface point in every file.
    MeshSequence {
        /// The pattern as written.
        pattern: String,
    },
}

/// Mesh file extensions a sequence's files may have.
const MESH_EXTENSIONS: [&str; 5] = [".obj", ".ply", ".off", ".glb", ".gltf"];

impl SourceSpec {
    /// Parses `builtin:NAME`, `FILE.glb`, `FILE.glb#clip`, `FILE.glb#index`, or a mesh
    /// sequence's pattern (a frame token, `####`, `%04d` or `$F4`, in the file name, and a
    /// mesh extension: `seq/mesh_####.obj`).
    pub fn parse(spec: &str) -> Result<SourceSpec, CaptureError> {
        let spec_trim = spec.trim();
        if spec_trim.is_empty() {
            return Err(CaptureError::BadSourceSpec {
                spec: spec.to_string(),
                reason: "it is empty; use builtin:runner or a .glb file".into(),
            });
        }
        if let Some(name) = spec_trim.strip_prefix("builtin:") {
            return Motion::from_name(name).map(SourceSpec::Builtin).ok_or_else(|| {
                CaptureError::UnknownBuiltin {
                    name: name.to_string(),
                    known: Motion::ALL.iter().map(|m| m.name()).collect::<Vec<_>>().join(", "),
                }
            });
        }
        if let Ok(p) = tessera_io::FramePattern::parse(spec_trim) {
            let lower = p.suffix.to_ascii_lowercase();
            let in_name = !p.suffix.contains(['/', '\\']);
            if in_name && MESH_EXTENSIONS.iter().any(|e| lower.ends_with(e)) {
                return Ok(SourceSpec::MeshSequence { pattern: spec_trim.to_string() });
            }
        }
        // The clip follows the last '#', unless what follows looks like a path.
        let (file, clip) = match spec_trim.rsplit_once('#') {
            Some((file, clip)) if !clip.contains(['/', '\\']) => (file, Some(clip)),
            _ => (spec_trim, None),
        };
        let lower = file.to_ascii_lowercase();
        if !(lower.ends_with(".glb") || lower.ends_with(".gltf")) {
            return Err(CaptureError::BadSourceSpec {
                spec: spec.to_string(),
                reason: "expected builtin:NAME, FILE.glb or FILE.gltf (optionally #clip), or a \
                         mesh sequence (seq/mesh_####.obj)"
                    .into(),
            });
        }
        if clip.is_some_and(str::is_empty) {
            return Err(CaptureError::BadSourceSpec {
                spec: spec.to_string(),
                reason: "nothing after '#': name a clip or give its index".into(),
            });
        }
        Ok(SourceSpec::Gltf { path: PathBuf::from(file), clip: clip.map(str::to_string) })
    }
}

impl fmt::Display for SourceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SourceSpec::Builtin(m) => write!(f, "builtin:{}", m.name()),
            SourceSpec::Gltf { path, clip: None } => write!(f, "{}", path.display()),
            SourceSpec::Gltf { path, clip: Some(c) } => write!(f, "{}#{c}", path.display()),
            SourceSpec::MeshSequence { pattern } => f.write_str(pattern),
        }
    }
}

/// Builds the source a specification names: built-in actors from `settings.actor`, glTF
/// files read through `tessera-io` (looping as `settings.loop_clips` says), mesh sequences
/// timed by `settings.fps` and `settings.origin_frame`.
pub fn open_source(
    spec: &SourceSpec,
    settings: &CaptureSettings,
) -> Result<Box<dyn AnimatedSource>, CaptureError> {
    match spec {
        SourceSpec::Builtin(motion) => {
            Ok(Box::new(ProceduralActor::new(*motion, &settings.actor)?))
        }
        SourceSpec::Gltf { path, clip } => {
            Ok(Box::new(GltfSource::open(path, clip.as_deref(), settings.loop_clips)?))
        }
        SourceSpec::MeshSequence { pattern } => {
            Ok(Box::new(MeshSequenceSource::open(pattern, settings)?))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_print_back() {
        assert_eq!(SourceSpec::parse("builtin:runner").unwrap(), SourceSpec::Builtin(Motion::Run));
        assert_eq!(SourceSpec::parse("builtin:jumper").unwrap(), SourceSpec::Builtin(Motion::Jump));
        let s = SourceSpec::parse("dir/CesiumMan.glb#Walk").unwrap();
        assert_eq!(
            s,
            SourceSpec::Gltf { path: "dir/CesiumMan.glb".into(), clip: Some("Walk".into()) }
        );
        assert_eq!(s.to_string(), "dir/CesiumMan.glb#Walk");
        let s = SourceSpec::parse("a#b/c.GLB").unwrap();
        assert_eq!(s, SourceSpec::Gltf { path: "a#b/c.GLB".into(), clip: None });
        assert_eq!(
            SourceSpec::parse("builtin:dancer").unwrap(),
            SourceSpec::Builtin(Motion::Dance)
        );
        assert!(matches!(
            SourceSpec::parse("builtin:walker"),
            Err(CaptureError::UnknownBuiltin { name, known }) if name == "walker" && known.contains("dancer")
        ));
        let s = SourceSpec::parse("seq/mesh_####.obj").unwrap();
        assert_eq!(s, SourceSpec::MeshSequence { pattern: "seq/mesh_####.obj".into() });
        assert_eq!(s.to_string(), "seq/mesh_####.obj");
        assert!(matches!(
            SourceSpec::parse("seq/m.%04d.PLY").unwrap(),
            SourceSpec::MeshSequence { .. }
        ));
        // A clip after '#' and a '#' in a folder are not frame tokens.
        assert!(matches!(SourceSpec::parse("walk.glb#run").unwrap(), SourceSpec::Gltf { .. }));
        assert!(matches!(SourceSpec::parse("take#2/a.glb").unwrap(), SourceSpec::Gltf { .. }));
        for bad in ["", "  ", "mesh.obj", "x.glb#", "seq/mesh_####.txt"] {
            assert!(
                matches!(SourceSpec::parse(bad), Err(CaptureError::BadSourceSpec { .. })),
                "{bad}"
            );
        }
    }
}
