//! Consumes one [`Frame`] of particle arrays borrowed from the simulation, or a triangle surface
//! (solids, the fluid's reconstructed surface), and produces a VTK XML
//! UnstructuredGrid file (`.vtu`, inline base64 binary); reads such a file back into [`FrameData`].
//!
//! Layout of a written file: Float64 points, one `VTK_VERTEX` cell per particle, point arrays
//! `density` (Float32), `pressure` (Float32), `velocity` (Float32 × 3) and `id` (UInt32), and
//! FieldData holding `TIME`
//! (Float64, the ParaView convention) followed by the frame's extra scalars. Every array is
//! little-endian, uncompressed, with a UInt64 byte-count header, base64-encoded inline.
//!
//! The writer is hand-written rather than built on vtkio 0.7.0-rc2, which is six times slower
//! here (1,000,000 particles: 0.75 s against 0.12 s), cannot express dataset FieldData, and
//! omits `NumberOfPoints`/`NumberOfCells` for an empty piece so that VTK and meshio refuse the
//! file. Reading goes through vtkio, which decodes everything but FieldData; the FieldData
//! elements are located here and their payloads decoded by vtkio. (meshio 5.3 cannot read any
//! `.vtu` without cells, so a 0-particle frame is for VTK/ParaView only.)

use std::io::Write;
use std::path::Path;

use glam::{DVec3, Vec3};
use vtkio::model::{Attribute, DataSet, IOBuffer, Vtk};
use vtkio::xml::{Data, DataArray, DataArrayFormat, EncodingInfo, ScalarType, VTKFile};

use crate::error::{Error, Result};
use crate::io::write_atomic;

/// Name of the FieldData array that holds the simulated time.
const TIME: &str = "TIME";

/// VTK's cell type code of a single point.
const VTK_VERTEX: u8 = 1;

/// One output frame, borrowed from the simulation's particle arrays (all slices have equal length).
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
    /// Simulated time (s), written as the FieldData array `TIME`.
    pub time: f64,
    /// Particle positions (m); f64 on purpose: domains up to 10 km need sub-mm precision.
    pub positions: &'a [DVec3],
    /// Particle velocities (m/s).
    pub velocities: &'a [Vec3],
    /// Particle densities (kg/m^3).
    pub densities: &'a [f32],
    /// Particle pressures (Pa), from the model's equation of state.
    pub pressures: &'a [f32],
    /// Stable particle ids.
    pub ids: &'a [u32],
    /// Extra scalars for the file's FieldData (e.g. `removed_particles`, hash statistics), written
    /// in this order after `TIME`. Names must be unique, non-empty, free of control characters,
    /// and not `TIME`.
    pub field_data: &'a [(&'a str, f64)],
}

/// A frame read back from a `.vtu` file, owning its arrays.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameData {
    /// Simulated time (s), from the FieldData array `TIME`.
    pub time: f64,
    /// Particle positions (m).
    pub positions: Vec<DVec3>,
    /// Particle velocities (m/s).
    pub velocities: Vec<Vec3>,
    /// Particle densities (kg/m^3).
    pub densities: Vec<f32>,
    /// Particle pressures (Pa); empty for files written before frames held them.
    pub pressures: Vec<f32>,
    /// Stable particle ids.
    pub ids: Vec<u32>,
    /// The other FieldData scalars, in file order, without `TIME`.
    pub field_data: Vec<(String, f64)>,
}

/// Writes `frame` to `path` as a binary `.vtu` file, atomically (see [`write_atomic`]).
///
/// The same frame always gives the same bytes. Fails with [`Error::Vtk`] when the slices differ
/// in length, there are more than `u32::MAX` particles, or a field-data name is unusable, and
/// with [`Error::Io`] when the file cannot be written.
pub fn write_vtu(path: &Path, frame: &Frame) -> Result<()> {
    check_frame(frame).map_err(|message| vtk_error(path, message))?;
    write_atomic(path, |out| encode_frame(out, frame))
}

/// Reads a `.vtu` file with one UnstructuredGrid piece, as written by [`write_vtu`].
///
/// Needs the point arrays `density`, `velocity` and `id` and the FieldData array `TIME`; every
/// FieldData array must hold a single value. Fails with [`Error::Io`] when the file cannot be
/// read and with [`Error::Vtk`] when its contents do not fit.
pub fn read_vtu(path: &Path) -> Result<FrameData> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_frame(&bytes).map_err(|message| vtk_error(path, message))
}

fn vtk_error(path: &Path, message: String) -> Error {
    Error::Vtk {
        path: path.to_path_buf(),
        message,
    }
}

fn check_frame(frame: &Frame) -> std::result::Result<(), String> {
    let n = frame.positions.len();
    for (name, len) in [
        ("velocities", frame.velocities.len()),
        ("densities", frame.densities.len()),
        ("pressures", frame.pressures.len()),
        ("ids", frame.ids.len()),
    ] {
        if len != n {
            return Err(format!(
                "the frame has {n} positions but {len} {name}; all particle arrays must have \
                 equal length"
            ));
        }
    }
    if u32::try_from(n).is_err() {
        return Err(format!(
            "the frame has {n} particles, more than the {} a file can hold",
            u32::MAX
        ));
    }
    check_field_names(frame.field_data)
}

