"""The four ways a scene may use the deformation gradient F (dry reference configuration).

Each kinematics gives, for the weak form, the invariants (I1 = F:F, J = det F), the inverse
right Cauchy–Green tensor Cg⁻¹ restricted to the directions in which gradients live, the
gradient of a scalar field in those directions and the volume weight of the integrals; and,
for the homogeneous equilibrium solver, the stretches as a function of the free stretch.

- ``Solid3D``: F = I + Grad u.
- ``PlaneStrain``: (X, Y) mesh, F = diag-block(I + Grad u, 1).
- ``Axisymmetric``: (r, z) mesh, F = diag-block(I + Grad u, 1 + u_r/r), integrals weighted by r.
- ``Confined1D``: Z mesh, F = diag(λf, λf, 1 + u'), paper Eq. 55.
- ``Radial1D`` / ``Spherical1D``: R mesh of a radially symmetric long cylinder (plane strain,
  paper Eq. 41) or sphere, F = diag(1 + u', 1 + u/R, 1 or 1 + u/R), weights R or R².
- ``LongCylinder1D`` / ``GeneralizedPlaneStrain``: the long cylinder's R mesh or any 2D
  section with a free uniform axial stretch λz = 1 + w, w one global unknown (a NumberSpace
  dof) whose equation is zero net axial force, ∫ P_zz = 0.

Kinematics with ``global_stretch`` take (u, w) where the others take u.
"""
import inspect

import numpy as np

from .units import is_finite_number


class Kinematics:
    name = ""
    mesh_dim = 3
    n_free = 3          # number of equal free stretches in a homogeneous state
    global_stretch = False   # a free uniform axial stretch λz = 1 + w (w: one global unknown)

    def stretches(self, lam):
        """Principal stretches (λ1, λ2, λ3) of the homogeneous state with free stretch ``lam``."""
        raise NotImplementedError

    def free_stretch(self, J):
        """The free stretch of the homogeneous state with volume ratio J (inverse of stretches)."""
        fixed = np.prod(self.stretches(1.0))
        return (J / fixed) ** (1.0 / self.n_free)

    # --- NGSolve side -------------------------------------------------------------------
    def weight(self, mesh):
        from ngsolve import CF
        return CF(1.0)

    def grad(self, f):
        from ngsolve import grad
        return grad(f)

    def F_block(self, u):
        """The in-plane block of F that the mesh resolves: I + Grad u."""
        from ngsolve import Id, Grad
        return Id(self.mesh_dim) + Grad(u)

    def extra_stretch(self, u):
        """Out-of-mesh stretch (1 for plane strain, the hoop stretch for axisymmetry)."""
        return None

    #: the out-of-mesh stretch follows a dilation of the mesh directions (the hoop stretch)
    extra_dilates = False

    def invariants(self, u):
        return self._invariants(self.F_block(u), self.extra_stretch(u))

    def dilated_invariants(self, u, s):
        """I1, J of F dilated by 1 + s in every direction the body can dilate into (the mesh's,
        and the hoop direction of axisymmetry): the volumetric mode of the fixed-stress
        preconditioner (``GelForms.preconditioner``)."""
        lam = self.extra_stretch(u)
        if lam is not None and self.extra_dilates:
            lam = (1.0 + s) * lam
        return self._invariants((1.0 + s) * self.F_block(u), lam)

    @staticmethod
    def _invariants(Fb, lam):
        from ngsolve import InnerProduct, Det
        I1, J = InnerProduct(Fb, Fb), Det(Fb)
        if lam is not None:
            I1, J = I1 + lam * lam, J * lam
        return I1, J

    def metric_inv(self, u):
        """Cg⁻¹ on the mesh directions (gradients of scalars have no out-of-plane part)."""
        from ngsolve import Inv
        Fb = self.F_block(u)
        return Inv(Fb.trans * Fb)

    # which principal stretch (index into ``stretches``) each mesh axis carries
    mesh_axes = (0, 1, 2)

    def reference_displacement(self, stretches):
        """u0 = (λ_i − 1) X_i of a homogeneous state with principal ``stretches`` (as returned
        by the equilibrium solver, e.g. (λf, λf, λz)) on the dry mesh."""
        from ngsolve import x, y, z, CF
        coords = (x, y, z)[: self.mesh_dim]
        return CF(tuple((stretches[a] - 1.0) * c for a, c in zip(self.mesh_axes, coords)))


class Solid3D(Kinematics):
    name, mesh_dim, n_free = "3d", 3, 3

    def stretches(self, lam):
        return (lam, lam, lam)


class PlaneStrain(Kinematics):
    name, mesh_dim, n_free = "plane_strain", 2, 2
    mesh_axes = (0, 1)

    def stretches(self, lam):
        return (lam, lam, 1.0)

    def extra_stretch(self, u):
        from ngsolve import CF
        return CF(1.0)


class GeneralizedPlaneStrain(PlaneStrain):
    """A 2D section of a long body with a free uniform axial stretch: F = diag-block(I + Grad u,
    1 + w), zero net axial force."""
    name, n_free, global_stretch = "generalized_plane_strain", 3, True

    def stretches(self, lam):
        return (lam, lam, lam)

    def F_block(self, arg):
        return super().F_block(arg[0])

    def extra_stretch(self, arg):
        return 1.0 + arg[1]


