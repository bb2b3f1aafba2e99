"""Load vehicles, missions and wind profiles from unit-stating data files into validated SI values.

    load_vehicle("als") | load_vehicle("vehicles/simple/vehicle.toml")  -> flightsim.vehicle.VehicleModel
    load_mission("als")                                                   -> Mission
    load_wind_profile("van69", scale=0.6)                                 -> (alt_m, north_m_s, east_m_s)

A name resolves to ``vehicles/<name>/vehicle.toml`` (``mission.toml``) or ``vehicles/winds/<name>.csv``; a path is
used as given (a directory means its ``vehicle.toml``). Nothing in here names a particular vehicle: the A.L.S. and
the simple vehicle are both just files. See ``vehicles/README.md`` for the file format.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flightsim.constants import DEG, FT, G0, WGS84_MU, WGS84_OMEGA
from flightsim.errors import InputError
from flightsim.vehicle import AeroConfig, EngineGroup, MassElement, VehicleModel, body_axis_tables, point_mass_props

from .massprops import SHAPES, Component, Tank, element_table
from . import schema as S
from .units import UNITS, Fields, read_csv_table

ROOT = Path(__file__).resolve().parent


def _resolve(path_or_name, default_file: str) -> Path:
    if not isinstance(path_or_name, (str, os.PathLike)) or not str(path_or_name):
        raise InputError(f"{default_file.split('.')[0]} name or path", path_or_name,
                         "a name under vehicles/ or a path (str or os.PathLike)")
    p = Path(path_or_name)
    if p.suffix in (".toml", ".csv") and p.exists():
        return p
    if p.is_dir():
        return p / default_file
    cand = ROOT / str(path_or_name) / default_file
    if cand.exists():
        return cand
    if p.exists():
        return p
    avail = sorted(d.name for d in ROOT.iterdir() if (d / default_file).exists())
    from flightsim.schema import closest
    near = closest(str(path_or_name), avail)
    what = default_file.split(".")[0]
    raise InputError(f"{what} name or path", str(path_or_name), f"an existing file or one of {avail}",
                     f"did you mean '{near}'?" if near else "", problem="is not found")


def _read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as e:
        raise InputError(str(path), "unreadable", f"a readable TOML file ({e.strerror})", problem="is") from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(str(path), "not valid TOML", f"TOML syntax ({e})", problem="is") from None
    except UnicodeDecodeError:
        raise InputError(str(path), "not UTF-8 text", "a UTF-8 TOML file", problem="is") from None


def _label(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return path.name


# ----------------------------------------------------------------------------------------------------------------
# vehicle
# ----------------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ElementDesign:
    """How an element's mass-property table was built (SI), kept for plots, checks and other models."""

    name: str
    components: tuple[Component, ...]
    tanks: tuple[Tank, ...]
    propellant_load_kg: float
    mixture_ratio: float

    @property
    def dry_mass_kg(self) -> float:
        return float(sum(c.mass_kg for c in self.components))

    def dry_cg_m(self) -> np.ndarray:
        return np.sum([c.mass_kg * c.centre_m for c in self.components], axis=0) / self.dry_mass_kg


@dataclass(frozen=True)
class VehicleDesign:
    """Design data behind a VehicleModel (in ``VehicleModel.metadata['design']``)."""

    file: str
    description: str
    elements: tuple[ElementDesign, ...]
    aero_z_ref_m: tuple[float, ...]   # z of the line of action of the axial force, per aero config [m]
    aero_files: tuple[str, ...]
    reference: dict = field(default_factory=dict)  # published values to check against (SI), see the file


def _component(F: Fields) -> Component:
    shape = F.get("shape")
    point = shape == "point"
    length = F.get("length", 0.0 if point else ...)
    radius = F.get("radius", 0.0 if point else ...)
    if not point:
        if length <= 0:
            raise InputError(F.f("length"), F.raw("length"), "> 0 for a cylinder or shell")
        if radius <= 0:
            raise InputError(F.f("radius"), F.raw("radius"), "> 0 for a cylinder or shell")
    return Component(F.get("name"), shape, F.get("mass"), F.get("x_base"), length, radius,
                     F.get("y_axis"), F.get("z_axis"))


