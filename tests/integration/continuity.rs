//! Consumes `wcsph` scenes with `density = "continuity"` and produces
//! checks of the continuity density: its rate against the analytic
//! compression, the diffusion smoothing a density bump, a start at rest
//! density, and a run resumed from a checkpoint continuing bit for bit.

use super::resumed::{assert_same_files, without_last_frame_resumed};
use glam::DVec3;
use sparsph::kernel::{Kernel, WendlandKernel};
use sparsph::run::{RunSettings, frame_file_name, run};
use sparsph::{Scene, Simulation};

/// A cube of 16^3 particles at rest density in zero gravity, far from the
/// domain's (open) sides.
fn cube(diffusion: f64) -> Scene {
    let text = format!(
        r#"
        name = "cube"
        model = "wcsph"
        density = "continuity"
        density_diffusion = {diffusion}
        spacing = 0.01
        lattice = "staggered"
        c0 = 20.0
        dt = 1e-5
        gravity = [0.0, 0.0, 0.0]
        [domain]
        min = [-1.0, -1.0, -1.0]
        max = [1.0, 1.0, 1.0]
        walls = "open"
        [[body]]
        shape = "box"
        min = [0.0, 0.0, 0.0]
        max = [0.16, 0.16, 0.16]
    "#
    );
    Scene::parse(&text, "cube.toml", "cube", &[]).unwrap()
}

/// The particles more than `margin` (m) inside the cube.
fn interior(sim: &Simulation, margin: f64) -> Vec<usize> {
    let p = &sim.particles().position;
    (0..p.len())
        .filter(|&i| (0..3).all(|a| p[i][a] > margin && p[i][a] < 0.16 - margin))
        .collect()
}

#[test]
fn the_continuity_density_starts_at_rest_density_inside_and_at_its_surface() {
    let sim = Simulation::new(&cube(0.1));
    let rho = &sim.particles().density;
    // Inside, the summation gives rho0 on the lattice; at the surface, where
    // the summation misses the mass beyond, the start is held at rho0.
    assert!(
        rho.iter().all(|&r| (r - 1000.0).abs() < 0.05),
        "{:?}",
        rho.iter().fold(0.0f32, |a, &b| a.max(b))
    );
}

#[test]
fn a_uniform_compression_raises_the_density_at_three_rho0_epsilon() {
    let scene = cube(0.0);
    let mut sim = Simulation::new(&scene);
    let epsilon = 0.5; // 1/s
    let centre = DVec3::splat(0.08);
    {
        let p = sim.particles_mut();
        for (v, x) in p.velocity.iter_mut().zip(&p.position) {
            *v = (-epsilon * (*x - centre)).as_vec3();
        }
        p.half_velocity.clone_from(&p.velocity);
    }
    let before: Vec<(u32, f32)> = ids_and_densities(&sim);
    sim.step();
    let dt = 1e-5;
    let expected = 3.0 * epsilon * 1000.0 * dt;
    let after: std::collections::HashMap<u32, f32> = ids_and_densities(&sim).into_iter().collect();
    let inside = interior(&sim, 0.045);
    assert!(inside.len() > 100);
    // The discrete divergence carries the kernel gradient's normalisation
    // on the lattice, `lambda` (0.95 for Wendland C2 at H = 2 spacings).
    let lambda = WendlandKernel::new(scene.support_radius as f32).lattice_gradient(scene.spacing);
    let ids = &sim.particles().id;
    for &i in &inside {
        let id = ids[i];
        let rho0 = before.iter().find(|b| b.0 == id).unwrap().1;
        let ratio = (after[&id] - rho0) as f64 / (expected * lambda);
        // A density of 1000 in f32 resolves 6e-5 of the 0.015 change.
        assert!(
            (ratio - 1.0).abs() < 0.01,
            "particle {id}: {ratio} of lambda = {lambda}"
        );
    }
}

fn ids_and_densities(sim: &Simulation) -> Vec<(u32, f32)> {
    let p = sim.particles();
    p.id.iter()
        .copied()
        .zip(p.density.iter().copied())
        .collect()
}

#[test]
fn the_density_diffusion_spreads_a_bump_into_its_neighbours() {
    for (delta, spreads) in [(0.1, true), (0.0, false)] {
        let mut sim = Simulation::new(&cube(delta));
        let inside = interior(&sim, 0.07);
        let bump = inside[0];
        let id = sim.particles().id[bump];
        sim.particles_mut().density[bump] = 1010.0;
        sim.step();
        let p = sim.particles();
        let at = p.id.iter().position(|&i| i == id).unwrap();
        let x = p.position[at];
        let raised = p
            .position
            .iter()
            .zip(&p.density)
            .filter(|(y, rho)| y.distance(x) < 0.015 && y.distance(x) > 0.0 && **rho > 1000.0001)
            .count();
        assert_eq!(
            p.density[at] < 1009.99,
            spreads,
            "delta {delta}: {}",
            p.density[at]
        );
        assert_eq!(
            raised > 0,
            spreads,
            "delta {delta}: {raised} neighbours raised"
        );
        assert!(p.velocity.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn a_continuity_run_with_an_emitter_and_a_solid_resumes_to_identical_frames() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/jet.toml");
    let sets = ["density=\"continuity\"", "frames=4"].map(String::from);
    let scene = Scene::from_file(std::path::Path::new(path), &sets).unwrap();
    let whole = tempfile::tempdir().unwrap();
    let settings = RunSettings {
        checkpoint_every: 1,
        ..RunSettings::default()
    };
    run(&scene, whole.path(), &settings, |_, _| {}).unwrap();
    let part = without_last_frame_resumed(whole.path(), 3);
    assert_same_files(
        whole.path(),
        part.path(),
        &[frame_file_name(&scene.name, 3)],
    );
}
