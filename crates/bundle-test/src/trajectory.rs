//! Trajectories for the viewers: VTK XML PolyData frames (`.vtp`, arrays
//! base64-encoded) with `.pvd` collections carrying each frame's time, so
//! ParaView plays the run; `trajectory.gsd`, which OVITO shows as
//! oriented cylinders with bonds and cross-links; and an optional LAMMPS
//! `dump custom` text file. Frames at the first step (step 0), at the
//! start of loading, every `protocol.vtk_every_ps`, and of the final
//! state; every frame's time is from the start of loading, as in the
//! curves (negative while relaxing).

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use dem_core::gsd::{Gsd, Topology};
use dem_core::vtk::PolyData;
use dem_core::{Elements, Vec3};

use crate::error::RunError;
use crate::folder::{append, write};
use crate::run::{nn, Observer, TensileTest};
use crate::specimen::Chain;

/// Writes the frames of a run into `vtk/` of its output folder.
pub struct Trajectory {
    every_steps: u64,
    load_start: u64,
    dump: bool,
    /// The specimen labels its elements by tube (tube frames are written).
    tubes: bool,
    gsd: Option<Gsd>,
    last_written: Option<u64>,
    /// When the `.pvd` lists were last rewritten (None: not yet).
    lists_written: Option<Instant>,
}

/// Least wall time between rewrites of the `.pvd` lists, s: each rewrite
/// lists every frame, so rewriting at every frame would cost the square of
/// the frame count. A killed run's lists may miss the last second's
/// frames; its resume lists them again from the folder.
const LIST_EVERY_S: f64 = 1.0;

impl Trajectory {
    /// The frames of `t`'s protocol. A resumed run first drops the dump
    /// frames its killed predecessor wrote past the checkpoint, and writes
    /// the checkpoint's own frame if one is due there (the predecessor may
    /// have died between saving the checkpoint and writing that frame).
    pub fn new(t: &TensileTest) -> Result<Self, RunError> {
        let p = &t.cfg.protocol;
        let mut me = Self {
            every_steps: p.steps().vtk_every,
            load_start: t.load_start_step(),
            dump: p.lammps_dump,
            // The label names alone: no element's labels are made.
            tubes: t.specimen.labels_of(&[]).iter().any(|l| l.0 == "tube"),
            gsd: None,
            last_written: None,
            lists_written: None,
        };
        let step = t.sim.step;
        let frame_due = me.due(step);
        let kept = if frame_due && step > 0 { step - 1 } else { step };
        if let (true, Some(dir)) = (me.every_steps > 0, t.out_dir()) {
            if p.lammps_dump {
                trim_dump(&dir.join("dump.lammpstrj"), kept)?;
            }
            me.gsd = Some(open_gsd(&dir.join("trajectory.gsd"), step, kept)?);
        }
        if frame_due {
            me.frame(t, false)?;
        }
        Ok(me)
    }

    /// True if the state after `step` is due a frame: step 0, the start of
    /// loading, and every `every_steps` (frames on).
    fn due(&self, step: u64) -> bool {
        self.every_steps > 0 && (step == 0 || step == self.load_start || step.is_multiple_of(self.every_steps))
    }