def _aero(F: Fields, base: Path) -> tuple[AeroConfig, float, str]:
    name = F.get("name")
    rel = F.get("table")
    if F.get("daveml") is not None:
        if rel:
            raise InputError(F.f("table"), rel, "'' with [aero.daveml] (one source of coefficients)")
        return _aero_daveml(F, base)
    if not rel:
        raise InputError(F.f("table"), "missing", "a CSV file name, or an [aero.daveml] table", problem="is")
    path = base / rel
    cols = read_csv_table(path, S.AERO_BODY_COLUMNS, field=rel, optional=S.AERO_BODY_OPTIONAL)
    M, A = cols["mach"], cols["alpha"]
    machs = []
    for k in range(M.size):  # rows sorted by Mach, then alpha within each Mach
        if not machs or M[k] != machs[-1]:
            if machs and M[k] < machs[-1]:
                raise InputError(f"{rel}: mach (data row {k + 1})", float(M[k]),
                                 f"> {machs[-1]:g}: rows sorted by increasing Mach, then alpha")
            machs.append(M[k])
    nM = len(machs)
    if M.size % nM:
        raise InputError(f"{rel}: rows", M.size, f"a full grid: the same alpha breakpoints for each of {nM} Mach")
    nA = M.size // nM
    alpha = A[:nA]
    for i in range(nM):
        blk = slice(i * nA, (i + 1) * nA)
        if np.any(M[blk] != machs[i]):
            raise InputError(f"{rel}: rows for mach {machs[i]:g}", int(np.sum(M == machs[i])),
                             f"{nA} rows (one per alpha breakpoint)")
        if not np.array_equal(A[blk], alpha):
            d = np.diff(A[blk])
            j = int(np.argmax(d <= 0)) + 1 if np.any(d <= 0) else 0
            raise InputError(f"{rel}: alpha (mach {machs[i]:g}, data row {i * nA + j + 1})",
                             float(A[blk][j] / DEG), "the same strictly increasing alpha breakpoints [deg] "
                                                      "for every Mach, starting at 0")
    grid = {k: cols[k].reshape(nM, nA) for k in ("CA", "CN", "xcp", "CL", "CD", "Cm") if k in cols}
    if "CL" in grid or "Cm" in grid:
        # wind axes and/or a pitching moment: converted once to the kernel's CA, CN, xcp tables
        wind = "CL" in grid
        ca, cn, xcp = body_axis_tables(alpha, CA=grid.get("CA"), CN=grid.get("CN"), CL=grid.get("CL"),
                                       CD=grid.get("CD") if wind else None, Cm=grid.get("Cm"),
                                       xcp_m=grid.get("xcp"), x_ref_m=_x_ref(F), l_ref_m=_l_ref(F), name=rel)
        grid = {"CA": ca, "CN": cn, "xcp": xcp}
        CD = None if wind or "CD" not in cols else cols["CD"].reshape(nM, nA)[:, 0]
    else:
        for k in ("CA", "CN", "xcp"):
            if k not in grid:
                raise InputError(f"{rel}: column {k}", "missing", f"a column '{k} [...]' (or CL, CD and Cm)")
        CD = cols["CD"].reshape(nM, nA)[:, 0] if "CD" in cols else None
    cfg = AeroConfig(name=name, S_ref_m2=F.get("S_ref"),
                     mach=np.array(machs), alpha_rad=alpha, CA=grid["CA"], CN=grid["CN"], xcp_m=grid["xcp"], CD=CD,
                     b_ref_m=F.get("b_ref"), c_ref_m=F.get("c_ref"), Clp=F.get("Clp"), Cmq=F.get("Cmq"),
                     Cnr=F.get("Cnr"), interp=F.get("interp"), out_of_table=F.get("out_of_table"))
    return cfg, F.get("z_ref"), str(path)


def _x_ref(F: Fields) -> float:
    x = F.get("x_ref")
    if x is None:
        raise InputError(F.f("x_ref"), "missing", "the moment reference point (body x) of Cm", problem="is")
    return x


def _l_ref(F: Fields) -> float:
    lr = F.get("l_ref")
    return F.get("c_ref") if lr is None else lr


def _aero_daveml(F: Fields, base: Path) -> tuple[AeroConfig, float, str]:
    """An aerodynamic configuration from a DAVE-ML model: tabulated on the Mach and alpha breakpoints of its own
    gridded functions (exact for a multilinear model on those grids), converted to CA, CN, xcp."""
    from .daveml import DaveModel
    D = Fields(F.get("daveml"), F.f("daveml"), S.AERO_DAVEML)
    path = base / D.get("file")
    model = DaveModel.from_file(path)
    vm, va = D.get("mach"), D.get("alpha")
    for k in (vm, va):
        if k not in model.units:
            raise InputError(D.f("mach" if k == vm else "alpha"), k, f"a varID of {path.name}")
    outs = {k: D.get(k) for k in ("CA", "CN", "CL", "CD", "Cm", "xcp") if D.get(k)}
    for k, vid in outs.items():
        if vid not in model.units:
            raise InputError(D.f(k), vid, f"a varID of {path.name}")
    # breakpoints: the union of the Mach and alpha breakpoints of the gridded functions that use them
    mb, ab = set(), set()
    for vid, kind, payload in model.order:
        if kind == "table":
            ind, tab = payload
            for v, bid in zip(ind, tab.bp_ids):
                (mb if v == vm else ab if v == va else set()).update(model.breakpoints[bid].tolist())
    if len(mb) < 2 or len(ab) < 2:
        raise InputError(f"{path.name}", f"{len(mb)} Mach / {len(ab)} alpha breakpoints",
                         "gridded functions of Mach and alpha with at least 2 breakpoints each")
    mach = np.array(sorted(mb))
    af = DEG if D.get("alpha_unit") == "deg" else 1.0
    alpha = np.array(sorted(ab)) * af
    if alpha[0] != 0.0:
        raise InputError(f"{path.name}: alpha breakpoints", float(alpha[0] / af), "starting at 0")
    tabs = {k: np.empty((mach.size, alpha.size)) for k in outs}
    for i, Mv in enumerate(mach):
        for j, Av in enumerate(alpha):
            env = model.evaluate({vm: float(Mv), va: float(Av / af)})
            for k, vid in outs.items():
                tabs[k][i, j] = env[vid]
    if "xcp" in tabs:
        tabs["xcp"] = tabs["xcp"] * {"m": 1.0, "ft": FT, "in": FT / 12.0}[D.get("xcp_unit")]
    wind = "CL" in tabs
    ca, cn, xcp = body_axis_tables(alpha, CA=tabs.get("CA"), CN=tabs.get("CN"), CL=tabs.get("CL"),
                                   CD=tabs.get("CD"), Cm=tabs.get("Cm"), xcp_m=tabs.get("xcp"),
                                   x_ref_m=_x_ref(F) if "Cm" in tabs else 0.0, l_ref_m=_l_ref(F), name=str(path.name))
    cfg = AeroConfig(name=F.get("name"), S_ref_m2=F.get("S_ref"), mach=mach, alpha_rad=alpha, CA=ca, CN=cn,
                     xcp_m=xcp, CD=None, b_ref_m=F.get("b_ref"), c_ref_m=F.get("c_ref"), Clp=F.get("Clp"),
                     Cmq=F.get("Cmq"), Cnr=F.get("Cnr"), interp=F.get("interp"), out_of_table=F.get("out_of_table"))
    return cfg, F.get("z_ref"), str(path)


