//! Consumes the shipped validation scenes and the published measurements in
//! `tests/data/` and produces the checks of the `wcsph` model against
//! experiment and invariants: Martin & Moyce's collapse, hydrostatics,
//! momentum and the shape of a falling drop.

use std::path::Path;

use sparsph::measure::{self, Curve, Deviation, column_collapse, deviation, settling};
use sparsph::{Scene, Simulation};

fn shipped(name: &str, overrides: &[&str]) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name);
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scene::from_file(&path, &overrides).unwrap()
}

fn data(name: &str) -> Curve {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name);
    Curve::parse_csv(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

/// The errors of a Martin & Moyce (1952) collapse, `n^2 = 2`, with
/// `model = "wcsph"` and `kernel`, at the shipped resolution (25 particles
/// across `a`, the run of `validate`), against their Table 2 over `0.8 <= T
/// <= 3` and Table 6 for `tau <= 2.45`; the run stops at t = 0.19 s (`tau`
/// = 2.49). The front is read as they measured it (the leading edge of the
/// body on the floor, spray ignored, see `measure::column_collapse`) and is
/// never ahead of Ritter's dry-bed bound `1 + 2T`.
struct Collapse {
    front: Deviation,
    shifted: Deviation,
    height: Deviation,
    simulated: measure::Collapse,
}

fn martin_moyce_collapse(kernel: &str) -> Collapse {
    let kernel = format!("kernel={kernel}");
    let scene = shipped("martin_moyce.toml", &["model=wcsph", "frames=39", &kernel]);
    let a = 0.05715;
    let collapse = column_collapse(&scene, a, |_| true);
    for &(t, z) in &collapse.front.points {
        assert!(
            z <= 1.0 + 2.0 * t,
            "T = {t:.3}: Z = {z:.3} beats the dry-bed bound"
        );
    }
    let table2 = data("mm1952_n2_front_table2.csv");
    let front = |shift| deviation(&collapse.front, &table2, 0.8..=3.0, shift, true);
    let height = deviation(
        &collapse.height,
        &data("mm1952_n2_height_table6.csv"),
        0.0..=2.45,
        0.0,
        false,
    );
    let c = Collapse {
        front: front(0.0).expect("front points to compare"),
        shifted: front(0.175).expect("front points to compare"),
        height: height.expect("height points to compare"),
        simulated: collapse,
    };
    eprintln!(
        "martin & moyce, wcsph, {kernel}: front rel. error mean {:.4} max {:.4} over {} points \
         (shifted +0.175: mean {:.4} max {:.4}); height abs. error mean {:.4} max {:.4} over {} points",
        c.front.mean,
        c.front.max,
        c.front.points,
        c.shifted.mean,
        c.shifted.max,
        c.height.mean,
        c.height.max,
        c.height.points
    );
    assert!(c.front.points >= 10, "{:?}", c.front);
    assert!(c.height.points >= 8, "{:?}", c.height);
    c
}

/// Martin & Moyce with Wendland C2 (the default kernel).
///
/// Measured: front mean / max relative error 0.086 / 0.156 unshifted, 0.020
/// / 0.051 with the simulation delayed by 0.175 in `T` for the time the
/// experiment's gate took to lift; residual height 0.012 / 0.035 (0.087 /
/// 0.160, 0.025 / 0.050 and 0.013 / 0.036 before the boundary pressure
/// carried the hydrostatic head, `tools`' `pressure`). Unshifted,
/// the simulated front leads the experiment's (whose gate still held the
/// fluid back) and the largest error is early, at `T = 1.19`, `Z = 1.44`;
/// shifted, the error stays within 5 % throughout. The front is the
/// outermost body particle, so it moves in steps of about one spacing
/// (`a / 25`, 0.04 in `Z`): each maximum may grow by one spacing at its
/// point, 0.04 / 1.44 = 0.028 (front max 0.19, shifted max 0.08); the
/// means keep bounds less than one spacing above them (front 0.10, shifted
/// 0.03; one spacing is 0.017 on average over the points).
#[test]
fn martin_moyce_collapse_with_wcsph_matches_the_experiment() {
    within_the_bounds(&martin_moyce_collapse("wendland"));
}

/// Martin & Moyce with the cubic B-spline (`kernel = "cubic"`).
///
/// Measured before the boundary pressure carried the hydrostatic head:
/// front mean / max relative error 0.080 / 0.150 unshifted, 0.023 / 0.046
/// shifted by 0.175; residual height 0.010 / 0.025, each a
/// little under Wendland's: the bounds are Wendland's test's.
#[test]
fn martin_moyce_collapse_with_the_cubic_kernel_matches_the_experiment() {
    within_the_bounds(&martin_moyce_collapse("cubic"));
}

/// The bounds both kernels are held to (measured with Wendland, see
/// [`martin_moyce_collapse_with_wcsph_matches_the_experiment`]).
fn within_the_bounds(c: &Collapse) {
    let simulated = &c.simulated;
    assert!(
        c.front.mean <= 0.10 && c.front.max <= 0.19,
        "front: {:?}\nsimulated {:?}",
        c.front,
        simulated.front
    );
    assert!(
        c.shifted.mean <= 0.03 && c.shifted.max <= 0.08,
        "front shifted +0.175: {:?}\nsimulated {:?}",
        c.shifted,
        simulated.front
    );
    assert!(
        c.height.max <= 0.05,
        "height: {:?}\nsimulated {:?}",
        c.height,
        simulated.height
    );
}

/// A column at rest in a closed tank (`scenes/hydrostatic.toml`, gravity
/// ramped up over 0.5 s) with `kernel` settles to a pressure gradient within
/// 5 % of `rho0 g` and its kinetic energy falls below `1e-5 M g H`. The
/// gradient is averaged over the last 0.3 s, which spans several periods of
/// the column's acoustic mode (4 H / c0 = 0.04 s); every sample in it is
/// held within 7 %.
fn hydrostatic_column_settles(kernel: &str) {
    let scene = shipped("hydrostatic.toml", &[&format!("kernel={kernel}")]);
    let samples = settling(&scene, 1.6, 0.05);
    let tail: Vec<_> = samples.iter().filter(|s| s.time >= 1.3 - 1e-9).collect();
    let mean = tail.iter().map(|s| s.gradient_ratio).sum::<f64>() / tail.len() as f64;
    let last = samples.last().unwrap();
    eprintln!(
        "hydrostatic, wcsph, {kernel}: dp/d(depth) / (rho0 g) = {mean:.4} (mean over t >= \
         1.3 s), kinetic energy {:.3e} M g H at t = {:.2} s",
        last.kinetic_ratio, last.time
    );
    assert!((mean - 1.0).abs() <= 0.05, "{samples:#?}");
    for s in &tail {
        assert!((s.gradient_ratio - 1.0).abs() <= 0.07, "{s:?}");
    }
    assert!(last.kinetic_ratio < 1e-5, "{samples:#?}");
}

#[test]
fn hydrostatic_column_with_wcsph_settles_to_rho0_g_and_comes_to_rest() {
    hydrostatic_column_settles("wendland");
}

#[test]
fn hydrostatic_column_with_the_cubic_kernel_settles_to_rho0_g_and_comes_to_rest() {
    hydrostatic_column_settles("cubic");
}

/// Away from the walls the `wcsph` pair forces cancel in pairs: a drop
/// thrown through the air gains exactly the momentum gravity gives it, to
/// round-off, while the mass stays exact.
#[test]
fn wcsph_momentum_changes_only_by_gravity_in_free_flight() {
    let scene = Scene::parse(
        "model = \"wcsph\"\nspacing = 0.01\ndt = 2e-5\nframes = 2\nsteps_per_frame = 300\n\
         [domain]\nmin = [-1.0, -1.0, -1.0]\nmax = [1.0, 1.0, 1.0]\n\
         [[body]]\nshape = \"sphere\"\ncenter = [0.0, 0.0, 0.0]\nradius = 0.05\nvelocity = [1.0, 0.5, 0.0]\n",
        "momentum",
        "test",
        &[],
    )
    .unwrap();
    let mut sim = Simulation::new(&scene);
    let n = sim.particles().len();
    let total_mass = n as f64 * sim.mass() as f64;
    let p0 = sim.momentum();
    for _ in 0..300 {
        sim.step();
    }
    assert_eq!(sim.particles().len(), n);
    let expected = p0 + total_mass * scene.gravity * sim.time();
    let error = (sim.momentum() - expected).length() / (total_mass * 1.0);
    assert!(error < 1e-5, "momentum drift {error:e} of M |v0|");
    // The drop did move and deform: the check is not of a frozen state.
    assert!(sim.max_speed() > 1.0);
}

/// A `wcsph` drop in free fall keeps its shape: no particle ends more than
/// one spacing farther from the centre of mass, or nearer by more than
/// one, than the farthest did at the start (the course model's drop
/// bursts, see the README).
#[test]
fn wcsph_drop_in_free_fall_keeps_its_shape_within_one_spacing() {
    let scene = Scene::parse(
        "model = \"wcsph\"\nspacing = 0.005\ndt = \"auto\"\nframes = 2\nframe_interval = 0.1\n\
         [domain]\nmin = [-1.0, -1.0, -1.0]\nmax = [1.0, 1.0, 1.0]\n\
         [[body]]\nshape = \"sphere\"\ncenter = [0.0, 0.5, 0.0]\nradius = 0.03\n",
        "drop",
        "test",
        &[],
    )
    .unwrap();
    let radius = |sim: &Simulation| {
        let c = sim.centre_of_mass();
        sim.particles()
            .position
            .iter()
            .map(|x| x.distance(c))
            .fold(0.0, f64::max)
    };
    let mut sim = Simulation::new(&scene);
    let r0 = radius(&sim);
    sparsph::run::advance_to_frame(&mut sim, &scene, 1);
    let r1 = radius(&sim);
    assert!((sim.time() - 0.1).abs() < 1e-12);
    assert!(
        (r1 - r0).abs() <= scene.spacing,
        "bounding radius {r0:.5} m -> {r1:.5} m (spacing {})",
        scene.spacing
    );
    // It fell: 0.5 g t^2 = 0.049 m.
    let fall = 0.5 - sim.centre_of_mass().y;
    assert!((fall - 0.049).abs() < 1e-3, "fell {fall} m");
}
