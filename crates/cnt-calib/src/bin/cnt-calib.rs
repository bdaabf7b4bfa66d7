//! `cnt-calib`: every DEM model parameter from atomistic constants.
//! Calibration only; it runs no simulation.

use std::path::PathBuf;
use std::process::ExitCode;

use cnt_calib::{run, CalibError, CalibInputs, Chirality};

const HELP: &str = "\
cnt-calib: DEM parameters of a CNT from atomistic constants (no simulation)

USAGE: cnt-calib [FLAGS]

OUTPUT
  --json                 print one JSON object instead of the table
  --out FILE             write the model parameter file (TOML) for bundle-test --params
  --no-fit               skip the vdW fit (faster)
  --version              version and git commit of this build

ATOMISTIC INPUTS (defaults: the paper's)
  --chirality N,M        tube chirality                       [10,10]
  --acc A                C-C bond length, Å                   [1.42]
  --wall A               wall thickness, Å                    [3.35]
  --segment-length A     segment length, Å                    [2R]
  --young GPA            wall Young's modulus E, GPa          [1029]
  --shear GPA            wall shear modulus G, GPa            [459]
  --l0 A                 cross-link rest gap, Å               [3.35]
  --eps-c X              critical bond strain of the link     [0.5]
  --eb EV                covalent bond energy E_b, eV         [3.6]
  --lj-eps MEV           LJ well depth, meV                   [2.84]
  --lj-sigma A           LJ sigma, Å                          [3.40]
  --lj-cutoff A          LJ atom-atom cutoff, Å               [50]
";

struct Cli {
    inputs: CalibInputs,
    json: bool,
    out: Option<PathBuf>,
}

fn number(flag: &str, v: Option<String>) -> Result<f64, CalibError> {
    let v = v.ok_or_else(|| CalibError::input(flag, "needs a value"))?;
    v.parse::<f64>().map_err(|_| CalibError::input(flag, format!("'{v}' is not a number")))
}

fn parse(args: Vec<String>) -> Result<Option<Cli>, CalibError> {
    let mut cli = Cli { inputs: CalibInputs::default(), json: false, out: None };
    let mut it = args.into_iter();
    while let Some(a) = it.next() {
        let x = &mut cli.inputs;
        match a.as_str() {
            "-h" | "--help" => return Ok(None),
            "--json" => cli.json = true,
            "--no-fit" => x.fit = false,
            "--out" => {
                cli.out = Some(PathBuf::from(it.next().ok_or_else(|| CalibError::input("--out", "needs a file"))?))
            }
            "--chirality" => {
                let v = it.next().ok_or_else(|| CalibError::input("--chirality", "needs N,M"))?;
                let parts: Vec<&str> = v.split(',').collect();
                let bad = || CalibError::input("--chirality", format!("'{v}': give two integers N,M ≥ 0, e.g. 10,10"));
                if parts.len() != 2 {
                    return Err(bad());
                }
                let n = parts[0].trim().parse::<u32>().map_err(|_| bad())?;
                let m = parts[1].trim().parse::<u32>().map_err(|_| bad())?;
                if n > 60 || m > 60 {
                    return Err(CalibError::input("--chirality", format!("({n},{m}): n, m must be ≤ 60")));
                }
                x.chirality = Chirality { n, m };
            }
            "--acc" => x.a_cc_a = number(&a, it.next())?,
            "--wall" => x.wall_a = number(&a, it.next())?,
            "--segment-length" => x.segment_length_a = Some(number(&a, it.next())?),
            "--young" => x.young_gpa = number(&a, it.next())?,
            "--shear" => x.shear_gpa = number(&a, it.next())?,
            "--l0" => x.l0_a = number(&a, it.next())?,
            "--eps-c" => x.eps_c = number(&a, it.next())?,
            "--eb" => x.e_b_ev = number(&a, it.next())?,
            "--lj-eps" => x.lj.eps_ev = number(&a, it.next())? * 1e-3,
            "--lj-sigma" => x.lj.sigma_a = number(&a, it.next())?,
            "--lj-cutoff" => x.lj.cutoff_a = number(&a, it.next())?,
            other => return Err(CalibError::input(other, "unknown flag (see --help)")),
        }
    }
    Ok(Some(cli))
}

fn main() -> ExitCode {
    if std::env::args().skip(1).any(|a| a == "-V" || a == "--version") {
        println!("cnt-calib {} (commit {})", env!("CARGO_PKG_VERSION"), env!("CNT_DEM_COMMIT"));
        return ExitCode::SUCCESS;
    }
    let cli = match parse(std::env::args().skip(1).collect()) {
        Ok(Some(c)) => c,
        Ok(None) => {
            print!("{HELP}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("cnt-calib: {e}");
            return ExitCode::from(2);
        }
    };
    if let Err(e) = cli.inputs.validate() {
        eprintln!("cnt-calib: {e}");
        return ExitCode::from(2);
    }
    if !cli.json {
        eprintln!("cnt-calib: computing (LJ sums{}) ...", if cli.inputs.fit { " and vdW fit" } else { "" });
    }
    let report = match run(&cli.inputs) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("cnt-calib: {e}");
            return ExitCode::from(2);
        }
    };
    // Save before printing.
    if let Some(path) = &cli.out {
        if let Err(e) = report.model.write(path) {
            eprintln!("cnt-calib: {e}");
            return ExitCode::from(1);
        }
    }
    if cli.json {
        println!("{}", serde_json::to_string_pretty(&report.to_json()).expect("json"));
    } else {
        print!("{}", report.table());
        if let Some(path) = &cli.out {
            println!("parameters written to {}", path.display());
        }
    }
    ExitCode::SUCCESS
}
