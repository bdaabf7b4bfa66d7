//! Trajectories for the viewers: VTK XML PolyData frames (`.vtp`, arrays
//! base64-encoded) with `.pvd` collections carrying each frame's time, so
//! ParaView plays the run; and an optional LAMMPS `dump custom` text file
//! that OVITO reads. Frames every `protocol.vtk_every_ps` from the first
//! step on, and always one of the final state.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use dem_core::vtk::PolyData;
use dem_core::Vec3;

use crate::error::RunError;
use crate::folder::{append, write};
use crate::run::{nn, Observer, TensileTest};

/// Writes the frames of a run into `vtk/` of its output folder.
pub struct Trajectory {
    every_steps: u64,
    dump: bool,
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
        let mut me =
            Self { every_steps: p.steps().vtk_every, dump: p.lammps_dump, last_written: None, lists_written: None };
        let step = t.sim.step;
        let frame_due = step > 0 && me.every_steps > 0 && step.is_multiple_of(me.every_steps);
        if let (true, Some(dir)) = (p.lammps_dump, t.out_dir()) {
            trim_dump(&dir.join("dump.lammpstrj"), if frame_due { step - 1 } else { step })?;
        }
        if frame_due {
            me.frame(t, false)?;
        }
        Ok(me)
    }

    /// Writes the frame of the present step (once), and the `.pvd` lists
    /// if `LIST_EVERY_S` has passed since they were last written or `last`.
    fn frame(&mut self, t: &TensileTest, last: bool) -> Result<(), RunError> {
        let Some(dir) = t.out_dir() else { return Ok(()) };
        let step = t.sim.step;
        let vtk = dir.join("vtk");
        if self.last_written != Some(step) {
            dem_core::io::create_subdir_no_link(&vtk)
                .map_err(|source| RunError::Io { path: vtk.display().to_string(), source })?;
            write(&vtk.join(format!("elements_{step:09}.vtp")), &elements_vtp(t))?;
            write(&vtk.join(format!("chains_{step:09}.vtp")), &chains_vtp(t))?;
            if self.dump {
                append(&dir.join("dump.lammpstrj"), &lammps_frame(t))?;
            }
            self.last_written = Some(step);
        }
        if last || self.lists_written.is_none_or(|w| w.elapsed().as_secs_f64() >= LIST_EVERY_S) {
            for kind in ["elements", "chains"] {
                write(&vtk.join(format!("{kind}.pvd")), &collection(&vtk, kind, t.cfg.protocol.dt_fs)?)?;
            }
            self.lists_written = Some(Instant::now());
        }
        Ok(())
    }
}

impl Observer for Trajectory {
    fn after_step(&mut self, t: &TensileTest, _last: bool) -> Result<(), RunError> {
        if self.every_steps > 0 && t.sim.step.is_multiple_of(self.every_steps) {
            self.frame(t, false)?;
        }
        Ok(())
    }

    fn at_end(&mut self, t: &TensileTest) -> Result<(), RunError> {
        self.frame(t, true)
    }
}

/// Time of the present state since the start of the run, ps.
fn time_ps(t: &TensileTest) -> f64 {
    t.sim.step as f64 * t.cfg.protocol.dt_fs * 1e-3
}

/// Strain of the last sample, % (0 before loading).
fn strain_percent(t: &TensileTest) -> f64 {
    if t.loading() || t.state.stage == crate::records::Stage::Done {
        t.state.samples.last().map_or(0.0, |s| s.strain_percent)
    } else {
        0.0
    }
}

/// The `.pvd` collection of every `KIND_STEP.vtp` frame in `vtk`, by step.
fn collection(vtk: &Path, kind: &str, dt_fs: f64) -> Result<String, RunError> {
    let io = |source| RunError::Io { path: vtk.display().to_string(), source };
    let mut steps: Vec<u64> = std::fs::read_dir(vtk)
        .map_err(io)?
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.strip_prefix(&format!("{kind}_"))?.strip_suffix(".vtp")?.parse().ok()
        })
        .collect();
    steps.sort_unstable();
    let files: Vec<(f64, String)> =
        steps.iter().map(|&step| (step as f64 * dt_fs * 1e-3, format!("{kind}_{step:09}.vtp"))).collect();
    Ok(dem_core::vtk::collection(files.iter().map(|(time, f)| (*time, f.as_str()))))
}

