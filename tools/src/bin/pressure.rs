//! Consumes the shipped hydrostatic, funnel and Martin & Moyce scenes and
//! `tests/data/submerged_box.toml`, with `--set` overrides applied to all,
//! and produces the static and slow-flow pressure checks of `wcsph`: the
//! floor's pressure against the weight above it and its drift, the noise of
//! the pressure within a layer at rest, a submerged box's top against
//! `rho0 g d`, the funnel's fastest particle against free fall, and Martin
//! & Moyce's front and height; one row of figures per run.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Parser;
use glam::DVec3;
use sparsph::Simulation;
use sparsph::kernel::{Kernel, WendlandKernel};
use sparsph::measure::{Curve, column_collapse, deviation, pressure_at};
use sparsph::scene::Scene;

/// Pressure checks of `wcsph` at rest and in slow flow.
#[derive(Parser)]
#[command(
    about,
    after_help = "Example:\n  cargo run --release -p sparsph-tools --bin pressure -- \
                  --set density=summation"
)]
struct Args {
    /// Folder of the shipped scenes.
    #[arg(long, default_value = "scenes")]
    scenes: PathBuf,
    /// Folder of the test data (the submerged box, Martin & Moyce's tables).
    #[arg(long, default_value = "tests/data")]
    data: PathBuf,
    /// Simulated time of the hydrostatic column (s).
    #[arg(long, default_value_t = 10.0)]
    settle: f64,
    /// `key=value` overrides applied to every scene, as `sparsph run --set`.
    #[arg(long = "set")]
    overrides: Vec<String>,
    /// Checks to run, of `hydrostatic`, `box`, `funnel`, `martin-moyce`.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "hydrostatic,box,funnel,martin-moyce"
    )]
    checks: Vec<String>,
}

fn load(path: &Path, overrides: &[String]) -> anyhow::Result<Scene> {
    Ok(Scene::from_file(path, overrides)?)
}

/// Advances `sim` to `t` as a run does and refreshes its densities.
fn advance(sim: &mut Simulation, t: f64) -> anyhow::Result<()> {
    while sim.time() < t {
        sim.step_until(t);
    }
    sim.refresh_density();
    sim.check_physical()?;
    Ok(())
}