    /// Writes the frame of the present step (once), and the `.pvd` lists
    /// if `LIST_EVERY_S` has passed since they were last written or `last`.
    fn frame(&mut self, t: &TensileTest, last: bool) -> Result<(), RunError> {
        let Some(dir) = t.piece_dir() else { return Ok(()) };
        let step = t.sim.step;
        let vtk = dir.join("vtk");
        let (rank, ranks) = t.sim.rank();
        if self.last_written != Some(step) {
            dem_core::io::create_subdir_no_link(&vtk)
                .map_err(|source| RunError::Io { path: vtk.display().to_string(), source })?;
            if ranks > 1 {
                // Each rank writes its own elements; rank 0 lists the pieces.
                let own = Shown::own(t);
                let piece = elements_frame(t, &own, &per_element(t, &own, t.own_slip()));
                write(&vtk.join(piece_name(step, rank)), &piece.to_vtp())?;
                if t.out_dir().is_some() {
                    let pieces: Vec<String> = (0..ranks).map(|r| piece_name(step, r)).collect();
                    write(
                        &vtk.join(format!("elements_{step:09}.pvtp")),
                        &dem_core::vtk::parallel_file(&piece, &pieces),
                    )?;
                }
            }
            if t.out_dir().is_some() && t.whole_frames() {
                self.whole_frame(t, dir, ranks == 1)?;
            }
            self.last_written = Some(step);
        }
        if t.out_dir().is_some()
            && (last || self.lists_written.is_none_or(|w| w.elapsed().as_secs_f64() >= LIST_EVERY_S))
        {
            let kinds = if !t.whole_frames() {
                1
            } else if self.tubes {
                3
            } else {
                2
            };
            for kind in ["elements", "chains", "tubes"].into_iter().take(kinds) {
                write(&vtk.join(format!("{kind}.pvd")), &collection(&vtk, kind, t)?)?;
            }
            self.lists_written = Some(Instant::now());
        }
        Ok(())
    }

    /// The files of a frame made from the whole run (on one process or
    /// rank 0): the elements (`with_elements`: not written in pieces), the
    /// chains, the tubes, the dump and the GSD frame.
    fn whole_frame(&mut self, t: &TensileTest, dir: &Path, with_elements: bool) -> Result<(), RunError> {
        let (step, vtk) = (t.sim.step, dir.join("vtk"));
        // What several files show, computed once for the frame.
        let whole = Shown::whole(t);
        let (e, chains) = (per_element(t, &whole, t.slip()), t.specimen.chains(&t.sim));
        if with_elements {
            write(&vtk.join(format!("elements_{step:09}.vtp")), &elements_frame(t, &whole, &e).to_vtp())?;
        }
        write(&vtk.join(format!("chains_{step:09}.vtp")), &chains_vtp(t, &chains))?;
        if let Some(tubes) = tubes_vtp(t) {
            write(&vtk.join(format!("tubes_{step:09}.vtp")), &tubes)?;
        }
        if self.dump {
            append(&dir.join("dump.lammpstrj"), &lammps_frame(t, &e))?;
        }
        if let Some(g) = self.gsd.as_mut() {
            let path = dir.join("trajectory.gsd");
            g.append(&gsd_frame(t, &e, &chains))
                .map_err(|source| RunError::Io { path: path.display().to_string(), source })?;
        }
        Ok(())
    }
}

/// File of rank `rank`'s piece of the element frame at `step`.
fn piece_name(step: u64, rank: usize) -> String {
    format!("elements_{step:09}_p{rank}.vtp")
}

impl Observer for Trajectory {
    fn after_step(&mut self, t: &TensileTest, _last: bool) -> Result<(), RunError> {
        if self.due(t.sim.step) {
            self.frame(t, false)?;
        }
        Ok(())
    }

    fn at_end(&mut self, t: &TensileTest) -> Result<(), RunError> {
        self.frame(t, true)
    }
}

/// Time of the present state since the start of loading, ps.
fn time_ps(t: &TensileTest) -> f64 {
    t.time_ps_at(t.sim.step)
}

/// `trajectory.gsd` for a run at `step`: created new at step 0, else
/// opened and cut back to the frames through `kept` (a resumed run).
fn open_gsd(path: &Path, step: u64, kept: u64) -> Result<Gsd, RunError> {
    let io = |source| RunError::Io { path: path.display().to_string(), source };
    if step == 0 || !path.exists() {
        return Gsd::create(path, "cnt-dem").map_err(io);
    }
    Gsd::open_through_step(path, kept).map_err(io)
}

