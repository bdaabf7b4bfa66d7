//! Result files of a run, each written atomically: `summary.json`,
//! `stress_strain.csv`, `energy.csv`, `slip.csv`, `stress_strain.svg`,
//! `energy.svg`, and VTK files of elements and force chains for ParaView.

use std::fmt::Write;
use std::path::Path;

use dem_contacts::{crosslink, parallel_bond};
use dem_core::io::atomic_write;
use dem_core::BondSet;

use crate::assembly::TubeBonds;
use crate::run::{nn, Observer, RunError, Sample, Summary, TensileTest};
use crate::svg::{line_plot, Series};

fn write(dir: &Path, name: &str, text: &str) -> Result<(), RunError> {
    let p = dir.join(name);
    atomic_write(&p, text.as_bytes()).map_err(|source| RunError::Io { path: p.display().to_string(), source })
}

const STRESS_STRAIN_HEADER: &str =
    "step,time_ps,strain_percent,stress_GPa,force_left_nN,force_right_nN,crosslinks_intact,crosslinks_broken\n";
const ENERGY_HEADER: &str = "strain_percent,tube_strain_eV,crosslinks_eV,vdw_eV,end_contacts_eV,kinetic_eV,dissipated_local_eV,dissipated_viscous_eV,released_eV,external_work_eV,balance_error_eV\n";

/// One line of `stress_strain.csv`: sample `s` of a test whose loading
/// began at step `load0`, with time step `dt_fs`.
fn stress_strain_line(s: &Sample, load0: u64, dt_fs: f64) -> String {
    format!(
        "{},{:.3},{:.6},{:.6},{:.6},{:.6},{},{}\n",
        s.step,
        (s.step - load0) as f64 * dt_fs * 1e-3,
        s.strain_percent,
        s.stress_gpa,
        nn(s.force_left_ev_per_a),
        nn(s.force_right_ev_per_a),
        s.links_intact,
        s.links_broken
    )
}

/// One line of `energy.csv`.
fn energy_line(s: &Sample) -> String {
    format!(
        "{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6e}\n",
        s.strain_percent,
        s.tube_strain_ev,
        s.crosslink_ev,
        s.vdw_ev,
        s.end_contact_ev,
        s.kinetic_ev,
        s.dissipated_local_ev,
        s.dissipated_viscous_ev,
        s.released_ev,
        s.external_work_ev,
        s.balance_error_ev
    )
}

/// The two curve files of `t` as they stand: (stress_strain.csv, energy.csv).
fn curves_csv(t: &TensileTest) -> (String, String) {
    let load0 = t.state.samples.first().map_or(0, |s| s.step);
    let mut ss = String::from(STRESS_STRAIN_HEADER);
    let mut en = String::from(ENERGY_HEADER);
    for s in &t.state.samples {
        ss += &stress_strain_line(s, load0, t.cfg.protocol.dt_fs);
        en += &energy_line(s);
    }
    (ss, en)
}

/// Keeps `stress_strain.csv` and `energy.csv` in the output folder up to
/// date during the run: rewritten whole at the first step (a resumed run
/// already has samples), then one line appended and flushed per sample, so
/// a killed run leaves valid curves up to its last sample.
pub struct LiveCurves {
    written: Option<usize>,
}

impl LiveCurves {
    /// Curves of the test about to run.
    pub fn new() -> Self {
        Self { written: None }
    }
}

impl Default for LiveCurves {
    fn default() -> Self {
        Self::new()
    }
}

impl Observer for LiveCurves {
    fn after_step(&mut self, t: &TensileTest, _last: bool) -> Result<(), RunError> {
        let Some(dir) = t.out_dir() else { return Ok(()) };
        let n = t.state.samples.len();
        match self.written {
            Some(k) if k == n => return Ok(()),
            Some(k) => {
                let load0 = t.state.samples.first().map_or(0, |s| s.step);
                let new = &t.state.samples[k..];
                let ss: String = new.iter().map(|s| stress_strain_line(s, load0, t.cfg.protocol.dt_fs)).collect();
                let en: String = new.iter().map(energy_line).collect();
                append(dir, "stress_strain.csv", &ss)?;
                append(dir, "energy.csv", &en)?;
            }
            None => {
                let (ss, en) = curves_csv(t);
                write(dir, "stress_strain.csv", &ss)?;
                write(dir, "energy.csv", &en)?;
            }
        }
        self.written = Some(n);
        Ok(())
    }
}

/// Appends `text` to `dir/name` in one write.
fn append(dir: &Path, name: &str, text: &str) -> Result<(), RunError> {
    use std::io::Write as _;
    let p = dir.join(name);
    let io = |source| RunError::Io { path: p.display().to_string(), source };
    dem_core::io::check_replaceable(&p).map_err(io)?;
    let mut f = std::fs::OpenOptions::new().append(true).open(&p).map_err(io)?;
    f.write_all(text.as_bytes()).map_err(io)
}

