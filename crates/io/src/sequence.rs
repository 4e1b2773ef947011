//! Frame sequences: file-name patterns, frame specifications, and finding the frames of a
//! sequence on disk.
//!
//! Patterns hold one frame token: a run of `#` (`name.####.ply`, zero-padded to the run's
//! length), `%d` / `%04d` (printf style), or Houdini's `$F` / `$F4`. Negative frames are
//! written with their sign inside the padding, as printf does (`-5` as `####` is `-005`).
//!
//! Frame specifications are comma-separated items: `12`, `1-240`, `1-240x2` (every second
//! frame), with negative numbers allowed (`-10--1`, `-5-5`).

use std::path::{Path, PathBuf};

use crate::error::{IoError, excerpt};

/// Which token a pattern was written with (kept so that it can be printed back as given).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TokenStyle {
    /// A run of `#`.
    Hashes,
    /// `%d` or `%0Nd`.
    Printf,
    /// `$F` or `$FN`.
    Houdini,
}

/// A file-name pattern with one frame token: `prefix`, the frame number zero-padded to
/// `width` digits (0: no padding), `suffix`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FramePattern {
    /// Everything before the token (may include directories).
    pub prefix: String,
    /// Minimum number of characters of the frame number, sign included (0: no padding).
    pub width: usize,
    /// Everything after the token.
    pub suffix: String,
    /// How the token was written.
    pub style: TokenStyle,
}

impl FramePattern {
    /// Parses a pattern with exactly one frame token (`####`, `%04d`, `%d`, `$F4`, `$F`).
    pub fn parse(pattern: &str) -> Result<FramePattern, IoError> {
        let bad = |message: &str| IoError::FramePattern {
            pattern: pattern.to_string(),
            message: message.to_string(),
        };
        let chars: Vec<char> = pattern.chars().collect();
        let mut found: Option<(usize, usize, usize, TokenStyle)> = None; // start, end, width
        let mut i = 0;
        while i < chars.len() {
            let token = match chars[i] {
                '#' => {
                    let mut j = i;
                    while j < chars.len() && chars[j] == '#' {
                        j += 1;
                    }
                    Some((i, j, j - i, TokenStyle::Hashes))
                }
                '%' => {
                    let mut j = i + 1;
                    let digits_start = j;
                    while j < chars.len() && chars[j].is_ascii_digit() {
                        j += 1;
                    }
                    if chars.get(j) == Some(&'d') {
                        let digits: String = chars[digits_start..j].iter().collect();
                        let width = if digits.is_empty() {
                            0
                        } else {
                            digits.parse::<usize>().map_err(|_| bad("the %d width is too large"))?
                        };
                        Some((i, j + 1, width, TokenStyle::Printf))
                    } else if chars.get(i + 1) == Some(&'%') {
                        i += 2;
                        continue;
                    } else {
                        None
                    }
                }
                '$' if chars.get(i + 1) == Some(&'F') => {
                    let mut j = i + 2;
                    while j < chars.len() && chars[j].is_ascii_digit() {
                        j += 1;
                    }
                    // `$FF` (float frame) and `$FPS` are other Houdini variables.
                    let next_is_word =
                        chars.get(j).is_some_and(|c| c.is_alphanumeric() || *c == '_');
                    if j == i + 2 && next_is_word {
                        None
                    } else {
                        let digits: String = chars[i + 2..j].iter().collect();
                        let width = if digits.is_empty() {
                            0
                        } else {
                            digits.parse::<usize>().map_err(|_| bad("the $F width is too large"))?
                        };
                        Some((i, j, width, TokenStyle::Houdini))
                    }
                }
                _ => None,
            };
            match token {
                Some(t) => {
                    if found.is_some() {
                        return Err(bad("more than one frame token"));
                    }
                    i = t.1;
                    found = Some(t);
                }
                None => i += 1,
            }
        }
        let Some((start, end, width, style)) = found else {
            return Err(bad("no frame token (use ####, %04d, %d, $F4 or $F)"));
        };
        if width > 32 {
            return Err(bad("frame padding wider than 32 digits"));
        }
        Ok(FramePattern {
            prefix: chars[..start].iter().collect(),
            width,
            suffix: chars[end..].iter().collect(),
            style,
        })
    }

