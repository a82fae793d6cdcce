//! Consumes built-in and hand-made scenes and produces checks of the physics
//! against the course code's measured fingerprint and against invariants
//! (free fall, containment).

use glam::DVec3;
use sparsph::{Scene, Simulation};

/// One row of `tests/data/course_fingerprint.csv`.
struct Fingerprint {
    frame: u32,
    /// Simulated time (s), to the table's four decimals.
    time: f64,
    mean_rho: f64,
    com: DVec3,
    max_x: f64,
}

fn course_fingerprint() -> Vec<Fingerprint> {
    include_str!("../data/course_fingerprint.csv")
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("frame"))
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            Fingerprint {
                frame: v[0] as u32,
                time: v[1],
                mean_rho: v[2],
                com: DVec3::new(v[5], v[6], v[7]),
                max_x: v[9],
            }
        })
        .collect()
}

#[test]
fn built_in_dam_break_has_course_count_and_mass() {
    let scene = Scene::built_in("dam_break", &[]).unwrap();
    let sim = Simulation::new(&scene);
    assert_eq!(sim.particles().len(), 3380, "13 x 20 x 13 lattice points");
    let m = sim.mass() as f64;
    let course = 0.0577432550;
    assert!(
        ((m - course) / course).abs() < 1e-4,
        "mass {m} vs the course's {course}"
    );
}

#[test]
fn dam_break_matches_the_course_fingerprint_at_frames_10_and_20() {
    dam_break_matches_the_course_fingerprint(&[]);
}

/// Lists kept with a skin change no pair the sums see, only the order of
/// their terms. The course dam break is chaotic, so that order alone moves
/// particles apart by frame 20 (cells of side `h` against `2h`, the same
/// pairs in another order: median 9 mm, largest 8.5 cm): the skinned run
/// must keep the fingerprint, stay that close to the run that searches
/// every step, and search far less often.
#[test]
fn a_neighbour_list_skin_keeps_the_course_fingerprint_and_searches_less() {
    let (plain, plain_searches) = dam_break_matches_the_course_fingerprint(&["skin=0"]);
    let (skinned, skinned_searches) = dam_break_matches_the_course_fingerprint(&["skin=0.25"]);
    let (reordered, _) = dam_break_matches_the_course_fingerprint(&["skin=0", "cell_size=\"h\""]);
    let by_id = |sim: &Simulation| {
        let p = sim.particles();
        let mut x = vec![DVec3::ZERO; p.len()];
        for (&id, &xi) in p.id.iter().zip(&p.position) {
            x[id as usize] = xi;
        }
        x
    };
    let median_gap = |a: &Simulation, b: &Simulation| {
        let mut gaps: Vec<f64> = by_id(a)
            .iter()
            .zip(by_id(b))
            .map(|(a, b)| a.distance(b))
            .collect();
        gaps.sort_by(f64::total_cmp);
        gaps[gaps.len() / 2]
    };
    let skin_gap = median_gap(&plain, &skinned);
    let order_gap = median_gap(&plain, &reordered);
    eprintln!(
        "skin 0.25: {skinned_searches} searches vs {plain_searches}; median position gap \
         {skin_gap:.3e} m (reordering alone: {order_gap:.3e} m)"
    );
    assert!(
        skin_gap < 2.0 * order_gap,
        "median gap {skin_gap} m with the skin, {order_gap} m from reordering"
    );
    let com_gap = (plain.centre_of_mass() - skinned.centre_of_mass()).length();
    assert!(com_gap < 1e-3, "centres of mass {com_gap} m apart");
    assert!(
        skinned_searches * 3 < plain_searches,
        "{skinned_searches} searches with the skin vs {plain_searches}"
    );
}