/// Writes every result file into `dir`.
pub fn write_results(t: &TensileTest, dir: &Path, summary: &Summary) -> Result<(), RunError> {
    let (ss, en) = curves_csv(t);
    write(dir, "stress_strain.csv", &ss)?;
    write(dir, "energy.csv", &en)?;
    if let Some(slip) = t.slip() {
        let el = &t.bundle.sim.elements;
        let l = &t.bundle.layout;
        let mut sl = String::from("element,tube,row,index,x_A,slip_x_A,slip_y_A,slip_z_A,slip_A\n");
        for (i, d) in slip.iter().enumerate() {
            let _ = writeln!(
                sl,
                "{i},{},{},{},{:.4},{:.5},{:.5},{:.5},{:.5}",
                l.tube_of[i],
                l.row_of(i),
                l.index_of[i],
                el.pos[i].x,
                d.x,
                d.y,
                d.z,
                d.norm()
            );
        }
        write(dir, "slip.csv", &sl)?;
    }
    let curve: Vec<(f64, f64)> = t.state.samples.iter().map(|s| (s.strain_percent, s.stress_gpa)).collect();
    let label = format!("γ = {}", t.cfg.crosslinks.gamma);
    write(
        dir,
        "stress_strain.svg",
        &line_plot("Stress–strain", "strain (%)", "stress (GPa)", &[Series { label: &label, points: &curve }]),
    )?;
    write(dir, "energy.svg", &energy_plot(t))?;
    write_vtk(t, &dir.join("vtk"), "final")?;
    write(dir, "summary.json", &serde_json::to_string_pretty(summary).expect("summary serialises"))?;
    Ok(())
}

/// Intra-tube bonds with their axial force (eV/Å, tension > 0: the pull on i
/// along i's axis); `None` for bond models without that evaluation here (EVM).
fn bond_axial_forces(t: &TensileTest) -> Vec<(usize, usize, Option<f64>)> {
    let sim = &t.bundle.sim;
    let el = &sim.elements;
    let mut out = Vec::new();
    match t.bundle.sets.bonds {
        TubeBonds::Parallel { normal, weakened } => {
            for list in [sim.bonds(normal), sim.bonds(weakened)] {
                for (&(i, j), st) in list.pairs().iter().zip(list.states()) {
                    let (i, j) = (i as usize, j as usize);
                    let o = parallel_bond(&list.law.params, st, &el.state(i), &el.state(j));
                    out.push((i, j, Some(o.forces.force_i.dot(&(el.orient[i] * dem_core::Vec3::x())))));
                }
            }
        }
        TubeBonds::Evm { normal, weakened } => {
            for list in [sim.bonds(normal).pairs(), sim.bonds(weakened).pairs()] {
                out.extend(list.iter().map(|&(i, j)| (i as usize, j as usize, None)));
            }
        }
    }
    out
}

/// Writes the VTK files of a loading step every `protocol.vtk_every_ps`
/// (none when 0) into `vtk/` of the output folder, named by step.
pub struct VtkFrames {
    every_steps: u64,
}

impl VtkFrames {
    /// The frames of `t`'s protocol.
    pub fn new(t: &TensileTest) -> Self {
        Self { every_steps: t.cfg.protocol.steps().vtk_every }
    }
}

impl Observer for VtkFrames {
    fn after_step(&mut self, t: &TensileTest, _last: bool) -> Result<(), RunError> {
        let due = self.every_steps > 0 && t.loading() && t.state.stage_step.is_multiple_of(self.every_steps);
        match t.out_dir() {
            Some(dir) if due => write_vtk(t, &dir.join("vtk"), &format!("{:09}", t.bundle.sim.step)),
            _ => Ok(()),
        }
    }
}

/// Legacy-VTK POLYDATA header with the element centres as points.
fn vtk_points(s: &mut String, title: &str, pos: &[dem_core::Vec3]) {
    let _ = writeln!(s, "# vtk DataFile Version 3.0\n{title}\nASCII\nDATASET POLYDATA\nPOINTS {} double", pos.len());
    for p in pos {
        let _ = writeln!(s, "{:.4} {:.4} {:.4}", p.x, p.y, p.z);
    }
}

