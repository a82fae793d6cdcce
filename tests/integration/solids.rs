//! Consumes scenes with `[[solid]]` obstacles and produces checks of the
//! boundary handling: the fill keeps clear of solids, fluid at rest presses
//! on a submerged box with its weight, flowing fluid never enters a solid,
//! a mesh sphere acts as the analytic sphere, and bad solids are refused.

use super::resumed::{assert_same_files, without_last_frame_resumed};
use glam::DVec3;
use sparsph::Simulation;
use sparsph::geometry::Shape;
use sparsph::io::series::Series;
use sparsph::kernel::{Kernel, WendlandKernel};
use sparsph::measure::{face_pressure, pressure_at};
use sparsph::run::{RunSettings, frame_file_name, moving_solids_file_name, run, solids_file_name};
use sparsph::scene::Scene;

fn scene(text: &str) -> Scene {
    Scene::parse(text, "test.toml", "test", &[]).unwrap()
}

fn refused(text: &str) -> String {
    Scene::parse(text, "test.toml", "test", &[])
        .unwrap_err()
        .to_string()
}

/// A quasi-2-D tank (5 layers thick), water 0.25 m deep, gravity ramped
/// over 0.3 s, with a box on the floor 0.08 m high: depth of its top 0.17 m.
const SUBMERGED_BOX: &str = include_str!("../data/submerged_box.toml");

#[test]
fn the_fill_leaves_half_a_spacing_around_every_solid() {
    let s = scene(SUBMERGED_BOX);
    let state = s.initial_state();
    let solid = &s.solids[0].shape;
    let closest = state
        .positions
        .iter()
        .map(|&p| solid.signed_distance(p))
        .fold(f64::MAX, f64::min);
    assert!(closest >= 0.5 * s.spacing - 1e-9, "closest {closest}");
    // The box displaces 10 x 8 x 5 lattice cubes of the 30 x 25 x 5.
    assert_eq!(state.positions.len(), 30 * 25 * 5 - 10 * 8 * 5);
}

/// The deepest point of any fluid particle inside the solid (m, 0 if none).
fn penetration(sim: &Simulation, solid: &Shape) -> f64 {
    sim.particles()
        .position
        .iter()
        .map(|&p| -solid.signed_distance(p))
        .fold(0.0, f64::max)
}

/// What the fluid at rest over [`SUBMERGED_BOX`] reads, over `rho0 g d`,
/// averaged over 1-2 s: the fluid's pressure over the box's top and at the
/// same height beside it, the force on the samples of the middle of the
/// top over their area, and the share of the weight above the box that it
/// holds; and the sideways over the downward force on it.
struct BoxReadings {
    top: f64,
    beside: f64,
    middle: f64,
    held: f64,
    sideways: f64,
}

fn submerged_box_readings(density: &str) -> BoxReadings {
    let text = format!("density = \"{density}\"\n{SUBMERGED_BOX}");
    let s = scene(&text);
    let mut sim = Simulation::new(&s);
    let kernel = WendlandKernel::new(s.support_radius as f32);
    let probes: Vec<DVec3> = (0..7)
        .flat_map(|i| {
            (0..5).map(move |k| DVec3::new(0.12 + 0.01 * i as f64, 0.08, 0.005 + 0.01 * k as f64))
        })
        .collect();
    let (mut top, mut beside, mut n) = (0.0, 0.0, 0.0);
    let (mut total, mut middle) = (DVec3::ZERO, 0.0);
    // The column above the box rings acoustically (period about 4 L / c0,
    // 30 ms) after gravity's ramp: average 1 s of it, every 50 ms.
    for k in 21..=40 {
        let t = k as f64 * 0.05;
        while sim.time() < t {
            sim.step_until(t);
        }
        sim.refresh_density();
        let at = |x: DVec3| pressure_at(&sim, &kernel, s.gravity, x);
        top += probes.iter().map(|&x| at(x)).sum::<f64>() / probes.len() as f64;
        beside += probes.iter().map(|&x| at(x - DVec3::X * 0.1)).sum::<f64>() / probes.len() as f64;
        let forces = sim.sample_forces();
        total += forces.iter().sum::<DVec3>();
        let centre = DVec3::new(0.15, 0.08, 0.025);
        middle += face_pressure(&sim, &forces, s.spacing, centre, DVec3::Y, 0.03);
        n += 1.0;
        assert!(penetration(&sim, &s.solids[0].shape) == 0.0);
    }
    let weight = 1000.0 * 9.8 * (0.25 - 0.08);
    let (top, beside) = (top / n / weight, beside / n / weight);
    let (held, middle) = (-total.y / n / (0.1 * 0.05) / weight, middle / n / weight);
    println!(
        "{density}: box top {top:.4} rho0 g d, the same height beside the box {beside:.4}; by \
         the force on the samples: the middle of the top {middle:.4}, the whole box {held:.4} \
         of the weight above it"
    );
    BoxReadings {
        top,
        beside,
        middle,
        held,
        sideways: (total.x / total.y).abs(),
    }
}

