"""runs/bench/montecarlo.py --compare: per-run differences of two kept studies (runs.csv only, no flight)."""

import numpy as np
import pandas as pd

from runs.bench.montecarlo import compare


def _study(path, mass, outcome, fclass):
    path.mkdir()
    pd.DataFrame({"run": [2, 0, 1], "on_orbit_mass_kg": mass, "outcome": outcome,
                  "failure_class": fclass}).to_csv(path / "runs.csv", index=False)
    return path


def test_compare_counts_real_differences_only(tmp_path):
    """Runs matched by number (rows in any order); a metric's largest |B - A|; an outcome or failure class that
    differs is counted, two empty failure classes (NaN in the CSV) are not."""
    a = _study(tmp_path / "a", [100.0, 150.0, 120.0], ["orbit", "orbit", "orbit"], [np.nan, np.nan, np.nan])
    b = _study(tmp_path / "b", [100.0, 150.5, 120.0], ["orbit", "orbit", "structural"], [np.nan, np.nan, "load"])
    r = compare(a, b)
    assert r["runs"] == 3
    assert r["on_orbit_mass_kg"]["max_abs"] == 0.5
    assert r["outcome_differs"] == 1 and r["failure_class_differs"] == 1
    assert compare(a, a)["failure_class_differs"] == 0 and compare(a, a)["outcome_differs"] == 0