/// The frame's common field data: time (ps) and step come with
/// [`dem_core::vtk`]'s frames; the strain (%) is the test's.
fn with_strain(mut f: PolyData, t: &TensileTest) -> PolyData {
    f.field_f64("strain_percent", strain_percent(t));
    f
}

/// The elements as [`dem_core::vtk::elements_frame`] gives them (points
/// with axis, length and radius for a cylinder glyph, velocities, tags),
/// with slip, intact cross-links, the specimen's labels (for the bundle:
/// tube, row, index along the tube) and the grip flag.
fn elements_vtp(t: &TensileTest) -> String {
    let el = &t.sim.elements;
    let n = el.len();
    let slip = t.slip().unwrap_or_else(|| vec![Vec3::zeros(); n]);
    let mut links = vec![0i32; n];
    for &(i, j) in t.specimen.links().map_or(&[][..], |k| t.sim.bond_set(k).pairs()) {
        links[i as usize] += 1;
        links[j as usize] += 1;
    }
    let grip = el.tag_id("grip");
    let (length, radius) = t.specimen.element_shape();
    let mut f = with_strain(dem_core::vtk::elements_frame(&t.sim, length, radius, time_ps(t)), t);
    f.point_vec3s("slip_A", slip.iter())
        .point_f64s("slip_magnitude_A", 1, slip.iter().map(|d| d.norm()))
        .point_i32s("crosslinks", links.into_iter());
    for (name, values) in t.specimen.labels() {
        f.point_i32s(name, values.into_iter());
    }
    f.point_i32s("grip", el.tag.iter().map(|&g| i32::from(Some(g) == grip)));
    f.to_vtp()
}

/// The specimen's force chains ([`crate::specimen::Specimen::chains`]) as
/// lines between their elements, with `force_nN` and `kind` (0 bond, 1
/// cross-link, 2 broken cross-link).
fn chains_vtp(t: &TensileTest) -> String {
    let lines = t.specimen.chains(&t.sim);
    let cells = lines.iter().map(|c| (c.i as u32, c.j as u32)).collect();
    let mut f = PolyData::lines(&t.sim.elements.pos, cells);
    f.field_f64("TimeValue", time_ps(t)).field_i64("step", t.sim.step as i64);
    let mut f = with_strain(f, t);
    f.cell_f64s("force_nN", lines.iter().map(|c| nn(c.force_ev_per_a))).cell_i32s("kind", lines.iter().map(|c| c.kind));
    f.to_vtp()
}

/// One frame of a LAMMPS `dump custom` file: id, type (1 free, 2 grip),
/// position (Å), orientation quaternion, velocity (Å/fs), radius (Å).
fn lammps_frame(t: &TensileTest) -> String {
    let el = &t.sim.elements;
    let (length, radius) = t.specimen.element_shape();
    let grip = el.tag_id("grip");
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
    s += "ITEM: ATOMS id type x y z quatw quati quatj quatk vx vy vz radius\n";
    for i in 0..el.len() {
        let (p, q, v) = (el.pos[i], el.orient[i], el.vel[i]);
        let kind = if Some(el.tag[i]) == grip { 2 } else { 1 };
        let _ = writeln!(
            s,
            "{} {kind} {:.6} {:.6} {:.6} {:.9} {:.9} {:.9} {:.9} {:.6e} {:.6e} {:.6e} {}",
            i + 1,
            p.x,
            p.y,
            p.z,
            q.w,
            q.i,
            q.j,
            q.k,
            v.x,
            v.y,
            v.z,
            radius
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
