//! The library examples, built by `cargo test` beside this test, run here:
//! each checks its own physics and exits nonzero when it does not hold.

use std::path::PathBuf;
use std::process::Command;

/// target/<profile>/examples/NAME, next to this test's deps folder.
fn example(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test binary's path");
    exe.parent().and_then(|deps| deps.parent()).expect("target/<profile>").join("examples").join(name)
}

fn run(name: &str, args: &[&std::ffi::OsStr]) -> String {
    let path = example(name);
    let out = Command::new(&path).args(args).output().unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    println!("{name}:\n{text}");
    assert!(out.status.success(), "{name} failed:\n{text}");
    text
}

#[test]
fn two_tubes_settle_at_the_sets_tube_distance() {
    assert!(run("two_tubes", &[]).contains("two infinite tubes under this set"));
}

#[test]
fn the_cantilever_bends_as_beam_theory_says() {
    assert!(run("cantilever", &[]).contains("beam theory"));
}

#[test]
fn random_tubes_keep_momentum_and_write_their_frames() {
    let dir = std::env::temp_dir().join(format!("cntdem-random-tubes-{}", std::process::id()));
    let text = run("random_tubes", &[dir.as_os_str()]);
    assert!(text.contains("energy balance") && dir.join("tubes.vtp").is_file() && dir.join("bonds.vtp").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}
