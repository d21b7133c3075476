"""Where the Jacobian and residual time of one step goes (issue 24, item 1).

The step forms of the charged gel (Table 1 gel, NaCl, d = 1e-2, plane strain on the quarter
disk, u P2 × three μ P1, one thread) are split into their parts and variants, each assembled
at the same perturbed homogeneous state: the full step form of ``ngsgel.forms.GelForms``
(energy ``Variation`` + implicit flux term), the energy alone, the flux term alone, each
without ``Compile()``, and the energy's gradient written with ``CoefficientFunction.Diff``
as a first-order form. Times are medians of 7 after three warm-up assemblies.
Writes benchmarks/assembly.csv, benchmarks/plots/assembly.png and the table in
benchmarks/assembly.md. Run: python benchmarks/assembly.py [--out DIR] [--smoke]
(``--smoke``: one coarse mesh, into a temporary folder unless ``--out`` is given).
"""
import argparse
import os
import time

import ngsolve as ng
import numpy as np

from ngsgel import geometries as geo, material
from ngsgel.equilibrium import solve_equilibrium
from ngsgel.forms import GelForms, _symbolic_derivatives
from ngsgel.inputs import salt_bath, table1_model
from _report import markdown_table, study_folder, write_csv

HERE = os.path.dirname(os.path.abspath(__file__))
BCS = {"outer": "permeable", "xsym": "fix_y", "ysym": "fix_x"}


def median_ms(f, repeats=7):
    for _ in range(3):          # warm-up: the first assemblies of a process allocate
        f()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def variants(forms, model):
    """name -> list of integrators: the parts of the step form and their variants (built as
    NGSolve builds them by default; GelForms builds its own with symbolic derivatives, the
    rows "... symbolic derivatives")."""
    kin, w, dx = forms.kin, forms.w, forms.dx
    trial, test = forms.X.TrialFunction(), forms.X.TestFunction()
    u, mu = trial[0], list(trial[1:])
    I1, J = kin.invariants(u)
    energy = material.grand_energy(I1, J, mu, model)
    C = material.nominal_concentrations(J, mu, model)
    flux = -forms.beta_dt * material.mobility_form(
        [kin.grad(m) for m in mu], [kin.grad(s) for s in test[1:]], C, kin.metric_inv(u), model)
    gradient = sum(energy.Diff(t, s) for t, s in zip(trial, test))
    return {
        "step form (energy + flux)": [ng.Variation((energy * w).Compile() * dx),
                                      (flux * w).Compile() * dx],
        "energy (Variation)": [ng.Variation((energy * w).Compile() * dx)],
        "flux term": [(flux * w).Compile() * dx],
        "energy, no Compile": [ng.Variation((energy * w) * dx)],
        "flux term, no Compile": [(flux * w) * dx],
        "energy gradient by Diff": [(gradient * w).Compile() * dx],
    }


def measure(maxh):
    model = table1_model(1e-2)
    forms = GelForms(geo.quarter_disk(1.0, maxh=maxh), model, "plane_strain", BCS)
    forms.set_homogeneous(solve_equilibrium(model, salt_bath(50.0), forms.kin))
    x = forms.gf.vec
    x.FV().NumPy()[:] += 1e-4 * np.random.default_rng(0).standard_normal(len(x))
    forms.set_step((1.0, 0.0, 1e-3))
    res = x.CreateVector()
    def form(parts):
        a = ng.BilinearForm(forms.X, symmetric=False)
        for p in parts:
            a += p              # the integrators are built here
        return a

    rows = []
    built = [(name, form(parts)) for name, parts in variants(forms, model).items()]
    with _symbolic_derivatives():
        sd = variants(forms, model)
        built += [(f"{name}, symbolic derivatives", form(sd[name]))
                  for name in ("step form (energy + flux)", "energy (Variation)", "flux term")]
    for name, a in built:
        rows.append({"maxh": maxh, "ndof": forms.X.ndof, "elements": forms.mesh.ne,
                     "form": name,
                     "jacobian_ms": median_ms(lambda: a.AssembleLinearization(x)),
                     "residual_ms": median_ms(lambda: a.Apply(x, res))})
        print(f"{forms.X.ndof:6d} dofs  {name:28s} jacobian {rows[-1]['jacobian_ms']:7.1f} ms"
              f"  residual {rows[-1]['residual_ms']:6.1f} ms", flush=True)
    # what GelForms assembles: its step form's linearisation, its residual load vector
    rows.append({"maxh": maxh, "ndof": forms.X.ndof, "elements": forms.mesh.ne,
                 "form": "GelForms (matrix; residual as a load vector)",
                 "jacobian_ms": median_ms(lambda: forms.linearization(x)),
                 "residual_ms": median_ms(lambda: forms.residual(x, res))})
    return rows


