//! Consumes the bytes of a VTK XML UnstructuredGrid file with appended data, raw or base64 (as
//! [`super::encode`] writes it, uncompressed, zlib or LZ4) and produces its data arrays:
//! the FieldData scalars, the point arrays and the points, by name.

use std::io::Read;

use base64::Engine;
use base64::engine::general_purpose::STANDARD;

use super::encode::base64_len;
use super::xml::{Tag, parse_tag};

/// Where a data array sits in the dataset.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Section {
    FieldData,
    PointData,
    CellData,
    Points,
    Cells,
}

/// One decoded data array, its values widened to `f64` (exact for every type sparsph writes).
#[derive(Debug)]
pub(super) struct Array {
    pub(super) section: Section,
    pub(super) name: String,
    pub(super) components: usize,
    pub(super) values: Vec<f64>,
}

/// A decoded file: the piece's point count and every data array.
#[derive(Debug)]
pub(super) struct Decoded {
    pub(super) points: usize,
    pub(super) arrays: Vec<Array>,
}

impl Decoded {
    /// The array called `name` in `section`.
    pub(super) fn get(&self, section: Section, name: &str) -> Option<&Array> {
        self.arrays
            .iter()
            .find(|a| a.section == section && a.name == name)
    }
}

/// The compressor named in the `<VTKFile>` tag.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Compressor {
    None,
    Zlib,
    Lz4,
}

/// Decodes a whole file; errors are messages for `Error::Vtk`.
pub(super) fn decode(bytes: &[u8]) -> Result<Decoded, String> {
    let marker = find(bytes, b"<AppendedData").ok_or(
        "no <AppendedData> section: sparsph reads VTK XML files with raw appended data, as it \
         and ParaView write them",
    )?;
    let head = std::str::from_utf8(&bytes[..marker]).map_err(|_| "the XML head is not UTF-8")?;
    let appended_tag = &bytes[marker + b"<AppendedData".len()..];
    let tag_end = find(appended_tag, b">").ok_or("unterminated <AppendedData> tag")?;
    let tag_text =
        std::str::from_utf8(&appended_tag[..=tag_end]).map_err(|_| "bad <AppendedData> tag")?;
    let tag = parse_tag(tag_text)?;
    let base64 = match tag.get("encoding") {
        Some("raw") => false,
        Some("base64") => true,
        other => {
            return Err(format!(
                "appended data of encoding {other:?}, not raw or base64"
            ));
        }
    };
    let after = &appended_tag[tag_end + 1..];
    let underscore = after
        .iter()
        .position(|&b| b == b'_')
        .ok_or("the appended data does not start with `_`")?;
    let data = &after[underscore + 1..];
    let (compressor, wide_header) = file_encoding(head)?;
    let mut decoded = Decoded {
        points: 0,
        arrays: Vec::new(),
    };
    walk(head, |element, tag, section| {
        match element {
            "Piece" => decoded.points = count(tag, "NumberOfPoints")?,
            "DataArray" => {
                let section = section.ok_or("a <DataArray> outside every known section")?;
                let layout = Layout {
                    compressor,
                    wide_header,
                    base64,
                };
                decoded.arrays.push(array(tag, section, data, layout)?);
            }
            _ => {}
        }
        Ok(())
    })?;
    Ok(decoded)
}

/// The compressor and whether headers are UInt64 (else UInt32), from the `<VTKFile>` tag.
fn file_encoding(head: &str) -> Result<(Compressor, bool), String> {
    let at = head.find("<VTKFile").ok_or("no <VTKFile> element")?;
    let tag = parse_tag(&head[at + "<VTKFile".len()..])?;
    if tag.get("type") != Some("UnstructuredGrid") {
        return Err(format!(
            "a {:?} file, not an UnstructuredGrid",
            tag.get("type")
        ));
    }
    if tag.get("byte_order").is_some_and(|b| b != "LittleEndian") {
        return Err("big-endian data is not read".into());
    }
    let wide = match tag.get("header_type") {
        None | Some("UInt32") => false,
        Some("UInt64") => true,
        Some(other) => return Err(format!("unknown header_type {other:?}")),
    };
    let compressor = match tag.get("compressor") {
        None => Compressor::None,
        Some("vtkZLibDataCompressor") => Compressor::Zlib,
        Some("vtkLZ4DataCompressor") => Compressor::Lz4,
        Some(other) => return Err(format!("compressor {other:?} is not read")),
    };
    Ok((compressor, wide))
}

