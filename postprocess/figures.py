"""Figures: the Monte Carlo sweep (the paper's Fig. 2b and inset, Fig. 5a-c), the DEM collapses
(Fig. 3b), campaigns and factor studies (Figs. 4a, 4b), and renders of DEM columns."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dem import io, theory


def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend (figures are written, never shown)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_png(fig, path, dpi: int = 120) -> Path:
    """Write ``fig`` to ``path`` as a PNG and close it.

    The file is written under a temporary name and renamed into place, and without matplotlib's
    version stamp, so the same figure gives the same bytes. The folder is made if need be; the
    figure is closed also when the write fails.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        io.write_with(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png", metadata={"Software": None}))
    finally:
        pyplot().close(fig)
    return path


def plot_excluded_volume(ax, x, v_e, v_e_stderr, xlabel: str = "l/w") -> None:
    """Fig. 2b inset: the excluded volume v_e / D^3 against ``x``, with bars of 2 standard errors."""
    ax.errorbar(x, v_e, yerr=2 * np.asarray(v_e_stderr, float), fmt="o", ms=4, mfc="white",
                label="Monte Carlo (±2 se)")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(r"$v_e$ / $D^3$")


def plot_packing_fraction(ax, x, table, xlabel: str = "l/w") -> None:
    """Fig. 2b: phi_f (from the pile height) and phi of the bulk slab against ``x``, mean and sd
    over the replicas (``table``: a sweep's columns phi_f_mean, phi_f_sd, phi_bulk_mean, phi_bulk_sd)."""
    ax.errorbar(x, table.phi_f_mean, yerr=table.phi_f_sd, fmt="o", ms=4, mfc="white", label=r"$\phi_f$ (pile height)")
    ax.errorbar(x, table.phi_bulk_mean, yerr=table.phi_bulk_sd, fmt="s", ms=3, alpha=0.6, label=r"$\phi$ bulk slab")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(r"$\phi_f$")


def plot_pn(ax, hists: dict, label=lambda v: f"{v:.3g}", ms: float = 1.5, fontsize: float = 5) -> None:
    """Fig. 5a: P(N) of each member (``hists``: {member: {N: count}}, in order), shifted up by 0.2
    each, the first on top, each labelled ``label(member)`` at its right end."""
    keys = list(hists)
    for k, v in enumerate(keys):
        h = hists[v]
        n = np.arange(0, max(h) + 1) if h else np.arange(1)
        c = np.array([h.get(int(i), 0) for i in n], float)
        p = c / c.sum() if c.sum() else c
        off = (len(keys) - 1 - k) * 0.2
        ax.plot(n, p + off, "o-", lw=0.8, ms=ms)
        ax.text(n[-1] + 0.3, off, label(v), fontsize=fontsize, va="bottom")
    ax.set_xlabel("N")


def plot_entanglements(ax, x, table, theory_label: str = "", xlabel: str = "l/w"):
    """Fig. 5b: <N> (mean and sd over the replicas) and, on a second axis that is returned, the
    number density rho against ``x``; the theory lines where ``table`` has N_theory (labelled
    ``theory_label``) and rho_theory."""
    ax.errorbar(x, table.N_mean, yerr=table.N_sd, fmt="o", ms=4, mfc="white", color="C0", label=r"$\langle N\rangle$")
    if "N_theory" in table:
        ax.plot(x, table.N_theory, "-", color="C0", label=theory_label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(r"$\langle N\rangle$", color="C0")
    ax2 = ax.twinx()
    ax2.plot(x, table.rho, "s", ms=3, color="C3", mfc="white", label=r"$\rho$ measured")
    if "rho_theory" in table:
        ax2.plot(x, table.rho_theory, "-", color="C3", label=r"$\rho = C/v_e$")
    ax2.set_ylabel(r"$\rho$ / $D^{-3}$", color="C3")
    return ax2


def sweep_figures(out: Path, table, hist: dict, fits: dict, spec: dict) -> list[Path]:
    """Write the five PNGs into ``out``; returns their paths."""
    plt = pyplot()
    out = Path(out)
    lw = table.lw.to_numpy()
    paths = []
    paper = theory.PAPER

    # Fig. 2b inset: excluded volume
    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    plot_excluded_volume(ax, lw, table.v_e, table.v_e_stderr)
    ax.set_title("Excluded volume (Fig. 2b inset)")
    ax.legend(frameon=False)
    fig.tight_layout()
    paths.append(out / "fig2b_inset_excluded_volume.png")
    save_png(fig, paths[-1])

    # Fig. 2b: packing fraction and the random contact model
    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    plot_packing_fraction(ax, lw, table)
    if "C" in fits:
        C = fits["C"]["value"]
        ax.plot(lw, C * table.v_p / table.v_e, "k-", label=f"RCM, C = {C:.2f} ± {fits['C']['ci_high'] - C:.2f}")
        ax.plot(lw, paper["C"][0] * table.v_p / table.v_e, "k:", label=f"RCM, paper C = {paper['C'][0]}")
    ax.set_title("Final packing fraction (Fig. 2b)")
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    paths.append(out / "fig2b_packing_fraction.png")
    save_png(fig, paths[-1])

    # Fig. 5a: P(N), shifted vertically
    fig, ax = plt.subplots(figsize=(4.5, 6))
    plot_pn(ax, {v: hist[v] for v in sorted(hist)})
    ax.set_ylabel("P(N) (shifted; l/w increases downward)")
    ax.set_title("Entanglement number (Fig. 5a)")
    fig.tight_layout()
    paths.append(out / "fig5a_PN.png")
    save_png(fig, paths[-1])

    # Fig. 5b: <N> and rho with the theory
    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    a = fits.get("alpha")
    ax2 = plot_entanglements(ax, lw, table, fr"theory, $\alpha$ = {a['value']:.2f} ± {a['ci_high'] - a['value']:.2f}"
                             if "N_theory" in table else "")
    ax.legend(frameon=False, fontsize=8, loc="upper left")
    ax2.legend(frameon=False, fontsize=8, loc="center right")
    ax.set_title("Entanglements and number density (Fig. 5b)")
    fig.tight_layout()
    paths.append(out / "fig5b_N_rho.png")
    save_png(fig, paths[-1])

    # Fig. 5c: entanglement density and its peak
    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    ax.plot(lw, table.rho_ent, "o", ms=4, mfc="white", label=r"$\rho_{ent}$ measured")
    if "rho_ent_theory" in table:
        ax.plot(lw, table.rho_ent_theory, "k-", label="theory")
    pk = fits.get("peak_lw_theory")
    if pk:
        ax.axvline(pk["value"], color="k", ls="--", lw=1, label=f"theory peak {pk['value']:.3f}")
    pm = fits.get("peak_lw_measured")
    if pm and np.isfinite(pm["value"]):
        ax.axvline(pm["value"], color="C0", ls="--", lw=1, label=f"measured peak {pm['value']:.3f}")
    p0, dp = paper["peak_lw_experiment"]
    ax.axvspan(p0 - dp, p0 + dp, color="0.85", zorder=0, label=r"experiment max $\Delta$")
    ax.set_xlabel("l/w")
    ax.set_ylabel(r"$\rho_{ent}$ / $D^{-3}$")
    ax.set_title("Entanglement density (Fig. 5c)")
    ax.legend(frameon=False, fontsize=7)
    fig.tight_layout()
    paths.append(out / "fig5c_rho_ent.png")
    save_png(fig, paths[-1])
    return paths


SERIES_LABEL = {"phase": "sampled once per period at the same phase", "mean": "period average"}


def collapse_figure(run_dirs, out: Path, title: str = "", which: str = "phase", note: str = "") -> Path:
    """Fig. 3b: h/h0 against t (from the start of the vibration) for each
    collapse run, with its fitted curve.  ``run_dirs``: collapse run directories;
    ``which``: the h(t) series shown and fitted ("phase" or "mean"); ``note``: a line printed
    under the axes (what the runs are, and where to look for others)."""
    from postprocess.collapse import SERIES, load_collapse, stretched_exponential, stretched_exponential_floor

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 3.6))
    runs = []
    for d in run_dirs:
        d = Path(d)
        h, fit = load_collapse(d, which)
        runs.append(({**io.read_json(d / "result.json"), **fit}, h))
    for k, (res, h) in enumerate(sorted(runs, key=lambda r: r[0]["gamma"])):
        color = f"C{k}"
        ax.plot(h.t, h[SERIES[which]], ".", ms=3, color=color, label=fr"$\Gamma$ = {res['gamma']:g}")
        t = np.linspace(0, h.t.max(), 300)
        tau = res["tau_fit"]
        if res["model"] == "floor":
            fit = stretched_exponential_floor(t, tau, res["beta"], res["floor"])
        else:
            fit = stretched_exponential(t, tau, res["beta"])
        lab = fr"$\tau$ = {tau:.2g} s, $\beta$ = {res['beta']:.2f}" + (" (floor)" if res["model"] == "floor" else "")
        ax.plot(t, fit, "-", color=color, lw=1, label=lab + (" (censored)" if res["tau"] is None else ""))
    ax.axhline(0.5, color="0.7", lw=0.8, ls=":")
    ax.set_xlabel("t from the start of the vibration / s")
    ax.set_ylabel(f"$h/h_0$ ({SERIES_LABEL[which]})", fontsize=8)
    ax.set_title(title or "Column collapse (Fig. 3b)")
    ax.legend(frameon=False, fontsize=7)
    fig.tight_layout()
    if note:
        fig.subplots_adjust(bottom=0.24)
        fig.text(0.01, 0.01, note, fontsize=6, color="0.3", ha="left", va="bottom", wrap=True)
    out = Path(out)
    save_png(fig, out)
    return out


