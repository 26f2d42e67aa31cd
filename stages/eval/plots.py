"""PNG figures of the experiments (matplotlib, Agg backend: no display needed).

Each ``plot_<experiment>(result, out_dir) -> list[Path]`` draws from an :class:`EvalResult`
alone, so figures can be redrawn from a stored eval artifact.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fgs.eval.results import EvalResult  # noqa: E402

_DPI = 110


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.tight_layout()
    fig.savefig(tmp, dpi=_DPI)
    plt.close(fig)
    tmp.replace(path)
    return path


def _labels(t: dict) -> list[str]:
    return [f"{o}\n{s}" for o, s in zip(t["object"], t["size"], strict=True)]


def _paired_bars(ax, labels, ours, theirs, ylabel, title):
    x = np.arange(len(labels))
    ax.bar(x - 0.2, np.nan_to_num(ours), 0.4, label="fgs (this run)", color="tab:blue")
    theirs = np.asarray(theirs, float)
    ax.bar(x + 0.2, np.nan_to_num(theirs), 0.4, label="paper", color="tab:gray")
    for xi, v in zip(x, theirs, strict=True):
        if not np.isfinite(v):
            ax.text(xi + 0.2, 0, "n/a", ha="center", va="bottom", fontsize=7, rotation=90)
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)


def plot_table(res: EvalResult, out: Path) -> list[Path]:
    t = res.tables["table"]
    fig, axes = plt.subplots(3, 1, figsize=(10, 9))
    lab = _labels(t)
    _paired_bars(axes[0], lab, t["stable_pct"], t["paper_stable_pct"], "stable %", "Stable grasps (Fig. 6)")
    _paired_bars(axes[1], lab, t["rounds_mean"], t["paper_rounds"], "rounds", "Mean rounds")
    _paired_bars(axes[2], lab, t["time_per_round_s"], t["paper_time_per_round_s"], "s", "Time per round")
    return [_save(fig, out / "table.png")]


def plot_tolerance(res: EvalResult, out: Path) -> list[Path]:
    t = res.tables["tolerance"]
    fig, ax = plt.subplots(figsize=(6, 4))
    objects = list(dict.fromkeys(t["object"]))
    ranges = sorted(set(np.asarray(t["range_r"], float)))
    w = 0.8 / max(len(ranges), 1)
    for j, rr in enumerate(ranges):
        m = [float(t["stable_pct_mean"][i]) for i in range(len(t["object"])) if t["range_r"][i] == rr]
        s = [float(t["stable_pct_std"][i]) for i in range(len(t["object"])) if t["range_r"][i] == rr]
        objs = [t["object"][i] for i in range(len(t["object"])) if t["range_r"][i] == rr]
        x = np.array([objects.index(o) for o in objs]) + (j - (len(ranges) - 1) / 2) * w
        ax.bar(x, m, w, yerr=s, capsize=3, label=f"within {rr:g} r")
    ax.set_xticks(np.arange(len(objects)), objects)
    ax.set_ylim(0, 105)
    ax.set_ylabel("stable perturbed grasps (%)")
    ax.set_title("Positioning-error tolerance (Fig. 9)")
    ax.legend()
    return [_save(fig, out / "tolerance.png")]


def _plot_scanned(res: EvalResult, out: Path, name: str) -> list[Path]:
    t = res.tables[name]
    paths = []
    fig, ax = plt.subplots(figsize=(6, 4))
    lab = list(t["object"])
    theirs = t.get("paper_stable_pct", np.full(len(lab), np.nan))
    _paired_bars(ax, lab, t["stable_pct"], theirs, "stable %",
                 "Noisy scans (Fig. 11)" if name == "noisy" else "Single view (Fig. 12)")
    paths.append(_save(fig, out / f"{name}.png"))
    clouds = [(o, res.series[f"{o}/cloud"]) for o in lab if f"{o}/cloud" in res.series]
    if clouds:
        fig = plt.figure(figsize=(4 * len(clouds), 4))
        for i, (o, cloud) in enumerate(clouds):
            ax3 = fig.add_subplot(1, len(clouds), i + 1, projection="3d")
            sel = cloud[:: max(1, len(cloud) // 4000)]
            ax3.scatter(sel[:, 0], sel[:, 1], sel[:, 2], s=0.5, c="0.5")
            ax3.set_box_aspect(np.maximum(np.ptp(sel[:, :3], axis=0), 1e-6))
            con = res.series.get(f"{o}/realized_contacts")
            stable = res.series.get(f"{o}/stable")
            if con is not None and stable is not None and stable.any():
                c = con[int(np.flatnonzero(stable)[0])]
                ax3.scatter(c[:, 0], c[:, 1], c[:, 2], s=40, c="tab:red")
            ax3.set_title(o)
            ax3.set_axis_off()
        paths.append(_save(fig, out / f"{name}_clouds.png"))
    return paths


def plot_noisy(res: EvalResult, out: Path) -> list[Path]:
    return _plot_scanned(res, out, "noisy")


def plot_partial(res: EvalResult, out: Path) -> list[Path]:
    return _plot_scanned(res, out, "partial")


def plot_curves(res: EvalResult, out: Path) -> list[Path]:
    s = res.series
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for key, label in (("trace/theta", "Θ"), ("trace/q", "Q"), ("trace/r", "R")):
        if key in s and len(s[key]):
            a.plot(np.arange(len(s[key])), s[key], label=label)
    lev = s.get("trace/level")
    if lev is not None and len(lev):
        for i in np.flatnonzero(np.diff(lev) != 0):
            a.axvline(i + 0.5, color="0.8", lw=0.8)
    a.set_xlabel("iteration")
    a.set_title("Multilevel grasp optimization (Fig. 13 left)")
    a.legend()
    err = s.get("descent/error_m", np.zeros(0))
    if len(err):
        b.plot(np.arange(len(err)), np.asarray(err) * 1e3, marker=".")
    else:
        b.text(0.5, 0.5, "no executed grasp in these runs", ha="center", va="center",
               transform=b.transAxes)
    b.set_xlabel("descent iteration")
    b.set_ylabel("mean contact error (mm)")
    b.set_title("Contact positions optimization (Fig. 13 right)")
    return [_save(fig, out / "curves.png")]


def plot_ablation(res: EvalResult, out: Path) -> list[Path]:
    t = res.tables["ablation"]
    objects = list(dict.fromkeys(t["object"]))
    methods = list(dict.fromkeys(t["method"]))
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    w = 0.8 / max(len(methods), 1)
    for ax, col, title in zip(axes, ("planned_pct", "stable_pct", "time_to_first_s"),
                              ("runs with a grasp (%)", "stable (%)", "time to first grasp (s)"),
                              strict=True):
        for j, m in enumerate(methods):
            idx = [i for i in range(len(t["object"])) if t["method"][i] == m]
            x = np.array([objects.index(t["object"][i]) for i in idx]) + (j - (len(methods) - 1) / 2) * w
            ax.bar(x, np.nan_to_num(np.asarray(t[col], float)[idx]), w, label=m)
        ax.set_xticks(np.arange(len(objects)), objects)
        ax.set_title(title)
    axes[0].legend()
    return [_save(fig, out / "ablation.png")]


PLOTS = {"table": plot_table, "tolerance": plot_tolerance, "noisy": plot_noisy,
         "partial": plot_partial, "curves": plot_curves, "ablation": plot_ablation}
