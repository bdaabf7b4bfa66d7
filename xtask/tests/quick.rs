//! `cargo xtask reproduce --quick` end to end on the small preset.

#[test]
fn quick_suite_writes_report_and_table() {
    let out = std::env::temp_dir().join(format!("xtask-quick-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    // Every case from the start here; the two-job run below shares steps.
    let dir = xtask::reproduce(&xtask::Options {
        quick: true,
        out: Some(out.clone()),
        jobs: 1,
        no_share: true,
        ..Default::default()
    })
    .unwrap();
    let table = std::fs::read_to_string(dir.join("table1.csv")).unwrap();
    let rows: Vec<&str> = table.lines().collect();
    assert_eq!(rows.len(), 5, "{table}");
    for row in &rows[1..] {
        let v: Vec<f64> = row.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(v.len(), 14);
        // Relative errors are computed from the run means and the paper's values.
        assert!((v[10] - (v[1] - v[7]) / v[7]).abs() < 1e-3);
    }
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for needle in [
        "Table I",
        "Sensitivity",
        "MD comparison",
        "vdW parameter sets",
        "pull-out",
        "Relaxation",
        "Ideal bundle",
        "Cost",
        "CPU steal during the suite",
    ] {
        assert!(report.contains(needle), "report lacks {needle}");
    }
    for f in [
        "fig4a.svg",
        "fig4b.svg",
        "fig4c.svg",
        "pullout.svg",
        "fig3-energy-g0.2.svg",
        "fig3-slip-g0.2.svg",
        "fig2-chains-g0.2.svg",
    ] {
        assert!(dir.join(f).exists(), "{f} missing");
    }
    // Rebuilt from the saved runs, the table is the same to the digit and
    // the report keeps its sections.
    std::fs::remove_file(dir.join("table1.csv")).unwrap();
    xtask::reproduce(&xtask::Options { quick: true, out: Some(out.clone()), report_only: true, ..Default::default() })
        .unwrap();
    assert_eq!(std::fs::read_to_string(dir.join("table1.csv")).unwrap(), table);
    let rebuilt = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(rebuilt.contains("report rebuilt from saved runs") && rebuilt.contains("Sensitivity"));
    // Resuming a finished suite reads every case back and reruns none.
    let t0 = std::time::Instant::now();
    xtask::reproduce(&xtask::Options { quick: true, out: Some(out.clone()), resume: true, ..Default::default() })
        .unwrap();
    assert_eq!(std::fs::read_to_string(dir.join("table1.csv")).unwrap(), table);
    assert!(!std::fs::read_to_string(dir.join("report.md")).unwrap().contains("Cases missing"));
    eprintln!("resume of a finished quick suite: {:.1} s", t0.elapsed().as_secs_f64());
    // Two cases at a time, each on its own thread pool, the α sweep and the
    // grip-speed run continuing from forks of the α = 4 run (and the MD case's
    // γ = 0.5 partner from the MD case), give the same bytes as one case at a
    // time, each from the start, on every thread.
    let jobs2 = std::env::temp_dir().join(format!("xtask-quick-jobs2-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&jobs2);
    xtask::reproduce(&xtask::Options { quick: true, out: Some(jobs2.clone()), jobs: 2, ..Default::default() }).unwrap();
    assert_eq!(std::fs::read_to_string(jobs2.join("table1.csv")).unwrap(), table);
    let mut compared = 0;
    for run in std::fs::read_dir(out.join("runs")).unwrap() {
        let run = run.unwrap().path();
        for f in ["stress_strain.csv", "energy.csv", "slip.csv"] {
            let a = std::fs::read(run.join(f)).unwrap();
            let b = std::fs::read(jobs2.join("runs").join(run.file_name().unwrap()).join(f)).unwrap();
            assert!(a == b, "{} {f} differs between --jobs 2 and --jobs 1", run.display());
            compared += 1;
        }
    }
    assert_eq!(compared, 72);
    let shared = |dir: &std::path::Path, case: &str| -> u64 {
        let text = std::fs::read_to_string(dir.join("runs").join(case).join("summary.json")).unwrap();
        serde_json::from_str::<serde_json::Value>(&text).unwrap()["inherited_steps"].as_u64().unwrap()
    };
    for case in ["fig4b-alpha0.5", "fig4b-alpha2", "table1-g0.2-s1", "sens-g0.2-halfspeed", "table1-g0.5-s1"] {
        assert!(shared(&jobs2, case) > 0 && shared(&out, case) == 0, "{case}: no steps shared");
    }
    assert_eq!(shared(&jobs2, "fig4b-alpha4"), 0);
    std::fs::remove_dir_all(&out).ok();
    std::fs::remove_dir_all(&jobs2).ok();
}