/// Checks that the FieldData names are unique, non-empty, free of control
/// characters and not `TIME`.
fn check_field_names(fields: &[(&str, f64)]) -> std::result::Result<(), String> {
    for (i, (name, _)) in fields.iter().enumerate() {
        if name.is_empty() || name.chars().any(char::is_control) {
            return Err(format!(
                "field data name {name:?} must be non-empty and free of control characters"
            ));
        }
        if *name == TIME {
            return Err(format!(
                "field data name `{TIME}` is reserved for the frame's time"
            ));
        }
        if fields[..i].iter().any(|(other, _)| other == name) {
            return Err(format!("field data name `{name}` appears twice"));
        }
    }
    Ok(())
}

/// Writes the whole file; `frame` has passed [`check_frame`].
fn encode_frame(out: &mut dyn Write, frame: &Frame) -> std::io::Result<()> {
    let n = frame.positions.len();
    write!(
        out,
        "<?xml version=\"1.0\"?>\n\
         <VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" \
         header_type=\"UInt64\">\n  <UnstructuredGrid>\n"
    )?;
    field_data(out, frame.time, frame.field_data)?;
    write!(
        out,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">\n      \
         <PointData Scalars=\"density\" Vectors=\"velocity\">\n"
    )?;
    let indent = "        ";
    data_array(
        out,
        &format!("{indent}<DataArray type=\"Float32\" Name=\"density\" format=\"binary\">"),
        4 * n,
        |b| {
            frame
                .densities
                .iter()
                .try_for_each(|d| b.push(&d.to_le_bytes()))
        },
    )?;
    data_array(
        out,
        &format!("{indent}<DataArray type=\"Float32\" Name=\"pressure\" format=\"binary\">"),
        4 * n,
        |b| {
            frame
                .pressures
                .iter()
                .try_for_each(|p| b.push(&p.to_le_bytes()))
        },
    )?;
    data_array(
        out,
        &format!(
            "{indent}<DataArray type=\"Float32\" Name=\"velocity\" NumberOfComponents=\"3\" \
             format=\"binary\">"
        ),
        12 * n,
        |b| {
            frame
                .velocities
                .iter()
                .flat_map(|v| v.to_array())
                .try_for_each(|c| b.push(&c.to_le_bytes()))
        },
    )?;
    data_array(
        out,
        &format!("{indent}<DataArray type=\"UInt32\" Name=\"id\" format=\"binary\">"),
        4 * n,
        |b| {
            frame
                .ids
                .iter()
                .try_for_each(|id| b.push(&id.to_le_bytes()))
        },
    )?;
    writeln!(out, "      </PointData>")?;
    points(out, frame.positions)?;
    // `check_frame` guarantees that `n` fits in a u32.
    let count = n as u32;
    data_array(
        out,
        &format!("{indent}<DataArray type=\"UInt32\" Name=\"connectivity\" format=\"binary\">"),
        4 * n,
        |b| (0..count).try_for_each(|i| b.push(&i.to_le_bytes())),
    )?;
    data_array(
        out,
        &format!("{indent}<DataArray type=\"UInt32\" Name=\"offsets\" format=\"binary\">"),
        4 * n,
        |b| (1..=count).try_for_each(|i| b.push(&i.to_le_bytes())),
    )?;
    data_array(
        out,
        &format!("{indent}<DataArray type=\"UInt8\" Name=\"types\" format=\"binary\">"),
        n,
        |b| {
            const VERTICES: [u8; 4096] = [VTK_VERTEX; 4096];
            let mut left = n;
            while left > 0 {
                let now = left.min(VERTICES.len());
                b.push(&VERTICES[..now])?;
                left -= now;
            }
            Ok(())
        },
    )?;
    write!(
        out,
        "      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n"
    )
}

/// Writes the `<FieldData>` element: `TIME` first, then `fields` in order
/// (names checked by [`check_field_names`]).
fn field_data(out: &mut dyn Write, time: f64, fields: &[(&str, f64)]) -> std::io::Result<()> {
    writeln!(out, "    <FieldData>")?;
    for (name, value) in std::iter::once((TIME, time)).chain(fields.iter().copied()) {
        let open = format!(
            "      <DataArray type=\"Float64\" Name=\"{}\" NumberOfTuples=\"1\" format=\"binary\">",
            escape_attribute(name)
        );
        data_array(out, &open, 8, |b| b.push(&value.to_le_bytes()))?;
    }
    writeln!(out, "    </FieldData>")
}

/// Writes the `<Points>` element of `positions` (Float64 x 3) and opens
/// `<Cells>`.
fn points(out: &mut dyn Write, positions: &[DVec3]) -> std::io::Result<()> {
    writeln!(out, "      <Points>")?;
    data_array(
        out,
        "        <DataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\" \
         format=\"binary\">",
        24 * positions.len(),
        |b| {
            positions
                .iter()
                .flat_map(|p| p.to_array())
                .try_for_each(|c| b.push(&c.to_le_bytes()))
        },
    )?;
    write!(out, "      </Points>\n      <Cells>\n")
}

