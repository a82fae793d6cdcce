//! Consumes scenes with `[[emitter]]` inflows and produces checks of what
//! they let in: the volume rate is area x speed, a free jet follows the
//! ballistic parabola, ids stay unique, a resumed run is byte-identical,
//! and bad emitters are refused.

use super::resumed::{assert_same_files, without_last_frame_resumed};
use glam::DVec3;
use sparsph::Simulation;
use sparsph::io::vtk::read_vtu;
use sparsph::run::{RunSettings, frame_file_name, run};
use sparsph::scene::Scene;

fn scene(text: &str) -> Scene {
    Scene::parse(text, "test.toml", "test", &[]).unwrap()
}

/// A jet along +x from `opening` (the emitter's shape keys) at 2 m/s,
/// gravity `g` along -y, in a box with open sides.
fn jet(opening: &str, g: f64) -> String {
    format!(
        r#"
name = "jet"
model = "wcsph"
spacing = 0.01
dt = "auto"
gravity = [0.0, -{g}, 0.0]
c0 = 30.0
frames = 6
frame_interval = 0.05
[domain]
min = [0.0, 0.0, 0.0]
max = [1.5, 1.0, 0.4]
walls = "open"
[[emitter]]
{opening}
center = [0.05, 0.8, 0.2]
normal = [1.0, 0.0, 0.0]
speed = 2.0
stop = 10.0
"#
    )
}

const SQUARE: &str = "shape = \"rectangle\"\nwidth = 0.04\nheight = 0.04";
const DISC: &str = "shape = \"disc\"\nradius = 0.05";

fn run_until(sim: &mut Simulation, t: f64) {
    while sim.time() < t {
        sim.step_until(t);
    }
}

#[test]
fn an_emitter_lets_in_its_area_times_its_speed_every_second() {
    for (opening, area) in [
        (SQUARE, 0.04 * 0.04),
        (DISC, std::f64::consts::PI * 0.05 * 0.05),
    ] {
        let s = scene(&jet(opening, 0.0));
        let mut sim = Simulation::new(&s);
        run_until(&mut sim, 0.1);
        let before = sim.emitted();
        run_until(&mut sim, 0.5);
        // Lattice cubes of one spacing, let in over 0.4 s.
        let emitted = (sim.emitted() - before) as f64;
        let volume_rate = emitted * 1e-6 / 0.4;
        let expected = area * 2.0;
        let mass_rate = emitted * sim.mass() as f64 / 0.4;
        println!(
            "{opening:?}: volume rate {:.4} of area x speed, mass rate {:.4} of rho0 area speed",
            volume_rate / expected,
            mass_rate / (1000.0 * expected)
        );
        assert!(
            (volume_rate / expected - 1.0).abs() < 0.02,
            "{opening}: {volume_rate}"
        );
        assert_eq!(sim.particles().len() as u64, sim.emitted());
    }
}

#[test]
fn a_free_jet_follows_the_ballistic_parabola() {
    let s = scene(&jet(SQUARE, 9.8));
    let mut sim = Simulation::new(&s);
    run_until(&mut sim, 0.3);
    // Particles emitted tau ago are at x0 + v tau, y0 - g tau^2 / 2.
    let (x0, y0, v, g) = (0.05, 0.8, 2.0, 9.8);
    let mut worst = 0.0f64;
    let p = &sim.particles().position;
    // The centreline: mean height of each slice one spacing thick, away
    // from the jet's head (the last 5 cm).
    let head = p.iter().map(|x| x.x).fold(f64::MIN, f64::max);
    let mut x = x0 + 0.02;
    while x < head - 0.05 {
        let slice: Vec<&DVec3> = p.iter().filter(|q| (q.x - x).abs() < 0.005).collect();
        let mean = slice.iter().map(|q| q.y).sum::<f64>() / slice.len() as f64;
        let expected = y0 - g * (x - x0).powi(2) / (2.0 * v * v);
        worst = worst.max((mean - expected).abs());
        x += 0.01;
    }
    println!(
        "centreline within {:.4} spacings of the parabola",
        worst / s.spacing
    );
    assert!(head > 0.5, "the jet reached x = {head}");
    assert!(worst < s.spacing, "{worst} m off the parabola");
}

#[test]
fn emitted_particles_get_fresh_ids_that_outlive_removal() {
    let text = jet(SQUARE, 9.8).replace("max = [1.5, 1.0, 0.4]", "max = [0.4, 1.0, 0.4]");
    let s = scene(&text);
    let mut sim = Simulation::new(&s);
    run_until(&mut sim, 0.4);
    assert!(sim.removed() > 0, "the jet should leave through x_max");
    let mut ids = sim.particles().id.clone();
    ids.sort_unstable();
    let n = ids.len();
    ids.dedup();
    assert_eq!(ids.len(), n, "ids are unique");
    assert_eq!(
        sim.particles().len() as u64,
        sim.emitted() - sim.removed(),
        "every emitted particle is here or counted as removed"
    );
    assert!(*ids.last().unwrap() < sim.emitted() as u32);
}

