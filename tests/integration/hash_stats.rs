//! Consumes short runs and the shipped scenes and produces the checks of
//! the hash profile: every frame's row of the `--hash-stats` CSV and its
//! field data, counts that agree with the table, counting that changes no
//! result, the same counts with 128-bit keys, and the default table's
//! probe lengths on every shipped scene and every frame of the drop.

use std::path::Path;

use sparsph::hash::stats::Stats;
use sparsph::io::OutputOptions;
use sparsph::io::vtk::read_vtu;
use sparsph::run::{RunSettings, advance_to_frame, frame_file_name, hash_stats_file_name, run};
use sparsph::{Scene, Simulation};

/// The frame-data names of the headline figures and the CSV columns they
/// repeat.
const FIELDS: [(&str, &str); 7] = [
    ("hash_cells", "cells"),
    ("hash_load", "load"),
    ("hash_hit_probes_mean", "hit_probe_mean"),
    ("hash_miss_probes_mean", "miss_probe_mean"),
    ("hash_collision_rate", "lookup_collision_rate"),
    ("hash_longest_cluster", "longest_cluster"),
    ("hash_empty_stencil_share", "empty_stencil_share"),
];

/// `--hash-stats` writes one CSV row per frame, and every row is that
/// frame's: the table and the counted lookups of the search at the frame's
/// positions, as a simulation advanced to the frame on its own reports
/// them, with the table's invariants (capacity a power of two, load
/// `cells / capacity` at most 0.4, every probe at least one slot); and each
/// frame's field data repeat its row's headline figures. The dam break
/// collapses over the four frames, so the rows differ.
#[test]
fn hash_stats_run_writes_every_frames_own_statistics_into_its_row_and_its_field_data() {
    let frames = 4;
    let scene = Scene::built_in(
        "dam_break",
        &[format!("frames={frames}"), "steps_per_frame=250".into()],
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let settings = RunSettings {
        options: OutputOptions {
            hash_stats: true,
            ..OutputOptions::default()
        },
        ..RunSettings::default()
    };
    run(&scene, dir.path(), &settings, |_, _| {}).unwrap();
    let csv = std::fs::read_to_string(dir.path().join(hash_stats_file_name("dam_break"))).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[..2], ["frame", "time"], "{csv}");
    assert_eq!(header[2..].join(","), Stats::CSV_HEADER);
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), frames, "{csv}");

    let mut sim = Simulation::new(&scene);
    sim.count_lookups(true);
    for (k, row) in rows.iter().enumerate() {
        advance_to_frame(&mut sim, &scene, k as u32);
        sim.refresh_density();
        assert_eq!(row.len(), header.len(), "frame {k}: {row:?}");
        assert_eq!(row[0], k.to_string());
        assert_eq!(row[1], format!("{:.9}", sim.time()), "frame {k}");
        assert_eq!(
            row[2..].join(","),
            sim.hash_stats().csv_row(),
            "frame {k}: the row is not the statistics of the frame's search"
        );

        let column = |name: &str| -> f64 {
            let i = header.iter().position(|h| *h == name).unwrap();
            row[i].parse().unwrap()
        };
        let (cells, capacity, load) = (column("cells"), column("capacity"), column("load"));
        assert!((capacity as u64).is_power_of_two(), "frame {k}: {row:?}");
        assert!((load - cells / capacity).abs() < 1e-6, "frame {k}: {row:?}");
        assert!(load > 0.0 && load <= 0.4, "frame {k}: load {load}");
        // Each occupied cell looks up the 27 cells around it (itself among
        // them), once for each task that meets it.
        assert!(column("lookups") >= 27.0 * cells, "frame {k}: {row:?}");
        assert!(column("hit_probe_mean") >= 1.0, "frame {k}: {row:?}");
        assert!(column("miss_probe_mean") >= 1.0, "frame {k}: {row:?}");
        for rate in [
            "insert_collision_rate",
            "lookup_collision_rate",
            "hit_collision_rate",
            "miss_collision_rate",
            "empty_stencil_share",
        ] {
            assert!((0.0..=1.0).contains(&column(rate)), "frame {k}: {rate}");
        }

        let frame = read_vtu(&dir.path().join(frame_file_name("dam_break", k as u32))).unwrap();
        for (field, name) in FIELDS {
            let value = frame
                .field_data
                .iter()
                .find(|(n, _)| n == field)
                .unwrap_or_else(|| panic!("frame {k}: {field} missing"))
                .1;
            assert!(
                (value - column(name)).abs() <= 1e-6 * column(name).abs().max(1.0),
                "frame {k}: {field} = {value}, the row's {name} {}",
                column(name)
            );
        }
    }
    assert_ne!(
        rows[0][2..],
        rows[frames - 1][2..],
        "the cells never changed"
    );
}

