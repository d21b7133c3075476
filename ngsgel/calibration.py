"""Calibration (paper Sec. 5.2): gel constants from equilibrium swelling, diffusivities from a
volume history, by nonlinear least squares with standard errors and correlations.

- ``fit_equilibrium``: NΩ, χ, C_f (any subset) from J(I) of free swelling in a 1:1 salt, on the
  homogeneous equilibrium solver (docs/theory.md §8). Residuals ln J_model − ln J_data (relative
  errors); NΩ and C_f are fitted in log space, χ linearly.
- ``fit_kinetics``: D1 and the ion diffusivity (or any positive number setting of a forward
  model) from V/V_dry against time, fitted in log space with a forward-difference Jacobian.
  The forward model is a scene (``scenes.get``) or the 1D sphere (``scenes.sphere``, not a
  runnable scene); it must accept the fitted names as settings and give ``series("t_h")`` and
  ``series("volume_ratio")``.

Standard errors: cov = s² (JᵀJ)⁻¹ in the fitted variables with s² = |r|²/(n − p), mapped to
the parameters by the delta method (log variables: stderr(θ) = θ stderr(ln θ)). A problem
whose data cannot determine a parameter (too few distinct points, a singular Jacobian, a
parameter driven to its bound, data that do not deswell with salt) raises
``NotIdentifiable`` (a ValueError) saying which parameters cannot be fitted.
"""
import csv
import dataclasses
import math
import os
import time

import numpy as np
from scipy.optimize import least_squares

from .inputs import Model, nacl, table1_gel
from .equilibrium import swelling_curve

# fitted variable z of each equilibrium parameter: (kind, lower, upper) in parameter units
EQ_PARAMS = {"N_Omega": ("log", 1e-7, 1.0), "chi": ("lin", -5.0, 5.0),
             "C_f_mM": ("log", 1e-3, 1e5)}
GEL_FIELDS = ("N_Omega", "chi", "C_f_mM", "z_f", "Omega", "T")
COND_MAX = 1e6         # condition number (normalised columns) above which J is singular:
                       # finite-difference Jacobians carry relative errors ~1e-8
REL_STDERR_MAX = 1.0    # a fitted (scaled) variable uncertain by more than this is not fitted


class NotIdentifiable(ValueError):
    """The data cannot determine some of the requested parameters."""


# ------------------------------------------------------------------------------------ data
def read_columns(path):
    """A CSV file with a header row -> {column: float array}; one-line errors."""
    if not os.path.isfile(path):
        raise FileNotFoundError(f"data file {path!r} does not exist")
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].lstrip().startswith("#")]
    if len(rows) < 2:
        raise ValueError(f"{path}: needs a header row and at least one data row")
    header = [h.strip() for h in rows[0]]
    cols = {h: [] for h in header}
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ValueError(f"{path}: row {i} has {len(row)} fields, the header has {len(header)}")
        for h, v in zip(header, row):
            try:
                x = float(v)
            except ValueError:
                raise ValueError(f"{path}: row {i}, column {h}: {v!r} is not a number") from None
            if not math.isfinite(x):
                raise ValueError(f"{path}: row {i}, column {h}: {v!r} is not finite")
            cols[h].append(x)
    return {h: np.array(v) for h, v in cols.items()}


def _column(cols, path, names, what):
    for n in names:
        if n in cols:
            return n, cols[n]
    raise ValueError(f"{path}: needs a column {' or '.join(names)} ({what}); "
                     f"its columns are {sorted(cols)}")


def prepared_J(prepared=None, water_content=None):
    """J of the as-prepared state w.r.t. dry: given, or 1/(1 − w) from the water volume
    fraction w of the as-prepared gel (paper Sec. 5.2: w = 0.689 -> 3.215)."""
    if prepared is not None and water_content is not None:
        raise ValueError("give either --prepared-J or --water-content, not both")
    if water_content is not None:
        if not 0.0 <= water_content < 1.0:
            raise ValueError(f"water content must be in [0, 1), got {water_content!r}")
        return 1.0 / (1.0 - water_content)
    if prepared is not None and not (math.isfinite(prepared) and prepared >= 1.0):
        raise ValueError(f"prepared J must be >= 1 (w.r.t. the dry gel), got {prepared!r}")
    return prepared


