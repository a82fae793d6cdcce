//! Consumes the shipped validation scenes (`scenes/martin_moyce.toml`,
//! `scenes/hydrostatic.toml`) and the published measurements in
//! `tests/data/`, and produces the comparison of both physics models with
//! experiment: a table on the terminal, CSV files of every simulated curve,
//! and `martin_moyce.svg`, the front and residual height against Martin &
//! Moyce (1952).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Parser;
use plotters::prelude::*;
use sparsph::Scene;
use sparsph::measure::{
    Collapse, Curve, Deviation, Settling, column_collapse, deviation, settling,
};

/// Validate both physics models against Martin & Moyce and hydrostatics.
#[derive(Parser)]
#[command(
    about,
    after_help = "Example:\n  cargo run --release -p sparsph-tools --bin validate -- --out out/validation"
)]
struct Args {
    /// Folder for the CSV files and the plot.
    #[arg(long, default_value = "out/validation")]
    out: PathBuf,
    /// Folder of the shipped scenes.
    #[arg(long, default_value = "scenes")]
    scenes: PathBuf,
    /// Folder of the experiment tables.
    #[arg(long, default_value = "tests/data")]
    data: PathBuf,
    /// Simulated time of the hydrostatic runs (s).
    #[arg(long, default_value_t = 1.6)]
    settle: f64,
}

/// Column width `a` of `scenes/martin_moyce.toml` (m).
const A: f64 = 0.05715;
/// The usual shift of the simulated time for the experiment's gate (in T).
const GATE_SHIFT: f64 = 0.175;
const MODELS: [&str; 2] = ["wcsph", "course"];

struct ModelResult {
    model: &'static str,
    collapse: Collapse,
    settling: Vec<Settling>,
}

fn load(path: &Path, overrides: &[String]) -> anyhow::Result<Scene> {
    Ok(Scene::from_file(path, overrides)?)
}

fn table(path: &Path) -> anyhow::Result<Curve> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Curve::parse_csv(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

fn fmt(d: Option<Deviation>) -> String {
    d.map_or("-".into(), |d| format!("{:.3} / {:.3}", d.mean, d.max))
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let front_exp = table(&args.data.join("mm1952_n2_front_table2.csv"))?;
    let height_exp = table(&args.data.join("mm1952_n2_height_table6.csv"))?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut results = Vec::new();
    for model in MODELS {
        let set = vec![format!("model={model}"), "frames=39".to_string()];
        let mm = load(&args.scenes.join("martin_moyce.toml"), &set)?;
        eprintln!("martin_moyce, {model}: running to t = 0.19 s");
        let collapse = column_collapse(&mm, A, |_| true);
        let hydro = load(
            &args.scenes.join("hydrostatic.toml"),
            &[format!("model={model}")],
        )?;
        eprintln!("hydrostatic, {model}: running to t = {} s", args.settle);
        let settling = settling(&hydro, args.settle, 0.05);
        results.push(ModelResult {
            model,
            collapse,
            settling,
        });
    }

    let mut report = String::new();
    writeln!(
        report,
        "{:<7} {:>22} {:>22} {:>22} {:>12} {:>12}",
        "model",
        "front rel. mean/max",
        "shifted +0.175",
        "height abs. mean/max",
        "dp/dz/rho0g",
        "KE/MgH"
    )?;
    for r in &results {
        let front = deviation(&r.collapse.front, &front_exp, 0.8..=3.0, 0.0, true);
        let shifted = deviation(&r.collapse.front, &front_exp, 0.8..=3.0, GATE_SHIFT, true);
        let height = deviation(&r.collapse.height, &height_exp, 0.0..=2.45, 0.0, false);
        let end = args.settle - 0.3 - 1e-9;
        let tail: Vec<&Settling> = r.settling.iter().filter(|s| s.time >= end).collect();
        let gradient =
            tail.iter().map(|s| s.gradient_ratio).sum::<f64>() / tail.len().max(1) as f64;
        let kinetic = r.settling.last().map_or(f64::NAN, |s| s.kinetic_ratio);
        writeln!(
            report,
            "{:<7} {:>22} {:>22} {:>22} {:>12.4} {:>12.2e}",
            r.model,
            fmt(front),
            fmt(shifted),
            fmt(height),
            gradient,
            kinetic
        )?;
    }
    print!("{report}");
    std::fs::write(args.out.join("summary.txt"), &report)?;

    let mut front_csv = String::from("model,T,Z\n");
    let mut height_csv = String::from("model,tau,H\n");
    let mut settle_csv = String::from("model,t,gradient_ratio,kinetic_ratio\n");
    for r in &results {
        for (t, z) in &r.collapse.front.points {
            writeln!(front_csv, "{},{t:.5},{z:.5}", r.model)?;
        }
        for (t, h) in &r.collapse.height.points {
            writeln!(height_csv, "{},{t:.5},{h:.5}", r.model)?;
        }
        for s in &r.settling {
            writeln!(
                settle_csv,
                "{},{:.4},{:.5},{:.4e}",
                r.model, s.time, s.gradient_ratio, s.kinetic_ratio
            )?;
        }
    }
    std::fs::write(args.out.join("martin_moyce_front.csv"), front_csv)?;
    std::fs::write(args.out.join("martin_moyce_height.csv"), height_csv)?;
    std::fs::write(args.out.join("hydrostatic.csv"), settle_csv)?;
    let svg = args.out.join("martin_moyce.svg");
    plot(&svg, &results, &front_exp, &height_exp)?;
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

fn plot(path: &Path, results: &[ModelResult], front: &Curve, height: &Curve) -> anyhow::Result<()> {
    let root = SVGBackend::new(path, (1000, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(500);
    let colours = [RGBColor(31, 119, 180), RGBColor(214, 39, 40)];
    let panels = [
        (
            left,
            "Surge front, n² = 2",
            "T = t √(2g/a)",
            front,
            (0.0, 3.6),
            (1.0, 5.0),
        ),
        (
            right,
            "Residual height at the back wall",
            "τ = t √(g/a)",
            height,
            (0.0, 2.6),
            (0.2, 1.0),
        ),
    ];
    for (k, (area, title, x_label, experiment, xs, ys)) in panels.into_iter().enumerate() {
        let mut chart = ChartBuilder::on(&area)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(44)
            .build_cartesian_2d(xs.0..xs.1, ys.0..ys.1)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(if k == 0 { "Z = z/a" } else { "H = η/(2a)" })
            .draw()?;
        chart
            .draw_series(
                experiment
                    .points
                    .iter()
                    .filter(|p| p.0 <= xs.1)
                    .map(|&(x, y)| Circle::new((x, y), 4, BLACK.filled())),
            )?
            .label("Martin & Moyce 1952")
            .legend(|(x, y)| Circle::new((x, y), 4, BLACK.filled()));
        for (r, colour) in results.iter().zip(colours) {
            let curve = if k == 0 {
                &r.collapse.front
            } else {
                &r.collapse.height
            };
            chart
                .draw_series(LineSeries::new(
                    curve.points.iter().copied(),
                    colour.stroke_width(2),
                ))?
                .label(format!("sparsph {}", r.model))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        if k == 0 {
            chart
                .draw_series(LineSeries::new(
                    [(0.0, 1.0), (2.0, 5.0)],
                    BLACK.stroke_width(1),
                ))?
                .label("dry-bed bound 1 + 2T")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1))
                });
        }
        chart
            .configure_series_labels()
            .position(if k == 0 {
                SeriesLabelPosition::UpperLeft
            } else {
                SeriesLabelPosition::UpperRight
            })
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}
