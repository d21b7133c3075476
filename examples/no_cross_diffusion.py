"""With and without cross-diffusion: what the solvent-ion drag does (paper Figs. 4, 9).

The same confined gel and 3x salt jump as examples/constrained.py, solved twice: with the
paper's Maxwell-Stefan model (ions drag solvent) and with the "no cross-diffusion" model
(``Model(..., cross_diffusion=False)``, scene setting ``cross_diffusion``). Both end in the
same equilibrium (it does not depend on the kinetics); on the way, only the first swells.

    python examples/no_cross_diffusion.py [--fast] [--out DIR]

Prints max swelling, undershoot of the final shrinkage and end value of both; writes
DIR/comparison.png.
"""
import json
import os

from ngsgel import scenes


def main(fast=False, out="results/examples/no_cross_diffusion"):
    scene = scenes.get("constrained")
    p = scene.resolve("fast" if fast else "paper", {"c_ion": 200.0, "d": 1e-2})
    from ngsgel.plotting import plt
    fig, ax = plt.subplots(figsize=(5.5, 4))
    result = {}
    for cross, style in ((True, "-"), (False, "--")):
        sim, u_inf, _ = scene.simulate(dict(p, cross_diffusion=cross))
        t, u = sim.series("t"), sim.series("u_top")
        key = "cross" if cross else "no_cross"
        result[key] = {"max_swell": float(u.max()), "min_u": float(u.min()),
                       "u_top_final": float(u[-1]), "u_inf": u_inf}
        ax.semilogx(t[1:], u[1:], style, label="with cross-diffusion" if cross else "without")
    ax.axhline(u_inf, color="0.5", ls=":", label="equilibrium")
    ax.set_xlabel("D1 t / L0²")
    ax.set_ylabel("u_top / L0")
    ax.legend(fontsize=8)
    fig.tight_layout()
    os.makedirs(out, exist_ok=True)
    fig.savefig(os.path.join(out, "comparison.png"), dpi=120)
    plt.close(fig)
    return result


if __name__ == "__main__":
    from _args import parse
    print(json.dumps(main(*parse(__doc__, "no_cross_diffusion")), indent=2))
