//! Parsing PLY headers and data (ASCII and both binary byte orders).

use std::path::{Path, PathBuf};

use super::types::{
    PlyColumn, PlyData, PlyElement, PlyElementDef, PlyFile, PlyFormat, PlyHeader, PlyList,
    PlyProperty, PlyPropertyDef, PropertyKind, ScalarType, each_column,
};
use crate::error::{IoError, Location, excerpt, excerpt_bytes};

/// One of the eight PLY scalar types as a Rust type.
pub(crate) trait Scalar: Copy + std::fmt::Display + std::str::FromStr {
    /// Bytes in a binary file.
    const SIZE: usize;
    /// Decodes `b` (exactly `SIZE` bytes) in the given byte order.
    fn decode(b: &[u8], big: bool) -> Self;
    /// Appends the value's bytes in the given byte order.
    fn encode(self, big: bool, out: &mut Vec<u8>);
    /// Writes the value's bytes into `dst` (exactly `SIZE` bytes) in the given byte order.
    fn put(self, big: bool, dst: &mut [u8]);
}

macro_rules! scalar {
    ($t:ty, $n:expr) => {
        impl Scalar for $t {
            const SIZE: usize = $n;
            #[inline(always)]
            fn decode(b: &[u8], big: bool) -> Self {
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                if big { <$t>::from_be_bytes(a) } else { <$t>::from_le_bytes(a) }
            }
            #[inline(always)]
            fn put(self, big: bool, dst: &mut [u8]) {
                dst.copy_from_slice(&if big { self.to_be_bytes() } else { self.to_le_bytes() });
            }
            #[inline(always)]
            fn encode(self, big: bool, out: &mut Vec<u8>) {
                if big {
                    out.extend_from_slice(&self.to_be_bytes())
                } else {
                    out.extend_from_slice(&self.to_le_bytes())
                }
            }
        }
    };
}
scalar!(i8, 1);
scalar!(u8, 1);
scalar!(i16, 2);
scalar!(u16, 2);
scalar!(i32, 4);
scalar!(u32, 4);
scalar!(f32, 4);
scalar!(f64, 8);