/// Strain of the last sample, % (0 before loading).
fn strain_percent(t: &TensileTest) -> f64 {
    if t.loading() || t.state.stage == crate::records::Stage::Done {
        t.state.samples.last().map_or(0.0, |s| s.strain_percent)
    } else {
        0.0
    }
}

/// The `.pvd` collection of every `KIND_STEP.vtp` frame in `vtk` (or
/// `KIND_STEP.pvtp`, a frame written in pieces), by step.
fn collection(vtk: &Path, kind: &str, t: &TensileTest) -> Result<String, RunError> {
    let io = |source| RunError::Io { path: vtk.display().to_string(), source };
    let mut frames: Vec<(u64, String)> = std::fs::read_dir(vtk)
        .map_err(io)?
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let rest = name.strip_prefix(&format!("{kind}_"))?;
            let step = rest.strip_suffix(".vtp").or_else(|| rest.strip_suffix(".pvtp"))?.parse().ok()?;
            Some((step, name))
        })
        .collect();
    // One file per step (the .vtp where a resume left both).
    frames.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.len().cmp(&b.1.len())));
    frames.dedup_by_key(|f| f.0);
    let files: Vec<(f64, String)> = frames.into_iter().map(|(step, f)| (t.time_ps_at(step), f)).collect();
    Ok(dem_core::vtk::collection(files.iter().map(|(time, f)| (*time, f.as_str()))))
}

/// The frame's common field data: time (ps) and step come with
/// [`dem_core::vtk`]'s frames; the strain (%) is the test's.
fn with_strain(mut f: PolyData, t: &TensileTest) -> PolyData {
    f.field_f64("strain_percent", strain_percent(t));
    f
}

/// Particle roles, the types of the GSD and LAMMPS frames (ids from 0).
const ROLES: [&str; 3] = ["free", "grip", "row_end"];

/// The elements one frame file shows: indices into `el`, ascending, with
/// their global ids, and the intact links as pairs of indices into `el`.
struct Shown<'a> {
    el: &'a Elements,
    ids: Vec<usize>,
    global: Vec<usize>,
    links: &'a [(u32, u32)],
}

impl<'a> Shown<'a> {
    /// Every element, from the whole run's view (one process, or rank 0).
    fn whole(t: &'a TensileTest) -> Self {
        let view = t.sim.view();
        let ids: Vec<usize> = (0..view.elements.len()).collect();
        let links = t.specimen.links().map_or(&[][..], |k| view.bond_set(k).pairs());
        Self { el: view.elements, global: ids.clone(), ids, links }
    }

    /// This rank's own elements, from its storage.
    fn own(t: &'a TensileTest) -> Self {
        let ids: Vec<usize> = t.sim.owned_ranges().into_iter().flatten().collect();
        let links = t.specimen.links().map_or(&[][..], |k| t.sim.bond_set(k).pairs());
        Self { el: &t.sim.elements, global: ids.iter().map(|&l| t.sim.global_id(l)).collect(), ids, links }
    }
}

/// Role of each shown element: 1 grip, 2 a gauge end of a row (not a grip), else 0.
fn roles(t: &TensileTest, shown: &Shown) -> Vec<u32> {
    let grip = shown.el.tag_id("grip");
    let probes = t.specimen.probes();
    let role = |(&i, g): (&usize, &usize)| {
        if Some(shown.el.tag[i]) == grip {
            1
        } else {
            u32::from(probes.binary_search(g).is_ok()) * 2
        }
    };
    shown.ids.iter().zip(&shown.global).map(role).collect()
}

/// What every element frame carries beyond position and orientation, per
/// shown element.
struct PerElement {
    slip: Vec<Vec3>,
    links: Vec<i32>,
    /// Interaction force (bonds, links, vdW with its dashpot, end
    /// contacts; not the local damping or the grips' reactions), eV/Å.
    force: Vec<Vec3>,
    role: Vec<u32>,
}