#[test]
fn statistics_of_128_bit_keys_count_the_cells_and_lookups_of_64_bit_ones() {
    let stats = |key: &str| {
        let scene = Scene::built_in("dam_break", &[format!("hash.key={key}")]).unwrap();
        let mut sim = Simulation::new(&scene);
        sim.count_lookups(true);
        for _ in 0..20 {
            sim.step();
        }
        sim.hash_stats()
    };
    let (narrow, wide) = (stats("64"), stats("128"));
    assert_eq!((wide.cells, wide.capacity), (narrow.cells, narrow.capacity));
    assert_eq!(wide.particles_per_cell, narrow.particles_per_cell);
    assert_eq!(wide.inserts.total(), narrow.inserts.total());
    let (n, w) = (narrow.lookups.unwrap(), wide.lookups.unwrap());
    assert_eq!(w.hits.total(), n.hits.total());
    assert_eq!(w.misses.total(), n.misses.total());
    // Another hash of the same cells: probe lengths alike, not equal.
    assert!(
        w.misses.mean() < 1.25 * n.misses.mean(),
        "{} vs {}",
        w.misses.mean(),
        n.misses.mean()
    );
    assert!(
        w.hits.mean() < 1.25 * n.hits.mean(),
        "{} vs {}",
        w.hits.mean(),
        n.hits.mean()
    );
}

#[test]
fn counted_lookups_agree_with_the_table_and_the_cells() {
    let scene = Scene::built_in("dam_break", &[]).unwrap();
    let mut sim = Simulation::new(&scene);
    sim.count_lookups(true);
    let stats: Stats = sim.hash_stats();
    let lookups = stats.lookups.clone().expect("counted");
    let cells = sim.hash().cell_count();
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
    assert_eq!(stats.capacity, sim.hash().table_capacity());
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
/// keeps the mean probes per miss under 2 on every shipped scene, at its
/// start (every frame of every shipped scene but SPHERIC Test 2, counted
/// once: at most 1.86, the drop's frame 16; see the next test).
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

/// Every frame of the shipped drop keeps the mean probes per miss under 2:
/// of the shipped scenes it came closest (1.86 at frame 16, load 0.38;
/// rain 1.83, funnel 1.81, splash 1.80, jet 1.66, the dam break 1.64,
/// hydrostatic 1.53, Martin & Moyce 1.39 at their worst frames), and its
/// whole run costs about 3 s.
#[test]
fn default_hash_keeps_misses_under_two_probes_on_every_frame_of_the_drop() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/drop.toml");
    let scene = Scene::from_file(&path, &[]).unwrap();
    let mut sim = Simulation::new(&scene);
    sim.count_lookups(true);
    let mut worst: f64 = 0.0;
    for frame in 0..scene.frames {
        advance_to_frame(&mut sim, &scene, frame);
        sim.refresh_density();
        let misses = sim.hash_stats().lookups.unwrap().misses.mean();
        assert!(
            (1.0..2.0).contains(&misses),
            "frame {frame}: {misses:.3} probes per miss"
        );
        worst = worst.max(misses);
    }
    eprintln!("drop: at most {worst:.3} probes per miss over its frames");
}