/// Energy components against strain (the seed's Fig. 3, below).
pub fn energy_plot(t: &TensileTest) -> String {
    let col = |f: &dyn Fn(&crate::run::Sample) -> f64| -> Vec<(f64, f64)> {
        t.state.samples.iter().map(|s| (s.strain_percent, f(s))).collect()
    };
    let w = col(&|s| s.external_work_ev);
    let st = col(&|s| s.tube_strain_ev);
    let xl = col(&|s| s.crosslink_ev);
    let vd = col(&|s| s.vdw_ev);
    let q = col(&|s| s.dissipated_local_ev + s.dissipated_viscous_ev + s.released_ev);
    let k = col(&|s| s.kinetic_ev);
    line_plot(
        &format!("Energy balance, γ = {}", t.cfg.crosslinks.gamma),
        "strain (%)",
        "energy change (eV)",
        &[
            Series { label: "external work", points: &w },
            Series { label: "tube strain", points: &st },
            Series { label: "cross-links", points: &xl },
            Series { label: "vdW", points: &vd },
            Series { label: "dissipated", points: &q },
            Series { label: "kinetic", points: &k },
        ],
    )
}

/// Writes `elements_<tag>.vtk` (centres with velocity, slip, tube, cross-linked
/// flag) and `chains_<tag>.vtk` (bonds and intact cross-links as lines with
/// their force; bonds: axial force, tension > 0; links: shear force; and
/// broken links with force 0 and kind 2) into `dir`.
pub fn write_vtk(t: &TensileTest, dir: &Path, tag: &str) -> Result<(), RunError> {
    std::fs::create_dir_all(dir).map_err(|source| RunError::Io { path: dir.display().to_string(), source })?;
    let sim = &t.bundle.sim;
    let el = &sim.elements;
    let n = el.len();
    let slip = t.slip().unwrap_or_else(|| vec![dem_core::Vec3::zeros(); n]);
    let links = sim.bonds(t.bundle.sets.links);
    let mut linked = vec![0u8; n];
    for &(i, j) in links.pairs() {
        linked[i as usize] = 1;
        linked[j as usize] = 1;
    }
    let mut s = String::new();
    vtk_points(&mut s, "cnt-dem elements", &el.pos);
    let _ = writeln!(s, "VERTICES {n} {}", 2 * n);
    for i in 0..n {
        let _ = writeln!(s, "1 {i}");
    }
    let _ = writeln!(s, "POINT_DATA {n}\nVECTORS velocity_A_per_fs double");
    for v in &el.vel {
        let _ = writeln!(s, "{:.6e} {:.6e} {:.6e}", v.x, v.y, v.z);
    }
    let _ = writeln!(s, "VECTORS slip_A double");
    for d in &slip {
        let _ = writeln!(s, "{:.5} {:.5} {:.5}", d.x, d.y, d.z);
    }
    let _ = writeln!(s, "SCALARS slip_magnitude_A double 1\nLOOKUP_TABLE default");
    for d in &slip {
        let _ = writeln!(s, "{:.5}", d.norm());
    }
    let _ = writeln!(s, "SCALARS tube int 1\nLOOKUP_TABLE default");
    for k in &t.bundle.layout.tube_of {
        let _ = writeln!(s, "{k}");
    }
    let _ = writeln!(s, "SCALARS crosslinked int 1\nLOOKUP_TABLE default");
    for k in &linked {
        let _ = writeln!(s, "{k}");
    }
    write(dir, &format!("elements_{tag}.vtk"), &s)?;

    // Force chains: bonds (axial force; 0 where the bond model has none here), links, broken links.
    let mut lines: Vec<(usize, usize, f64, u8)> =
        bond_axial_forces(t).into_iter().map(|(i, j, f)| (i, j, f.unwrap_or(0.0), 0)).collect();
    for (&(i, j), st) in links.pairs().iter().zip(links.states()) {
        let o = crosslink(&links.law.params, st, &el.state(i as usize), &el.state(j as usize));
        lines.push((i as usize, j as usize, o.shear_force, 1));
    }
    for b in links.broken() {
        lines.push((b.i as usize, b.j as usize, 0.0, 2));
    }
    let m = lines.len();
    let mut c = String::new();
    vtk_points(&mut c, "cnt-dem force chains", &el.pos);
    let _ = writeln!(c, "LINES {m} {}", 3 * m);
    for (i, j, _, _) in &lines {
        let _ = writeln!(c, "2 {i} {j}");
    }
    let _ = writeln!(c, "CELL_DATA {m}\nSCALARS force_nN double 1\nLOOKUP_TABLE default");
    for (_, _, f, _) in &lines {
        let _ = writeln!(c, "{:.5}", nn(*f));
    }
    let _ = writeln!(c, "SCALARS kind int 1\nLOOKUP_TABLE default");
    for (_, _, _, k) in &lines {
        let _ = writeln!(c, "{k}");
    }
    write(dir, &format!("chains_{tag}.vtk"), &c)
}

