//! Consumes `scenes/spheric_test2.toml` and the experiment's traces in
//! `tests/data/spheric_test2.csv` and produces the SPHERIC Test 2
//! comparison: the scene run as `sparsph run` runs it into `--out` (its
//! frames, and its `[[probe]]` P1-P8 and `[[gauge]]` H1-H4 read into
//! `spheric_test2_probes.csv` by the library), the figures on the terminal
//! (H2 and H4 mean absolute errors, P1's first peak) read back from that
//! file, and `spheric_test2.svg`, H2, H4 and P1 against the experiment.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use plotters::prelude::*;
use sparsph::Scene;
use sparsph::measure::spheric::{self, Row, Sample};
use sparsph::probes::ProbeTable;
use sparsph::run::{RunSettings, probes_file_name};

/// Run SPHERIC Test 2 and compare it with the MARIN experiment.
#[derive(Parser)]
#[command(
    about,
    after_help = "Example:\n  cargo run --release -p sparsph-tools --bin spheric -- --out out/spheric"
)]
struct Args {
    /// The run's folder: its frames, its probes file and the plot.
    #[arg(long, default_value = "out/spheric")]
    out: PathBuf,
    /// The scene (its probes and gauges must include P1-P8 and H1-H4).
    #[arg(long, default_value = "scenes/spheric_test2.toml")]
    scene: PathBuf,
    /// The experiment's traces.
    #[arg(long, default_value = "tests/data/spheric_test2.csv")]
    data: PathBuf,
    /// Compare an existing run in `--out` (its probes file) instead of
    /// running the scene.
    #[arg(long)]
    no_run: bool,
    /// Scene overrides, as `sparsph run --set` (e.g. `spacing=0.04`,
    /// `frames=13` for 0.6 s, `probe_interval=0.002`).
    #[arg(long = "set")]
    overrides: Vec<String>,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let scene = Scene::from_file(&args.scene, &args.overrides)?;
    let text = std::fs::read_to_string(&args.data)
        .with_context(|| format!("reading {}", args.data.display()))?;
    let experiment = spheric::parse_experiment(&text)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.data.display()))?;
    let started = Instant::now();
    if !args.no_run {
        let settings = RunSettings {
            force: true,
            ..RunSettings::default()
        };
        sparsph::run::run(&scene, &args.out, &settings, |_, _| {})?;
    }
    let wall = started.elapsed().as_secs_f64();
    let table = ProbeTable::read(&args.out.join(probes_file_name(&scene.name)))?;
    let samples = spheric::samples(&table).map_err(|e| anyhow::anyhow!("{e}"))?;
    let figures = spheric::compare(&samples, &experiment);
    plot(&args.out.join("spheric_test2.svg"), &samples, &experiment)?;
    let until = samples.last().map_or(0.0, |s| s.time);
    println!(
        "spheric_test2: {} particles at spacing {} m, {until:.3} s simulated in {wall:.0} s wall",
        scene.initial_state().positions.len(),
        scene.spacing,
    );
    println!(
        "H2 MAE {:.4} m, H4 MAE {:.4} m; P1 first peak {:.0} Pa at {:.3} s (centred 5 ms window), \
         {:.0} Pa at {:.3} s in the run's trailing filter (experiment {:.0} Pa at {:.3} s)",
        figures.height_mae[0],
        figures.height_mae[1],
        figures.p1_peak.1,
        figures.p1_peak.0,
        figures.p1_filtered_peak.1,
        figures.p1_filtered_peak.0,
        figures.p1_peak_experiment.1,
        figures.p1_peak_experiment.0
    );
    Ok(())
}

type Experiment = [Row];
/// A simulated trace with its legend.
type Trace = (&'static str, fn(&Sample) -> f64);
/// One panel of the plot: a probe, simulated and measured.
struct Panel {
    title: &'static str,
    y_label: &'static str,
    ys: (f64, f64),
    /// The simulated traces, each with its legend.
    simulated: &'static [Trace],
    measured: fn(&Row) -> f64,
}

fn plot(path: &Path, samples: &[Sample], experiment: &Experiment) -> anyhow::Result<()> {
    let root = SVGBackend::new(path, (1200, 380)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, 3));
    let panels = [
        Panel {
            title: "H2 (x = 0.992 m)",
            y_label: "height (m)",
            ys: (0.0, 0.6),
            simulated: &[("sparsph wcsph", |s| s.height[1])],
            measured: |r| r.2[1],
        },
        Panel {
            title: "H4 (x = 2.638 m)",
            y_label: "height (m)",
            ys: (0.0, 0.6),
            simulated: &[("sparsph wcsph", |s| s.height[3])],
            measured: |r| r.2[3],
        },
        Panel {
            title: "P1 (box face, z = 0.021 m)",
            y_label: "pressure (kPa)",
            ys: (-2.0, 30.0),
            simulated: &[
                ("sparsph, at the sensor", |s| s.pressure[0] / 1e3),
                ("sparsph, 5 ms trailing filter", |s| s.filtered[0] / 1e3),
            ],
            measured: |r| r.1[0] / 1e3,
        },
    ];
    let until = samples.last().map_or(0.0, |s| s.time);
    // At most one sample a millisecond, as the experiment's traces: a
    // scene read after every step would make the picture five times the
    // size.
    let mut shown: Vec<&Sample> = Vec::new();
    for s in samples {
        if shown.last().is_none_or(|last| s.time >= last.time + 0.001) {
            shown.push(s);
        }
    }
    for (area, panel) in areas.iter().zip(panels) {
        let (ys, simulated, measured) = (panel.ys, panel.simulated, panel.measured);
        let mut chart = ChartBuilder::on(area)
            .caption(panel.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(48)
            .build_cartesian_2d(0.0..until, ys.0..ys.1)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(panel.y_label)
            .draw()?;
        chart
            .draw_series(LineSeries::new(
                experiment
                    .iter()
                    .filter(|r| r.0 <= until)
                    .map(|r| (r.0, measured(r))),
                BLACK.stroke_width(1),
            ))?
            .label("Kleefsman et al. 2005")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1)));
        let colours = [RGBColor(31, 119, 180), RGBColor(214, 39, 40)];
        for (&(label, trace), colour) in simulated.iter().zip(colours) {
            chart
                .draw_series(LineSeries::new(
                    shown.iter().map(|s| (s.time, trace(s))),
                    colour.stroke_width(2),
                ))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}
