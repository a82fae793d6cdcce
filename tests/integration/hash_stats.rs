//! Consumes short runs and the shipped scenes and produces the checks of
//! the hash profile: the per-frame CSV and field data of `--hash-stats`,
//! counts that agree with the table, counting that changes no result, and
//! the default table's probe lengths on every shipped scene.

use std::path::Path;

use sparsph::hash::stats::Stats;
use sparsph::io::vtk::read_vtu;
use sparsph::run::{RunOptions, RunSettings, frame_file_name, hash_stats_file_name, run};
use sparsph::{Scene, Simulation};

#[test]
fn hash_stats_run_writes_one_csv_row_per_frame_and_the_figures_into_each_frame() {
    let scene = Scene::built_in(
        "dam_break",
        &["frames=3".into(), "steps_per_frame=10".into()],
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let settings = RunSettings {
        options: RunOptions {
            hash_stats: true,
            ..RunOptions::default()
        },
        ..RunSettings::default()
    };
    run(&scene, dir.path(), &settings, |_, _| {}).unwrap();
    let csv = std::fs::read_to_string(dir.path().join(hash_stats_file_name("dam_break"))).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 3, "{csv}");
    assert!(lines[0].starts_with("frame,time,cells,capacity,load,hit_probe_mean"));
    let columns = lines[0].split(',').count();
    for (k, line) in lines[1..].iter().enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), columns);
        assert_eq!(fields[0], k.to_string());
        let load: f64 = fields[4].parse().unwrap();
        assert!(load > 0.0 && load <= 0.4, "{line}");
    }
    let frame = read_vtu(&dir.path().join(frame_file_name("dam_break", 2))).unwrap();
    let names: Vec<&str> = frame.field_data.iter().map(|(n, _)| n.as_str()).collect();
    for name in [
        "hash_load",
        "hash_miss_probes_mean",
        "hash_collision_rate",
        "hash_longest_cluster",
    ] {
        assert!(names.contains(&name), "{name} missing from {names:?}");
    }
    let load = frame
        .field_data
        .iter()
        .find(|(n, _)| n == "hash_load")
        .unwrap()
        .1;
    assert!(load > 0.0 && load <= 0.4);
}

#[test]
fn counted_lookups_agree_with_the_table_and_the_cells() {
    let scene = Scene::built_in("dam_break", &[]).unwrap();
    let mut sim = Simulation::new(&scene);
    sim.count_lookups(true);
    let stats: Stats = sim.hash_stats();
    let lookups = stats.lookups.clone().expect("counted");
    let cells = sim.hash().cells().len();
    // Every cell is looked up by itself at least once (27 lookups per cell
    // a task meets; a cell split between two tasks is met twice).
    let total = lookups.hits.total() + lookups.misses.total();
    assert!(
        total >= 27 * cells as u64 && total < 27 * (cells as u64 + 3380 / 512 + 1),
        "{total}"
    );
    assert!(lookups.hits.total() >= cells as u64);
    // Probe lengths are at least 1 and the table's figures are its own.
    assert!(lookups.hits.mean() >= 1.0 && lookups.misses.mean() >= 1.0);
    assert_eq!(stats.cells, cells);
    assert_eq!(stats.capacity, sim.hash().table().capacity());
    assert_eq!(stats.inserts.total(), cells as u64);
    let particles: u64 = stats
        .particles_per_cell
        .iter()
        .enumerate()
        .map(|(k, &c)| (k as u64 + 1) * c)
        .sum();
    assert_eq!(particles, 3380);
}

#[test]
fn counting_lookups_changes_no_result() {
    let scene = Scene::built_in("drop", &[]).unwrap();
    let mut plain = Simulation::new(&scene);
    let mut counted = Simulation::new(&scene);
    counted.count_lookups(true);
    for _ in 0..40 {
        plain.step();
        counted.step();
    }
    assert_eq!(plain.particles().position, counted.particles().position);
    assert_eq!(plain.particles().velocity, counted.particles().velocity);
}

/// The default table (Fibonacci hash, linear probing, maximum load 0.4)
/// keeps the mean probes per miss under 2 on every shipped scene.
#[test]
fn default_hash_keeps_misses_under_two_probes_on_every_shipped_scene() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let scene = Scene::from_file(&path, &[]).unwrap();
        let mut sim = Simulation::new(&scene);
        sim.count_lookups(true);
        let lookups = sim.hash_stats().lookups.unwrap();
        assert!(
            lookups.misses.mean() < 2.0,
            "{}: {:.3} probes per miss",
            path.display(),
            lookups.misses.mean()
        );
        checked += 1;
    }
    assert!(checked >= 6);
}
