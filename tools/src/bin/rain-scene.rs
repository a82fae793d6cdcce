//! Consumes a seed and a few sizes and produces the TOML text of a rain
//! scene: droplets at random (seeded) positions over a wide area above a
//! floor, in a domain with an open top and open sides, drawn from
//! `sparsph::random::SplitMix64`, so a seed means the same scene on every
//! machine. `scenes/rain.toml` is its output with the default arguments.

use clap::Parser;
use sparsph::random::SplitMix64;

/// Write a rain scene to standard output.
#[derive(Parser)]
#[command(about, after_help = "Example:\n  rain-scene > scenes/rain.toml")]
struct Args {
    /// Seed of the droplet positions.
    #[arg(long, default_value_t = 2026)]
    seed: u64,
    /// Number of droplets.
    #[arg(long, default_value_t = 64)]
    droplets: usize,
    /// Side of the square area the droplets fall over (m).
    #[arg(long, default_value_t = 1000.0)]
    area: f64,
    /// Droplet radius (m).
    #[arg(long, default_value_t = 0.025)]
    radius: f64,
}

fn main() {
    let args = Args::parse();
    let mut rng = SplitMix64::new(args.seed);
    let half = 0.5 * args.area;
    let margin = 100.0;
    println!(
        "# Rain: {} droplets of radius {} m at random positions (seed {}) over a {} m square,\n\
         # their lowest points 0.1 to 2 m above a damped floor; the top and the sides are open.\n\
         # Written by `cargo run -p sparsph-tools --bin rain-scene -- --seed {} --droplets {} \
         --area {} --radius {}`.",
        args.droplets,
        args.radius,
        args.seed,
        args.area,
        args.seed,
        args.droplets,
        args.area,
        args.radius
    );
    println!(
        r#"name = "rain"
description = "{} droplets falling over {} m onto a floor, open top and sides"
model = "course"
h = 0.01
dt = "auto"
cfl = 0.25
lattice = "exact"
frames = 41
frame_interval = 0.02

[domain]
min = [{lo}, 0.0, {lo}]
max = [{hi}, 3.0, {hi}]

[domain.walls]
default = "open"
y_min = "reflect"
"#,
        args.droplets,
        args.area,
        lo = -half - margin,
        hi = half + margin,
    );
    for _ in 0..args.droplets {
        let x = rng.uniform(-half, half);
        let z = rng.uniform(-half, half);
        let bottom = rng.uniform(0.1, 2.0);
        let speed = rng.uniform(1.0, 4.0);
        println!(
            "[[body]]\nshape = \"sphere\"\ncenter = [{x:.4}, {:.4}, {z:.4}]\nradius = {}\n\
             velocity = [0.0, {:.3}, 0.0]\n",
            bottom + args.radius,
            args.radius,
            -speed
        );
    }
}
