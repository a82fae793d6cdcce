//! Consumes the parsed command line and produces the command's effect and
//! its terminal output: progress bar, summary line, surface figures, scene
//! list.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use crate::scene::{self, Scene};
use crate::surface::{self, folder};
use crate::{bench, io, run};

/// sparsph: SPH fluids for sparse scenes, with a spatial hash of occupied
/// cells only.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None)]
pub struct Args {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scene and write its frames as VTK files (.vtu + .pvd).
    #[command(after_help = "Examples:\n  \
        sparsph run                                  # the built-in dam break, into out/dam_break\n  \
        sparsph run scenes/drop.toml --out out/drop\n  \
        sparsph run --set h=0.025 --frames 40 --threads 2\n  \
        sparsph run --resume out/dam_break                   # continue after a crash or a kill")]
    Run(RunArgs),
    /// Reconstruct the fluid's free surface of a run's frames
    /// (NAME_surface_FFFF.vtu, with the fluid's velocity at every vertex,
    /// listed in NAME_surface.pvd).
    #[command(after_help = "Examples:\n  \
        sparsph surface out/dam_break                    # every frame\n  \
        sparsph surface out/dam_break --frames 0,10-20\n  \
        sparsph surface out/dam_break/dam_break.pvd --iso 0.5 --smoothing 10")]
    Surface(SurfaceArgs),
    /// Time the simulator without writing output.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Plan a run over several processes without running it: cut the
    /// scene's occupied cells into contiguous ranges along a space-filling
    /// curve and report each rank count's imbalance, halo and peers; the
    /// last line of each count is JSON.
    #[command(after_help = "Examples:\n  \
        sparsph partition --ranks 2,4,64                       # the dam break, N = 3380\n  \
        sparsph partition --set h=0.0125 --ranks 64,1024,4096 --curve morton\n  \
        sparsph partition scenes/rain.toml --ranks 4 --per-rank out/rain_ranks.csv\n  \
        sparsph partition --resume out/dam_break --ranks 4   # a run's newest checkpoint")]
    Partition(PartitionArgs),
    /// List the built-in scenes and the scene files in scenes/.
    Scenes {
        /// Folder to look for scene files in (default: `scenes`, when it
        /// exists).
        #[arg(long)]
        dir: Option<PathBuf>,
    },
}

