//! Runs the cases of `tests/bad-inputs/cases.toml` for one program: each
//! must exit with code 2, print its expected message on stderr, and leave
//! no output folder behind. Shared by the bundle-test and cnt-calib tests.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The bad-inputs folder.
pub fn folder() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/bad-inputs")
}

/// Runs every case of `program` with the executable `exe`; returns how many ran.
pub fn run_cases(program: &str, exe: &str) -> usize {
    let dir = folder();
    let text = std::fs::read_to_string(dir.join("cases.toml")).expect("cases.toml");
    let cases: toml::Value = toml::from_str(&text).expect("cases.toml is TOML");
    let mut n = 0;
    let mut failures = Vec::new();
    for (k, case) in cases["case"].as_array().expect("[[case]]").iter().enumerate() {
        if case.get("program").and_then(|p| p.as_str()).unwrap_or("bundle-test") != program {
            continue;
        }
        let out = std::env::temp_dir().join(format!("bad-input-{program}-{}-{k}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let args: Vec<String> = case["args"]
            .as_array()
            .expect("args")
            .iter()
            .map(|a| {
                a.as_str()
                    .expect("args are strings")
                    .replace("{dir}", &dir.to_string_lossy())
                    .replace("{out}", &out.to_string_lossy())
            })
            .collect();
        let want = case["message"].as_str().expect("message");
        let r = Command::new(exe).args(&args).output().expect("the program runs");
        let stderr = String::from_utf8_lossy(&r.stderr);
        let code = r.status.code();
        if code != Some(2) || !stderr.contains(want) || out.exists() {
            failures.push(format!("{args:?}: exit {code:?}, output folder left: {}, stderr: {stderr}", out.exists()));
        }
        let _ = std::fs::remove_dir_all(&out);
        n += 1;
    }
    assert!(
        failures.is_empty(),
        "{} of {n} bad inputs not refused as expected:\n{}",
        failures.len(),
        failures.join("\n")
    );
    n
}