    /// The path of `frame`.
    pub fn path(&self, frame: i64) -> PathBuf {
        PathBuf::from(format!("{}{:0w$}{}", self.prefix, frame, self.suffix, w = self.width))
    }

    /// The paths of these frames, in the order given.
    pub fn paths(&self, frames: &[i64]) -> Vec<PathBuf> {
        frames.iter().map(|&f| self.path(f)).collect()
    }

    /// The frame number a path stands for, if it matches the pattern. With padding, a number
    /// must have at least `width` characters and no more leading zeros than the padding
    /// needs; without, it must have no leading zero.
    pub fn frame_of(&self, path: &Path) -> Option<i64> {
        let s = path.to_str()?;
        let middle = s.strip_prefix(&self.prefix)?.strip_suffix(&self.suffix)?;
        let frame: i64 = parse_frame_text(middle)?;
        (self.path(frame).to_str() == Some(s)).then_some(frame)
    }

    /// The pattern written back with its own token style.
    pub fn to_pattern_string(&self) -> String {
        let token = match self.style {
            TokenStyle::Hashes => "#".repeat(self.width.max(1)),
            TokenStyle::Printf if self.width == 0 => "%d".to_string(),
            TokenStyle::Printf => format!("%0{}d", self.width),
            TokenStyle::Houdini if self.width == 0 => "$F".to_string(),
            TokenStyle::Houdini => format!("$F{}", self.width),
        };
        format!("{}{}{}", self.prefix, token, self.suffix)
    }

    /// The pattern's directory (where [`scan_sequence`] looks) and the file-name part.
    fn split_dir(&self) -> (PathBuf, FramePattern) {
        match self.prefix.rfind(['/', std::path::MAIN_SEPARATOR]) {
            Some(k) => (
                PathBuf::from(if k == 0 { "/" } else { &self.prefix[..k] }),
                FramePattern { prefix: self.prefix[k + 1..].to_string(), ..self.clone() },
            ),
            None => (PathBuf::from("."), self.clone()),
        }
    }
}

/// Parses an optionally negative integer made of ASCII digits.
fn parse_frame_text(s: &str) -> Option<i64> {
    let digits = s.strip_prefix('-').unwrap_or(s);
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    s.parse().ok()
}

/// Frame specifications: `1-240`, `1-240x2`, `1,5,9`, `1-10,20`, `-5-5`.
pub struct FrameSpec;

impl FrameSpec {
    /// The most frames a specification may expand to (it guards against typos like
    /// `1-1000000000`).
    pub const MAX_FRAMES: usize = 10_000_000;

    /// The frames of a specification, in the order written, each once. An empty string or
    /// a range that holds no frame (`10-1`) is an error.
    pub fn parse(spec: &str) -> Result<Vec<i64>, IoError> {
        let bad = |message: String| IoError::FrameSpec { spec: spec.to_string(), message };
        if spec.trim().is_empty() {
            return Err(IoError::EmptyFrames {
                what: spec.to_string(),
                message: "the frame specification is empty".into(),
            });
        }
        let mut frames = Vec::new();
        let mut seen = std::collections::HashSet::new();
        for item in spec.split(',') {
            let item = item.trim();
            if item.is_empty() {
                return Err(bad("an empty item between commas".into()));
            }
            let (range, step) = match item.split_once(['x', 'X', ':']) {
                Some((r, s)) => {
                    let step: i64 = s
                        .trim()
                        .parse()
                        .map_err(|_| bad(format!("step {} is not a number", excerpt(s))))?;
                    if step <= 0 {
                        return Err(bad(format!("step {step} must be positive")));
                    }
                    (r.trim(), step)
                }
                None => (item, 1),
            };
            let (a, b) = split_range(range).ok_or_else(|| {
                bad(format!(
                    "{} is not a frame, a range A-B, or a range with a step A-BxN",
                    excerpt(item)
                ))
            })?;
            if a > b {
                return Err(IoError::EmptyFrames {
                    what: spec.to_string(),
                    message: format!(
                        "the range {a}-{b} holds no frame (its start is after its end)"
                    ),
                });
            }
            // Count before expanding, so that a typo like 0-100000000 fails at once.
            let span = (b as i128 - a as i128) / step as i128 + 1;
            if frames.len() as i128 + span > Self::MAX_FRAMES as i128 {
                return Err(bad(format!("more than {} frames", Self::MAX_FRAMES)));
            }
            let mut f = a;
            while f <= b {
                if seen.insert(f) {
                    frames.push(f);
                }
                let Some(next) = f.checked_add(step) else { break };
                f = next;
            }
        }
        Ok(frames)
    }
}