fn per_element(t: &TensileTest, shown: &Shown, slip: Option<Vec<Vec3>>) -> PerElement {
    let el = shown.el;
    let mut count = vec![0i32; el.len()];
    for &(i, j) in shown.links {
        count[i as usize] += 1;
        count[j as usize] += 1;
    }
    let links = shown.ids.iter().map(|&i| count[i]).collect();
    let force = shown.ids.iter().map(|&i| el.force[i] - el.force_local[i] + el.pair_force[i]).collect();
    let slip = slip.unwrap_or_else(|| vec![Vec3::zeros(); shown.ids.len()]);
    PerElement { slip, links, force, role: roles(t, shown) }
}

/// The shown elements as [`dem_core::vtk::elements_piece`] gives them
/// (points with axis, length and radius for a cylinder glyph, velocities,
/// tags), with the global `id`, slip, intact cross-links, interaction
/// force, the specimen's labels (for the bundle: tube, row, index along
/// the tube), the grip flag and the role (0 free, 1 grip, 2 row end).
fn elements_frame(t: &TensileTest, shown: &Shown, e: &PerElement) -> PolyData {
    let el = shown.el;
    let piece = dem_core::vtk::elements_piece(el, &shown.ids, t.specimen.element_shape(), (time_ps(t), t.sim.step));
    let mut f = with_strain(piece, t);
    f.point_i32s("id", shown.global.iter().map(|&g| g as i32))
        .point_vec3s("slip_A", e.slip.iter())
        .point_f64s("slip_magnitude_A", 1, e.slip.iter().map(|d| d.norm()))
        .point_i32s("crosslinks", e.links.iter().copied())
        .point_f64s("force_nN", 3, e.force.iter().flat_map(|v| [v.x, v.y, v.z]).map(nn));
    for (name, values) in t.specimen.labels_of(&shown.global) {
        f.point_i32s(name, values.into_iter());
    }
    let grip = el.tag_id("grip");
    f.point_i32s("grip", shown.ids.iter().map(|&i| i32::from(Some(el.tag[i]) == grip)))
        .point_i32s("role", e.role.iter().map(|&r| r as i32));
    f
}

/// The specimen's force chains ([`crate::specimen::Specimen::chains`]) as
/// lines between their elements, with `kind` (0 bond, 1 cross-link, 2
/// broken cross-link) and two force arrays, each NaN on the other kinds:
/// `bond_axial_force_nN` (tension > 0) and `link_shear_force_nN`.
fn chains_vtp(t: &TensileTest, lines: &[Chain]) -> String {
    let cells = lines.iter().map(|c| (c.i as u32, c.j as u32)).collect();
    let mut f = PolyData::lines(&t.sim.view().elements.pos, cells);
    f.field_f64("TimeValue", time_ps(t)).field_i64("step", t.sim.step as i64);
    let mut f = with_strain(f, t);
    f.cell_i32s("kind", lines.iter().map(|c| c.kind))
        .cell_f64s("bond_axial_force_nN", lines.iter().map(|c| force_nn_if(c, 0)))
        .cell_f64s("link_shear_force_nN", lines.iter().map(|c| force_nn_if(c, 1)));
    f.to_vtp()
}

