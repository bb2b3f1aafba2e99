"""Plots of a Monte Carlo study, made from its saved directory (``flightsim.study.load_study``).

    from runs import mc_plots
    mc_plots.plot_all("out/mc", qalpha_limit=2750 * PSF_DEG, wind_param="wind.profile.scale",
                      metric="m_orbit_kg")

Each helper returns the PNG path it wrote. Axes are labelled with SI units unless an English display unit is
asked for with ``*_display=(name, factor)`` (value shown = SI value / factor), e.g. ``("psf-deg", PSF_DEG)``.
Histories are read from the study's per-batch .npz files: names are those the flight function returned (by
default ``t_s``, ``qalpha_Pa_rad``, ``alt_m``, ``speed_m_s``).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flightsim.study import load_study  # noqa: E402


def _label(name: str, units: dict, display=None) -> str:
    if display is not None:
        return f"{name} [{display[0]}]"
    for suffix, u in (("_kg", "kg"), ("_m_s", "m/s"), ("_Pa_rad", "Pa rad"), ("_Pa", "Pa"), ("_rad", "rad"),
                      ("_deg", "deg"), ("_km", "km"), ("_m", "m"), ("_s", "s"), ("_N", "N")):
        if name.endswith(suffix):
            return f"{name} [{u}]"
    u = units.get(name)
    return f"{name} [{u}]" if u else name


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    # leave room for a figure title above the panels (tight_layout ignores suptitle)
    fig.tight_layout(rect=(0, 0, 1, 0.975) if fig._suptitle is not None else (0, 0, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def histograms(study, metrics=None, out=None, bins=40) -> Path:
    """One histogram per metric over the successful runs, with mean, +-3 sigma and the 1/99 % points."""
    res = load_study(study) if not hasattr(study, "records") else study
    t = res.table
    ok = t[t.status == "ok"]
    names = metrics or sorted(res.stats.get("metrics", {}))
    n = max(1, len(names))
    ncol = min(3, n)
    nrow = -(-n // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax, name in zip(axes.flat, names):
        v = ok[name].to_numpy(float)
        v = v[np.isfinite(v)]
        ax.hist(v, bins=bins, color="tab:blue", alpha=0.8)
        s = res.stats["metrics"].get(name, {})
        if s.get("n"):
            for x, ls, lab in ((s["mean"], "-", "mean"), (s["mean_minus_3sigma"], "--", "mean -/+ 3 sigma"),
                               (s["mean_plus_3sigma"], "--", None), (s["p1"], ":", "p1 / p99"), (s["p99"], ":", None)):
                ax.axvline(x, color="k", ls=ls, lw=1, label=lab)
        ax.set_xlabel(_label(name, res.meta.get("units", {})))
        ax.set_ylabel("runs")
        ax.legend(fontsize=7)
    fig.suptitle(f"{res.stats['completed']} successful of {res.stats['runs']} runs "
                 f"({res.stats['failed']} failed)")
    return _save(fig, Path(out or res.out_dir / "mc_histograms.png"))


def qalpha_envelope(study, limit=None, out=None, t_name="t_s", q_name="qalpha_Pa_rad", display=None,
                    n_grid=400, show_runs=60) -> Path:
    """Q-alpha against time across runs: a sample of runs, the envelope (max), the 99 % and 50 % points."""
    res = load_study(study) if not hasattr(study, "records") else study
    f = 1.0 if display is None else display[1]
    hs = [(r, h) for r, h in res.histories() if t_name in h and q_name in h]
    if not hs:
        raise ValueError(f"no run returned histories '{t_name}' and '{q_name}'")
    t_end = max(float(h[t_name][-1]) for _, h in hs)
    tg = np.linspace(0.0, t_end, n_grid)
    Q = np.vstack([np.interp(tg, h[t_name], h[q_name], left=np.nan, right=np.nan) for _, h in hs]) / f
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for row in Q[:show_runs]:
        ax.plot(tg, row, color="0.7", lw=0.5)
    with np.errstate(all="ignore"):
        ax.plot(tg, np.nanmax(Q, axis=0), color="tab:red", lw=1.5, label="envelope (max over runs)")
        ax.plot(tg, np.nanpercentile(Q, 99, axis=0), color="tab:orange", lw=1.2, label="99 % of runs")
        ax.plot(tg, np.nanpercentile(Q, 50, axis=0), color="tab:blue", lw=1.2, label="median")
    if limit is not None:
        ax.axhline(limit / f, color="k", ls="--", lw=1.2, label="limit")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(_label(q_name, {}, display))
    ax.set_title(f"Q-alpha across {len(hs)} runs")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, Path(out or res.out_dir / "mc_qalpha_envelope.png"))


def altitude_velocity(study, out=None, alt_name="alt_m", v_name="speed_m_s", max_runs=300) -> Path:
    """Altitude against velocity, one line per run (spaghetti)."""
    res = load_study(study) if not hasattr(study, "records") else study
    fig, ax = plt.subplots(figsize=(7, 5))
    n = 0
    for _, h in res.histories():
        if alt_name in h and v_name in h:
            ax.plot(h[v_name], h[alt_name] / 1000.0, lw=0.5, alpha=0.5)
            n += 1
            if n >= max_runs:
                break
    ax.set_xlabel(_label(v_name, {}))
    ax.set_ylabel(f"{alt_name} [km]")
    ax.set_title(f"altitude-velocity, {n} runs")
    ax.grid(alpha=0.3)
    return _save(fig, Path(out or res.out_dir / "mc_alt_velocity.png"))


def metric_vs_draw(study, metric: str, draw: str, out=None) -> Path:
    """Scatter of a metric against one drawn dispersion (e.g. on-orbit mass against the wind scale); failed runs
    are marked at the bottom of the axis."""
    res = load_study(study) if not hasattr(study, "records") else study
    t = res.table
    if draw not in t.columns or metric not in t.columns:
        raise ValueError(f"'{draw}' or '{metric}' is not a column of the study table")
    ok = t[t.status == "ok"]
    bad = t[t.status != "ok"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.scatter(ok[draw], ok[metric], s=8, alpha=0.7, label="successful")
    if len(bad):
        y0 = np.nanmin(ok[metric]) if len(ok) else 0.0
        ax.scatter(bad[draw], np.full(len(bad), y0), marker="x", color="tab:red", label=f"failed ({len(bad)})")
    units = res.meta.get("units", {})
    ax.set_xlabel(_label(draw, units))
    ax.set_ylabel(_label(metric, units))
    if len(ok) > 2:
        r = np.corrcoef(ok[draw].astype(float), ok[metric].astype(float))[0, 1]
        ax.set_title(f"{metric} against {draw} (correlation {r:+.2f})")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    safe = draw.replace(".", "_").replace("[", "_").replace("]", "")
    return _save(fig, Path(out or res.out_dir / f"mc_{metric}_vs_{safe}.png"))


def plot_all(study, metric: str, wind_param: str = "wind.profile.scale", qalpha_limit=None,
             qalpha_display=None) -> list[Path]:
    """The four standard plots of the issue, in the study directory."""
    res = load_study(study) if not hasattr(study, "records") else study
    out = [histograms(res), metric_vs_draw(res, metric, wind_param)]
    try:
        out.append(qalpha_envelope(res, qalpha_limit, display=qalpha_display))
        out.append(altitude_velocity(res))
    except ValueError:
        pass  # no histories returned
    return out