/// A triangle surface to write as its own `.vtu` (the solids of a scene).
#[derive(Debug, Clone, Copy)]
pub struct Surface<'a> {
    /// Vertex positions (m).
    pub vertices: &'a [DVec3],
    /// Triangles as indices into `vertices`.
    pub triangles: &'a [[u32; 3]],
    /// A number per triangle, written as the cell array `solid` (which solid
    /// of the scene it belongs to).
    pub solid: &'a [u32],
}

/// VTK's cell type code of a triangle.
const VTK_TRIANGLE: u8 = 5;

/// Writes `surface` to `path` as a binary `.vtu` of triangles with the cell
/// array `solid`, atomically. Fails with [`Error::Vtk`] when the arrays do
/// not fit together (an index out of range, a count beyond `u32`).
pub fn write_surface_vtu(path: &Path, surface: &Surface) -> Result<()> {
    let (n, t) = (surface.vertices.len(), surface.triangles.len());
    let bad = surface.triangles.iter().flatten().any(|&v| v as usize >= n);
    if bad || surface.solid.len() != t || u32::try_from(3 * t).is_err() {
        return Err(vtk_error(
            path,
            format!(
                "a surface of {n} vertices, {t} triangles and {} solid numbers does not fit together",
                surface.solid.len()
            ),
        ));
    }
    write_atomic(path, |out| encode_surface(out, surface))
}

fn encode_surface(out: &mut dyn Write, surface: &Surface) -> std::io::Result<()> {
    let (n, t) = (surface.vertices.len(), surface.triangles.len());
    write!(
        out,
        "<?xml version=\"1.0\"?>\n\
         <VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" \
         header_type=\"UInt64\">\n  <UnstructuredGrid>\n    \
         <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{t}\">\n      <CellData Scalars=\"solid\">\n"
    )?;
    let indent = "        ";
    data_array(
        out,
        &format!("{indent}<DataArray type=\"UInt32\" Name=\"solid\" format=\"binary\">"),
        4 * t,
        |b| {
            surface
                .solid
                .iter()
                .try_for_each(|s| b.push(&s.to_le_bytes()))
        },
    )?;
    writeln!(out, "      </CellData>")?;
    points(out, surface.vertices)?;
    triangle_cells(out, surface.triangles)
}

/// Writes the connectivity, offsets and types of `triangles` and closes the
/// file (after [`points`] opened `<Cells>`).
fn triangle_cells(out: &mut dyn Write, triangles: &[[u32; 3]]) -> std::io::Result<()> {
    let t = triangles.len();
    let indent = "        ";
    data_array(
        out,
        &format!("{indent}<DataArray type=\"UInt32\" Name=\"connectivity\" format=\"binary\">"),
        12 * t,
        |b| {
            triangles
                .iter()
                .flatten()
                .try_for_each(|v| b.push(&v.to_le_bytes()))
        },
    )?;
    data_array(
        out,
        &format!("{indent}<DataArray type=\"UInt32\" Name=\"offsets\" format=\"binary\">"),
        4 * t,
        |b| (1..=t as u32).try_for_each(|i| b.push(&(3 * i).to_le_bytes())),
    )?;
    data_array(
        out,
        &format!("{indent}<DataArray type=\"UInt8\" Name=\"types\" format=\"binary\">"),
        t,
        |b| (0..t).try_for_each(|_| b.push(&[VTK_TRIANGLE])),
    )?;
    write!(
        out,
        "      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n"
    )
}

/// A fluid's free surface at one frame: triangles with the fluid's velocity
/// at every vertex.
#[derive(Debug, Clone, Copy)]
pub struct FluidSurface<'a> {
    /// Simulated time (s), written as the FieldData array `TIME`.
    pub time: f64,
    /// Vertex positions (m).
    pub vertices: &'a [DVec3],
    /// Triangles as indices into `vertices`, counter-clockwise seen from
    /// outside the fluid.
    pub triangles: &'a [[u32; 3]],
    /// The fluid's velocity at each vertex (m/s), one per vertex.
    pub velocities: &'a [Vec3],
    /// Extra FieldData scalars after `TIME`, under the rules of
    /// [`Frame::field_data`].
    pub field_data: &'a [(&'a str, f64)],
}

/// Writes `surface` to `path` as a binary `.vtu` of triangles with the point
/// array `velocity` (Float32 x 3) and FieldData `TIME` first, atomically.
/// Fails with [`Error::Vtk`] when the arrays do not fit together (an index
/// out of range, a velocity count other than the vertex count, a count
/// beyond `u32`) or a field-data name is unusable.
pub fn write_fluid_surface_vtu(path: &Path, surface: &FluidSurface) -> Result<()> {
    let (n, t) = (surface.vertices.len(), surface.triangles.len());
    let bad = surface.triangles.iter().flatten().any(|&v| v as usize >= n);
    if bad || surface.velocities.len() != n || u32::try_from(3 * t).is_err() {
        return Err(vtk_error(
            path,
            format!(
                "a surface of {n} vertices, {t} triangles and {} velocities does not fit together",
                surface.velocities.len()
            ),
        ));
    }
    check_field_names(surface.field_data).map_err(|message| vtk_error(path, message))?;
    write_atomic(path, |out| encode_fluid_surface(out, surface))
}

