//! The generic, columnar representation of a PLY file.

use std::ops::Range;

/// Name of the PLY element that holds per-cell data in a tessellation file (see
/// [`crate::tessellation`] for the layout). It lives here, with the header that looks for it,
/// so that the PLY module does not depend on the tessellation module that builds on it.
pub const CELL_ELEMENT: &str = "cell";

/// How the data part of a PLY file is encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlyFormat {
    /// Text, one element entry per line.
    Ascii,
    /// Binary, little endian (what x86 and ARM use natively; the default: fastest and
    /// lossless).
    #[default]
    BinaryLittleEndian,
    /// Binary, big endian.
    BinaryBigEndian,
}

impl PlyFormat {
    /// The name used on the header's `format` line.
    pub fn header_name(self) -> &'static str {
        match self {
            PlyFormat::Ascii => "ascii",
            PlyFormat::BinaryLittleEndian => "binary_little_endian",
            PlyFormat::BinaryBigEndian => "binary_big_endian",
        }
    }
}

/// The type of a scalar PLY property, or of a list's count or items.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ScalarType {
    /// `char` / `int8`.
    I8,
    /// `uchar` / `uint8`.
    U8,
    /// `short` / `int16`.
    I16,
    /// `ushort` / `uint16`.
    U16,
    /// `int` / `int32`.
    I32,
    /// `uint` / `uint32`.
    U32,
    /// `float` / `float32`.
    F32,
    /// `double` / `float64`.
    F64,
}

impl ScalarType {
    /// Every type, in the order of the PLY specification.
    pub const ALL: [ScalarType; 8] = [
        ScalarType::I8,
        ScalarType::U8,
        ScalarType::I16,
        ScalarType::U16,
        ScalarType::I32,
        ScalarType::U32,
        ScalarType::F32,
        ScalarType::F64,
    ];

    /// Size in bytes in a binary file.
    pub fn size(self) -> usize {
        match self {
            ScalarType::I8 | ScalarType::U8 => 1,
            ScalarType::I16 | ScalarType::U16 => 2,
            ScalarType::I32 | ScalarType::U32 | ScalarType::F32 => 4,
            ScalarType::F64 => 8,
        }
    }

    /// The classic name written in headers (`char`, `uchar`, ..., `double`).
    pub fn ply_name(self) -> &'static str {
        match self {
            ScalarType::I8 => "char",
            ScalarType::U8 => "uchar",
            ScalarType::I16 => "short",
            ScalarType::U16 => "ushort",
            ScalarType::I32 => "int",
            ScalarType::U32 => "uint",
            ScalarType::F32 => "float",
            ScalarType::F64 => "double",
        }
    }

    /// Parses a header type name: the classic names and the sized aliases (`int8`, ...,
    /// `float64`).
    pub fn from_ply_name(name: &str) -> Option<ScalarType> {
        Some(match name {
            "char" | "int8" => ScalarType::I8,
            "uchar" | "uint8" => ScalarType::U8,
            "short" | "int16" => ScalarType::I16,
            "ushort" | "uint16" => ScalarType::U16,
            "int" | "int32" => ScalarType::I32,
            "uint" | "uint32" => ScalarType::U32,
            "float" | "float32" => ScalarType::F32,
            "double" | "float64" => ScalarType::F64,
            _ => return None,
        })
    }

    /// Whether this is `float` or `double`.
    pub fn is_float(self) -> bool {
        matches!(self, ScalarType::F32 | ScalarType::F64)
    }
}

/// What a property holds: one scalar per entry, or a list of scalars per entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PropertyKind {
    /// One value per entry.
    Scalar(ScalarType),
    /// A list per entry: its length stored as `count`, its items as `item`.
    List {
        /// Type of the length (an integer type).
        count: ScalarType,
        /// Type of the items.
        item: ScalarType,
    },
}

/// A property as the header declares it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlyPropertyDef {
    /// Its name (`x`, `nx`, `vertex_indices`, ...).
    pub name: String,
    /// Its type.
    pub kind: PropertyKind,
}

/// An element as the header declares it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlyElementDef {
    /// Its name (`vertex`, `face`, ...).
    pub name: String,
    /// How many entries the file holds.
    pub count: usize,
    /// Its properties, in file order.
    pub properties: Vec<PlyPropertyDef>,
}

impl PlyElementDef {
    /// Size of one entry in bytes when every property is a scalar (a fixed layout), else
    /// `None`.
    pub fn fixed_row_size(&self) -> Option<usize> {
        self.properties
            .iter()
            .map(|p| match p.kind {
                PropertyKind::Scalar(t) => Some(t.size()),
                PropertyKind::List { .. } => None,
            })
            .sum()
    }
}

