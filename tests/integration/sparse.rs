//! Consumes sparse scenes (droplets in huge domains, open sides, the Martin
//! & Moyce column) and produces checks that keys are 64-bit where the
//! domain fits them and 128-bit beyond, that a domain beyond 128-bit keys
//! (or beyond asked-for 64-bit ones) is refused, that position precision does not depend on where a
//! droplet is, and that mass, momentum and shape behave as physics
//! requires. (That memory does not grow with the domain is counted in
//! `tests/memory.rs`.)

use glam::DVec3;
use sparsph::hash::KeyWidth;
use sparsph::measure::surge_front;
use sparsph::run::advance_to_frame;
use sparsph::{Scene, Simulation};

/// Droplets of radius 0.03 m near `offset`, in a cube domain of side
/// `side` (m) centred on the origin, falling freely (nothing within reach
/// during the tests). The spacing is 2^-7 m, so that domain corners and
/// offsets that are whole metres are lattice points and moving the droplets
/// moves their lattice with them.
fn droplets(side: f64, offset: DVec3) -> Scene {
    droplets_of(side, offset, Resolution::CENTIMETRE)
}

/// The resolution of [`droplets_of`]: `h`, spacing and droplet radius (m),
/// time step (s), and the droplets' downward speed (m/s).
struct Resolution {
    h: f64,
    spacing: f64,
    radius: f64,
    dt: f64,
    fall: f64,
}

impl Resolution {
    /// Droplets of radius 0.03 m at `h = 0.01`.
    const CENTIMETRE: Resolution = Resolution {
        h: 0.01,
        spacing: 0.0078125,
        radius: 0.03,
        dt: 1e-4,
        fall: 0.0,
    };
    /// Raindrops of radius 0.5 mm at `h = 2e-4` (spacing 2^-13 m), falling
    /// at 1 m/s: 5 km hold 1.25e7 cells of side `2h`, beyond 64-bit keys.
    const RAINDROP: Resolution = Resolution {
        h: 2e-4,
        spacing: 0.0001220703125,
        radius: 5e-4,
        dt: 2e-6,
        fall: 1.0,
    };
}

/// Droplets near `offset` in a cube domain of side `side` (m) centred on
/// the origin, at resolution `r` (see [`droplets`]).
fn droplets_of(side: f64, offset: DVec3, r: Resolution) -> Scene {
    let half = 0.5 * side;
    let mut text = format!(
        "name = \"droplets\"\nh = {}\nspacing = {}\ndt = {}\nlattice = \"exact\"\n\
         [domain]\nmin = [{}, {}, {}]\nmax = [{}, {}, {}]\nwalls = \"open\"\n",
        r.h, r.spacing, r.dt, -half, -half, -half, half, half, half
    );
    let scale = r.radius / 0.03;
    for (i, c) in [
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.5, 0.3, -2.0),
        DVec3::new(-3.0, 1.0, 2.5),
        DVec3::new(2.0, -1.0, 3.0),
    ]
    .iter()
    .enumerate()
    {
        let c = *c * scale + offset;
        text += &format!(
            "[[body]]\nshape = \"sphere\"\ncenter = [{}, {}, {}]\nradius = {}\n\
             velocity = [{}, {}, 0.0]\n",
            c.x,
            c.y,
            c.z,
            r.radius,
            0.1 * i as f64,
            -r.fall
        );
    }
    Scene::parse(&text, "droplets test scene", "droplets", &[]).unwrap()
}

/// A scene with one sphere in a domain `height` (m) high, at `h = 0.01`
/// (cells of 0.02 m), with `extra` lines after `h`.
fn tall(height: f64, extra: &str) -> String {
    format!(
        "h = 0.01\nlattice = \"exact\"\n{extra}[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [1.0, {height}, 1.0]\n\
         [[body]]\nshape = \"sphere\"\ncenter = [0.5, 0.5, 0.5]\nradius = 0.1\n"
    )
}

#[test]
fn domain_beyond_the_128_bit_key_range_is_refused_naming_axis_and_limit() {
    // 10^8 m of cells of 0.02 m: 5e9 cells, beyond 2^31 + 1.
    let err = Scene::parse(&tall(1e8, ""), "huge.toml", "huge", &[])
        .unwrap_err()
        .to_string();
    assert!(err.starts_with("huge.toml:3:1"), "{err}");
    assert!(err.contains("axis y"), "{err}");
    assert!(err.contains("128-bit keys"), "{err}");
    assert!(err.contains("2147483649 cells per axis"), "{err}");
}

#[test]
fn domain_beyond_64_bit_keys_is_refused_when_64_bit_keys_are_asked_for() {
    // 60 km of cells of 0.02 m: 3e6 cells, beyond 2^21 - 2.
    for asked in ["\"64\"", "64"] {
        let text = tall(60_000.0, &format!("[hash]\nkey = {asked}\n"));
        let err = Scene::parse(&text, "wide.toml", "wide", &[])
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("wide.toml:5:1"), "{err}");
        assert!(err.contains("axis y"), "{err}");
        assert!(
            err.contains("64-bit keys hold 2097152 cells per axis"),
            "{err}"
        );
    }
    let err = Scene::parse(&tall(1.0, "[hash]\nkey = 96\n"), "odd.toml", "odd", &[])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("`hash.key` must be \"auto\", \"64\" or \"128\", got 96"),
        "{err}"
    );
}

