//! Consumes a finished run's output folder and produces the same run
//! resumed from the checkpoint before its last frame, in a fresh folder:
//! what the tests of byte-identical resumes compare with the whole run.

use std::path::Path;

use sparsph::run::resume;

/// A copy of the run in `whole` without the files of frame `last` (its
/// frame, its checkpoint, its moving solids), resumed from there to the
/// end.
pub fn without_last_frame_resumed(whole: &Path, last: u32) -> tempfile::TempDir {
    let part = tempfile::tempdir().unwrap();
    let tag = format!("{last:04}");
    for entry in std::fs::read_dir(whole).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        if !name.contains(&tag) {
            std::fs::copy(whole.join(&name), part.path().join(&name)).unwrap();
        }
    }
    resume(part.path(), None, None, |_, _| {}).unwrap();
    part
}

/// Asserts that each of `names` has the same bytes in `a` and in `b`.
pub fn assert_same_files(a: &Path, b: &Path, names: &[String]) {
    for name in names {
        let x = std::fs::read(a.join(name)).unwrap();
        let y = std::fs::read(b.join(name)).unwrap();
        assert!(x == y, "{name} differs after the resume");
    }
}
