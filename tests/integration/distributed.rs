//! Consumes the built-in dam break and the shipped rain scene, through the
//! library and the `sparsph partition` command, and produces checks of the
//! partition among ranks: every particle owned once, rank counts reported
//! as asked, droplets kept whole on their ranks, and bad input refused.

use std::path::Path;
use std::process::Command;

use sparsph::distributed::{self, Curve};
use sparsph::{Scene, Simulation};

fn rain() -> Simulation {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/rain.toml");
    Simulation::new(&Scene::from_file(&path, &[]).unwrap())
}

#[test]
fn rain_drops_far_apart_go_to_ranks_whole_and_exchange_nothing() {
    let sim = rain();
    for curve in [Curve::Hilbert, Curve::Morton] {
        for report in distributed::plan(&sim, curve, &[2, 4]) {
            assert_eq!(report.halo, 0, "{curve:?}, {} ranks", report.ranks);
            assert_eq!(report.max_peers, 0);
            assert!(report.imbalance < 0.05, "{}", report.imbalance);
        }
    }
}

#[test]
fn every_particle_and_all_the_cost_is_owned_once_at_any_rank_count() {
    let sim = Simulation::new(&Scene::built_in("dam_break", &[]).unwrap());
    let pairs: u64 = sim.neighbors().pair_count() as u64 + sim.particles().len() as u64;
    for report in distributed::plan(&sim, Curve::Hilbert, &[1, 2, 5, 64, 4096]) {
        let particles: u64 = report.per_rank.iter().map(|r| r.particles).sum();
        let cost: u64 = report.per_rank.iter().map(|r| r.cost).sum();
        assert_eq!(particles, 3380, "{} ranks", report.ranks);
        assert_eq!(cost, pairs, "{} ranks", report.ranks);
        assert_eq!(report.per_rank.len(), report.ranks);
    }
}

#[test]
fn partition_command_reports_each_rank_count_and_writes_the_rows_of_every_rank() {
    let dir = tempfile::tempdir().unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_sparsph"))
        .args(["partition", "--ranks", "2,3", "--per-rank", "ranks.csv"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let json: Vec<serde_json::Value> = stdout
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let ranks: Vec<u64> = json.iter().map(|j| j["ranks"].as_u64().unwrap()).collect();
    assert_eq!(ranks, [2, 3]);
    assert!(
        json.iter()
            .all(|j| j["curve"] == "hilbert" && j["halo"].as_u64() > Some(0))
    );
    let csv = std::fs::read_to_string(dir.path().join("ranks.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 + 3, "{csv}");
}

#[test]
fn partition_command_refuses_zero_ranks_naming_the_option() {
    let output = Command::new(env!("CARGO_BIN_EXE_sparsph"))
        .args(["partition", "--ranks", "4,0"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--ranks") && !stderr.contains("panicked"),
        "{stderr}"
    );
}
