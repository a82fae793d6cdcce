//! Consumes the built `sparsph` binary, run on the built-in scenes and on
//! scene files written to temporary folders, and produces checks of what it
//! writes (frames, series, summary line, help, scene list) and of how it
//! refuses bad input: exit code 2, one `sparsph: ...` message naming the
//! file, the key and the place, no panic, and no output folder.

use std::path::Path;
use std::process::{Command, Output};

/// Runs the binary with `args` in the folder `cwd`.
fn sparsph(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sparsph"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("the sparsph binary starts")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The names of the entries of `dir`, sorted.
fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// The 1-based line of byte `offset` of `text`.
fn line_at(text: &str, offset: usize) -> usize {
    text[..offset].matches('\n').count() + 1
}

/// The 1-based line of the first `marker` in `text`.
fn line_of(text: &str, marker: &str) -> usize {
    let offset = text
        .find(marker)
        .unwrap_or_else(|| panic!("{marker:?} not in the scene"));
    line_at(text, offset)
}

/// True when `message` holds `FILE:LINE:COL` for some column.
fn names_line(message: &str, file: &str, line: usize) -> bool {
    let place = format!("{file}:{line}:");
    message
        .match_indices(&place)
        .any(|(i, m)| message[i + m.len()..].starts_with(|c: char| c.is_ascii_digit()))
}

/// A valid scene: the unit box with one small box of water, short enough
/// to run in a moment. Bad scenes below are this text with one change.
const GOOD: &str = r#"name = "good"
h = 0.05
dt = 1e-4
frames = 2
steps_per_frame = 2

[domain]
min = [0.0, 0.0, 0.0]
max = [1.0, 1.0, 1.0]

[[body]]
shape = "box"
min = [0.0, 0.0, 0.0]
max = [0.2, 0.2, 0.2]
"#;

/// What a refusal must say besides the common rules.
struct Refusal<'a> {
    /// Texts the message must contain (the key, the rule, the origin).
    names: &'a [&'a str],
    /// Where in the scene text the message must point, as `FILE:LINE:COL`:
    /// the line of the first occurrence of this marker, any column.
    at: Option<&'a str>,
}

/// Runs `sparsph run [scene.toml] --out out extra...` in a fresh folder that
/// holds only `scene` (when given) and checks the refusal: exit code 2, a
/// stderr message starting `sparsph:` whose first line names everything in
/// `expect`, no panic, nothing on stdout, and nothing created: the folder
/// afterwards holds only the scene file.
fn assert_refused(scene: Option<&str>, extra: &[&str], expect: Refusal) -> String {
    let dir = tempfile::tempdir().unwrap();
    if let Some(text) = scene {
        std::fs::write(dir.path().join("scene.toml"), text).unwrap();
    }
    let before = entries(dir.path());
    let mut args = vec!["run"];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--out", "out"]);
    let output = sparsph(dir.path(), &args);
    let stderr = text(&output.stderr);
    let context = format!("sparsph {args:?} printed {stderr:?}");
    assert_eq!(output.status.code(), Some(2), "{context}");
    assert!(stderr.starts_with("sparsph: "), "{context}");
    // The first line is the message; a hint may follow it.
    let message = stderr.lines().next().unwrap_or_default();
    assert!(!stderr.contains("panicked"), "{context}");
    assert!(
        output.stdout.is_empty(),
        "{context}; stdout {:?}",
        text(&output.stdout)
    );
    for name in expect.names {
        assert!(message.contains(name), "names {name:?}: {context}");
    }
    if let Some(marker) = expect.at {
        let line = line_of(scene.unwrap(), marker);
        assert!(
            names_line(message, "scene.toml", line),
            "does not point at line {line}: {context}"
        );
    }
    assert!(
        !dir.path().join("out").exists(),
        "out was created: {context}"
    );
    assert_eq!(entries(dir.path()), before, "files were created: {context}");
    stderr
}

/// Refuses `scene` given as `scene.toml`, naming that file and `names`.
fn assert_scene_refused(scene: &str, names: &[&str], at: Option<&str>) -> String {
    let mut names = names.to_vec();
    names.push("scene.toml");
    assert_refused(Some(scene), &["scene.toml"], Refusal { names: &names, at })
}

