"""The vehicle as the 6DOF core consumes it: frozen, validated values in SI.

A vehicle is data: mass elements (whose properties vary with their propellant), engine groups (lumped engines
with a thrust point, an installed cant and a gimbal), and aerodynamic configurations (tables). Nothing here names a
particular vehicle; ``vehicles/`` holds the files and loaders that build these objects.

Body frame B: origin at the datum (e.g. the core base), x along the vehicle axis towards the nose, z in the pitch
plane (for the A.L.S. the booster sits at negative z), y completing the right-handed triad. The 6DOF state is
referred to the centre of mass, which moves in B as propellant is used.

Thrust direction of a group at pitch angle ``ep = cant_pitch + delta_pitch`` and yaw angle
``ey = cant_yaw + delta_yaw`` (rad)::

    u_B = (cos ep cos ey,  sin ey,  sin ep cos ey)

so positive ``ep`` tilts the thrust towards +z and positive ``ey`` towards +y.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import InputError, check_finite, check_increasing, check_positive, check_range

# Columns of a mass-property table row (all about the datum origin O, in the body frame):
#   m [kg], S_x, S_y, S_z [kg m] (first moments m*c), J_xx, J_yy, J_zz, J_xy, J_xz, J_yz [kg m^2]
# where J is the inertia *tensor matrix* about O (off-diagonal entries J_xy = -integral(x y dm)).
# All columns are additive over elements, so the vehicle's properties are sums, shifted to the centre
# of mass with the parallel-axis theorem.
MASS_COLUMNS = ("m", "Sx", "Sy", "Sz", "Jxx", "Jyy", "Jzz", "Jxy", "Jxz", "Jyz")


@dataclass(frozen=True)
class MassElement:
    """A part of the vehicle with its own propellant (e.g. core, booster) or none (payload).

    prop_kg: (K,) strictly increasing propellant masses, from 0 to at least ``prop_initial_kg``.
    props:   (K, 10) mass-property rows (``MASS_COLUMNS``) of the whole element (dry + propellant) at each
             propellant mass; interpolated linearly.
    jettison_on_depletion: when the element's propellant reaches zero the element leaves the vehicle.
    aero_config_after_jettison: index of the aerodynamic configuration to use after it has left (or -1: keep).
    """

    name: str
    prop_kg: np.ndarray
    props: np.ndarray
    prop_initial_kg: float
    jettison_on_depletion: bool = False
    aero_config_after_jettison: int = -1

    def __post_init__(self):
        f = f"element '{self.name}'"
        pk = np.asarray(self.prop_kg, float)
        if pk.size == 1:  # no propellant: a single row
            check_finite(f"{f}.prop_kg", pk)
        else:
            check_increasing(f"{f}.prop_kg", pk)
        pr = check_finite(f"{f}.props", self.props).reshape(pk.size, 10)
        if np.any(pr[:, 0] <= 0):
            i = int(np.argmax(pr[:, 0] <= 0))
            raise InputError(f"{f}.props[{i}].mass_kg", float(pr[i, 0]), "> 0")
        for i in range(pk.size):
            J = _tensor(pr[i, 4:10])
            c = pr[i, 1:4] / pr[i, 0]
            Jc = J - pr[i, 0] * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
            ev = np.linalg.eigvalsh(Jc)
            if ev.min() <= 0:
                raise InputError(f"{f}.props[{i}].inertia", Jc.round(6).tolist(),
                                 "a positive-definite tensor about the centre of mass")
        if pk[0] != 0.0:
            raise InputError(f"{f}.prop_kg[0]", float(pk[0]), "0 (table must start at empty)")
        check_range(f"{f}.prop_initial_kg", self.prop_initial_kg, 0.0, float(pk[-1]))
        object.__setattr__(self, "prop_kg", pk)
        object.__setattr__(self, "props", pr)


@dataclass(frozen=True)
class EngineGroup:
    """Identical engines lumped into one resultant thrust (per-engine values are multiplied by ``n_engines``).

    Thrust of the group = n * (thrust_vac_N - p_ambient * exit_area_m2) along u_B (module docstring), applied at
    ``position_m`` (body frame, from the datum). Mass flow n * mdot_kg_s drawn from ``element``.
    The actuator between commanded and actual deflection is a first-order lag ``actuator_tau_s`` with rate limit
    ``actuator_rate_rad_s``; deflections are limited to +-``gimbal_limit_rad`` about the installed cant.

    Gimbals: ``mounts_m`` None (default): one actuator for the group, its lumped thrust at ``position_m``.
    ``mounts_m`` (n_engines, 3) [m]: each engine gimbals on its own (same limits and actuator) and thrusts
    ``1/n_engines`` of the group along its own line through its own mount point, so a differential deflection
    makes a roll moment. The mount points' centroid must be ``position_m`` (the resultant of equal deflections,
    which the group-level models use).
    """

    name: str
    element: int
    n_engines: int
    thrust_vac_N: float
    mdot_kg_s: float
    exit_area_m2: float
    position_m: np.ndarray
    cant_pitch_rad: float = 0.0
    cant_yaw_rad: float = 0.0
    gimbal_limit_rad: float = 0.0
    actuator_tau_s: float = 0.05
    actuator_rate_rad_s: float = 0.5
    mounts_m: np.ndarray | None = None

    def __post_init__(self):
        f = f"engine group '{self.name}'"
        if int(self.n_engines) < 1:
            raise InputError(f"{f}.n_engines", self.n_engines, ">= 1")
        check_positive(f"{f}.thrust_vac_N", self.thrust_vac_N)
        check_positive(f"{f}.mdot_kg_s", self.mdot_kg_s)
        check_range(f"{f}.exit_area_m2", self.exit_area_m2, 0.0)
        pos = check_finite(f"{f}.position_m", self.position_m).reshape(3)
        object.__setattr__(self, "position_m", pos)
        check_range(f"{f}.cant_pitch_rad", self.cant_pitch_rad, -np.pi / 2, np.pi / 2)
        check_range(f"{f}.cant_yaw_rad", self.cant_yaw_rad, -np.pi / 2, np.pi / 2)
        check_range(f"{f}.gimbal_limit_rad", self.gimbal_limit_rad, 0.0, np.pi / 4)
        check_positive(f"{f}.actuator_tau_s", self.actuator_tau_s)
        check_positive(f"{f}.actuator_rate_rad_s", self.actuator_rate_rad_s)
        if self.mounts_m is not None:
            mt = check_finite(f"{f}.mounts_m", self.mounts_m)
            if mt.shape != (int(self.n_engines), 3):
                raise InputError(f"{f}.mounts_m.shape", mt.shape, f"({int(self.n_engines)}, 3): one mount per engine")
            off = float(np.max(np.abs(mt.mean(axis=0) - pos)))
            if off > 1e-6 * max(1.0, float(np.max(np.abs(pos)))):
                raise InputError(f"{f}.mounts_m (centroid)", mt.mean(axis=0).round(6).tolist(),
                                 f"the thrust point {pos.round(6).tolist()} m (the resultant of equal deflections)")
            object.__setattr__(self, "mounts_m", mt)

    @property
    def n_actuators(self) -> int:
        """Number of gimbals: n_engines with per-engine mounts, else 1 (lumped)."""
        return 1 if self.mounts_m is None else int(self.n_engines)

    @property
    def actuator_positions_m(self) -> np.ndarray:
        """(n_actuators, 3) mount points [m] (body frame, from the datum)."""
        return self.position_m[None, :].copy() if self.mounts_m is None else self.mounts_m.copy()

    @property
    def isp_vac_s(self) -> float:
        from .constants import G0
        return self.thrust_vac_N / (self.mdot_kg_s * G0)


@dataclass(frozen=True)
class AeroConfig:
    """Aerodynamic tables of one configuration, coefficients on the total angle of attack.

    mach:  (nM,) strictly increasing Mach breakpoints; alpha: (nA,) strictly increasing total angle of attack
           breakpoints [rad], starting at 0.
    CA, CN: (nM, nA) axial and normal force coefficients (body axes; the axial force qbar S CA acts along -x,
           the normal force qbar S CN acts against the cross-flow, see below).
    xcp:   (nM, nA) centre of pressure along body x from the datum [m] where the normal force acts.
    CD:    (nM,) drag coefficient along the air-relative velocity (wind axes), added to the body-axis forces;
           used for spheres (NESC cases); zeros for a launch vehicle described by CA/CN.
    Clp, Cmq, Cnr: rate damping derivatives [1/rad], with the non-dimensional rates p b/(2V), q c/(2V), r b/(2V).

    Force in body axes: F_x = -qbar S CA;  the normal force qbar S CN acts against the cross-flow component of the
    air-relative velocity, in the plane containing the x axis and that velocity, at x = xcp.
    interp: 'linear' or 'cubic' (Catmull-Rom cubic Hermite, exact at breakpoints, C1).
    out_of_table: 'error' (the trajectory stops with a recorded reason) or 'clamp' (clamped; every clamped
                  evaluation is counted in the result).
    """

    name: str
    S_ref_m2: float
    mach: np.ndarray
    alpha_rad: np.ndarray
    CA: np.ndarray
    CN: np.ndarray
    xcp_m: np.ndarray
    CD: np.ndarray | None = None
    b_ref_m: float = 1.0
    c_ref_m: float = 1.0
    Clp: float = 0.0
    Cmq: float = 0.0
    Cnr: float = 0.0
    interp: str = "linear"
    out_of_table: str = "error"

    def __post_init__(self):
        f = f"aero config '{self.name}'"
        check_positive(f"{f}.S_ref_m2", self.S_ref_m2)
        M = check_increasing(f"{f}.mach", self.mach)
        A = check_increasing(f"{f}.alpha_rad", self.alpha_rad)
        if M[0] < 0:
            raise InputError(f"{f}.mach[0]", float(M[0]), ">= 0")
        if A[0] != 0.0:
            raise InputError(f"{f}.alpha_rad[0]", float(A[0]), "0 (total angle of attack starts at zero)")
        shape = (M.size, A.size)
        tabs = {}
        for nm in ("CA", "CN", "xcp_m"):
            t = check_finite(f"{f}.{nm}", getattr(self, nm))
            if t.shape != shape:
                raise InputError(f"{f}.{nm}.shape", t.shape, f"{shape} (len(mach), len(alpha))")
            tabs[nm] = t
        CD = np.zeros(M.size) if self.CD is None else check_finite(f"{f}.CD", self.CD)
        if CD.shape != (M.size,):
            raise InputError(f"{f}.CD.shape", CD.shape, f"({M.size},)")
        if self.interp not in ("linear", "cubic"):
            raise InputError(f"{f}.interp", self.interp, "'linear' or 'cubic'")
        if self.out_of_table not in ("error", "clamp"):
            raise InputError(f"{f}.out_of_table", self.out_of_table, "'error' or 'clamp'")
        check_positive(f"{f}.b_ref_m", self.b_ref_m)
        check_positive(f"{f}.c_ref_m", self.c_ref_m)
        for nm in ("Clp", "Cmq", "Cnr"):
            check_finite(f"{f}.{nm}", getattr(self, nm))
        object.__setattr__(self, "mach", M)
        object.__setattr__(self, "alpha_rad", A)
        for nm, t in tabs.items():
            object.__setattr__(self, nm, t)
        object.__setattr__(self, "CD", CD)


@dataclass(frozen=True)
class VehicleModel:
    name: str
    elements: tuple[MassElement, ...]
    engine_groups: tuple[EngineGroup, ...] = ()
    aero_configs: tuple[AeroConfig, ...] = ()
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        if len(self.elements) < 1:
            raise InputError(f"vehicle '{self.name}'.elements", len(self.elements), ">= 1 element")
        for g in self.engine_groups:
            if not 0 <= g.element < len(self.elements):
                raise InputError(f"engine group '{g.name}'.element", g.element,
                                 f"0..{len(self.elements) - 1} (index of a mass element)")
        for e in self.elements:
            if e.aero_config_after_jettison >= max(1, len(self.aero_configs)):
                raise InputError(f"element '{e.name}'.aero_config_after_jettison", e.aero_config_after_jettison,
                                 f"-1..{len(self.aero_configs) - 1}")

    @property
    def actuator_group(self) -> np.ndarray:
        """(A,) engine-group index of each actuator (gimbal), in the order of the 6DOF state: the groups in
        order, each with its ``n_actuators``."""
        return np.array([g for g, grp in enumerate(self.engine_groups) for _ in range(grp.n_actuators)], np.int64)

    @property
    def actuator_names(self) -> tuple:
        """(A,) names: the group's name for a lumped group, '<group> <k>' (k from 1) per engine."""
        return tuple(grp.name if grp.mounts_m is None else f"{grp.name} {k + 1}"
                     for grp in self.engine_groups for k in range(grp.n_actuators))

    # -- convenience, vectorised mass properties (same formulas as the kernel) --
    def mass_properties(self, prop_kg: np.ndarray, attached: np.ndarray | None = None):
        """Mass [kg], centre of mass in B [m] and inertia tensor about the centre of mass [kg m^2].

        prop_kg: (n_elements,) propellant remaining per element. attached: (n_elements,) bools.
        """
        prop_kg = np.asarray(prop_kg, float)
        attached = np.ones(len(self.elements), bool) if attached is None else np.asarray(attached, bool)
        tot = np.zeros(10)
        for e, p, a in zip(self.elements, prop_kg, attached):
            if not a:
                continue
            if e.prop_kg.size == 1:
                tot += e.props[0]
            else:
                tot += np.array([np.interp(p, e.prop_kg, e.props[:, j]) for j in range(10)])
        m = tot[0]
        c = tot[1:4] / m
        J = _tensor(tot[4:10]) - m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
        return m, c, J