def _mass_table(F: Fields, base: Path, load: float, drain_kg_s: float):
    """(propellant breakpoints, mass-property rows) of an element from its mass-property table (CSV): rows
    against the propellant remaining, or against the burn time (propellant = load - mass flow x time)."""
    rel = F.get("mass_table")
    cols = read_csv_table(base / rel, S.MASS_TABLE_COLUMNS, field=rel, optional=S.MASS_TABLE_OPTIONAL)
    if ("propellant" in cols) == ("time" in cols):
        raise InputError(f"{rel}: columns", "propellant and time" if "propellant" in cols else "neither",
                         "one of 'propellant [mass]' or 'time [time]'")
    if "time" in cols:
        if drain_kg_s <= 0:
            raise InputError(f"{rel}: column time", "given", "a propellant column for an element no engine drains")
        prop = load - drain_kg_s * cols["time"]
        if np.any(prop < -1e-9 * max(load, 1.0)):
            raise InputError(f"{rel}: time", float(cols["time"].max()),
                             f"<= the burn time {load / drain_kg_s:g} s (propellant_load / mass flow)")
        prop = np.maximum(prop, 0.0)
    else:
        prop = cols["propellant"]
    order = np.argsort(prop)
    prop = prop[order]
    if np.any(np.diff(prop) <= 0):
        raise InputError(f"{rel}: propellant", prop.tolist()[:8], "distinct values (one row per propellant mass)")
    if prop[0] != 0.0 or (load > 0 and prop[-1] < load * (1 - 1e-12)):
        raise InputError(f"{rel}: propellant range", [float(prop[0]), float(prop[-1])],
                         f"from 0 (empty) to at least the propellant_load {load:g} kg")
    n = prop.size
    z = np.zeros(n)
    J = np.zeros((n, 3, 3))
    J[:, 0, 0], J[:, 1, 1], J[:, 2, 2] = cols["Ixx"][order], cols["Iyy"][order], cols["Izz"][order]
    for (a, b), k in (((0, 1), "Ixy"), ((0, 2), "Ixz"), ((1, 2), "Iyz")):
        v = cols.get(k, z)[order] if k in cols else z
        J[:, a, b] = J[:, b, a] = v       # tensor entries (J_xy = -integral(x y dm)), as MASS_COLUMNS
    c = np.stack([cols["cg_x"][order], cols["cg_y"][order], cols["cg_z"][order]], axis=1)
    m = cols["mass"][order]
    return prop, point_mass_props(m, c, J)


def _engine_group(F: Fields, element_index: dict[str, int]):
    """-> (EngineGroup, element name, engine components)."""
    name = F.get("name")
    el = F.get("element")
    if el not in element_index:
        from flightsim.schema import closest
        near = closest(el, element_index)
        raise InputError(F.f("element"), el, f"one of the element names {list(element_index)}",
                         f"did you mean '{near}'?" if near else "")
    n = F.get("n_engines")
    tv = F.get("thrust_vac")
    mdot = F.get("mass_flow")
    isp = tv / (mdot * G0)
    if not 30.0 <= isp <= 1.0e4:
        raise InputError(F.f("mass_flow"), F.raw("mass_flow"),
                         f"a mass flow giving a vacuum Isp = thrust_vac / (mass_flow g0) in [30, 10000] s "
                         f"(this gives {isp:.4g} s: a unit or a decimal point is wrong)")
    d_exit = F.get("exit_diameter")
    pos = np.asarray(F.get("thrust_point"), float)
    cant_p = F.get("cant_pitch")
    cant_y = F.get("cant_yaw")
    lim = F.get("gimbal_limit")
    need = max(abs(cant_p), abs(cant_y))
    if lim < need:
        raise InputError(F.f("gimbal_limit"), F.raw("gimbal_limit"),
                         f">= the installed cant ({need / DEG:g} deg): the nozzle must be able to point along the "
                         "body axis (e.g. after a booster has left)")
    ring_r = F.get("ring_radius")
    n_ring = F.get("n_on_ring")
    n_ring = (n if ring_r > 0 else 0) if n_ring is None else n_ring
    if n_ring > n:
        raise InputError(F.f("n_on_ring"), n_ring, f"<= n_engines = {n}")
    phase = F.get("ring_phase")
    # engine k's mount (gimbal point): the first n - n_ring on the group's axis, the others on the ring at angle
    # phase + 2 pi j / n_ring from +z towards +y
    mounts = np.empty((n, 3))
    for k in range(n):
        if k < n - n_ring or n_ring == 0:
            dy = dz = 0.0
        else:
            ang = phase + 2 * math.pi * (k - (n - n_ring)) / n_ring
            dy, dz = ring_r * math.sin(ang), ring_r * math.cos(ang)
        mounts[k] = (pos[0], pos[1] + dy, pos[2] + dz)
    per_engine = F.get("gimbals") == "per_engine"
    if per_engine and n > 1 and np.max(np.abs(mounts.mean(axis=0) - pos)) > 1e-9 * max(1.0, float(np.max(np.abs(pos)))):
        raise InputError(F.f("gimbals"), "per_engine",
                         "a ring of engines centred on the thrust point (n_on_ring = n_engines, or one engine fewer "
                         "with the centre engine, and n_on_ring >= 2)")
    g = EngineGroup(name=name, element=element_index[el], n_engines=n, thrust_vac_N=tv, mdot_kg_s=mdot,
                    exit_area_m2=math.pi * d_exit**2 / 4.0, position_m=pos, cant_pitch_rad=cant_p,
                    cant_yaw_rad=cant_y, gimbal_limit_rad=lim,
                    actuator_tau_s=F.get("actuator_tau"), actuator_rate_rad_s=F.get("actuator_rate"),
                    mounts_m=mounts if per_engine else None)
    comps = []
    m_eng = F.get("engine_mass")
    if m_eng > 0:
        L = F.get("engine_length")
        for k in range(n):
            comps.append(Component(f"{name} engine {k + 1}", "solid_cylinder", m_eng, pos[0] - L, L, d_exit / 2,
                                   mounts[k, 1], mounts[k, 2]))
    else:
        for k in ("engine_length",) if per_engine else ("engine_length", "ring_radius", "n_on_ring", "ring_phase"):
            if F.has(k):
                raise InputError(F.f(k), F.raw(k), "only with engine_mass > 0 (the engines' own mass properties) "
                                 "or gimbals = 'per_engine' (the ring of mounts)")
    return g, el, comps


