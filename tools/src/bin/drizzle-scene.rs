//! Consumes a seed and a few sizes and produces the TOML text of a drizzle
//! scene: raindrops of real sizes (1 to 3 mm across) at random (seeded)
//! places over kilometres, a few centimetres above a floor and falling at a
//! few m/s, in a `wcsph` domain with an open top and open sides, drawn from
//! `sparsph::random::SplitMix64`, so a seed means the same scene on every
//! machine. At its `h` the domain spans more cells per axis than 64-bit
//! keys hold, so it runs on 128-bit keys. `scenes/drizzle.toml` is its
//! output with the default arguments.

use clap::Parser;
use sparsph::random::SplitMix64;

/// Write a drizzle scene to standard output.
#[derive(Parser)]
#[command(about, after_help = "Example:\n  drizzle-scene > scenes/drizzle.toml")]
struct Args {
    /// Seed of the drops' places, sizes and speeds.
    #[arg(long, default_value_t = 2027)]
    seed: u64,
    /// Number of drops.
    #[arg(long, default_value_t = 100)]
    drops: usize,
    /// Side of the square area the drops fall over (m).
    #[arg(long, default_value_t = 2500.0)]
    area: f64,
    /// Free margin around the area, to the open sides (m).
    #[arg(long, default_value_t = 250.0)]
    margin: f64,
    /// Smallest and largest drop diameter (m).
    #[arg(long, num_args = 2, default_values_t = [0.001, 0.003])]
    diameter: Vec<f64>,
    /// Kernel support radius `h` (m); the spacing is `h / 2`.
    #[arg(long, default_value_t = 6e-4)]
    h: f64,
    /// Speed of sound (m/s): about 6 times the fastest drop at impact
    /// (Mach 0.18, density within about 3 % of the rest density), rather
    /// than the default 10 times, which would take 1.7 times the steps.
    #[arg(long, default_value_t = 25.0)]
    c0: f64,
}

fn main() {
    let args = Args::parse();
    let mut rng = SplitMix64::new(args.seed);
    let half = 0.5 * args.area;
    let (d_min, d_max) = (args.diameter[0], args.diameter[1]);
    println!(
        "# Drizzle: {} drops {} to {} mm across at random places (seed {}) over a {} m square,\n\
         # their lowest points 0.3 to 3 cm above a reflecting floor, falling at 1.5 to 4 m/s;\n\
         # the top and the sides are open. At h = {} m the {} m domain is {:.0} cells of 2h\n\
         # across, beyond the 2^21 - 2 of 64-bit keys: it runs on 128-bit keys. Water's surface\n\
         # tension 0.0728 N/m holds the drops together (its cohesion's bulk pressure, about 130 Pa at this\n\
         # spacing, compresses them by 0.02 % at c0 = 25 m/s).\n\
         # Written by `cargo run -p sparsph-tools --bin drizzle-scene -- --seed {} --drops {} \
         --area {} --margin {} --diameter {} {} --h {} --c0 {}`.",
        args.drops,
        d_min * 1e3,
        d_max * 1e3,
        args.seed,
        args.area,
        args.h,
        args.area + 2.0 * args.margin,
        (args.area + 2.0 * args.margin) / (2.0 * args.h),
        args.seed,
        args.drops,
        args.area,
        args.margin,
        d_min,
        d_max,
        args.h,
        args.c0
    );
    println!(
        r#"name = "drizzle"
description = "{} raindrops of 1 to 3 mm falling onto a floor over {} m, open top and sides"
model = "wcsph"
h = {}
c0 = {}
surface_tension = 0.0728
dt = "auto"
cfl = 0.25
lattice = "exact"
frames = 11
frame_interval = 0.005

[domain]
min = [{lo}, 0.0, {lo}]
max = [{hi}, 0.25, {hi}]

[domain.walls]
default = "open"
y_min = "reflect"
"#,
        args.drops,
        args.area,
        args.h,
        args.c0,
        lo = -half - args.margin,
        hi = half + args.margin,
    );
    for _ in 0..args.drops {
        let x = rng.uniform(-half, half);
        let z = rng.uniform(-half, half);
        let radius = 0.5 * rng.uniform(d_min, d_max);
        let bottom = rng.uniform(0.003, 0.03);
        let speed = rng.uniform(1.5, 4.0);
        println!(
            "[[body]]\nshape = \"sphere\"\ncenter = [{x:.4}, {:.5}, {z:.4}]\nradius = {radius:.6}\n\
             velocity = [0.0, {:.3}, 0.0]\n",
            bottom + radius,
            -speed
        );
    }
}
