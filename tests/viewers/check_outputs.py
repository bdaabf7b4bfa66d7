"""Loads a small run's trajectory with the real readers and renders one
picture each: the .pvd/.vtp frames with pyvista (VTK, as ParaView reads
them) and the LAMMPS dump with ovito. Checks element counts, fields and
frame times against the run's own config and summary.

usage: python check_outputs.py RUN_DIR OUT_DIR
"""
import json
import os
import sys
import tomllib

run, out = sys.argv[1], sys.argv[2]
os.makedirs(out, exist_ok=True)
summary = json.load(open(os.path.join(run, "summary.json")))
cfg = tomllib.load(open(os.path.join(run, "config.toml"), "rb"))
n = summary["elements"]
dt_ps = cfg["protocol"]["dt_fs"] * 1e-3
every = round(cfg["protocol"]["vtk_every_ps"] / dt_ps)
steps = summary["steps"]
want_steps = sorted(set(range(every, steps + 1, every)) | {steps})
want_times = [s * dt_ps for s in want_steps]


def close(a, b):
    return abs(a - b) <= 1e-9 * max(1.0, abs(b))


import pyvista as pv  # noqa: E402

pv.OFF_SCREEN = True
reader = pv.get_reader(os.path.join(run, "vtk", "elements.pvd"))
times = list(reader.time_values)
assert len(times) == len(want_times) and all(map(close, times, want_times)), (times, want_times)
reader.set_active_time_value(times[-1])
mesh = reader.read()[0]
assert mesh.n_points == n, (mesh.n_points, n)
for field in ["axis", "length_A", "radius_A", "velocity_A_per_fs", "slip_A", "crosslinks", "tube", "row", "grip"]:
    assert field in mesh.point_data, (field, list(mesh.point_data))
assert mesh.point_data["axis"].shape == (n, 3)
assert abs(float(mesh.field_data["TimeValue"][0]) - times[-1]) < 1e-9
chains = pv.get_reader(os.path.join(run, "vtk", "chains.pvd"))
chains.set_active_time_value(times[-1])
lines = chains.read()[0]
assert lines.n_lines > 0 and "force_nN" in lines.cell_data and "kind" in lines.cell_data
# Segments as cylinders, as a ParaView glyph filter draws them.
cyl = pv.Cylinder(direction=(1, 0, 0), radius=1.0, height=1.0)
glyphs = mesh.glyph(orient="axis", scale=False, geom=cyl.scale((mesh.point_data["length_A"][0], 2 * mesh.point_data["radius_A"][0], 2 * mesh.point_data["radius_A"][0]), inplace=False))
p = pv.Plotter(off_screen=True, window_size=(1200, 400))
p.add_mesh(glyphs, scalars=None, color="lightsteelblue")
p.add_mesh(lines, scalars="force_nN", line_width=2)
p.view_xz()
p.screenshot(os.path.join(out, "pyvista.png"))
print(f"pyvista: {len(times)} frames at {times[0]:.3f}..{times[-1]:.3f} ps, {mesh.n_points} elements, {lines.n_lines} chain lines")

from ovito.io import import_file  # noqa: E402
from ovito.vis import TachyonRenderer, Viewport  # noqa: E402

pipeline = import_file(os.path.join(run, "dump.lammpstrj"))
assert pipeline.source.num_frames == len(want_steps), (pipeline.source.num_frames, len(want_steps))
data = pipeline.compute(pipeline.source.num_frames - 1)
assert data.particles.count == n, (data.particles.count, n)
assert data.attributes["Timestep"] == steps, data.attributes["Timestep"]
for prop in ["Position", "Orientation", "Velocity", "Radius", "Particle Type"]:
    assert prop in data.particles, (prop, list(data.particles.keys()))
pipeline.add_to_scene()
vp = Viewport(type=Viewport.Type.Front)
vp.zoom_all()
vp.render_image(size=(1200, 400), filename=os.path.join(out, "ovito.png"), renderer=TachyonRenderer())
print(f"ovito: {pipeline.source.num_frames} frames, {data.particles.count} particles, last timestep {data.attributes['Timestep']}")