/// A parsed PLY header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlyHeader {
    /// The data encoding.
    pub format: PlyFormat,
    /// `comment` lines, without the keyword.
    pub comments: Vec<String>,
    /// `obj_info` lines, without the keyword.
    pub obj_info: Vec<String>,
    /// The elements, in file order.
    pub elements: Vec<PlyElementDef>,
    /// Byte offset where the data starts (just after `end_header` and its newline).
    pub data_offset: usize,
    /// Number of lines the header takes, `end_header` included.
    pub header_lines: usize,
}

impl PlyHeader {
    /// The element with this name, if the header declares one.
    pub fn element(&self, name: &str) -> Option<&PlyElementDef> {
        self.elements.iter().find(|e| e.name == name)
    }

    /// Whether this is a tessellation written by [`crate::write_tessellation`]: it has a
    /// `cell` element besides `vertex` and `face`.
    pub fn is_tessellation(&self) -> bool {
        self.element(CELL_ELEMENT).is_some()
            && self.element("vertex").is_some()
            && self.element("face").is_some()
    }
}

/// One scalar column: a value per entry of an element, or the items of a list property.
#[derive(Debug, Clone, PartialEq)]
#[allow(missing_docs)] // The variants are the eight PLY scalar types, named by ScalarType.
pub enum PlyColumn {
    I8(Vec<i8>),
    U8(Vec<u8>),
    I16(Vec<i16>),
    U16(Vec<u16>),
    I32(Vec<i32>),
    U32(Vec<u32>),
    F32(Vec<f32>),
    F64(Vec<f64>),
}

/// Runs `$body` with `$v` bound to the column's vector, whatever its type.
macro_rules! each_column {
    ($col:expr, $v:ident => $body:expr) => {
        match $col {
            PlyColumn::I8($v) => $body,
            PlyColumn::U8($v) => $body,
            PlyColumn::I16($v) => $body,
            PlyColumn::U16($v) => $body,
            PlyColumn::I32($v) => $body,
            PlyColumn::U32($v) => $body,
            PlyColumn::F32($v) => $body,
            PlyColumn::F64($v) => $body,
        }
    };
}
pub(crate) use each_column;

impl PlyColumn {
    /// An empty column of type `ty` with room for `capacity` values.
    pub fn with_capacity(ty: ScalarType, capacity: usize) -> PlyColumn {
        match ty {
            ScalarType::I8 => PlyColumn::I8(Vec::with_capacity(capacity)),
            ScalarType::U8 => PlyColumn::U8(Vec::with_capacity(capacity)),
            ScalarType::I16 => PlyColumn::I16(Vec::with_capacity(capacity)),
            ScalarType::U16 => PlyColumn::U16(Vec::with_capacity(capacity)),
            ScalarType::I32 => PlyColumn::I32(Vec::with_capacity(capacity)),
            ScalarType::U32 => PlyColumn::U32(Vec::with_capacity(capacity)),
            ScalarType::F32 => PlyColumn::F32(Vec::with_capacity(capacity)),
            ScalarType::F64 => PlyColumn::F64(Vec::with_capacity(capacity)),
        }
    }

    /// The type of the values.
    pub fn scalar_type(&self) -> ScalarType {
        match self {
            PlyColumn::I8(_) => ScalarType::I8,
            PlyColumn::U8(_) => ScalarType::U8,
            PlyColumn::I16(_) => ScalarType::I16,
            PlyColumn::U16(_) => ScalarType::U16,
            PlyColumn::I32(_) => ScalarType::I32,
            PlyColumn::U32(_) => ScalarType::U32,
            PlyColumn::F32(_) => ScalarType::F32,
            PlyColumn::F64(_) => ScalarType::F64,
        }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        each_column!(self, v => v.len())
    }

    /// Whether there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Value `i` as a double (exact for every PLY type), `None` when out of range.
    // The macro covers every column type, the target type included.
    #[allow(clippy::unnecessary_cast)]
    pub fn get_f64(&self, i: usize) -> Option<f64> {
        each_column!(self, v => v.get(i).map(|&x| x as f64))
    }

    /// Value `i` as an integer: `None` when out of range, or for a float that is not a whole
    /// number.
    pub fn get_i64(&self, i: usize) -> Option<i64> {
        match self {
            PlyColumn::F32(v) => v.get(i).and_then(|&x| float_to_i64(x as f64)),
            PlyColumn::F64(v) => v.get(i).and_then(|&x| float_to_i64(x)),
            PlyColumn::I8(v) => v.get(i).map(|&x| x as i64),
            PlyColumn::U8(v) => v.get(i).map(|&x| x as i64),
            PlyColumn::I16(v) => v.get(i).map(|&x| x as i64),
            PlyColumn::U16(v) => v.get(i).map(|&x| x as i64),
            PlyColumn::I32(v) => v.get(i).map(|&x| x as i64),
            PlyColumn::U32(v) => v.get(i).map(|&x| x as i64),
        }
    }

