//! Consumes a scene (or a `.vtu` frame) and produces a profile of the
//! spatial hash on its real cell keys and on hostile key sets: probe
//! lengths for hits and misses, collision rates and clusters for every hash
//! function, key order, probing scheme and load factor, beside Knuth's
//! expectation for random keys; lookup times, hashbrown's included. Keys
//! are 64-bit (Morton, Hilbert, row-major) where the cells fit them and
//! 128-bit Morton keys always (`morton128`), so a wide-keyed scene is
//! profiled as the simulator keys it. Prints a table, and with `--out DIR`
//! writes `hash_profile.csv` and two plots.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Parser;
use glam::{DVec3, I64Vec3};
use plotters::prelude::*;
use sparsph::Scene;
use sparsph::Simulation;
use sparsph::hash::order::KeyOrder;
use sparsph::hash::profile::{
    Profile, Variant, capacity_for_load, knuth_linear, profile, profile_keyed, stencil_lookups,
    time_lookups,
};
use sparsph::hash::table::{HashFunction, Probing, TableConfig};
use sparsph::hash::{CellGeometry, CellKey, CellSize};
use sparsph::io::vtk::read_frame;
use sparsph::random::SplitMix64;

/// Profile the spatial hash on a scene's cell keys and on hostile key sets.
#[derive(Parser)]
#[command(
    about,
    after_help = "Examples:\n  hash-profile scenes/rain.toml --out out/hash-profile\n  \
                  hash-profile dam_break\n  hash-profile out/splash/splash_0010.vtu --h 0.02"
)]
struct Args {
    /// A scene file, a built-in scene name, or a `.vtu` frame.
    input: String,
    /// Override a scene key, as in `sparsph run`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Cell side (m) for a `.vtu` frame (a scene gives its own `h`).
    #[arg(long, default_value_t = 0.05)]
    h: f64,
    /// Folder for the CSV file and the plots.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Timing passes per variant (the best is kept).
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Leave out the hostile key sets.
    #[arg(long)]
    no_hostile: bool,
}

/// The load factors of the sweep.
const LOADS: [f64; 10] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95];
const PROBINGS: [Probing; 2] = [Probing::Linear, Probing::Quadratic];

/// A named set of occupied cells, in Morton order.
struct KeySet {
    name: String,
    cells: Vec<I64Vec3>,
}

fn sorted(name: &str, mut cells: Vec<I64Vec3>) -> KeySet {
    cells.sort_by_key(|&c| u128::encode_unchecked(c));
    cells.dedup();
    KeySet {
        name: name.into(),
        cells,
    }
}

/// The occupied cells of the input.
fn input_cells(args: &Args) -> anyhow::Result<(String, Vec<I64Vec3>, TableConfig)> {
    if args.input.ends_with(".vtu") || args.input.ends_with(".pvtu") {
        let frame = read_frame(Path::new(&args.input))?;
        anyhow::ensure!(
            !frame.positions.is_empty(),
            "{}: the frame has no particles",
            args.input
        );
        let (lo, hi) = frame
            .positions
            .iter()
            .fold((DVec3::MAX, DVec3::MIN), |(lo, hi), &x| {
                (lo.min(x), hi.max(x))
            });
        let geometry = CellGeometry::new(0.5 * (lo + hi), args.h, CellSize::H);
        let cells = frame
            .positions
            .iter()
            .map(|&x| geometry.cell_of(x))
            .collect();
        let name = Path::new(&args.input)
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        return Ok((name, cells, TableConfig::default()));
    }
    let scene = if Path::new(&args.input).exists() || args.input.ends_with(".toml") {
        Scene::from_file(Path::new(&args.input), &args.set)?
    } else {
        Scene::built_in(&args.input, &args.set)?
    };
    let sim = Simulation::new(&scene);
    let cells = sim.hash().occupied_cells();
    Ok((scene.name.clone(), cells, scene.hash))
}

