//! Consumes a simulation's complete state with the run's settings and
//! produces a checkpoint file (`NAME_checkpoint_FFFF.bin`), written
//! atomically; reads such a file back, refusing any that is truncated,
//! corrupt, of another format version or of another scene. A distributed
//! run writes one such file per rank (`NAME_checkpoint_FFFF_rR.bin`, its
//! own particles) and then one manifest (`NAME_checkpoint_FFFF.json`)
//! naming them with their checksums: the manifest is the checkpoint, and
//! reading it reads the pieces as one state.
//!
//! Layout (all little-endian):
//! - 8 bytes magic `SPHCKPT\0`, `u32` format version ([`VERSION`]);
//! - `u64` header length, then the header as JSON ([`Header`]: the scene as
//!   resolved, the run's settings, the frame, the particle count and the
//!   clock);
//! - the particle arrays in their current order: positions (`3 n` `f64`),
//!   velocities, half-step velocities, accelerations (`3 n` `f32` each),
//!   densities (`n` `f32`), ids (`n` `u32`);
//! - `u32` CRC-32 of every byte before it.

use std::path::{Path, PathBuf};

use glam::{DVec3, Vec3};

use crate::error::{Error, Result};
use crate::io::{OutputOptions, write_atomic};
use crate::particles::Particles;
use crate::scene::Scene;
use crate::sim::{Clock, SimState};

pub mod manifest;

/// The first bytes of every checkpoint.
pub const MAGIC: &[u8; 8] = b"SPHCKPT\0";
/// The format version this build writes and reads.
pub const VERSION: u32 = 1;

/// What a checkpoint records besides the particle arrays.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Header {
    /// The scene as resolved (overrides applied).
    pub scene: Scene,
    /// The run's output settings.
    pub options: OutputOptions,
    /// Frames between checkpoints.
    pub checkpoint_every: u32,
    /// The last frame written before this checkpoint; the run continues
    /// with the next.
    pub frame: u32,
    /// Particles in the arrays.
    pub particles: u64,
    /// Mass and clock of the simulation.
    pub clock: Clock,
}

/// A checkpoint read back: the header and the state to restore.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// The recorded settings.
    pub header: Header,
    /// The simulation's state.
    pub state: SimState,
}

/// The file name of the checkpoint after frame `frame` of a scene called
/// `name`.
pub fn file_name(name: &str, frame: u32) -> String {
    format!("{name}_checkpoint_{frame:04}.bin")
}

/// The file name of rank `rank`'s piece of the checkpoint after frame
/// `frame` of a distributed run of a scene called `name`.
pub fn piece_file_name(name: &str, frame: u32, rank: usize) -> String {
    format!("{name}_checkpoint_{frame:04}_r{rank}.bin")
}

/// The file name of the manifest of a distributed run's checkpoint after
/// frame `frame` of a scene called `name`.
pub fn manifest_file_name(name: &str, frame: u32) -> String {
    format!("{name}_checkpoint_{frame:04}.json")
}

/// Writes the checkpoint of `state` after frame `frame` into `path`,
/// atomically: a crash leaves the old file or the new one, never a torn one.
/// Returns the file's checksum (its last four bytes), which a manifest
/// records for a piece.
pub fn write(
    path: &Path,
    scene: &Scene,
    options: OutputOptions,
    checkpoint_every: u32,
    frame: u32,
    state: &SimState,
) -> Result<u32> {
    let header = Header {
        scene: scene.clone(),
        options,
        checkpoint_every,
        frame,
        particles: state.particles.len() as u64,
        clock: state.clock,
    };
    let bytes = encode(path, &header, &state.particles)?;
    write_atomic(path, |w| w.write_all(&bytes))?;
    Ok(stored_crc(&bytes))
}

/// The checksum a file of `bytes` ends with (0 for one too short to hold one).
fn stored_crc(bytes: &[u8]) -> u32 {
    bytes.len().checked_sub(4).map_or(0, |k| {
        u32::from_le_bytes(bytes[k..].try_into().expect("4 bytes"))
    })
}