def _swelling(cols, path, base, what, prepared=None, water_content=None):
    """Column ``base`` (w.r.t. dry) or ``base_prepared`` converted with the as-prepared J."""
    name, v = _column(cols, path, (base, base + "_prepared"), what)
    jp = prepared_J(prepared, water_content)
    if name != base:
        if jp is None:
            raise ValueError(f"{path}: column {name} is relative to the as-prepared gel; give "
                             "--prepared-J or --water-content to convert it to the dry gel")
        v = v * jp
    elif jp is not None:
        raise ValueError(f"{path}: column {base} is already w.r.t. the dry gel; --prepared-J/"
                         f"--water-content apply only to a column {base}_prepared")
    if np.any(v <= 1.0):
        raise ValueError(f"{path}: {base} (w.r.t. the dry gel) must be > 1 in every row, "
                         f"got min {v.min():.4g}")
    return v


def equilibrium_data(path, prepared=None, water_content=None):
    """(I_mM, J w.r.t. dry) from a CSV with columns I_mM and J or J_prepared."""
    cols = read_columns(path)
    _, I = _column(cols, path, ("I_mM",), "ionic strength in mM")
    if np.any(I <= 0):
        raise ValueError(f"{path}: I_mM must be > 0 in every row, got min {I.min():g}")
    return I, _swelling(cols, path, "J", "swelling ratio", prepared, water_content)


def kinetic_data(path, prepared=None, water_content=None):
    """(t_h, V/V_dry) from a CSV with columns t_h and volume_ratio (or volume_ratio_prepared)."""
    cols = read_columns(path)
    _, t = _column(cols, path, ("t_h",), "time in hours")
    if np.any(t < 0):
        raise ValueError(f"{path}: t_h must be >= 0 in every row, got min {t.min():g}")
    return t, _swelling(cols, path, "volume_ratio", "V / V_dry", prepared, water_content)


# ------------------------------------------------------------------------------ statistics
def _check_identifiable(jac, names, active):
    """Raise ``NotIdentifiable`` for a parameter at its bound or a singular Jacobian."""
    at_bound = [n for n, a in zip(names, active) if a != 0]
    if at_bound:
        raise NotIdentifiable(f"cannot fit {', '.join(at_bound)}: driven to the bound of the "
                              "search range, the data do not determine it; fix it with --set and "
                              "drop it from --fit")
    col = np.linalg.norm(jac, axis=0)
    dead = [n for n, c in zip(names, col) if not c > 1e-12 * max(col.max(), 1e-300)]
    if dead:
        raise NotIdentifiable(f"cannot fit {', '.join(dead)}: the model does not depend on it "
                              "at these data")
    _, S, Vt = np.linalg.svd(jac / col)          # columns normalised: scale-free condition
    if S[-1] <= S[0] / COND_MAX:
        v = Vt[-1]
        which = [n for n, c in zip(names, v) if abs(c) > 0.25]
        raise NotIdentifiable(f"cannot fit {', '.join(which)} separately: the Jacobian is "
                              f"singular (condition number {S[0] / S[-1]:.3g}), only a "
                              "combination is determined; fix one with --set and drop it from "
                              "--fit")


def uncertainty(jac, residuals):
    """(stderr of the fitted variables, correlation matrix) from the Jacobian and residuals."""
    n, p = jac.shape
    dof = n - p
    s2 = float(residuals @ residuals) / dof if dof > 0 else math.nan
    _, S, Vt = np.linalg.svd(jac, full_matrices=False)
    cov = (Vt.T / S ** 2) @ Vt * s2
    se = np.sqrt(np.diag(cov))
    inv = (Vt.T / S ** 2) @ Vt                       # correlations do not need s²
    d = np.sqrt(np.diag(inv))
    return se, inv / np.outer(d, d)


def _check_precision(se_z, corr, names, kinds):
    """A fitted variable (log of a positive parameter, or χ) uncertain by more than
    REL_STDERR_MAX is not determined by the data: say which, and with what it trades off."""
    bad = [k for k, s in enumerate(se_z) if s > REL_STDERR_MAX]
    if bad:
        msgs = []
        for k in bad:
            others = [(abs(corr[k, j]), names[j], corr[k, j]) for j in range(len(names)) if j != k]
            partner = max(others)[1:] if others else None
            var = f"ln {names[k]}" if kinds[k] == "log" else names[k]
            msgs.append(f"{names[k]} (stderr of {var} {se_z[k]:.3g}"
                        + (f", correlation {partner[1]:+.4f} with {partner[0]}" if partner else "")
                        + ")")
        raise NotIdentifiable("cannot fit " + "; ".join(msgs) + " from these data: fix it with "
                              "--set and drop it from --fit, or add data")


