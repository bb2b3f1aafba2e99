"""Plots of a Monte Carlo study, made from its saved directory (``flightsim.study.load_study``).

    from runs.plots import montecarlo as mc_plots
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
    """Altitude against velocity, one grey line per successful run (spaghetti) and every failed run coloured by
    its failure class."""
    res = load_study(study) if not hasattr(study, "records") else study
    cls_of = {r["run"]: _cls(r) for r in res.records}
    fig, ax = plt.subplots(figsize=(7, 5))
    n = 0
    for _, h in res.histories():
        if alt_name in h and v_name in h:
            ax.plot(h[v_name], h[alt_name] / 1000.0, lw=0.5, alpha=0.4, color="0.6")
            n += 1
            if n >= max_runs:
                break
    seen = set()
    nf = 0
    for run, h in res.histories(status=None):
        c = cls_of.get(run, "")
        if not c or alt_name not in h or v_name not in h:
            continue
        ax.plot(h[v_name], h[alt_name] / 1000.0, lw=0.8, color=CLASS_COLORS.get(c, "k"),
                label=None if c in seen else c)
        seen.add(c)
        nf += 1
    ax.set_xlabel(_label(v_name, {}))
    ax.set_ylabel(f"{alt_name} [km]")
    ax.set_title(f"altitude-velocity: {n} successful runs (grey), {nf} failed by class")
    if seen:
        ax.legend(fontsize=7)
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
        for cls, grp in _by_class(bad):
            y = grp[metric].to_numpy(float) if metric in grp else np.full(len(grp), np.nan)
            y = np.where(np.isfinite(y), y, y0)        # no value (e.g. no mass on orbit): at the bottom
            ax.scatter(grp[draw], y, marker="x", s=14, color=CLASS_COLORS.get(cls, "k"),
                       label=f"{cls or 'failed'} ({len(grp)})")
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


# ---------------------------------------------------------------------------------------------------------------
# failures by class, margins and the one-page report
# ---------------------------------------------------------------------------------------------------------------
CLASS_COLORS = {"ground impact": "tab:brown", "loss of control": "tab:red", "structural load exceeded": "tab:purple",
                "propellant depletion short of target": "tab:orange", "suborbital": "tab:pink",
                "orbit outside tolerance": "tab:olive", "numerical": "k"}


def _cls(record) -> str:
    from flightsim.study.stats import failure_class
    return failure_class(record)


def _by_class(bad):
    col = bad["failure_class"] if "failure_class" in bad else None
    if col is None:
        return [("", bad)]
    return [(c, bad[col == c]) for c in sorted(set(col.fillna("")))]


def margins(study, qalpha_limits: dict, gimbal_limit_deg: float, out=None, bins=40) -> Path:
    """Margin histograms over all runs: propellant margin at cutoff (negative: what a run that ran dry lacked),
    the reserve a success probability needs, peak Q-alpha against the design limit and the structural
    capability, peak gimbal deflection against its limit."""
    res = load_study(study) if not hasattr(study, "records") else study
    t = res.table
    fig, ax = plt.subplots(2, 2, figsize=(11, 7.5))
    _margin_panels(ax.flat, t, qalpha_limits, gimbal_limit_deg, bins)
    fig.suptitle(f"Margins over {len(t)} runs")
    return _save(fig, Path(out or res.out_dir / "mc_margins.png"))


def _margin_panels(axes, t, qalpha_limits, gimbal_limit_deg, bins):
    from flightsim.study.stats import reserve_for_probability
    axes = list(axes)
    pm = t["propellant_margin_kg"].to_numpy(float) / 1e3 if "propellant_margin_kg" in t else np.array([])
    pm = pm[np.isfinite(pm)]
    a = axes[0]
    if pm.size:
        lo, hi = np.percentile(pm, [1, 100])
        a.hist(np.clip(pm, lo, hi), bins=bins, color="tab:blue", alpha=0.8)
        a.axvline(0.0, color="tab:red", lw=1.2, label="ran dry below 0")
        a.legend(fontsize=7)
    a.set_xlabel("propellant margin at cutoff [t] (1st percentile and below at the left edge)")
    a.set_ylabel("runs")
    a = axes[1]
    if pm.size:
        P = np.linspace(0.5, 0.999, 60)
        r = reserve_for_probability(pm * 1e3, tuple(P))
        a.plot(P * 100, [r[f"P{p:g}"]["extra_propellant_kg"] / 1e3 for p in P], label="extra propellant needed")
        a.plot(P * 100, [r[f"P{p:g}"]["reserve_above_median_kg"] / 1e3 for p in P], "--",
               label="reserve above the median flight")
        a.legend(fontsize=7)
    a.set_xlabel("probability of not running dry [%]")
    a.set_ylabel("propellant [t]")
    a.grid(alpha=0.3)
    a = axes[2]
    qa = t["max_qalpha_psf_deg"].to_numpy(float) if "max_qalpha_psf_deg" in t else np.array([])
    qa = qa[np.isfinite(qa)]
    if qa.size:
        hi = max(np.percentile(qa, 99.5), max(qalpha_limits.values()) * 1.1)
        a.hist(np.clip(qa, 0, hi), bins=bins, color="tab:blue", alpha=0.8)
        for (name, v), c in zip(qalpha_limits.items(), ("tab:orange", "tab:red")):
            a.axvline(v, color=c, lw=1.2, label=f"{name} {v:,.0f} ({np.mean(qa > v) * 100:.1f} % above)")
        a.legend(fontsize=7)
    a.set_xlabel("peak Q-alpha [psf-deg] (beyond 99.5 % at the right edge)")
    a.set_ylabel("runs")
    a = axes[3]
    g = t["max_gimbal_deg"].to_numpy(float) if "max_gimbal_deg" in t else np.array([])
    g = g[np.isfinite(g)]
    if g.size:
        a.hist(g, bins=bins, color="tab:blue", alpha=0.8)
        a.axvline(gimbal_limit_deg, color="tab:red", lw=1.2,
                  label=f"limit {gimbal_limit_deg:g} deg ({np.mean(g >= 0.999 * gimbal_limit_deg) * 100:.0f} % reach it)")
        a.legend(fontsize=7)
    a.set_xlabel("peak gimbal deflection [deg]")
    a.set_ylabel("runs")


def report(study, qalpha_limits: dict, gimbal_limit_deg: float, out=None, n_worst=10) -> Path:
    """One page a reviewer reads first: the probability of success with its confidence bounds, the failures by
    class, margin histograms and the worst runs."""
    res = load_study(study) if not hasattr(study, "records") else study
    st = res.stats
    t = res.table
    fig = plt.figure(figsize=(11.7, 16.5))
    gs = fig.add_gridspec(4, 2, height_ratios=[0.9, 1.0, 1.0, 1.25], hspace=0.45, wspace=0.45)
    su = st.get("success") or {}
    n = su.get("runs", st.get("finished", 0))
    k = su.get("count", st.get("completed", 0))
    lo, hi = su.get("interval_95", [float("nan")] * 2)
    fig.suptitle(f"Monte Carlo study: {st['runs']} runs, seed {st['seed']} ({res.meta.get('spec_name', '')})",
                 fontsize=14)
    a = fig.add_subplot(gs[0, 0])
    a.axis("off")
    lines = [f"success: {k} of {n} runs = {100 * k / max(n, 1):.2f} %",
             f"  95 % interval {100 * lo:.2f} - {100 * hi:.2f} %",
             f"  90 % lower bound {100 * su.get('lower_90', float('nan')):.2f} %",
             "  success = orbit inside the mission's tolerance bands",
             "  and Q-alpha below the structural capability", "",
             f"failed: {n - k}"]
    ok = t[t.outcome == "success"] if "outcome" in t else t[t.status == "ok"]
    if len(ok) and "on_orbit_mass_kg" in ok:
        m = ok.on_orbit_mass_kg
        lines.append(f"on-orbit mass (successes): {m.mean() / 1e3:,.1f} +- {m.std() / 1e3:,.1f} t "
                     f"(p1 {m.quantile(0.01) / 1e3:,.1f} t)")
    mg = st.get("margins", {}).get("propellant", {})
    for p in ("0.9", "0.99"):
        if f"P{p}" in mg:
            lines.append(f"extra propellant for {float(p) * 100:g} % not running dry: "
                         f"{mg[f'P{p}']['extra_propellant_kg'] / 1e3:,.1f} t")
    a.text(0.0, 1.0, "\n".join(lines), va="top", family="monospace", fontsize=9.5)
    a = fig.add_subplot(gs[0, 1])
    fc = st.get("failure_classes", {})
    names = [c for c in fc if fc[c]]
    import textwrap
    if names:
        a.barh([textwrap.fill(c, 20) for c in names], [fc.get(c, 0) for c in names],
               color=[CLASS_COLORS.get(c, "k") for c in names])
        for y, c in enumerate(names):
            a.text(fc.get(c, 0), y, f" {fc.get(c, 0)}", va="center", fontsize=8)
        a.set_xlabel("runs")
        a.invert_yaxis()
    else:                                   # no failed run: say so instead of an empty bar chart
        a.axis("off")
        a.text(0.5, 0.5, "no failed run", ha="center", va="center", fontsize=11, transform=a.transAxes)
    a.set_title("failures by class (first cause in time)", fontsize=10)
    axes = [fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[1, 1]), fig.add_subplot(gs[2, 0]), fig.add_subplot(gs[2, 1])]
    _margin_panels(axes, t, qalpha_limits, gimbal_limit_deg, 40)
    a = fig.add_subplot(gs[3, :])
    a.axis("off")
    bad = t[t.status != "ok"].copy()
    if "failure_time_s" in bad:
        bad = bad.sort_values("failure_time_s", na_position="last")
    rows = []
    for _, r in bad.head(n_worst).iterrows():
        rows.append(f"run {int(r.run):>5d}  {str(r.get('reason', ''))[:118]}")
    if "propellant_margin_kg" in ok and len(ok):
        for _, r in ok.nsmallest(max(0, n_worst // 2), "propellant_margin_kg").iterrows():
            rows.append(f"run {int(r.run):>5d}  success with the smallest propellant margin: "
                        f"{r.propellant_margin_kg:,.0f} kg, peak Q-alpha {r.get('max_qalpha_psf_deg', float('nan')):,.0f} "
                        f"psf-deg")
    a.text(0.0, 1.0, "worst runs (earliest failures first; re-fly one with --refly RUN):\n\n" + "\n".join(rows),
           va="top", family="monospace", fontsize=8)
    path = Path(out or res.out_dir / "mc_report.png")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_all(study, metric: str, wind_param: str = "wind.profile.scale", qalpha_limit=None,
             qalpha_display=None, qalpha_limits: dict | None = None, gimbal_limit_deg: float | None = None) -> list[Path]:
    """The standard plots, in the study directory (with ``qalpha_limits`` and ``gimbal_limit_deg`` also the
    margins and the one-page report)."""
    res = load_study(study) if not hasattr(study, "records") else study
    out = [histograms(res)]
    if metric in res.table and wind_param in res.table:       # (no success: no on-orbit mass to plot)
        out.append(metric_vs_draw(res, metric, wind_param))
    if qalpha_limits is not None and gimbal_limit_deg is not None:
        out.append(margins(res, qalpha_limits, gimbal_limit_deg))
        out.append(report(res, qalpha_limits, gimbal_limit_deg))
    try:
        out.append(qalpha_envelope(res, qalpha_limit, display=qalpha_display))
        out.append(altitude_velocity(res))
    except ValueError:
        pass  # no histories returned
    return out


def replan_comparison(cmp_: dict, out) -> Path:
    """mc_replan.png of ``flightsim montecarlo --replan``: success probability (with its 95 % interval) and the
    failures by class, without and with in-flight re-planning, and the propellant margin (fuel pad) and on-orbit
    mass quantiles of both (the same runs and draws)."""
    names = ("without_replan", "with_replan")
    fig, ax = plt.subplots(1, 4, figsize=(15, 4.2))
    for i, nm in enumerate(names):
        su = cmp_[nm]["success"] or {}
        p = su.get("probability", float("nan"))
        lo, hi = su.get("interval_95", (p, p))
        ax[0].bar(i, 100 * p, color=f"C{i}")
        ax[0].errorbar(i, 100 * p, yerr=[[100 * (p - lo)], [100 * (hi - p)]], color="k", capsize=4)
        ax[0].text(i, 100 * p, f"{su.get('count', 0)}/{su.get('runs', 0)}", ha="center", va="bottom", fontsize=8)
    ax[0].set(xticks=[0, 1], xticklabels=["without", "with re-plan"], ylabel="success [%] (95 % interval)",
              ylim=(0, 105))
    classes = sorted({k for nm in names for k, v in (cmp_[nm]["failure_classes"] or {}).items() if v})
    w = 0.38
    for i, nm in enumerate(names):
        fc = cmp_[nm]["failure_classes"] or {}
        ax[1].barh(np.arange(len(classes)) + (i - 0.5) * w, [fc.get(c, 0) for c in classes], height=w,
                   color=f"C{i}", label=nm.replace("_", " "))
    ax[1].set(yticks=np.arange(len(classes)), yticklabels=classes, xlabel="failed runs (first cause)")
    if classes:
        ax[1].legend(fontsize=7)
    else:                                   # no failed run in either study
        ax[1].axis("off")
        ax[1].text(0.5, 0.5, "no failed run\nin either study", ha="center", va="center", fontsize=11,
                   transform=ax[1].transAxes)
    for k, (key, lab) in enumerate((("propellant_margin_kg", "propellant margin, all runs (fuel pad) [t]"),
                                    ("on_orbit_mass_kg", "on-orbit mass of the successes [t]"))):
        a = ax[2 + k]
        for i, nm in enumerate(names):
            st = cmp_[nm][key]
            if st.get("n"):
                a.errorbar(i, st["p50"] / 1e3, yerr=[[(st["p50"] - st["p1"]) / 1e3], [(st["p99"] - st["p50"]) / 1e3]],
                           fmt="o", color=f"C{i}", capsize=4)
                a.plot(i, st["mean"] / 1e3, "x", color="k")
        a.set(xticks=[0, 1], xticklabels=["without", "with re-plan"], xlim=(-0.6, 1.6),
              ylabel=lab)
        a.set_title("median (o), mean (x), p1-p99", fontsize=8)
    ax[2].axhline(0.0, color="k", lw=0.6, ls=":")
    pr = cmp_.get("paired", {})
    fig.suptitle(f"Monte Carlo without / with in-flight re-planning, same {pr.get('runs', '?')} runs: "
                 f"{pr.get('saved_by_replan', 0)} saved, {pr.get('lost_by_replan', 0)} lost by re-planning",
                 fontsize=10)
    return _save(fig, Path(out))