/// At most this many stencil lookups of a set are run through each
/// variant (an even sample of the stream): degenerate variants (the masked
/// key of a row-major index on a block) probe thousands of slots per
/// lookup, and the sweep must still end in seconds.
const MAX_LOOKUPS: usize = 60_000;

/// Every `k`-th lookup, so that at most [`MAX_LOOKUPS`] remain.
fn sample(lookups: Vec<(I64Vec3, bool)>) -> Vec<(I64Vec3, bool)> {
    let stride = lookups.len().div_ceil(MAX_LOOKUPS).max(1);
    lookups.into_iter().step_by(stride).collect()
}

/// Key sets that stress a hash, 4 096 cells each.
fn hostile() -> Vec<KeySet> {
    let cube = |side: i64| {
        (0..side * side * side)
            .map(move |n| I64Vec3::new(n % side, (n / side) % side, n / (side * side)))
    };
    let sheet = (0..64 * 64)
        .map(|n| I64Vec3::new(n % 64, 0, n / 64))
        .collect();
    let line = (0..4096).map(|n| I64Vec3::new(n, 0, 0)).collect();
    let mut rng = SplitMix64::new(0x2545_f491_4f6c_dd1d);
    let mut droplets = Vec::new();
    for _ in 0..64 {
        let x = rng.below(1_000_000) as i64 - 500_000;
        let y = rng.below(1_000) as i64;
        let z = rng.below(1_000_000) as i64 - 500_000;
        let centre = I64Vec3::new(x, y, z);
        droplets.extend(cube(4).map(|c| centre + c));
    }
    // The same droplets spread over 2^31 cells per axis: wide keys only.
    let far = droplets
        .iter()
        .map(|&c| {
            let d = c.div_euclid(I64Vec3::splat(4));
            c + d * I64Vec3::new(2047, 2_000_000, 2047)
        })
        .collect();
    vec![
        sorted("dense block 16^3", cube(16).collect()),
        sorted("thin sheet 64x1x64", sheet),
        sorted("line of 4096", line),
        sorted("64 far droplets of 4^3", droplets),
        sorted(
            "stride-8 lattice (low bits shared)",
            cube(16).map(|c| c * 8).collect(),
        ),
        sorted("64 droplets of 4^3 over 2^31 cells", far),
    ]
}

/// How the cells of a set become keys.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Keying {
    /// 64-bit keys in this order (cells inside the narrow range only).
    Narrow(KeyOrder),
    /// 128-bit Morton keys, what wide-keyed scenes use.
    WideMorton,
}

impl Keying {
    fn name(self) -> &'static str {
        match self {
            Keying::Narrow(order) => order.name(),
            Keying::WideMorton => "morton128",
        }
    }

    /// Morton keys of either width (the orders the simulator uses).
    fn is_morton(self) -> bool {
        matches!(self, Keying::Narrow(KeyOrder::Morton) | Keying::WideMorton)
    }

    /// Runs one variant over `cells` with these keys.
    fn profile(self, cells: &[I64Vec3], lookups: &[(I64Vec3, bool)], v: Variant) -> Profile {
        match self {
            Keying::Narrow(order) => profile(
                cells, lookups, order, v.hash, v.probing, v.capacity, v.repeats,
            ),
            Keying::WideMorton => profile_keyed(cells, lookups, u128::encode_unchecked, v),
        }
    }
}

/// True when every cell of `cells` and its ring have 64-bit keys.
fn narrow_fits(cells: &[I64Vec3]) -> bool {
    cells
        .iter()
        .all(|&c| u64::in_range(c - I64Vec3::ONE) && u64::in_range(c + I64Vec3::ONE))
}

/// One measured variant.
struct Row {
    set: String,
    order: Keying,
    hash: HashFunction,
    probing: Probing,
    profile: Profile,
}