/// The bytes of the checkpoint of `header` and the particles `p` (see the
/// module's layout); `path` only names the file in an error.
fn encode(path: &Path, header: &Header, p: &Particles) -> Result<Vec<u8>> {
    debug_assert_eq!(header.particles, p.len() as u64);
    let json = serde_json::to_vec(header).map_err(|e| Error::Checkpoint {
        path: path.to_path_buf(),
        message: format!("cannot encode the header: {e}"),
    })?;
    let n = p.len();
    let mut bytes = Vec::with_capacity(64 + json.len() + n * (24 + 4 * 12 + 8));
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&VERSION.to_le_bytes());
    bytes.extend_from_slice(&(json.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&json);
    for x in &p.position {
        for c in x.to_array() {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    for field in [&p.velocity, &p.half_velocity, &p.acceleration] {
        for v in field {
            for c in v.to_array() {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    for d in &p.density {
        bytes.extend_from_slice(&d.to_le_bytes());
    }
    for id in &p.id {
        bytes.extend_from_slice(&id.to_le_bytes());
    }
    let crc = crc32fast::hash(&bytes);
    bytes.extend_from_slice(&crc.to_le_bytes());
    Ok(bytes)
}

/// A reader over the checkpoint's bytes that fails, naming what was
/// missing, instead of reading past the end.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &str) -> std::result::Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(format!(
                "truncated: {what} needs {n} bytes at offset {}, the file has {}",
                self.at,
                self.bytes.len()
            ));
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn u32(&mut self, what: &str) -> std::result::Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4, what)?.try_into().expect("4 bytes"),
        ))
    }

    fn u64(&mut self, what: &str) -> std::result::Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8, what)?.try_into().expect("8 bytes"),
        ))
    }

    fn f32s(&mut self, n: usize, what: &str) -> std::result::Result<Vec<f32>, String> {
        let b = self.take(n.checked_mul(4).ok_or("size overflow")?, what)?;
        Ok(b.chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect())
    }

    fn vec3s(&mut self, n: usize, what: &str) -> std::result::Result<Vec<Vec3>, String> {
        let v = self.f32s(n.checked_mul(3).ok_or("size overflow")?, what)?;
        Ok(v.chunks_exact(3).map(Vec3::from_slice).collect())
    }
}

/// Reads the checkpoint at `path`: a checkpoint file, or a manifest and
/// the pieces it names. Fails with [`Error::Checkpoint`] naming the file
/// when it is not a checkpoint, is truncated or corrupt (its checksum does
/// not match), or has another format version; for a manifest, also when a
/// piece is missing, is not the one it names, or disagrees with the others.
pub fn read(path: &Path) -> Result<Checkpoint> {
    if is_manifest(path) {
        return manifest::read(path);
    }
    read_file(path).map(|(c, _)| c)
}

/// Reads one checkpoint file, with its stored checksum.
fn read_file(path: &Path) -> Result<(Checkpoint, u32)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let c = decode(&bytes).map_err(|message| Error::Checkpoint {
        path: path.to_path_buf(),
        message,
    })?;
    Ok((c, stored_crc(&bytes)))
}

fn is_manifest(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "json")
}

/// Removes the checkpoint at `path`: a file, or a manifest and then its
/// pieces (so that no manifest is ever left naming a missing piece).
pub fn remove(path: &Path) -> Result<()> {
    let pieces = match is_manifest(path) {
        true => manifest::pieces(path),
        false => Vec::new(),
    };
    std::fs::remove_file(path).map_err(|e| Error::io(path, e))?;
    for piece in pieces.iter().filter(|p| p.exists()) {
        std::fs::remove_file(piece).map_err(|e| Error::io(piece, e))?;
    }
    Ok(())
}

/// Decodes a checkpoint's bytes (see the module's layout).
pub fn decode(bytes: &[u8]) -> std::result::Result<Checkpoint, String> {
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err("not a sparsph checkpoint (wrong magic bytes)".into());
    }
    if bytes.len() < MAGIC.len() + 8 {
        return Err("truncated: no room for the version and checksum".into());
    }
    let (body, crc) = bytes.split_at(bytes.len() - 4);
    let mut r = Reader {
        bytes: body,
        at: MAGIC.len(),
    };
    let version = r.u32("the version")?;
    if version != VERSION {
        return Err(format!(
            "format version {version}, but this build of sparsph reads version {VERSION}"
        ));
    }
    let stored = u32::from_le_bytes(crc.try_into().expect("4 bytes"));
    if crc32fast::hash(body) != stored {
        return Err("corrupt or truncated: the checksum does not match its contents".into());
    }
    let header_len = usize::try_from(r.u64("the header length")?).map_err(|_| "header too long")?;
    let header: Header = serde_json::from_slice(r.take(header_len, "the header")?)
        .map_err(|e| format!("unreadable header: {e}"))?;
    let n = usize::try_from(header.particles).map_err(|_| "too many particles")?;
    let positions = {
        let b = r.take(n.checked_mul(24).ok_or("size overflow")?, "the positions")?;
        b.chunks_exact(24)
            .map(|c| {
                let f =
                    |k: usize| f64::from_le_bytes(c[8 * k..8 * k + 8].try_into().expect("8 bytes"));
                DVec3::new(f(0), f(1), f(2))
            })
            .collect()
    };
    let velocity = r.vec3s(n, "the velocities")?;
    let half_velocity = r.vec3s(n, "the half-step velocities")?;
    let acceleration = r.vec3s(n, "the accelerations")?;
    let density = r.f32s(n, "the densities")?;
    let id: Vec<u32> = r
        .take(n.checked_mul(4).ok_or("size overflow")?, "the ids")?
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
        .collect();
    if r.at != body.len() {
        return Err(format!(
            "{} bytes after the particle arrays",
            body.len() - r.at
        ));
    }
    let particles = Particles {
        position: positions,
        velocity,
        half_velocity,
        acceleration,
        density,
        id,
    };
    let state = SimState {
        particles,
        clock: header.clock,
    };
    Ok(Checkpoint { header, state })
}