/// `GOOD` with `from` replaced by `to` (which must occur).
fn good_with(from: &str, to: &str) -> String {
    assert!(GOOD.contains(from), "{from:?} not in GOOD");
    GOOD.replacen(from, to, 1)
}

/// `GOOD` without its body, followed by `bodies`.
fn good_with_bodies(bodies: &str) -> String {
    let head = &GOOD[..GOOD.find("[[body]]").unwrap()];
    format!("{head}{bodies}")
}

#[test]
fn good_scene_file_runs_and_writes_its_frames() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("scene.toml"), GOOD).unwrap();
    let output = sparsph(dir.path(), &["run", "scene.toml", "--out", "out"]);
    assert!(output.status.success(), "{}", text(&output.stderr));
    assert_eq!(
        entries(&dir.path().join("out")),
        [
            "good.pvd",
            "good_0000.vtu",
            "good_0001.vtu",
            "good_checkpoint_0000.bin",
            "good_checkpoint_0001.bin"
        ],
        "the refusals below start from a scene that runs"
    );
}

#[test]
fn short_dam_break_run_writes_three_frames_a_series_and_one_summary_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("frames");
    let output = sparsph(
        dir.path(),
        &[
            "run",
            "--out",
            out.to_str().unwrap(),
            "--frames",
            "3",
            "--steps-per-frame",
            "5",
            "--threads",
            "2",
        ],
    );
    let stdout = text(&output.stdout);
    assert_eq!(output.status.code(), Some(0), "{}", text(&output.stderr));
    assert_eq!(
        entries(&out),
        [
            "dam_break.pvd",
            "dam_break_0000.vtu",
            "dam_break_0001.vtu",
            "dam_break_0002.vtu",
            "dam_break_checkpoint_0000.bin",
            "dam_break_checkpoint_0002.bin"
        ]
    );
    let pvd = std::fs::read_to_string(out.join("dam_break.pvd")).unwrap();
    for frame in 0..3 {
        let file = format!("dam_break_{frame:04}.vtu");
        assert!(pvd.contains(&format!("\"{file}\"")), "{file} not in {pvd}");
        let vtu = std::fs::read(out.join(&file)).unwrap();
        assert!(
            vtu.starts_with(b"<?xml version=\"1.0\"?>\n<VTKFile"),
            "{file} is not a VTK XML file"
        );
    }
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 1, "one summary line: {stdout:?}");
    let summary = lines[0];
    // 13 x 20 x 13 lattice points at spacing h / 1.3 in the course column.
    assert!(summary.contains("3380 particles"), "{summary}");
    assert!(summary.contains("particle-steps/s"), "{summary}");
    assert!(summary.contains("3 frames"), "{summary}");
    // Frame k comes after 1 + 5 k steps: frame 2 after 11.
    assert!(summary.contains("11 steps"), "{summary}");
    // At most one search per step and per frame (the skin saves some).
    let searches: u64 = summary
        .split(" neighbour searches")
        .next()
        .and_then(|s| s.rsplit('(').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no search count: {summary}"));
    assert!((1..=11 + 3).contains(&searches), "{summary}");
    assert!(summary.contains("2 threads"), "{summary}");
    assert!(summary.contains("dam_break.pvd"), "{summary}");
}

#[test]
fn run_help_shows_an_example_command() {
    let dir = tempfile::tempdir().unwrap();
    let output = sparsph(dir.path(), &["run", "--help"]);
    assert!(output.status.success());
    let help = text(&output.stdout);
    let examples = help
        .split_once("Examples:")
        .unwrap_or_else(|| panic!("no examples in {help}"))
        .1;
    assert!(
        examples
            .lines()
            .any(|l| l.trim_start().starts_with("sparsph run")),
        "no example line in {help}"
    );
}

#[test]
fn scenes_lists_the_built_in_dam_break_and_drop() {
    let dir = tempfile::tempdir().unwrap();
    let output = sparsph(dir.path(), &["scenes"]);
    assert!(output.status.success(), "{}", text(&output.stderr));
    let stdout = text(&output.stdout);
    for name in ["dam_break", "drop"] {
        assert!(
            stdout
                .lines()
                .any(|l| l.split_whitespace().next() == Some(name) && l.contains("built")),
            "{name} not listed as built-in in {stdout}"
        );
    }
}