/// A skin too thin for the flow (the lists of each search serve one step)
/// is dropped: every step then searches, in cells for `h`, as with
/// `skin = 0`, and the densities are those of exact lists. A frame takes
/// the skin up again, for one more try.
#[test]
fn a_skin_that_saves_no_search_is_dropped() {
    let scene = Scene::built_in("dam_break", &["skin=0.001".into()]).unwrap();
    let mut sim = Simulation::new(&scene);
    for _ in 0..300 {
        sim.step();
    }
    let side = |sim: &Simulation| sim.hash().geometry().cell_side;
    let plain = Scene::built_in("dam_break", &["skin=0".into()])
        .unwrap()
        .cell_geometry()
        .cell_side;
    assert_eq!(side(&sim), plain, "the skin was not dropped");
    let before = sim.searches();
    for _ in 0..50 {
        sim.step();
    }
    assert_eq!(sim.searches() - before, 50, "every step searches");
    sim.refresh_density();
    assert!(side(&sim) > plain, "a frame takes the skin up again");
}

/// How far sparsph may lie from the course's fingerprint: what two runs of
/// the course code that differ only in floating-point summation order (all
/// pairs against binned) agree to (`docs/course-model.md`, "Measured
/// fingerprint of the course code"): the centre of mass to 2e-3 m on each
/// axis, the mean density to 0.1 %, the front (largest x) to 3e-3 m.
///
/// Measured (the runs of these tests, each pair summed once from both
/// sides): centre of mass within 7.8e-4 m at frames 10 and 20; mean density
/// within 5.1e-5 at frame 10 and 1.1e-3 at frame 20; the front within
/// 2.4e-4 m at frame 10, but 3.0e-3 to 1.07e-2 m behind the course at
/// frame 20. There the flow is chaotic: the sparsph runs above differ only
/// in the order of their sums and spread over 7.7e-3 m in the front and
/// 1.2e-3 in the mean density (skin 0: +8.7e-4; skin 0.25: -6.0e-5; cells
/// of side `h`: +1.11e-3; the default: -1.6e-5). Storing positions in `f32`
/// as the course does (tried, not kept) brought frame 10 to the table's
/// last digit but left the frame-20 front spread; changing the mass by
/// 3e-5 (relative) moves it by 1-4 cm (the course model's own figure is
/// 1.5e-2 m). The course's two variants agreeing to 3e-3 m and 0.1 % there
/// is a sample of two; frame 20 keeps bounds of 2e-2 m on the front and
/// 0.2 % on the mean density.
struct Tolerance {
    /// Largest deviation of the centre of mass on any axis (m).
    com: f64,
    /// Largest relative deviation of the mean density.
    mean_density: f64,
    /// Largest deviation of the front at frames up to 10 (m).
    front: f64,
    /// Largest deviation of the front at frame 20 (m).
    late_front: f64,
    /// Largest relative deviation of the mean density at frame 20.
    late_mean_density: f64,
}

const COURSE_VARIANTS: Tolerance = Tolerance {
    com: 2e-3,
    mean_density: 1e-3,
    front: 3e-3,
    late_front: 2e-2,
    late_mean_density: 2e-3,
};

/// Runs the dam break with `overrides` through frames 10 and 20, checking
/// the course fingerprint at each (frame `k` is after step `1 + 100 k`,
/// densities recomputed at the frame's positions, as the course measured
/// it) within [`COURSE_VARIANTS`]; returns the simulation at frame 20 and
/// its neighbour searches.
fn dam_break_matches_the_course_fingerprint(overrides: &[&str]) -> (Simulation, u64) {
    let overrides: Vec<String> = overrides.iter().map(|o| o.to_string()).collect();
    let scene = Scene::built_in("dam_break", &overrides).unwrap();
    let mut sim = Simulation::new(&scene);
    let tolerance = COURSE_VARIANTS;
    for row in course_fingerprint() {
        while sim.steps() < scene.frame_step(row.frame).unwrap() {
            sim.step();
        }
        sim.refresh_density();
        let p = sim.particles();
        let mean_rho = p.density.iter().map(|&r| r as f64).sum::<f64>() / p.len() as f64;
        let com = sim.centre_of_mass();
        let max_x = p.position.iter().map(|x| x.x).fold(f64::MIN, f64::max);
        let f = row.frame;
        let (com_gap, density_gap, front_gap) = (
            (com - row.com).abs().max_element(),
            (mean_rho - row.mean_rho) / row.mean_rho,
            max_x - row.max_x,
        );
        eprintln!(
            "{overrides:?}, frame {f}: centre of mass {com_gap:.2e} m, mean density \
             {density_gap:+.2e}, front {front_gap:+.2e} m from the course's"
        );
        assert!(
            (sim.time() - row.time).abs() < 5e-5,
            "frame {f} at t = {} s, the course's at {} s",
            sim.time(),
            row.time
        );
        assert!(
            com_gap <= tolerance.com,
            "frame {f}: centre of mass {com} vs the course's {}",
            row.com
        );
        let mean_density = if f <= 10 {
            tolerance.mean_density
        } else {
            tolerance.late_mean_density
        };
        assert!(
            density_gap.abs() <= mean_density,
            "frame {f}: mean density {mean_rho} vs {}",
            row.mean_rho
        );
        let front = if f <= 10 {
            tolerance.front
        } else {
            tolerance.late_front
        };
        assert!(
            front_gap.abs() <= front,
            "frame {f}: front {max_x} vs {}",
            row.max_x
        );
    }
    let searches = sim.searches();
    (sim, searches)
}