    /// Every value converted to `f32` (rounded for doubles and large integers).
    // The macro covers every column type, the target type included.
    #[allow(clippy::unnecessary_cast)]
    pub fn to_f32_vec(&self) -> Vec<f32> {
        match self {
            PlyColumn::F32(v) => v.clone(),
            _ => each_column!(self, v => v.iter().map(|&x| x as f32).collect()),
        }
    }

    /// Every value converted to `f64` (exact).
    // The macro covers every column type, the target type included.
    #[allow(clippy::unnecessary_cast)]
    pub fn to_f64_vec(&self) -> Vec<f64> {
        match self {
            PlyColumn::F64(v) => v.clone(),
            _ => each_column!(self, v => v.iter().map(|&x| x as f64).collect()),
        }
    }
}

fn float_to_i64(x: f64) -> Option<i64> {
    if x.fract() == 0.0 && x.abs() < 9.0e15 { Some(x as i64) } else { None }
}

/// A list property: for entry `i`, the items `values[offsets[i]..offsets[i + 1]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct PlyList {
    /// The type the lengths are stored as (an integer type).
    pub count_type: ScalarType,
    /// Start of each entry's items, with one extra entry at the end (`offsets[0] == 0`).
    pub offsets: Vec<usize>,
    /// Every entry's items, one after the other.
    pub values: PlyColumn,
}

impl PlyList {
    /// An empty list with no entries.
    pub fn new(count_type: ScalarType, item_type: ScalarType) -> PlyList {
        PlyList { count_type, offsets: vec![0], values: PlyColumn::with_capacity(item_type, 0) }
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Whether there are no entries.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Range of entry `i`'s items in `values`, `None` when `i` is out of range.
    pub fn range(&self, i: usize) -> Option<Range<usize>> {
        let a = *self.offsets.get(i)?;
        let b = *self.offsets.get(i + 1)?;
        (a <= b && b <= self.values.len()).then_some(a..b)
    }
}

/// The values of one property.
#[derive(Debug, Clone, PartialEq)]
pub enum PlyData {
    /// One value per entry.
    Scalar(PlyColumn),
    /// A list per entry.
    List(PlyList),
}

impl PlyData {
    /// The declared kind matching these values.
    pub fn kind(&self) -> PropertyKind {
        match self {
            PlyData::Scalar(c) => PropertyKind::Scalar(c.scalar_type()),
            PlyData::List(l) => {
                PropertyKind::List { count: l.count_type, item: l.values.scalar_type() }
            }
        }
    }

    /// Number of entries the data holds.
    pub fn len(&self) -> usize {
        match self {
            PlyData::Scalar(c) => c.len(),
            PlyData::List(l) => l.len(),
        }
    }

    /// Whether the data holds no entries.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A property and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct PlyProperty {
    /// Its name.
    pub name: String,
    /// Its values, one per entry of the element.
    pub data: PlyData,
}

/// An element and the values of all its properties (columnar).
#[derive(Debug, Clone, PartialEq)]
pub struct PlyElement {
    /// Its name.
    pub name: String,
    /// Number of entries.
    pub count: usize,
    /// Its properties, in file order.
    pub properties: Vec<PlyProperty>,
}

impl PlyElement {
    /// The property with this name.
    pub fn property(&self, name: &str) -> Option<&PlyProperty> {
        self.properties.iter().find(|p| p.name == name)
    }

    /// The scalar property with this name.
    pub fn scalar(&self, name: &str) -> Option<&PlyColumn> {
        match &self.property(name)?.data {
            PlyData::Scalar(c) => Some(c),
            PlyData::List(_) => None,
        }
    }

    /// The list property with this name.
    pub fn list(&self, name: &str) -> Option<&PlyList> {
        match &self.property(name)?.data {
            PlyData::List(l) => Some(l),
            PlyData::Scalar(_) => None,
        }
    }

    /// The header declaration of this element.
    pub fn def(&self) -> PlyElementDef {
        PlyElementDef {
            name: self.name.clone(),
            count: self.count,
            properties: self
                .properties
                .iter()
                .map(|p| PlyPropertyDef { name: p.name.clone(), kind: p.data.kind() })
                .collect(),
        }
    }
}

/// A whole PLY file: header information and every element's data.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlyFile {
    /// The data encoding (used when writing).
    pub format: PlyFormat,
    /// `comment` lines.
    pub comments: Vec<String>,
    /// `obj_info` lines.
    pub obj_info: Vec<String>,
    /// The elements, in file order.
    pub elements: Vec<PlyElement>,
}

impl PlyFile {
    /// The element with this name.
    pub fn element(&self, name: &str) -> Option<&PlyElement> {
        self.elements.iter().find(|e| e.name == name)
    }
}
