"""The report's figures (matplotlib, Agg backend): thesis 5.2, 5.3, 5.7, 5.8 and traction.

Every function draws one figure, writes it as PNG and SVG into ``out_dir`` and returns the
paths written.  Nothing is shown on screen and no global matplotlib state is changed:
the figures are drawn without ``pyplot``, each file in one draw, with the cyclic garbage
collector paused while a figure is made (:mod:`bondpbc.report._fig_mpl` says why and what
each of these saves; the pixels are those of the usual ``pyplot`` route).

Examples
--------
>>> import tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     paths = fig_lugre_steady_state(d)
...     sorted(p.suffix for p in paths)
['.png', '.svg']
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bondpbc.cases import traction
from bondpbc.report._fig_mpl import (
    PNG_COMPRESS_LEVEL,
    gc_paused,
    new_figure,
    save_png_svg,
    settle,
)
from bondpbc.report.runs import BumpRun, TractionRun

__all__ = [
    "FIG52_PARAMS",
    "PNG_COMPRESS_LEVEL",
    "event_window",
    "fig_bump",
    "fig_invariant_set",
    "fig_lugre_steady_state",
    "fig_traction",
    "invariant_grids",
    "load_matplotlib",
    "lugre_steady_state",
    "report_figures",
]

#: thesis figure 5.2: k0 = 100, theta = 1, mu_c = 0.8, mu_s = 1.5, v_s = 5, alpha = 2
FIG52_PARAMS: Mapping[str, float] = {
    "sigma0": 100.0,
    "theta": 1.0,
    "mu_c": 0.8,
    "mu_s": 1.5,
    "v_s": 5.0,
    "alpha_s": 2.0,
}


def load_matplotlib() -> None:
    """Import matplotlib (a figure, the Agg and SVG canvases) and its font list now.

    ``reproduce`` calls it before forking the figure worker, so that the import (and, on
    a first run, the font cache) is done once, in the parent, and shared by the worker
    and the parent's own traction figure instead of done by each.  ``pyplot`` is not
    imported: the figures are drawn without it (:mod:`bondpbc.report._fig_mpl`).

    Examples
    --------
    >>> load_matplotlib()
    >>> import sys; "matplotlib.backends.backend_svg" in sys.modules
    True
    """
    import matplotlib.backends.backend_agg
    import matplotlib.backends.backend_svg
    import matplotlib.figure  # noqa: F401
    from matplotlib import font_manager

    font_manager.findfont("DejaVu Sans")


def _save(fig: Any, out_dir: str | Path, stem: str) -> tuple[Path, Path]:
    return save_png_svg(fig, out_dir, stem)


def lugre_steady_state(
    v: np.ndarray, p: Mapping[str, float] = FIG52_PARAMS
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state bristle deflection and force per unit normal load of the LuGre model.

    ``z_ss = v h(v) / (sigma0 |v|)`` (from ``z' = 0``), ``F/Fn = sigma0 z_ss = sign(v) h(v)``.

    Examples
    --------
    >>> z, f = lugre_steady_state(np.array([-15.0, 1e-9, 15.0]))
    >>> np.round(f, 4)
    array([-0.8001,  1.5   ,  0.8001])
    """
    v = np.asarray(v, dtype=float)
    h = p["theta"] * (
        p["mu_c"] + (p["mu_s"] - p["mu_c"]) * np.exp(-(np.abs(v / p["v_s"]) ** p["alpha_s"]))
    )
    z = np.sign(v) * h / p["sigma0"]
    return z, p["sigma0"] * z


def fig_lugre_steady_state(out_dir: str | Path) -> tuple[Path, Path]:
    """Figure 5.2: steady-state friction force per unit normal load against relative velocity.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     fig_lugre_steady_state(d)[0].name
    'fig5_2_lugre_steady_state.png'
    """
    with gc_paused():
        v = np.linspace(-15.0, 15.0, 1201)
        v = v[v != 0.0]
        _, f = lugre_steady_state(v)
        fig, ax = new_figure((5.5, 3.6))
        ax.plot(v, f, lw=1.5)
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_xlabel("relative velocity v [m/s]")
        ax.set_ylabel("steady-state F / Fn = sigma0 z_ss [-]")
        ax.set_title(
            "Fig. 5.2: k0 = 100, theta = 1, mu_c = 0.8, mu_s = 1.5, v_s = 5, alpha = 2", fontsize=8
        )
        ax.set_ylim(-1.6, 1.6)
        ax.grid(True, alpha=0.3)
        settle(fig)
        return _save(fig, out_dir, "fig5_2_lugre_steady_state")


