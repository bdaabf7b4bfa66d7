//! Which code made a result, on which machine: the version, the git commit
//! of the build, the command line, the machine and the threads.

/// Version of bundle-test (Cargo.toml).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Git commit of the build ("-modified" when the tree had uncommitted
/// changes; "unknown" outside a git checkout).
pub const COMMIT: &str = env!("CNT_DEM_COMMIT");

/// Version of the layout of `summary.json` (raised when a key changes meaning or goes).
pub const SCHEMA_VERSION: u32 = 2;

/// "0.1.0 (commit abc123)".
pub fn version_line() -> String {
    format!("{VERSION} (commit {COMMIT})")
}

/// The command line of this process, quoted where a word has spaces.
pub fn command_line() -> String {
    std::env::args()
        .map(|a| if a.is_empty() || a.contains(char::is_whitespace) { format!("'{a}'") } else { a })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Host name, CPU model and core count (Linux /proc and /etc; "unknown" elsewhere).
pub fn machine() -> String {
    let host =
        std::fs::read_to_string("/etc/hostname").map(|h| h.trim().to_string()).unwrap_or_else(|_| "unknown".into());
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, m)| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{host}, {cpu}, {cores} cores")
}