#[test]
fn fluid_at_rest_presses_on_a_submerged_box_with_the_weight_above_it() {
    let BoxReadings {
        top,
        beside,
        middle,
        held,
        sideways,
    } = submerged_box_readings("summation");
    // The summed density of the first fluid layer over one layer of samples
    // settles denser than hydrostatics says, by an amount the order of the
    // sums decides: with the extrapolated boundary pressure top 1.065,
    // beside 0.989 (before it, with the particles of a cell in id order,
    // 1.068 and 0.981; in reversed id order 1.014 and 0.992). The bounds
    // take that spread; the variants docs/decisions.md lists as wrong
    // (0.85, 1.40) stay far outside them.
    assert!((top - 1.0).abs() < 0.08, "box top: {top}");
    assert!(
        (top - beside).abs() < 0.10,
        "{top} against {beside} beside the box"
    );
    // The force on the samples of the middle of the top measured 1.073 and
    // the whole box held 0.954 of the weight above it (1.057 and 0.925
    // before the extrapolated pressure): the fluid over its edges leans on
    // the side samples and the floor beside it.
    assert!((middle - 1.0).abs() < 0.08, "middle of the top: {middle}");
    assert!(
        (held - 1.0).abs() < 0.10,
        "the box holds {held} of the weight"
    );
    assert!(sideways < 0.01, "sideways {sideways}");
}

#[test]
fn with_the_continuity_density_a_submerged_box_reads_the_weight_above_it_within_3_percent() {
    let r = submerged_box_readings("continuity");
    // Measured: top 1.021, beside 0.998: the integrated density is not
    // pinned by the sum over the boundary's samples.
    assert!((r.top - 1.0).abs() < 0.03, "box top: {}", r.top);
    assert!((r.beside - 1.0).abs() < 0.02, "beside: {}", r.beside);
    assert!(
        (r.middle - 1.0).abs() < 0.08,
        "middle of the top: {}",
        r.middle
    );
    assert!(r.sideways < 0.01, "sideways {}", r.sideways);
}

#[test]
fn a_sample_in_the_middle_of_a_flat_face_stands_for_its_square_of_the_face() {
    let s = scene(SUBMERGED_BOX);
    let sim = Simulation::new(&s);
    let boundary = sim.samples().unwrap();
    // The box top's samples lie half a spacing down, at y = 0.075, a grid
    // 0.005 m apart (x from 0.105 to 0.195, z from 0.005 to 0.045).
    let middle = DVec3::new(0.15, 0.075, 0.025);
    let b = (0..boundary.len())
        .find(|&b| boundary.positions()[b].distance(middle) < 1e-9)
        .expect("no sample in the middle of the box top");
    let area = boundary.sample_area(b);
    assert!((area / 0.005f64.powi(2) - 1.0).abs() < 0.01, "area {area}");
}

/// A column collapsing onto a box obstacle, quasi-2-D.
fn collapse_onto(solid: &str, model: &str) -> Scene {
    scene(&format!(
        r#"
model = "{model}"
spacing = 0.01
lattice = "staggered"
dt = "auto"
frames = 2
frame_interval = 0.4
[domain]
min = [0.0, 0.0, 0.0]
max = [0.6, 0.4, 0.05]
[[body]]
shape = "box"
min = [0.0, 0.0, 0.0]
max = [0.15, 0.3, 0.05]
{solid}
"#
    ))
}

#[test]
fn a_collapsing_column_never_enters_the_box_it_hits() {
    let solid = r#"
[[solid]]
shape = "box"
min = [0.3, 0.0, 0.0]
max = [0.36, 0.1, 0.05]
"#;
    for model in ["wcsph", "course"] {
        let s = collapse_onto(solid, model);
        let mut sim = Simulation::new(&s);
        let mut deepest = 0.0f64;
        for k in 1..=40 {
            let t = k as f64 * 0.01;
            while sim.time() < t {
                sim.step_until(t);
            }
            deepest = deepest.max(penetration(&sim, &s.solids[0].shape));
        }
        sim.check_physical().unwrap();
        // The front reached the box: some fluid lies beyond it, or above it.
        let past = sim.particles().position.iter().any(|p| p.x > 0.3);
        assert!(past, "{model}: the flow never reached the box");
        // The samples lie half a spacing inside the surface: a particle
        // that reached them would be 0.5 spacings deep.
        println!(
            "{model}: deepest {:.3} spacings into the box",
            deepest / s.spacing
        );
        assert!(
            deepest < 0.35 * s.spacing,
            "{model}: a particle went {deepest} m into the box"
        );
    }
}