def write(rows, out):
    os.makedirs(os.path.join(out, "plots"), exist_ok=True)
    rows = write_csv(os.path.join(out, "assembly.csv"), rows, ".4g")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    big = max(r["ndof"] for r in rows)
    sel = [r for r in rows if r["ndof"] == big]
    fig, ax = plt.subplots(figsize=(7, 3.2))
    y = np.arange(len(sel))
    ax.barh(y - 0.2, [r["jacobian_ms"] for r in sel], 0.4, label="Jacobian")
    ax.barh(y + 0.2, [r["residual_ms"] for r in sel], 0.4, label="residual")
    ax.set_yticks(y, [r["form"] for r in sel], fontsize=8)
    ax.set_xscale("log")
    ax.set_xlabel(f"ms per assembly ({big} dofs, one thread)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "plots", "assembly.png"), dpi=120)
    plt.close(fig)
    lines = markdown_table(["dofs", "form", "Jacobian [ms]", "residual [ms]"],
                           [(r["ndof"], r["form"], f"{r['jacobian_ms']:.1f}",
                             f"{r['residual_ms']:.1f}") for r in rows])
    share = {r["ndof"]: r["jacobian_ms"] for r in rows if r["form"] == "flux term"}
    whole = {r["ndof"]: r["jacobian_ms"] for r in rows if r["form"] == "step form (energy + flux)"}
    reading = ", ".join(f"{100 * share[n] / whole[n]:.0f} % at {n} dofs" for n in sorted(whole))
    with open(os.path.join(out, "assembly.md"), "w") as f:
        f.write("# Where the step's assembly time goes (benchmarks/assembly.py)\n\n"
                "Charged gel (Table 1, NaCl), plane strain quarter disk, u P2 × 3 μ P1, one "
                "thread, median of 7; written by `python benchmarks/assembly.py`.\n\n"
                + "\n".join(lines) + "\n\n![assembly](plots/assembly.png)\n\n"
                f"The implicit flux term's linearisation (automatic differentiation of a "
                f"first-order form) takes {reading} of the step form's Jacobian; the energy's "
                f"Hessian (Variation) the rest. Compile() is worth 2x (energy) to 4x (flux). "
                "Built with NGSolve's symbolic_integrator_uses_diff (\"symbolic derivatives\", "
                "as GelForms builds its forms) the energy's Hessian takes one evaluation of its "
                "gradient per component instead of the energy per pair of components; the flux "
                "term's AD linearisation does not change. GelForms' residual is a load vector "
                "of the energy differentiated by Diff at the state (docs/theory.md §6).\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="folder for the csv, plot and table (default benchmarks/)")
    ap.add_argument("--smoke", action="store_true", help="one coarse mesh, a temporary folder")
    args = ap.parse_args()
    out = study_folder(args, HERE)
    rows = []
    for maxh in ((0.3,) if args.smoke else (0.1, 0.05, 0.03)):
        rows += measure(maxh)
    write(rows, out)
    print(f"wrote {out}/assembly.csv, assembly.md, plots/assembly.png")


if __name__ == "__main__":
    main()