/// Slip-vector magnitude of every element as a picture: one strip per row,
/// x along the bundle axis, colour from white (0) to dark red (max), with
/// the maximum in the title (the seed's Fig. 3, above).
pub fn slip_map(t: &TensileTest) -> String {
    let Some(slip) = t.slip() else { return String::new() };
    let l = &t.bundle.layout;
    let el = &t.bundle.sim.elements;
    let max = slip.iter().map(|d| d.norm()).fold(1e-12, f64::max);
    let (w, rh, ml, mt) = (900.0, 10.0, 60.0, 40.0);
    let xmax = l.nominal_length_a;
    let h = mt + rh * l.rows as f64 + 40.0;
    let mut s = String::new();
    s.push_str(&crate::svg::svg_open(w, h));
    let _ = writeln!(
        s,
        r#"<text x="{}" y="20" text-anchor="middle">slip magnitude |δ| along the bundle, γ = {} (max {:.2} Å = dark red)</text>"#,
        w / 2.0,
        t.cfg.crosslinks.gamma,
        max
    );
    let cw = (w - ml - 20.0) / l.per_row as f64;
    for r in 0..l.rows {
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="end" font-size="9">row {r}</text>"#,
            ml - 4.0,
            mt + rh * (r as f64 + 0.8)
        );
        for p in 0..l.per_row {
            let i = l.id(r, p);
            let f = (slip[i].norm() / max).clamp(0.0, 1.0);
            let (cr, cg, cb) = (255.0 - 116.0 * f, 255.0 * (1.0 - f), 255.0 * (1.0 - f));
            let x = ml + (el.pos[i].x / xmax).clamp(0.0, 1.2) * (w - ml - 20.0);
            let _ = writeln!(
                s,
                r#"<rect x="{x:.1}" y="{:.1}" width="{:.2}" height="{}" fill="rgb({:.0},{:.0},{:.0})"/>"#,
                mt + rh * r as f64,
                cw + 0.3,
                rh - 1.0,
                cr,
                cg,
                cb
            );
        }
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">x along the bundle (0 to {:.0} nm)</text></svg>"#,
        w / 2.0,
        h - 12.0,
        xmax / 10.0
    );
    s
}

/// Force chains projected on the x–y plane (the seed's Fig. 2): bonds blue
/// in tension and green in compression, width by force; intact cross-links
/// grey, broken ones black.
pub fn chains_projection(t: &TensileTest) -> String {
    let sim = &t.bundle.sim;
    let el = &sim.elements;
    let l = &t.bundle.layout;
    let (w, h) = (1000.0, 260.0);
    let ymax = l.row_yz.iter().map(|p| p.0.abs()).fold(1.0, f64::max) + 10.0;
    let xmax = l.nominal_length_a * 1.05;
    let sx = |x: f64| 20.0 + x / xmax * (w - 40.0);
    let sy = |y: f64| h / 2.0 + 10.0 - y / ymax * (h / 2.0 - 30.0);
    let forces: Vec<(usize, usize, f64)> =
        bond_axial_forces(t).into_iter().filter_map(|(i, j, f)| f.map(|f| (i, j, f))).collect();
    let fmax = forces.iter().map(|f| f.2.abs()).fold(1e-12, f64::max);
    let mut s = String::new();
    s.push_str(&crate::svg::svg_open(w, h));
    let _ = writeln!(
        s,
        r#"<text x="{}" y="16" text-anchor="middle">force chains (x–y projection), γ = {}, strain {:.2} %: bonds blue = tension, green = compression (max {:.2} nN); links grey = intact, black = broken</text>"#,
        w / 2.0,
        t.cfg.crosslinks.gamma,
        t.state.samples.last().map_or(0.0, |s| s.strain_percent),
        nn(fmax)
    );
    for (i, j, f) in &forces {
        let (a, b) = (el.pos[*i], el.pos[*j]);
        let col = if *f >= 0.0 { "#1f4fd0" } else { "#1a9a3a" };
        let _ = writeln!(
            s,
            r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{col}" stroke-width="{:.2}"/>"#,
            sx(a.x),
            sy(a.y),
            sx(b.x),
            sy(b.y),
            0.3 + 3.0 * f.abs() / fmax
        );
    }
    let links = sim.bond_set(t.bundle.sets.links);
    for &(i, j) in links.pairs() {
        let m = 0.5 * (el.pos[i as usize] + el.pos[j as usize]);
        let _ = writeln!(s, r##"<circle cx="{:.1}" cy="{:.1}" r="1.2" fill="#999"/>"##, sx(m.x), sy(m.y));
    }
    for b in links.broken() {
        let m = 0.5 * (el.pos[b.i as usize] + el.pos[b.j as usize]);
        let _ = writeln!(s, r##"<circle cx="{:.1}" cy="{:.1}" r="1.6" fill="black"/>"##, sx(m.x), sy(m.y));
    }
    s.push_str("</svg>\n");
    s
}