/// Splits `A`, `A-B` (each optionally negative) into its bounds.
fn split_range(s: &str) -> Option<(i64, i64)> {
    if let Some(a) = parse_frame_text(s) {
        return Some((a, a));
    }
    // The separator is a '-' that follows a digit.
    let bytes = s.as_bytes();
    let k = (1..bytes.len()).find(|&k| bytes[k] == b'-' && bytes[k - 1].is_ascii_digit())?;
    let a = parse_frame_text(s[..k].trim())?;
    let b = parse_frame_text(s[k + 1..].trim())?;
    Some((a, b))
}

/// Where a sequence's frames come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SequenceSource {
    /// Files named by a pattern.
    Pattern(FramePattern),
    /// An explicit list of files, numbered 1, 2, ... in the order given.
    List(Vec<PathBuf>),
    /// A directory holding one sequence of numbered files.
    Directory(PathBuf),
    /// A single file (numbered by the digits in its name, or 1).
    File(PathBuf),
}

impl SequenceSource {
    /// Tells what `input` is: an existing directory or file, a pattern with a frame token,
    /// or a comma-separated list of files.
    pub fn parse(input: &str) -> Result<SequenceSource, IoError> {
        let path = Path::new(input);
        if path.is_dir() {
            return Ok(SequenceSource::Directory(path.to_path_buf()));
        }
        if path.is_file() {
            return Ok(SequenceSource::File(path.to_path_buf()));
        }
        if input.contains(',') {
            let list: Vec<PathBuf> = input
                .split(',')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(PathBuf::from)
                .collect();
            if list.is_empty() {
                return Err(IoError::EmptyFrames {
                    what: input.to_string(),
                    message: "the list of files is empty".into(),
                });
            }
            return Ok(SequenceSource::List(list));
        }
        match FramePattern::parse(input) {
            Ok(p) => Ok(SequenceSource::Pattern(p)),
            Err(IoError::FramePattern { message, .. }) => Err(IoError::FramePattern {
                pattern: input.to_string(),
                message: format!(
                    "not an existing file or directory, not a list, and not a pattern: {message}"
                ),
            }),
            Err(e) => Err(e),
        }
    }
}

/// Finds the frames of a sequence, sorted by frame number: `input` is a directory (its
/// numbered files, which must form one sequence), a pattern (the existing files it matches),
/// a comma-separated list of files (numbered 1, 2, ...; each must exist), or a single file.
pub fn scan_sequence(input: &str) -> Result<Vec<(i64, PathBuf)>, IoError> {
    let frames = match SequenceSource::parse(input)? {
        SequenceSource::Directory(dir) => {
            let pattern = detect_pattern(&dir)?;
            scan_pattern(&pattern)?
        }
        SequenceSource::Pattern(p) => scan_pattern(&p)?,
        SequenceSource::List(list) => {
            let mut out = Vec::with_capacity(list.len());
            for (i, p) in list.into_iter().enumerate() {
                if !p.is_file() {
                    return Err(IoError::Read {
                        path: p,
                        source: std::io::Error::new(
                            std::io::ErrorKind::NotFound,
                            "listed file does not exist",
                        ),
                    });
                }
                out.push((i as i64 + 1, p));
            }
            out
        }
        SequenceSource::File(p) => {
            let frame = p
                .file_name()
                .and_then(|n| n.to_str())
                .and_then(|n| last_number(n).map(|(_, _, f, _)| f))
                .unwrap_or(1);
            vec![(frame, p)]
        }
    };
    if frames.is_empty() {
        return Err(IoError::EmptyFrames {
            what: input.to_string(),
            message: "no file matches".into(),
        });
    }
    Ok(frames)
}

