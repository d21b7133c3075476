"""Run by tests/test_distributed.py, serially and under ``mpiexec -np 3``: the parts of a
distributed run that the scene test does not reach on its own. It writes, from rank 0, a JSON
file with the dry volume (``GelForms.integrate``), a point probe, the gathered Fig. 6 section
of a revolved (deformation-curved) cylinder mesh, the area of a curved quarter disk, and the
norms the Newton solver uses."""
import json
import sys

import numpy as np
from ngsolve import Integrate

from ngsgel import geometries as geo
from ngsgel.distributed import Point, Reduction, activate, distribute
from ngsgel.equilibrium import solve_equilibrium
from ngsgel.forms import GelForms
from ngsgel.inputs import salt_bath, table1_model
from ngsgel.plotting import Section

activate()
disk = distribute(geo.quarter_disk(1.0, 0.3, 0.3))     # curved (order 2) after distribution
disk_area = Integrate(1.0, disk)
section = geo.cylinder_section(1.0, 2.0, maxh=0.6, boundary_maxh=0.3)
mesh = distribute(geo.revolve_section(section, 2))
model = table1_model(1e-2, True)
forms = GelForms(mesh, model, "3d", {"x0": "fix_x", "y0": "fix_y", "z0": "fix_z",
                                     "side": "permeable", "end": "permeable"})
forms.set_homogeneous(solve_equilibrium(model, salt_bath(50.0), forms.kin))
forms.set_bath(solve_equilibrium(model, salt_bath(200.0), forms.kin).mu)
forms.set_step((1.0, 0.0, 1e-3))
res = forms.x.CreateVector()
forms.begin_solve()
forms.residual(forms.x, res)
u = forms.state_cf()["u"]
J = forms.state_cf()["J"]
xy, vals = Section(mesh, "y0", (0, 2)).sample(u, J)
out = {"ranks": Reduction(mesh).size,
       "dry_volume": forms.integrate(1.0), "disk_area": disk_area,
       "point_u": list(Point(mesh, 0.5, 0.1, 1.0)(u)),
       "residual_norm": forms.free_norm(res),
       "balance_norm": forms.balance_norm(res),
       "block_norms": forms.block_norms(forms.x),
       "ndof": forms.ndof_global}
if Reduction(mesh).root:
    order = np.lexsort(np.round(xy.T, 9))
    out["section"] = np.column_stack([xy, vals])[order].tolist()
    with open(sys.argv[1], "w") as f:
        json.dump(out, f)