#[test]
fn scenes_lists_the_files_of_its_folder_and_marks_invalid_ones() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("good.toml"), GOOD).unwrap();
    std::fs::write(
        dir.path().join("broken.toml"),
        good_with("h = 0.05", "h = -1"),
    )
    .unwrap();
    std::fs::write(dir.path().join("notes.txt"), "not a scene").unwrap();
    let output = sparsph(dir.path(), &["scenes", "--dir", "."]);
    assert!(output.status.success(), "{}", text(&output.stderr));
    let stdout = text(&output.stdout);
    let line_of = |file: &str| {
        stdout
            .lines()
            .find(|l| l.contains(file))
            .unwrap_or_else(|| panic!("{file} not listed in {stdout}"))
    };
    let good = line_of("good.toml");
    assert!(
        good.starts_with("good ") && !good.contains("invalid"),
        "{good}"
    );
    assert!(line_of("broken.toml").contains("invalid"), "{stdout}");
    assert!(!stdout.contains("notes.txt"), "{stdout}");
}

#[test]
fn missing_scene_file_is_refused_naming_the_file() {
    assert_refused(
        None,
        &["missing.toml"],
        Refusal {
            names: &["missing.toml"],
            at: None,
        },
    );
}

#[test]
fn malformed_toml_is_refused_with_its_line_and_column() {
    let scene = good_with("dt = 1e-4", "dt = = 1e-4");
    assert_scene_refused(&scene, &[], Some("dt = ="));
}

#[test]
fn unknown_key_is_refused_naming_the_key_and_its_place() {
    let scene = good_with("dt = 1e-4", "dt = 1e-4\ntime_step = 1e-4");
    assert_scene_refused(&scene, &["`time_step`"], Some("time_step"));
}

#[test]
fn unknown_body_key_is_refused_naming_the_key_and_its_place() {
    let scene = good_with("shape = \"box\"", "shape = \"box\"\ncolour = \"blue\"");
    assert_scene_refused(&scene, &["`colour`"], Some("colour"));
}

#[test]
fn negative_h_is_refused_naming_h_and_its_place() {
    let scene = good_with("h = 0.05", "h = -0.05");
    assert_scene_refused(&scene, &["`h`", "-0.05"], Some("-0.05"));
}

#[test]
fn zero_h_is_refused_naming_h_and_its_place() {
    let scene = good_with("h = 0.05", "h = 0.0");
    assert_scene_refused(&scene, &["`h`"], Some("h = 0.0"));
}

#[test]
fn zero_dt_is_refused_naming_dt_and_its_place() {
    let scene = good_with("dt = 1e-4", "dt = 0.0");
    assert_scene_refused(&scene, &["`dt`"], Some("dt = 0.0"));
}

#[test]
fn negative_mass_is_refused_naming_mass_and_its_place() {
    let scene = good_with("dt = 1e-4", "dt = 1e-4\nmass = -1.0");
    assert_scene_refused(&scene, &["`mass`", "-1"], Some("-1.0"));
}

#[test]
fn scene_without_bodies_is_refused_naming_body() {
    assert_scene_refused(&good_with_bodies(""), &["[[body]]"], None);
}

#[test]
fn body_outside_the_domain_is_refused_naming_the_body_and_the_domain() {
    let scene = good_with("max = [0.2, 0.2, 0.2]", "max = [1.5, 0.2, 0.2]");
    assert_scene_refused(&scene, &["body 0", "domain"], Some("[[body]]"));
}

#[test]
fn body_without_particles_is_refused_naming_the_body() {
    // The lattice at spacing h / 1.3 = 0.03846 m has planes at 0.5 and
    // 0.5385 m, so a ball of radius 1e-4 m at 0.52 m holds no point.
    let scene = good_with_bodies(
        "[[body]]\nshape = \"sphere\"\ncenter = [0.52, 0.52, 0.52]\nradius = 1e-4\n",
    );
    assert_scene_refused(&scene, &["body 0", "particle"], Some("[[body]]"));
}