/// The existing files a pattern matches, sorted by frame.
pub fn scan_pattern(pattern: &FramePattern) -> Result<Vec<(i64, PathBuf)>, IoError> {
    let (dir, name) = pattern.split_dir();
    let entries =
        std::fs::read_dir(&dir).map_err(|source| IoError::Read { path: dir.clone(), source })?;
    let mut out = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|source| IoError::Read { path: dir.clone(), source })?;
        let file_name = entry.file_name();
        if let Some(frame) = name.frame_of(Path::new(&file_name)) {
            out.push((frame, pattern.path(frame)));
        }
    }
    out.sort_by_key(|(f, _)| *f);
    out.dedup_by_key(|(f, _)| *f);
    Ok(out)
}

/// `(prefix, digits, frame, suffix)` of the last number in a file name (a '-' just before
/// the digits is taken as a sign when it follows '.', '_' or starts the name).
fn last_number(name: &str) -> Option<(String, String, i64, String)> {
    let b = name.as_bytes();
    let end = (0..b.len()).rev().find(|&i| b[i].is_ascii_digit())? + 1;
    let mut start = end;
    while start > 0 && b[start - 1].is_ascii_digit() {
        start -= 1;
    }
    if start > 0 && b[start - 1] == b'-' && (start == 1 || matches!(b[start - 2], b'.' | b'_')) {
        start -= 1;
    }
    let text = &name[start..end];
    let frame = parse_frame_text(text)?;
    Some((name[..start].to_string(), text.to_string(), frame, name[end..].to_string()))
}