def _pack(names, kinds, z, se_z, corr, extra):
    out = {}
    for n, k, zk, sk in zip(names, kinds, z, se_z):
        v = _from_z(k, zk)
        s = v * sk if k == "log" else sk
        out[n] = {"value": float(v), "stderr": None if math.isnan(s) else float(s)}
    out["correlation"] = {"parameters": list(names), "matrix": corr.tolist()}
    out.update(extra)
    return out


def _to_z(kind, v):
    return math.log(v) if kind == "log" else float(v)


def _from_z(kind, z):
    return math.exp(z) if kind == "log" else float(z)


# ----------------------------------------------------------------------------- equilibrium
def equilibrium_J(I_mM, gel):
    """Free-swelling J (w.r.t. dry) of ``gel`` in NaCl of ionic strengths ``I_mM``."""
    return swelling_curve(Model(gel, nacl()), I_mM, "3d")


def make_gel(values, base=None):
    """``base`` (default the Table 1 gel) with the fields of ``values`` replaced."""
    base = base or table1_gel()
    unknown = sorted(set(values) - set(GEL_FIELDS))
    if unknown:
        raise ValueError(f"unknown gel parameter(s) {unknown}; allowed: {list(GEL_FIELDS)}")
    return dataclasses.replace(base, **values)


def _parse_fit(fit, allowed):
    names = [n.strip() for n in (fit.split(",") if isinstance(fit, str) else fit) if n.strip()]
    if not names:
        raise ValueError(f"--fit needs at least one parameter of {list(allowed)}")
    bad = [n for n in names if n not in allowed]
    if bad or len(set(names)) != len(names):
        raise ValueError(f"--fit must list distinct parameters of {list(allowed)}, got {names}")
    return names


def fit_equilibrium(I_mM, J, fit=("N_Omega", "chi", "C_f_mM"), gel=None):
    """Fit ``fit`` (names of EQ_PARAMS) to J(I); the other gel constants (and the start
    values) come from ``gel`` (default Table 1). Returns the fit.json dictionary."""
    t0 = time.perf_counter()
    names = _parse_fit(fit, EQ_PARAMS)
    gel = gel or table1_gel()
    I_mM, J = np.asarray(I_mM, float), np.asarray(J, float)
    n_distinct = len(np.unique(I_mM))
    if n_distinct < len(names):
        raise NotIdentifiable(f"under-determined: {n_distinct} distinct ionic strength(s) for "
                              f"{len(names)} parameters ({', '.join(names)}); add data or fit "
                              f"fewer (--fit)")
    if "C_f_mM" in names:
        _check_deswelling(I_mM, J)
    kinds = [EQ_PARAMS[n][0] for n in names]
    lo = np.array([_to_z(k, EQ_PARAMS[n][1]) for n, k in zip(names, kinds)])
    hi = np.array([_to_z(k, EQ_PARAMS[n][2]) for n, k in zip(names, kinds)])
    lnJ = np.log(J)

    def residual(z):
        g = make_gel({n: _from_z(k, zk) for n, k, zk in zip(names, kinds, z)}, gel)
        try:
            return np.log(equilibrium_J(I_mM, g)) - lnJ
        except ValueError:          # no equilibrium below J_max: swells without bound
            return np.full_like(lnJ, math.log(1e7)) - lnJ

    z = _start(residual, names, kinds, gel, lo, hi)
    res = least_squares(residual, z, bounds=(lo, hi), method="trf", x_scale=1.0,
                        xtol=1e-12, ftol=1e-12, gtol=1e-12)
    _check_identifiable(res.jac, names, res.active_mask)
    se_z, corr = uncertainty(res.jac, res.fun)
    _check_precision(se_z, corr, names, kinds)
    fitted = make_gel({n: _from_z(k, zk) for n, k, zk in zip(names, kinds, res.x)}, gel)
    extra = {"fitted": names,
             "fixed": {f: getattr(fitted, f) for f in GEL_FIELDS if f not in names},
             "residuals": {"kind": "ln J_model - ln J_data", "values": res.fun.tolist(),
                           "rms": float(np.sqrt(np.mean(res.fun ** 2))),
                           "dof": int(len(J) - len(names))},
             "data": {"I_mM": I_mM.tolist(), "J": J.tolist(),
                      "J_fit": equilibrium_J(I_mM, fitted).tolist()},
             "evaluations": int(res.nfev), "wall_s": time.perf_counter() - t0}
    return _pack(names, kinds, res.x, se_z, corr, extra)