/// The benchmarks of `sparsph bench`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Time full simulation steps of a scene (no output) and report
    /// particle-steps per second and memory per particle; the last line is
    /// JSON.
    #[command(after_help = "Examples:\n  \
        sparsph bench step                       # the dam break, N = 3380\n  \
        sparsph bench step --set h=0.0125        # N = 213 616\n  \
        sparsph bench step --set h=0.0125 --warmup 3000 --steps 60   # in the developed flow\n  \
        sparsph bench step --resume out/dam_break   # from the run's newest checkpoint\n  \
        sparsph bench step scenes/rain.toml --threads 1")]
    Step {
        /// A scene file, or the name of a built-in scene (default: dam_break).
        scene: Option<String>,
        /// Override a scene key, as in `sparsph run`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Untimed steps first.
        #[arg(long, default_value_t = 5)]
        warmup: usize,
        /// Timed steps (the median is reported).
        #[arg(long, default_value_t = 20)]
        steps: usize,
        /// Worker threads (default: one per core).
        #[arg(long)]
        threads: Option<usize>,
        /// Count the hash's lookups as `sparsph run --hash-stats` does (to
        /// measure its cost).
        #[arg(long)]
        hash_stats: bool,
        /// Start from the newest valid checkpoint of the run in DIR (its
        /// scene and state, e.g. a developed flow) instead of a scene's
        /// initial state; SCENE and `--set` are then not taken.
        #[arg(long, value_name = "DIR", conflicts_with_all = ["scene", "set"])]
        resume: Option<PathBuf>,
    },
    /// Time the neighbour search alone on generated points: the first
    /// build, then search steps (sort, table, full CSR lists) after small
    /// random displacements; the last line is JSON.
    #[command(after_help = "Examples:\n  \
        sparsph bench neighbors --points lattice --n 1000000 --radius 2\n  \
        sparsph bench neighbors --points droplets --n 1000000 --radius 2")]
    Neighbors {
        /// The point set.
        #[arg(long, value_enum, default_value_t = bench::PointSet::Lattice)]
        points: bench::PointSet,
        /// Points in all (the lattice takes the nearest cube).
        #[arg(long, default_value_t = 1_000_000)]
        n: usize,
        /// Search radius (the points are unit-spaced).
        #[arg(long, default_value_t = 2.0)]
        radius: f64,
        /// Timed search steps (the median is reported; at least 5 is usual).
        #[arg(long, default_value_t = 7)]
        steps: usize,
        /// Seed of the droplet places and the displacements.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Worker threads (default: one per core).
        #[arg(long)]
        threads: Option<usize>,
        /// Cell key width, to measure the cost of 128-bit keys on point
        /// sets that fit 64.
        #[arg(long, value_enum, default_value = "64", hide = true)]
        key: crate::hash::KeyWidth,
    },
    /// Time writing and reading one frame in each compression (`none`, `zlib`, `lz4`), raw
    /// and base64, and report bytes per particle; the last line is JSON.
    #[command(after_help = "Example:\n  \
        sparsph run --set h=0.0075 --frames 2 --steps-per-frame 200 --out out/big\n  \
        sparsph bench frame out/big/dam_break_0001.vtu")]
    Frame {
        /// A frame written by `sparsph run` (every point array present).
        frame: PathBuf,
        /// Writes (and reads) of each compression; the median is reported.
        #[arg(long, default_value_t = 5)]
        repeats: usize,
        /// Worker threads (default: one per core).
        #[arg(long)]
        threads: Option<usize>,
    },
}

/// Arguments of `sparsph run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// A scene file, or the name of a built-in scene (default: dam_break). A
    /// path that exists is the file, even where a built-in scene has that
    /// name (the run says so); `builtin:NAME` always means the built-in one.
    pub scene: Option<String>,
    /// Output folder (default: out/NAME, NAME being the scene's name). A new
    /// run replaces every file an earlier run of the same scene name wrote
    /// there (frames, .pvd, solids, surfaces, hash statistics, checkpoints),
    /// so no stale frame stays; a folder holding any other file is refused
    /// (see `--force`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Number of frames, frame 0 (the initial state) included.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub frames: Option<u32>,
    /// Steps between frames, whichever cadence the scene file uses (of this and
    /// `--frame-interval`, the last given wins).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..), overrides_with = "frame_interval")]
    pub steps_per_frame: Option<u32>,
    /// Simulated seconds between frames, whichever cadence the scene file uses (of this and
    /// `--steps-per-frame`, the last given wins).
    #[arg(long, value_name = "SECONDS", overrides_with = "steps_per_frame")]
    pub frame_interval: Option<f64>,
    /// Override a scene key, e.g. `--set h=0.025` or `--set domain.max=[2,1,1]`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Profile the spatial hash: write NAME_hash.csv (one row per frame:
    /// load, probe lengths, collision rates, clusters, particles per cell)
    /// and the headline figures into each frame's field data.
    #[arg(long)]
    pub hash_stats: bool,
    /// Write a checkpoint every N frames (frame 0 included; 0 for none;
    /// default 10). The two newest are kept.
    #[arg(long, value_name = "N")]
    pub checkpoint_every: Option<u32>,
    /// Continue the run in DIR from its newest valid checkpoint, with the
    /// settings it recorded; with `--frames N`, extend a finished or stopped
    /// run to N frames (the same frames as a run of N frames from the start).
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
    /// Write into an output folder that holds files this scene's runs did
    /// not write (they are left alone).
    #[arg(long)]
    pub force: bool,
    /// Reconstruct the fluid's free surface of each frame as it is written
    /// (as `sparsph surface` does with its defaults).
    #[arg(long)]
    pub surface: bool,
    /// Under `mpirun -n N` (a build with the `mpi` feature): the curve the
    /// ranks' territories follow.
    #[arg(long, value_enum, default_value_t = crate::distributed::Curve::Hilbert)]
    pub curve: crate::distributed::Curve,
}