/// A column collapsing in 3-D onto a ball of radius 0.05 m on the floor.
fn collapse_onto_a_ball(solid: &str) -> Scene {
    scene(&format!(
        r#"
model = "wcsph"
spacing = 0.01
lattice = "staggered"
dt = "auto"
[domain]
min = [0.0, 0.0, 0.0]
max = [0.4, 0.3, 0.2]
[[body]]
shape = "box"
min = [0.0, 0.0, 0.0]
max = [0.1, 0.2, 0.2]
{solid}
"#
    ))
}

#[test]
fn a_mesh_sphere_holds_the_flow_as_the_analytic_sphere_does() {
    let mesh = format!(
        r#"
[[solid]]
shape = "mesh"
file = "{}/scenes/meshes/sphere.obj"
scale = 0.5
translate = [0.25, 0.051, 0.1]
"#,
        env!("CARGO_MANIFEST_DIR")
    );
    let ball = r#"
[[solid]]
shape = "sphere"
center = [0.25, 0.051, 0.1]
radius = 0.05
"#;
    let centres: Vec<DVec3> = [mesh.as_str(), ball]
        .iter()
        .map(|solid| {
            let mut sim = Simulation::new(&collapse_onto_a_ball(solid));
            while sim.time() < 0.3 {
                sim.step_until(0.3);
            }
            sim.centre_of_mass()
        })
        .collect();
    let gap = centres[0].distance(centres[1]);
    println!(
        "mesh and analytic sphere: centres of mass {:.3} spacings apart",
        gap / 0.01
    );
    // The icosphere's facets lie up to 0.3 mm inside the sphere.
    assert!(gap < 0.2 * 0.01, "centres of mass {gap} m apart");
}

#[test]
fn a_solid_outside_the_domain_is_refused_naming_it() {
    let text = SUBMERGED_BOX.replace("max = [0.2, 0.08, 0.05]", "max = [0.2, 0.08, 0.5]");
    let e = refused(&text);
    assert!(
        e.contains("solid 0 (box, `solid 0`)") && e.contains("not inside the domain"),
        "{e}"
    );
}

#[test]
fn solid_keys_of_another_shape_or_bad_sizes_are_refused() {
    let base = "[[body]]\nshape = \"box\"\nmin = [0.1,0.1,0.1]\nmax = [0.2,0.2,0.2]\n";
    for (solid, says) in [
        (
            "shape = \"sphere\"\ncenter = [0.5,0.5,0.5]\nradius = 0.1\nmin = [0,0,0]",
            "does not take `min`",
        ),
        (
            "shape = \"sphere\"\ncenter = [0.5,0.5,0.5]\nradius = -0.1",
            "`radius` must be > 0",
        ),
        (
            "shape = \"cylinder\"\ncenter = [0.5,0.5,0.5]\nradius = 0.1\nlength = 0.2",
            "needs `axis`",
        ),
        (
            "shape = \"cylinder\"\ncenter = [0.5,0.5,0.5]\naxis = [0,0,0]\nradius = 0.1\nlength = 0.2",
            "non-zero",
        ),
        (
            "shape = \"box\"\nmin = [0.5,0.5,0.5]\nmax = [0.4,0.6,0.6]",
            "`max` must exceed `min`",
        ),
        (
            "shape = \"mesh\"\nfile = \"no/such/file.obj\"",
            "no/such/file.obj",
        ),
        ("shape = \"mesh\"\nfile = \"x.ply\"", "x.ply"),
        (
            "shape = \"mesh\"\nfile = \"scenes/meshes/sphere.obj\"\nscale = 0",
            "`scale` must be > 0",
        ),
        (
            "shape = \"sphere\"\ncenter = [0.5,0.5,0.5]\nradius = 0.1\nvelocity = [1,0,0]\nangular_velocity = [0,0,1]",
            "takes one motion",
        ),
        (
            "shape = \"sphere\"\ncenter = [0.5,0.5,0.5]\nradius = 0.1\noscillation_period = 1",
            "needs `oscillation_amplitude`",
        ),
        (
            "shape = \"sphere\"\ncenter = [0.5,0.5,0.5]\nradius = 0.1\noscillation_amplitude = [0.1,0,0]\noscillation_period = -1",
            "`oscillation_period` must be > 0",
        ),
    ] {
        let e = refused(&format!("{base}[[solid]]\n{solid}\n"));
        assert!(e.contains(says), "{solid}: {e}");
        assert!(e.starts_with("test.toml:"), "{e}");
    }
}

