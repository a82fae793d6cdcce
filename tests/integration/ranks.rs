//! Consumes the built-in dam break, the shipped rain and a `wcsph` scene,
//! run once in one process and once over 2, 3 and 4 ranks (threads of
//! this process, `distributed::comm::Threads`), and produces checks that
//! every frame of the distributed run holds the same particles, bit for
//! bit, as the run of one process: positions, velocities and densities by
//! id.

use std::path::Path;

use sparsph::Scene;
use sparsph::distributed::Curve;
use sparsph::distributed::comm::{Comm, Threads};
use sparsph::distributed::run::{RankedSummary, resume_ranked, run_ranked};
use sparsph::io::vtk::read_frame;
use sparsph::run::{RunSettings, frame_file_name, parallel_frame_file_name, run};

#[path = "../common/frames.rs"]
mod frames;
use frames::by_id;

/// Runs `scene` over `ranks` in-process ranks into `out`.
fn run_on_threads(scene: &Scene, out: &Path, ranks: usize, curve: Curve) -> Vec<RankedSummary> {
    let (scene, out) = (scene.clone(), out.to_path_buf());
    on_threads(ranks, move |comm| {
        let settings = RunSettings {
            checkpoint_every: 0,
            ..RunSettings::default()
        };
        let r = comm.rank();
        run_ranked(&scene, &out, comm, &settings, curve).unwrap_or_else(|e| panic!("rank {r}: {e}"))
    })
}

/// Runs `scene` in one process and over each of `ranks`, and checks that
/// every frame matches bit for bit; returns what each run's ranks sent,
/// summed (bytes of migrations, of halo copies, of refreshes).
fn check_equal_to_one_process(scene: &Scene, ranks: &[usize], curve: Curve) -> Vec<[u64; 3]> {
    let started = std::time::Instant::now();
    let mut sent = Vec::new();
    let dir = tempfile::tempdir().unwrap();
    let single = dir.path().join("single");
    let settings = RunSettings {
        checkpoint_every: 0,
        ..RunSettings::default()
    };
    run(scene, &single, &settings, |_, _| {}).unwrap();
    for &n in ranks {
        let out = dir.path().join(format!("ranks{n}"));
        let summaries = run_on_threads(scene, &out, n, curve);
        let owned: u64 = summaries.iter().map(|s| s.run.owned).sum();
        assert_eq!(owned, summaries[0].run.particles);
        let t = summaries.iter().map(|s| s.traffic);
        sent.push(t.fold([0; 3], |[m, c, r], t| {
            [m + t.migrated, c + t.copied, r + t.refreshed]
        }));
        for frame in 0..scene.frames {
            let one = read_frame(&single.join(frame_file_name(&scene.name, frame))).unwrap();
            let many = read_frame(&out.join(parallel_frame_file_name(&scene.name, frame))).unwrap();
            assert_eq!(
                one.time.to_bits(),
                many.time.to_bits(),
                "{n} ranks, frame {frame}"
            );
            let (a, b) = (by_id(&one), by_id(&many));
            assert_eq!(
                a.len(),
                b.len(),
                "{n} ranks, frame {frame}: particle counts"
            );
            if let Some(k) = (0..a.len()).find(|&k| a[k] != b[k]) {
                panic!(
                    "{} on {n} ranks ({curve:?}), frame {frame}: particle {} differs: {:?} vs {:?}",
                    scene.name, a[k].0, a[k], b[k]
                );
            }
        }
    }
    eprintln!(
        "{}: {:?} on {ranks:?} ranks, bytes sent {sent:?}",
        scene.name,
        started.elapsed()
    );
    sent
}

#[test]
fn the_dam_break_on_2_3_and_4_ranks_is_bit_identical_to_one_process() {
    let scene = Scene::built_in("dam_break", &["frames=4".into()]).unwrap();
    check_equal_to_one_process(&scene, &[2, 3, 4], Curve::Hilbert);
}

#[test]
fn a_morton_partition_gives_the_same_frames_as_one_process() {
    let scene =
        Scene::built_in("dam_break", &["frames=3".into(), "cell_size=\"h\"".into()]).unwrap();
    check_equal_to_one_process(&scene, &[3], Curve::Morton);
}

/// A shipped scene, shortened to `frames` frames.
fn shipped(name: &str, sets: &[&str]) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenes/{name}.toml"));
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scene::from_file(&path, &sets).unwrap()
}

#[test]
fn wcsph_on_2_and_4_ranks_is_bit_identical_to_one_process() {
    let scene = shipped("martin_moyce", &["model=\"wcsph\"", "frames=4"]);
    check_equal_to_one_process(&scene, &[2, 4], Curve::Hilbert);
}

#[test]
fn rain_on_2_and_4_ranks_is_bit_identical_to_one_process() {
    let sent = check_equal_to_one_process(
        &shipped("rain", &["frames=3", "frame_interval=0.004"]),
        &[2, 4],
        Curve::Hilbert,
    );
    // The drops are far apart: the ranks own whole drops and trade nothing.
    assert_eq!(sent, [[0, 0, 0], [0, 0, 0]]);
}

#[test]
fn drops_with_surface_tension_on_3_ranks_are_bit_identical_to_one_process() {
    let scene = shipped("drizzle", &["frames=3", "frame_interval=0.0004"]);
    check_equal_to_one_process(&scene, &[3], Curve::Hilbert);
}