/// The mean and standard deviation of `values`.
fn mean_std(values: &[f64]) -> (f64, f64) {
    let n = values.len().max(1) as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// The hydrostatic column: the floor's pressure in the middle (by
/// [`pressure_at`] at the floor) over the weight of the fluid per floor area,
/// early (1.5-2.5 s) and late (the last second), over `rho0 g d` (`d` from
/// the floor to the top of the highest particle's lattice cube), and the
/// pressure noise of the layer at half depth (standard deviation of its
/// particles' pressures away from the side walls, over `rho0 g d`),
/// averaged over the samples after 1.5 s.
fn hydrostatic(scene: &Scene, until: f64) -> anyhow::Result<String> {
    let mut sim = Simulation::new(scene);
    let (lo, hi) = (scene.domain.min, scene.domain.max);
    let g = scene.gravity.length();
    let area = (hi.x - lo.x) * (hi.z - lo.z);
    let mass = sim.particles().len() as f64 * sim.mass() as f64;
    let weight = mass * g / area;
    let depth = mass / (scene.rest_density * area);
    let kernel = WendlandKernel::new(scene.support_radius as f32);
    let floor = DVec3::new(0.5 * (lo.x + hi.x), lo.y, 0.5 * (lo.z + hi.z));
    let (mut early, mut late, mut noise) = (Vec::new(), Vec::new(), Vec::new());
    let mut by_head = Vec::new();
    let margin = 3.0 * scene.spacing;
    for k in 30..=(until / 0.05).round() as u32 {
        let t = k as f64 * 0.05;
        advance(&mut sim, t)?;
        let pressures = sim.pressures();
        // The depth: the top of the highest particle's lattice cube.
        let top = sim
            .particles()
            .position
            .iter()
            .map(|x| x.y)
            .fold(f64::MIN, f64::max);
        let head = scene.rest_density * g * (top + 0.5 * scene.spacing - lo.y);
        let reading = pressure_at(&sim, &kernel, scene.gravity, floor);
        by_head.push(reading / head);
        let reading = reading / weight;
        if t <= 2.5 {
            early.push(reading);
        }
        if t >= until - 1.0 {
            late.push(reading);
        }
        let layer: Vec<f64> = sim
            .particles()
            .position
            .iter()
            .zip(&pressures)
            .filter(|(x, _)| {
                (x.y - lo.y - 0.5 * depth).abs() < 0.5 * scene.spacing
                    && x.x > lo.x + margin
                    && x.x < hi.x - margin
            })
            .map(|(_, &p)| p as f64)
            .collect();
        noise.push(mean_std(&layer).1 / (scene.rest_density * g * depth));
    }
    let (early, late) = (mean_std(&early).0, mean_std(&late).0);
    Ok(format!(
        "floor / weight {early:.4} (1.5-2.5 s) {late:.4} (last 1 s), drift {:+.4}; floor / \
         rho0 g d {:.4}; layer noise {:.4}",
        late - early,
        mean_std(&by_head).0,
        mean_std(&noise).0
    ))
}

/// The submerged box: the fluid's pressure over its top (the mean of 35
/// points one to seven spacings in from its edges, half a spacing to 4.5
/// spacings deep in z) and beside it, over `rho0 g d`, averaged over 1-2 s.
fn submerged_box(scene: &Scene) -> anyhow::Result<String> {
    let mut sim = Simulation::new(scene);
    let kernel = WendlandKernel::new(scene.support_radius as f32);
    let probes: Vec<DVec3> = (0..7)
        .flat_map(|i| {
            (0..5).map(move |k| DVec3::new(0.12 + 0.01 * i as f64, 0.08, 0.005 + 0.01 * k as f64))
        })
        .collect();
    let (mut top, mut beside) = (Vec::new(), Vec::new());
    for k in 21..=40 {
        advance(&mut sim, k as f64 * 0.05)?;
        let at = |x: DVec3| pressure_at(&sim, &kernel, scene.gravity, x);
        top.push(probes.iter().map(|&x| at(x)).sum::<f64>() / probes.len() as f64);
        beside.push(probes.iter().map(|&x| at(x - DVec3::X * 0.1)).sum::<f64>() / 35.0);
    }
    let weight = scene.rest_density * scene.gravity.length() * (0.25 - 0.08);
    Ok(format!(
        "box top {:.4} beside {:.4}",
        mean_std(&top).0 / weight,
        mean_std(&beside).0 / weight
    ))
}

/// The funnel: the largest ratio, over its particles and frames, of a
/// particle's speed to the free-fall speed `sqrt(v0^2 + 2 g (y_top - y))`
/// from the top of the ball at its start.
fn funnel(scene: &Scene) -> anyhow::Result<String> {
    let mut sim = Simulation::new(scene);
    let up = -scene.gravity.normalize();
    let g = scene.gravity.length();
    let p = sim.particles();
    let top = p
        .position
        .iter()
        .map(|x| x.dot(up))
        .fold(f64::MIN, f64::max);
    let v0 = sim.max_speed() as f64;
    let (mut worst, mut at, mut fastest) = (0.0f64, 0.0, 0.0f64);
    for k in 1..=60 {
        let t = k as f64 * 0.02;
        advance(&mut sim, t)?;
        let p = sim.particles();
        for (x, v) in p.position.iter().zip(&p.velocity) {
            let fall = (v0 * v0 + 2.0 * g * (top - x.dot(up)).max(0.0)).sqrt();
            let ratio = v.length() as f64 / fall;
            fastest = fastest.max(v.length() as f64);
            if ratio > worst {
                (worst, at) = (ratio, t);
            }
        }
    }
    Ok(format!(
        "funnel fastest {fastest:.2} m/s, {worst:.3} x free fall (t = {at:.2} s)"
    ))
}

/// Martin & Moyce as `tests/integration/validation.rs` reads it.
fn martin_moyce(args: &Args) -> anyhow::Result<String> {
    let mut set = vec!["model=wcsph".to_string(), "frames=39".into()];
    set.extend(args.overrides.iter().cloned());
    let scene = load(&args.scenes.join("martin_moyce.toml"), &set)?;
    let table = |name: &str| -> anyhow::Result<Curve> {
        let path = args.data.join(name);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        Curve::parse_csv(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
    };
    let collapse = column_collapse(&scene, 0.05715, |_| true);
    let front = table("mm1952_n2_front_table2.csv")?;
    let height = table("mm1952_n2_height_table6.csv")?;
    let fmt = |d: Option<sparsph::measure::Deviation>| {
        d.map_or("-".into(), |d| format!("{:.4}/{:.4}", d.mean, d.max))
    };
    Ok(format!(
        "M&M front {} shifted {} height {}",
        fmt(deviation(&collapse.front, &front, 0.8..=3.0, 0.0, true)),
        fmt(deviation(&collapse.front, &front, 0.8..=3.0, 0.175, true)),
        fmt(deviation(&collapse.height, &height, 0.0..=2.45, 0.0, false)),
    ))
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let mut row = String::new();
    for check in &args.checks {
        let started = std::time::Instant::now();
        let figures = match check.as_str() {
            "hydrostatic" => {
                let mut set = args.overrides.clone();
                set.push(format!(
                    "frames={}",
                    (args.settle / 0.05).round() as u32 + 1
                ));
                hydrostatic(
                    &load(&args.scenes.join("hydrostatic.toml"), &set)?,
                    args.settle,
                )?
            }
            "box" => submerged_box(&load(
                &args.data.join("submerged_box.toml"),
                &args.overrides,
            )?)?,
            "funnel" => funnel(&load(&args.scenes.join("funnel.toml"), &args.overrides)?)?,
            "martin-moyce" => martin_moyce(&args)?,
            other => {
                anyhow::bail!("unknown check {other:?}: use hydrostatic, box, funnel, martin-moyce")
            }
        };
        eprintln!("{figures} ({:.0} s)", started.elapsed().as_secs_f64());
        write!(row, "{figures}; ")?;
    }
    println!("{} | {row}", args.overrides.join(" "));
    Ok(())
}