#[test]
fn overlapping_bodies_are_refused_naming_both() {
    let scene = good_with_bodies(
        "[[body]]\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.3, 0.3, 0.3]\n\n\
         [[body]]\nshape = \"sphere\"\ncenter = [0.3, 0.3, 0.3]\nradius = 0.1\n",
    );
    let stderr = assert_scene_refused(&scene, &["body 1", "body 0", "overlap"], None);
    let second = line_at(&scene, scene.rfind("[[body]]").unwrap());
    assert!(
        names_line(&stderr, "scene.toml", second),
        "does not point at the second body, line {second}: {stderr}"
    );
}

#[test]
fn unknown_shape_is_refused_naming_the_shape_key_and_its_place() {
    let scene = good_with("shape = \"box\"", "shape = \"cube\"");
    let stderr = assert_scene_refused(&scene, &["`cube`"], Some("\"cube\""));
    assert!(
        stderr.contains("shape"),
        "the message does not name the key `shape`: {stderr}"
    );
}

#[test]
fn bad_override_is_refused_naming_the_override() {
    let stderr = assert_refused(
        Some(GOOD),
        &["scene.toml", "--set", "h=-1"],
        Refusal {
            names: &["scene.toml", "--set h=-1", "`h`"],
            at: None,
        },
    );
    assert!(stderr.contains("-1"), "{stderr}");
}

#[test]
fn zero_threads_are_refused_naming_the_option() {
    assert_refused(
        Some(GOOD),
        &["scene.toml", "--threads", "0"],
        Refusal {
            names: &["--threads"],
            at: None,
        },
    );
}

/// Runs the good scene into a folder below a regular file.
fn run_below_a_file() -> (Output, String) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("scene.toml"), GOOD).unwrap();
    std::fs::write(dir.path().join("blocker"), "a file, not a folder").unwrap();
    let out = format!("blocker{}out", std::path::MAIN_SEPARATOR);
    let output = sparsph(dir.path(), &["run", "scene.toml", "--out", &out]);
    assert_eq!(entries(dir.path()), ["blocker", "scene.toml"]);
    (output, out)
}

#[test]
fn output_folder_below_a_file_is_refused_naming_the_path() {
    let (output, out) = run_below_a_file();
    let stderr = text(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.starts_with("sparsph: "), "{stderr}");
    assert!(stderr.contains(&out), "does not name {out}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn output_folder_error_states_its_cause_once() {
    let (output, _) = run_below_a_file();
    let stderr = text(&output.stderr);
    let parts: Vec<&str> = stderr.trim_end().split(": ").collect();
    assert!(
        parts.windows(2).all(|w| w[0] != w[1]),
        "the cause is repeated: {stderr}"
    );
}

#[test]
fn zero_frames_option_is_refused_naming_the_option_as_typed() {
    assert_refused(
        Some(GOOD),
        &["scene.toml", "--frames", "0"],
        Refusal {
            names: &["--frames"],
            at: None,
        },
    );
}

#[test]
fn unparsable_option_value_is_refused_with_the_sparsph_prefix() {
    assert_refused(
        Some(GOOD),
        &["scene.toml", "--threads", "many"],
        Refusal {
            names: &["--threads", "many"],
            at: None,
        },
    );
}

#[test]
fn scenes_with_a_missing_folder_fails_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let output = sparsph(dir.path(), &["scenes", "--dir", "no/such/folder"]);
    assert_eq!(output.status.code(), Some(2));
    assert!(text(&output.stderr).contains("no/such/folder"));
    assert!(output.stdout.is_empty(), "nothing listed before the error");
    // Without --dir, a missing `scenes/` just lists the built-in scenes.
    let output = sparsph(dir.path(), &["scenes"]);
    assert!(output.status.success());
    assert!(text(&output.stdout).contains("dam_break"));
}

/// The steps recorded in each frame's field data, read back.
fn frame_steps(dir: &Path, name: &str) -> Vec<f64> {
    let series = sparsph::io::series::Series::read(&dir.join(format!("{name}.pvd"))).unwrap();
    series
        .entries()
        .iter()
        .map(|(_, file)| {
            let frame = sparsph::io::vtk::read_vtu(&dir.join(file)).unwrap();
            frame
                .field_data
                .iter()
                .find(|(k, _)| k == "step")
                .unwrap()
                .1
        })
        .collect()
}

