//! Consumes a frame read back from a run's output and produces its
//! particles sorted by id, each field as its bits: what the tests of
//! distributed runs compare with the run of one process.

use sparsph::io::vtk::FrameData;

/// A particle of a frame as bits: id, position, velocity, density.
pub type Bits = (u32, [u64; 3], [u32; 3], u32);

/// The frame's particles sorted by id, as bits.
pub fn by_id(frame: &FrameData) -> Vec<Bits> {
    let mut rows: Vec<Bits> = (0..frame.ids.len())
        .map(|i| {
            (
                frame.ids[i],
                frame.positions[i].to_array().map(f64::to_bits),
                frame.velocities[i].to_array().map(f32::to_bits),
                frame.densities[i].to_bits(),
            )
        })
        .collect();
    rows.sort_unstable_by_key(|r| r.0);
    rows
}
