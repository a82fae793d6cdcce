//! Consumes the names of the pieces the ranks of a distributed run wrote
//! for one frame and produces the VTK parallel file (`.pvtu`) that lists
//! them, so that ParaView opens the frame as one; reads such a file back
//! into one [`FrameData`] (the pieces' particles, piece after piece), and
//! [`read_frame`] reads either kind.

use std::path::Path;

use super::{FrameData, read_vtu, vtk_error};
use crate::error::Result;
use crate::io::write_atomic;
use crate::scene::{Output, PointArray};

/// The VTK type and components of point array `array` in a piece.
fn array_type(array: PointArray) -> (&'static str, usize) {
    match array {
        PointArray::Density | PointArray::Pressure => ("Float32", 1),
        PointArray::Velocity => ("Float32", 3),
        PointArray::Id => ("UInt32", 1),
    }
}

/// Writes the `.pvtu` at `path` listing `pieces` (file names beside it,
/// each a `.vtu` written with the arrays of `output`), atomically.
pub fn write_pvtu(path: &Path, pieces: &[String], output: &Output) -> Result<()> {
    let mut text = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\" \
         byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <PUnstructuredGrid GhostLevel=\"0\">\n    \
         <PPointData>\n",
    );
    for &array in &output.arrays {
        let (kind, components) = array_type(array);
        text.push_str(&format!(
            "      <PDataArray type=\"{kind}\" Name=\"{}\" NumberOfComponents=\"{components}\"/>\n",
            array.name()
        ));
    }
    text.push_str(
        "    </PPointData>\n    <PPoints>\n      <PDataArray type=\"Float64\" Name=\"Points\" \
         NumberOfComponents=\"3\"/>\n    </PPoints>\n",
    );
    for piece in pieces {
        text.push_str(&format!(
            "    <Piece Source=\"{}\"/>\n",
            super::escape_attribute(piece)
        ));
    }
    text.push_str("  </PUnstructuredGrid>\n</VTKFile>\n");
    write_atomic(path, |w| w.write_all(text.as_bytes()))
}

/// The pieces a `.pvtu` file lists, as paths beside it.
pub fn pvtu_pieces(path: &Path) -> Result<Vec<std::path::PathBuf>> {
    let text = std::fs::read_to_string(path).map_err(|e| crate::Error::io(path, e))?;
    if !text.contains("type=\"PUnstructuredGrid\"") {
        return Err(vtk_error(path, "not a PUnstructuredGrid file".into()));
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut pieces = Vec::new();
    for part in text.split("<Piece").skip(1) {
        let tag = super::parse_tag(part).map_err(|m| vtk_error(path, m))?;
        let source = tag
            .get("Source")
            .ok_or_else(|| vtk_error(path, "a <Piece> without `Source`".into()))?;
        pieces.push(dir.join(source));
    }
    Ok(pieces)
}

/// Reads the frame of a `.pvtu` file: its pieces' particles, piece after
/// piece, with the time and field data of the first piece (every piece
/// carries the same). Fails like [`read_vtu`] on a piece, and when the
/// pieces disagree on the time.
pub fn read_pvtu(path: &Path) -> Result<FrameData> {
    let mut frame: Option<FrameData> = None;
    for piece in pvtu_pieces(path)? {
        let part = read_vtu(&piece)?;
        let Some(whole) = frame.as_mut() else {
            frame = Some(part);
            continue;
        };
        if part.time != whole.time {
            return Err(vtk_error(
                &piece,
                format!(
                    "holds time {} but the first piece {}",
                    part.time, whole.time
                ),
            ));
        }
        whole.positions.extend(part.positions);
        whole.velocities.extend(part.velocities);
        whole.densities.extend(part.densities);
        whole.pressures.extend(part.pressures);
        whole.ids.extend(part.ids);
    }
    frame.ok_or_else(|| vtk_error(path, "lists no pieces".into()))
}

/// Reads a frame from a `.vtu` or a `.pvtu` file (by its extension).
pub fn read_frame(path: &Path) -> Result<FrameData> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("pvtu") => read_pvtu(path),
        _ => read_vtu(path),
    }
}