#: The plate in renders (RGB, 0-1).
PLATE_COLOUR = (0.55, 0.55, 0.6)


def side_view(frames, window=(800, 600), plate_half_width: float | None = None, margin: float = 0.08) -> dict:
    """One fixed side camera for several dumps (``frames``: :class:`postprocess.vtk.Frame`; the
    prepared column and its piles), so that renders made with it compare: a parallel
    projection looking along +y, z up, framing every frame's spheres (the 99.5th percentile of
    |x|, so that a stray body does not shrink the rest) above the plate (z = 0), with room
    below it for the plate and the scale bar.  Lengths in m."""
    half_x, top = 0.0, 0.0
    for fr in frames:
        if len(fr.points):
            r = float(fr.radius.max())
            half_x = max(half_x, float(np.percentile(np.abs(fr.points[:, 0]), 99.5)) + r)
            top = max(top, float(fr.points[:, 2].max()) + r)
    if plate_half_width:
        half_x = min(half_x, plate_half_width)
    if not (half_x > 0 and top > 0):
        half_x = top = plate_half_width or 0.01
    aspect = window[0] / window[1]
    bottom = -0.18 * max(top, 2 * half_x / aspect)  # the plate and the scale bar
    half_h = (1 + margin) * max((top - bottom) / 2, half_x / aspect)
    centre = bottom - margin * half_h + half_h
    return {"window": tuple(window), "half_height": half_h, "half_width": half_h * aspect,
            "focal": (0.0, 0.0, centre), "bottom": centre - half_h, "plate_half_width": plate_half_width}


