"""Boundary conditions by boundary name (docs/theory.md §7).

A condition is a string of '+'-joined tokens, or a sequence of tokens:
- ``permeable``: μ_k = bath values of the moment (Dirichlet on every chemical potential);
  without it a face is impermeable (zero flux, natural).
- ``fix_x``, ``fix_y``, ``fix_z``: that displacement component is 0 (symmetry plane/roller);
  in 1D ``fix_z`` (or ``fix``) fixes the single component.
- ``clamped``: every displacement component is 0.
- ``free`` (or ``impermeable``): traction free and impermeable, the default.
"""

MECHANICAL = {"fix_x": (0,), "fix_y": (1,), "fix_z": (2,), "clamped": (0, 1, 2), "fix": (0, 1, 2)}
TOKENS = set(MECHANICAL) | {"permeable", "free", "impermeable"}


def mesh_boundaries(mesh):
    """Names of the codimension-1 boundaries of ``mesh``."""
    return sorted({b for b in mesh.GetBoundaries() if b})


def mesh_bboundaries(mesh):
    """Names of the codimension-2 regions (points in 2D, edges in 3D), e.g. a line support."""
    return sorted({b for b in mesh.GetBBoundaries() if b and b != "default"})


def parse(bcs, mesh):
    """Validate ``bcs`` (name -> condition) against the mesh; return
    (permeable names, {component: [faces fixed]}, {component: [points/edges fixed]}).
    Names may be boundaries or, for displacement conditions only, codim-2 regions."""
    names = mesh_boundaries(mesh)
    bnames = mesh_bboundaries(mesh) if mesh.dim > 1 else []
    if not isinstance(bcs, dict):
        raise ValueError(f"boundary conditions must be a dict name -> condition, got {type(bcs).__name__}")
    permeable, fixed, fixed_bb = [], {0: [], 1: [], 2: []}, {0: [], 1: [], 2: []}
    for name, cond in bcs.items():
        if name not in names and name not in bnames:
            raise ValueError(f"mesh has no boundary named '{name}'; its boundaries are {names}"
                             + (f" (points/edges: {bnames})" if bnames else ""))
        target = fixed if name in names else fixed_bb
        tokens = cond.split("+") if isinstance(cond, str) else list(cond)
        for tok in tokens:
            tok = tok.strip()
            if tok not in TOKENS:
                raise ValueError(f"unknown boundary condition '{tok}' on '{name}'; "
                                 f"allowed: {sorted(TOKENS)}")
            if tok == "permeable":
                if target is fixed_bb:
                    raise ValueError(f"'{name}' is a point/edge: it can carry displacement "
                                     "conditions only, not 'permeable'")
                permeable.append(name)
            for comp in MECHANICAL.get(tok, ()):
                if mesh.dim == 1:
                    comp = 0
                if comp < mesh.dim and name not in target[comp]:
                    target[comp].append(name)
    return permeable, fixed, fixed_bb


def regex(names):
    """NGSolve boundary regex for a list of names ('' matches nothing)."""
    return "|".join(names)
