//! Consumes the benchmark entry points and the built binary and produces
//! the checks that `sparsph bench neighbors` counts the published pairs on
//! the exact lattice and reports its figures as JSON.

use std::process::Command;

use sparsph::bench::{PointSet, bench_neighbors, points};
use sparsph::hash::KeyWidth;

/// The directed pairs with `r < 2` on the exact 100^3 unit lattice, as
/// published with the TreeNSearch comparison (25 463 592), found by the
/// benchmark's own search.
#[test]
fn neighbour_bench_counts_the_published_pairs_on_the_100_cubed_lattice() {
    let lattice = points(PointSet::Lattice, 1_000_000, 1);
    assert_eq!(lattice.len(), 1_000_000);
    let report = bench_neighbors(PointSet::Lattice, lattice, 2.0, 1, 1, KeyWidth::Narrow);
    assert_eq!(report.pairs, 25_463_592);
    // After the displacement the count is near, not equal: about half of
    // the 5 880 000 pairs at exactly r = 2 move inside.
    assert_ne!(report.pairs_displaced, report.pairs);
    assert!((report.pairs_displaced as f64 / report.pairs as f64 - 1.0).abs() < 0.2);
}

#[test]
fn droplets_are_64_balls_of_equal_size() {
    let p = points(PointSet::Droplets, 64 * 1000, 7);
    assert_eq!(p.len(), 64_000);
    let report = bench_neighbors(PointSet::Droplets, p, 2.0, 1, 7, KeyWidth::Narrow);
    // A ball of 1000 unit-lattice points: interior points have 32
    // neighbours within r < 2, surface points fewer.
    let per_point = report.pairs as f64 / report.points as f64;
    assert!(per_point > 20.0 && per_point < 32.0, "{per_point}");
}

#[test]
fn bench_neighbors_prints_a_json_summary_last() {
    let out = Command::new(env!("CARGO_BIN_EXE_sparsph"))
        .args([
            "bench",
            "neighbors",
            "--points",
            "droplets",
            "--n",
            "6400",
            "--steps",
            "5",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    let last = stdout.lines().last().unwrap();
    let json: serde_json::Value = serde_json::from_str(last).unwrap();
    for key in [
        "points",
        "radius",
        "threads",
        "build_s",
        "step_s",
        "pairs",
        "bytes_per_point",
        "structure_bytes_per_point",
    ] {
        assert!(json.get(key).is_some(), "{key} missing in {last}");
    }
    assert_eq!(json["points"], 6400);
    assert_eq!(json["steps"], 5);
}

/// `bench step --resume DIR` times the state of a run's newest checkpoint
/// (a flow under way), not the scene's initial state, and says so.
#[test]
fn bench_step_from_a_checkpoint_times_the_state_the_run_reached() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let sparsph = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_sparsph"))
            .args(args)
            .output()
            .unwrap()
    };
    let run = sparsph(&["run", "--frames", "3", "--out", out.to_str().unwrap()]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let bench = sparsph(&[
        "bench",
        "step",
        "--resume",
        out.to_str().unwrap(),
        "--warmup",
        "0",
        "--steps",
        "3",
    ]);
    assert!(
        bench.status.success(),
        "{}",
        String::from_utf8_lossy(&bench.stderr)
    );
    let stdout = String::from_utf8(bench.stdout).unwrap();
    let json: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    // The last frame of 3 (100 steps each, dt = 1e-4 s) has a checkpoint.
    let t = json["start_time"].as_f64().unwrap();
    assert!((t - 0.0201).abs() < 1e-9, "started at t = {t} s");
    assert_eq!(json["particles"], 3380);
    let both = sparsph(&["bench", "step", "drop", "--resume", out.to_str().unwrap()]);
    assert_eq!(
        both.status.code(),
        Some(2),
        "a scene and a checkpoint at once"
    );
}
