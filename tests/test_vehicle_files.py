"""Vehicle, mission and wind files: units, validation (each bad file refused naming the field), the simple vehicle."""

from __future__ import annotations

import dataclasses
import math
import re
import shutil

import numpy as np
import pytest

from flightsim.constants import DEG, FT, G0, NMI, PSF_DEG, WGS84_MU
from flightsim.errors import InputError
from vehicles import load_mission, load_vehicle, load_wind_profile
from vehicles.loader import ROOT
from vehicles.model import group_thrust_N
from vehicles.units import parse_quantity


# ------------------------------------------------------------------------------------------------ units
def test_quantities_convert_once_with_named_constants():
    assert parse_quantity("f", [12345.0, "lb"], "mass") == 12345.0 * 0.45359237
    assert parse_quantity("f", "12345 lb", "mass") == 12345.0 * 0.45359237
    assert parse_quantity("f", "1.5e3 slug", "mass") == pytest.approx(1500 * 14.593902937206364, rel=1e-15)
    assert parse_quantity("f", [612.0, "klbf"], "force") == pytest.approx(612000 * 4.4482216152605, rel=1e-15)
    assert parse_quantity("f", [2750, "psf-deg"], "q_alpha") == pytest.approx(2750 * PSF_DEG, rel=1e-15)
    assert parse_quantity("f", [80, "nmi"], "length") == 80 * 1852.0
    v = parse_quantity("f", [[0.0, 1.0, -32.0], "ft"], "length")
    assert np.allclose(v, [0.0, FT, -32 * FT])


@pytest.mark.parametrize("raw,dim,frag", [
    ([1.0, "furlong"], "length", "f.unit"),       # unknown unit
    ([1.0, "ft"], "mass", "f.unit"),              # wrong dimension
    (12.0, "mass", "f.unit"),                     # number without unit
    ("twelve lb", "mass", "f"),
    ([float("nan"), "lb"], "mass", "f"),
])
def test_bad_quantities(raw, dim, frag):
    with pytest.raises(InputError) as e:
        parse_quantity("f", raw, dim)
    assert e.value.field.startswith(frag)


