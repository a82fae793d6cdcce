//! Consumes scenes with `[[probe]]` and `[[gauge]]` entries, run into
//! temporary folders (in one process, on 1 and 2 threads, over 2 ranks,
//! resumed and extended), and produces checks of their `NAME_probes.csv`:
//! a hydrostatic column's probes read `rho0 g d` and its gauge the
//! column's height, a dry probe reads 0, the file is byte-identical
//! whatever the threads, ranks or interruptions, and bad probe keys are
//! refused naming the file, the key and the rule.

use std::path::Path;

use sparsph::Scene;
use sparsph::distributed::Curve;
use sparsph::distributed::comm::{Comm, Threads};
use sparsph::distributed::run::run_ranked;
use sparsph::io::checkpoint;
use sparsph::probes::ProbeTable;
use sparsph::run::{RunSettings, probes_file_name, resume, run};

const HYDROSTATIC: &str = include_str!("../../scenes/hydrostatic.toml");

/// The shipped hydrostatic column (0.2 m deep, gravity along -y, ramped
/// over 0.5 s) with a probe inside it 0.15 m deep, one on the floor, one in
/// the air above it, and a gauge on the floor, read every 10 ms.
fn hydrostatic(overrides: &[&str]) -> Scene {
    let text = format!(
        "probe_interval = 0.01
{HYDROSTATIC}

[[probe]]
name = \"deep\"
position = [0.1, 0.05, 0.025]
filter = 0.3

[[probe]]
name = \"floor\"
position = [0.1, 0.0, 0.025]
filter = 0.3

[[probe]]
name = \"air\"
position = [0.1, 0.35, 0.025]

[[gauge]]
name = \"surface\"
position = [0.1, 0.0, 0.025]
"
    );
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scene::parse(&text, "hydrostatic_probes.toml", "hydrostatic", &overrides).unwrap()
}

/// A small `wcsph` dam break with a probe on the far wall and a gauge in
/// the reservoir, read after every step: fluid moves, so a run over ranks
/// migrates and copies particles near the probes.
fn dam_break(overrides: &[&str]) -> Scene {
    let text = "
name = \"probed\"
model = \"wcsph\"
spacing = 0.01
lattice = \"staggered\"
dt = \"auto\"
frames = 4
frame_interval = 0.02

[domain]
min = [0.0, 0.0, 0.0]
max = [0.3, 0.25, 0.04]

[[body]]
shape = \"box\"
min = [0.0, 0.0, 0.0]
max = [0.1, 0.2, 0.04]

[[probe]]
name = \"wall\"
position = [0.3, 0.01, 0.02]
filter = 0.005

[[probe]]
name = \"back\"
position = [0.0, 0.05, 0.02]
filter = 0.01

[[gauge]]
name = \"column\"
position = [0.03, 0.0, 0.02]
";
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scene::parse(text, "probed.toml", "probed", &overrides).unwrap()
}

fn settings(every: u32) -> RunSettings {
    RunSettings {
        checkpoint_every: every,
        ..RunSettings::default()
    }
}

fn probes_file(dir: &Path, scene: &Scene) -> Vec<u8> {
    std::fs::read(dir.join(probes_file_name(&scene.name))).unwrap()
}

#[test]
fn a_hydrostatic_columns_probes_read_rho0_g_depth_its_gauge_the_height_and_the_air_zero() {
    // 1.5 s: the ramp's 0.5 s, then a second at rest.
    let scene = hydrostatic(&["frames=31"]);
    let dir = tempfile::tempdir().unwrap();
    run(&scene, dir.path(), &settings(0), |_, _| {}).unwrap();
    let table = ProbeTable::read(&dir.path().join("hydrostatic_probes.csv")).unwrap();
    assert_eq!(
        table.columns,
        [
            "time",
            "deep",
            "floor",
            "air",
            "deep_filtered",
            "floor_filtered",
            "surface"
        ]
    );
    // A row at 0 and one at the end of the first step past each 10 ms.
    assert_eq!(table.rows.len(), 151, "rows");
    assert_eq!(table.rows[0][0], 0.0);
    let last = table.rows.last().unwrap();
    let rho0_g = 1000.0 * 9.8;
    let (deep, floor) = (last[4] / (rho0_g * 0.15), last[5] / (rho0_g * 0.2));
    let surface = last[6];
    println!(
        "at {} s over 0.3 s: deep {deep:.4}, floor {floor:.4} of rho0 g d; surface at {surface} m",
        last[0]
    );
    assert!((deep - 1.0).abs() < 0.03, "deep: {deep} rho0 g d");
    assert!((floor - 1.0).abs() < 0.03, "floor: {floor} rho0 g d");
    assert!(
        table.series("air").unwrap().iter().all(|&(_, p)| p == 0.0),
        "the probe in the air is dry"
    );
    // The column's 20 layers, compressed a little under its weight.
    assert!(
        (surface - 0.2).abs() < scene.spacing,
        "surface at {surface} m"
    );
}