#[test]
fn a_jet_from_an_emitter_into_a_funnel_with_a_sink_on_2_ranks_is_bit_identical() {
    check_equal_to_one_process(&shipped("funnel", &["frames=4"]), &[2], Curve::Hilbert);
    check_equal_to_one_process(&shipped("jet", &["frames=4"]), &[3], Curve::Morton);
}

#[test]
fn solids_on_2_ranks_are_bit_identical_to_one_process() {
    let scene = shipped(
        "spheric_test2",
        &["frames=3", "frame_interval=0.02", "spacing=0.0614"],
    );
    check_equal_to_one_process(&scene, &[2], Curve::Hilbert);
}

#[test]
fn the_continuity_density_with_solids_on_2_ranks_is_bit_identical_to_one_process() {
    let scene = shipped(
        "spheric_test2",
        &[
            "frames=3",
            "frame_interval=0.02",
            "spacing=0.0614",
            "density=\"continuity\"",
        ],
    );
    check_equal_to_one_process(&scene, &[2], Curve::Hilbert);
}

/// Runs `run(comm)` on each of `ranks` in-process ranks.
fn on_threads<T: Send + 'static>(
    ranks: usize,
    run: impl Fn(Threads) -> T + Send + Sync + Clone + 'static,
) -> Vec<T> {
    let handles: Vec<_> = Threads::group(ranks)
        .into_iter()
        .map(|comm| {
            let run = run.clone();
            std::thread::spawn(move || run(comm))
        })
        .collect();
    handles.into_iter().map(|h| h.join().unwrap()).collect()
}

#[test]
fn a_distributed_run_resumes_on_2_3_or_1_ranks_with_the_same_frames() {
    let dir = tempfile::tempdir().unwrap();
    let long = Scene::built_in("dam_break", &["frames=6".into()]).unwrap();
    let single = dir.path().join("single");
    let plain = RunSettings {
        checkpoint_every: 0,
        ..RunSettings::default()
    };
    run(&long, &single, &plain, |_, _| {}).unwrap();
    let short = Scene::built_in("dam_break", &["frames=3".into()]).unwrap();
    let settings = RunSettings {
        checkpoint_every: 1,
        ..RunSettings::default()
    };
    for (k, resumed_on) in [3usize, 2, 1].into_iter().enumerate() {
        let out = dir.path().join(format!("resumed{k}"));
        let (scene, o) = (short.clone(), out.clone());
        on_threads(2, move |comm| {
            run_ranked(&scene, &o, comm, &settings, Curve::Hilbert).unwrap()
        });
        assert_eq!(
            checkpoint_files(&out),
            [1, 2]
                .map(|f| {
                    let name = format!("dam_break_checkpoint_000{f}");
                    [
                        format!("{name}.json"),
                        format!("{name}_r0.bin"),
                        format!("{name}_r1.bin"),
                    ]
                })
                .concat(),
            "the two newest checkpoints, a piece per rank and a manifest each"
        );
        // Extended from its last checkpoint (frame 2) to 6 frames.
        match resumed_on {
            1 => {
                sparsph::run::resume(&out, None, Some(6), |_, _| {}).unwrap();
            }
            n => {
                let o = out.clone();
                on_threads(n, move |comm| {
                    resume_ranked(&o, None, Some(6), comm, Curve::Hilbert).unwrap()
                });
            }
        }
        for frame in 0..6 {
            let one = read_frame(&single.join(frame_file_name("dam_break", frame))).unwrap();
            let name = match (frame, resumed_on) {
                (3.., 1) => frame_file_name("dam_break", frame),
                _ => parallel_frame_file_name("dam_break", frame),
            };
            let resumed = read_frame(&out.join(name)).unwrap();
            assert_eq!(
                by_id(&one),
                by_id(&resumed),
                "resumed on {resumed_on}, frame {frame}"
            );
        }
        let series = sparsph::io::series::Series::read(&out.join("dam_break.pvd")).unwrap();
        assert_eq!(series.entries().len(), 6, "resumed on {resumed_on}");
    }
}

/// The names of the checkpoint files in `out` (manifests and pieces), sorted.
fn checkpoint_files(out: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("_checkpoint_"))
        .collect();
    names.sort();
    names
}

#[test]
fn a_jet_that_starts_on_one_rank_spreads_over_all_by_bounded_rebalances() {
    let dir = tempfile::tempdir().unwrap();
    let scene = shipped("jet", &["frames=6"]);
    let summaries = run_on_threads(&scene, dir.path(), 3, Curve::Hilbert);
    let owned: Vec<u64> = summaries.iter().map(|s| s.run.owned).collect();
    let rebalances = summaries[0].traffic.rebalances;
    // Each rebalance moves a boundary by at most a quarter of the mean cost,
    // so spreading takes several; at the end no rank holds much more than
    // its share.
    assert!(rebalances >= 3, "{rebalances} rebalances");
    let mean = owned.iter().sum::<u64>() as f64 / 3.0;
    let most = *owned.iter().max().unwrap() as f64;
    assert!(
        most <= 1.25 * mean,
        "owned {owned:?} after {rebalances} rebalances"
    );
}