def render_column(vtu, out: Path, title: str = "", window=(640, 480), view: dict | None = None,
                  w: float | None = None) -> Path:
    """Off-screen pyvista PNG of a LIGGGHTS dump: spheres coloured by body, seen from the side
    (``view``: :func:`side_view`; by default one framing this dump alone), the plate drawn,
    and a scale bar in units of w (``w``: the backbone length, m; none without it)."""
    from postprocess.offscreen import pyvista
    from postprocess.vtk import read_frame

    pv = pyvista()

    frame = read_frame(vtu)
    view = view or side_view([frame], window)
    window = view["window"]
    plotter = pv.Plotter(off_screen=True, window_size=list(window))
    plotter.set_background("white")
    if len(frame.points):
        cloud = pv.PolyData(frame.points)
        cloud.point_data["radius"] = frame.radius
        cloud.point_data["body"] = frame.body % 20
        spheres = cloud.glyph(geom=pv.Sphere(radius=1.0, theta_resolution=10, phi_resolution=10), scale="radius",
                              orient=False)
        plotter.add_mesh(spheres, scalars="body", cmap="tab20", show_scalar_bar=False)
    half_w, half_h = view["half_width"], view["half_height"]
    # the plate: its top face at z = 0, as wide as it is (or as the view)
    plate = min(view["plate_half_width"] or half_w, 1.02 * half_w)
    thick = 0.04 * half_h
    plotter.add_mesh(pv.Box(bounds=(-plate, plate, -plate, plate, -thick, 0.0)), color=PLATE_COLOUR, lighting=False)
    if w:
        # a bar of n w (n = 1, 2 or 5 x 10^k, at most a third of the view), below the plate
        span = 2 * half_w / 3 / w
        n = max(m * 10.0 ** k for k in range(-2, 4) for m in (1, 2, 5) if m * 10.0 ** k <= max(span, 0.01))
        x0 = -0.92 * half_w
        z0 = view["bottom"] + 0.45 * (-thick - view["bottom"])
        bar = pv.Box(bounds=(x0, x0 + n * w, -1.02 * plate, -1.01 * plate, z0 - 0.4 * thick, z0 + 0.4 * thick))
        plotter.add_mesh(bar, color="black", lighting=False)
        plotter.add_point_labels([(x0 + n * w + 0.02 * half_w, -1.02 * plate, z0)], [f"{n:g} w = {1e3 * n * w:.3g} mm"],
                                 show_points=False, shape=None, font_size=12, text_color="black",
                                 always_visible=True, justification_vertical="center")
    if title:
        plotter.add_text(title, font_size=10, color="black")
    cam = plotter.camera
    fx, fy, fz = view["focal"]
    cam.focal_point = (fx, fy, fz)
    cam.position = (fx, fy - 10 * half_h - 10 * half_w, fz)
    cam.up = (0.0, 0.0, 1.0)
    cam.parallel_projection = True
    cam.parallel_scale = half_h
    plotter.renderer.ResetCameraClippingRange()
    out = Path(out)
    io.write_with(out, lambda tmp: plotter.screenshot(tmp))
    plotter.close()
    return out