/// Calls `visit(element, tag, section)` for each start tag of the head in order, `section`
/// being the data section it lies in.
fn walk(
    head: &str,
    mut visit: impl FnMut(&str, &Tag, Option<Section>) -> Result<(), String>,
) -> Result<(), String> {
    let mut section = None;
    let mut rest = head;
    while let Some(at) = rest.find('<') {
        rest = &rest[at + 1..];
        if let Some(closing) = rest.strip_prefix('/') {
            let name_end = closing.find('>').ok_or("unterminated closing tag")?;
            if section_of(&closing[..name_end]).is_some() {
                section = None;
            }
            rest = &closing[name_end..];
            continue;
        }
        if rest.starts_with('?') || rest.starts_with('!') {
            continue;
        }
        let name_end = rest
            .find(|c: char| c.is_whitespace() || c == '>' || c == '/')
            .ok_or("unterminated start tag")?;
        let (element, attributes) = rest.split_at(name_end);
        let tag = parse_tag(attributes).map_err(|e| format!("<{element}>: {e}"))?;
        if let Some(s) = section_of(element) {
            section = (!tag.self_closing).then_some(s);
        }
        visit(element, &tag, section)?;
        rest = tag.after;
    }
    Ok(())
}

fn section_of(element: &str) -> Option<Section> {
    Some(match element {
        "FieldData" => Section::FieldData,
        "PointData" => Section::PointData,
        "CellData" => Section::CellData,
        "Points" => Section::Points,
        "Cells" => Section::Cells,
        _ => return None,
    })
}

fn count(tag: &Tag, key: &str) -> Result<usize, String> {
    let value = tag.get(key).ok_or_else(|| format!("no {key}"))?;
    value
        .trim()
        .parse()
        .map_err(|_| format!("{key}=\"{value}\" is not a count"))
}

/// How the appended data of a file is laid out.
#[derive(Clone, Copy, Debug)]
struct Layout {
    compressor: Compressor,
    /// UInt64 headers (else UInt32).
    wide_header: bool,
    /// Base64 text (else raw bytes).
    base64: bool,
}

/// Decodes the `<DataArray>` of `tag` from the appended `data`.
fn array(tag: &Tag, section: Section, data: &[u8], layout: Layout) -> Result<Array, String> {
    let name = tag.get("Name").unwrap_or_default().to_string();
    let fail = |message: String| format!("array `{name}`: {message}");
    if tag.get("format") != Some("appended") {
        return Err(fail(format!(
            "format {:?}; only appended arrays are read",
            tag.get("format")
        )));
    }
    let components = match tag.get("NumberOfComponents") {
        None => 1,
        Some(_) => count(tag, "NumberOfComponents").map_err(fail)?,
    };
    let scalar = tag.get("type").ok_or_else(|| fail("no type".into()))?;
    let offset = count(tag, "offset").map_err(fail)?;
    let at = data
        .get(offset..)
        .ok_or_else(|| fail(format!("offset {offset} lies past the end of the file")))?;
    let wide = layout.wide_header;
    let compressed = layout.compressor != Compressor::None;
    let decoded;
    let at = match layout.base64 {
        true => {
            decoded = from_base64(at, compressed, wide).map_err(fail)?;
            &decoded[..]
        }
        false => at,
    };
    let bytes = match layout.compressor {
        Compressor::None => uncompressed(at, wide),
        compressor => decompress(at, wide, compressor),
    }
    .map_err(fail)?;
    let values = widen(scalar, &bytes).map_err(fail)?;
    Ok(Array {
        section,
        name,
        components,
        values,
    })
}

/// The raw layout (header, then values or blocks) of the base64 array at the start of `text`,
/// encoded as VTK encodes it: an uncompressed array's header and values together, a compressed
/// array's header and blocks apart.
fn from_base64(text: &[u8], compressed: bool, wide: bool) -> Result<Vec<u8>, String> {
    let size = if wide { 8 } else { 4 };
    let decode = |chars: usize, from: usize| -> Result<Vec<u8>, String> {
        let piece = from
            .checked_add(chars)
            .and_then(|end| text.get(from..end))
            .ok_or("the file ends inside a base64 array")?;
        STANDARD
            .decode(piece)
            .map_err(|e| format!("bad base64: {e}"))
    };
    let first = word(&decode(base64_len(size), 0)?, 0, wide)?;
    if !compressed {
        let all = decode(base64_len(size.saturating_add(first)), 0)?;
        return Ok(all);
    }
    let header_bytes = first
        .checked_add(3)
        .and_then(|w| w.checked_mul(size))
        .ok_or("the array header is too large")?;
    let header_chars = base64_len(header_bytes);
    let mut raw = decode(header_chars, 0)?;
    let packed = (0..first).try_fold(0usize, |sum, b| {
        word(&raw, 3 + b, wide).map(|n| sum.saturating_add(n))
    })?;
    raw.extend(decode(base64_len(packed), header_chars)?);
    Ok(raw)
}