/// Parses the header at the start of `bytes`. `path` names the file in errors.
pub(crate) fn parse_header(bytes: &[u8], path: &Path) -> Result<PlyHeader, IoError> {
    let bad = |line: usize, message: String| IoError::Header {
        path: path.to_path_buf(),
        location: Location::Line(line),
        message,
    };
    let mut pos = 0usize;
    let mut line_no = 0usize;
    let mut format = None;
    let mut comments = Vec::new();
    let mut obj_info = Vec::new();
    let mut elements: Vec<PlyElementDef> = Vec::new();
    loop {
        if pos >= bytes.len() {
            return Err(bad(line_no.max(1), "the header has no 'end_header' line".into()));
        }
        let end = bytes[pos..].iter().position(|&b| b == b'\n').map_or(bytes.len(), |i| pos + i);
        let raw = &bytes[pos..end];
        pos = (end + 1).min(bytes.len());
        line_no += 1;
        let Ok(text) = std::str::from_utf8(raw) else {
            return Err(bad(line_no, "the header line is not text".into()));
        };
        let text = text.trim_end_matches('\r');
        if line_no == 1 {
            if text.trim_end() != "ply" {
                return Err(bad(1, "not a PLY file (the first line must be 'ply')".into()));
            }
            continue;
        }
        let mut words = text.split_ascii_whitespace();
        let Some(keyword) = words.next() else { continue };
        match keyword {
            "format" => {
                let f = match words.next() {
                    Some("ascii") => PlyFormat::Ascii,
                    Some("binary_little_endian") => PlyFormat::BinaryLittleEndian,
                    Some("binary_big_endian") => PlyFormat::BinaryBigEndian,
                    other => {
                        return Err(bad(
                            line_no,
                            format!(
                                "unknown format {} (expected ascii, binary_little_endian or \
                                 binary_big_endian)",
                                excerpt(other.unwrap_or(""))
                            ),
                        ));
                    }
                };
                if format.replace(f).is_some() {
                    return Err(bad(line_no, "a second 'format' line".into()));
                }
            }
            "comment" => comments.push(rest_after_keyword(text, "comment")),
            "obj_info" => obj_info.push(rest_after_keyword(text, "obj_info")),
            "element" => {
                let (Some(name), Some(count), None) = (words.next(), words.next(), words.next())
                else {
                    return Err(bad(line_no, "expected 'element NAME COUNT'".into()));
                };
                let Ok(count) = count.parse::<usize>() else {
                    return Err(bad(
                        line_no,
                        format!("element count {} is not a number", excerpt(count)),
                    ));
                };
                elements.push(PlyElementDef { name: name.to_string(), count, properties: vec![] });
            }
            "property" => {
                let Some(element) = elements.last_mut() else {
                    return Err(bad(line_no, "a property before any element".into()));
                };
                let ty = |name: &str| {
                    ScalarType::from_ply_name(name).ok_or_else(|| IoError::UnknownPropertyType {
                        path: path.to_path_buf(),
                        location: Location::Line(line_no),
                        type_name: name.to_string(),
                    })
                };
                let (kind, name) = match (words.next(), words.next(), words.next(), words.next()) {
                    (Some("list"), Some(count), Some(item), Some(name)) => {
                        let count = ty(count)?;
                        if count.is_float() {
                            return Err(bad(
                                line_no,
                                format!("a list's count type must be an integer, not {count:?}"),
                            ));
                        }
                        (PropertyKind::List { count, item: ty(item)? }, name)
                    }
                    (Some("list"), ..) => {
                        return Err(bad(
                            line_no,
                            "expected 'property list COUNT_TYPE ITEM_TYPE NAME'".into(),
                        ));
                    }
                    (Some(t), Some(name), None, None) => (PropertyKind::Scalar(ty(t)?), name),
                    _ => return Err(bad(line_no, "expected 'property TYPE NAME'".into())),
                };
                if words.next().is_some() {
                    return Err(bad(line_no, "unexpected words after the property name".into()));
                }
                element.properties.push(PlyPropertyDef { name: name.to_string(), kind });
            }
            "end_header" => break,
            other => {
                return Err(bad(line_no, format!("unknown header keyword {}", excerpt(other))));
            }
        }
    }
    let Some(format) = format else {
        return Err(bad(line_no, "the header has no 'format' line".into()));
    };
    Ok(PlyHeader { format, comments, obj_info, elements, data_offset: pos, header_lines: line_no })
}

fn rest_after_keyword(text: &str, keyword: &str) -> String {
    let rest = text.trim_start().strip_prefix(keyword).unwrap_or("");
    rest.strip_prefix(' ').unwrap_or(rest).to_string()
}

/// Reads the whole file described by `header` from `bytes`.
pub(crate) fn read_body(bytes: &[u8], header: &PlyHeader, path: &Path) -> Result<PlyFile, IoError> {
    let data = bytes.get(header.data_offset..).unwrap_or(&[]);
    let mut elements = Vec::with_capacity(header.elements.len());
    match header.format {
        PlyFormat::Ascii => {
            let mut tokens = Tokens::new(data, header.header_lines + 1);
            for def in &header.elements {
                elements.push(read_ascii_element(&mut tokens, def, path)?);
            }
            if let Some((tok, line)) = tokens.next() {
                return Err(IoError::TrailingData {
                    path: path.to_path_buf(),
                    location: Location::Line(line),
                    message: excerpt_bytes(tok),
                });
            }
        }
        PlyFormat::BinaryLittleEndian | PlyFormat::BinaryBigEndian => {
            let big = header.format == PlyFormat::BinaryBigEndian;
            let mut pos = 0usize;
            for def in &header.elements {
                elements.push(read_binary_element(data, &mut pos, def, big, header, path)?);
            }
            let rest = &data[pos.min(data.len())..];
            // Some writers end binary files with a newline; anything else is an error.
            if rest.iter().any(|&b| !matches!(b, b'\n' | b'\r' | b' ' | b'\t' | 0)) {
                return Err(IoError::TrailingData {
                    path: path.to_path_buf(),
                    location: Location::Byte((header.data_offset + pos) as u64),
                    message: format!(
                        "{} bytes after the last element (are the header's counts too small?)",
                        rest.len()
                    ),
                });
            }
        }
    }
    Ok(PlyFile {
        format: header.format,
        comments: header.comments.clone(),
        obj_info: header.obj_info.clone(),
        elements,
    })
}