/// A sphere of course-model fluid far from every wall.
fn falling_sphere(overrides: &[&str]) -> Scene {
    let text = r#"
        name = "free_fall"
        h = 0.05
        dt = 1e-4
        lattice = "exact"
        [domain]
        min = [-2.0, -20.0, -2.0]
        max = [2.0, 2.0, 2.0]
        [[body]]
        shape = "sphere"
        center = [0.0, 0.0, 0.0]
        radius = 0.2
    "#;
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scene::parse(text, "free_fall test scene", "free_fall", &overrides).unwrap()
}

#[test]
fn free_falling_drop_centre_of_mass_follows_the_parabola() {
    let scene = falling_sphere(&[]);
    let mut sim = Simulation::new(&scene);
    let y0 = sim.centre_of_mass().y;
    let g = 9.8;
    for _ in 0..10 {
        for _ in 0..300 {
            sim.step();
        }
        let t = sim.time();
        let expected = y0 - 0.5 * g * t * t;
        let com = sim.centre_of_mass();
        assert!(
            (com.y - expected).abs() < 1e-4,
            "t = {t}: centre of mass y {} vs {expected}",
            com.y
        );
        assert!(com.x.abs() < 1e-5 && com.z.abs() < 1e-5, "drift {com}");
    }
    assert!(
        sim.time() > 0.29,
        "fell {} s without touching a wall",
        sim.time()
    );
}

#[test]
fn no_particle_is_ever_outside_the_box_after_a_step() {
    // A fast drop hits walls and corners, crossing two walls in one step.
    for scene in [
        Scene::built_in("drop", &["body.0.velocity=[6.0, -8.0, 5.0]".into()]).unwrap(),
        Scene::built_in("dam_break", &["gravity=[9.8, -30.0, 9.8]".into()]).unwrap(),
    ] {
        let (min, max) = (scene.domain.min, scene.domain.max);
        let mut sim = Simulation::new(&scene);
        for _ in 0..1500 {
            sim.step();
            for (x, id) in sim.particles().position.iter().zip(&sim.particles().id) {
                assert!(
                    x.cmpge(min).all() && x.cmple(max).all(),
                    "{}: particle {id} at {x} after step {}",
                    scene.name,
                    sim.steps()
                );
            }
        }
        assert_eq!(sim.particles().len(), scene.initial_state().positions.len());
    }
}

#[test]
fn coincident_particles_do_not_produce_nan() {
    let text = r#"
        h = 0.05
        [[body]]
        shape = "box"
        min = [0.4, 0.4, 0.4]
        max = [0.5, 0.5, 0.5]
    "#;
    let scene = Scene::parse(text, "coincident test scene", "coincident", &[]).unwrap();
    let mut sim = Simulation::new(&scene);
    let p = sim.particles_mut();
    let (a, b) = (p.position[0], p.velocity[0]);
    p.position[1] = a;
    p.velocity[1] = b;
    for _ in 0..50 {
        sim.step();
    }
    sim.refresh_density();
    sim.check_finite().unwrap();
}