#[test]
fn wcsph_fluid_on_a_reflecting_wall_is_refused_with_the_staggered_hint() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/splash.toml"))
        .unwrap();
    let e = Scene::parse(
        &text,
        "splash.toml",
        "splash",
        &["model=wcsph".into(), "lattice=exact".into()],
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("body 0") && e.contains("reflecting side") && e.contains("staggered"),
        "{e}"
    );
}

#[test]
fn a_run_that_leaves_the_physical_range_stops_naming_the_particle() {
    // wcsph with a fixed step far beyond the Courant limit.
    let text = SUBMERGED_BOX.replace("dt = \"auto\"", "dt = 2e-3");
    let s = scene(&text);
    let mut sim = Simulation::new(&s);
    let mut failed = None;
    for _ in 0..500 {
        sim.step();
        if let Err(e) = sim.check_physical() {
            failed = Some(e.to_string());
            break;
        }
    }
    let e = failed.expect("the run should leave the physical range");
    assert!(
        e.contains("particle") && e.contains("step") && e.contains("dt"),
        "{e}"
    );
}

fn run_on(scene: &Scene, out: &std::path::Path, threads: usize) {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| run(scene, out, &RunSettings::default(), |_, _| {}))
        .unwrap();
}

#[test]
fn a_run_with_solids_lists_their_surface_beside_every_frame_on_any_thread_count() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/spheric_test2.toml");
    let overrides = [
        "spacing=0.07".into(),
        "frames=3".into(),
        "frame_interval=0.02".into(),
    ];
    let scene = Scene::from_file(std::path::Path::new(path), &overrides).unwrap();
    let one = tempfile::tempdir().unwrap();
    let two = tempfile::tempdir().unwrap();
    run_on(&scene, one.path(), 1);
    run_on(&scene, two.path(), 2);
    let series = Series::read(&one.path().join("spheric_test2.pvd")).unwrap();
    assert_eq!(series.entries().len(), 3);
    for parts in series.parts() {
        assert_eq!(parts, &[solids_file_name("spheric_test2")]);
    }
    let text = std::fs::read_to_string(series.path()).unwrap();
    assert_eq!(text.matches("part=\"1\"").count(), 3, "{text}");
    // The box as 12 triangles, read back by vtkio.
    let solids = one.path().join(solids_file_name("spheric_test2"));
    let vtk = super::readers::vtkio_read(&solids);
    let vtkio::model::DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        panic!("not an UnstructuredGrid")
    };
    let piece = pieces[0].load_piece_data(None).unwrap();
    assert_eq!(piece.num_points(), 8);
    assert_eq!(
        piece.cells.types,
        vec![vtkio::model::CellType::Triangle; 12]
    );
    for k in 0..3 {
        let name = frame_file_name("spheric_test2", k);
        let a = std::fs::read(one.path().join(&name)).unwrap();
        let b = std::fs::read(two.path().join(&name)).unwrap();
        assert!(a == b, "{name} differs between 1 and 2 threads");
    }
}

const MOVING_BOX: &str = r#"
model = "wcsph"
spacing = 0.01
lattice = "staggered"
dt = "auto"
gravity_ramp = 0.2
[domain]
min = [0.0, 0.0, 0.0]
max = [0.6, 0.3, 0.04]
[[body]]
shape = "box"
min = [0.0, 0.0, 0.0]
max = [0.6, 0.2, 0.04]
[[solid]]
shape = "box"
min = [0.1, 0.05, 0.0]
max = [0.16, 0.15, 0.04]
velocity = [0.2, 0.0, 0.0]
"#;