fn variants(narrow: bool) -> Vec<(Keying, HashFunction, Probing)> {
    let mut v = Vec::new();
    let narrow_orders = KeyOrder::ALL.map(Keying::Narrow);
    let orders = narrow_orders.iter().filter(|_| narrow);
    for &order in orders.chain(&[Keying::WideMorton]) {
        for hash in HashFunction::ALL {
            // Teschner's hash reads coordinates: the key order does not apply.
            if hash == HashFunction::Teschner && !order.is_morton() {
                continue;
            }
            for probing in PROBINGS {
                v.push((order, hash, probing));
            }
        }
    }
    v
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let (name, cells, default) = input_cells(&args)?;
    let mut sets = vec![sorted(&format!("{name} (scene)"), cells)];
    if !args.no_hostile {
        sets.extend(hostile());
    }
    let mut rows = Vec::new();
    let mut report = String::new();
    let mut printed = 0usize;
    for set in &sets {
        let narrow = narrow_fits(&set.cells);
        let all_lookups = sample(stencil_lookups::<u128>(&set.cells));
        // The table as the simulator sizes it (the scene's maximum load).
        let capacity = capacity_for_load(set.cells.len(), default.max_load);
        writeln!(
            report,
            "\n{}: {} occupied cells, {} stencil lookups sampled ({:.1} % empty); table of {} slots, load {:.3}",
            set.name,
            set.cells.len(),
            all_lookups.len(),
            100.0 * all_lookups.iter().filter(|l| !l.1).count() as f64
                / all_lookups.len().max(1) as f64,
            capacity,
            set.cells.len() as f64 / capacity as f64
        )?;
        let (knuth_hit, knuth_miss) = knuth_linear(set.cells.len() as f64 / capacity as f64);
        writeln!(
            report,
            "  {:<10} {:<10} {:<9} {:>9} {:>9} {:>10} {:>10} {:>8} {:>8} {:>8}   (Knuth, random keys: hit {knuth_hit:.2}, miss {knuth_miss:.2})",
            "order",
            "hash",
            "probing",
            "hit mean",
            "hit max",
            "miss mean",
            "miss max",
            "coll.",
            "cluster",
            "ns/look"
        )?;
        for (order, hash, probing) in variants(narrow) {
            let variant = Variant {
                hash,
                probing,
                capacity,
                repeats: args.repeats,
            };
            let p = order.profile(&set.cells, &all_lookups, variant);
            writeln!(
                report,
                "  {:<10} {:<10} {:<9} {:>9.3} {:>9} {:>10.3} {:>10} {:>8.3} {:>8} {:>8.2}",
                order.name(),
                hash.name(),
                format!("{probing:?}").to_lowercase(),
                p.hits.mean(),
                p.hits.max(),
                p.misses.mean(),
                p.misses.max(),
                (p.hits.collision_rate() * p.hits.total() as f64
                    + p.misses.collision_rate() * p.misses.total() as f64)
                    / (p.hits.total() + p.misses.total()).max(1) as f64,
                p.longest_cluster,
                p.ns_per_lookup
            )?;
            rows.push(Row {
                set: set.name.clone(),
                order,
                hash,
                probing,
                profile: p,
            });
            // The load sweep: a Morton-order prefix of the cells (a
            // spatially coherent part of the same set) fills a table of
            // a power-of-two size to each load.
            for &load in &LOADS {
                let cap = (set.cells.len() as f64 / load).floor().max(8.0) as usize;
                let cap = if cap.is_power_of_two() {
                    cap
                } else {
                    cap.next_power_of_two() / 2
                }
                .max(8);
                let m = ((load * cap as f64).floor() as usize)
                    .min(set.cells.len())
                    .min(cap - 1);
                if m == 0 {
                    continue;
                }
                let subset = &set.cells[..m];
                let lookups = sample(stencil_lookups::<u128>(subset));
                let variant = Variant {
                    hash,
                    probing,
                    capacity: cap,
                    repeats: 1,
                };
                let p = order.profile(subset, &lookups, variant);
                rows.push(Row {
                    set: format!("{} @ {load}", set.name),
                    order,
                    hash,
                    probing,
                    profile: p,
                });
            }
        }
        let map_ns = if narrow {
            hashbrown_ns::<u64>(&set.cells, &all_lookups, args.repeats)
        } else {
            hashbrown_ns::<u128>(&set.cells, &all_lookups, args.repeats)
        };
        writeln!(
            report,
            "  hashbrown HashMap with ahash (fixed seed), same lookups: {map_ns:.2} ns/lookup"
        )?;
        print!("{}", &report[printed..]);
        printed = report.len();
    }
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        std::fs::write(out.join("hash_profile.txt"), &report)?;
        write_csv(&out.join("hash_profile.csv"), &rows)?;
        let keying = if narrow_fits(&sets[0].cells) {
            Keying::Narrow(KeyOrder::Morton)
        } else {
            Keying::WideMorton
        };
        plot_sweep(
            &out.join("probes_vs_load.svg"),
            &rows,
            &sets[0].name,
            keying,
        )?;
        plot_histogram(
            &out.join("probe_histogram.svg"),
            &rows,
            &sets[0].name,
            default,
        )?;
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

/// ns per lookup of hashbrown's `HashMap` (ahash, fixed seeds) on the same
/// Morton keys (of width `K`) and lookup stream.
fn hashbrown_ns<K: CellKey>(cells: &[I64Vec3], lookups: &[(I64Vec3, bool)], repeats: usize) -> f64 {
    let state = ahash::RandomState::with_seeds(1, 2, 3, 4);
    let mut map: hashbrown::HashMap<K, (u32, u32), _> = hashbrown::HashMap::with_hasher(state);
    for (i, &c) in cells.iter().enumerate() {
        map.insert(K::encode_unchecked(c), (i as u32, i as u32 + 1));
    }
    let keys: Vec<K> = lookups
        .iter()
        .map(|&(c, _)| K::encode_unchecked(c))
        .collect();
    time_lookups(&keys, repeats, |k| map.get(&k).map_or(0, |r| r.1))
}

fn write_csv(path: &Path, rows: &[Row]) -> anyhow::Result<()> {
    let mut csv = String::from(
        "set,order,hash,probing,cells,capacity,load,hit_mean,hit_max,miss_mean,miss_max,\
         insert_collision_rate,hit_collision_rate,miss_collision_rate,longest_cluster,\
         ns_per_lookup,knuth_hit,knuth_miss\n",
    );
    for r in rows {
        let p = &r.profile;
        let (kh, km) = knuth_linear(p.load);
        writeln!(
            csv,
            "\"{}\",{},{},{:?},{},{},{:.4},{:.4},{},{:.4},{},{:.4},{:.4},{:.4},{},{:.3},{:.4},{:.4}",
            r.set,
            r.order.name(),
            r.hash.name(),
            r.probing,
            p.cells,
            p.capacity,
            p.load,
            p.hits.mean(),
            p.hits.max(),
            p.misses.mean(),
            p.misses.max(),
            p.inserts.collision_rate(),
            p.hits.collision_rate(),
            p.misses.collision_rate(),
            p.longest_cluster,
            p.ns_per_lookup,
            kh,
            km
        )?;
    }
    std::fs::write(path, csv).with_context(|| format!("writing {}", path.display()))
}

const COLOURS: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
];

