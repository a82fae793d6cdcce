//! Consumes nothing but its settings and produces the surface tension
//! validation at full resolution (`sparsph::measure::droplet`): Laplace's
//! pressure for two radii, a cube relaxing towards a sphere, Rayleigh's
//! mode-2 period, contact angles against adhesion and the momentum kept,
//! as a table on the terminal, `tension.csv`, and `tension.svg`, Laplace's
//! jump against `2 sigma / R` beside the contact angle against adhesion.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use sparsph::measure::droplet::{self, Laplace, Oscillation, Relaxation, Wetting};
use sparsph::scene::TensionModel;

/// Validate the `wcsph` surface tension against analytic results.
#[derive(Parser)]
#[command(
    about,
    after_help = "Example:\n  cargo run --release -p sparsph-tools --bin tension -- --out out/tension"
)]
struct Args {
    /// Folder for `tension.csv` and `tension.svg`.
    #[arg(long, default_value = "out/tension")]
    out: PathBuf,
    /// Lattice spacing (m).
    #[arg(long, default_value_t = 0.001)]
    spacing: f64,
    /// Radius of the smaller Laplace drop, in spacings (the other is twice it).
    #[arg(long, default_value_t = 8.0)]
    radius: f64,
    /// The scene's `tension_model`.
    #[arg(long, value_enum, default_value_t = Model::Stress)]
    model: Model,
}

/// The scene's `tension_model`, as a command-line value.
#[derive(Clone, Copy, clap::ValueEnum)]
enum Model {
    /// The surface stress with a share of pair cohesion (the default).
    Stress,
    /// The pair cohesion alone.
    Pairwise,
}

impl From<Model> for TensionModel {
    fn from(m: Model) -> Self {
        match m {
            Model::Stress => TensionModel::Stress,
            Model::Pairwise => TensionModel::Pairwise,
        }
    }
}

/// The floor adhesions the wetting drops rest on.
const ADHESIONS: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];