/// Arguments of `sparsph partition`.
#[derive(Debug, clap::Args)]
pub struct PartitionArgs {
    /// A scene file, or the name of a built-in scene (default: dam_break).
    pub scene: Option<String>,
    /// Override a scene key, as in `sparsph run`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Rank counts to partition for, e.g. `4` or `64,1024,4096` (up to
    /// 65 536).
    #[arg(long, value_delimiter = ',', required = true,
          value_parser = clap::value_parser!(u32).range(1..=1 << 16))]
    pub ranks: Vec<u32>,
    /// The curve the ranks' ranges follow.
    #[arg(long, value_enum, default_value_t = crate::distributed::Curve::Hilbert)]
    pub curve: crate::distributed::Curve,
    /// Start from the newest valid checkpoint of the run in DIR (e.g. a
    /// developed flow) instead of a scene's initial state.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["scene", "set"])]
    pub resume: Option<PathBuf>,
    /// Write every rank's figures (cells, particles, cost, halo, sent,
    /// peers) of every rank count to this CSV file.
    #[arg(long, value_name = "FILE")]
    pub per_rank: Option<PathBuf>,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Arguments of `sparsph surface`.
#[derive(Debug, clap::Args)]
pub struct SurfaceArgs {
    /// A run's output folder, or its NAME.pvd.
    pub dir: PathBuf,
    /// Frames to reconstruct, by number: a list of numbers and ranges such
    /// as `0,5,10-20` (default: all).
    #[arg(long, value_name = "LIST")]
    pub frames: Option<String>,
    /// Where the surface lies: the fraction of the rest density at which
    /// the particles' density field is cut (lower puts it farther out).
    #[arg(long, default_value_t = surface::DEFAULT_ISO)]
    pub iso: f64,
    /// Edge of the marching-cubes cells, in particle spacings (smaller is
    /// finer and slower).
    #[arg(long, default_value_t = surface::DEFAULT_CUBE_SIZE)]
    pub cube_size: f64,
    /// Iterations of Laplacian smoothing of the mesh.
    #[arg(long, default_value_t = 0)]
    pub smoothing: u32,
    /// The run's support radius h (m), for frames that do not record it.
    #[arg(long, requires = "spacing")]
    pub h: Option<f64>,
    /// The run's particle spacing (m), for frames that do not record it.
    #[arg(long, requires = "h")]
    pub spacing: Option<f64>,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Command::Run(run_args) => run_scene(run_args),
        Command::Surface(surface_args) => surface_run(surface_args),
        Command::Partition(partition_args) => partition_run(partition_args),
        Command::Bench(BenchCommand::Step {
            scene,
            set,
            warmup,
            steps,
            threads,
            hash_stats,
            resume,
        }) => {
            let pool = thread_pool(threads)?;
            let report = match resume {
                Some(dir) => {
                    let (scene, sim) = pool.install(|| bench::from_checkpoint(&dir))?;
                    pool.install(|| bench::bench_simulation(&scene, sim, warmup, steps, hash_stats))
                }
                None => {
                    let scene = load_scene(scene.as_deref(), &set)?;
                    pool.install(|| bench::bench_steps(&scene, warmup, steps, hash_stats))
                }
            };
            println!(
                "{}: {} particles from t = {:.4} s, {} threads: {:.3} ms per step (median of {}; \
                 mean {:.3}), {:.3e} particle-steps/s, {:.0} B/particle allocated{}",
                report.scene,
                report.particles,
                report.start_time,
                report.threads,
                report.step_s * 1e3,
                report.steps,
                report.mean_step_s * 1e3,
                report.particle_steps_per_s,
                report.allocated_bytes_per_particle,
                report
                    .peak_rss_bytes
                    .map(|b| format!(
                        ", {:.0} B/particle peak RSS",
                        b as f64 / report.particles as f64
                    ))
                    .unwrap_or_default()
            );
            println!(
                "lists: {:.2} pairs/particle in {:.1} B/particle",
                report.listed_pairs_per_particle, report.list_bytes_per_particle
            );
            if report.boundary_samples > 0 {
                println!(
                    "solids: {} boundary samples, {:.1} B/sample",
                    report.boundary_samples, report.boundary_bytes_per_sample
                );
            }
            let t = &report.stages;
            println!(
                "stages (ms, medians): sort {:.3}, table {:.3}, neighbours {:.3}, density {:.3}, \
                 forces {:.3}, integrate {:.3}; {} searches in {} steps",
                t.sort * 1e3,
                t.table * 1e3,
                t.neighbors * 1e3,
                t.density * 1e3,
                t.forces * 1e3,
                t.integrate * 1e3,
                report.searches,
                report.steps
            );
            println!("{}", serde_json::to_string(&report)?);
            Ok(())
        }
        Command::Bench(BenchCommand::Neighbors {
            points,
            n,
            radius,
            steps,
            seed,
            threads,
            key,
        }) => {
            anyhow::ensure!(
                radius.is_finite() && radius > 0.0,
                "`--radius` must be a positive number, got {radius}"
            );
            anyhow::ensure!(n >= 1, "`--n` must be at least 1");
            let report = thread_pool(threads)?.install(|| {
                let cloud = bench::points(points, n, seed);
                bench::bench_neighbors(points, cloud, radius, steps, seed, key)
            });
            println!(
                "{:?}: {} points, radius {}, {} threads: build {:.4} s, step {:.4} s (median of {}), \
                 {} directed pairs, {:.0} B/point ({:.0} for the structure and lists){}",
                report.set,
                report.points,
                report.radius,
                report.threads,
                report.build_s,
                report.step_s,
                report.steps,
                report.pairs,
                report.bytes_per_point,
                report.structure_bytes_per_point,
                report
                    .peak_rss_per_point
                    .map(|b| format!(", {b:.0} B/point peak RSS"))
                    .unwrap_or_default()
            );
            println!(
                "step parts (s, medians): sort {:.4}, table {:.4}, lists {:.4}",
                report.sort_s, report.table_s, report.lists_s
            );
            println!("{}", serde_json::to_string(&report)?);
            Ok(())
        }
        Command::Bench(BenchCommand::Frame {
            frame,
            repeats,
            threads,
        }) => bench_frame(&frame, repeats, threads),
        Command::Scenes { dir } => list_scenes(dir.as_deref()),
    }
}