def invariant_grids(
    p: Mapping[str, float] | None = None, mu_hat_s: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(P, Z, f, zeta)`` on the thesis's axes of figure 5.3.

    ``f(p_r, z) = z + p_r^2 / (2 m_r^2 mu_hat_s)`` as printed (``mu_hat_s = mu_s``), and
    ``zeta = z + int_0^{p_r} g0(s) ds`` by quadrature, ``p_r`` in [-10, 10], ``z`` in
    [-1e-3, 1e-3], for the ``lugre_reduced`` vehicle (default parameters).

    Examples
    --------
    >>> P, Z, f, zeta = invariant_grids()
    >>> P.shape == zeta.shape == (41, 81)
    True
    """
    p = dict(p or traction.vehicle_params())
    mr = traction.relative_mass(p)
    mu = p["mu_s"] if mu_hat_s is None else mu_hat_s
    pr = np.linspace(-10.0, 10.0, 81)
    z = np.linspace(-1e-3, 1e-3, 41)
    P, Z = np.meshgrid(pr, z)
    G = np.array([traction.primitive(float(x), p) for x in pr])
    return P, Z, Z + P**2 / (2 * mr**2 * mu), Z + G[None, :]


def fig_invariant_set(out_dir: str | Path, mu_hat_s: float | None = None) -> tuple[Path, Path]:
    """Figure 5.3: the thesis's bound ``f`` (5.7) next to the exact invariant ``zeta`` (5.6).

    See :func:`invariant_grids`; each colour bar is labelled with its quantity and unit.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     fig_invariant_set(d)[1].suffix
    '.svg'
    """
    with gc_paused():
        p = traction.vehicle_params()
        mr = traction.relative_mass(p)
        P, Z, f_bound, zeta = invariant_grids(p, mu_hat_s)
        fig, axes = new_figure((9.5, 3.8), 1, 2)
        for ax, data, title, bar in (
            (
                axes[0],
                f_bound,
                "thesis bound (5.7): f = z + p_r^2/(2 m_r^2 mu_hat_s)",
                "f (5.7) [as printed]",
            ),
            (axes[1], zeta, "exact invariant (5.6): zeta = z + int_0^p_r g0", "zeta (5.6) [m]"),
        ):
            cs = ax.contourf(P, Z, data, levels=20, cmap="viridis")
            ax.contour(P, Z, data, levels=[0.0], colors="w", linewidths=1.0)
            cb = fig.colorbar(cs, ax=ax)
            cb.set_label(bar, fontsize=8)
            ax.set_xlabel("p_r [kg m/s]")
            ax.set_ylabel("z [m]")
            ax.set_title(title, fontsize=8)
        fig.suptitle(
            f"Fig. 5.3: invariant sets (m_r = {mr:.3f} kg, Fn = {p['Fn']:.1f} N); white: level 0",
            fontsize=9,
        )
        settle(fig)
        return _save(fig, out_dir, "fig5_3_invariant_set")


def event_window(t: np.ndarray, signals: Sequence[np.ndarray], frac: float = 0.01) -> float:
    """End of the window that shows the event: the last time any signal exceeds ``frac``
    of its peak, plus 20 % (at least 0.5 s, at most ``t[-1]``).

    Examples
    --------
    >>> t = np.linspace(0, 10, 101)
    >>> event_window(t, [np.where(t < 2, 1.0, 0.0)])
    2.28
    """
    last = 0.0
    for y in signals:
        a = np.abs(np.asarray(y))
        if a.size and a.max() > 0:
            idx = np.flatnonzero(a > frac * a.max())
            last = max(last, float(t[idx[-1]]))
    return float(min(t[-1], max(0.5, round(1.2 * last, 2))))


def fig_bump(
    passive: BumpRun, controlled: BumpRun, out_dir: str | Path, number: str
) -> tuple[Path, Path]:
    """Figures 5.7 / 5.8: free and controlled overlaid on shared axes, the event windowed.

    Panels: road input velocity ``v_in`` (its own axis); sprung-mass velocity ``p_s/M``
    free and controlled; actuator velocity ``Vc`` (controlled); tyre force ``kt q_t`` free
    and controlled.  The time axis ends shortly after the response dies out
    (:func:`event_window`).

    Examples
    --------
    >>> import tempfile
    >>> from bondpbc.cases import suspension
    >>> from bondpbc.report.runs import run_bump
    >>> a = run_bump(suspension.passive_loop("appendix"), "appendix", "passive", 10)
    >>> b = run_bump(suspension.thesis_loop("appendix"), "appendix", "thesis", 10)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     fig_bump(a, b, d, "5.8")[0].name
    'fig5_8_appendix.png'
    """
    with gc_paused():
        from bondpbc.cases import suspension

        ps = suspension.PARAMETER_SETS[passive.set_key]
        pv = suspension.plant(passive.set_key).params
        fig, axes = new_figure((8, 8.5), 4, 1, sharex=True)
        r0, r1 = passive.result, controlled.result
        om = math.pi * passive.speed / ps.d
        vin = np.where(r0.t * passive.speed / ps.d <= 1.0, om * ps.h * np.cos(om * r0.t), 0.0)
        vs0, vs1 = r0.state("p_s") / pv["M"], r1.state("p_s") / pv["M"]
        ft0, ft1 = pv["kt"] * r0.state("q_t"), pv["kt"] * r1.state("q_t")
        t_end = event_window(r0.t, [vs0, vs1, ft0, ft1])
        w0 = r0.t <= t_end * (1 + 1e-9) + (r0.t[1] - r0.t[0] if len(r0.t) > 1 else 0.0)
        w1 = r1.t <= t_end * (1 + 1e-9) + (r1.t[1] - r1.t[0] if len(r1.t) > 1 else 0.0)
        t0, t1 = r0.t[w0], r1.t[w1]  # only the window is drawn (smaller, faster files)
        axes[0].plot(t0, vin[w0], color="0.3", label="road input v_in")
        axes[0].set_ylabel("v_in [m/s]")
        axes[1].plot(
            t0, vs0[w0], color="C0", label=f"free (Vc = 0), peak {passive.peak_velocity:.4g}"
        )
        axes[1].plot(
            t1, vs1[w1], color="C1", label=f"controlled (5.10), peak {controlled.peak_velocity:.4g}"
        )
        axes[1].set_ylabel("v_M = p_s/M [m/s]")
        axes[2].plot(t1, r1.input("Vc")[w1], color="C1", label="controlled: V_c")
        axes[2].set_ylabel("actuator V_c [m/s]")
        axes[3].plot(t0, ft0[w0], color="C0", label="free")
        axes[3].plot(t1, ft1[w1], color="C1", label="controlled")
        axes[3].set_ylabel("tyre force kt q_t [N]")
        axes[3].set_xlabel("time [s]")
        for ax in axes:
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, loc="upper right")
            ax.set_xlim(0.0, t_end)
        fig.suptitle(
            f"Fig. {number}: v = {passive.speed:g} m/s, parameter set '{passive.set_key}' "
            f"(h = {ps.h:g} m, d = {ps.d:g} m, Kp = {ps.Kp:g}, alpha = {ps.alpha:g}); "
            f"t in [0, {t_end:g}] s of [0, {r0.t[-1]:g}] s",
            fontsize=9,
        )
        settle(fig)
        return _save(fig, out_dir, f"fig{number.replace('.', '_')}_{passive.set_key}")


def fig_traction(runs: Mapping[str, TractionRun], out_dir: str | Path) -> tuple[Path, Path]:
    """Traction: relative velocity ``v_r``, torque ``tau`` and friction ``k0 z`` per controller
    (one legend for the three panels).

    Examples
    --------
    >>> fig_traction.__name__
    'fig_traction'
    """
    with gc_paused():
        fig, axes = new_figure((7.5, 7.5), 3, 1, sharex=True)
        labels = {
            "energy_shaping": "energy shaping",
            "open_loop": "open-loop torque",
            "pi": "PI",
            "pi_feedforward": "PI + feedforward",
            "thesis_bound": "thesis bound (5.7), v_r* = 1",
        }
        target = runs["energy_shaping"].target if "energy_shaping" in runs else 0.5
        for key, run in runs.items():
            t = run.result.t
            axes[0].plot(t, run.v_r, label=labels.get(key, key))
            axes[1].plot(t, run.torque, label=labels.get(key, key))
            axes[2].plot(t, run.friction, label=labels.get(key, key))
        axes[0].axhline(target, color="k", lw=0.6, ls=":")
        axes[0].axhspan(0.98 * target, 1.02 * target, color="0.85")
        axes[0].set_ylim(-0.1, 3.0 * max(target, 0.1))
        spin = runs.get("open_loop")
        if spin is not None and abs(spin.final) > 3.0 * target:
            axes[0].text(
                0.02,
                0.9,
                f"open loop leaves the plot: v_r(end) = {spin.final:.4g} m/s (wheel spin)",
                transform=axes[0].transAxes,
                fontsize=7,
            )
        others = [float(np.max(np.abs(r.torque))) for k, r in runs.items() if k != "thesis_bound"]
        if others and "thesis_bound" in runs:
            peak = float(np.max(np.abs(runs["thesis_bound"].torque)))
            axes[1].set_ylim(-200.0, 1.15 * max(others))
            if peak > 1.15 * max(others):
                axes[1].text(
                    0.3,
                    0.9,
                    f"thesis bound: initial torque {peak:.4g} N m (off scale)",
                    transform=axes[1].transAxes,
                    fontsize=7,
                )
        axes[0].set_ylabel("relative velocity v_r [m/s]")
        axes[1].set_ylabel("torque tau [N m]")
        axes[2].set_ylabel("friction k0 z [N]")
        axes[2].set_xlabel("time [s]")
        for ax in axes:
            ax.grid(True, alpha=0.3)
        handles, names = axes[0].get_legend_handles_labels()
        fig.legend(handles, names, loc="lower center", ncol=len(names), fontsize=7)
        fig.suptitle(
            f"Traction from rest on the full LuGre wheel, target v_r* = {target:g} m/s", fontsize=9
        )
        settle(fig, rect=(0.0, 0.04, 1.0, 1.0))
        return _save(fig, out_dir, "fig_traction")


def all_paths(paths: Sequence[tuple[Path, Path]]) -> list[str]:
    """Flatten ``(png, svg)`` pairs into a list of strings.

    Examples
    --------
    >>> all_paths([(Path("a.png"), Path("a.svg"))])
    ['a.png', 'a.svg']
    """
    return [str(x) for pair in paths for x in pair]


def report_figures(
    out_dir: str | Path,
    bumps: Mapping[tuple[str, str, int], BumpRun],
    sets: Sequence[str],
    fixed: bool = True,
) -> list[str]:
    """Every figure of the report but the traction one, written into ``out_dir``.

    Figures 5.2 and 5.3 (``fixed``), 5.7 (2 m/s) and 5.8 (10 m/s) for each parameter set
    in ``sets`` (``bumps[set, "passive" | "thesis", speed]``) and the quarter-car bond
    graph (``fixed``), each as PNG and SVG; the paths written, in that order.  The
    ``fixed`` figures need no run: the report draws them in a worker of their own before
    the bumps exist, and each parameter set's in another.  The cyclic garbage collector
    is paused while they are drawn (:func:`~bondpbc.report._fig_mpl.gc_paused`).

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:  # no parameter set: 5.2, 5.3, the graph
    ...     [Path(p).name for p in report_figures(d, {}, ())][-2:]
    ['bondgraph_quarter_car.png', 'bondgraph_quarter_car.svg']
    >>> report_figures("unused", {}, (), fixed=False)
    []
    """
    from bondpbc.bondgraph import load_model
    from bondpbc.drawing import save_drawings

    out = Path(out_dir)
    paths: list[Any] = []
    with gc_paused():
        if fixed:
            paths += [fig_lugre_steady_state(out), fig_invariant_set(out)]
        for s in sets:
            for v, num in ((2, "5.7"), (10, "5.8")):
                paths.append(fig_bump(bumps[s, "passive", v], bumps[s, "thesis", v], out, num))
        if fixed:
            png, svg = save_drawings(
                load_model("quarter_car"),
                out / "bondgraph_quarter_car.png",
                out / "bondgraph_quarter_car.svg",
            )
            paths.append((png, svg))
    return all_paths(paths)