/// Reads header word `i` (UInt64 or UInt32).
fn word(bytes: &[u8], i: usize, wide: bool) -> Result<usize, String> {
    let size = if wide { 8 } else { 4 };
    let raw = bytes
        .get(i * size..(i + 1) * size)
        .ok_or("the file ends inside an array header")?;
    let value = if wide {
        u64::from_le_bytes(raw.try_into().expect("8 bytes"))
    } else {
        u32::from_le_bytes(raw.try_into().expect("4 bytes")) as u64
    };
    usize::try_from(value).map_err(|_| format!("header value {value} is too large"))
}

fn uncompressed(at: &[u8], wide: bool) -> Result<Vec<u8>, String> {
    let len = word(at, 0, wide)?;
    let start: usize = if wide { 8 } else { 4 };
    start
        .checked_add(len)
        .and_then(|end| at.get(start..end))
        .map(<[u8]>::to_vec)
        .ok_or_else(|| format!("the file ends inside the array's {len} bytes"))
}

/// The most bytes a compressed block of `packed` bytes can expand to: zlib's deflate
/// expands at most 1032-fold, LZ4 at most 255-fold; a header that claims more is damaged
/// (and is refused before anything that large is allocated).
fn largest_expansion(packed: usize) -> usize {
    packed.saturating_mul(1032).saturating_add(64)
}

fn decompress(at: &[u8], wide: bool, compressor: Compressor) -> Result<Vec<u8>, String> {
    let (blocks, block, last) = (word(at, 0, wide)?, word(at, 1, wide)?, word(at, 2, wide)?);
    let size = if wide { 8 } else { 4 };
    let mut start = blocks
        .checked_add(3)
        .and_then(|words| words.checked_mul(size))
        .filter(|&header| header <= at.len())
        .ok_or("the file ends inside an array header")?;
    let mut out = Vec::new();
    for b in 0..blocks {
        let packed = word(at, 3 + b, wide)?;
        let input = start
            .checked_add(packed)
            .and_then(|end| at.get(start..end))
            .ok_or("the file ends inside a compressed block")?;
        let expected = if b + 1 == blocks && last > 0 {
            last
        } else {
            block
        };
        if expected > largest_expansion(packed) {
            return Err(format!(
                "block {b} of {packed} bytes claims to hold {expected}, more than any \
                 compressor makes of it"
            ));
        }
        let before = out.len();
        match compressor {
            Compressor::Zlib => {
                flate2::read::ZlibDecoder::new(input)
                    .take(expected as u64)
                    .read_to_end(&mut out)
                    .map_err(|e| format!("block {b} does not inflate: {e}"))?;
            }
            Compressor::Lz4 => {
                out.resize(before + expected, 0);
                lz4_flex::block::decompress_into(input, &mut out[before..])
                    .map_err(|e| format!("block {b} is not LZ4: {e}"))?;
            }
            Compressor::None => unreachable!("uncompressed arrays have no blocks"),
        }
        if out.len() - before != expected {
            return Err(format!(
                "block {b} holds {} bytes, its header says {expected}",
                out.len() - before
            ));
        }
        start += packed;
    }
    Ok(out)
}

/// The little-endian values of VTK type `scalar` in `bytes`, as `f64`.
fn widen(scalar: &str, bytes: &[u8]) -> Result<Vec<f64>, String> {
    macro_rules! each {
        ($t:ty) => {{
            let size = std::mem::size_of::<$t>();
            if !bytes.len().is_multiple_of(size) {
                return Err(format!(
                    "{} bytes do not hold whole {scalar} values",
                    bytes.len()
                ));
            }
            bytes
                .chunks_exact(size)
                .map(|c| <$t>::from_le_bytes(c.try_into().expect("whole values")) as f64)
                .collect()
        }};
    }
    Ok(match scalar {
        "Float64" => each!(f64),
        "Float32" => each!(f32),
        "UInt8" => each!(u8),
        "Int8" => each!(i8),
        "UInt16" => each!(u16),
        "Int16" => each!(i16),
        "UInt32" => each!(u32),
        "Int32" => each!(i32),
        "UInt64" => each!(u64),
        "Int64" => each!(i64),
        other => return Err(format!("unknown type {other:?}")),
    })
}

fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack.windows(needle.len()).position(|w| w == needle)
}

/// [`decompress`] of zlib data with UInt64 headers, for the tests of the parent module.
#[cfg(test)]
pub(super) fn decompress_for_test(at: &[u8]) -> Result<Vec<u8>, String> {
    decompress(at, true, Compressor::Zlib)
}