/// Loads a scene argument: an existing file (or any `.toml` path, so that a
/// missing file is reported as such), else a built-in name; `builtin:NAME`
/// is always the built-in scene. When a file shadows a built-in scene of
/// the same name, says which it took on standard error.
pub fn load_scene(scene: Option<&str>, overrides: &[String]) -> anyhow::Result<Scene> {
    let Some(s) = scene else {
        return Ok(Scene::built_in("dam_break", overrides)?);
    };
    if let Some(name) = s.strip_prefix("builtin:") {
        return Ok(Scene::built_in(name, overrides)?);
    }
    let path = Path::new(s);
    if !path.exists() && !s.ends_with(".toml") {
        return Ok(Scene::built_in(s, overrides)?);
    }
    if scene::BUILT_IN.iter().any(|(name, _)| *name == s) {
        eprintln!(
            "sparsph: `{s}` is a file here and a built-in scene; running the file {} \
             (`builtin:{s}` runs the built-in one)",
            path.display()
        );
    }
    Ok(Scene::from_file(path, overrides)?)
}

fn partition_run(args: PartitionArgs) -> anyhow::Result<()> {
    use crate::distributed;
    let pool = thread_pool(args.threads)?;
    let (scene, sim) = match &args.resume {
        Some(dir) => pool.install(|| bench::from_checkpoint(dir))?,
        None => {
            let scene = load_scene(args.scene.as_deref(), &args.set)?;
            let sim = pool.install(|| crate::Simulation::new(&scene));
            (scene, sim)
        }
    };
    let ranks: Vec<usize> = args.ranks.iter().map(|&n| n as usize).collect();
    let reports = pool.install(|| distributed::plan(&sim, args.curve, &ranks));
    for r in &reports {
        println!("{}", partition_line(&scene.name, r));
        println!("{}", serde_json::to_string(r)?);
    }
    if let Some(path) = &args.per_rank {
        std::fs::write(path, per_rank_csv(&reports))
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// The summary line of partition `r` of scene `name`.
fn partition_line(name: &str, r: &crate::distributed::PartitionReport) -> String {
    let kb = |b: u64| b as f64 / 1e3;
    format!(
        "{name}: {} particles in {} cells, {} ranks along the {:?} curve: imbalance {:.2} % \
         (particles {:.2} %), {} empty; halo {} particles ({:.2} % of all, at most {:.2} % \
         of a rank's own), peers at most {} (mean {:.1}); halo exchange {:.1} kB per step \
         (at most {:.1} kB into one rank)",
        r.particles,
        r.cells,
        r.ranks,
        r.curve,
        100.0 * r.imbalance,
        100.0 * r.particle_imbalance,
        r.empty_ranks,
        r.halo,
        100.0 * r.halo_fraction,
        100.0 * r.max_rank_halo_fraction,
        r.max_peers,
        r.mean_peers,
        kb(r.halo_bytes_per_step),
        kb(r.max_rank_halo_bytes_per_step),
    )
}

/// The per-rank rows of `reports` as CSV.
fn per_rank_csv(reports: &[crate::distributed::PartitionReport]) -> String {
    let mut csv = String::from("ranks,curve,rank,cells,particles,cost,halo,sent,peers\n");
    for r in reports {
        for k in &r.per_rank {
            csv += &format!(
                "{},{:?},{},{},{},{},{},{},{}\n",
                r.ranks, r.curve, k.rank, k.cells, k.particles, k.cost, k.halo, k.sent, k.peers
            );
        }
    }
    csv
}

fn thread_pool(threads: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        anyhow::ensure!(t >= 1, "`--threads` must be at least 1, got {t}");
        builder = builder.num_threads(t);
    }
    builder.build().context("cannot start the worker threads")
}

/// The flags of `flags` (name, whether given) that were given.
fn flags_given<'a>(flags: &[(&'a str, bool)]) -> Vec<&'a str> {
    flags
        .iter()
        .filter_map(|&(flag, given)| given.then_some(flag))
        .collect()
}