def _check_deswelling(I, J):
    """The model's J(I) decreases with salt (Donnan); data that do not cannot give C_f."""
    # Spearman rank correlation over the distinct salts (mean J per salt)
    Iu = np.unique(I)
    Ju = np.array([J[I == c].mean() for c in Iu])
    if len(Iu) < 2:
        return
    rank = np.argsort(np.argsort(Ju))
    rho = np.corrcoef(np.arange(len(Iu)), rank)[0, 1]
    if not rho <= -0.5:
        k = int(np.argmax(np.diff(np.log(Ju)))) if len(Iu) > 1 else 0
        raise NotIdentifiable(
            f"J is not monotone decreasing in I (rank correlation {rho:+.2f}; it rises from "
            f"{Ju[k]:.4g} at {Iu[k]:g} mM to {Ju[k + 1]:.4g} at {Iu[k + 1]:g} mM): the model's "
            "J(I) only decreases with salt, so C_f_mM (which sets that decrease) cannot be "
            "fitted; check the columns, or fix C_f_mM with --set and fit the others")


def _start(residual, names, kinds, gel, lo, hi):
    """The best of the given start (``gel``) and a coarse grid (3 values per parameter)."""
    grid = {"N_Omega": (1e-4, 1e-3, 1e-2), "chi": (0.0, 0.25, 0.5), "C_f_mM": (100.0, 1e3, 5e3)}
    cands = [np.array([_to_z(k, getattr(gel, n)) for n, k in zip(names, kinds)])]
    for combo in np.array(np.meshgrid(*[grid[n] for n in names])).reshape(len(names), -1).T:
        cands.append(np.array([_to_z(k, v) for k, v in zip(kinds, combo)]))
    cands = [np.clip(c, lo, hi) for c in cands]
    costs = [float(np.sum(residual(c) ** 2)) for c in cands]
    return cands[int(np.argmin(costs))]


def equilibrium_figure(result, path, gel=None):
    from .plotting import plt
    I = np.array(result["data"]["I_mM"])
    J = np.array(result["data"]["J"])
    fitted = make_gel({n: result[n]["value"] for n in result["fitted"]}, gel)
    Is = np.logspace(np.log10(I.min() / 2), np.log10(I.max() * 2), 80)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.semilogx(I, J, "o", color="C1", label="data")
    label = ", ".join(f"{n} = {result[n]['value']:.4g}" for n in result["fitted"])
    ax.semilogx(Is, equilibrium_J(Is, fitted), "-", color="C0", label=f"fit: {label}")
    ax.set_xlabel("ionic strength I [mM]")
    ax.set_ylabel("J = V / V_dry")
    ax.set_title("Equilibrium swelling fit (paper Fig. 5)")
    ax.set_ylim(0, None)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


# -------------------------------------------------------------------------------- kinetics
#: forward models that are not runnable scenes (``ngsgel run`` does not list them)
FORWARD_MODELS = {"sphere": "sphere"}


def forward_scene(name):
    """The scene ``name``: a forward model of :data:`FORWARD_MODELS` or a runnable scene."""
    from importlib import import_module
    from . import scenes
    if name in FORWARD_MODELS:
        return import_module(f".scenes.{FORWARD_MODELS[name]}", __package__).SCENE
    return scenes.get(name)


class VolumeHistory:
    """The forward model: settings (``values`` of the fitted names on top of ``settings``) ->
    (t_h, V/V_dry) of one run of ``scene``; counts runs and their wall time."""

    def __init__(self, scene="sphere", preset="fast", settings=None):
        self.scene = forward_scene(scene) if isinstance(scene, str) else scene
        self.preset, self.settings = preset, dict(settings or {})
        self.base = self.scene.resolve(preset, self.settings)
        self.runs, self.wall = 0, 0.0

    def __call__(self, values):
        th, V, wall = self.uncounted(values)
        self.count(1, wall)
        return th, V

    def uncounted(self, values):
        """(t_h, V/V_dry, wall seconds) of one run, not counted (:meth:`count` does)."""
        p = self.scene.resolve(self.preset, {**self.settings, **values})
        t0 = time.perf_counter()
        sim = self.scene.simulate(p)
        return sim.series("t_h"), sim.series("volume_ratio"), time.perf_counter() - t0

    def count(self, runs, wall):
        self.runs += runs
        self.wall += wall


def _key(z):
    return tuple(np.round(z, 14))


