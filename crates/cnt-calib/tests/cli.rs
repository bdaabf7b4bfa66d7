//! The `cnt-calib` command: JSON contract, parameter file, bad input.

use std::process::Command;

fn cnt_calib(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_cnt-calib")).args(args).output().unwrap()
}

#[test]
fn json_has_the_contract_keys() {
    let out = cnt_calib(&["--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for path in [
        "crosslink.delta_x_A",
        "crosslink.k_s_eV_per_A2",
        "crosslink.f_c_eV_per_A",
        "segment.atoms",
        "segment.mass_amu",
        "segment.length_A",
        "segment.radius_A",
        "parallel_bond.area_A2",
        "parallel_bond.k_axial_eV_per_A2",
        "parallel_bond.k_bend_eV_per_rad2",
        "tube_tube.atomistic.d_eq_A",
        "tube_tube.atomistic.e_min_eV_per_A",
        "tube_tube.paper.d_eq_A",
        "tube_tube.paper.e_min_eV_per_A",
        "tube_tube.fitted.d_eq_A",
        "tube_tube.fitted.e_min_eV_per_A",
    ] {
        let x = path.split('.').fold(&v, |acc, k| &acc[k]);
        assert!(x.is_number(), "{path} missing or not a number: {x}");
    }
    assert_eq!(v["segment"]["atoms"], 220);
}

/// Another tube's table and JSON name it, mark the paper set as a (10,10)
/// set, and give each check of the fitted set its target and verdict.
#[test]
fn another_tube_is_named_and_its_fit_checked_against_targets() {
    let out = cnt_calib(&["--chirality", "12,12"]);
    assert!(out.status.success());
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("DEM law, paper set (a (10,10) set)"), "{table}");
    assert!(table.contains("the fitted set against the atomistic reference, (12,12) tube"), "{table}");
    let sliding = table.lines().find(|l| l.contains("sliding corrugation")).unwrap();
    assert!(sliding.contains("target ≤ 1.000 %") && sliding.trim_end().ends_with("met"), "{sliding}");
    let out = cnt_calib(&["--chirality", "12,12", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["chirality"], serde_json::json!([12, 12]));
    assert_eq!(v["paper_vdw_set_fits_tube"], false);
    let checks = v["checks"].as_array().unwrap();
    assert_eq!(checks.len(), 5);
    assert!(checks.iter().all(|c| c["target"].is_string() && c["verdict"].is_string()), "{checks:?}");
    // The (10,10) tube's table keeps the plain name.
    let table = String::from_utf8(cnt_calib(&[]).stdout).unwrap();
    assert!(table.contains("DEM law, paper set ") && !table.contains("(a (10,10) set)"), "{table}");
}

#[test]
fn out_file_round_trips_through_the_reader() {
    let dir = std::env::temp_dir().join(format!("cnt-calib-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("params.toml");
    let out = cnt_calib(&["--out", path.to_str().unwrap(), "--eb", "4.0"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let p = cnt_calib::ModelParams::read(&path).unwrap();
    // k_s = 4 E_b / Δx² with E_b = 4 eV.
    assert!((p.crosslink.k_shear_ev_per_a2 - 16.0 / 3.7454f64.powi(2)).abs() < 1e-3);
    assert!(p.vdw_fitted.is_some());
    assert_eq!(cnt_calib::ModelParams::from_toml(&p.to_toml()).unwrap(), p);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_values_name_the_flag() {
    for (args, flag) in [
        (vec!["--lj-sigma", "-3.4"], "--lj-sigma"),
        (vec!["--chirality", "0,0"], "--chirality"),
        (vec!["--eps-c", "0"], "--eps-c"),
        (vec!["--young", "abc"], "--young"),
        (vec!["--bogus"], "--bogus"),
    ] {
        let out = cnt_calib(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(flag), "{args:?}: {err}");
    }
}