/// The run's name as its summary line gives it: the `.pvd`'s stem.
fn run_name(pvd: &Path) -> String {
    pvd.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn run_scene(args: RunArgs) -> anyhow::Result<()> {
    let pool = thread_pool(args.threads)?;
    let resuming = args.resume.is_some();
    if resuming {
        let given = flags_given(&[
            ("--out", args.out.is_some()),
            ("--steps-per-frame", args.steps_per_frame.is_some()),
            ("--frame-interval", args.frame_interval.is_some()),
            ("--set", !args.set.is_empty()),
            ("--hash-stats", args.hash_stats),
            ("--checkpoint-every", args.checkpoint_every.is_some()),
            ("--surface", args.surface),
        ]);
        anyhow::ensure!(
            given.is_empty(),
            "`--resume` continues with the settings the checkpoint recorded (only `--frames` may \
             extend it); drop {}",
            given.join(", ")
        );
    }
    let mut overrides = args.set.clone();
    if let Some(f) = args.frames {
        overrides.push(format!("frames={f}"));
    }
    if let Some(s) = args.steps_per_frame {
        overrides.push(format!("steps_per_frame={s}"));
    }
    if let Some(t) = args.frame_interval {
        overrides.push(format!("frame_interval={t:?}"));
    }
    let scene = match (&args.resume, &args.scene) {
        (Some(_), None) => None,
        _ => Some(load_scene(args.scene.as_deref(), &overrides)?),
    };
    #[cfg(feature = "mpi")]
    if let Some(world) = crate::distributed::mpi::Mpi::init() {
        use crate::distributed::comm::Comm;
        if world.size() > 1 {
            // MPI is called from this thread only (funneled): the stages'
            // parallel loops run on the global pool while it waits.
            drop(pool);
            let mut global = rayon::ThreadPoolBuilder::new();
            if let Some(t) = args.threads {
                global = global.num_threads(t);
            }
            global
                .build_global()
                .context("cannot start the worker threads")?;
            return run_distributed(&args, scene, world, rayon::current_num_threads());
        }
    }
    let frames = scene.as_ref().map_or(0, |s| s.frames);
    let bar = if std::io::stderr().is_terminal() {
        let bar = ProgressBar::new(frames as u64);
        bar.set_style(
            ProgressStyle::with_template("{bar:40} frame {pos}/{len} {msg} [{elapsed} < {eta}]")
                .expect("a valid template"),
        );
        bar
    } else {
        ProgressBar::hidden()
    };
    let progress = |frame: u32, sim: &crate::Simulation| {
        bar.set_position(frame as u64 + 1);
        bar.set_message(format!("t = {:.4} s", sim.time()));
    };
    let summary = match &args.resume {
        Some(dir) => pool.install(|| run::resume(dir, scene.as_ref(), args.frames, progress)),
        None => {
            let scene = scene.as_ref().expect("loaded above");
            let out = args
                .out
                .clone()
                .unwrap_or_else(|| Path::new("out").join(&scene.name));
            let settings = run::RunSettings {
                options: io::OutputOptions {
                    hash_stats: args.hash_stats,
                    surface: args.surface,
                },
                checkpoint_every: args
                    .checkpoint_every
                    .unwrap_or(run::DEFAULT_CHECKPOINT_EVERY),
                force: args.force,
            };
            pool.install(|| run::run(scene, &out, &settings, progress))
        }
    };
    bar.finish_and_clear();
    let summary = summary?;
    for skipped in &summary.skipped_checkpoints {
        eprintln!("sparsph: passed over {skipped}");
    }
    let removed = match (summary.emitted, summary.removed) {
        (0, 0) => String::new(),
        (0, r) => format!(" ({r} removed through open sides and sinks)"),
        (e, r) => format!(
            " at the start, {} at the end ({e} emitted, {r} removed through open sides and sinks)",
            summary.particles
        ),
    };
    let surfacing = if summary.surfacing.is_zero() {
        String::new()
    } else {
        format!(", {:.2} s surfaces", summary.surfacing.as_secs_f64())
    };
    println!(
        "{}: {} particles{removed}, {} steps ({} neighbour searches), {} frames in {:.2} s \
         wall ({:.2} s stepping{surfacing}), {:.3e} particle-steps/s, {} threads -> {}",
        run_name(&summary.pvd),
        summary.initial_particles,
        summary.steps,
        summary.searches,
        summary.frames,
        summary.wall.as_secs_f64(),
        summary.stepping.as_secs_f64(),
        summary.particle_steps_per_second(),
        pool.current_num_threads(),
        summary.pvd.display(),
    );
    Ok(())
}

/// `sparsph run` as one rank of a distributed run (`mpirun -n N`, N > 1):
/// refuses what distributed runs do not do yet, and prints the summary
/// on rank 0.
#[cfg(feature = "mpi")]
fn run_distributed(
    args: &RunArgs,
    scene: Option<crate::Scene>,
    world: crate::distributed::mpi::Mpi,
    threads: usize,
) -> anyhow::Result<()> {
    use crate::distributed::comm::Comm;
    use crate::distributed::run::{RankedSettings, resume_ranked, run_ranked};
    let refused = flags_given(&[
        ("--hash-stats", args.hash_stats),
        ("--surface", args.surface),
    ]);
    anyhow::ensure!(
        refused.is_empty(),
        "a distributed run (mpirun -n {}) writes no hash statistics or surfaces yet; drop {} \
         (or run `sparsph surface` on its folder afterwards)",
        world.size(),
        refused.join(", ")
    );
    let rank = world.rank();
    let settings = RankedSettings {
        curve: args.curve,
        force: args.force,
        checkpoint_every: args
            .checkpoint_every
            .unwrap_or(run::DEFAULT_CHECKPOINT_EVERY),
    };
    let ran = match &args.resume {
        Some(dir) => resume_ranked(dir, scene.as_ref(), args.frames, world, settings),
        None => {
            let scene = scene
                .as_ref()
                .expect("a run that does not resume loads its scene");
            let out = args
                .out
                .clone()
                .unwrap_or_else(|| Path::new("out").join(&scene.name));
            run_ranked(scene, &out, world, settings)
        }
    };
    let s = match ran {
        Ok(s) => s,
        // Every rank holds the same error: rank 0 reports it (and the
        // job's exit code), the others end quietly.
        Err(_) if rank != 0 => return Ok(()),
        Err(e) => return Err(e.into()),
    };
    if rank == 0 {
        let steps = s.steps.max(1);
        println!(
            "{}: {} particles at the end, {} steps ({} neighbour searches), {} frames in {:.2} s \
             wall ({:.2} s stepping), {} ranks x {threads} threads, {:.0} bytes per step \
             exchanged in all ({:.0} by the busiest rank), {} rebalances on rank 0 -> {}",
            run_name(&s.pvd),
            s.particles,
            s.steps,
            s.searches,
            s.frames,
            s.wall.as_secs_f64(),
            s.stepping.as_secs_f64(),
            s.ranks,
            s.particle_bytes as f64 / steps as f64,
            s.most_particle_bytes as f64 / steps as f64,
            s.traffic.rebalances,
            s.pvd.display(),
        );
    }
    Ok(())
}

fn bench_frame(path: &Path, repeats: usize, threads: Option<usize>) -> anyhow::Result<()> {
    let frame = io::vtk::read_vtu(path)?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let pool = thread_pool(threads)?;
    let reports = pool.install(|| bench::bench_frame(&frame, dir, repeats))?;
    for r in &reports {
        println!(
            "{:<5} {:<6} {} particles, {} threads: write {:.4} s, read {:.4} s (medians of {}), \
             {:.1} B/particle",
            r.compression.word(),
            format!("{:?}", r.encoding).to_lowercase(),
            r.particles,
            pool.current_num_threads(),
            r.write_s,
            r.read_s,
            repeats.max(1),
            r.bytes_per_particle
        );
    }
    println!("{}", serde_json::to_string(&reports)?);
    Ok(())
}

fn surface_run(args: SurfaceArgs) -> anyhow::Result<()> {
    let pool = thread_pool(args.threads)?;
    let request = folder::Request {
        frames: args.frames.as_deref().map(frame_list).transpose()?,
        settings: surface::Settings {
            iso: args.iso,
            cube_size: args.cube_size,
            smoothing: args.smoothing,
        },
        geometry: match (args.h, args.spacing) {
            (Some(h), Some(spacing)) => {
                for (flag, value) in [("--h", h), ("--spacing", spacing)] {
                    anyhow::ensure!(
                        value.is_finite() && value > 0.0,
                        "`{flag}` must be a length > 0, got {value}"
                    );
                }
                Some(surface::Geometry {
                    support_radius: h,
                    spacing,
                })
            }
            _ => None,
        },
    };
    let bar = if std::io::stderr().is_terminal() {
        let bar = ProgressBar::new_spinner();
        bar.set_style(
            ProgressStyle::with_template("{spinner} surface of frame {msg} [{elapsed}]")
                .expect("a valid template"),
        );
        bar
    } else {
        ProgressBar::hidden()
    };
    let summary = pool.install(|| {
        folder::reconstruct_folder(&args.dir, &request, |s| {
            bar.set_message(format!("{} ({} triangles)", s.frame, s.triangles));
            bar.tick();
        })
    });
    bar.finish_and_clear();
    let summary = summary?;
    print_surfaces(&summary, pool.current_num_threads());
    Ok(())
}

/// The summary line of `sparsph surface`.
fn print_surfaces(summary: &folder::FolderSummary, threads: usize) {
    let n = summary.surfaces.len();
    let reconstruction: f64 = summary
        .surfaces
        .iter()
        .map(|s| s.reconstruction.as_secs_f64())
        .sum();
    let most = summary
        .surfaces
        .iter()
        .max_by_key(|s| s.particles)
        .map(|s| {
            format!(
                "; largest frame {}: {} particles -> {} triangles in {:.3} s",
                s.frame,
                s.particles,
                s.triangles,
                s.reconstruction.as_secs_f64()
            )
        })
        .unwrap_or_default();
    println!(
        "{}: {n} surfaces in {:.2} s wall ({:.3} s per frame reconstructing{most}), {threads} \
         threads -> {}",
        summary.name,
        summary.wall.as_secs_f64(),
        reconstruction / n.max(1) as f64,
        summary.pvd.display()
    );
}

/// Parses `--frames`: numbers and inclusive ranges `A-B`, comma-separated.
fn frame_list(text: &str) -> anyhow::Result<Vec<u32>> {
    let number = |s: &str| {
        s.trim().parse::<u32>().with_context(|| {
            format!("`--frames` takes numbers and ranges like `0,5,10-20`, got `{s}` in `{text}`")
        })
    };
    let mut frames = Vec::new();
    for item in text.split(',') {
        match item.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (number(a)?, number(b)?);
                anyhow::ensure!(a <= b, "`--frames`: the range `{item}` runs backwards");
                frames.extend(a..=b);
            }
            None => frames.push(number(item)?),
        }
    }
    frames.sort_unstable();
    frames.dedup();
    Ok(frames)
}