def _tensor(row6) -> np.ndarray:
    Jxx, Jyy, Jzz, Jxy, Jxz, Jyz = row6
    return np.array([[Jxx, Jxy, Jxz], [Jxy, Jyy, Jyz], [Jxz, Jyz, Jzz]], float)


def point_mass_props(m, c, J_cm) -> np.ndarray:
    """Mass-property row (``MASS_COLUMNS``) of a body of mass m with centre c [m] and inertia J_cm about c.

    Batched: m (...), c (..., 3), J_cm (..., 3, 3) broadcast together and give rows (..., 10)."""
    m = np.asarray(m, float)
    c = np.asarray(c, float)
    J_cm = np.asarray(J_cm, float)
    cc = np.einsum("...i,...i->...", c, c)
    J_O = J_cm + m[..., None, None] * (cc[..., None, None] * np.eye(3) - c[..., :, None] * c[..., None, :])
    return np.stack([m + 0.0 * cc, m * c[..., 0], m * c[..., 1], m * c[..., 2], J_O[..., 0, 0], J_O[..., 1, 1],
                     J_O[..., 2, 2], J_O[..., 0, 1], J_O[..., 0, 2], J_O[..., 1, 2]], axis=-1)


def body_axis_tables(alpha_rad, CA=None, CN=None, CL=None, CD=None, Cm=None, xcp_m=None, x_ref_m=0.0,
                     l_ref_m=1.0, name="aero"):
    """(CA, CN, xcp_m) tables (nM, nA) on total angle of attack from coefficients in body or wind axes.

    Give CA and CN (body axes) or CL and CD (wind axes: ``CA = CD cos a - CL sin a``, ``CN = CL cos a + CD sin a``),
    and either the centre of pressure ``xcp_m`` or the pitching-moment coefficient ``Cm`` about the reference
    point ``x_ref_m`` (body x from the datum, towards the nose) with reference length ``l_ref_m``, nose-up positive:
    ``Cm = CN (xcp - x_ref) / l_ref``, so ``xcp = x_ref + Cm l_ref / CN``. Where CN = 0 (at zero incidence) the
    centre of pressure is the limit, taken from the nearest incidence with a normal force at the same Mach; a
    moment without normal force there (a pure couple, which this model cannot carry) is refused.
    Converted once, when the tables are loaded.
    """
    a = np.asarray(alpha_rad, float)[None, :]
    if (CA is None) == (CL is None) or (CA is None) != (CN is None) or (CL is None) != (CD is None):
        raise InputError(f"{name} (coefficients)", "given",
                         "CA and CN (body axes) or CL and CD (wind axes), not both, not one of a pair")
    if CL is not None:
        CL = check_finite(f"{name}.CL", CL)
        CD = check_finite(f"{name}.CD", CD)
        CA = CD * np.cos(a) - CL * np.sin(a)
        CN = CL * np.cos(a) + CD * np.sin(a)
    CA = check_finite(f"{name}.CA", CA)
    CN = check_finite(f"{name}.CN", CN)
    if (xcp_m is None) == (Cm is None):
        raise InputError(f"{name} (centre of pressure)", "given", "either xcp or Cm about the reference point")
    if xcp_m is not None:
        return CA, CN, check_finite(f"{name}.xcp", xcp_m) * np.ones_like(CN)
    Cm = check_finite(f"{name}.Cm", Cm)
    check_positive(f"{name}.l_ref_m", l_ref_m)
    tiny = 1e-12 * max(1.0, float(np.max(np.abs(CN))))
    has = np.abs(CN) > tiny
    xcp = np.where(has, x_ref_m + Cm * l_ref_m / np.where(has, CN, 1.0), np.nan)
    for i in range(CN.shape[0]):
        if not has[i].any():
            if np.any(np.abs(Cm[i]) > tiny):
                raise InputError(f"{name}.Cm (Mach row {i})", Cm[i].tolist(), "0 where CN is 0 (no pure couple)")
            xcp[i] = x_ref_m
            continue
        for j in np.nonzero(~has[i])[0]:
            if abs(Cm[i, j]) > tiny:
                raise InputError(f"{name}.Cm (Mach row {i}, alpha {np.degrees(a[0, j]):g} deg)", float(Cm[i, j]),
                                 "0 where CN is 0 (a pure couple cannot be carried by a centre of pressure)")
            k = np.nonzero(has[i])[0]
            xcp[i, j] = xcp[i, k[np.argmin(np.abs(k - j))]]
    return CA, CN, xcp
