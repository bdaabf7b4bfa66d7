//! The xtask command line: help for each task, and refusals of unknown flags.

use std::process::Command;

fn xtask(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_xtask")).args(args).output().expect("the xtask binary runs");
    (out.status.code(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

#[test]
fn each_task_prints_its_usage_on_help() {
    for (task, usage) in [("study", "usage: cargo xtask study FILE"), ("reproduce", "usage: cargo xtask reproduce")] {
        for flag in ["--help", "-h"] {
            let (code, stdout, _) = xtask(&[task, flag]);
            assert_eq!(code, Some(0), "{task} {flag}");
            assert!(stdout.starts_with(usage), "{task} {flag}: {stdout}");
        }
    }
    let (_, stdout, _) = xtask(&["study", "--help"]);
    assert!(stdout.contains("[[sweep]]") && stdout.contains("params = ") && stdout.contains("--resume"), "{stdout}");
    let (code, _, stderr) = xtask(&["reproduce", "--colour"]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("unknown flag '--colour'"), "{stderr}");
}
