//! Consumes a dense scene (the built-in dam break at a given `h`) and a
//! sparse scene file and produces their partitions for 2 to 4 096 ranks
//! along both curves (`sparsph::distributed`): a table on the terminal,
//! and in `--out DIR` `partition.csv` and `partition.svg` (halo particles
//! over particles against the rank count).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use plotters::prelude::*;
use sparsph::distributed::{self, Curve, PartitionReport};
use sparsph::{Scene, Simulation};

/// Partition a dense and a sparse scene for 2 to 4 096 ranks.
#[derive(Parser)]
#[command(
    about,
    after_help = "Example (10^7 particles each):\n  \
        cargo run --release -p sparsph-tools --bin rain-scene -- --droplets 8700 --radius 0.05 \
        --area 3000 > out/rain_10m.toml\n  \
        cargo run --release -p sparsph-tools --bin partition -- --dense-h 0.0034 \
        --sparse out/rain_10m.toml --out out/partition"
)]
struct Args {
    /// Folder for the CSV file and the plot.
    #[arg(long, default_value = "out/partition")]
    out: PathBuf,
    /// Support radius of the dense scene, the built-in dam break (it holds
    /// about `3380 (0.05 / h)^3` particles).
    #[arg(long, default_value_t = 0.0125)]
    dense_h: f64,
    /// The sparse scene file.
    #[arg(long, default_value = "scenes/rain.toml")]
    sparse: PathBuf,
    /// Largest rank count (powers of two from 2 up to it).
    #[arg(long, default_value_t = 4096)]
    max_ranks: usize,
}

/// One scene's reports along one curve.
struct Series {
    kind: &'static str,
    scene: String,
    reports: Vec<PartitionReport>,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let ranks: Vec<usize> = (1..)
        .map(|k| 1usize << k)
        .take_while(|&n| n <= args.max_ranks)
        .collect();
    let dense = Scene::built_in("dam_break", &[format!("h={}", args.dense_h)])?;
    let sparse = Scene::from_file(&args.sparse, &[])?;
    let mut series = Vec::new();
    for (kind, scene) in [("dense", &dense), ("sparse", &sparse)] {
        eprintln!("{kind}: filling {}", scene.name);
        let sim = Simulation::new(scene);
        for curve in [Curve::Morton, Curve::Hilbert] {
            let reports = distributed::plan(&sim, curve, &ranks);
            series.push(Series {
                kind,
                scene: scene.name.clone(),
                reports,
            });
        }
    }
    let csv = table(&series)?;
    std::fs::write(args.out.join("partition.csv"), csv)?;
    plot(&args.out.join("partition.svg"), &series)?;
    eprintln!("wrote {}", args.out.join("partition.svg").display());
    Ok(())
}

/// Prints one line per scene, curve and rank count, and returns them as CSV.
fn table(series: &[Series]) -> anyhow::Result<String> {
    let mut csv = String::from(
        "kind,scene,particles,cells,curve,ranks,imbalance,particle_imbalance,empty_ranks,\
         halo,halo_fraction,max_rank_halo_fraction,max_peers,mean_peers,halo_bytes_per_step\n",
    );
    println!("kind    particles   curve    ranks  imbalance  halo/particles  max peers");
    for s in series {
        for r in &s.reports {
            println!(
                "{:7} {:>10} {:8} {:>6} {:>9.2}% {:>14.3}% {:>10}",
                s.kind,
                r.particles,
                format!("{:?}", r.curve),
                r.ranks,
                100.0 * r.imbalance,
                100.0 * r.halo_fraction,
                r.max_peers
            );
            writeln!(
                csv,
                "{},{},{},{},{:?},{},{:.6},{:.6},{},{},{:.6},{:.6},{},{:.3},{}",
                s.kind,
                s.scene,
                r.particles,
                r.cells,
                r.curve,
                r.ranks,
                r.imbalance,
                r.particle_imbalance,
                r.empty_ranks,
                r.halo,
                r.halo_fraction,
                r.max_rank_halo_fraction,
                r.max_peers,
                r.mean_peers,
                r.halo_bytes_per_step
            )?;
        }
    }
    Ok(csv)
}

/// Halo fraction against ranks, log-log; a partition without a halo has
/// no point (the log axis has no 0).
fn plot(path: &std::path::Path, series: &[Series]) -> anyhow::Result<()> {
    let root = SVGBackend::new(path, (760, 440)).into_drawing_area();
    root.fill(&WHITE)?;
    let max_ranks = series
        .iter()
        .flat_map(|s| s.reports.iter().map(|r| r.ranks))
        .max()
        .unwrap_or(2) as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Halo of a partition along the curve (one cell layer, per-octant stencil)",
            ("sans-serif", 17),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d((1.5..max_ranks * 1.5).log_scale(), (1e-5..20.0).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("ranks")
        .y_desc("halo particles / particles")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .draw()?;
    for s in series {
        let curve = s.reports.first().map_or(Curve::Hilbert, |r| r.curve);
        let colour = match s.kind {
            "dense" => RGBColor(31, 119, 180),
            _ => RGBColor(214, 39, 40),
        };
        let style = match curve {
            Curve::Hilbert => colour.stroke_width(2),
            Curve::Morton => colour.mix(0.5).stroke_width(1),
        };
        let points: Vec<(f64, f64)> = s
            .reports
            .iter()
            .filter(|r| r.halo > 0)
            .map(|r| (r.ranks as f64, r.halo_fraction))
            .collect();
        let particles = s.reports.first().map_or(0, |r| r.particles);
        let label = format!("{} {} ({particles} particles), {curve:?}", s.kind, s.scene);
        chart
            .draw_series(LineSeries::new(points.clone(), style))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        chart.draw_series(
            points
                .into_iter()
                .map(|p| Circle::new(p, 3, style.filled())),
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
