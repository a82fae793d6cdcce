//! Consumes the built binary (with the `mpi` feature) started by `mpirun`
//! on 1 to 4 processes and produces checks of distributed runs: frames
//! bit-identical to the run of one process (positions, velocities and
//! densities by id) for the dam break, the rain scene and a `wcsph` scene;
//! a scene's probes file byte-identical to that of one process;
//! a rank that fails stops the job with an error naming it; a rank that is
//! killed stops the job instead of hanging it, and the run resumes from its
//! checkpoint on another number of processes with the same frames.
//!
//! Needs `mpirun` (Debian: openmpi-bin); `.ci/run` installs it and runs
//! `cargo test --release --features mpi --test mpi`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use sparsph::io::vtk::read_frame;

#[path = "common/frames.rs"]
mod frames;
use frames::by_id;

fn sparsph() -> &'static str {
    env!("CARGO_BIN_EXE_sparsph")
}

/// `mpirun -n ranks sparsph ARGS` (as root where the tests run as root).
fn mpirun(ranks: usize, args: &[&str]) -> Command {
    let mut c = Command::new("mpirun");
    c.args(["-n", &ranks.to_string(), "--oversubscribe", sparsph()])
        .args(args)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_rmaps_base_oversubscribe", "1");
    c
}

fn succeeded(output: Output, what: &str) -> String {
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "{what} failed: {}\n{stdout}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

fn shipped(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(format!("scenes/{name}.toml"))
        .display()
        .to_string()
}

/// Runs the scene `scene` (with `args`) as one process and on each of
/// `ranks` processes, and checks every frame bit for bit; returns what
/// each distributed run printed.
fn check_equal_to_one_process(
    scene: &str,
    name: &str,
    args: &[&str],
    ranks: &[usize],
) -> Vec<String> {
    let mut printed = Vec::new();
    let dir = tempfile::tempdir().unwrap();
    let single = dir.path().join("single");
    let out = single.display().to_string();
    let mut one = Command::new(sparsph());
    one.args(["run", scene, "--out", &out, "--checkpoint-every", "0"])
        .args(args);
    succeeded(one.output().unwrap(), "the run of one process");
    let frames = std::fs::read_dir(&single)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "vtu")
        })
        .count() as u32;
    assert!(frames >= 2, "{frames} frames");
    for &n in ranks {
        let many: PathBuf = dir.path().join(format!("ranks{n}"));
        let out = many.display().to_string();
        let mut run = mpirun(
            n,
            &[
                "run",
                scene,
                "--out",
                &out,
                "--threads",
                "1",
                "--checkpoint-every",
                "0",
            ],
        );
        run.args(args);
        let stdout = succeeded(run.output().unwrap(), &format!("the run on {n} ranks"));
        for frame in 0..frames {
            let a = read_frame(&single.join(format!("{name}_{frame:04}.vtu"))).unwrap();
            let file = match n {
                1 => format!("{name}_{frame:04}.vtu"),
                _ => format!("{name}_{frame:04}.pvtu"),
            };
            let b = read_frame(&many.join(file)).unwrap();
            assert_eq!(
                a.time.to_bits(),
                b.time.to_bits(),
                "{n} ranks, frame {frame}"
            );
            let (a, b) = (by_id(&a), by_id(&b));
            assert_eq!(a.len(), b.len(), "{name} on {n} ranks, frame {frame}");
            if let Some(k) = (0..a.len()).find(|&k| a[k] != b[k]) {
                panic!(
                    "{name} on {n} ranks, frame {frame}: {:?} vs {:?}\n{stdout}",
                    a[k], b[k]
                );
            }
        }
        eprintln!("{name} on {n} ranks: {}", stdout.trim());
        printed.push(stdout);
    }
    printed
}

#[test]
fn the_dam_break_on_1_to_4_processes_is_bit_identical_to_one_process() {
    check_equal_to_one_process("dam_break", "dam_break", &["--frames", "6"], &[1, 2, 3, 4]);
}

#[test]
fn rain_on_2_and_4_processes_is_bit_identical_and_exchanges_nothing() {
    let args = ["--frames", "4", "--frame-interval", "0.004"];
    for printed in check_equal_to_one_process(&shipped("rain"), "rain", &args, &[2, 4]) {
        assert!(
            printed.contains(" 0 bytes per step exchanged in all"),
            "{printed}"
        );
    }
}

#[test]
fn wcsph_on_2_and_3_processes_is_bit_identical_to_one_process() {
    let args = ["--frames", "4", "--set", "model=\"wcsph\""];
    check_equal_to_one_process(&shipped("martin_moyce"), "martin_moyce", &args, &[2, 3]);
}

#[test]
fn a_scenes_probes_file_on_2_processes_is_that_of_one_process() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("probed.toml");
    std::fs::write(
        &scene,
        "model = \"wcsph\"\nspacing = 0.01\nlattice = \"staggered\"\ndt = \"auto\"\n\
         frames = 4\nframe_interval = 0.02\n\
         [domain]\nmin = [0.0, 0.0, 0.0]\nmax = [0.3, 0.25, 0.04]\n\
         [[body]]\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.1, 0.2, 0.04]\n\
         [[probe]]\nname = \"wall\"\nposition = [0.3, 0.01, 0.02]\nfilter = 0.005\n\
         [[probe]]\nname = \"back\"\nposition = [0.0, 0.05, 0.02]\n\
         [[gauge]]\nname = \"column\"\nposition = [0.03, 0.0, 0.02]\n",
    )
    .unwrap();
    let scene = scene.display().to_string();
    let run = |ranks: usize| {
        let out = dir.path().join(format!("ranks{ranks}"));
        let path = out.display().to_string();
        let args = ["run", &scene, "--out", &path, "--threads", "1"];
        let output = match ranks {
            1 => Command::new(sparsph()).args(args).output().unwrap(),
            n => mpirun(n, &args).output().unwrap(),
        };
        succeeded(output, &format!("the run on {ranks} ranks"));
        std::fs::read(out.join("probed_probes.csv")).unwrap()
    };
    let (one, two) = (run(1), run(2));
    assert!(one.len() > 1000, "{} bytes", one.len());
    assert!(one == two, "the probes file differs on 2 ranks");
}

