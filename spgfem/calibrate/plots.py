"""PNG plots of a calibration study: Pareto of effects, predicted vs simulated, response-surface
contours, steepest-ascent path. matplotlib (Agg); every function returns the path written."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def pareto(effects, path, title="Pareto of effects") -> Path:
    """Bar chart of |effect| per factor (largest SS first), labelled with the contribution %."""
    plt = _plt()

    fig, ax = plt.subplots(figsize=(6.4, 0.35 * len(effects) + 1.6))
    names = [e.factor for e in effects][::-1]
    vals = [abs(e.effect) for e in effects][::-1]
    colors = ["tab:orange" if e.effect < 0 else "tab:blue" for e in effects][::-1]
    ax.barh(names, vals, color=colors)
    ax.set_xlabel("|effect| (response units)   blue: +, orange: −")
    for n, v, e in zip(names, vals, effects[::-1]):
        ax.text(v, n, f" {e.contribution:.3g} %", va="center", fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def predicted_vs_actual(y, yhat, path, label="response", extra=None, title=None) -> Path:
    """Scatter of fitted ŷ vs simulated y on the design points; ``extra`` = (y, ŷ) of the
    verification runs at the optimum, drawn as stars."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.8, 4.6))
    ax.plot(y, yhat, "o", label="design points")
    allv = list(np.ravel(y)) + list(np.ravel(yhat))
    if extra is not None and len(extra[0]):
        ax.plot(extra[0], extra[1], "*", ms=14, color="tab:red", label="optimum (simulated vs predicted)")
        allv += list(np.ravel(extra[0])) + list(np.ravel(extra[1]))
    lo, hi = min(allv), max(allv)
    pad = 0.05 * (hi - lo if hi > lo else 1.0)
    ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], "k--", lw=0.8)
    ax.set_xlabel(f"simulated {label}")
    ax.set_ylabel(f"predicted {label}")
    ax.legend(fontsize=8)
    ax.set_title(title or f"{label}: predicted vs simulated", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def contour(fit, i, j, factors, path, fixed_coded=None, target=None, optimum=None, n=60) -> Path:
    """Contours of ``fit`` over factors i, j (actual units), others at ``fixed_coded`` (coded)."""
    from .design import to_actual

    plt = _plt()
    k = len(factors)
    base = np.zeros(k) if fixed_coded is None else np.asarray(fixed_coded, dtype=float)
    u = np.linspace(-1, 1, n)
    U, V = np.meshgrid(u, u)
    xc = np.tile(base, (n * n, 1))
    xc[:, i] = U.ravel()
    xc[:, j] = V.ravel()
    z = fit.predict(xc).reshape(n, n)
    act = to_actual(xc, factors)
    A = act[:, i].reshape(n, n)
    B = act[:, j].reshape(n, n)
    fig, ax = plt.subplots(figsize=(5.2, 4.4))
    cs = ax.contourf(A, B, z, levels=14, cmap="viridis")
    fig.colorbar(cs, ax=ax, label=fit.response)
    if target is not None and z.min() < target < z.max():
        ax.contour(A, B, z, levels=[target], colors="w", linewidths=1.5, linestyles="--")
    if optimum is not None:
        o = to_actual(np.asarray(optimum)[None, :], factors)[0]
        ax.plot(o[i], o[j], "r*", ms=14)
    xd = to_actual(fit.x, factors)
    ax.plot(xd[:, i], xd[:, j], "k.", ms=5)
    ax.set_xlabel(f"{factors[i].name} [{factors[i].unit}]" if factors[i].unit else factors[i].name)
    ax.set_ylabel(f"{factors[j].name} [{factors[j].unit}]" if factors[j].unit else factors[j].name)
    ax.set_title(f"{fit.response} response surface (dashed: target)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def ascent(steps, y, path, target=None, label="response") -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.0, 3.6))
    ax.plot(steps, y, "o-")
    if target is not None:
        ax.axhline(target, color="k", ls="--", lw=0.8, label="target")
        ax.legend(fontsize=8)
    ax.set_xlabel("step along the path")
    ax.set_ylabel(label)
    ax.set_title("steepest-ascent path", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