def _unique(path: str, tables: list, what: str) -> dict[str, int]:
    index = {}
    for k, t in enumerate(tables):
        nm = t.get("name")
        if nm in index:
            raise InputError(f"{path}[{k}].name", nm, f"a unique {what} name")
        index[nm] = k
    return index


def load_vehicle(path_or_name) -> VehicleModel:
    """Read a vehicle file (TOML + CSV tables, every number with its unit) into a validated VehicleModel (SI).

    ``path_or_name``: a vehicle name under ``vehicles/`` (``"als"``, ``"simple"``), a directory holding
    ``vehicle.toml``, or the TOML file itself. The returned model's ``metadata['design']`` is a
    :class:`VehicleDesign` (components, tanks and loads behind the tables).
    Raises InputError naming the field (file: dotted path) for anything missing, unknown or out of range.
    """
    path = _resolve(path_or_name, "vehicle.toml")
    label = _label(path)
    doc = Fields(_read_toml(path), label, S.VEHICLE)
    vname = doc.get("name")

    # aerodynamic configurations (first one is in use at lift-off)
    aero_tabs = [Fields(t, f"{label}: aero[{k}]", S.AERO) for k, t in enumerate(doc.get("aero"))]
    _unique(f"{label}: aero", [a.t for a in aero_tabs], "aerodynamic configuration")
    aero, zrefs, afiles = [], [], []
    for A in aero_tabs:
        cfg, zr, af = _aero(A, path.parent)
        aero.append(cfg)
        zrefs.append(zr)
        afiles.append(af)
    aero_index = {c.name: k for k, c in enumerate(aero)}

    el_tabs = [Fields(t, f"{label}: element[{t.get('name', k)}]", S.ELEMENT) for k, t in enumerate(doc.get("element"))]
    if not el_tabs:
        raise InputError(f"{label}: element", "missing", "at least one [[element]] table", problem="is")
    element_index = _unique(f"{label}: element", [e.t for e in el_tabs], "element")

    eg_tabs = [Fields(t, f"{label}: engine_group[{k}]", S.ENGINE_GROUP)
               for k, t in enumerate(doc.get("engine_group"))]
    if not eg_tabs:
        raise InputError(f"{label}: engine_group", "missing", "at least one [[engine_group]] table", problem="is")
    _unique(f"{label}: engine_group", [e.t for e in eg_tabs], "engine group")
    groups, extra = [], {nm: [] for nm in element_index}
    drained = set()
    for E in eg_tabs:
        g, el, comps = _engine_group(E, element_index)
        groups.append(g)
        extra[el].extend(comps)
        drained.add(el)

    elements, designs = [], []
    for F in el_tabs:
        nm = F.get("name")
        if F.get("mass_table"):
            for k in ("tank", "component", "mixture_ratio"):
                if F.has(k):
                    raise InputError(F.f(k), "given", "no tanks, components or mixture ratio with a mass_table")
            load = F.get("propellant_load")
            drain = sum(g.n_engines * g.mdot_kg_s for g in groups if g.element == element_index[nm])
            if load > 0 and nm not in drained:
                raise InputError(F.f("propellant_load"), F.raw("propellant_load"),
                                 "0 for an element no [[engine_group]] drains")
            pk, props = _mass_table(F, path.parent, load, drain)
            jett = F.get("jettison_on_depletion")
            after = F.get("aero_after_jettison")
            if after and after not in aero_index:
                raise InputError(F.f("aero_after_jettison"), after, f"one of {list(aero_index)} or ''")
            elements.append(MassElement(nm, pk, props, load, jett, aero_index[after] if after else -1))
            designs.append(ElementDesign(nm, (), (), load, 0.0))
            continue
        comps = [_component(Fields(c, f"{F.path}.component[{c.get('name', j)}]", S.COMPONENT))
                 for j, c in enumerate(F.get("component"))]
        comps += extra[nm]
        if not comps:
            raise InputError(f"{F.path}.component", "missing", "at least one dry-mass component", problem="is")
        load = F.get("propellant_load")
        tank_tabs = [Fields(tt, f"{F.path}.tank[{tt.get('name', j)}]", S.TANK) for j, tt in enumerate(F.get("tank"))]
        tanks = []
        mr = 0.0
        if load > 0:
            if not tank_tabs:
                raise InputError(f"{F.path}.tank", "missing", "[[element.tank]] tables for a propellant load > 0",
                                 problem="is")
            if nm not in drained:
                raise InputError(f"{F.path}.propellant_load", F.raw("propellant_load"),
                                 "0 for an element no [[engine_group]] drains (its propellant could never burn); "
                                 f"engine groups drain {sorted(drained)}")
            roles = [T.get("role") for T in tank_tabs]
            if sorted(roles) not in (["fuel", "oxidizer"], ["mono"]):
                raise InputError(f"{F.path}.tank.role", roles, "one 'oxidizer' and one 'fuel' tank, or one 'mono'")
            if len(tank_tabs) > 1:
                mr = F.get("mixture_ratio")
                if mr is None:
                    raise InputError(F.f("mixture_ratio"), "missing", "a required field with an oxidizer and a fuel "
                                     "tank ([number, \"-\"], oxidizer/fuel by mass)", problem="is")
            elif F.has("mixture_ratio"):
                raise InputError(F.f("mixture_ratio"), F.raw("mixture_ratio"),
                                 "no mixture_ratio with a single 'mono' tank")
            for T, role in zip(tank_tabs, roles):
                share = {"oxidizer": mr / (1 + mr), "fuel": 1 / (1 + mr), "mono": 1.0}[role]
                tk = Tank(T.get("name"), share, T.get("density"), T.get("radius"), T.get("x_bottom"),
                          T.get("length"), T.get("y_axis"), T.get("z_axis"))
                h = float(tk.height_m(load * share))
                if h > tk.length_m * (1 + 1e-9):
                    cap = tk.density_kg_m3 * math.pi * tk.radius_m**2 * tk.length_m
                    raise InputError(f"{T.path}.length", T.raw("length"),
                                     f">= the liquid height {h:.3f} m of {load * share:.1f} kg (tank too small: it "
                                     f"holds {cap:.1f} kg; propellant_load must fit the tanks)")
                tanks.append(tk)
        else:
            if tank_tabs:
                raise InputError(f"{F.path}.propellant_load", F.raw("propellant_load", "missing"),
                                 "> 0 for an element with [[element.tank]] tables (tanks hold the propellant)")
            if nm in drained:
                raise InputError(f"{F.path}.propellant_load", F.raw("propellant_load", "missing"),
                                 "> 0 for an element an [[engine_group]] drains")
        jett = F.get("jettison_on_depletion")
        if jett and load <= 0:
            raise InputError(F.f("jettison_on_depletion"), True, "false for an element without propellant "
                             "(it would leave at lift-off)")
        after = F.get("aero_after_jettison")
        if after and after not in aero_index:
            from flightsim.schema import closest
            near = closest(after, aero_index)
            raise InputError(F.f("aero_after_jettison"), after, f"one of {list(aero_index)} or ''",
                             f"did you mean '{near}'?" if near else "")
        if after and not jett:
            raise InputError(F.f("aero_after_jettison"), after, "'' unless jettison_on_depletion = true")
        pk, props = element_table(comps, tanks, load, n=F.get("table_points"))
        elements.append(MassElement(nm, pk, props, load, jett, aero_index[after] if after else -1))
        designs.append(ElementDesign(nm, tuple(comps), tuple(tanks), load, mr))

    ref = {}
    R = Fields(doc.get("reference"), f"{label}: reference", S.REFERENCE)
    for key, val in R.t.items():
        if isinstance(val, (list, str)):   # any quantity, converted with its own unit's dimension
            unit = val[1] if isinstance(val, list) and len(val) == 2 else str(val).split()[-1]
            if not isinstance(unit, str) or unit not in UNITS:
                raise InputError(R.f(key) + ".unit", unit, f"one of {sorted(UNITS)}")
            ref[key] = R.q(key, UNITS[unit][0])
        else:
            raise InputError(R.f(key), val, '[number, "unit"] (a published value with its unit)')
    design = VehicleDesign(str(path), doc.get("description"), tuple(designs), tuple(zrefs), tuple(afiles), ref)
    meta = {"design": design}
    seq_rows = doc.get("sequence")
    if seq_rows:
        meta["sequence"] = _sequence([Fields(t, f"{label}: sequence[{t.get('name', k)}]", S.SEQUENCE)
                                      for k, t in enumerate(seq_rows)])
    veh = VehicleModel(vname, tuple(elements), tuple(groups), tuple(aero), metadata=meta)
    if "sequence" in meta:
        meta["sequence"].compile(veh)          # names resolved now: an unknown group or event is refused here
    return veh