fn encode_fluid_surface(out: &mut dyn Write, surface: &FluidSurface) -> std::io::Result<()> {
    let (n, t) = (surface.vertices.len(), surface.triangles.len());
    write!(
        out,
        "<?xml version=\"1.0\"?>\n\
         <VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" \
         header_type=\"UInt64\">\n  <UnstructuredGrid>\n"
    )?;
    field_data(out, surface.time, surface.field_data)?;
    write!(
        out,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{t}\">\n      \
         <PointData Vectors=\"velocity\">\n"
    )?;
    data_array(
        out,
        "        <DataArray type=\"Float32\" Name=\"velocity\" NumberOfComponents=\"3\" \
         format=\"binary\">",
        12 * n,
        |b| {
            surface
                .velocities
                .iter()
                .flat_map(|v| v.to_array())
                .try_for_each(|c| b.push(&c.to_le_bytes()))
        },
    )?;
    writeln!(out, "      </PointData>")?;
    points(out, surface.vertices)?;
    triangle_cells(out, surface.triangles)
}

/// Writes `open`, the base64 of the UInt64 byte count followed by `byte_len` bytes pushed by
/// `fill`, and the closing tag.
fn data_array(
    out: &mut dyn Write,
    open: &str,
    byte_len: usize,
    fill: impl FnOnce(&mut Base64) -> std::io::Result<()>,
) -> std::io::Result<()> {
    out.write_all(open.as_bytes())?;
    let mut encoder = Base64::new(out);
    encoder.push(&(byte_len as u64).to_le_bytes())?;
    fill(&mut encoder)?;
    encoder.finish()?;
    out.write_all(b"</DataArray>\n")
}

/// Escapes `&`, `<`, `>`, `"` and `'` for use inside a double-quoted XML attribute.
pub(super) fn escape_attribute(s: &str) -> String {
    let mut escaped = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => escaped.push_str("&amp;"),
            '<' => escaped.push_str("&lt;"),
            '>' => escaped.push_str("&gt;"),
            '"' => escaped.push_str("&quot;"),
            '\'' => escaped.push_str("&apos;"),
            c => escaped.push(c),
        }
    }
    escaped
}

/// The standard base64 alphabet (RFC 4648), which VTK expects.
const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Raw bytes collected before they are encoded and written (a multiple of 3).
const CHUNK: usize = 3 * 16 * 1024;

/// Streams one padded base64 text to a writer.
struct Base64<'w> {
    out: &'w mut dyn Write,
    pending: Vec<u8>,
    text: Vec<u8>,
}

impl<'w> Base64<'w> {
    fn new(out: &'w mut dyn Write) -> Self {
        Base64 {
            out,
            pending: Vec::with_capacity(CHUNK + 64),
            text: Vec::with_capacity(CHUNK / 3 * 4),
        }
    }

    fn push(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.pending.extend_from_slice(bytes);
        if self.pending.len() >= CHUNK {
            self.write_whole_triples()?;
        }
        Ok(())
    }

    /// Encodes and writes the pending bytes up to the last whole group of three.
    fn write_whole_triples(&mut self) -> std::io::Result<()> {
        let whole = self.pending.len() - self.pending.len() % 3;
        for t in self.pending[..whole].chunks_exact(3) {
            let bits = u32::from(t[0]) << 16 | u32::from(t[1]) << 8 | u32::from(t[2]);
            self.text.extend_from_slice(&[
                ALPHABET[(bits >> 18) as usize & 63],
                ALPHABET[(bits >> 12) as usize & 63],
                ALPHABET[(bits >> 6) as usize & 63],
                ALPHABET[bits as usize & 63],
            ]);
        }
        self.out.write_all(&self.text)?;
        self.text.clear();
        self.pending.drain(..whole);
        Ok(())
    }

    /// Writes what is left, padded with `=`.
    fn finish(mut self) -> std::io::Result<()> {
        self.write_whole_triples()?;
        let tail = match *self.pending.as_slice() {
            [] => return Ok(()),
            [a] => {
                let bits = u32::from(a) << 16;
                [
                    ALPHABET[(bits >> 18) as usize & 63],
                    ALPHABET[(bits >> 12) as usize & 63],
                    b'=',
                    b'=',
                ]
            }
            [a, b, ..] => {
                let bits = u32::from(a) << 16 | u32::from(b) << 8;
                [
                    ALPHABET[(bits >> 18) as usize & 63],
                    ALPHABET[(bits >> 12) as usize & 63],
                    ALPHABET[(bits >> 6) as usize & 63],
                    b'=',
                ]
            }
        };
        self.out.write_all(&tail)
    }
}