#[test]
fn a_rank_that_fails_stops_the_job_with_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bad").display().to_string();
    // A step ten times too long: the run leaves the physical range.
    let args = ["run", "--frames", "20", "--set", "dt=0.01", "--out", &out];
    let output = mpirun(2, &args).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains("stopped the distributed run: the simulation left the physical range"),
        "{stderr}"
    );
    assert!(
        stderr.contains("rank 0 of 2") || stderr.contains("rank 1 of 2"),
        "{stderr}"
    );
    assert!(
        Path::new(&out).join("dam_break_0000.pvtu").exists(),
        "frames before are kept"
    );
}

/// Waits until the run in `out` has written the `.pvtu` of `frame`, then
/// sends `signal` to one of the job's ranks; returns the ranks' pids.
fn signal_a_rank_after(
    job: &std::process::Child,
    out: &str,
    frame: u32,
    signal: &str,
) -> Vec<String> {
    let started = Instant::now();
    while !Path::new(out)
        .join(format!("dam_break_{frame:04}.pvtu"))
        .exists()
    {
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "the job never wrote frame {frame}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let ranks = Command::new("pgrep").args(["-f", out]).output().unwrap();
    let pids: Vec<String> = String::from_utf8_lossy(&ranks.stdout)
        .lines()
        .map(str::to_string)
        .filter(|p| *p != job.id().to_string())
        .collect();
    assert!(!pids.is_empty(), "no rank found");
    Command::new("kill")
        .args([signal, pids.last().unwrap()])
        .status()
        .unwrap();
    pids
}

/// Waits (at most a minute: else the job hangs) for `job` to end; it must
/// fail.
fn job_fails_within_a_minute(job: &mut std::process::Child, what: &str) {
    let since = Instant::now();
    loop {
        if let Some(status) = job.try_wait().unwrap() {
            assert!(!status.success(), "the job ended well after {what}");
            return;
        }
        assert!(
            since.elapsed() < Duration::from_secs(60),
            "the job hangs after {what}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn a_killed_rank_stops_the_job_and_the_run_resumes_on_another_rank_count() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("killed").display().to_string();
    let frames = ["--frames", "12", "--set", "h=0.02", "--threads", "1"];
    let mut args = vec!["run", "--out", &out, "--checkpoint-every", "2"];
    args.extend(frames);
    let mut job = mpirun(2, &args).spawn().unwrap();
    // After a checkpoint past frame 0 and the frame after it, kill a rank.
    signal_a_rank_after(&job, &out, 5, "-9");
    job_fails_within_a_minute(&mut job, "a rank was killed");
    let stopped_at = (0..12)
        .take_while(|f| {
            Path::new(&out)
                .join(format!("dam_break_{f:04}.pvtu"))
                .exists()
        })
        .count();
    assert!(stopped_at < 12, "the job finished before the kill");
    // Resume on 3 processes; the frames must be those of one uninterrupted process.
    let resumed = mpirun(3, &["run", "--resume", &out, "--threads", "1"])
        .output()
        .unwrap();
    succeeded(resumed, "the resumed run on 3 ranks");
    let single = dir.path().join("single").display().to_string();
    let mut one = Command::new(sparsph());
    one.args(["run", "--out", &single, "--checkpoint-every", "0"])
        .args(frames);
    succeeded(one.output().unwrap(), "the run of one process");
    for frame in [stopped_at as u32 - 1, stopped_at as u32, 11] {
        let a = read_frame(&Path::new(&single).join(format!("dam_break_{frame:04}.vtu"))).unwrap();
        let b = read_frame(&Path::new(&out).join(format!("dam_break_{frame:04}.pvtu"))).unwrap();
        assert_eq!(
            by_id(&a),
            by_id(&b),
            "frame {frame} after resuming on 3 ranks"
        );
    }
}

#[test]
fn a_rank_that_hangs_stops_the_job_when_the_others_have_waited_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("hung").display().to_string();
    let args = [
        "run",
        "--frames",
        "400",
        "--set",
        "h=0.02",
        "--out",
        &out,
        "--threads",
        "1",
    ];
    let mut job = mpirun(2, &args)
        .env("SPARSPH_EXCHANGE_TIMEOUT", "3")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // A rank that stops answering (SIGSTOP), as a rank stuck in a loop would.
    let pids = signal_a_rank_after(&job, &out, 1, "-STOP");
    job_fails_within_a_minute(&mut job, "a rank stopped");
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut job.stderr.take().unwrap(), &mut stderr).unwrap();
    assert!(
        stderr.contains("did not reach an exchange within 3.0 s"),
        "{stderr}"
    );
    // mpirun stops the stopped rank with the job; make sure of it.
    for pid in pids {
        Command::new("kill").args(["-9", &pid]).status().unwrap();
    }
}
