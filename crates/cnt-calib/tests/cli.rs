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