def render_columns(items, w: float | None = None, plate_half_width: float | None = None,
                   window=(800, 600)) -> list[Path]:
    """Renders of several dumps with ONE side camera (:func:`side_view` of them all): the
    prepared column and the piles it collapses to, comparable image to image.  ``items``:
    ``(vtu, out, title)`` triples."""
    from postprocess.vtk import read_frame

    items = list(items)
    view = side_view([read_frame(vtu) for vtu, _, _ in items], window, plate_half_width)
    return [render_column(vtu, out, title, window, view=view, w=w) for vtu, out, title in items]


def arrhenius_points(ax, runs, fit_row, f: float, color, label: str) -> None:
    """ln(f t50) against 1/Gamma for one group of collapses: filled circles for
    runs that fell to half height, open triangles at the record length for runs
    that did not (lower bounds), the paper's through-origin fit (dashed) and the
    free-intercept fit (solid) from a :func:`postprocess.reports.shape_table` row."""
    x = 1 / runs.gamma.to_numpy()
    y = np.log(f * runs.t50.to_numpy())
    cens = runs.t50_censored.to_numpy(bool)
    ax.plot(x[~cens], y[~cens], "o", color=color, ms=4, label=label)
    if cens.any():
        ax.plot(x[cens], y[cens], "^", color=color, ms=5, mfc="white")
    xs = np.linspace(0, x.max() * 1.05, 50)
    if np.isfinite(fit_row.delta_t50):
        ax.plot(xs, fit_row.delta_t50 * xs, "--", color=color, lw=0.8)
    if np.isfinite(fit_row.slope_t50):
        xf = np.linspace(x.min() * 0.95, x.max() * 1.05, 20)
        ax.plot(xf, fit_row.intercept_t50 + fit_row.slope_t50 * xf, "-", color=color, lw=1)