/// The tubes (the specimen's `tube` and `index` labels) as polylines
/// from the first element's outer end through every element's centre to
/// the last one's, with point arrays `radius_A` and `tube`: ParaView's
/// Tube filter (radius by the absolute scalar `radius_A`) draws them as
/// tubes. None for a specimen without tube labels.
fn tubes_vtp(t: &TensileTest) -> Option<String> {
    let labels = t.specimen.labels();
    let label = |name: &str| labels.iter().find(|l| l.0 == name).map(|l| &l.1);
    let (tube, index) = (label("tube")?, label("index")?);
    let el = t.sim.view().elements;
    let mut order: Vec<usize> = (0..el.len()).collect();
    order.sort_by_key(|&i| (tube[i], index[i]));
    let (length, radius) = t.specimen.element_shape();
    let (mut points, mut lines, mut ids) = (Vec::new(), Vec::new(), Vec::new());
    for members in order.chunk_by(|&a, &b| tube[a] == tube[b]) {
        // The outer end of `i`: half a length along its axis, away from
        // `inner` (for a one-element tube, `sign` picks the end).
        let end = |i: usize, inner: Option<&usize>, sign: f64| {
            let a = dem_core::body_x_axis(&el.orient[i]);
            let s = inner.map_or(sign, |&k| -a.dot(&(el.pos[k] - el.pos[i])).signum());
            el.pos[i] + 0.5 * length * s * a
        };
        let m = members.len();
        let first = points.len() as u32;
        points.push(end(members[0], members.get(1), -1.0));
        points.extend(members.iter().map(|&i| el.pos[i]));
        points.push(end(members[m - 1], m.checked_sub(2).map(|k| &members[k]), 1.0));
        lines.push((first..points.len() as u32).collect());
        ids.extend(std::iter::repeat_n(tube[members[0]], members.len() + 2));
    }
    let mut f = PolyData::polylines(points, lines);
    f.field_f64("TimeValue", time_ps(t)).field_i64("step", t.sim.step as i64);
    let mut f = with_strain(f, t);
    f.point_f64s("radius_A", 1, std::iter::repeat_n(radius, ids.len())).point_i32s("tube", ids.into_iter());
    Some(f.to_vtp())
}

/// The force of chain `c` in nN if it is of `kind`, else NaN (one array
/// per kind in the frames).
fn force_nn_if(c: &Chain, kind: i32) -> f64 {
    if c.kind == kind {
        nn(c.force_ev_per_a)
    } else {
        f64::NAN
    }
}

/// A frame of `trajectory.gsd`: the elements as cylinders along their axes
/// with a type per role, the intact bonds and cross-links as bonds (types
/// `tube_bond`, `crosslink`), and logged arrays: per particle the labels,
/// slip (Å), cross-link count and interaction force (nN); per bond the
/// axial force of a tube bond and the shear force of a link (nN, NaN on
/// the other type); and the time (ps, from the start of loading) and strain (%).
fn gsd_frame(t: &TensileTest, e: &PerElement, chains: &[Chain]) -> dem_core::gsd::Frame {
    let (length_a, radius_a) = t.specimen.element_shape();
    let chains: Vec<&Chain> = chains.iter().filter(|c| c.kind < 2).collect();
    let top = Topology {
        types: ROLES.iter().map(|r| r.to_string()).collect(),
        typeid: e.role.clone(),
        length_a,
        radius_a,
        bond_types: vec!["tube_bond".into(), "crosslink".into()],
        bond_typeid: chains.iter().map(|c| c.kind as u32).collect(),
        bonds: chains.iter().map(|c| (c.i as u32, c.j as u32)).collect(),
    };
    let mut f = dem_core::gsd::elements_frame(&t.sim, &top);
    for (name, values) in t.specimen.labels() {
        f.i32s(&format!("log/particles/{name}"), 1, values);
    }
    f.f64s("log/particles/slip_A", 3, e.slip.iter().flat_map(|d| [d.x, d.y, d.z]))
        .i32s("log/particles/crosslinks", 1, e.links.iter().copied())
        .f64s("log/particles/force_nN", 3, e.force.iter().flat_map(|v| [v.x, v.y, v.z]).map(nn))
        .f64s("log/bonds/axial_force_nN", 1, chains.iter().map(|c| force_nn_if(c, 0)))
        .f64s("log/bonds/shear_force_nN", 1, chains.iter().map(|c| force_nn_if(c, 1)))
        .f64s("log/time_ps", 1, [time_ps(t)])
        .f64s("log/strain_percent", 1, [strain_percent(t)]);
    f
}