def with_payload_offload(vehicle: VehicleModel, offload_kg: float, element: str = "payload",
                         success_probability: float | None = None) -> VehicleModel:
    """The vehicle with the dry mass of ``element`` lighter by ``offload_kg`` [kg]: the same body made lighter, every
    dry component's mass times k = 1 - offload / dry mass (its centre of mass unchanged; its inertia, linear in the
    mass for the point, shell and solid-cylinder shapes of ``vehicles.massprops``, times k). The element's
    propellant rows are kept: row(p) - (1 - k) row(0), the dry row being the table's row at zero propellant.
    ``metadata['performance_reserve']`` records it (payload_element, payload_offload_kg, payload_kg flown,
    payload_file_kg, success_probability). Refused (InputError naming the field): an element the vehicle does not
    have, an offload < 0 or >= the element's dry mass, a vehicle already offloaded."""
    import dataclasses
    from flightsim.errors import check_range
    if "performance_reserve" in vehicle.metadata:
        raise InputError("performance_reserve.payload_offload", float(offload_kg),
                         "a vehicle without an offload already applied (this one flies "
                         f"{vehicle.metadata['performance_reserve']['payload_offload_kg']:.1f} kg less payload)")
    names = [e.name for e in vehicle.elements]
    if element not in names:
        raise InputError("performance_reserve.payload_element", element, "an element of the vehicle: " + ", ".join(names))
    k = names.index(element)
    el = vehicle.elements[k]
    props = np.asarray(el.props, float).reshape(-1, 10)
    m_dry = float(props[0, 0])
    off = check_range("performance_reserve.payload_offload [kg]", float(offload_kg), 0.0, m_dry, hi_open=True)
    frac = off / m_dry
    elements = list(vehicle.elements)
    elements[k] = dataclasses.replace(el, props=props - frac * props[0][None, :])
    meta = dict(vehicle.metadata)
    des = meta.get("design")
    if isinstance(des, VehicleDesign):
        eds = list(des.elements)
        for j, ed in enumerate(eds):
            if ed.name == element:
                eds[j] = dataclasses.replace(ed, components=tuple(
                    dataclasses.replace(c, mass_kg=c.mass_kg * (1.0 - frac)) for c in ed.components))
        meta["design"] = dataclasses.replace(des, elements=tuple(eds))
    meta["performance_reserve"] = {"payload_element": element, "payload_offload_kg": off,
                                   "payload_kg": m_dry - off, "payload_file_kg": m_dry,
                                   "success_probability": success_probability}
    return dataclasses.replace(vehicle, elements=tuple(elements), metadata=meta)