def campaign_figures(out: Path, tidy, shapes, mc=None) -> list[Path]:
    """Fig. 4a (ln tau against 1/Gamma), Fig. 4b (Delta against l/w), and phi_f and
    <N> against l/w, DEM beside the Monte Carlo table ``mc`` when given."""
    plt = pyplot()
    out = Path(out)
    paths = []
    f = float(tidy.f.iloc[0])

    fig, ax = plt.subplots(figsize=(4.8, 3.6))
    for k, (lw, g) in enumerate(tidy.groupby("lw")):
        arrhenius_points(ax, g, shapes[shapes.lw == lw].iloc[0], f, f"C{k}", f"l/w = {lw:g}")
    ax.set_xlabel(r"1/$\Gamma$")
    ax.set_ylabel(r"ln(f $t_{50}$)")
    ax.set_title(r"Fig. 4a: $t_{50} = f^{-1} e^{\Delta/\Gamma}$ (dashed), free intercept (solid)", fontsize=8)
    ax.legend(frameon=False, fontsize=7)
    fig.tight_layout()
    paths.append(out / "fig4a_arrhenius.png")
    save_png(fig, paths[-1])

    fig, ax = plt.subplots(figsize=(4.8, 3.6))
    for col, name, label in (("C0", "delta_t50", r"$\Delta$ from $t_{50}$"), ("C1", "delta_tau", r"$\Delta$ from $\tau$"),
                             ("C2", "slope_t50", r"free-intercept slope $\Delta'$ ($t_{50}$)")):
        s = shapes.dropna(subset=[name])
        if len(s):
            ax.errorbar(s.lw, s[name], yerr=[s[name] - s[f"{name}_lo"], s[f"{name}_hi"] - s[name]], fmt="o",
                        color=col, ms=4, capsize=2, label=label)
    p0, dp = theory.PAPER["peak_lw_experiment"]
    ax.axvspan(p0 - dp, p0 + dp, color="0.85", zorder=0, label="paper: max of Δ")
    lo, hi = ax.get_ylim()
    if hi > 30:  # an interval made open-ended by censoring would squash the rest
        ax.set_ylim(lo, 30)
        ax.text(0.99, 0.98, "intervals cut at 30", transform=ax.transAxes, ha="right", va="top", fontsize=7)
    ax.set_xlabel("l/w")
    ax.set_ylabel(r"$\Delta$")
    ax.set_title(r"Fig. 4b: $\Delta$ against l/w (95 % CI)")
    ax.legend(frameon=False, fontsize=7)
    fig.tight_layout()
    paths.append(out / "fig4b_delta.png")
    save_png(fig, paths[-1])

    for col, mc_col, ylabel, name in (("phi_f", "phi_f_mean", r"$\phi_f$", "phi_f"),
                                      ("N_dem", "N_mean", r"$\langle N\rangle$", "N")):
        fig, ax = plt.subplots(figsize=(4.8, 3.6))
        ax.errorbar(shapes.lw, shapes[f"{col}_mean"], yerr=shapes[f"{col}_sd"].fillna(0), fmt="s", ms=5,
                    capsize=2, label="DEM column (prepared)")
        if mc is not None and mc_col in mc:
            ax.plot(mc.lw, mc[mc_col], "o-", ms=3, lw=0.8, mfc="white", label="Monte Carlo sweep")
        ax.set_xlabel("l/w")
        ax.set_ylabel(ylabel)
        ax.legend(frameon=False, fontsize=8)
        ax.set_title(f"{ylabel} against l/w: DEM and Monte Carlo")
        fig.tight_layout()
        paths.append(out / f"{name}_dem_vs_mc.png")
        save_png(fig, paths[-1])
    return paths