def fit_kinetics(t_h, V, forward, fit=("D1", "D_ion"), fd_step=0.05, max_runs=60, quiet=True):
    """Fit positive settings ``fit`` of the forward model (a ``VolumeHistory``) in log space
    to V(t); start values are the forward model's settings. Returns the fit.json dictionary."""
    from .parallel import is_root, map_runs
    t_start = time.perf_counter()
    allowed = [k for k, v in forward.base.items()
               if isinstance(v, float) and k in forward.scene.settings]
    names = _parse_fit(fit, allowed)
    for n in names:
        if not forward.base[n] > 0:
            raise ValueError(f"{n} must be > 0 to be fitted in log space, got {forward.base[n]!r}")
    t_h, V = np.asarray(t_h, float), np.asarray(V, float)
    n_distinct = len(np.unique(t_h))
    if n_distinct < len(names) + 1:
        raise NotIdentifiable(f"under-determined: {n_distinct} distinct time(s) for "
                              f"{len(names)} parameters ({', '.join(names)}); add data or fit "
                              "fewer (--fit)")
    z0 = np.array([math.log(forward.base[n]) for n in names])
    lo, hi = z0 - math.log(1e3), z0 + math.log(1e3)
    cache, series = {}, {}      # residuals and model series by rounded z
    failures = []

    def values(z):
        return {n: math.exp(zk) for n, zk in zip(names, z)}

    def attempt(z):
        """One forward run: (t_h, V, wall), or the message of a run that failed."""
        try:
            return forward.uncounted(values(z))
        except RuntimeError as err:
            return str(err)

    def evaluate(zs):
        """The forward runs at the points ``zs`` not yet computed. A Jacobian's columns are
        independent runs: under mpirun they spread over the ranks (every rank then holds
        every result, and all ranks take the same fit path), else one after another."""
        todo = list({_key(z): z for z in zs if _key(z) not in cache}.values())
        if todo and forward.runs + len(todo) > max_runs:
            raise RuntimeError(f"kinetic fit did not converge within {max_runs} forward runs")
        outs = map_runs(attempt, todo) if len(todo) > 1 else [attempt(z) for z in todo]
        for z, o in zip(todo, outs):
            key, vals = _key(z), values(z)
            if isinstance(o, str):            # a forward run that failed: reject this step
                forward.count(1, 0.0)
                failures.append(f"{vals}: {o}")
                cache[key] = None
                continue
            th, Vm, wall = o
            forward.count(1, wall)
            if t_h.max() > th[-1] * (1 + 1e-9):
                raise ValueError(f"data reach t = {t_h.max():g} h but the forward model ends at "
                                 f"{th[-1]:g} h; set its protocol (cycles, hours_high, "
                                 "hours_low) with --set")
            cache[key] = np.interp(t_h, th, Vm) / V - 1.0
            series[key] = (th, Vm)
            if not quiet and is_root():
                print(f"  run {forward.runs}: " + ", ".join(f"{n} = {v:.5g}" for n, v in
                                                          vals.items())
                      + f"  rms = {np.sqrt(np.mean(cache[key] ** 2)):.4g}", flush=True)

    def model_at(z):
        evaluate([z])
        return cache[_key(z)]

    def residual(z):
        r = model_at(z)
        return np.full(len(t_h), 1e3) if r is None else r

    def jacobian(z):
        steps = []
        for k in range(len(z)):
            dz = np.zeros_like(z)
            dz[k] = fd_step if z[k] + fd_step <= hi[k] else -fd_step
            steps.append(dz)
        evaluate([z] + [z + dz for dz in steps])          # at once: over the ranks
        r0 = model_at(z)
        cols = []
        for k, dz in enumerate(steps):
            r1 = model_at(z + dz)
            if r0 is None or r1 is None:
                raise RuntimeError("a forward run failed while differencing: "
                                   + (failures[-1] if failures else ""))
            cols.append((r1 - r0) / dz[k])
        return np.array(cols).T

    if model_at(z0) is None:
        raise RuntimeError(f"the forward model failed at the start values: {failures[-1]}")
    res = least_squares(residual, z0, jac=jacobian, bounds=(lo, hi), method="trf",
                        x_scale=1.0, xtol=1e-4, ftol=1e-8, gtol=1e-8)
    jac = jacobian(res.x)
    _check_identifiable(jac, names, res.active_mask)
    se_z, corr = uncertainty(jac, res.fun)
    _check_precision(se_z, corr, names, ["log"] * len(names))
    th, Vm = series[_key(res.x)]
    extra = {"fitted": names, "forward_model": {"scene": forward.scene.name,
                                                "preset": forward.preset,
                                                "settings": forward.settings},
             "residuals": {"kind": "V_model / V_data - 1", "values": res.fun.tolist(),
                           "rms": float(np.sqrt(np.mean(res.fun ** 2))),
                           "dof": int(len(V) - len(names))},
             "data": {"t_h": t_h.tolist(), "volume_ratio": V.tolist()},
             "model": {"t_h": th.tolist(), "volume_ratio": Vm.tolist()},
             "fd_step_log": fd_step, "forward_runs": forward.runs,
             "forward_wall_s": forward.wall, "failed_runs": failures,
             "wall_s": time.perf_counter() - t_start}
    return _pack(names, ["log"] * len(names), res.x, se_z, corr, extra)


