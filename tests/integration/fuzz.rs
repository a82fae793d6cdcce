//! Consumes the shipped scenes, mutated at random, and produces the check
//! that loading a scene never panics, hangs or aborts: every mutant is
//! either refused with an error that names the scene, or loads and runs.

use std::cell::Cell;
use std::path::Path;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use sparsph::{Scene, Simulation};

fn shipped() -> Vec<(String, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut scenes: Vec<(String, String)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| {
            (
                p.display().to_string(),
                std::fs::read_to_string(&p).unwrap(),
            )
        })
        .collect();
    scenes.sort();
    scenes
}

/// One way to damage a scene's text.
#[derive(Clone, Debug)]
enum Mutation {
    /// Replace the byte at a fraction of the length.
    Byte(f64, u8),
    /// Delete a range (start and length as fractions).
    Delete(f64, f64),
    /// Replace the number after the `k`-th `=` by this text.
    Number(usize, String),
    /// Append a deeply nested array.
    Nesting(usize),
    /// Append a key with a huge string value.
    HugeString(usize),
    /// Truncate at a fraction of the length.
    Truncate(f64),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let numbers = prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("1e-308".to_string()),
        Just("0".to_string()),
        Just("-0.0".to_string()),
        Just("9223372036854775807".to_string()),
        Just("-9223372036854775808".to_string()),
        Just("\"auto\"".to_string()),
        Just("[]".to_string()),
        Just("{}".to_string()),
        any::<f64>().prop_map(|x| format!("{x:e}")),
        any::<i64>().prop_map(|x| x.to_string()),
    ];
    prop_oneof![
        30 => (0.0..1.0f64, any::<u8>()).prop_map(|(at, b)| Mutation::Byte(at, b)),
        15 => (0.0..1.0f64, 0.0..0.2f64).prop_map(|(a, l)| Mutation::Delete(a, l)),
        40 => (0..40usize, numbers).prop_map(|(k, n)| Mutation::Number(k, n)),
        3 => (1..100_000usize).prop_map(Mutation::Nesting),
        1 => Just(Mutation::HugeString(10 << 20)),
        10 => (0.0..1.0f64).prop_map(Mutation::Truncate),
    ]
}

fn apply(text: &str, m: &Mutation) -> Vec<u8> {
    let mut bytes = text.as_bytes().to_vec();
    let at = |f: f64, len: usize| ((f * len as f64) as usize).min(len.saturating_sub(1));
    match m {
        Mutation::Byte(f, b) => {
            let i = at(*f, bytes.len());
            bytes[i] = *b;
        }
        Mutation::Delete(a, l) => {
            let start = at(*a, bytes.len());
            let end = (start + (l * bytes.len() as f64) as usize).min(bytes.len());
            bytes.drain(start..end);
        }
        Mutation::Number(k, n) => {
            let positions: Vec<usize> = text.match_indices('=').map(|(i, _)| i).collect();
            if let Some(&eq) = positions.get(k % positions.len().max(1)) {
                let rest = &text[eq + 1..];
                let end = rest.find('\n').unwrap_or(rest.len());
                let mut t = text[..eq + 1].to_string();
                t.push(' ');
                t.push_str(n);
                t.push_str(&rest[end..]);
                bytes = t.into_bytes();
            }
        }
        Mutation::Nesting(depth) => {
            let mut t = format!("{text}\nnested = ");
            t.push_str(&"[".repeat(*depth));
            t.push_str(&"]".repeat(*depth));
            bytes = t.into_bytes();
        }
        Mutation::HugeString(len) => {
            let mut t = format!("description = \"{}\"\n", "x".repeat(*len));
            t.push_str(text);
            bytes = t.into_bytes();
        }
        Mutation::Truncate(f) => bytes.truncate(at(*f, bytes.len())),
    }
    bytes
}

/// 10 000 mutants of the shipped scenes: each is refused with an error
/// naming the scene, or loads and takes two steps (scenes of up to 20 000
/// particles and 20 000 boundary samples; the validation of larger ones
/// walks their whole lattice already, and building them is left out). A
/// panic fails the test.
#[test]
fn mutated_scenes_load_or_fail_with_a_clear_error_never_a_panic() {
    let scenes = shipped();
    // A fixed seed: the same 10 000 mutants on every run.
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases: 10_000,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::deterministic_rng(RngAlgorithm::ChaCha),
    );
    let (refused, ran) = (Cell::new(0u32), Cell::new(0u32));
    runner
        .run(&(0..scenes.len(), mutation()), |(k, m)| {
            let (origin, text) = &scenes[k];
            let mutated = apply(text, &m);
            let Ok(text) = std::str::from_utf8(&mutated) else {
                refused.set(refused.get() + 1);
                return Ok(());
            };
            match Scene::parse(text, origin, "fuzz", &[]) {
                Err(e) => {
                    let message = e.to_string();
                    prop_assert!(message.starts_with(origin.as_str()), "{message}");
                    prop_assert!(message.len() < 2000, "an error of {} bytes", message.len());
                    refused.set(refused.get() + 1);
                }
                Ok(scene) => {
                    let volume: f64 = scene.bodies.iter().map(|b| b.shape.volume()).sum();
                    let area: f64 = scene.solids.iter().map(|s| s.shape.area()).sum();
                    let s = scene.spacing;
                    if volume / s.powi(3) <= 20_000.0 && area / (0.25 * s * s) <= 20_000.0 {
                        let mut sim = Simulation::new(&scene);
                        sim.step();
                        sim.step();
                    }
                    ran.set(ran.get() + 1);
                }
            }
            Ok(())
        })
        .unwrap();
    let (refused, ran) = (refused.get(), ran.get());
    eprintln!("fuzz: {refused} mutants refused, {ran} loaded");
    assert!(refused > 1000 && ran > 1000, "refused {refused}, ran {ran}");
}