#[test]
fn frame_cadence_flags_work_on_any_scene_and_the_last_given_wins() {
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        let mut all = vec!["run", "--frames", "3", "--out", "o"];
        all.extend_from_slice(args);
        let out = sparsph(dir.path(), &all);
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
        frame_steps(&dir.path().join("o"), "dam_break")
    };
    // The dam break's file gives steps_per_frame; dt is 1e-4 s.
    assert_eq!(run(&["--frame-interval", "0.002"]), [0.0, 20.0, 40.0]);
    assert_eq!(run(&["--steps-per-frame", "7"]), [0.0, 8.0, 15.0]);
    let both = ["--steps-per-frame", "7", "--frame-interval", "0.002"];
    assert_eq!(run(&both), [0.0, 20.0, 40.0], "the interval came last");
    let both = ["--frame-interval", "0.002", "--steps-per-frame", "7"];
    assert_eq!(run(&both), [0.0, 8.0, 15.0], "the steps came last");
    let both = ["--set", "frame_interval=0.002", "--steps-per-frame", "7"];
    assert_eq!(run(&both), [0.0, 8.0, 15.0], "the flag wins over --set");
}

#[test]
fn resume_with_more_frames_extends_a_finished_run_to_identical_frames() {
    let dir = tempfile::tempdir().unwrap();
    let base = ["run", "drop", "--steps-per-frame", "40", "--threads", "2"];
    let whole = [&base[..], &["--frames", "7", "--out", "whole"]].concat();
    assert!(sparsph(dir.path(), &whole).status.success());
    let short = [&base[..], &["--frames", "4", "--out", "part"]].concat();
    assert!(sparsph(dir.path(), &short).status.success());
    let shorten = sparsph(dir.path(), &["run", "--resume", "part", "--frames", "3"]);
    assert_eq!(shorten.status.code(), Some(2));
    assert!(
        text(&shorten.stderr).contains("can only be extended"),
        "{}",
        text(&shorten.stderr)
    );
    let extend = sparsph(dir.path(), &["run", "--resume", "part", "--frames", "7"]);
    assert!(extend.status.success(), "{}", text(&extend.stderr));
    for k in 0..7 {
        let name = format!("drop_{k:04}.vtu");
        let a = std::fs::read(dir.path().join("whole").join(&name)).unwrap();
        let b = std::fs::read(dir.path().join("part").join(&name)).unwrap();
        assert!(a == b, "{name} differs from the run of 7 frames");
    }
    let pvd = |d: &str| std::fs::read(dir.path().join(d).join("drop.pvd")).unwrap();
    assert_eq!(pvd("whole"), pvd("part"));
}

#[test]
fn a_new_run_removes_the_earlier_runs_frames_and_refuses_other_files() {
    let dir = tempfile::tempdir().unwrap();
    let run = |frames: &str| {
        sparsph(
            dir.path(),
            &[
                "run",
                "--frames",
                frames,
                "--steps-per-frame",
                "2",
                "--out",
                "o",
            ],
        )
    };
    assert!(run("5").status.success());
    std::fs::write(
        dir.path().join("o").join("dam_break_surface_0004.vtu"),
        "old",
    )
    .unwrap();
    assert!(run("2").status.success());
    assert_eq!(
        entries(&dir.path().join("o")),
        [
            "dam_break.pvd",
            "dam_break_0000.vtu",
            "dam_break_0001.vtu",
            "dam_break_checkpoint_0000.bin",
            "dam_break_checkpoint_0001.bin"
        ]
    );
    std::fs::write(dir.path().join("o").join("notes.txt"), "mine").unwrap();
    let refused = run("3");
    assert_eq!(refused.status.code(), Some(2));
    assert!(
        text(&refused.stderr).contains("notes.txt"),
        "{}",
        text(&refused.stderr)
    );
    assert!(
        dir.path().join("o").join("dam_break_0001.vtu").exists(),
        "nothing removed"
    );
}