#[test]
fn a_box_moving_through_still_water_keeps_the_water_out() {
    let s = scene(MOVING_BOX);
    let shape = s.solids[0].shape.clone();
    let mut sim = Simulation::new(&s);
    let mut deepest = 0.0f64;
    for k in 1..=100 {
        let t = k as f64 * 0.01;
        while sim.time() < t {
            sim.step_until(t);
        }
        // The box has moved 0.2 t along x.
        let shift = DVec3::new(0.2 * sim.time(), 0.0, 0.0);
        for &p in &sim.particles().position {
            deepest = deepest.max(-shape.signed_distance(p - shift));
        }
    }
    sim.check_physical().unwrap();
    println!(
        "deepest {:.3} spacings into the moving box",
        deepest / s.spacing
    );
    // The samples lie half a spacing inside the surface.
    assert!(deepest < 0.35 * s.spacing, "{deepest} m");
    // The water was pushed: some of it now lies where the box started.
    let behind = sim
        .particles()
        .position
        .iter()
        .filter(|p| p.x > 0.1 && p.x < 0.16 && p.y > 0.05 && p.y < 0.15)
        .count();
    assert!(behind > 0, "no water flowed in behind the box");
}

#[test]
fn a_run_with_a_moving_solid_writes_it_each_frame_and_resumes_to_identical_frames() {
    let text = format!("{MOVING_BOX}\nname = \"moving\"\nframes = 4\nframe_interval = 0.01\n");
    // `name` and the cadence belong to the top level: put them first.
    let text = format!(
        "name = \"moving\"\nframes = 4\nframe_interval = 0.01\n{}",
        text.split("\nname = ").next().unwrap()
    );
    let s = scene(&text);
    let whole = tempfile::tempdir().unwrap();
    let settings = RunSettings {
        checkpoint_every: 1,
        ..RunSettings::default()
    };
    run(&s, whole.path(), &settings, |_, _| {}).unwrap();
    let series = Series::read(&whole.path().join("moving.pvd")).unwrap();
    for (k, parts) in series.parts().iter().enumerate() {
        assert_eq!(parts, &[moving_solids_file_name("moving", k as u32)]);
    }
    // Frames 0-2 and the checkpoint of frame 2, then the resumed rest.
    let part = without_last_frame_resumed(whole.path(), 3);
    let names = [
        frame_file_name("moving", 3),
        moving_solids_file_name("moving", 3),
        "moving.pvd".to_string(),
    ];
    assert_same_files(whole.path(), part.path(), &names);
}

#[test]
fn the_coarse_spheric_dam_break_reaches_the_box_when_the_experiment_did() {
    use sparsph::measure::spheric;
    use sparsph::probes::ProbeTable;
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/spheric_test2.toml");
    // 0.6 s, the scene's probes read every 2 ms.
    let overrides = ["spacing=0.05", "frames=13", "probe_interval=0.002"].map(String::from);
    let scene = Scene::from_file(std::path::Path::new(path), &overrides).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let settings = RunSettings {
        checkpoint_every: 0,
        ..RunSettings::default()
    };
    run(&scene, dir.path(), &settings, |_, _| {}).unwrap();
    let table =
        ProbeTable::read(&dir.path().join(sparsph::run::probes_file_name(&scene.name))).unwrap();
    let samples = spheric::samples(&table).unwrap();
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/spheric_test2.csv"
    ))
    .unwrap();
    let experiment = spheric::parse_experiment(&text).unwrap();
    // The water front reaches P1 (the box face's lowest sensor).
    let arrival = samples
        .iter()
        .find(|s| s.pressure[0] > 500.0)
        .map(|s| s.time)
        .expect("the water never reached the box");
    let measured = experiment.iter().find(|r| r.1[0] > 500.0).unwrap().0;
    println!("P1 wet at {arrival:.3} s, in the experiment at {measured:.3} s");
    // The sensor reads 0 while it is dry, and its moving average after.
    let dry = samples.iter().filter(|s| s.time < arrival - 0.05);
    assert!(dry.clone().count() > 100 && dry.clone().all(|s| s.pressure[0] == 0.0));
    assert!(samples.iter().any(|s| s.filtered[0] > 500.0));
    // At this coarse spacing the arrival moves by 10 ms with the order of
    // the sums (0.414, 0.420 and 0.424 s with the particles of a cell in
    // the earlier stable order, reversed id order and id order, read from a
    // copy with refreshed densities; 0.426 s as the scene's probe reads it,
    // with the densities of the step's start and the dry rule).
    assert!(
        (arrival - measured).abs() < 0.04,
        "{arrival} against {measured}"
    );
    // H4, in the reservoir, has started to fall from 0.55 m as measured.
    let figures = spheric::compare(&samples, &experiment);
    println!("H2, H4 MAE over 0.6 s: {:?}", figures.height_mae);
    assert!(
        figures.height_mae[1] < 0.03,
        "H4 MAE {}",
        figures.height_mae[1]
    );
    let h4 = samples.last().unwrap().height[3];
    assert!((0.3..0.5).contains(&h4), "H4 at 0.6 s: {h4}");
}