# ------------------------------------------------------------------------------------------------ bad files
def _copy_als(tmp_path):
    d = tmp_path / "als"
    shutil.copytree(ROOT / "als", d, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
    return d


def _edit(path, old, new, count=1):
    s = path.read_text()
    assert old in s, old
    path.write_text(s.replace(old, new, count))


CASES = {
    # name: (file, old, new, regex the InputError field must match)
    "missing field": ("vehicle.toml", 'mass_flow = [1427.0, "lb/s"]           # THESIS, per engine\n', "",
                      r"engine_group\[0\]\.mass_flow"),
    "negative mass": ("vehicle.toml", 'mass = [38000.0, "lb"]', 'mass = [-38000.0, "lb"]',
                      r"element\[core\]\.component\[aft skirt and thrust structure\]\.mass"),
    "negative propellant": ("vehicle.toml", 'propellant_load = [1380000.0, "lb"]',
                            'propellant_load = [-1380000.0, "lb"]', r"element\[booster\]\.propellant_load"),
    "wrong unit (mass in ft)": ("vehicle.toml", 'mass = [50000.0, "lb"]', 'mass = [50000.0, "ft"]',
                                r"component\[LH2 tank wall and insulation\]\.mass\.unit"),
    "unknown unit": ("vehicle.toml", 'thrust_vac = [612000.0, "lbf"]', 'thrust_vac = [612000.0, "lbs"]',
                     r"engine_group\[0\]\.thrust_vac\.unit"),
    "number without unit": ("vehicle.toml", 'exit_diameter = [88.0, "in"]           # THESIS',
                            "exit_diameter = 88.0", r"engine_group\[0\]\.exit_diameter\.unit"),
    "gimbal limit below cant": ("vehicle.toml", 'gimbal_limit = [9.0, "deg"]            # THESIS, about the installed cant',
                                'gimbal_limit = [4.0, "deg"]', r"engine_group\[0\]\.gimbal_limit"),
    "tank too small": ("vehicle.toml", 'length = [36.0, "ft"]          # liquid column',
                       'length = [30.0, "ft"]          # liquid column', r"element\[core\]\.tank\[LOX\]\.length"),
    "unknown element": ("vehicle.toml", 'element = "booster"', 'element = "boster"', r"engine_group\[1\]\.element"),
    "bad aero after jettison": ("vehicle.toml", 'aero_after_jettison = "core"', 'aero_after_jettison = "cor"',
                                r"element\[booster\]\.aero_after_jettison"),
    "NaN in table": ("aero_core.csv", "\n1,10,", "\n1,nan,", r"aero_core\.csv: alpha"),
    "NaN coefficient": ("aero_core.csv", "\n2,4,0.3981,", "\n2,4,nan,", r"aero_core\.csv: CA"),
    "unsorted Mach": ("aero_stack.csv", "\n0.8,", "\n0.5,", r"aero_stack\.csv: mach"),   # whole 0.8 block
    "unsorted alpha": ("aero_stack.csv", "\n0,4,", "\n0,1,", r"aero_stack\.csv: alpha"),
    "table unit missing": ("aero_core.csv", "xcp [ft]", "xcp", r"aero_core\.csv: header"),
    "table wrong unit": ("aero_core.csv", "xcp [ft]", "xcp [deg]", r"aero_core\.csv: column xcp\.unit"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_vehicle_file_refused_naming_the_field(tmp_path, case):
    fname, old, new, pattern = CASES[case]
    d = _copy_als(tmp_path)
    _edit(d / fname, old, new, -1 if case == "unsorted Mach" else 1)
    with pytest.raises(InputError) as e:
        load_vehicle(d)
    assert re.search(pattern, e.value.field), (case, e.value.field, str(e.value))
    assert e.value.accepted


def test_copied_file_loads_unchanged(tmp_path):
    """The copy used above is itself valid (so each failure is due to its one edit)."""
    v = load_vehicle(_copy_als(tmp_path) / "vehicle.toml")
    assert v.name == "ALS" and len(v.elements) == 3


def test_unknown_vehicle_name():
    with pytest.raises(InputError) as e:
        load_vehicle("no_such_vehicle")
    assert "als" in e.value.accepted and "simple" in e.value.accepted


# ------------------------------------------------------------------------------------------------ mission
def test_mission_values_and_derived_insertion():
    m = load_mission("als")
    assert m.lat_rad == pytest.approx(34.63 * DEG) and m.lon_rad == pytest.approx(-120.6 * DEG)
    assert m.tower_height_m == pytest.approx(400 * FT)
    assert m.q_alpha_limit_Pa_rad == pytest.approx(2750 * PSF_DEG)
    rp, ra = 6378137.0 + 80 * NMI, 6378137.0 + 150 * NMI
    assert m.perigee_radius_m == pytest.approx(rp)
    v_hand = math.sqrt(WGS84_MU * (2 / rp - 1 / ((rp + ra) / 2)))          # vis-viva at perigee
    assert m.insertion_speed_m_s == pytest.approx(v_hand, rel=1e-12)
    assert 7840 < m.insertion_speed_m_s < 7870
    # due-south Earth-relative launch: inertial velocity = south v_R + east u, |v_I| = v_p
    south = dataclasses.replace(m, azimuth_rad=math.pi, inclination_target_rad=None)
    u = 7.292115e-5 * 6378137.0 * math.cos(m.lat_rad)
    az_i = math.atan2(u, -math.sqrt(v_hand**2 - u**2))
    assert south.inertial_azimuth_rad() == pytest.approx(az_i, rel=1e-12)
    i_south = math.degrees(math.acos(math.cos(m.lat_rad) * math.sin(az_i)))
    assert south.inclination_rad / DEG == pytest.approx(i_south)
    # the file states the target inclination (the due-south value, rounded to 0.001 deg); the launch azimuth is
    # then a heading choice that does not move the orbit (runs.studies.launch_azimuth)
    assert m.inclination_rad / DEG == pytest.approx(i_south, abs=5e-4)
    assert m.inclination_rad == m.inclination_target_rad
    assert 180 < m.azimuth_rad / DEG < 194


def test_mission_inclination_key(tmp_path):
    """[insertion] inclination: used as the target when present, refused (naming the field) when no orbit plane
    of that inclination passes over the launch latitude, and derived from the azimuth when absent."""
    src = (ROOT / "als" / "mission.toml").read_text()
    p = tmp_path / "mission.toml"
    p.write_text(src.replace('inclination = [87.702, "deg"]', 'inclination = [97.5, "deg"]'))
    assert load_mission(p).inclination_rad == pytest.approx(97.5 * DEG, rel=1e-15)
    p.write_text(src.replace('inclination = [87.702, "deg"]', 'inclination = [20.0, "deg"]'))
    with pytest.raises(InputError, match="insertion.inclination") as e:
        load_mission(p)
    assert "34.63" in str(e.value)
    p.write_text(src.replace('inclination = [87.702, "deg"]', ''))
    m = load_mission(p)
    assert m.inclination_target_rad is None
    assert m.inclination_rad == m.azimuth_inclination_rad


def test_bad_mission_refused(tmp_path):
    src = (ROOT / "als" / "mission.toml").read_text()
    p = tmp_path / "mission.toml"
    p.write_text(src.replace('apogee_altitude = [150.0, "nmi"]', 'apogee_altitude = [50.0, "nmi"]'))
    with pytest.raises(InputError, match="insertion.apogee_altitude"):
        load_mission(p)
    p.write_text(src.replace('q_alpha_limit = [2750.0, "psf-deg"]', 'q_alpha_limit = [2750.0, "psf"]'))
    with pytest.raises(InputError, match="guidance.q_alpha_limit.unit"):
        load_mission(p)
    p.write_text(src.replace('latitude = [34.63, "deg"]', 'latitude = [134.63, "deg"]'))
    with pytest.raises(InputError, match="launch.latitude"):
        load_mission(p)


# ------------------------------------------------------------------------------------------------ winds
@pytest.mark.parametrize("name", ["van69", "van70", "van69_linear", "van70_linear"])
def test_wind_profiles_shape(name):
    alt, north, east = load_wind_profile(name)
    spd = np.hypot(north, east)
    assert alt[0] == 0 and spd[0] == 0                                    # zero at the ground
    i = int(np.argmax(spd))
    assert 60 <= spd[i] <= 72 and 10.5e3 <= alt[i] <= 13e3                # jet-stream peak
    assert np.all(spd[alt >= 66000 * FT - 1e-6] == 0)                     # THESIS: zero above 66,000 ft
    assert np.all(north >= 0) and np.allclose(east, 0, atol=1e-9)         # headwind for a due-south launch
    from flightsim.wind import WindProfile
    w = WindProfile(alt, north, east)
    assert w.alt_m.size == alt.size


def test_van70_differs_from_van69():
    a9, n9, _ = load_wind_profile("van69")
    a0, n0, _ = load_wind_profile("van70")
    h = np.linspace(0, 20e3, 401)
    assert np.max(n0) > np.max(n9)
    assert np.max(np.abs(np.interp(h, a0, n0) - np.interp(h, a9, n9))) > 10.0


def test_wind_scale_and_azimuth():
    a, n, e = load_wind_profile("van69")
    a6, n6, e6 = load_wind_profile("van69", scale=0.6)
    assert np.allclose(n6, 0.6 * n)
    _, nw, ew = load_wind_profile("van69", from_azimuth_deg=270.0)        # from the west: blows east
    assert np.allclose(ew, n, atol=1e-9) and np.allclose(nw, 0, atol=1e-9)
    assert n[list(a).index(40000 * FT)] == pytest.approx(213 * FT)        # ft/s converted once


def test_bad_wind_file(tmp_path):
    p = tmp_path / "w.csv"
    p.write_text("altitude [ft],speed [ft/s],direction_from [deg]\n0,0,180\n5000,30,180\n4000,20,180\n")
    with pytest.raises(InputError, match="altitude"):
        load_wind_profile(p)
    p.write_text("altitude [ft],speed [ft/s],direction_from [deg]\n0,0,180\n5000,-30,180\n")
    with pytest.raises(InputError, match="speed"):
        load_wind_profile(p)
    p.write_text("altitude [ft],speed [kg],direction_from [deg]\n0,0,180\n5000,30,180\n")
    with pytest.raises(InputError, match="speed.unit"):
        load_wind_profile(p)


# ------------------------------------------------------------------------------------------------ simple
def test_simple_vehicle_by_hand():
    v = load_vehicle("simple")
    assert len(v.elements) == 2 and len(v.engine_groups) == 1 and len(v.aero_configs) == 1
    m_full, c, J = v.mass_properties([120000.0, 0.0])
    assert m_full == pytest.approx(131000.0, rel=1e-12)
    assert np.allclose(c[1:], 0) and abs(J[0, 2]) < 1e-6                   # symmetric: no offsets, no products
    g = v.engine_groups[0]
    assert group_thrust_N(g, 101325.0) == pytest.approx(2.0e6 - 101325.0 * math.pi * 0.75**2, rel=1e-12)
    assert g.isp_vac_s == pytest.approx(2.0e6 / (650 * G0))
    # hand: empty mass 11,000 kg, cg = sum m x / sum m of the listed bodies (engine 1,500 kg centred at -1.25 m)
    bodies = [(800, 1.0), (1500, 5.5), (400, 9.75), (2200, 16.0), (600, 22.75), (600, 27.0), (1400, 12.0),
              (1500, -1.25), (2000, 25.0)]
    m0, c0, _ = v.mass_properties([0.0, 0.0])
    assert m0 == pytest.approx(11000.0)
    assert c0[0] == pytest.approx(sum(a * b for a, b in bodies) / 11000.0, rel=1e-12)
    # Ixx (roll) by hand: shells m r^2, solid cylinders m r^2 / 2
    ixx = (800 + 1500 + 400 + 2200 + 600 + 600 + 1400) * 1.5**2 + 1500 * 0.75**2 / 2 + 2000 * 1.2**2 / 2
    assert J[0, 0] - 0 == pytest.approx(ixx + 0.5 * 120000 * 1.5**2, rel=1e-12)   # + liquids m r^2 / 2
    assert v.mass_properties([0.0, 0.0])[2][0, 0] == pytest.approx(ixx, rel=1e-12)


def test_nothing_in_the_core_names_the_als():
    """No identifier or string constant of the simulator core (docstrings and comments aside) names the A.L.S."""
    import ast
    import pathlib
    bad = re.compile(r"^(als|ALS|booster|core engines|booster engines)$|vehicles[./]als", re.I)
    for p in pathlib.Path(ROOT.parent / "flightsim").rglob("*.py"):
        tree = ast.parse(p.read_text())
        docs = {id(n.body[0].value) for n in ast.walk(tree)
                if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)) and n.body
                and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
        for n in ast.walk(tree):
            if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docs:
                assert not bad.search(n.value.strip()), (p, n.value)
            if isinstance(n, ast.Name):
                assert not bad.search(n.id), (p, n.id)


def test_structure_limits_one_reader(tmp_path):
    """``[structure]`` is read once (vehicles.loader.load_structure) for the re-plan's ceiling and the Monte Carlo's
    outcome: the A.L.S.'s 2,750 / 3,850 psf-deg converted once; a file without the section gives None; a capability
    below the limit load, or a non-positive limit, is refused naming the field."""
    from runs.wiring.mc_ascent import OutcomeCriteria
    from runs.wiring.replan import structure_limit_Pa_rad
    from vehicles.loader import load_structure
    st = load_structure("als")
    assert st.qalpha_design_limit_Pa_rad == pytest.approx(2750.0 * PSF_DEG, rel=1e-12)
    assert st.qalpha_capability_Pa_rad == pytest.approx(3850.0 * PSF_DEG, rel=1e-12)
    assert structure_limit_Pa_rad("als") == st.qalpha_design_limit_Pa_rad
    c = OutcomeCriteria.load(str(ROOT / "als" / "vehicle.toml"), str(ROOT / "als" / "mission.toml"))
    assert (c.qalpha_design_Pa_rad, c.qalpha_capability_Pa_rad) == (st.qalpha_design_limit_Pa_rad,
                                                                   st.qalpha_capability_Pa_rad)
    src = (ROOT / "als" / "vehicle.toml").read_text()
    sec = src[src.index("[structure]"):]
    sec = sec[:sec.index("\n[", 1) if "\n[" in sec[1:] else len(sec)]
    for text, frag in ((src.replace(sec, ""), None),
                       (src.replace('qalpha_capability = [3850.0, "psf-deg"]', 'qalpha_capability = [2000.0, "psf-deg"]'),
                        "qalpha_capability"),
                       (src.replace('qalpha_design_limit = [2750.0, "psf-deg"]', 'qalpha_design_limit = [0.0, "psf-deg"]'),
                        "qalpha_design_limit")):
        d = tmp_path / f"v{len(list(tmp_path.iterdir()))}"
        shutil.copytree(ROOT / "als", d)
        (d / "vehicle.toml").write_text(text)
        if frag is None:
            assert load_structure(d) == type(st)(None, None)
            with pytest.raises(InputError, match="structure.qalpha_capability.*missing"):
                OutcomeCriteria.load(str(d / "vehicle.toml"), str(ROOT / "als" / "mission.toml"))
        else:
            with pytest.raises(InputError, match=frag):
                load_structure(d)
