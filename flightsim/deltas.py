"""Per-run departures of the flown vehicle from its model: the dispersions the truth flies and the flight software
does not know.

    from flightsim.deltas import VehicleDeltas
    d = VehicleDeltas(thrust_scale={"booster engines": 1.01 + 0.005 * rng.standard_normal(N)},
                      misalignment_rad={"core engines": rng.normal(0, 1e-3, (N, 2))},
                      dry_mass_kg={"core": rng.normal(0, 300.0, N)},
                      dry_cg_m={"core": np.c_[rng.normal(0, 0.05, N), np.zeros(N), rng.normal(0, 0.03, N)]},
                      xcp_m=rng.normal(0, 0.2, N))
    sim.run(ic, t_final, deltas=d)

Every field is keyed by the vehicle's own names (engine groups for the engine fields, mass elements for the mass
fields) and holds one value per trajectory (or one for all). They enter the kernel through its per-run parameter
row (``flightsim.kernel``, module docstring), built here once per run by :func:`run_parameters`:

* ``thrust_scale``, ``mdot_scale`` [1]: multiply the group's vacuum thrust and mass flow (on top of the global
  ``multipliers`` of ``Simulation.run``);
* ``misalignment_rad`` (pitch, yaw) [rad]: added to the group's installed cant angles (the thrust line the engine
  really has with zero gimbal deflection);
* ``dry_mass_kg`` [kg]: a point mass added at the element's (shifted) dry centre of mass, present while the
  element is attached; ``dry_cg_m`` (x, y, z) [m, body axes]: the element's dry structure moved rigidly by this
  offset. Both are exact additive mass-property rows (parallel-axis theorem about the datum, as
  ``flightsim.vehicle.MASS_COLUMNS``), so they are constant in time and jettisoned with the element;
* ``xcp_m`` [m]: shift of the centre of pressure along body x (positive towards the nose, i.e. less static
  margin), all aerodynamic configurations.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from . import kernel as K
from .errors import InputError
from .vehicle import VehicleModel, point_mass_props


@dataclass(frozen=True)
class VehicleDeltas:
    """Per-run vehicle departures (module docstring). Values: scalars, or arrays with one entry (row) per run."""

    thrust_scale: Mapping[str, object] = field(default_factory=dict)
    mdot_scale: Mapping[str, object] = field(default_factory=dict)
    misalignment_rad: Mapping[str, object] = field(default_factory=dict)
    dry_mass_kg: Mapping[str, object] = field(default_factory=dict)
    dry_cg_m: Mapping[str, object] = field(default_factory=dict)
    xcp_m: object = 0.0


def _per_run(field_name: str, value, n: int, width: int | None) -> np.ndarray:
    """value broadcast to (n,) or (n, width), checked finite; errors name the field."""
    a = np.asarray(value, float)
    shape = (n,) if width is None else (n, width)
    try:
        a = np.broadcast_to(a, shape)
    except ValueError:
        raise InputError(f"{field_name}.shape", a.shape, f"broadcastable to {shape} (one per run)") from None
    if not np.all(np.isfinite(a)):
        raise InputError(field_name, "non-finite value", "finite numbers")
    return a


def _names(field_name: str, mapping, known: list[str]):
    if not isinstance(mapping, Mapping):
        raise InputError(field_name, type(mapping).__name__, "a mapping {name: values}")
    for key in mapping:
        if key not in known:
            raise InputError(f"{field_name}[{key!r}]", key, f"one of {known}")


def run_parameters(vehicle: VehicleModel, n: int, multipliers: dict | None = None,
                   deltas: VehicleDeltas | None = None) -> np.ndarray:
    """The kernel's per-run parameter rows (n, ``kernel.pm_width``): nominal vehicle unless told otherwise.

    multipliers: ``thrust``, ``mdot``, ``CA``, ``CN``: one factor (> 0) per run or one for all.
    deltas: a :class:`VehicleDeltas`.
    """
    G, E = len(vehicle.engine_groups), len(vehicle.elements)
    pm = np.zeros((n, K.pm_width(E, G)))
    pm[:, 0:4] = 1.0
    if multipliers:
        unknown = set(multipliers) - {"thrust", "mdot", "CA", "CN"}
        if unknown:
            raise InputError("multipliers", sorted(unknown), "keys among thrust, mdot, CA, CN")
        for key, col in (("thrust", 0), ("mdot", 1), ("CA", 2), ("CN", 3)):
            if key in multipliers:
                val = _per_run(f"multipliers.{key}", multipliers[key], n, None)
                if np.any(val <= 0):
                    raise InputError(f"multipliers.{key}", float(val.min()), "> 0")
                pm[:, col] = val
    d = deltas if deltas is not None else VehicleDeltas()
    if not isinstance(d, VehicleDeltas):
        raise InputError("run.deltas", type(d).__name__, "a flightsim.deltas.VehicleDeltas")
    groups = [g.name for g in vehicle.engine_groups]
    elems = [e.name for e in vehicle.elements]
    for fname in ("thrust_scale", "mdot_scale", "misalignment_rad"):
        _names(f"deltas.{fname}", getattr(d, fname), groups)
    for fname in ("dry_mass_kg", "dry_cg_m"):
        _names(f"deltas.{fname}", getattr(d, fname), elems)
    pm[:, K.PM_XCP] = _per_run("deltas.xcp_m", d.xcp_m, n, None)
    for g, grp in enumerate(vehicle.engine_groups):
        gb = K.PM_GROUP + K.PM_GROUP_W * g
        for fname, col in (("thrust_scale", 0), ("mdot_scale", 1)):
            val = _per_run(f"deltas.{fname}[{grp.name!r}]", getattr(d, fname).get(grp.name, 1.0), n, None)
            if np.any(val <= 0):
                raise InputError(f"deltas.{fname}[{grp.name!r}]", float(val.min()), "> 0")
            pm[:, gb + col] = val
        mis = _per_run(f"deltas.misalignment_rad[{grp.name!r}]", d.misalignment_rad.get(grp.name, 0.0), n, 2)
        if np.any(np.abs(mis) > 0.1):
            raise InputError(f"deltas.misalignment_rad[{grp.name!r}]", float(np.abs(mis).max()),
                             "[-0.1, 0.1] rad (an engine misalignment, not a cant)")
        ep = grp.cant_pitch_rad + mis[:, 0]
        ey = grp.cant_yaw_rad + mis[:, 1]
        pm[:, gb + 2], pm[:, gb + 3] = np.cos(ep), np.sin(ep)
        pm[:, gb + 4], pm[:, gb + 5] = np.cos(ey), np.sin(ey)
    for e, el in enumerate(vehicle.elements):
        eb = K.PM_GROUP + K.PM_GROUP_W * G + K.PM_ELEM_W * e
        dm = _per_run(f"deltas.dry_mass_kg[{el.name!r}]", d.dry_mass_kg.get(el.name, 0.0), n, None)
        dc = _per_run(f"deltas.dry_cg_m[{el.name!r}]", d.dry_cg_m.get(el.name, 0.0), n, 3)
        if not (np.any(dm) or np.any(dc)):
            continue
        dry = np.asarray(el.props, float).reshape(-1, 10)[0]      # the element's row at zero propellant
        m_d = float(dry[0])
        if np.any(m_d + dm <= 0.0):
            raise InputError(f"deltas.dry_mass_kg[{el.name!r}]", float(dm.min()),
                             f"> -{m_d:g} kg (the element's dry mass)")
        c_d = np.broadcast_to(dry[1:4] / m_d, (n, 3))
        c_new = c_d + dc
        # dry structure moved rigidly by dc: first moments and the parallel-axis terms change, its own inertia
        # about its centre of mass does not; plus the added point mass at the new dry centre of mass
        zero = np.zeros((3, 3))
        row = point_mass_props(m_d, c_new, zero) - point_mass_props(m_d, c_d, zero)
        row += point_mass_props(dm, c_new, zero)
        pm[:, eb:eb + 10] = row
    return pm