/// Decodes a whole file; errors are messages for [`Error::Vtk`].
fn decode_frame(bytes: &[u8]) -> std::result::Result<FrameData, String> {
    let file = VTKFile::parse(bytes).map_err(|e| format!("not a readable VTK XML file: {e}"))?;
    let encoding = EncodingInfo {
        byte_order: file.byte_order,
        header_type: file.header_type.unwrap_or(ScalarType::UInt32),
        compressor: file.compressor,
        compression_level: 0,
    };
    let mut field_data = read_field_data(bytes, encoding)?;
    let time_at = field_data
        .iter()
        .position(|(name, _)| name == TIME)
        .ok_or_else(|| format!("no FieldData array `{TIME}`"))?;
    let (_, time) = field_data.remove(time_at);

    let vtk = Vtk::try_from(file).map_err(|e| format!("cannot decode the VTK data: {e}"))?;
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        return Err("not an UnstructuredGrid file".to_string());
    };
    let [piece] = <[_; 1]>::try_from(pieces)
        .map_err(|pieces| format!("expected one piece, found {}", pieces.len()))?;
    let piece = piece
        .into_loaded_piece_data(None)
        .map_err(|e| format!("cannot load the piece: {e}"))?;
    let n = piece.num_points();

    let coordinates = values::<f64>(&piece.points, "Points", 3 * n)?;
    let point_array = |name: &str| {
        piece
            .data
            .point
            .iter()
            .find_map(|a| match a {
                Attribute::DataArray(array) if array.name == name => Some(&array.data),
                _ => None,
            })
            .ok_or_else(|| format!("no point array `{name}` (or it could not be decoded)"))
    };
    let velocity = values::<f32>(point_array("velocity")?, "velocity", 3 * n)?;
    Ok(FrameData {
        time,
        positions: coordinates.chunks_exact(3).map(DVec3::from_slice).collect(),
        velocities: velocity.chunks_exact(3).map(Vec3::from_slice).collect(),
        densities: values::<f32>(point_array("density")?, "density", n)?,
        pressures: match point_array("pressure") {
            Ok(array) => values::<f32>(array, "pressure", n)?,
            Err(_) => Vec::new(),
        },
        ids: values::<u32>(point_array("id")?, "id", n)?,
        field_data,
    })
}

/// The values of `buffer` as `T`, which must number `expected`.
fn values<T: vtkio::model::Scalar>(
    buffer: &IOBuffer,
    name: &str,
    expected: usize,
) -> std::result::Result<Vec<T>, String> {
    let values = buffer.cast_into::<T>().ok_or_else(|| {
        format!(
            "array `{name}` of type {:?} does not convert to {}",
            buffer.scalar_type(),
            std::any::type_name::<T>()
        )
    })?;
    if values.len() != expected {
        return Err(format!(
            "array `{name}` has {} values, expected {expected}",
            values.len()
        ));
    }
    Ok(values)
}

/// Finds the dataset's `<FieldData>` element in the raw file and decodes each of its single-value
/// arrays with vtkio (which does not model FieldData itself).
fn read_field_data(
    bytes: &[u8],
    encoding: EncodingInfo,
) -> std::result::Result<Vec<(String, f64)>, String> {
    let Some(start) = find(bytes, b"<FieldData") else {
        return Ok(Vec::new());
    };
    let rest = &bytes[start + b"<FieldData".len()..];
    let tag_end = find(rest, b">").ok_or("unterminated <FieldData> tag")?;
    if rest[..tag_end].ends_with(b"/") {
        return Ok(Vec::new());
    }
    let body = &rest[tag_end + 1..];
    let end = find(body, b"</FieldData>").ok_or("missing </FieldData>")?;
    let body = std::str::from_utf8(&body[..end]).map_err(|_| "FieldData is not UTF-8")?;

    let mut fields = Vec::new();
    let mut rest = body;
    while let Some(at) = rest.find("<DataArray") {
        let tag = parse_tag(&rest[at + "<DataArray".len()..])?;
        let after = tag.after;
        let (text, after) = if tag.self_closing {
            ("", after)
        } else {
            let end = after
                .find("</DataArray>")
                .ok_or("missing </DataArray> in FieldData")?;
            (&after[..end], &after[end + "</DataArray>".len()..])
        };
        fields.push(decode_field(&tag, text.trim(), encoding)?);
        rest = after;
    }
    Ok(fields)
}

/// Decodes one FieldData `<DataArray>` that must hold exactly one value.
fn decode_field(
    tag: &Tag,
    text: &str,
    encoding: EncodingInfo,
) -> std::result::Result<(String, f64), String> {
    let get = |key: &str| tag.get(key);
    let name = get("Name")
        .ok_or("a FieldData array has no Name")?
        .to_string();
    let count = |key: &str| -> std::result::Result<u32, String> {
        get(key).map_or(Ok(1), |v| {
            v.trim()
                .parse()
                .map_err(|_| format!("FieldData array `{name}` has {key}=\"{v}\""))
        })
    };
    let (tuples, components) = (count("NumberOfTuples")?, count("NumberOfComponents")?);
    if tuples != 1 || components != 1 {
        return Err(format!(
            "FieldData array `{name}` holds {tuples} tuple(s) of {components} component(s), \
             expected a single value"
        ));
    }
    let type_name = get("type").ok_or_else(|| format!("FieldData array `{name}` has no type"))?;
    let scalar_type = scalar_type(type_name)
        .ok_or_else(|| format!("FieldData array `{name}` has unknown type `{type_name}`"))?;
    let format = match get("format") {
        Some("binary") => DataArrayFormat::Binary,
        Some("ascii") => DataArrayFormat::Ascii,
        other => {
            return Err(format!(
                "FieldData array `{name}` has format {other:?}; only inline binary and ascii are read"
            ));
        }
    };
    let header_chars = 4 * encoding.header_type.size().div_ceil(3);
    if format == DataArrayFormat::Binary && text.len() < header_chars {
        return Err(format!(
            "FieldData array `{name}` is too short to hold its byte-count header"
        ));
    }
    let array = DataArray {
        scalar_type,
        name: name.clone(),
        num_comp: 1,
        format,
        offset: None,
        range_min: None,
        range_max: None,
        data: vec![Data::Data(text.to_string())],
    };
    let decoded = array
        .into_field_array(1, None, encoding)
        .map_err(|e| format!("FieldData array `{name}`: {e}"))?;
    let value = values::<f64>(&decoded.data, &name, 1)?;
    Ok((name, value[0]))
}