#[test]
fn a_runs_probes_file_is_byte_identical_on_one_and_two_threads() {
    let scene = dam_break(&[]);
    let files: Vec<Vec<u8>> = [1, 2]
        .iter()
        .map(|&threads| {
            let dir = tempfile::tempdir().unwrap();
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| run(&scene, dir.path(), &settings(0), |_, _| {}))
                .unwrap();
            probes_file(dir.path(), &scene)
        })
        .collect();
    let table = ProbeTable::parse(std::str::from_utf8(&files[0]).unwrap()).unwrap();
    assert!(table.rows.len() > 20, "a row after every step");
    assert!(
        table
            .series("back")
            .unwrap()
            .iter()
            .any(|&(_, p)| p > 100.0),
        "the back wall probe is wet"
    );
    assert!(files[0] == files[1], "the probes file differs on 2 threads");
}

#[test]
fn a_resumed_or_extended_runs_probes_file_is_that_of_the_uninterrupted_run() {
    let scene = dam_break(&["frames=7"]);
    let whole = tempfile::tempdir().unwrap();
    run(&scene, whole.path(), &settings(0), |_, _| {}).unwrap();
    let expected = probes_file(whole.path(), &scene);

    // Interrupted after frame 5 with its checkpoint lost: the rows written
    // past frame 4's checkpoint, a torn last one among them, are written
    // again, the moving averages rebuilt from the rows before.
    let dir = tempfile::tempdir().unwrap();
    run(&scene, dir.path(), &settings(2), |_, _| {}).unwrap();
    let kept = checkpoint::list(dir.path(), &scene.name).unwrap();
    assert_eq!(kept[0].0, 6);
    std::fs::remove_file(&kept[0].1).unwrap();
    let path = dir.path().join(probes_file_name(&scene.name));
    let mut torn = expected.clone();
    torn.extend_from_slice(b"0.1,123");
    std::fs::write(&path, torn).unwrap();
    resume(dir.path(), None, None, |_, _| {}).unwrap();
    assert!(
        probes_file(dir.path(), &scene) == expected,
        "after the resume"
    );

    // A finished run of 3 frames extended to 7.
    let short = dam_break(&["frames=3"]);
    let extended = tempfile::tempdir().unwrap();
    run(&short, extended.path(), &settings(2), |_, _| {}).unwrap();
    resume(extended.path(), None, Some(7), |_, _| {}).unwrap();
    assert!(
        probes_file(extended.path(), &scene) == expected,
        "after the extension"
    );
}

#[test]
fn a_distributed_runs_probes_file_is_that_of_one_process() {
    let scene = dam_break(&[]);
    let dir = tempfile::tempdir().unwrap();
    let single = dir.path().join("single");
    run(&scene, &single, &settings(0), |_, _| {}).unwrap();
    let out = dir.path().join("ranks2");
    let handles: Vec<_> = Threads::group(2)
        .into_iter()
        .map(|comm| {
            let (scene, out) = (scene.clone(), out.clone());
            std::thread::spawn(move || {
                let r = comm.rank();
                run_ranked(&scene, &out, comm, &settings(0), Curve::Hilbert)
                    .unwrap_or_else(|e| panic!("rank {r}: {e}"))
            })
        })
        .collect();
    let summaries: Vec<_> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    assert!(
        summaries.iter().all(|s| s.run.owned > 0),
        "both ranks own fluid"
    );
    assert!(
        probes_file(&out, &scene) == probes_file(&single, &scene),
        "the probes file differs on 2 ranks"
    );
}

#[test]
fn a_scene_without_probes_writes_no_probes_file() {
    let scene = Scene::built_in("drop", &["frames=2".into()]).unwrap();
    let dir = tempfile::tempdir().unwrap();
    run(&scene, dir.path(), &settings(0), |_, _| {}).unwrap();
    assert!(!dir.path().join(probes_file_name("drop")).exists());
}

