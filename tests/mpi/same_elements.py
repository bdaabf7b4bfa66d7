"""The element frames of run B equal run A's as datasets: every
vtk/elements_STEP.vtp of A against B's file of that step, which may be a
.pvtp of per-rank pieces (a shared run), read as one dataset by VTK's
parallel reader (what ParaView uses) through pyvista. Points are matched
by the global element id; every point array must be the same values, and
elements.pvd must list the same steps at the same times, and every file
it lists must read as the whole run.

    python same_elements.py RUN_A RUN_B
"""
import re
import sys
from pathlib import Path

import numpy as np
import pyvista as pv
from vtkmodules.vtkIOXML import vtkXMLPPolyDataReader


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


def frames(vtk: Path) -> dict:
    out = {}
    for f in vtk.iterdir():
        m = re.fullmatch(r"elements_(\d+)\.(vtp|pvtp)", f.name)
        if m:
            out[int(m.group(1))] = f
    return out


def times(pvd: Path) -> list:
    return [(float(t), re.sub(r"\.p?vtp$", "", f)) for t, f in re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', pvd.read_text())]


def main(a: Path, b: Path) -> None:
    fa, fb = frames(a / "vtk"), frames(b / "vtk")
    assert fa.keys() == fb.keys(), f"steps differ: {sorted(fa)} against {sorted(fb)}"
    pieces = 0
    for step, path in sorted(fa.items()):
        da, db = read(path), read(fb[step])
        if fb[step].suffix == ".pvtp":
            pieces += 1
            # The pieces are every element once.
            assert sorted(db["id"]) == list(range(da.n_points)), f"step {step}: the pieces do not hold every element once"
        order = np.argsort(db["id"])
        assert np.array_equal(da.points, db.points[order]), f"step {step}: positions differ"
        names = set(da.point_data.keys())
        assert names == set(db.point_data.keys()), f"step {step}: arrays {sorted(names)} against {sorted(db.point_data.keys())}"
        for name in names:
            assert np.array_equal(da[name], db[name][order]), f"step {step}: {name} differs"
    assert times(a / "vtk" / "elements.pvd") == times(b / "vtk" / "elements.pvd"), "elements.pvd lists other times"
    # Every file elements.pvd lists reads as the whole run.
    n = read(fa[max(fa)]).n_points
    for _, f in re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', (b / "vtk" / "elements.pvd").read_text()):
        assert read(b / "vtk" / f).n_points == n, f"{f} from elements.pvd does not hold every element"
    print(f"{len(fa)} element frames equal as datasets ({pieces} read from per-rank pieces)")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