/// The checkpoints of scene `name` in `dir`, newest (highest frame) first.
pub fn list(dir: &Path, name: &str) -> Result<Vec<(u32, PathBuf)>> {
    scan(dir, Some(name))
}

/// The checkpoints of any scene in `dir` (by file name), newest first.
pub fn list_any(dir: &Path) -> Result<Vec<(u32, PathBuf)>> {
    scan(dir, None)
}

/// The checkpoints `SCENE_checkpoint_FFFF.bin` and manifests
/// `SCENE_checkpoint_FFFF.json` in `dir` (of scene `name` only, when
/// given), by frame, newest first; ties in file-name order. Pieces of a
/// distributed checkpoint are not checkpoints by themselves.
fn scan(dir: &Path, name: Option<&str>) -> Result<Vec<(u32, PathBuf)>> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let file = entry.file_name().to_string_lossy().into_owned();
        let frame = file
            .strip_suffix(".bin")
            .or_else(|| file.strip_suffix(".json"))
            .and_then(|stem| stem.rsplit_once("_checkpoint_"))
            .filter(|(scene, _)| name.is_none_or(|n| n == *scene))
            .and_then(|(_, digits)| digits.parse::<u32>().ok());
        if let Some(frame) = frame {
            found.push((frame, entry.path()));
        }
    }
    found.sort_by(|a, b| b.0.cmp(&a.0).then_with(|| a.1.cmp(&b.1)));
    Ok(found)
}

/// The pieces `SCENE_checkpoint_FFFF_rR.bin` of scene `name` in `dir`
/// whose frame no manifest among `kept` has: what a distributed run left
/// of checkpoints it did not finish or has since replaced.
pub fn orphan_pieces(dir: &Path, name: &str, kept: &[u32]) -> Result<Vec<PathBuf>> {
    let prefix = format!("{name}_checkpoint_");
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let file = entry.file_name().to_string_lossy().into_owned();
        let frame = file
            .strip_prefix(&prefix)
            .and_then(|rest| rest.strip_suffix(".bin"))
            .and_then(|rest| rest.split_once("_r"))
            .filter(|(_, rank)| rank.parse::<usize>().is_ok())
            .and_then(|(digits, _)| digits.parse::<u32>().ok());
        if frame.is_some_and(|f| !kept.contains(&f)) {
            found.push(entry.path());
        }
    }
    found.sort();
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Simulation;

    fn saved() -> (tempfile::TempDir, PathBuf, Scene, SimState) {
        let scene = Scene::built_in("drop", &["frames=2".into()]).unwrap();
        let mut sim = Simulation::new(&scene);
        for _ in 0..3 {
            sim.step();
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(file_name("drop", 1));
        let state = sim.state();
        write(&path, &scene, OutputOptions::default(), 10, 1, &state).unwrap();
        (dir, path, scene, state)
    }

    #[test]
    fn a_checkpoint_reads_back_as_written() {
        let (_dir, path, scene, state) = saved();
        let c = read(&path).unwrap();
        assert_eq!(c.state, state);
        assert_eq!(c.header.scene, scene);
        assert_eq!(c.header.frame, 1);
    }

    #[test]
    fn a_flipped_byte_or_a_cut_file_is_refused_naming_it() {
        let (_dir, path, _, _) = saved();
        let bytes = std::fs::read(&path).unwrap();
        let mut flipped = bytes.clone();
        let k = flipped.len() / 2;
        flipped[k] ^= 0x40;
        std::fs::write(&path, &flipped).unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(
            e.contains("checksum") && e.contains("drop_checkpoint_0001.bin"),
            "{e}"
        );
        std::fs::write(&path, &bytes[..bytes.len() / 3]).unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("checksum") || e.contains("truncated"), "{e}");
        std::fs::write(&path, b"SPHC").unwrap();
        assert!(read(&path).unwrap_err().to_string().contains("magic"));
    }

    #[test]
    fn every_damaged_copy_of_a_checkpoint_is_refused_without_a_panic() {
        use proptest::prelude::*;
        let (_dir, path, _, state) = saved();
        let bytes = std::fs::read(&path).unwrap();
        use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
        let mut runner = TestRunner::new_with_rng(
            Config {
                cases: 2000,
                failure_persistence: None,
                ..Default::default()
            },
            TestRng::deterministic_rng(RngAlgorithm::ChaCha),
        );
        let damage = (0..bytes.len(), any::<u8>(), 0..bytes.len(), any::<bool>());
        runner
            .run(&damage, |(at, byte, cut, truncate)| {
                let mut b = bytes.clone();
                if truncate {
                    b.truncate(cut);
                } else {
                    b[at] ^= byte.max(1);
                }
                prop_assert!(decode(&b).is_err());
                Ok(())
            })
            .unwrap();
        assert_eq!(decode(&bytes).unwrap().state, state);
    }

    #[test]
    fn another_format_version_is_refused() {
        let (_dir, path, _, _) = saved();
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[8..12].copy_from_slice(&(VERSION + 1).to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("version 2"), "{e}");
    }
}
