"""Vehicles, missions and wind profiles as data files, and the small models built on them.

    from vehicles import load_vehicle, load_mission, load_wind_profile
    v = load_vehicle("als")                       # flightsim.vehicle.VehicleModel (SI, validated, frozen)
    m = load_mission("als")                       # vehicles.loader.Mission (SI)
    f = load_vehicle_for_mission("als", m)        # the vehicle the mission flies: payload net of its reserve
    alt, north, east = load_wind_profile("van69", scale=0.6)   # -> flightsim.wind.WindProfile(alt, north, east)

Files: ``vehicles/<name>/vehicle.toml`` (+ CSV tables), ``vehicles/<name>/mission.toml``,
``vehicles/winds/<name>.csv``; every number states its unit. See ``vehicles/README.md``.
"""

from .loader import (Mission, VehicleDesign, load_mission, load_vehicle, load_vehicle_for_mission,
                     load_wind_profile)

__all__ = ["load_vehicle", "load_mission", "load_vehicle_for_mission", "load_wind_profile", "Mission",
           "VehicleDesign"]
