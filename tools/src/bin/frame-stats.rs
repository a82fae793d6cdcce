//! Consumes a `.pvd` series (or `.vtu` or `.pvtu` frames) written by `sparsph run` and
//! produces one line of aggregates per frame: particle count, mean, min and
//! max density, centre of mass, largest speed and the front (largest x), the
//! figures of the course code's fingerprint table.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Parser;
use glam::DVec3;
use sparsph::io::series::Series;
use sparsph::io::vtk::read_frame;

/// Print per-frame aggregates of sparsph output.
#[derive(Parser)]
#[command(
    about,
    after_help = "Example:\n  frame-stats out/dam_break/dam_break.pvd --every 10"
)]
struct Args {
    /// A `.pvd` collection or `.vtu` (or a distributed run's `.pvtu`) frames.
    files: Vec<PathBuf>,
    /// With a `.pvd`: print every N-th frame only.
    #[arg(long, default_value_t = 1)]
    every: usize,
}

fn frames(args: &Args) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for f in &args.files {
        if f.extension().is_some_and(|e| e == "pvd") {
            let series = Series::read(f)?;
            let dir = f.parent().unwrap_or(Path::new("."));
            out.extend(
                series
                    .entries()
                    .iter()
                    .step_by(args.every.max(1))
                    .map(|(_, name)| dir.join(name)),
            );
        } else {
            out.push(f.clone());
        }
    }
    Ok(out)
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    anyhow::ensure!(!args.files.is_empty(), "give a .pvd or .vtu files");
    match print_stats(&args) {
        // A closed pipe (`| head`) ends the output, not the program with a panic.
        Err(e)
            if e.downcast_ref::<std::io::Error>()
                .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe) =>
        {
            Ok(())
        }
        other => other,
    }
}

fn print_stats(args: &Args) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "file,t,particles,mean_rho,min_rho,max_rho,com_x,com_y,com_z,max_speed,max_x"
    )?;
    for path in frames(args)? {
        let f = read_frame(&path).with_context(|| format!("reading {}", path.display()))?;
        let n = f.positions.len().max(1) as f64;
        let rho = f.densities.iter().map(|&r| r as f64);
        let mean = rho.clone().sum::<f64>() / n;
        let min = rho.clone().fold(f64::INFINITY, f64::min);
        let max = rho.fold(f64::NEG_INFINITY, f64::max);
        let com = f.positions.iter().sum::<DVec3>() / n;
        let speed = f.velocities.iter().map(|v| v.length()).fold(0.0, f32::max);
        let front = f
            .positions
            .iter()
            .map(|p| p.x)
            .fold(f64::NEG_INFINITY, f64::max);
        writeln!(
            out,
            "{},{:.4},{},{mean:.3},{min:.3},{max:.3},{:.5},{:.5},{:.5},{speed:.4},{front:.5}",
            path.file_name().unwrap_or_default().to_string_lossy(),
            f.time,
            f.positions.len(),
            com.x,
            com.y,
            com.z,
        )?;
    }
    Ok(())
}