def kinetics_figure(result, path):
    from .plotting import plt
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(result["data"]["t_h"], result["data"]["volume_ratio"], "o", ms=3, color="C1",
            label="data")
    label = ", ".join(f"{n} = {result[n]['value']:.4g}" for n in result["fitted"])
    ax.plot(result["model"]["t_h"], result["model"]["volume_ratio"], "-", color="C0",
            label=f"fit ({result['forward_model']['scene']}): {label}")
    ax.set_xlabel("t [h]")
    ax.set_ylabel("V / V_dry")
    ax.set_title("Volume history fit (paper Fig. 7)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


# ------------------------------------------------------------------------ command line glue
# default forward model of ``ngsgel fit kinetics``: the cylinder at a coarse setting with the
# paper's protocol, one cycle (used when no --preset is given; --set overrides each of these;
# its cost: benchmarks/fit.md)
COARSE = {"cylinder": {"cycles": 1, "hours_high": 24.0, "hours_low": 24.0, "maxh": 1.0,
                       "boundary_maxh": 0.5, "layers": 3, "layer0": 0.01, "layer_growth": 1.6,
                       "rtol": 1e-2, "atol_u": 1e-4, "atol_mu": 1e-4, "dt0_s": 0.02}}


def forward_settings(scene, preset, sets):
    """(preset, settings) of the forward model: the coarse defaults of ``scene`` when no
    preset is named, then the user's ``--set`` values."""
    if preset is None:
        return "fast", {**COARSE.get(scene, {}), **sets}
    return preset, dict(sets)


def parse_gel_sets(sets):
    """``--set`` strings of ``fit equilibrium`` -> Gel fields (z_f an integer)."""
    out = {}
    for k, v in sets.items():
        if k not in GEL_FIELDS:
            raise ValueError(f"unknown gel parameter '{k}' in --set; allowed: {list(GEL_FIELDS)}")
        try:
            out[k] = float(v)
        except ValueError:
            raise ValueError(f"--set {k} must be a number, got {v!r}") from None
        if k == "z_f" and out[k].is_integer():      # else Gel names z_f's range
            out[k] = int(out[k])
    return out


def gel_settings(path):
    """N_Omega, chi, C_f_mM of an equilibrium fit.json (fitted or fixed), as scene settings."""
    import json
    if not os.path.isfile(path):
        raise FileNotFoundError(f"gel file {path!r} does not exist")
    with open(path) as f:
        r = json.load(f)
    out = {}
    for n in EQ_PARAMS:
        if n in r and isinstance(r[n], dict):
            out[n] = float(r[n]["value"])
        elif n in r.get("fixed", {}):
            out[n] = float(r["fixed"][n])
        else:
            raise ValueError(f"{path}: no {n} (expected an 'ngsgel fit equilibrium' fit.json)")
    return out


def report(result):
    """Values ± standard errors and the correlation matrix, as printed lines."""
    names = result["fitted"]
    lines = []
    for n in names:
        v, s = result[n]["value"], result[n]["stderr"]
        err = "(no stderr: as many data as parameters)" if s is None else \
            f"± {s:.3g} ({100 * s / abs(v) if v else math.inf:.2g} %)"
        lines.append(f"  {n:8s} = {v:.6g} {err}")
    m = np.array(result["correlation"]["matrix"])
    if len(names) > 1:
        lines.append("  correlation: " + "; ".join(
            f"{names[i]}-{names[j]} {m[i, j]:+.4f}" for i in range(len(names))
            for j in range(i + 1, len(names))))
    res = result["residuals"]
    lines.append(f"  residual rms {res['rms']:.3g} ({res['kind']}), {res['dof']} dof, "
                 f"{result['wall_s']:.3g} s")
    return "\n".join(lines)