#[test]
fn keys_are_64_bit_where_the_domain_fits_them_and_128_bit_beyond() {
    let parse = |height: f64, extra: &str, set: &[&str]| {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        Scene::parse(&tall(height, extra), "t.toml", "t", &set)
            .unwrap()
            .key
    };
    assert_eq!(parse(40_000.0, "", &[]), KeyWidth::Narrow);
    assert_eq!(parse(60_000.0, "", &[]), KeyWidth::Wide);
    assert_eq!(parse(1.0, "[hash]\nkey = \"128\"\n", &[]), KeyWidth::Wide);
    assert_eq!(parse(1.0, "", &["hash.key=128"]), KeyWidth::Wide);
    assert_eq!(
        parse(60_000.0, "[hash]\nkey = \"auto\"\n", &[]),
        KeyWidth::Wide
    );
}

/// Largest distance between the displacements (from the start) of the
/// same particle in two runs.
fn displacement_gap(a: &Simulation, a0: &[DVec3], b: &Simulation, b0: &[DVec3]) -> f64 {
    let by_id = |s: &Simulation, start: &[DVec3]| {
        let mut d = vec![DVec3::ZERO; start.len()];
        for (x, &id) in s.particles().position.iter().zip(&s.particles().id) {
            d[id as usize] = *x - start[id as usize];
        }
        d
    };
    let (da, db) = (by_id(a, a0), by_id(b, b0));
    da.iter()
        .zip(&db)
        .map(|(x, y)| x.distance(*y))
        .fold(0.0, f64::max)
}

fn start_by_id(s: &Simulation) -> Vec<DVec3> {
    let mut x = vec![DVec3::ZERO; s.particles().len()];
    for (p, &id) in s.particles().position.iter().zip(&s.particles().id) {
        x[id as usize] = *p;
    }
    x
}

/// How far apart the same fall may end near the origin and 5 km away (m).
///
/// Positions are `f64`: 5 km out one ulp is 9.1e-13 m, and a step rounds
/// each position once (`x += vh dt`), so 1000 steps drift the centre of mass
/// by at most about 1e-9 m; 1e-8 m bounds that with room. (`f32` positions
/// would be rounded by up to 2.4e-4 m 5 km out, and a step of 1e-4 m would
/// not move them at all.)
const COM_TOLERANCE: f64 = 1e-8;

/// The same for single particles over the first 50 steps (m). The course
/// model is chaotic at particle level: a difference of one ulp grows by
/// about e every 15 steps (measured: 4e-8 m after 50 steps, 2e-3 m after
/// 250, whatever caused it: the droplet's place, or which cell boundary its
/// particles straddle, which changes the order of the sums). So single
/// particles are compared while round-off is still round-off.
const PARTICLE_TOLERANCE: f64 = 1e-6;

#[test]
fn droplet_falls_the_same_near_the_origin_and_5_km_away() {
    let near = droplets(10_000.0, DVec3::ZERO);
    let far = droplets(10_000.0, DVec3::new(4000.0, 2500.0, -3000.0));
    let (mut a, mut b) = (Simulation::new(&near), Simulation::new(&far));
    assert_eq!(a.particles().len(), b.particles().len(), "same lattice");
    let (a0, b0) = (start_by_id(&a), start_by_id(&b));
    let (ca, cb) = (a.centre_of_mass(), b.centre_of_mass());
    for step in 1..=1000 {
        a.step();
        b.step();
        if step == 50 {
            let gap = displacement_gap(&a, &a0, &b, &b0);
            assert!(
                gap < PARTICLE_TOLERANCE,
                "particles differ by {gap} m after 50 steps"
            );
        }
    }
    let fell = a.centre_of_mass() - ca;
    let gap = (fell - (b.centre_of_mass() - cb)).length();
    assert!(gap < COM_TOLERANCE, "centres of mass differ by {gap} m");
    assert!(
        fell.length() > 0.04,
        "fell {fell}: the comparison means something"
    );
    // f32 absolute positions could not pass: 5 km out their ulp is 2.4e-4 m,
    // so the 1e-4 m a droplet falls in the first steps would be lost.
    let x = b0[0].as_vec3();
    assert_eq!(x + glam::Vec3::splat(1e-4), x, "f32 cannot take the step");
}