/// Whitespace-separated tokens of an ASCII body, with their line numbers.
pub(crate) struct Tokens<'a> {
    bytes: &'a [u8],
    pos: usize,
    line: usize,
}

impl<'a> Tokens<'a> {
    pub(crate) fn new(bytes: &'a [u8], first_line: usize) -> Self {
        Tokens { bytes, pos: 0, line: first_line }
    }

    /// The next token and its line.
    #[inline]
    pub(crate) fn next(&mut self) -> Option<(&'a [u8], usize)> {
        let b = self.bytes;
        while self.pos < b.len() && b[self.pos].is_ascii_whitespace() {
            if b[self.pos] == b'\n' {
                self.line += 1;
            }
            self.pos += 1;
        }
        if self.pos >= b.len() {
            return None;
        }
        let start = self.pos;
        while self.pos < b.len() && !b[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        Some((&b[start..self.pos], self.line))
    }

    pub(crate) fn line(&self) -> usize {
        self.line
    }

    pub(crate) fn remaining(&self) -> usize {
        self.bytes.len().saturating_sub(self.pos)
    }
}

/// Parses a token as `T`.
#[inline]
fn parse_token<T: std::str::FromStr>(tok: &[u8]) -> Option<T> {
    std::str::from_utf8(tok).ok()?.parse().ok()
}

/// Appends the parsed token to the column, or says why it does not fit.
fn push_token(col: &mut PlyColumn, tok: &[u8]) -> Result<(), String> {
    let ty = col.scalar_type();
    let ok = each_column!(col, v => match parse_token(tok) {
        Some(x) => { v.push(x); true }
        None => false,
    });
    if ok {
        Ok(())
    } else {
        Err(format!("{} is not a valid {}", excerpt_bytes(tok), ty.ply_name()))
    }
}

fn read_ascii_element(
    tokens: &mut Tokens<'_>,
    def: &PlyElementDef,
    path: &Path,
) -> Result<PlyElement, IoError> {
    // Every entry takes at least one byte and a separator per scalar property, so the
    // remaining text bounds what is worth reserving whatever the header claims.
    let scalars = def.properties.len().max(1);
    let cap = def.count.min(tokens.remaining() / (2 * scalars) + 1);
    let mut data: Vec<PlyData> = def
        .properties
        .iter()
        .map(|p| match p.kind {
            PropertyKind::Scalar(t) => PlyData::Scalar(PlyColumn::with_capacity(t, cap)),
            PropertyKind::List { count, item } => {
                let mut offsets = Vec::with_capacity(cap + 1);
                offsets.push(0);
                PlyData::List(PlyList {
                    count_type: count,
                    offsets,
                    values: PlyColumn::with_capacity(item, cap * 3),
                })
            }
        })
        .collect();
    if !def.properties.is_empty() {
        for row in 0..def.count {
            for (prop, d) in def.properties.iter().zip(data.iter_mut()) {
                let short = |tokens: &Tokens<'_>| IoError::ElementCount {
                    path: path.to_path_buf(),
                    element: def.name.clone(),
                    expected: def.count,
                    found: row,
                    location: Location::Line(tokens.line()),
                };
                let bad = |line: usize, property: &str, message: String| IoError::BadValue {
                    path: path.to_path_buf(),
                    location: Location::Line(line),
                    element: def.name.clone(),
                    index: row,
                    property: property.to_string(),
                    message,
                };
                match d {
                    PlyData::Scalar(col) => {
                        let (tok, line) = tokens.next().ok_or_else(|| short(tokens))?;
                        push_token(col, tok).map_err(|m| bad(line, &prop.name, m))?;
                    }
                    PlyData::List(list) => {
                        let (tok, line) = tokens.next().ok_or_else(|| short(tokens))?;
                        let n = parse_list_count(tok, list.count_type)
                            .map_err(|m| bad(line, &format!("{} (count)", prop.name), m))?;
                        for _ in 0..n {
                            let (tok, line) = tokens.next().ok_or_else(|| short(tokens))?;
                            push_token(&mut list.values, tok)
                                .map_err(|m| bad(line, &prop.name, m))?;
                        }
                        list.offsets.push(list.values.len());
                    }
                }
            }
        }
    }
    Ok(PlyElement {
        name: def.name.clone(),
        count: def.count,
        properties: def
            .properties
            .iter()
            .zip(data)
            .map(|(p, data)| PlyProperty { name: p.name.clone(), data })
            .collect(),
    })
}