fn scalar_type(name: &str) -> Option<ScalarType> {
    Some(match name {
        "Int8" => ScalarType::Int8,
        "UInt8" => ScalarType::UInt8,
        "Int16" => ScalarType::Int16,
        "UInt16" => ScalarType::UInt16,
        "Int32" => ScalarType::Int32,
        "UInt32" => ScalarType::UInt32,
        "Int64" => ScalarType::Int64,
        "UInt64" => ScalarType::UInt64,
        "Float32" => ScalarType::Float32,
        "Float64" => ScalarType::Float64,
        _ => return None,
    })
}

fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack.windows(needle.len()).position(|w| w == needle)
}

/// The attributes of an XML start tag and the text after it.
pub(super) struct Tag<'a> {
    attributes: Vec<(String, String)>,
    /// The text after the tag's `>` or `/>`.
    pub(super) after: &'a str,
    /// Whether the tag closed itself (`/>`).
    pub(super) self_closing: bool,
}

impl Tag<'_> {
    /// The unescaped value of attribute `key`.
    pub(super) fn get(&self, key: &str) -> Option<&str> {
        self.attributes
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
}

/// Parses the `key="value"` pairs of a start tag whose name has already been consumed, up to
/// its `>` or `/>`.
pub(super) fn parse_tag(s: &str) -> std::result::Result<Tag<'_>, String> {
    let mut attributes = Vec::new();
    let mut rest = s;
    loop {
        rest = rest.trim_start();
        for (end, self_closing) in [("/>", true), (">", false)] {
            if let Some(after) = rest.strip_prefix(end) {
                return Ok(Tag {
                    attributes,
                    after,
                    self_closing,
                });
            }
        }
        let eq = rest
            .find('=')
            .ok_or("malformed attribute: no `=` before the end of the tag")?;
        let key = rest[..eq].trim().to_string();
        let value = rest[eq + 1..].trim_start();
        let quote = value
            .chars()
            .next()
            .filter(|q| *q == '"' || *q == '\'')
            .ok_or_else(|| format!("attribute `{key}` is not quoted"))?;
        let close = value[1..]
            .find(quote)
            .ok_or_else(|| format!("attribute `{key}` is not closed"))?;
        attributes.push((key, unescape(&value[1..1 + close])));
        rest = &value[close + 2..];
    }
}