/// A quarter turn about body y: takes OVITO's cylinder axis (body z) to
/// the element axis (body x).
fn z_to_x() -> dem_core::Quat {
    dem_core::Quat::from_axis_angle(&Vec3::y_axis(), std::f64::consts::FRAC_PI_2)
}

/// One frame of a LAMMPS `dump custom` file: id, mol (tube), type (1 free,
/// 2 grip, 3 row end), position (Å), orientation quaternion with the
/// element axis along its body z (the axis OVITO's cylinder shape uses),
/// shape (the extents along body x, y, z: diameter, diameter, length, Å,
/// as LAMMPS gives ellipsoids; OVITO draws ellipsoids of the element's
/// size from them, and `trajectory.gsd` has the cylinders),
/// velocity (Å/fs), interaction force (nN), slip (Å), cross-links.
fn lammps_frame(t: &TensileTest, e: &PerElement) -> String {
    let el = t.sim.view().elements;
    let (length, radius) = t.specimen.element_shape();
    let diameter = 2.0 * radius;
    let labels = t.specimen.labels();
    let tube = labels.iter().find(|l| l.0 == "tube").map(|l| l.1.clone()).unwrap_or_else(|| vec![0; el.len()]);
    let (mut lo, mut hi) = (el.pos[0], el.pos[0]);
    for p in &el.pos {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let pad = radius + length;
    let mut s =
        format!("ITEM: TIMESTEP\n{}\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS ff ff ff\n", t.sim.step, el.len());
    for a in 0..3 {
        let _ = writeln!(s, "{:.6} {:.6}", lo[a] - pad, hi[a] + pad);
    }
    s += "ITEM: ATOMS id mol type x y z quatw quati quatj quatk shapex shapey shapez vx vy vz fx fy fz slipx slipy slipz crosslinks\n";
    for (i, mol) in tube.iter().enumerate() {
        let (p, v, f, d) = (el.pos[i], el.vel[i], e.force[i].map(nn), e.slip[i]);
        let q = (el.orient[i] * z_to_x()).into_inner();
        let _ = writeln!(
            s,
            "{} {} {} {:.6} {:.6} {:.6} {:.9} {:.9} {:.9} {:.9} {diameter} {diameter} {length} {:.6e} {:.6e} {:.6e} {:.6e} {:.6e} {:.6e} {:.6} {:.6} {:.6} {}",
            i + 1,
            mol + 1,
            e.role[i] + 1,
            p.x, p.y, p.z, q.w, q.i, q.j, q.k, v.x, v.y, v.z, f.x, f.y, f.z, d.x, d.y, d.z, e.links[i]
        );
    }
    s
}

/// Drops the frames of `path` after `step` (written by a run killed after
/// its last checkpoint), so a resumed run appends where its state is.
fn trim_dump(path: &Path, step: u64) -> Result<(), RunError> {
    let Ok(text) = std::fs::read_to_string(path) else { return Ok(()) };
    write(path, kept_dump(&text, step))
}

/// The frames of a dump up to and including `step`, whole.
fn kept_dump(text: &str, step: u64) -> &str {
    const HEAD: &str = "ITEM: TIMESTEP\n";
    for (start, _) in text.match_indices(HEAD) {
        let frame_step = text[start + HEAD.len()..].lines().next().and_then(|l| l.trim().parse::<u64>().ok());
        if frame_step.is_none_or(|f| f > step) {
            return &text[..start];
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resumed_dump_keeps_whole_frames_up_to_its_step() {
        let frame = |step: u64| format!("ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n1\n");
        let text = format!("{}{}{}", frame(400), frame(800), frame(1200));
        assert_eq!(kept_dump(&text, 800), format!("{}{}", frame(400), frame(800)));
        assert_eq!(kept_dump(&text, 799), frame(400));
        assert_eq!(kept_dump(&text, 1200), text);
        assert_eq!(kept_dump(&text, 0), "");
    }
}
