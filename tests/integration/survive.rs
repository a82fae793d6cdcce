//! Consumes the built binary, killed and resumed, and the run API and
//! produces the checks that runs survive: resume after SIGKILL is exact,
//! random kills leave only complete files, bad checkpoints are refused,
//! foreign files and I/O errors are met with clear errors, and pathological
//! crowding keeps the hash correct.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use glam::DVec3;
use sparsph::hash::table::TableConfig;
use sparsph::hash::{CellGeometry, CellHash, CellSize};
use sparsph::io::checkpoint;
use sparsph::io::series::Series;
use sparsph::io::vtk::read_vtu;
use sparsph::random::SplitMix64;
use sparsph::run::{RunSettings, frame_file_name, resume, run};
use sparsph::{Particles, Scene};

const FRAMES: &str = "80";
const STEPS: &str = "50";

fn sparsph(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sparsph"))
        .args(args)
        .output()
        .unwrap()
}

fn start(out: &Path, resume: bool) -> std::process::Child {
    let out = out.to_str().unwrap();
    let args: Vec<&str> = if resume {
        vec!["run", "--resume", out, "--threads", "2"]
    } else {
        vec![
            "run",
            "--frames",
            FRAMES,
            "--steps-per-frame",
            STEPS,
            "--checkpoint-every",
            "2",
            "--threads",
            "2",
            "--out",
            out,
        ]
    };
    Command::new(env!("CARGO_BIN_EXE_sparsph"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Every file in `dir` except the temporaries of an interrupted write is
/// complete: frames and checkpoints read back, and the `.pvd` lists only
/// frames that exist, each once.
fn assert_folder_is_whole(dir: &Path) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name.starts_with('.') && name.ends_with(".tmp") {
            continue;
        }
        if name.ends_with(".vtu") {
            read_vtu(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        } else if name.ends_with(".bin") {
            checkpoint::read(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        } else if name.ends_with(".pvd") {
            let series = Series::read(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
            let mut files: Vec<&String> = series.entries().iter().map(|(_, f)| f).collect();
            for f in &files {
                assert!(
                    dir.join(f).exists(),
                    "{name} lists {f}, which does not exist"
                );
            }
            let n = files.len();
            files.dedup();
            assert_eq!(files.len(), n, "{name} lists a frame twice");
        }
    }
}

fn assert_same_frames(reference: &Path, resumed: &Path) {
    let frames: u32 = FRAMES.parse().unwrap();
    for f in 0..frames {
        let name = frame_file_name("dam_break", f);
        let a = std::fs::read(reference.join(&name)).unwrap();
        let b = std::fs::read(resumed.join(&name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(a == b, "{name} differs from the uninterrupted run");
    }
    let series = Series::read(&resumed.join("dam_break.pvd")).unwrap();
    let listed: Vec<String> = series.entries().iter().map(|(_, f)| f.clone()).collect();
    let expected: Vec<String> = (0..frames)
        .map(|f| frame_file_name("dam_break", f))
        .collect();
    assert_eq!(listed, expected, "the .pvd lists every frame exactly once");
    assert_eq!(
        std::fs::read(reference.join("dam_break.pvd")).unwrap(),
        std::fs::read(resumed.join("dam_break.pvd")).unwrap()
    );
}

/// The run is killed with SIGKILL at 20 seeded random moments (mostly in
/// the middle of writing a frame or a checkpoint: output is most of a
/// frame's time here), resumed after each kill, and finally completed.
/// After every kill the folder holds only complete files; at the end every
/// frame is byte-identical to an uninterrupted run's.
#[test]
fn runs_killed_at_random_moments_resume_to_byte_identical_frames() {
    let reference = tempfile::tempdir().unwrap();
    let out = sparsph(&[
        "run",
        "--frames",
        FRAMES,
        "--steps-per-frame",
        STEPS,
        "--threads",
        "2",
        "--out",
        reference.path().to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let dir = tempfile::tempdir().unwrap();
    let mut rng = SplitMix64::new(0x9e37_79b9_7f4a_7c15);
    let mut kills = 0;
    let mut started = false;
    let mut attempts = 0;
    while kills < 20 && attempts < 60 {
        attempts += 1;
        let delay = Duration::from_millis(15 + rng.below(75));
        let resumable = started
            && !checkpoint::list(dir.path(), "dam_break")
                .unwrap()
                .is_empty();
        let mut child = start(dir.path(), resumable);
        started = true;
        std::thread::sleep(delay);
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap();
            kills += 1;
        }
        child.wait().unwrap();
        assert_folder_is_whole(dir.path());
    }
    assert!(
        kills >= 20,
        "only {kills} of {attempts} runs were still going when killed"
    );
    eprintln!("survive: {kills} kills in {attempts} attempts");
    let out = sparsph(&["run", "--resume", dir.path().to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_folder_is_whole(dir.path());
    assert_same_frames(reference.path(), dir.path());
}

fn short_scene() -> Scene {
    Scene::built_in(
        "dam_break",
        &["frames=7".into(), "steps_per_frame=10".into()],
    )
    .unwrap()
}

fn settings(every: u32) -> RunSettings {
    RunSettings {
        checkpoint_every: every,
        ..RunSettings::default()
    }
}

#[test]
fn a_corrupt_newest_checkpoint_is_passed_over_for_an_older_one() {
    let scene = short_scene();
    let dir = tempfile::tempdir().unwrap();
    run(&scene, dir.path(), &settings(2), |_, _| {}).unwrap();
    let kept = checkpoint::list(dir.path(), "dam_break").unwrap();
    assert_eq!(
        kept.iter().map(|k| k.0).collect::<Vec<_>>(),
        vec![6, 4],
        "the two newest"
    );
    let newest = &kept[0].1;
    let bytes = std::fs::read(newest).unwrap();
    std::fs::write(newest, &bytes[..bytes.len() - 100]).unwrap();
    let summary = resume(dir.path(), None, None, |_, _| {}).unwrap();
    assert_eq!(summary.skipped_checkpoints.len(), 1);
    assert!(summary.skipped_checkpoints[0].contains("dam_break_checkpoint_0006.bin"));
    assert_eq!(summary.frames, 7);
    // With every checkpoint broken, the error names the newest.
    for (_, path) in checkpoint::list(dir.path(), "dam_break").unwrap() {
        std::fs::write(&path, b"SPHCKPT\0garbage").unwrap();
    }
    let e = resume(dir.path(), None, None, |_, _| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("dam_break_checkpoint_0006.bin"), "{e}");
}

/// With a neighbour-list skin the lists live across steps, but every
/// frame searches afresh (and so does a restore), so a run resumed from a
/// checkpoint writes the frames of the uninterrupted run byte for byte.
#[test]
fn a_run_with_a_neighbour_list_skin_resumes_to_byte_identical_frames() {
    // A skin that saves searches, and one too thin for the flow, which is
    // dropped within each frame (`a_skin_that_saves_no_search_is_dropped`).
    for skin in ["skin=0.3", "skin=0.001"] {
        resumes_to_byte_identical_frames(skin);
    }
}

fn resumes_to_byte_identical_frames(skin: &str) {
    let scene = Scene::built_in(
        "dam_break",
        &["frames=7".into(), "steps_per_frame=25".into(), skin.into()],
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    run(&scene, dir.path(), &settings(2), |_, _| {}).unwrap();
    let frame = |f: u32| std::fs::read(dir.path().join(frame_file_name("dam_break", f)));
    let written: Vec<Vec<u8>> = (0..7).map(|f| frame(f).unwrap()).collect();
    // Lose the newest checkpoint (frame 6) and the frames after frame 4.
    let kept = checkpoint::list(dir.path(), "dam_break").unwrap();
    assert_eq!(kept[0].0, 6);
    std::fs::remove_file(&kept[0].1).unwrap();
    for f in 5..7 {
        std::fs::remove_file(dir.path().join(frame_file_name("dam_break", f))).unwrap();
    }
    let summary = resume(dir.path(), None, None, |_, _| {}).unwrap();
    assert_eq!(summary.frames, 7);
    for f in 5..7 {
        assert!(
            frame(f).unwrap() == written[f as usize],
            "{skin}: frame {f} differs from the uninterrupted run"
        );
    }
}

#[test]
fn a_checkpoint_of_another_scene_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    run(&short_scene(), dir.path(), &settings(3), |_, _| {}).unwrap();
    let other = Scene::built_in("dam_break", &["frames=7".into(), "h=0.04".into()]).unwrap();
    let e = resume(dir.path(), Some(&other), None, |_, _| {})
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("dam_break_checkpoint_0006.bin") && e.contains("belongs to scene"),
        "{e}"
    );
}

#[test]
fn an_output_folder_with_foreign_files_needs_force() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("thesis.tex"), "mine").unwrap();
    let out = sparsph(&[
        "run",
        "--frames",
        "2",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("thesis.tex") && err.contains("--force"),
        "{err}"
    );
    assert!(
        !dir.path().join("dam_break_0000.vtu").exists(),
        "nothing written"
    );
    let out = sparsph(&[
        "run",
        "--frames",
        "2",
        "--force",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(dir.path().join("thesis.tex")).unwrap(),
        "mine"
    );
    // Its own files from an earlier run are not foreign.
    let out = sparsph(&[
        "run",
        "--frames",
        "2",
        "--out",
        dir.path().to_str().unwrap(),
        "--force",
    ]);
    assert!(out.status.success());
}

/// A write that fails mid-run (here frame 3's name is taken by a folder,
/// so the rename onto it fails) stops the run with exit code 2 and an
/// error naming the file; frames 0-2 stay complete and listed.
#[test]
fn an_io_error_mid_run_exits_2_and_keeps_the_frames_before() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join(frame_file_name("dam_break", 3))).unwrap();
    std::fs::write(
        dir.path().join(frame_file_name("dam_break", 3)).join("x"),
        "block",
    )
    .unwrap();
    let out = sparsph(&[
        "run",
        "--frames",
        "6",
        "--steps-per-frame",
        "5",
        "--force",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("dam_break_0003.vtu"), "{err}");
    let series = Series::read(&dir.path().join("dam_break.pvd")).unwrap();
    assert_eq!(series.entries().len(), 3);
    for f in 0..3 {
        read_vtu(&dir.path().join(frame_file_name("dam_break", f))).unwrap();
    }
}

#[test]
fn resume_without_a_checkpoint_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let out = sparsph(&["run", "--resume", dir.path().to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no checkpoint"));
    let out = sparsph(&[
        "run",
        "--resume",
        dir.path().to_str().unwrap(),
        "--frames",
        "3",
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("no checkpoint"));
    let out = sparsph(&[
        "run",
        "--resume",
        dir.path().to_str().unwrap(),
        "--set",
        "h=0.03",
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("drop --set"));
}

fn hash_of(positions: Vec<DVec3>, h: f64) -> (CellHash<u64>, Particles) {
    let geometry = CellGeometry::new(DVec3::ZERO, h, CellSize::H);
    let mut hash = CellHash::new(geometry, TableConfig::default());
    let mut particles = Particles::at_rest(positions);
    hash.sort(&mut particles);
    hash.build();
    (hash, particles)
}

/// 10^5 particles in one cell and 10^5 along a line: the sort and the
/// table stay correct (every particle in its cell's range, every cell
/// found) and finish promptly.
#[test]
fn the_hash_stays_correct_with_1e5_particles_in_one_cell_or_on_a_line() {
    let n = 100_000;
    let crowd: Vec<DVec3> = (0..n)
        .map(|i| DVec3::splat(0.01 + 1e-8 * i as f64))
        .collect();
    let (hash, particles) = hash_of(crowd, 0.05);
    assert_eq!(hash.cells().len(), 1);
    assert_eq!(hash.table().find(hash.cells()[0]), Some(0..n as u32));
    let mut ids = particles.id.clone();
    ids.sort_unstable();
    assert!(ids.iter().copied().eq(0..n as u32));

    let line: Vec<DVec3> = (0..n)
        .map(|i| DVec3::new(0.05 * i as f64 - 2500.0, 0.0, 0.0))
        .collect();
    let (hash, particles) = hash_of(line, 0.04);
    assert_eq!(hash.cells().len(), n);
    for (c, w) in hash.cells().iter().zip(hash.starts().windows(2)) {
        assert_eq!(hash.table().find(*c), Some(w[0]..w[1]));
        for i in w[0]..w[1] {
            assert_eq!(
                hash.geometry.key_of::<u64>(particles.position[i as usize]),
                *c
            );
        }
    }
}

#[test]
fn a_scene_too_large_for_memory_is_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let out = sparsph(&[
        "run",
        "--set",
        "h=0.0008",
        "--frames",
        "1",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("GiB") && err.contains("available"), "{err}");
    assert!(!dir.path().join("dam_break_0000.vtu").exists());
}

/// A time step far too large for the speed of sound blows the `wcsph`
/// dam break up within a few steps: the run stops at once with the step,
/// the particle and the value, suggests `dt = "auto"`, and keeps frame 0
/// and its checkpoint complete.
#[test]
fn a_blow_up_stops_the_run_naming_step_particle_and_value_and_keeps_the_last_good_frame() {
    let dir = tempfile::tempdir().unwrap();
    let out = sparsph(&[
        "run",
        "--set",
        "model=wcsph",
        "--set",
        "lattice=staggered",
        "--set",
        "dt=0.003",
        "--frames",
        "30",
        "--steps-per-frame",
        "10",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("blew up at step") && err.contains("particle"),
        "{err}"
    );
    assert!(err.contains("dt = \"auto\""), "{err}");
    let series = Series::read(&dir.path().join("dam_break.pvd")).unwrap();
    assert_eq!(series.entries().len(), 1);
    read_vtu(&dir.path().join(frame_file_name("dam_break", 0))).unwrap();
    checkpoint::read(&dir.path().join(checkpoint::file_name("dam_break", 0))).unwrap();
}