def load_vehicle_for_mission(vehicle, mission="als", payload_offload_kg: float | None = None) -> VehicleModel:
    """The vehicle a mission flies: ``load_vehicle(vehicle)`` with the mission's flight performance reserve taken
    off its payload (``[performance_reserve]``: ``payload_offload`` from ``payload_element``, issue 17.1), by
    :func:`with_payload_offload`. The one loader of the nominal ascent (``runs.wiring.ascent.build``), the design
    (``runs.commands.design.build_model``), the re-plan and the Monte Carlo.

    vehicle: a name or path (``load_vehicle``) or a loaded VehicleModel without an offload; mission: a name, path or
    :class:`Mission`; payload_offload_kg: None = the mission's, 0 = none (the vehicle file's payload), else [kg].
    The returned model's ``metadata['performance_reserve']`` states the payload flown and the offload (also with
    no offload, so that every summary can report them)."""
    mis = mission if isinstance(mission, Mission) else load_mission(mission)
    veh = vehicle if isinstance(vehicle, VehicleModel) else load_vehicle(vehicle)
    off = mis.payload_offload_kg if payload_offload_kg is None else float(payload_offload_kg)
    return with_payload_offload(veh, off, mis.payload_element, mis.reserve_success_probability)


@dataclass(frozen=True)
class StructureLimits:
    """The vehicle file's ``[structure]`` Q-alpha limits [Pa rad] (None: the file states none).

    qalpha_design_limit_Pa_rad: the limit load of the primary structure (the ceiling of an in-flight re-plan, the
    Monte Carlo's design-limit margin); qalpha_capability_Pa_rad: the load above which the structure fails (the Monte
    Carlo's structural-failure class). The one reader of the section (``runs.wiring.replan.structure_limit_Pa_rad``
    and ``runs.wiring.mc_ascent.OutcomeCriteria`` both read through it)."""

    qalpha_design_limit_Pa_rad: float | None
    qalpha_capability_Pa_rad: float | None


def load_structure(path_or_name="als") -> StructureLimits:
    """The ``[structure]`` section of a vehicle file (a name or path, as :func:`load_vehicle`), SI. Each limit is
    > 0; the capability, when both are stated, is not below the design limit."""
    f = _resolve(path_or_name, "vehicle.toml")
    F = Fields(_read_toml(f).get("structure", {}), f"{_label(f)}: structure")
    design = F.q("qalpha_design_limit", "q_alpha", default=None, lo=0.0, lo_open=True)
    cap = F.q("qalpha_capability", "q_alpha", default=None, lo=0.0, lo_open=True)
    design = None if design is None else float(design)
    cap = None if cap is None else float(cap)
    if design is not None and cap is not None and cap < design:
        raise InputError(F.f("qalpha_capability"), F.t["qalpha_capability"],
                         f">= qalpha_design_limit ({F.t['qalpha_design_limit']}): the structure fails above its "
                         f"capability, which includes the factor of safety over the limit load")
    return StructureLimits(design, cap)


def performance_reserve_summary(vehicle: VehicleModel) -> dict:
    """The summary JSONs' ``performance_reserve`` block for a vehicle from :func:`load_vehicle_for_mission`:
    payload_element, payload_kg (flown), payload_file_kg, payload_offload_kg, success_probability (None: no
    offload stated); for a vehicle loaded without a mission, payload_offload_kg 0 and the rest None."""
    r = vehicle.metadata.get("performance_reserve")
    if r is None:
        return {"payload_element": None, "payload_kg": None, "payload_file_kg": None, "payload_offload_kg": 0.0,
                "success_probability": None}
    return dict(r)


_WHEN_DIM = {"altitude": ("altitude_m", "length"), "qbar": ("qbar_Pa", "pressure"),
             "speed": ("speed_m_s", "speed"), "inertial_speed": ("inertial_speed_m_s", "speed"), "mach": ("mach", "1")}


def _sequence(tabs):
    """The vehicle's [[sequence]] tables -> flightsim.sequence.Sequence (SI)."""
    from flightsim.sequence import Sequence, SequenceEvent
    from .units import parse_quantity
    evs = []
    for T in tabs:
        when = None
        if T.get("when") is not None:
            W = Fields(T.get("when"), T.f("when"), S.SEQUENCE_WHEN)
            q, dim = _WHEN_DIM[W.get("quantity")]
            ab, be = W.get("above"), W.get("below")
            if (ab is None) == (be is None):
                raise InputError(W.f("above"), "both" if ab is not None else "neither", "one of above / below")
            side = "above" if ab is not None else "below"
            when = (q, side, parse_quantity(W.f(side), ab if ab is not None else be, dim))
        evs.append(SequenceEvent(T.get("name"), T.get("action"), T.get("target") or None, at_s=T.get("at"),
                                 after=T.get("after") or None, delay_s=T.get("delay"), when=when))
    return Sequence(tuple(evs))