/// A small scene with the top-level keys of `extra` (its lines before the
/// first table) at the top and its tables at the end.
fn scene_text(extra: &str) -> String {
    let split = match extra.starts_with('[') {
        true => 0,
        false => extra.find("\n[").map_or(extra.len(), |k| k + 1),
    };
    let (top, tables) = extra.split_at(split);
    format!(
        "name = \"p\"\nmodel = \"wcsph\"\nspacing = 0.01\nlattice = \"staggered\"\n{top}[domain]\n\
         max = [0.3, 0.25, 0.04]\n[[body]]\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\n\
         max = [0.1, 0.1, 0.04]\n{tables}"
    )
}

/// The error of the small scene with `extra`.
fn refused(extra: &str) -> String {
    Scene::parse(&scene_text(extra), "bad.toml", "p", &[])
        .map(|_| ())
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_probe_keys_are_refused_naming_the_file_the_key_and_the_rule() {
    let cases = [
        (
            "[[probe]]\nposition = [0.1, 0.1, 0.02]\n",
            "probe 0 needs `name`",
        ),
        (
            "[[probe]]\nname = \"P1\"\n",
            "probe 0 (`P1`) needs `position`",
        ),
        (
            "[[probe]]\nname = \"P 1\"\nposition = [0.1, 0.1, 0.02]\n",
            "`name` must be letters, digits, `_`, `-` or `.`",
        ),
        (
            "[[probe]]\nname = \"\"\nposition = [0.1, 0.1, 0.02]\n",
            "`name` must be letters",
        ),
        (
            "[[probe]]\nname = \"a\"\nposition = [0.1, 0.1, 0.02]\n\
             [[gauge]]\nname = \"a\"\nposition = [0.1, 0.0, 0.02]\n",
            "`a` is already probe 0's",
        ),
        (
            "[[probe]]\nname = \"a\"\nposition = [0.1, 0.1, 0.02]\nfilter = 0.01\n\
             [[probe]]\nname = \"a_filtered\"\nposition = [0.1, 0.1, 0.02]\n",
            "`a_filtered` is already probe 0 (`a`)'s filtered column",
        ),
        (
            "[[probe]]\nname = \"time\"\nposition = [0.1, 0.1, 0.02]\n",
            "`time` is already the time column's",
        ),
        (
            "[[probe]]\nname = \"a\"\nposition = [0.1, 0.1, 0.02]\nfilter = -0.005\n",
            "probe 0 (`a`): `filter` must be >= 0, got -0.005",
        ),
        (
            "[[probe]]\nname = \"a\"\nposition = [0.1, 0.1, 0.02]\nsmooth = 1\n",
            "unknown field `smooth`",
        ),
        (
            "probe_interval = 0\n[[probe]]\nname = \"a\"\nposition = [0.1, 0.1, 0.02]\n",
            "`probe_interval` must be > 0, got 0",
        ),
        (
            "probe_interval = 0.01\n",
            "`probe_interval` is the sampling interval of `[[probe]]` and `[[gauge]]` entries",
        ),
        (
            "gravity = [0.0, 0.0, 0.0]\n[[gauge]]\nname = \"h\"\nposition = [0.1, 0.0, 0.02]\n",
            "gauge 0 measures heights along `-gravity`",
        ),
    ];
    for (extra, rule) in cases {
        let e = refused(extra);
        assert!(e.starts_with("bad.toml:"), "{e}");
        assert!(e.contains(rule), "{extra}: {e}");
    }
}

#[test]
fn a_probe_or_gauge_outside_the_domain_is_refused() {
    for (entry, label) in [("probe", "probe 0 (`out`)"), ("gauge", "gauge 0 (`out`)")] {
        let e = refused(&format!(
            "[[{entry}]]\nname = \"out\"\nposition = [0.1, -0.01, 0.02]\n"
        ));
        assert!(
            e.contains(&format!(
                "{label}: `position` must lie inside the domain [0, 0, 0] to [0.3, 0.25, 0.04], \
                 got [0.1, -0.01, 0.02]"
            )),
            "{e}"
        );
        assert!(e.starts_with("bad.toml:"), "{e}");
    }
    // On the domain's side is inside: a sensor on a wall.
    let text = scene_text("[[probe]]\nname = \"wall\"\nposition = [0.3, 0.0, 0.04]\n");
    if let Err(e) = Scene::parse(&text, "ok.toml", "p", &[]) {
        panic!("{e}");
    }
}