/// Undoes XML's predefined entities and numeric character references.
fn unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(at) = rest.find('&') {
        out.push_str(&rest[..at]);
        rest = &rest[at..];
        let entity = rest.find(';').map(|end| (&rest[1..end], end));
        let decoded = entity.and_then(|(name, end)| {
            let c = match name {
                "amp" => '&',
                "lt" => '<',
                "gt" => '>',
                "quot" => '"',
                "apos" => '\'',
                _ => {
                    let code = match name.strip_prefix("#x") {
                        Some(hex) => u32::from_str_radix(hex, 16).ok()?,
                        None => name.strip_prefix('#')?.parse().ok()?,
                    };
                    char::from_u32(code)?
                }
            };
            Some((c, end))
        });
        match decoded {
            Some((c, end)) => {
                out.push(c);
                rest = &rest[end + 1..];
            }
            None => {
                out.push('&');
                rest = &rest[1..];
            }
        }
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use vtkio::model::{CellType, VertexNumbers};

    /// Deterministic pseudo-random numbers, so that every bit pattern gets exercised.
    struct Lcg(u64);

    impl Lcg {
        fn next(&mut self) -> u64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            self.0 >> 11
        }
        fn unit(&mut self) -> f64 {
            self.next() as f64 / (1u64 << 53) as f64
        }
    }

    struct Arrays {
        positions: Vec<DVec3>,
        velocities: Vec<Vec3>,
        densities: Vec<f32>,
        pressures: Vec<f32>,
        ids: Vec<u32>,
    }

    fn arrays(n: usize) -> Arrays {
        let mut rng = Lcg(42);
        let mut coordinate = || 10_000.0 * rng.unit() - 5_000.0;
        let positions: Vec<DVec3> = (0..n)
            .map(|_| DVec3::new(coordinate(), coordinate(), coordinate()))
            .collect();
        let mut rng = Lcg(7);
        let velocities = (0..n)
            .map(|_| {
                Vec3::new(
                    rng.unit() as f32 - 0.5,
                    -(rng.unit() as f32),
                    3.0 * rng.unit() as f32,
                )
            })
            .collect();
        let densities = (0..n).map(|i| 1000.0 + (i % 13) as f32 * 0.125).collect();
        let ids = (0..n as u32)
            .map(|i| i.wrapping_mul(2_654_435_761))
            .collect();
        let pressures = (0..n).map(|i| (i % 7) as f32 * 250.5).collect();
        Arrays {
            positions,
            velocities,
            densities,
            pressures,
            ids,
        }
    }

    fn frame<'a>(a: &'a Arrays, field_data: &'a [(&'a str, f64)]) -> Frame<'a> {
        Frame {
            time: 0.1 + 0.2,
            positions: &a.positions,
            velocities: &a.velocities,
            densities: &a.densities,
            pressures: &a.pressures,
            ids: &a.ids,
            field_data,
        }
    }

    const FIELDS: &[(&str, f64)] = &[
        ("removed_particles", 3.0),
        ("hash_load_factor", 0.734_218_765_432_1),
        ("odd <name> & \"quotes\"", -1.5e-300),
    ];

    #[test]
    fn written_frame_reads_back_with_bit_exact_positions_and_all_arrays() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("frame_0000.vtu");
        let mut a = arrays(5_000);
        a.positions[0] = DVec3::new(9_999.999_999_999_9, -0.0, 1e-9);
        a.positions[1] = DVec3::new(f64::MIN_POSITIVE, 5e-324, -9_876.543_210_987_654);
        write_vtu(&path, &frame(&a, FIELDS)).unwrap();

        let back = read_vtu(&path).unwrap();
        assert_eq!(back.time.to_bits(), (0.1f64 + 0.2).to_bits());
        assert_eq!(back.positions.len(), a.positions.len());
        for (got, want) in back.positions.iter().zip(&a.positions) {
            assert_eq!(
                got.to_array().map(f64::to_bits),
                want.to_array().map(f64::to_bits)
            );
        }
        assert_eq!(back.velocities, a.velocities);
        assert_eq!(back.densities, a.densities);
        assert_eq!(back.pressures, a.pressures);
        assert_eq!(back.ids, a.ids);
        let want: Vec<(String, f64)> = FIELDS.iter().map(|(k, v)| (k.to_string(), *v)).collect();
        assert_eq!(back.field_data, want);
    }

    #[test]
    fn empty_frame_writes_and_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.vtu");
        let a = arrays(0);
        write_vtu(&path, &frame(&a, &[])).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("<Piece NumberOfPoints=\"0\" NumberOfCells=\"0\">"));
        let back = read_vtu(&path).unwrap();
        assert_eq!(
            back,
            FrameData {
                time: 0.1 + 0.2,
                ..FrameData::default()
            }
        );
    }

    #[test]
    fn written_frame_has_float64_points_and_one_vertex_cell_per_particle() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cells.vtu");
        let a = arrays(10);
        write_vtu(&path, &frame(&a, &[])).unwrap();

        let vtk = Vtk::import(&path).unwrap();
        let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
            panic!("not an UnstructuredGrid");
        };
        let piece = pieces[0].load_piece_data(None).unwrap();
        assert!(matches!(piece.points, IOBuffer::F64(_)));
        assert_eq!(piece.cells.types, vec![CellType::Vertex; 10]);
        let VertexNumbers::XML {
            connectivity,
            offsets,
        } = piece.cells.cell_verts
        else {
            panic!("cells are not in XML form");
        };
        assert_eq!(connectivity, (0..10).collect::<Vec<u64>>());
        assert_eq!(offsets, (1..=10).collect::<Vec<u64>>());
        let types: Vec<(String, bool)> = piece
            .data
            .point
            .iter()
            .map(|attribute| match attribute {
                Attribute::DataArray(array) => (
                    array.name.clone(),
                    match array.name.as_str() {
                        "density" | "pressure" => {
                            matches!(array.data, IOBuffer::F32(_)) && array.num_comp() == 1
                        }
                        "velocity" => {
                            matches!(array.data, IOBuffer::F32(_)) && array.num_comp() == 3
                        }
                        "id" => matches!(array.data, IOBuffer::U32(_)) && array.num_comp() == 1,
                        _ => false,
                    },
                ),
                Attribute::Field { name, .. } => (name.clone(), false),
            })
            .collect();
        assert_eq!(
            types,
            [
                ("density", true),
                ("pressure", true),
                ("velocity", true),
                ("id", true)
            ]
            .map(|(name, ok)| (name.to_string(), ok))
        );
    }

    #[test]
    fn file_holds_binary_arrays_and_time_first_in_field_data() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("text.vtu");
        let a = arrays(3);
        write_vtu(&path, &frame(&a, FIELDS)).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(!text.contains("ascii"));
        assert!(!text.contains("compressor"));
        assert_eq!(text.matches("format=\"binary\"").count(), 5 + 7);
        let time = text.find("Name=\"TIME\" NumberOfTuples=\"1\"").unwrap();
        let removed = text.find("Name=\"removed_particles\"").unwrap();
        let piece = text.find("<Piece").unwrap();
        assert!(time < removed && removed < piece);
        assert!(text.contains("Name=\"odd &lt;name&gt; &amp; &quot;quotes&quot;\""));
    }

    #[test]
    fn same_frame_gives_byte_identical_files() {
        let dir = tempfile::tempdir().unwrap();
        let (first, second) = (dir.path().join("a.vtu"), dir.path().join("b.vtu"));
        let a = arrays(1_000);
        write_vtu(&first, &frame(&a, FIELDS)).unwrap();
        write_vtu(&second, &frame(&a, FIELDS)).unwrap();
        assert_eq!(
            std::fs::read(first).unwrap(),
            std::fs::read(second).unwrap()
        );
    }

    #[test]
    fn arrays_of_different_lengths_are_a_vtk_error_and_write_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.vtu");
        let mut a = arrays(4);
        a.densities.pop();
        let err = write_vtu(&path, &frame(&a, &[])).unwrap_err();
        assert!(
            matches!(&err, Error::Vtk { path: p, message } if *p == path && message.contains("3 densities")),
            "got {err:?}"
        );
        assert!(!path.exists());
    }

    #[test]
    fn fluid_surface_whose_arrays_do_not_fit_is_a_vtk_error_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("surface.vtu");
        let vertices = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let surface = |triangles: &'static [[u32; 3]], velocities: &'static [Vec3]| FluidSurface {
            time: 0.0,
            vertices: &vertices,
            triangles,
            velocities,
            field_data: &[],
        };
        for (triangles, velocities) in [
            (&[[0, 1, 3]][..], &[Vec3::ZERO; 3][..]),
            (&[[0, 1, 2]][..], &[Vec3::ZERO; 2][..]),
        ] {
            let err = write_fluid_surface_vtu(&path, &surface(triangles, velocities)).unwrap_err();
            assert!(
                matches!(&err, Error::Vtk { path: p, message } if *p == path
                    && message.contains("3 vertices")),
                "got {err:?}"
            );
            assert!(!path.exists());
        }
        write_fluid_surface_vtu(&path, &surface(&[[0, 1, 2]], &[Vec3::X; 3])).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("NumberOfPoints=\"3\" NumberOfCells=\"1\""));
        assert!(text.contains("Name=\"TIME\"") && text.contains("Name=\"velocity\""));
    }

    #[test]
    fn reserved_duplicate_or_empty_field_names_are_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.vtu");
        let a = arrays(1);
        for fields in [
            &[("TIME", 1.0)][..],
            &[("x", 1.0), ("x", 2.0)],
            &[("", 1.0)],
            &[("new\nline", 1.0)],
        ] {
            let err = write_vtu(&path, &frame(&a, fields)).unwrap_err();
            assert!(matches!(err, Error::Vtk { .. }), "{fields:?} gave {err:?}");
        }
        assert!(!path.exists());
    }

    #[test]
    fn writing_into_a_missing_folder_is_an_io_error_naming_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("missing").join("frame.vtu");
        let a = arrays(2);
        let err = write_vtu(&path, &frame(&a, &[])).unwrap_err();
        assert!(
            matches!(&err, Error::Io { path: p, .. } if *p == path),
            "got {err:?}"
        );
        assert!(err.to_string().starts_with(&path.display().to_string()));
    }

    #[test]
    fn reading_a_missing_file_is_an_io_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("none.vtu");
        let err = read_vtu(&path).unwrap_err();
        assert!(
            matches!(&err, Error::Io { path: p, .. } if *p == path),
            "got {err:?}"
        );
    }

    #[test]
    fn reading_a_file_that_is_not_vtk_is_a_vtk_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("junk.vtu");
        std::fs::write(&path, "this is not XML").unwrap();
        let err = read_vtu(&path).unwrap_err();
        assert!(
            matches!(&err, Error::Vtk { path: p, .. } if *p == path),
            "got {err:?}"
        );
    }

    #[test]
    fn reading_a_file_without_time_is_a_vtk_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("notime.vtu");
        let a = arrays(2);
        write_vtu(&path, &frame(&a, &[])).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, text.replace("Name=\"TIME\"", "Name=\"T\"")).unwrap();
        let err = read_vtu(&path).unwrap_err();
        assert!(
            matches!(&err, Error::Vtk { message, .. } if message.contains("TIME")),
            "got {err:?}"
        );
    }

    fn base64(pieces: &[&[u8]]) -> String {
        let mut out = Vec::new();
        let mut encoder = Base64::new(&mut out);
        for piece in pieces {
            encoder.push(piece).unwrap();
        }
        encoder.finish().unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn base64_matches_the_rfc_4648_test_vectors() {
        let vectors = [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ];
        for (plain, encoded) in vectors {
            assert_eq!(base64(&[plain.as_bytes()]), encoded);
        }
    }

    #[test]
    fn base64_does_not_depend_on_how_the_bytes_are_split() {
        let bytes: Vec<u8> = (0..3 * CHUNK + 17).map(|i| (i * 7 % 251) as u8).collect();
        let whole = base64(&[&bytes]);
        let split: Vec<&[u8]> = bytes.chunks(5).collect();
        assert_eq!(base64(&split), whole);
        assert_eq!(whole.len(), bytes.len().div_ceil(3) * 4);
    }

    #[test]
    fn xml_entities_are_unescaped() {
        assert_eq!(
            unescape("a&amp;b&lt;&gt;&quot;&apos;&#65;&#x42;&bogus;"),
            "a&b<>\"'AB&bogus;"
        );
        assert_eq!(unescape(&escape_attribute("<&\"'>")), "<&\"'>");
    }
}
