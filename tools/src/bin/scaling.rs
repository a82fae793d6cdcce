//! Consumes the built-in dam break and generated rain scenes at a range of
//! resolutions and produces the cost of a full simulation step against the
//! particle count, dense and sparse: a table on the terminal, and in
//! `--out DIR` a CSV and `scaling.svg` (particle-steps per second against
//! particles).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use plotters::prelude::*;
use sparsph::Scene;
use sparsph::bench::{StepReport, bench_steps};
use sparsph::random::SplitMix64;

/// Time full steps of dense and sparse scenes from 10^4 to a few 10^6 particles.
#[derive(Parser)]
#[command(
    about,
    after_help = "Example:\n  cargo run --release -p sparsph-tools --bin scaling -- --out out/scaling"
)]
struct Args {
    /// Folder for the CSV file and the plot.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Timed steps per scene (the median is reported).
    #[arg(long, default_value_t = 5)]
    steps: usize,
    /// Largest particle count to run (about).
    #[arg(long, default_value_t = 4_000_000)]
    max_particles: usize,
    /// Neighbour-list skin of every scene (a fraction of `h`). The default
    /// 0 searches every step, so each timed step costs the whole pipeline;
    /// with a skin the median shows the steps that reuse the lists.
    #[arg(long, default_value_t = 0.0)]
    skin: f64,
}

/// Support radii of the dense runs (the dam break holds about
/// `3380 (0.05 / h)^3` particles).
const DENSE_H: [f64; 6] = [0.025, 0.0125, 0.01, 0.0075, 0.005, 0.0033];

/// A rain scene: 64 droplets of radius `radius` at seeded places over a
/// 1000 m square, their lowest points 0.1 to 2 m above a damped floor, open
/// top and sides, course model at `h = 0.01`.
fn rain(radius: f64) -> String {
    let mut rng = SplitMix64::new(0x2545_f491_4f6c_dd1d);
    let mut text = String::from(
        "name = \"rain_scaling\"\nh = 0.01\ndt = \"auto\"\nlattice = \"exact\"\n\
         [domain]\nmin = [-600, 0.0, -600]\nmax = [600, 5.0, 600]\n\
         [domain.walls]\ndefault = \"open\"\ny_min = \"reflect\"\n",
    );
    for _ in 0..64 {
        let x = rng.uniform(-500.0, 500.0);
        let z = rng.uniform(-500.0, 500.0);
        let y = radius + rng.uniform(0.1, 2.0);
        text.push_str(&format!(
            "[[body]]\nshape = \"sphere\"\ncenter = [{x:.4}, {y:.4}, {z:.4}]\nradius = {radius:.5}\n"
        ));
    }
    text
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let mut rows: Vec<(&'static str, StepReport)> = Vec::new();
    let mut report = String::new();
    writeln!(
        report,
        "{:<7} {:>10} {:>12} {:>16} {:>10}",
        "kind", "particles", "ms/step", "particle-steps/s", "B/particle"
    )?;
    println!("{}", report.trim_end());
    let spacing = 0.01 / 1.3;
    for h in DENSE_H {
        let expected = 3380.0 * (0.05 / h).powi(3);
        if expected > args.max_particles as f64 * 1.2 {
            continue;
        }
        let skin = format!("skin={}", args.skin);
        let scene = Scene::built_in("dam_break", &[format!("h={h}"), skin.clone()])?;
        let r = bench_steps(&scene, 2, args.steps, false);
        record("dense", r, &mut rows, &mut report)?;
        // The same count in 64 droplets of the rain scene.
        let per = expected / 64.0;
        let radius = (3.0 * per / (4.0 * std::f64::consts::PI)).cbrt() * spacing;
        let scene = Scene::parse(&rain(radius), "rain scaling scene", "rain_scaling", &[skin])?;
        let r = bench_steps(&scene, 2, args.steps, false);
        record("sparse", r, &mut rows, &mut report)?;
    }
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        let mut csv = String::from(
            "kind,particles,threads,step_s,particle_steps_per_s,allocated_bytes_per_particle\n",
        );
        for (kind, r) in &rows {
            writeln!(
                csv,
                "{kind},{},{},{:.6},{:.0},{:.1}",
                r.particles,
                r.threads,
                r.step_s,
                r.particle_steps_per_s,
                r.allocated_bytes_per_particle
            )?;
        }
        std::fs::write(out.join("scaling.csv"), csv)?;
        std::fs::write(out.join("scaling.txt"), &report)?;
        plot(&out.join("scaling.svg"), &rows)?;
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

/// Prints one measured row and keeps it for the files.
fn record(
    kind: &'static str,
    r: StepReport,
    rows: &mut Vec<(&'static str, StepReport)>,
    report: &mut String,
) -> anyhow::Result<()> {
    let line = format!(
        "{kind:<7} {:>10} {:>12.3} {:>16.3e} {:>10.0}",
        r.particles,
        r.step_s * 1e3,
        r.particle_steps_per_s,
        r.allocated_bytes_per_particle
    );
    println!("{line}");
    writeln!(report, "{line}")?;
    rows.push((kind, r));
    Ok(())
}

fn plot(path: &std::path::Path, rows: &[(&str, StepReport)]) -> anyhow::Result<()> {
    let root = SVGBackend::new(path, (700, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let n_max = rows.iter().map(|r| r.1.particles).max().unwrap_or(1) as f64 * 1.5;
    let y_max = rows
        .iter()
        .map(|r| r.1.particle_steps_per_s)
        .fold(0.0, f64::max)
        * 1.2;
    let threads = rows.first().map_or(0, |r| r.1.threads);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("Full course-model step, {threads} threads"),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d((1e4..n_max).log_scale(), 0.0..y_max)?;
    chart
        .configure_mesh()
        .x_desc("particles")
        .y_desc("particle-steps per second")
        .y_label_formatter(&|y| format!("{:.0}M", y / 1e6))
        .draw()?;
    for (kind, colour) in [
        ("dense", RGBColor(31, 119, 180)),
        ("sparse", RGBColor(214, 39, 40)),
    ] {
        let points: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.0 == kind)
            .map(|r| (r.1.particles as f64, r.1.particle_steps_per_s))
            .collect();
        let label = if kind == "dense" {
            "dam break (dense)"
        } else {
            "64 droplets over 1 km (sparse)"
        };
        chart
            .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        chart.draw_series(
            points
                .into_iter()
                .map(|p| Circle::new(p, 4, colour.filled())),
        )?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