# ----------------------------------------------------------------------------------------------------------------
# mission
# ----------------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Mission:
    """A reference mission in SI (rad, m, s, Pa). Derived insertion values use the Earth constants stated."""

    name: str
    vehicle: str
    lat_rad: float
    lon_rad: float
    alt_m: float
    azimuth_rad: float              # Earth-relative launch azimuth (heading of the pitch plane), from north
    tower_height_m: float
    perigee_alt_m: float
    apogee_alt_m: float
    flight_path_angle_rad: float
    earth_radius_m: float
    mu_m3_s2: float
    omega_rad_s: float
    q_alpha_limit_Pa_rad: float
    kick_theta_f_rad: float
    kick_duration_s: float
    alpha1_rad: float
    alpha2_rad: float
    peg_start_s: float
    peg_update_s: float
    gnc_dt_s: float
    design_wind: str
    design_wind_scale: float
    flight_wind: str
    flight_wind_scale: float
    file: str = ""
    attitude_reference: str = "thrust"     # phases 1-2: 'thrust' resultant or 'body' axis commanded (THESIS: body)
    kick_solve: bool = False               # kick duration solved so that the pitch-over ends at alpha_1
    peg_after_separation_s: float | None = None
    design_q_end_max_Pa: float | None = None
    design_q_end_thrust_scale: float | None = None   # the Q_end bound holds with the thrust times this
    inclination_target_rad: float | None = None   # [insertion] inclination; None: derived from the azimuth
    # [performance_reserve] (issue 17.1): payload given up for the flight performance reserve [kg], the element that
    # carries it, the probability of no propellant depletion it is sized for (None: no reserve stated)
    payload_offload_kg: float = 0.0
    payload_element: str = "payload"
    reserve_success_probability: float | None = None

    def peg_start_time(self, t_separation_s: float) -> float:
        """PEG engagement time [s]: peg_start, or no earlier than peg_after_separation after booster separation
        when the file says so."""
        if self.peg_after_separation_s is None or not math.isfinite(t_separation_s):
            return self.peg_start_s
        return max(self.peg_start_s, t_separation_s + self.peg_after_separation_s)

    @property
    def perigee_radius_m(self) -> float:
        return self.earth_radius_m + self.perigee_alt_m

    @property
    def apogee_radius_m(self) -> float:
        return self.earth_radius_m + self.apogee_alt_m

    @property
    def insertion_speed_m_s(self) -> float:
        """Inertial speed at perigee (vis-viva)."""
        rp, ra = self.perigee_radius_m, self.apogee_radius_m
        return math.sqrt(self.mu_m3_s2 * (2.0 / rp - 2.0 / (rp + ra)))

    def inertial_azimuth_rad(self, v_inertial_m_s: float | None = None) -> float:
        """Inertial azimuth of the insertion velocity when the Earth-relative velocity points along the launch
        azimuth: v_I = v_R + (Omega R cos lat) east, with |v_I| the insertion speed (launch-site latitude)."""
        v = self.insertion_speed_m_s if v_inertial_m_s is None else v_inertial_m_s
        u = self.omega_rad_s * self.earth_radius_m * math.cos(self.lat_rad)
        b = self.azimuth_rad
        vr = -u * math.sin(b) + math.sqrt(v * v - (u * math.cos(b)) ** 2)
        return math.atan2(vr * math.sin(b) + u, vr * math.cos(b))

    @property
    def inclination_rad(self) -> float:
        """Target orbit inclination: the file's ``[insertion] inclination`` when it states one, else the one the
        launch azimuth gives at insertion speed, from the inertial azimuth at the launch latitude:
        cos i = cos(lat) sin(az_I) (``azimuth_inclination_rad``)."""
        if self.inclination_target_rad is not None:
            return self.inclination_target_rad
        return self.azimuth_inclination_rad

    @property
    def azimuth_inclination_rad(self) -> float:
        """Inclination of an insertion at the launch site's latitude with the Earth-relative velocity along the
        launch azimuth: cos i = cos(lat) sin(az_I)."""
        return math.acos(max(-1.0, min(1.0, math.cos(self.lat_rad) * math.sin(self.inertial_azimuth_rad()))))