def hoop_stretch(u_r, du_r):
    """The hoop stretch 1 + u_r/r at the mesh coordinate r = x, with its limit 1 + ∂u_r/∂r
    on the axis or at the centre (where probes sit); ``du_r`` = ∂u_r/∂r. The branches are
    switched by factors that depend on r alone: NGSolve 6.2.2608's C++ code generator
    (realcompile) emits an undeclared variable for an IfPos whose branches depend on the
    state (the radial 1D forms did not compile)."""
    from ngsolve import x, IfPos
    off_axis = IfPos(x - 1e-12, 1.0, 0.0)
    return 1.0 + off_axis * u_r / IfPos(x - 1e-12, x, 1.0) + (1.0 - off_axis) * du_r


class Axisymmetric(Kinematics):
    """(r, z) = (x, y) of the mesh; the axis r = 0 must carry u_r = 0."""
    name, mesh_dim, n_free = "axisymmetric", 2, 3
    mesh_axes = (0, 1)
    extra_dilates = True

    def stretches(self, lam):
        return (lam, lam, lam)   # (r, z, θ) in a free homogeneous state

    def weight(self, mesh):
        from ngsolve import x
        return x

    def extra_stretch(self, u):
        from ngsolve import Grad
        return hoop_stretch(u[0], Grad(u)[0, 0])


class Confined1D(Kinematics):
    """Laterally confined column, F = diag(λf, λf, 1 + du/dZ) (paper Eqs. 53, 55)."""
    name, mesh_dim, n_free = "confined1d", 1, 1

    def __init__(self, lambda_f=2.0):
        if not (is_finite_number(lambda_f) and lambda_f > 0):
            raise ValueError(f"lambda_f (lateral stretch) must be a finite number > 0, got "
                             f"{lambda_f!r}")
        self.lambda_f = float(lambda_f)

    def stretches(self, lam):
        return (self.lambda_f, self.lambda_f, lam)

    def F_block(self, u):
        from ngsolve import grad
        return 1.0 + grad(u)[0]      # a scalar CF (grad is a 1-vector in 1D)

    def invariants(self, u):
        lz = self.F_block(u)
        return 2.0 * self.lambda_f ** 2 + lz * lz, self.lambda_f ** 2 * lz

    def metric_inv(self, u):
        lz = self.F_block(u)
        return 1.0 / (lz * lz)

    mesh_axes = (2,)      # the 1D mesh coordinate is Z, the third stretch

class _Radial1D(Kinematics):
    """Radially symmetric bodies on a 1D mesh in the dry radius R (R = 0 must carry u = 0):
    F = diag(1 + u', 1 + u/R, ·); integrals weighted by R^(n_hoop)."""
    mesh_dim = 1
    mesh_axes = (0,)
    n_hoop = 1

    def F_block(self, u):
        from ngsolve import grad
        return 1.0 + grad(u)[0]      # a scalar CF (grad is a 1-vector in 1D)

    def _hoop(self, u):
        from ngsolve import grad
        return hoop_stretch(u, grad(u)[0])

    def invariants(self, u):
        lr, lt = self.F_block(u), self._hoop(u)
        I1 = lr * lr + self.n_hoop * lt * lt + (3 - 1 - self.n_hoop)
        J = lr * lt if self.n_hoop == 1 else lr * lt * lt
        return I1, J

    def metric_inv(self, u):
        lr = self.F_block(u)
        return 1.0 / (lr * lr)

    def weight(self, mesh):
        from ngsolve import x
        return x if self.n_hoop == 1 else x * x


class Radial1D(_Radial1D):
    """Long cylinder in plane strain, radially symmetric (the axon): F = diag(1 + u', 1 + u/R, 1)."""
    name, n_free, n_hoop = "radial", 2, 1

    def stretches(self, lam):
        return (lam, lam, 1.0)


class LongCylinder1D(_Radial1D):
    """Long cylinder, radially symmetric, free uniform axial stretch: F = diag(1 + u',
    1 + u/R, 1 + w), zero net axial force ∫ P_zz R dR = 0."""
    name, n_free, n_hoop, global_stretch = "long_cylinder", 3, 1, True

    def stretches(self, lam):
        return (lam, lam, lam)

    def invariants(self, arg):
        u, w = arg
        lr, lt, lz = self.F_block(u), self._hoop(u), 1.0 + w
        return lr * lr + lt * lt + lz * lz, lr * lt * lz

    def metric_inv(self, arg):
        return super().metric_inv(arg[0])


class Spherical1D(_Radial1D):
    """Sphere, radially symmetric: F = diag(1 + u', 1 + u/R, 1 + u/R)."""
    name, n_free, n_hoop = "spherical", 3, 2

    def stretches(self, lam):
        return (lam, lam, lam)


KINEMATICS = {"3d": Solid3D, "plane_strain": PlaneStrain, "axisymmetric": Axisymmetric,
              "confined1d": Confined1D, "radial": Radial1D, "spherical": Spherical1D,
              "long_cylinder": LongCylinder1D,
              "generalized_plane_strain": GeneralizedPlaneStrain}


def make_kinematics(name, **kw):
    """Kinematics by name: one of ``KINEMATICS``."""
    if isinstance(name, Kinematics):
        return name
    if not isinstance(name, str) or name not in KINEMATICS:
        raise ValueError(f"kinematics must be one of {sorted(KINEMATICS)}, got {name!r}")
    cls = KINEMATICS[name]
    takes = [p for p in inspect.signature(cls).parameters]
    unknown = sorted(set(kw) - set(takes))
    if unknown:
        raise TypeError(f"kinematics '{name}' takes no {unknown}"
                        + (f" (only {takes})" if takes else ""))
    return cls(**kw)