/// Mean probes per hit and per miss against load, one line per hash
/// function (Morton keys, linear probing), with Knuth's curves.
fn plot_sweep(path: &Path, rows: &[Row], scene: &str, keying: Keying) -> anyhow::Result<()> {
    let root = SVGBackend::new(path, (1000, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(500);
    for (k, area) in [left, right].into_iter().enumerate() {
        let title = if k == 0 {
            "Probes per hit"
        } else {
            "Probes per miss"
        };
        let mut chart = ChartBuilder::on(&area)
            .caption(
                format!("{title}: {scene}, {} keys, linear", keying.name()),
                ("sans-serif", 15),
            )
            .margin(10)
            .x_label_area_size(34)
            .y_label_area_size(40)
            .build_cartesian_2d(0.0..1.0, (1.0..12.0).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("load factor")
            .y_desc("mean slots read")
            .draw()?;
        let knuth: Vec<(f64, f64)> = (1..=95)
            .map(|i| {
                let a = i as f64 / 100.0;
                let (h, m) = knuth_linear(a);
                (a, if k == 0 { h } else { m })
            })
            .collect();
        chart
            .draw_series(LineSeries::new(knuth, BLACK.stroke_width(1)))?
            .label("Knuth, random keys")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        for (hash, colour) in HashFunction::ALL.into_iter().zip(COLOURS) {
            let mut points: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| {
                    r.set.starts_with(scene)
                        && r.set.contains(" @ ")
                        && r.hash == hash
                        && r.order == keying
                        && r.probing == Probing::Linear
                })
                .map(|r| {
                    (
                        r.profile.load,
                        if k == 0 {
                            r.profile.hits.mean()
                        } else {
                            r.profile.misses.mean()
                        },
                    )
                })
                .collect();
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart
                .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))?
                .label(hash.name())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            chart.draw_series(
                points
                    .into_iter()
                    .map(|p| Circle::new(p, 3, colour.filled())),
            )?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// The distribution of probe lengths of hits and misses with the scene's
/// configuration (at its real load), against the course's masked key.
fn plot_histogram(
    path: &Path,
    rows: &[Row],
    scene: &str,
    default: TableConfig,
) -> anyhow::Result<()> {
    let pick = |hash: HashFunction| {
        rows.iter().find(|r| {
            r.set.starts_with(scene)
                && !r.set.contains(" @ ")
                && r.hash == hash
                && r.order.is_morton()
                && r.probing == default.probing
        })
    };
    let series: Vec<(&str, &Row)> = [
        (default.hash.name(), pick(default.hash)),
        ("masked", pick(HashFunction::Masked)),
    ]
    .into_iter()
    .filter_map(|(n, r)| r.map(|r| (n, r)))
    .collect();
    let longest = series
        .iter()
        .map(|(_, r)| r.profile.misses.max().max(r.profile.hits.max()))
        .max()
        .unwrap_or(1)
        .min(40);
    let root = SVGBackend::new(path, (1000, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(500);
    for (k, area) in [left, right].into_iter().enumerate() {
        let title = if k == 0 { "hits" } else { "misses" };
        let mut chart = ChartBuilder::on(&area)
            .caption(
                format!("Probe lengths of {title}: {scene}"),
                ("sans-serif", 15),
            )
            .margin(10)
            .x_label_area_size(34)
            .y_label_area_size(48)
            .build_cartesian_2d(0.5..longest as f64 + 0.5, 0.0..1.0)?;
        chart
            .configure_mesh()
            .x_desc("slots read")
            .y_desc("share of lookups")
            .draw()?;
        for (n, ((name, row), colour)) in series.iter().zip(COLOURS).enumerate() {
            let h = if k == 0 {
                &row.profile.hits
            } else {
                &row.profile.misses
            };
            let total = h.total().max(1) as f64;
            let offset = if n == 0 { -0.2 } else { 0.2 };
            chart
                .draw_series(h.counts.iter().enumerate().take(longest).map(|(i, &c)| {
                    let x = i as f64 + 1.0 + offset;
                    Rectangle::new(
                        [(x - 0.18, 0.0), (x + 0.18, c as f64 / total)],
                        colour.filled(),
                    )
                }))?
                .label(format!("{name} (load {:.2})", row.profile.load))
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled())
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