/// Parses a list length written in ASCII, checking it against its declared type.
fn parse_list_count(tok: &[u8], ty: ScalarType) -> Result<usize, String> {
    let mut col = PlyColumn::with_capacity(ty, 1);
    push_token(&mut col, tok)?;
    match col.get_i64(0) {
        Some(n) if n >= 0 => Ok(n as usize),
        _ => Err(format!("list length {} is negative", excerpt_bytes(tok))),
    }
}

/// Decodes column `off` of every fixed-size row in `rows`.
fn extract<T: Scalar>(rows: &[u8], row_size: usize, off: usize, big: bool) -> Vec<T> {
    rows.chunks_exact(row_size).map(|r| T::decode(&r[off..off + T::SIZE], big)).collect()
}

fn extract_column(ty: ScalarType, rows: &[u8], rs: usize, off: usize, big: bool) -> PlyColumn {
    match ty {
        ScalarType::I8 => PlyColumn::I8(extract(rows, rs, off, big)),
        ScalarType::U8 => PlyColumn::U8(extract(rows, rs, off, big)),
        ScalarType::I16 => PlyColumn::I16(extract(rows, rs, off, big)),
        ScalarType::U16 => PlyColumn::U16(extract(rows, rs, off, big)),
        ScalarType::I32 => PlyColumn::I32(extract(rows, rs, off, big)),
        ScalarType::U32 => PlyColumn::U32(extract(rows, rs, off, big)),
        ScalarType::F32 => PlyColumn::F32(extract(rows, rs, off, big)),
        ScalarType::F64 => PlyColumn::F64(extract(rows, rs, off, big)),
    }
}

/// Appends `n` values decoded from `bytes` (at least `n * size` long) to the column.
fn push_binary(col: &mut PlyColumn, bytes: &[u8], n: usize, big: bool) {
    fn go<T: Scalar>(v: &mut Vec<T>, bytes: &[u8], n: usize, big: bool) {
        v.extend(bytes.chunks_exact(T::SIZE).take(n).map(|c| T::decode(c, big)));
    }
    each_column!(col, v => go(v, bytes, n, big))
}

/// Decodes one integer of type `ty` at the start of `bytes` (at least `ty.size()` long).
fn decode_int(ty: ScalarType, bytes: &[u8], big: bool) -> Option<i64> {
    Some(match ty {
        ScalarType::I8 => i8::decode(bytes, big) as i64,
        ScalarType::U8 => u8::decode(bytes, big) as i64,
        ScalarType::I16 => i16::decode(bytes, big) as i64,
        ScalarType::U16 => u16::decode(bytes, big) as i64,
        ScalarType::I32 => i32::decode(bytes, big) as i64,
        ScalarType::U32 => u32::decode(bytes, big) as i64,
        ScalarType::F32 | ScalarType::F64 => return None,
    })
}

