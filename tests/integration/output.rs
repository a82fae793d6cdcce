//! Consumes short runs written to temporary folders and produces checks that
//! the `.pvd` and `.vtu` files read back (through vtkio) with the simulated
//! state, and that output is byte-identical on any number of threads.

use std::path::Path;

use sparsph::io::series::Series;
use sparsph::io::vtk::read_vtu;
use sparsph::run::{RunSettings, frame_file_name, run};
use sparsph::{Scene, Simulation};

fn short_dam_break() -> Scene {
    Scene::built_in(
        "dam_break",
        &["frames=4".into(), "steps_per_frame=20".into()],
    )
    .unwrap()
}

fn run_with_threads(scene: &Scene, out: &Path, threads: usize) {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| run(scene, out, &RunSettings::default(), |_, _| {}))
        .unwrap();
}

#[test]
fn pvd_lists_every_frame_with_its_time_and_each_frame_reads_back() {
    let scene = short_dam_break();
    let dir = tempfile::tempdir().unwrap();
    let mut last = None;
    let summary = run(
        &scene,
        dir.path(),
        &RunSettings::default(),
        |frame, sim: &Simulation| {
            if frame == scene.frames - 1 {
                last = Some((sim.particles().clone(), sim.pressures()));
            }
        },
    )
    .unwrap();
    assert_eq!(summary.frames, 4);
    assert_eq!(summary.steps, scene.frame_step(3).unwrap());

    let series = Series::read(&dir.path().join("dam_break.pvd")).unwrap();
    let entries = series.entries();
    assert_eq!(entries.len(), 4);
    for (k, (time, file)) in entries.iter().enumerate() {
        assert_eq!(file, &frame_file_name("dam_break", k as u32));
        let expected_time = scene.frame_step(k as u32).unwrap() as f64 * 1e-4;
        assert!((time - expected_time).abs() < 1e-12, "frame {k}: {time}");
        let frame = read_vtu(&dir.path().join(file)).unwrap();
        assert_eq!(frame.positions.len(), 3380);
        assert_eq!(frame.time, *time);
        let mut ids = frame.ids.clone();
        ids.sort_unstable();
        assert!(ids.iter().copied().eq(0..3380), "every id once");
        assert!(frame.densities.iter().all(|&d| d > 500.0 && d < 2000.0));
    }
    let (last, pressures) = last.unwrap();
    let frame = read_vtu(&dir.path().join(frame_file_name("dam_break", 3))).unwrap();
    assert_eq!(frame.positions, last.position, "positions bit-exact");
    assert_eq!(frame.velocities, last.velocity);
    assert_eq!(frame.densities, last.density);
    assert_eq!(frame.pressures, pressures, "the model's pressure, Pa");
    assert_eq!(frame.ids, last.id);
}

#[test]
fn frames_are_byte_identical_on_one_and_two_threads() {
    // Searching every step, and keeping the lists with a skin.
    for skin in ["skin=0", "skin=0.3"] {
        let scene = Scene::built_in(
            "drop",
            &["frames=3".into(), "steps_per_frame=150".into(), skin.into()],
        )
        .unwrap();
        let one = tempfile::tempdir().unwrap();
        let two = tempfile::tempdir().unwrap();
        run_with_threads(&scene, one.path(), 1);
        run_with_threads(&scene, two.path(), 2);
        for k in 0..3 {
            let name = frame_file_name("drop", k);
            let a = std::fs::read(one.path().join(&name)).unwrap();
            let b = std::fs::read(two.path().join(&name)).unwrap();
            assert!(a == b, "{skin}: {name} differs between 1 and 2 threads");
        }
    }
}