fn list_scenes(given: Option<&Path>) -> anyhow::Result<()> {
    let dir = given.unwrap_or(Path::new("scenes"));
    let mut files: Vec<PathBuf> = match std::fs::read_dir(dir) {
        Ok(entries) => entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect(),
        Err(e) if given.is_some() => {
            anyhow::bail!("cannot read the scene folder {}: {e}", dir.display())
        }
        Err(_) => Vec::new(),
    };
    files.sort();
    for (name, text) in scene::BUILT_IN {
        let s = Scene::parse(text, name, name, &[])?;
        println!("{name:<14} {:<26} {}", "(built in)", s.description);
    }
    for path in files {
        match Scene::from_file(&path, &[]) {
            Ok(s) => println!("{:<14} {:<26} {}", s.name, path.display(), s.description),
            Err(e) => println!("{:<14} {:<26} invalid: {e}", "?", path.display()),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_lists_take_numbers_and_ranges_in_any_order() {
        assert_eq!(frame_list("7,0-2, 5,1").unwrap(), [0, 1, 2, 5, 7]);
        for bad in ["", "a", "3-1", "1-", "-2"] {
            let err = frame_list(bad).unwrap_err().to_string();
            assert!(err.contains("--frames"), "{bad:?}: {err}");
        }
    }
}