fn read_binary_element(
    data: &[u8],
    pos: &mut usize,
    def: &PlyElementDef,
    big: bool,
    header: &PlyHeader,
    path: &Path,
) -> Result<PlyElement, IoError> {
    let remaining = data.len().saturating_sub(*pos);
    let byte = |p: usize| Location::Byte((header.data_offset + p) as u64);
    let props = |data: Vec<PlyData>| {
        def.properties
            .iter()
            .zip(data)
            .map(|(p, data)| PlyProperty { name: p.name.clone(), data })
            .collect()
    };
    if let Some(rs) = def.fixed_row_size() {
        // Fixed layout: check the size once, then decode each column with a stride.
        if rs == 0 {
            return Ok(PlyElement { name: def.name.clone(), count: def.count, properties: vec![] });
        }
        let need = def.count.checked_mul(rs).filter(|&n| n <= remaining);
        let Some(need) = need else {
            return Err(IoError::ElementCount {
                path: path.to_path_buf(),
                element: def.name.clone(),
                expected: def.count,
                found: remaining / rs,
                location: byte(*pos + (remaining / rs) * rs),
            });
        };
        let rows = &data[*pos..*pos + need];
        let mut off = 0;
        let mut columns = Vec::with_capacity(def.properties.len());
        for p in &def.properties {
            if let PropertyKind::Scalar(t) = p.kind {
                columns.push(PlyData::Scalar(extract_column(t, rows, rs, off, big)));
                off += t.size();
            }
        }
        *pos += need;
        return Ok(PlyElement {
            name: def.name.clone(),
            count: def.count,
            properties: props(columns),
        });
    }
    // Variable layout (lists): entry by entry. Each entry takes at least one byte per
    // property, which bounds the reservation.
    let cap = def.count.min(remaining / def.properties.len().max(1) + 1);
    let mut columns: Vec<PlyData> = def
        .properties
        .iter()
        .map(|p| match p.kind {
            PropertyKind::Scalar(t) => PlyData::Scalar(PlyColumn::with_capacity(t, cap)),
            PropertyKind::List { count, item } => {
                let mut offsets = Vec::with_capacity(cap + 1);
                offsets.push(0);
                PlyData::List(PlyList {
                    count_type: count,
                    offsets,
                    values: PlyColumn::with_capacity(item, cap.saturating_mul(3).min(remaining)),
                })
            }
        })
        .collect();
    let mut p = *pos;
    for row in 0..def.count {
        let short = |p: usize| IoError::ElementCount {
            path: path.to_path_buf(),
            element: def.name.clone(),
            expected: def.count,
            found: row,
            location: byte(p),
        };
        for (prop, d) in def.properties.iter().zip(columns.iter_mut()) {
            match d {
                PlyData::Scalar(col) => {
                    let size = col.scalar_type().size();
                    let bytes = data.get(p..p + size).ok_or_else(|| short(p))?;
                    push_binary(col, bytes, 1, big);
                    p += size;
                }
                PlyData::List(list) => {
                    let cs = list.count_type.size();
                    let bytes = data.get(p..p + cs).ok_or_else(|| short(p))?;
                    let n = decode_int(list.count_type, bytes, big).unwrap_or(-1);
                    if n < 0 {
                        return Err(IoError::BadValue {
                            path: path.to_path_buf(),
                            location: byte(p),
                            element: def.name.clone(),
                            index: row,
                            property: format!("{} (count)", prop.name),
                            message: format!("list length {n} is negative"),
                        });
                    }
                    p += cs;
                    let n = n as usize;
                    let len = n.checked_mul(list.values.scalar_type().size());
                    let end = len.and_then(|len| p.checked_add(len));
                    let bytes = end.and_then(|end| data.get(p..end)).ok_or_else(|| short(p))?;
                    push_binary(&mut list.values, bytes, n, big);
                    p += bytes.len();
                    list.offsets.push(list.values.len());
                }
            }
        }
    }
    *pos = p;
    Ok(PlyElement { name: def.name.clone(), count: def.count, properties: props(columns) })
}