/// Every measure of one run.
struct Results {
    /// Laplace's drops, with their radii in spacings.
    laplace: Vec<(f64, Laplace)>,
    cube: Relaxation,
    rayleigh: Oscillation,
    wetting: Vec<Wetting>,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let started = Instant::now();
    let results = Results {
        laplace: run_laplace(&args),
        cube: run_cube(&args),
        rayleigh: run_rayleigh(&args),
        wetting: run_wetting(&args),
    };
    println!(
        "all measures in {:.0} s wall",
        started.elapsed().as_secs_f64()
    );
    let path = args.out.join("tension.csv");
    std::fs::write(&path, csv(&args, &results)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let svg = args.out.join("tension.svg");
    plot(&svg, &results).with_context(|| format!("drawing {}", svg.display()))?;
    eprintln!("wrote {} and {}", path.display(), svg.display());
    Ok(())
}

/// Laplace's drops of `radius` and twice it, each printed as it ends.
fn run_laplace(args: &Args) -> Vec<(f64, Laplace)> {
    let s = args.spacing;
    let mut out = Vec::new();
    for r in [args.radius, 2.0 * args.radius] {
        eprintln!("Laplace, R = {r} spacings");
        let l = droplet::laplace(args.model.into(), r * s, s, 8.0);
        println!(
            "Laplace R = {r:>4} spacings ({:>6} particles): 2 sigma / R = {:.3} Pa, measured {:.3} Pa \
             (state {:.2}, cohesion {:.2}, stress {:.2}; the state minus P_c {:.1} would read {:.3}), \
             ratio {:.3}",
            l.particles,
            l.expected,
            l.measured,
            l.state,
            l.cohesion,
            l.stress,
            l.cohesion_pressure,
            l.state - l.cohesion_pressure,
            l.measured / l.expected
        );
        out.push((r, l));
    }
    out
}

/// A cube of twice `radius` relaxing for 10 capillary times.
fn run_cube(args: &Args) -> Relaxation {
    let side = 2.0 * args.radius;
    eprintln!("cube of {side} spacings");
    let c = droplet::relax_cube(args.model.into(), side * args.spacing, args.spacing, 10.0);
    println!(
        "cube ({} particles), 10 capillary times: extent ratio {:.3} -> {:.3}, principal radii ratio {:.3}, \
         lost {}, |sum m v| / sum m |v| = {:.1e}",
        c.particles, c.start, c.end, c.principal, c.lost, c.momentum
    );
    c
}

/// A mode-2 deformation of 10 % of a settled drop of `radius`, for 2 periods.
fn run_rayleigh(args: &Args) -> Oscillation {
    eprintln!("Rayleigh, R = {} spacings", args.radius);
    let o = droplet::rayleigh(
        args.model.into(),
        args.radius * args.spacing,
        args.spacing,
        0.1,
        2.0,
    );
    println!(
        "Rayleigh R = {} spacings ({} particles): period {:.4} s, measured {:.4} s, ratio {:.3}, \
         deformation {:.3}, kinetic energy at the end over the mode's {:.3}",
        args.radius,
        o.particles,
        o.expected,
        o.measured,
        o.measured / o.expected,
        o.amplitude,
        o.heating
    );
    o
}

/// Drops of `radius` on floors of each of [`ADHESIONS`], 5 capillary times.
fn run_wetting(args: &Args) -> Vec<Wetting> {
    let mut out = Vec::new();
    for a in ADHESIONS {
        eprintln!("wetting, adhesion {a}");
        let w = droplet::wetting(
            args.model.into(),
            args.radius * args.spacing,
            args.spacing,
            a,
            5.0,
        );
        println!(
            "wetting, adhesion {a:.2} ({} particles): claimed {:.1} deg, measured {:.1} deg, difference {:+.1}",
            w.particles,
            w.claimed,
            w.measured,
            w.measured - w.claimed
        );
        out.push(w);
    }
    out
}

/// The table of `tension.csv`, one row a measure.
fn csv(args: &Args, r: &Results) -> anyhow::Result<String> {
    let mut csv = String::from("test,parameter,particles,expected,measured,ratio_or_difference\n");
    for (radius, l) in &r.laplace {
        let (n, e, m) = (l.particles, l.expected, l.measured);
        writeln!(csv, "laplace,{radius},{n},{e},{m},{}", m / e)?;
    }
    let (side, c) = (2.0 * args.radius, &r.cube);
    writeln!(
        csv,
        "cube_extent_ratio,{side},{},1,{},{}",
        c.particles, c.end, c.end
    )?;
    writeln!(
        csv,
        "momentum,{side},{},0,{},{}",
        c.particles, c.momentum, c.momentum
    )?;
    let o = &r.rayleigh;
    let ratio = o.measured / o.expected;
    writeln!(
        csv,
        "rayleigh,{},{},{},{},{ratio}",
        args.radius, o.particles, o.expected, o.measured
    )?;
    for w in &r.wetting {
        let (a, n, c, m) = (w.adhesion, w.particles, w.claimed, w.measured);
        writeln!(csv, "contact_angle,{a},{n},{c},{m},{}", m - c)?;
    }
    Ok(csv)
}

type Chart<'a> = ChartContext<'a, SVGBackend<'a>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// The colour of sparsph's curves in every tool's plots.
const SPARSPH_BLUE: RGBColor = RGBColor(31, 119, 180);

/// `tension.svg`: Laplace's panel on the left, wetting's on the right.
fn plot(path: &Path, results: &Results) -> anyhow::Result<()> {
    let root = SVGBackend::new(path, (1000, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(500);
    laplace_panel(&left, &results.laplace)?;
    wetting_panel(&right, &results.wetting)?;
    root.present()?;
    Ok(())
}

/// A chart on `area` with the style of the other tools' plots.
fn chart<'a>(
    area: &Area<'a>,
    title: &str,
    xs: (f64, f64),
    ys: (f64, f64),
    labels: (&str, &str),
) -> anyhow::Result<Chart<'a>> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(xs.0..xs.1, ys.0..ys.1)?;
    chart
        .configure_mesh()
        .x_desc(labels.0)
        .y_desc(labels.1)
        .y_label_formatter(&|v| format!("{v:.0}"))
        .draw()?;
    Ok(chart)
}

/// The model's line through `line` and a grey band from `low` to `high`.
fn reference(
    chart: &mut Chart<'_>,
    line: &[(f64, f64)],
    low: &[(f64, f64)],
    high: &[(f64, f64)],
    labels: (&str, &str),
) -> anyhow::Result<()> {
    let band: Vec<(f64, f64)> = low.iter().chain(high.iter().rev()).copied().collect();
    let grey = RGBColor(160, 160, 160);
    chart
        .draw_series(std::iter::once(Polygon::new(band, grey.mix(0.3).filled())))?
        .label(labels.1)
        .legend(move |(x, y)| {
            Rectangle::new([(x, y - 5), (x + 20, y + 5)], grey.mix(0.3).filled())
        });
    chart
        .draw_series(LineSeries::new(line.iter().copied(), BLACK.stroke_width(1)))?
        .label(labels.0)
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1)));
    Ok(())
}