#[test]
fn raindrop_falls_the_same_near_the_origin_and_5_km_away_with_128_bit_keys() {
    let near = droplets_of(10_000.0, DVec3::ZERO, Resolution::RAINDROP);
    let far = droplets_of(
        10_000.0,
        DVec3::new(4000.0, 2500.0, -3000.0),
        Resolution::RAINDROP,
    );
    let (mut a, mut b) = (Simulation::new(&near), Simulation::new(&far));
    assert_eq!(a.hash().geometry().key, KeyWidth::Wide);
    assert_eq!(b.hash().geometry().key, KeyWidth::Wide);
    assert_eq!(a.particles().len(), b.particles().len(), "same lattice");
    let (a0, b0) = (start_by_id(&a), start_by_id(&b));
    let (ca, cb) = (a.centre_of_mass(), b.centre_of_mass());
    for step in 1..=500 {
        a.step();
        b.step();
        if step == 50 {
            // 5 km out an ulp is 7.5e-9 spacings, 64 times the share it is
            // of the centimetre droplets' spacing, and the round-off grows
            // alike: 2.1e-8 m after 50 steps (1.7e-4 spacings).
            let gap = displacement_gap(&a, &a0, &b, &b0);
            assert!(gap < 1e-7, "particles differ by {gap} m after 50 steps");
        }
    }
    let fell = a.centre_of_mass() - ca;
    let gap = (fell - (b.centre_of_mass() - cb)).length();
    assert!(gap < COM_TOLERANCE, "centres of mass differ by {gap} m");
    assert!(
        fell.y < -9e-4,
        "fell {fell}: the comparison means something"
    );
}

#[test]
fn free_fall_keeps_momentum_and_centre_of_mass_until_impact() {
    let scene = droplets(100.0, DVec3::ZERO);
    let mut sim = Simulation::new(&scene);
    let m_total = sim.mass() as f64 * sim.particles().len() as f64;
    let p0 = sim.momentum();
    let com0 = sim.centre_of_mass();
    let v_com0 = p0 / m_total;
    let g = scene.gravity;
    for _ in 0..8 {
        for _ in 0..250 {
            sim.step();
        }
        let t = sim.time();
        let expected = p0 + m_total * g * t;
        let dp = (sim.momentum() - expected).length() / (m_total * g.length() * t);
        assert!(
            dp < 1e-4,
            "t = {t}: momentum off by {dp} of the gravity impulse"
        );
        let com = sim.centre_of_mass();
        let com_expected = com0 + v_com0 * t + 0.5 * g * t * t;
        assert!(
            (com - com_expected).length() < 1e-4,
            "t = {t}: {com} vs {com_expected}"
        );
    }
    assert_eq!(sim.removed(), 0);
}

#[test]
fn particles_leaving_through_open_sides_are_counted_and_the_rest_kept() {
    // A jet thrown sideways out of a small box with open sides.
    let text = "name = \"jet\"\nh = 0.05\ndt = 1e-4\nlattice = \"exact\"\n\
                [domain]\nmin = [0.0, 0.0, 0.0]\nmax = [1.0, 1.0, 1.0]\n\
                [domain.walls]\ndefault = \"open\"\ny_min = \"reflect\"\n\
                [[body]]\nshape = \"cylinder\"\ncenter = [0.7, 0.5, 0.5]\naxis = \"x\"\n\
                radius = 0.1\nlength = 0.4\nvelocity = [5.0, 0.0, 0.0]\n";
    let scene = Scene::parse(text, "jet test scene", "jet", &[]).unwrap();
    let mut sim = Simulation::new(&scene);
    let initial = sim.particles().len() as u64;
    let mass = sim.mass();
    for _ in 0..1000 {
        sim.step();
        assert_eq!(sim.particles().len() as u64 + sim.removed(), initial);
        assert_eq!(sim.mass(), mass, "every particle keeps its mass");
    }
    assert!(
        sim.removed() > initial / 2,
        "removed {} of {initial}",
        sim.removed()
    );
    assert!(!sim.particles().is_empty());
    let (lo, hi) = (scene.domain.min, scene.domain.max);
    for x in &sim.particles().position {
        assert!(x.cmpge(lo).all() && x.cmple(hi).all(), "{x} kept outside");
    }
}

#[test]
fn martin_moyce_course_run_stays_below_the_dry_bed_bound() {
    let scene = Scene::from_file(
        std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenes/martin_moyce.toml"
        )),
        &["frames=33".into()],
    )
    .unwrap();
    let a = 0.05715;
    let g = 9.8;
    let mut sim = Simulation::new(&scene);
    let mut fronts = Vec::new();
    for frame in 1..scene.frames {
        advance_to_frame(&mut sim, &scene, frame);
        let t = sim.time();
        let front = surge_front(
            &sim.particles().position,
            scene.spacing,
            0.0,
            2.0 * scene.spacing,
            0,
        )
        .expect("fluid on the floor");
        let z = front / a;
        let tt = t * (2.0 * g / a).sqrt();
        assert!(
            z <= 1.0 + 2.0 * tt,
            "T = {tt:.3}: Z = {z:.3} beats the dry-bed bound"
        );
        fronts.push(z);
    }
    assert!(
        fronts.last().unwrap() > &1.5,
        "the column collapsed: {fronts:?}"
    );
}