/// Where entry `row` of element `element` starts: a line for ASCII, a byte offset for binary.
/// Used to point error messages at the place in the file; `Unknown` when the file does not
/// parse up to there.
pub(crate) fn locate(bytes: &[u8], header: &PlyHeader, element: usize, row: usize) -> Location {
    let data = bytes.get(header.data_offset..).unwrap_or(&[]);
    let targets = header.elements.iter().enumerate().take(element + 1);
    match header.format {
        PlyFormat::Ascii => {
            let mut tokens = Tokens::new(data, header.header_lines + 1);
            for (e, def) in targets {
                let rows = if e == element { row } else { def.count };
                if def.properties.is_empty() {
                    continue;
                }
                for _ in 0..rows {
                    for p in &def.properties {
                        let Some((tok, _)) = tokens.next() else { return Location::Unknown };
                        if let PropertyKind::List { count, .. } = p.kind {
                            let Ok(n) = parse_list_count(tok, count) else {
                                return Location::Unknown;
                            };
                            for _ in 0..n {
                                if tokens.next().is_none() {
                                    return Location::Unknown;
                                }
                            }
                        }
                    }
                }
            }
            match tokens.next() {
                Some((_, line)) => Location::Line(line),
                None => Location::Unknown,
            }
        }
        PlyFormat::BinaryLittleEndian | PlyFormat::BinaryBigEndian => {
            let big = header.format == PlyFormat::BinaryBigEndian;
            let mut p = 0usize;
            for (e, def) in targets {
                let rows = if e == element { row } else { def.count };
                if let Some(rs) = def.fixed_row_size() {
                    let Some(skip) = rows.checked_mul(rs) else { return Location::Unknown };
                    p = p.saturating_add(skip);
                    if p > data.len() {
                        return Location::Unknown;
                    }
                    continue;
                }
                for _ in 0..rows {
                    for prop in &def.properties {
                        match prop.kind {
                            PropertyKind::Scalar(t) => p += t.size(),
                            PropertyKind::List { count, item } => {
                                if p > data.len() {
                                    return Location::Unknown;
                                }
                                let Some(b) = data.get(p..p + count.size()) else {
                                    return Location::Unknown;
                                };
                                let n = decode_int(count, b, big).unwrap_or(-1);
                                if n < 0 {
                                    return Location::Unknown;
                                }
                                p += count.size() + n as usize * item.size();
                            }
                        }
                    }
                }
            }
            if p <= data.len() {
                Location::Byte((header.data_offset + p) as u64)
            } else {
                Location::Unknown
            }
        }
    }
}

/// Reads a header from a file without reading its data.
pub(crate) fn read_header_from_file(path: &Path) -> Result<PlyHeader, IoError> {
    use std::io::BufRead;
    let read_err = |source| IoError::Read { path: path.to_path_buf(), source };
    let (file, _) = crate::error::open_regular(path)?;
    let mut reader = std::io::BufReader::new(file);
    let mut buf = Vec::new();
    // A header larger than this is not a PLY header anyone wrote on purpose.
    const LIMIT: usize = 16 << 20;
    loop {
        let start = buf.len();
        let n = reader.read_until(b'\n', &mut buf).map_err(read_err)?;
        let line = &buf[start..];
        let done = n == 0
            || buf.len() > LIMIT
            || line.split(|b| b.is_ascii_whitespace()).find(|w| !w.is_empty())
                == Some(b"end_header".as_slice());
        if done {
            break;
        }
    }
    parse_header(&buf, path)
}

/// The name to put in errors for data that did not come from a file.
pub(crate) fn name_path(name: &str) -> PathBuf {
    PathBuf::from(name)
}