#[test]
fn a_run_with_an_emitter_counts_it_in_every_frame_and_resumes_to_identical_frames() {
    let s = scene(&jet(DISC, 9.8));
    let whole = tempfile::tempdir().unwrap();
    let settings = RunSettings {
        checkpoint_every: 1,
        ..RunSettings::default()
    };
    let summary = run(&s, whole.path(), &settings, |_, _| {}).unwrap();
    assert!(summary.emitted > 0);
    let last = read_vtu(&whole.path().join(frame_file_name("jet", 5))).unwrap();
    let emitted = last
        .field_data
        .iter()
        .find(|(k, _)| k == "emitted_particles")
        .map(|(_, v)| *v);
    assert_eq!(emitted, Some(summary.emitted as f64));
    let part = without_last_frame_resumed(whole.path(), 5);
    assert_same_files(whole.path(), part.path(), &[frame_file_name("jet", 5)]);
}

/// The message `Scene::parse` refuses `text` with.
fn refusal(text: &str) -> String {
    Scene::parse(text, "test.toml", "test", &[])
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_emitters_are_refused_naming_the_key_and_the_rule() {
    let base = jet(DISC, 9.8);
    for (from, to, says) in [
        ("speed = 2.0", "speed = 0.0", "`speed` must be > 0"),
        (
            "stop = 10.0",
            "stop = 10.0\nstart = 11.0",
            "must come after `start`",
        ),
        (
            "center = [0.05, 0.8, 0.2]",
            "center = [0.05, 0.8, 0.39]",
            "not inside the domain",
        ),
        (
            "normal = [1.0, 0.0, 0.0]",
            "normal = [0.0, 0.0, 0.0]",
            "non-zero",
        ),
        (
            "radius = 0.05",
            "radius = 0.05\nwidth = 0.1",
            "does not take `width`",
        ),
        ("stop = 10.0\n", "", "needs `stop`"),
    ] {
        let e = refusal(&base.replace(from, to));
        assert!(e.contains(says) && e.starts_with("test.toml:"), "{to}: {e}");
    }
    let inside = format!(
        "{base}\n[[solid]]\nshape = \"sphere\"\ncenter = [0.05, 0.8, 0.2]\nradius = 0.05\n"
    );
    let e = refusal(&inside);
    assert!(e.contains("inside solid"), "{e}");
}

/// The jet in a closed box whose lowest 0.2 m are a sink.
fn jet_into_a_sink() -> String {
    jet(SQUARE, 9.8).replace("walls = \"open\"", "walls = \"reflect\"")
        + "[[sink]]\nmin = [0.0, 0.0, 0.0]\nmax = [1.5, 0.2, 0.4]\n"
}

#[test]
fn a_sink_removes_the_fluid_entering_it_and_counts_it_as_removed() {
    let s = scene(&jet_into_a_sink());
    let mut sim = Simulation::new(&s);
    while sim.time() < 0.6 {
        sim.step();
        let inside = sim
            .particles()
            .position
            .iter()
            .filter(|x| x.y <= 0.2)
            .count();
        assert_eq!(
            inside,
            0,
            "a particle stayed in the sink at t = {}",
            sim.time()
        );
    }
    assert!(
        sim.removed() > 100,
        "the jet should fall into the sink: {}",
        sim.removed()
    );
    assert_eq!(
        sim.particles().len() as u64,
        sim.emitted() - sim.removed(),
        "every emitted particle is here or counted as removed"
    );
}

#[test]
fn bad_sinks_are_refused_naming_the_key_and_the_rule() {
    let base = jet_into_a_sink();
    for (from, to, says) in [
        (
            "max = [1.5, 0.2, 0.4]",
            "max = [1.5, 0.0, 0.4]",
            "`max` must be above `min`",
        ),
        (
            "min = [0.0, 0.0, 0.0]\nmax = [1.5, 0.2",
            "min = [3.0, 0.0, 0.0]\nmax = [4.5, 0.2",
            "outside the domain",
        ),
        (
            "max = [1.5, 0.2, 0.4]",
            "max = [1.5, 0.9, 0.4]",
            "inside sink 0",
        ),
        (
            "max = [1.5, 0.2, 0.4]",
            "max = [1.5, 0.2, 0.4]\nradius = 1.0",
            "unknown field `radius`",
        ),
    ] {
        let e = refusal(&base.replace(from, to));
        assert!(e.contains(says) && e.starts_with("test.toml:"), "{to}: {e}");
    }
    let downstream = format!("{base}[[sink]]\nmin = [0.058, 0.7, 0.1]\nmax = [0.3, 0.9, 0.3]\n");
    let e = refusal(&downstream);
    assert!(
        e.contains("sink 1 or within one support radius upstream"),
        "{e}"
    );
    let pool = format!(
        "{base}[[body]]\nshape = \"box\"\nmin = [0.5, 0.05, 0.05]\nmax = [0.7, 0.3, 0.3]\n"
    );
    let e = refusal(&pool);
    assert!(e.contains("inside sink 0") && e.contains("body 0"), "{e}");
}
