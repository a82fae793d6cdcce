//! Consumes nothing but its settings and produces the surface tension
//! validation at full resolution (`sparsph::measure::droplet`): Laplace's
//! pressure for two radii, a cube relaxing towards a sphere, Rayleigh's
//! mode-2 period, contact angles against adhesion and the momentum kept,
//! as a table on the terminal and `tension.csv`.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use sparsph::measure::droplet;

/// Validate the `wcsph` surface tension against analytic results.
#[derive(Parser)]
#[command(
    about,
    after_help = "Example:\n  cargo run --release -p sparsph-tools --bin tension -- --out out/tension"
)]
struct Args {
    /// Folder for `tension.csv`.
    #[arg(long, default_value = "out/tension")]
    out: PathBuf,
    /// Lattice spacing (m).
    #[arg(long, default_value_t = 0.001)]
    spacing: f64,
    /// Radius of the smaller Laplace drop, in spacings (the other is twice it).
    #[arg(long, default_value_t = 8.0)]
    radius: f64,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let s = args.spacing;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut csv = String::from("test,parameter,particles,expected,measured,ratio_or_difference\n");
    for r in [args.radius, 2.0 * args.radius] {
        eprintln!("Laplace, R = {r} spacings");
        let l = droplet::laplace(r * s, s, 8.0);
        println!(
            "Laplace R = {r:>4} spacings ({:>6} particles): 2 sigma / R = {:.3} Pa, measured {:.3} Pa \
             (core {:.1} minus P_c {:.1}), ratio {:.3}",
            l.particles,
            l.expected,
            l.measured,
            l.measured + l.cohesion_pressure,
            l.cohesion_pressure,
            l.measured / l.expected
        );
        writeln!(
            csv,
            "laplace,{r},{},{},{},{}",
            l.particles,
            l.expected,
            l.measured,
            l.measured / l.expected
        )?;
    }
    eprintln!("cube of {} spacings", 2.0 * args.radius);
    let c = droplet::relax_cube(2.0 * args.radius * s, s, 10.0);
    println!(
        "cube ({} particles), 10 capillary times: extent ratio {:.3} -> {:.3}, principal radii ratio {:.3}, \
         lost {}, |sum m v| / sum m |v| = {:.1e}",
        c.particles, c.start, c.end, c.principal, c.lost, c.momentum
    );
    writeln!(
        csv,
        "cube_extent_ratio,{},{},1,{},{}",
        2.0 * args.radius,
        c.particles,
        c.end,
        c.end
    )?;
    writeln!(
        csv,
        "momentum,{},{},0,{},{}",
        2.0 * args.radius,
        c.particles,
        c.momentum,
        c.momentum
    )?;
    eprintln!("Rayleigh, R = {} spacings", args.radius);
    let o = droplet::rayleigh(args.radius * s, s, 0.1, 2.0);
    println!(
        "Rayleigh R = {} spacings ({} particles): period {:.4} s, measured {:.4} s, ratio {:.3}, \
         deformation {:.3}",
        args.radius,
        o.particles,
        o.expected,
        o.measured,
        o.measured / o.expected,
        o.amplitude
    );
    writeln!(
        csv,
        "rayleigh,{},{},{},{},{}",
        args.radius,
        o.particles,
        o.expected,
        o.measured,
        o.measured / o.expected
    )?;
    for a in [0.0, 0.25, 0.5, 0.75, 1.0] {
        eprintln!("wetting, adhesion {a}");
        let w = droplet::wetting(args.radius * s, s, a, 5.0);
        println!(
            "wetting, adhesion {a:.2} ({} particles): claimed {:.1} deg, measured {:.1} deg, difference {:+.1}",
            w.particles,
            w.claimed,
            w.measured,
            w.measured - w.claimed
        );
        writeln!(
            csv,
            "contact_angle,{a},{},{},{},{}",
            w.particles,
            w.claimed,
            w.measured,
            w.measured - w.claimed
        )?;
    }
    let path = args.out.join("tension.csv");
    std::fs::write(&path, csv).with_context(|| format!("writing {}", path.display()))?;
    eprintln!("wrote {}", path.display());
    Ok(())
}