/// Finds the one numbered sequence in a directory and gives its pattern (`#` style, padded
/// when the numbers are). Several sequences (different prefixes or suffixes with at least
/// two files each) are an error that lists them.
pub fn detect_pattern(dir: &Path) -> Result<FramePattern, IoError> {
    use std::collections::BTreeMap;
    let entries = std::fs::read_dir(dir)
        .map_err(|source| IoError::Read { path: dir.to_path_buf(), source })?;
    // (prefix, suffix) -> digit strings
    let mut groups: BTreeMap<(String, String), Vec<String>> = BTreeMap::new();
    for entry in entries {
        let entry = entry.map_err(|source| IoError::Read { path: dir.to_path_buf(), source })?;
        if !entry.path().is_file() {
            continue;
        }
        let Some(name) = entry.file_name().to_str().map(str::to_string) else { continue };
        if let Some((prefix, digits, _, suffix)) = last_number(&name) {
            groups.entry((prefix, suffix)).or_default().push(digits);
        }
    }
    let what = dir.display().to_string();
    let mut candidates: Vec<(&(String, String), &Vec<String>)> = groups.iter().collect();
    candidates.sort_by_key(|(_, d)| std::cmp::Reverse(d.len()));
    let Some(&(key, digits)) = candidates.first() else {
        return Err(IoError::EmptyFrames {
            what,
            message: "no numbered file in the directory".into(),
        });
    };
    let several: Vec<&(&(String, String), &Vec<String>)> =
        candidates.iter().filter(|(_, d)| d.len() >= 2).collect();
    if several.len() > 1 {
        let list: Vec<String> =
            several.iter().map(|((p, s), d)| format!("{p}#{s} ({} files)", d.len())).collect();
        return Err(IoError::FramePattern {
            pattern: what,
            message: format!(
                "the directory holds several sequences: {}; give a pattern instead",
                list.join(", ")
            ),
        });
    }
    // Padded when some number has a leading zero: then every padded number must have the
    // same length, and every other number at least that length.
    let unsigned = |d: &str| d.strip_prefix('-').unwrap_or(d).to_string();
    let mut padded: Vec<usize> = digits
        .iter()
        .filter(|d| {
            let u = unsigned(d);
            u.len() > 1 && u.starts_with('0')
        })
        .map(String::len)
        .collect();
    padded.sort_unstable();
    padded.dedup();
    let width = match padded.as_slice() {
        [] => 0,
        [w] if digits.iter().all(|d| d.len() >= *w) => *w,
        _ => {
            return Err(IoError::FramePattern {
                pattern: what,
                message: format!(
                    "the files {}#{} are numbered with mixed zero padding; give a pattern instead",
                    key.0, key.1
                ),
            });
        }
    };
    let mut prefix = dir.to_string_lossy().to_string();
    if !prefix.ends_with('/') && !prefix.ends_with(std::path::MAIN_SEPARATOR) {
        prefix.push(std::path::MAIN_SEPARATOR);
    }
    prefix.push_str(&key.0);
    Ok(FramePattern { prefix, width, suffix: key.1.clone(), style: TokenStyle::Hashes })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_of_each_style() {
        let p = FramePattern::parse("out/frame.####.ply").unwrap();
        assert_eq!(p.path(7), PathBuf::from("out/frame.0007.ply"));
        assert_eq!(p.path(12345), PathBuf::from("out/frame.12345.ply"));
        assert_eq!(p.path(-5), PathBuf::from("out/frame.-005.ply"));
        assert_eq!(p.to_pattern_string(), "out/frame.####.ply");
        let p = FramePattern::parse("f.%04d.obj").unwrap();
        assert_eq!((p.width, p.style), (4, TokenStyle::Printf));
        assert_eq!(p.path(3), PathBuf::from("f.0003.obj"));
        assert_eq!(FramePattern::parse("f.%d.obj").unwrap().path(3), PathBuf::from("f.3.obj"));
        assert_eq!(FramePattern::parse("f.$F4.ply").unwrap().path(42), PathBuf::from("f.0042.ply"));
        assert_eq!(FramePattern::parse("f$F.ply").unwrap().path(42), PathBuf::from("f42.ply"));
        assert_eq!(
            FramePattern::parse("100%%.$F2.ply").unwrap().path(1),
            PathBuf::from("100%%.01.ply")
        );
        for bad in ["frame.ply", "a.##.b.##.ply", "f.$FPS.ply", "f.%04d.$F4.ply", ""] {
            assert!(matches!(FramePattern::parse(bad), Err(IoError::FramePattern { .. })), "{bad}");
        }
    }

    #[test]
    fn frame_of_inverts_path() {
        let p = FramePattern::parse("frame.####.ply").unwrap();
        for f in [-12, -1, 0, 1, 99, 1234, 56789] {
            assert_eq!(p.frame_of(&p.path(f)), Some(f));
        }
        assert_eq!(p.frame_of(Path::new("frame.12.ply")), None);
        assert_eq!(p.frame_of(Path::new("frame.00012.ply")), None);
        assert_eq!(p.frame_of(Path::new("other.0012.ply")), None);
        let u = FramePattern::parse("f%d.ply").unwrap();
        assert_eq!(u.frame_of(Path::new("f012.ply")), None);
        assert_eq!(u.frame_of(Path::new("f12.ply")), Some(12));
    }

    #[test]
    fn frame_specs() {
        assert_eq!(FrameSpec::parse("1-5").unwrap(), vec![1, 2, 3, 4, 5]);
        assert_eq!(FrameSpec::parse("1-9x4").unwrap(), vec![1, 5, 9]);
        assert_eq!(FrameSpec::parse("1,5,9").unwrap(), vec![1, 5, 9]);
        assert_eq!(FrameSpec::parse(" 1-3 , 10 ,2").unwrap(), vec![1, 2, 3, 10]);
        assert_eq!(FrameSpec::parse("-3--1").unwrap(), vec![-3, -2, -1]);
        assert_eq!(FrameSpec::parse("-1-1").unwrap(), vec![-1, 0, 1]);
        assert_eq!(FrameSpec::parse("-7").unwrap(), vec![-7]);
        assert_eq!(FrameSpec::parse("7-7").unwrap(), vec![7]);
        assert_eq!(FrameSpec::parse("1-240x2").unwrap().len(), 120);
        for empty in ["", "  ", "10-1"] {
            assert!(matches!(FrameSpec::parse(empty), Err(IoError::EmptyFrames { .. })), "{empty}");
        }
        for bad in ["a", "1-", "1-5x0", "1-5x-1", "1,,2", "1-2-3", "0-100000000"] {
            assert!(matches!(FrameSpec::parse(bad), Err(IoError::FrameSpec { .. })), "{bad}");
        }
    }
}