def load_mission(path_or_name="als") -> Mission:
    """Read a mission file (``vehicles/<name>/mission.toml`` or a path) into a validated :class:`Mission`."""
    path = _resolve(path_or_name, "mission.toml")
    label = _label(path)
    D = Fields(_read_toml(path), label, S.MISSION)
    L = Fields(D.get("launch"), f"{label}: launch", S.LAUNCH)
    I = Fields(D.get("insertion"), f"{label}: insertion", S.INSERTION)
    E = Fields(D.get("earth"), f"{label}: earth", S.EARTH)
    G = Fields(D.get("guidance"), f"{label}: guidance", S.GUIDANCE)
    W = Fields(D.get("winds"), f"{label}: winds", S.WINDS)
    R = Fields(D.get("performance_reserve"), f"{label}: performance_reserve", S.PERFORMANCE_RESERVE)
    hp = I.get("perigee_altitude")
    ha = I.get("apogee_altitude")
    if ha < hp:
        raise InputError(I.f("apogee_altitude"), I.raw("apogee_altitude"), ">= perigee_altitude")
    if E.has("mu") and E.has("mu_m3_s2"):
        raise InputError(E.f("mu"), E.raw("mu"), "either mu (with a unit) or mu_m3_s2, not both")
    mu = E.get("mu") if E.has("mu") else (E.get("mu_m3_s2") if E.has("mu_m3_s2") else WGS84_MU)
    if E.has("mu") or E.has("mu_m3_s2"):   # GM of a body of this radius: surface gravity 0.1 .. 100 m/s^2
        g_surf = mu / E.get("radius") ** 2
        if not 0.1 <= g_surf <= 100.0:
            key = "mu" if E.has("mu") else "mu_m3_s2"
            raise InputError(E.f(key), E.raw(key), f"a gravitational parameter giving a surface gravity "
                             f"mu / radius^2 in [0.1, 100] m/s^2 (this gives {g_surf:.4g} m/s^2)")
    omega = E.get("rotation_rate")
    G_ = {k: G.get(k) for k in S.GUIDANCE.keys}
    if G_["peg_update"] < G_["gnc_dt"]:
        raise InputError(G.f("peg_update"), G.raw("peg_update"), f">= gnc_dt = {G_['gnc_dt']:g} s")
    if G_["peg_start"] <= G_["kick_duration"]:
        raise InputError(G.f("peg_start"), G.raw("peg_start"), f"> kick_duration = {G_['kick_duration']:g} s")
    for k in ("design_profile", "flight_profile"):
        nm = W.get(k)
        if nm:
            _resolve_wind(nm, path.parent, W.f(k))
    inc = I.get("inclination")
    if inc is not None:
        lat = abs(L.get("latitude"))
        if not lat <= inc <= math.pi - lat:
            raise InputError(I.f("inclination"), I.raw("inclination"),
                             f"[{math.degrees(lat):.4f}, {180 - math.degrees(lat):.4f}] deg: no orbit plane of "
                             f"this inclination passes over the launch latitude")
    vn = D.get("vehicle")
    if not (path.parent / vn).exists():
        try:
            _resolve(vn, "vehicle.toml")
        except InputError as e:
            raise InputError(D.f("vehicle"), vn, e.accepted + " (or a path beside the mission file)", e.hint,
                             problem="is not found") from None
    return Mission(
        name=D.get("name"), vehicle=D.get("vehicle"),
        lat_rad=L.get("latitude"), lon_rad=L.get("longitude"), alt_m=L.get("altitude"),
        azimuth_rad=L.get("azimuth"), tower_height_m=L.get("tower_height"),
        perigee_alt_m=hp, apogee_alt_m=ha,
        flight_path_angle_rad=I.get("flight_path_angle"),
        inclination_target_rad=I.get("inclination"),
        earth_radius_m=E.get("radius"),
        mu_m3_s2=float(mu), omega_rad_s=WGS84_OMEGA if omega is None else omega,
        q_alpha_limit_Pa_rad=G_["q_alpha_limit"],
        kick_theta_f_rad=G_["kick_theta_f"],
        kick_duration_s=G_["kick_duration"],
        alpha1_rad=G_["alpha_1"],
        alpha2_rad=G_["alpha_2"],
        peg_start_s=G_["peg_start"],
        peg_update_s=G_["peg_update"],
        gnc_dt_s=G_["gnc_dt"],
        attitude_reference=G_["attitude_reference"], kick_solve=bool(G_["kick_solve"]),
        peg_after_separation_s=G_["peg_after_separation"],
        design_q_end_max_Pa=G_["design_q_end_max"],
        design_q_end_thrust_scale=G_["design_q_end_thrust_scale"],
        design_wind=W.get("design_profile"), design_wind_scale=W.get("design_scale"),
        flight_wind=W.get("flight_profile"), flight_wind_scale=W.get("flight_scale"),
        payload_offload_kg=float(R.get("payload_offload")), payload_element=R.get("payload_element"),
        reserve_success_probability=R.get("success_probability"),
        file=str(path))


# ----------------------------------------------------------------------------------------------------------------
# winds
# ----------------------------------------------------------------------------------------------------------------

def _resolve_wind(path_or_name, base: Path | None = None, field_: str = "wind profile") -> Path:
    """A wind profile CSV path, a name under vehicles/winds/ (or a CSV beside ``base``)."""
    if not isinstance(path_or_name, (str, Path)) or not str(path_or_name):
        raise InputError(field_, path_or_name, "a wind profile name or CSV path")
    p = Path(path_or_name)
    if p.suffix == ".csv" and p.exists():
        return p
    if base is not None and p.suffix == ".csv" and (base / p).exists():
        return base / p
    q = ROOT / "winds" / f"{path_or_name}.csv"
    if q.exists():
        return q
    avail = sorted(x.stem for x in (ROOT / "winds").glob("*.csv"))
    from flightsim.schema import closest
    near = closest(str(path_or_name), avail)
    raise InputError(field_, str(path_or_name), f"a CSV path or one of {avail}",
                     f"did you mean '{near}'?" if near else "")


def load_wind_profile(path_or_name, scale: float = 1.0, from_azimuth_deg: float | None = None):
    """Read a horizontal wind profile CSV -> (alt_m, north_m_s, east_m_s), numpy arrays (SI).

    The file gives ``altitude``, ``speed`` and ``direction_from`` (meteorological: the direction the wind blows
    *from*, clockwise from north) with units in the header. ``from_azimuth_deg`` overrides the direction (e.g. the
    launch azimuth, to fly the profile as a pure headwind); ``scale`` multiplies the speed (e.g. 0.6 for the
    thesis' design wind). Velocities are Earth-relative, towards where the air moves:
    north = -speed cos(from), east = -speed sin(from). Altitudes strictly increase from 0.
    """
    p = _resolve_wind(path_or_name)
    from flightsim.errors import check_increasing, check_range
    cols = read_csv_table(p, S.WIND_COLUMNS, field=p.name, optional=S.WIND_OPTIONAL)
    alt = check_increasing(f"{p.name}: altitude", cols["altitude"])
    if alt[0] != 0.0:
        raise InputError(f"{p.name}: altitude[0]", float(alt[0]), "0 (the profile starts at the ground)")
    check_range("scale", scale, 0.0, 10.0)
    if from_azimuth_deg is not None:
        check_range("from_azimuth_deg", from_azimuth_deg, -360.0, 360.0)
    d = cols["direction_from"] if from_azimuth_deg is None else np.full(alt.size, from_azimuth_deg * DEG)
    spd = scale * cols["speed"]
    return alt, -spd * np.cos(d), -spd * np.sin(d)
