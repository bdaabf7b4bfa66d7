"""The VTK frames of run B equal run A's as datasets: every
vtk/KIND_STEP.vtp of A (KIND elements, chains, tubes) against B's file of
that step, which may be a .pvtp of per-rank pieces (a shared run), read as
one dataset by VTK's parallel reader (what ParaView uses) through pyvista.

- elements: points matched by the global element id; every point array
  the same values;
- chains: the same lines (kind and the ids of both ends), each with the
  same end positions and forces;
- tubes: every tube passes through the same points (a shared run's tube
  is split where it crosses from one rank's piece to the next).

KIND.pvd must list the same steps at the same times, and every file it
lists must read as the whole run.

    python same_frames.py RUN_A RUN_B
"""
import re
import sys
from pathlib import Path

import numpy as np
import pyvista as pv
from vtkmodules.vtkIOXML import vtkXMLPPolyDataReader

KINDS = ("elements", "chains", "tubes")


def read(path: Path):
    """A .vtp file, or a .pvtp file's pieces as one dataset, read by VTK's
    parallel PolyData reader (ParaView's reader for .pvtp)."""
    if path.suffix != ".pvtp":
        return pv.read(path)
    r = vtkXMLPPolyDataReader()
    r.SetFileName(str(path))
    r.Update()
    assert r.GetNumberOfPieces() > 1, f"{path}: not in pieces"
    return pv.wrap(r.GetOutput())


def frames(vtk: Path, kind: str) -> dict:
    out = {}
    for f in vtk.iterdir():
        m = re.fullmatch(kind + r"_(\d+)\.(vtp|pvtp)", f.name)
        if m:
            out[int(m.group(1))] = f
    return out


def listed(pvd: Path) -> list:
    return re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', pvd.read_text())


def same_elements(da, db, step):
    assert sorted(db["id"]) == list(range(da.n_points)), f"step {step}: the elements are not every element once"
    order = np.argsort(db["id"])
    assert np.array_equal(da.points, db.points[order]), f"step {step}: positions differ"
    names = set(da.point_data.keys())
    assert names == set(db.point_data.keys()), f"step {step}: arrays {sorted(names)} against {sorted(db.point_data.keys())}"
    for name in names:
        assert np.array_equal(da[name], db[name][order]), f"step {step}: {name} differs"


def chain_rows(d):
    """One row per line: kind, both ends' ids, forces, both ends' positions,
    sorted."""
    ends = d.lines.reshape(-1, 3)
    assert (ends[:, 0] == 2).all(), "a chain that is not one segment"
    i, j = ends[:, 1], ends[:, 2]
    ids = d.point_data["id"]
    cells = d.cell_data
    rows = np.column_stack([cells["kind"], ids[i], ids[j], cells["bond_axial_force_nN"], cells["link_shear_force_nN"], d.points[i], d.points[j]])
    return rows[np.lexsort(rows[:, 2::-1].T)]


def same_chains(da, db, step):
    a, b = chain_rows(da), chain_rows(db)
    assert a.shape == b.shape, f"step {step}: {len(a)} chains against {len(b)}"
    assert np.array_equal(a, b, equal_nan=True), f"step {step}: chains differ"


def same_tubes(da, db, step):
    ta, tb = da.point_data["tube"], db.point_data["tube"]
    assert set(ta) == set(tb), f"step {step}: other tubes"
    for t in set(ta):
        pa, pb = np.unique(da.points[ta == t], axis=0), np.unique(db.points[tb == t], axis=0)
        assert np.array_equal(pa, pb), f"step {step}: tube {t} passes through other points"
    assert np.array_equal(np.unique(da["radius_A"]), np.unique(db["radius_A"])), f"step {step}: radius_A differs"


def main(a: Path, b: Path) -> None:
    said = []
    for kind, same in zip(KINDS, (same_elements, same_chains, same_tubes)):
        fa, fb = frames(a / "vtk", kind), frames(b / "vtk", kind)
        assert fa.keys() == fb.keys(), f"{kind}: steps differ: {sorted(fa)} against {sorted(fb)}"
        if not fa:
            continue
        pieces = 0
        for step, path in sorted(fa.items()):
            pieces += ".pvtp" in (path.suffix, fb[step].suffix)
            same(read(path), read(fb[step]), step)
        strip = lambda rows: [(float(t), re.sub(r"\.p?vtp$", "", f)) for t, f in rows]
        pa, pb = a / "vtk" / f"{kind}.pvd", b / "vtk" / f"{kind}.pvd"
        assert strip(listed(pa)) == strip(listed(pb)), f"{kind}.pvd lists other times"
        # Every file the list names reads as the whole run.
        n = read(fa[max(fa)]).n_points
        for _, f in listed(pb):
            got = read(b / "vtk" / f).n_points
            assert kind != "elements" or got == n, f"{f} from {kind}.pvd does not hold every element"
        said.append(f"{len(fa)} {kind} frames ({pieces} from pieces)")
    print("equal as datasets: " + ", ".join(said))


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