/// Measured points with a text beside each, and the legend.
fn measured(
    chart: &mut Chart<'_>,
    points: &[((f64, f64), String)],
    position: SeriesLabelPosition,
) -> anyhow::Result<()> {
    chart
        .draw_series(
            points
                .iter()
                .map(|(p, _)| Circle::new(*p, 5, SPARSPH_BLUE.filled())),
        )?
        .label("sparsph wcsph")
        .legend(|(x, y)| Circle::new((x, y), 5, SPARSPH_BLUE.filled()));
    chart.draw_series(points.iter().map(|(p, text)| {
        EmptyElement::at(*p) + Text::new(text.clone(), (8, -16), ("sans-serif", 13))
    }))?;
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Laplace's jump against `2 sigma / R`, with `y = x` and a ±10 % band.
fn laplace_panel(area: &Area<'_>, drops: &[(f64, Laplace)]) -> anyhow::Result<()> {
    let top = drops
        .iter()
        .map(|(_, l)| l.expected.max(l.measured))
        .fold(0.0, f64::max);
    let top = (1.25 * top).ceil();
    let mut chart = chart(
        area,
        "Laplace's pressure",
        (0.0, top),
        (0.0, top),
        ("2σ/R (Pa)", "inside minus outside pressure (Pa)"),
    )?;
    let line = [(0.0, 0.0), (top, top)];
    let low = [(0.0, 0.0), (top, 0.9 * top)];
    let high = [(0.0, 0.0), (top / 1.1, top), (top, top)];
    reference(
        &mut chart,
        &line,
        &low,
        &high,
        ("Laplace: Δp = 2σ/R", "±10 %"),
    )?;
    let points: Vec<_> = drops
        .iter()
        .map(|(r, l)| ((l.expected, l.measured), format!("R = {r} spacings")))
        .collect();
    measured(&mut chart, &points, SeriesLabelPosition::UpperLeft)
}

/// The contact angle against adhesion, with `acos(2 a - 1)` and a ±10° band.
fn wetting_panel(area: &Area<'_>, drops: &[Wetting]) -> anyhow::Result<()> {
    let mut chart = chart(
        area,
        "Contact angle on a wall",
        (-0.05, 1.1),
        (0.0, 190.0),
        ("adhesion a", "contact angle (degrees)"),
    )?;
    let claimed = |a: f64| (2.0 * a - 1.0).acos().to_degrees();
    let along = |shift: f64| -> Vec<(f64, f64)> {
        (0..=200)
            .map(|k| k as f64 / 200.0)
            .map(|a| (a, (claimed(a) + shift).clamp(0.0, 180.0)))
            .collect()
    };
    let labels = ("model: acos(2a − 1)", "±10°");
    reference(&mut chart, &along(0.0), &along(-10.0), &along(10.0), labels)?;
    let points: Vec<_> = drops
        .iter()
        .map(|w| ((w.adhesion, w.measured), format!("{:.0}°", w.measured)))
        .collect();
    measured(&mut chart, &points, SeriesLabelPosition::LowerLeft)
}