def study_figures(out: Path, tidy, study, which: str = "phase") -> list[Path]:
    """A factor study's figures: ln(f t50) against 1/Gamma per campaign (with
    censored runs as open triangles and both Arrhenius fits), and the median
    h/h0(t) over replicas per campaign, one panel per Gamma (``which``: the series
    shown, "phase" or "mean"; the tidy table's t50 comes from the same series)."""
    from postprocess.collapse import SERIES, collapse_series

    plt = pyplot()
    out = Path(out)
    f = float(tidy.f.iloc[0])
    groups = list(study[["campaign", "lw"]].itertuples(index=False))
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    for k, (camp, lw) in enumerate(groups):
        runs = tidy[(tidy.campaign == camp) & (tidy.lw == lw)]
        row = study[(study.campaign == camp) & (study.lw == lw)].iloc[0]
        label = f"{camp}, l/w {lw:g}" + (f": Δ′ = {row.slope_t50:.1f}" if np.isfinite(row.slope_t50) else "")
        arrhenius_points(ax, runs, row, f, f"C{k % 10}", label)
    x = 1 / tidy.gamma.to_numpy()
    y = np.log(f * tidy.t50.to_numpy())
    xs = np.linspace(x.min(), x.max(), 10)
    ax.plot(xs, y.mean() + 10 * (xs - x.mean()), ":", color="0.5", lw=1.2,
            label=r"slope 10: the paper's $\Delta$ (placed at the data's mean)")
    ax.set_xlabel(r"1/$\Gamma$")
    ax.set_ylabel(r"ln(f $t_{50}$)")
    ax.set_title(f"t50 of h(t) {SERIES_LABEL[which]};\nopen triangles: still above half height at the end "
                 "(lower bounds)", fontsize=7)
    ax.legend(frameon=False, fontsize=6)
    fig.tight_layout()
    paths = [out / "arrhenius.png"]
    save_png(fig, paths[-1])

    gammas = sorted(tidy.gamma.unique())
    fig, axes = plt.subplots(1, len(gammas), figsize=(3.2 * len(gammas), 3.2), sharey=True, squeeze=False)
    for j, g in enumerate(gammas):
        ax = axes[0, j]
        for k, (camp, lw) in enumerate(groups):
            runs = tidy[(tidy.campaign == camp) & (tidy.lw == lw) & (tidy.gamma == g)]
            curves = [collapse_series(d) for d in runs.run_path]
            if not curves:
                continue
            grid = np.linspace(0, max(c.t.max() for c in curves), 200)
            # a run stopped early (fallen below stop_fraction) keeps its last value
            ys = np.array([np.interp(grid, c.t, c[SERIES[which]]) for c in curves])
            med = np.median(ys, axis=0)
            ax.plot(grid, med, "-", color=f"C{k % 10}", lw=1.2, label=f"{camp}, l/w {lw:g}")
            for y in ys:
                ax.plot(grid, y, "-", color=f"C{k % 10}", lw=0.4, alpha=0.35)
        ax.axhline(0.5, color="0.7", lw=0.8, ls=":")
        ax.set_xlabel("t from the start of the vibration / s")
        ax.set_title(fr"$\Gamma$ = {g:g}")
    axes[0, 0].set_ylabel(f"$h/h_0$, {SERIES_LABEL[which]}\n(thin: replicas, thick: median)", fontsize=8)
    labelled = {}
    for ax in axes[0]:  # one legend for every campaign, whichever panels it appears in
        for handle, label in zip(*ax.get_legend_handles_labels()):
            labelled.setdefault(label, handle)
    axes[0, -1].legend(labelled.values(), labelled.keys(), frameon=False, fontsize=6)
    fig.tight_layout()
    paths.append(out / "collapse_curves.png")
    save_png(fig, paths[-1])
    return paths