#[test]
fn a_file_named_like_a_built_in_scene_is_taken_and_the_run_says_so() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("drop"), GOOD).unwrap();
    let file = sparsph(dir.path(), &["run", "drop", "--out", "a"]);
    assert!(file.status.success(), "{}", text(&file.stderr));
    assert!(
        text(&file.stderr).contains("running the file"),
        "{}",
        text(&file.stderr)
    );
    assert!(
        dir.path().join("a").join("good.pvd").exists(),
        "the file's scene ran"
    );
    let built_in = sparsph(
        dir.path(),
        &["run", "builtin:drop", "--frames", "2", "--out", "b"],
    );
    assert!(built_in.status.success(), "{}", text(&built_in.stderr));
    assert!(
        dir.path().join("b").join("drop.pvd").exists(),
        "the built-in scene ran"
    );
}

/// `GOOD` as a `wcsph` scene with the given top-level and `[domain]` lines.
fn good_wcsph(top: &str, domain: &str) -> String {
    good_with(
        "h = 0.05\n",
        &format!("h = 0.05\nmodel = \"wcsph\"\n{top}\n"),
    )
    .replacen("[domain]\n", &format!("[domain]\n{domain}\n"), 1)
}

#[test]
fn bad_surface_tension_and_adhesion_are_refused_naming_key_and_rule() {
    let negative = good_wcsph("surface_tension = -0.07", "");
    assert_scene_refused(
        &negative,
        &["`surface_tension`", ">= 0"],
        Some("surface_tension"),
    );
    let course = good_with("h = 0.05\n", "h = 0.05\nsurface_tension = 0.0728\n");
    assert_scene_refused(
        &course,
        &["`surface_tension`", "wcsph"],
        Some("surface_tension"),
    );
    let adhesion = good_wcsph("surface_tension = 0.0728", "adhesion = -0.5");
    assert_scene_refused(
        &adhesion,
        &["`domain.adhesion`", "[0, 1]"],
        Some("adhesion"),
    );
    let open = good_wcsph(
        "surface_tension = 0.0728",
        "walls = { default = \"reflect\", y_max = \"open\" }\nadhesion = { y_max = 0.5 }",
    );
    assert_scene_refused(
        &open,
        &["`domain.adhesion.y_max`", "open"],
        Some("adhesion"),
    );
    let without = good_wcsph("", "adhesion = 0.5");
    assert_scene_refused(&without, &["adhesion", "`surface_tension`"], None);
    let solid = good_wcsph("surface_tension = 0.0728", "")
        + "[[solid]]\nshape = \"sphere\"\ncenter = [0.5, 0.5, 0.5]\nradius = 0.1\nadhesion = 1.5\n";
    assert_scene_refused(&solid, &["`adhesion`", "[0, 1]"], Some("adhesion = 1.5"));
    let fast = good_wcsph("surface_tension = 100.0", "").replacen("dt = 1e-4", "dt = 1e-2", 1);
    assert_scene_refused(&fast, &["`dt`", "capillary"], Some("surface_tension"));
    let idle = good_wcsph("tension_model = \"pairwise\"", "");
    assert_scene_refused(
        &idle,
        &["`tension_model`", "`surface_tension` > 0"],
        Some("tension_model"),
    );
    let unknown = good_wcsph("surface_tension = 0.0728\ntension_model = \"csf\"", "");
    assert_scene_refused(&unknown, &["stress", "pairwise"], Some("tension_model"));
}

#[test]
fn a_density_form_with_the_course_model_is_refused_naming_density() {
    let scene = good_with("dt = 1e-4", "dt = 1e-4\ndensity = \"continuity\"");
    assert_scene_refused(&scene, &["`density`", "course"], Some("\"continuity\""));
}

#[test]
fn density_diffusion_with_the_summation_density_is_refused_naming_both_keys() {
    let scene = good_with(
        "dt = 1e-4",
        "dt = 1e-4\nmodel = \"wcsph\"\ndensity = \"summation\"\ndensity_diffusion = 0.1",
    );
    assert_scene_refused(
        &scene,
        &["`density_diffusion`", "`density = \"continuity\"`"],
        Some("density_diffusion"),
    );
}

#[test]
fn density_diffusion_above_one_is_refused_naming_its_range() {
    let scene = good_with(
        "dt = 1e-4",
        "dt = 1e-4\nmodel = \"wcsph\"\ndensity = \"continuity\"\ndensity_diffusion = 2.0",
    );
    assert_scene_refused(&scene, &["`density_diffusion`", "[0, 1]", "2"], Some("2.0"));
}
