//! Consumes drops with surface tension and produces checks of the cohesion
//! against analytic results: Laplace's pressure, a cube relaxing to a
//! sphere, Rayleigh's oscillation period, contact angles against adhesion,
//! conserved momentum; and the refusals of bad surface tension input.

use sparsph::Simulation;
use sparsph::measure::droplet;
use sparsph::scene::Scene;

const SIGMA: f64 = 0.0728;
const RHO0: f64 = 1000.0;

/// A `wcsph` drop of radius `radius` (m) at spacing `spacing` without
/// gravity, in a closed box far larger than it.
fn free_drop(radius: f64, spacing: f64, extra: &str) -> Scene {
    let side = 4.0 * radius;
    let text = format!(
        r#"
model = "wcsph"
spacing = {spacing}
lattice = "staggered"
dt = "auto"
c0 = 5.0
alpha = 0.5
gravity = [0.0, 0.0, 0.0]
surface_tension = {SIGMA}
frames = 2
frame_interval = 0.1
{extra}
[domain]
min = [{lo}, {lo}, {lo}]
max = [{side}, {side}, {side}]
walls = "open"
[[body]]
shape = "sphere"
center = [0.0, 0.0, 0.0]
radius = {radius}
"#,
        lo = -side
    );
    Scene::parse(&text, "drop.toml", "drop", &[]).unwrap()
}

#[test]
#[ignore]
fn laplace_probe() {
    for (radius, until) in [(0.004, 0.3), (0.008, 0.6), (0.016, 0.6)] {
        let spacing = 0.001;
        let scene = free_drop(radius, spacing, "");
        let mut sim = Simulation::new(&scene);
        let n = sim.particles().len();
        let volume = n as f64 * sim.mass() as f64 / RHO0;
        let r_eq = droplet::equivalent_radius(n, sim.mass() as f64 / RHO0);
        let mut t = 0.0;
        while t < until {
            t += 0.05;
            while sim.time() < t {
                sim.step_until(t);
            }
            sim.refresh_density();
            let p = sim.pressures();
            let core = droplet::core_pressure(&sim.particles().position, &p, 0.5 * r_eq);
            let pos = &sim.particles().position;
            let c = droplet::centre(pos);
            let rms = (pos.iter().map(|x| x.distance_squared(c)).sum::<f64>() / pos.len() as f64).sqrt();
            let rho_max = sim.particles().density.iter().cloned().fold(0.0f32, f32::max);
            println!(
                "R {radius} t {t:.2} n {} steps {} rms/Req {:.4} rho_max {rho_max:.1} core p {core:.3} laplace {:.3} ratio {:.3} sph {:.4} vmax {:.4}",
                sim.particles().len(), sim.steps(), rms / r_eq,
                2.0 * SIGMA / r_eq,
                core / (2.0 * SIGMA / r_eq),
                droplet::sphericity(&sim.particles().position),
                sim.max_speed()
            );
        }
        let _ = volume;
    }
}
