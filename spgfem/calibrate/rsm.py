"""Response-surface analysis: screening effects, least-squares fits with ANOVA, steepest ascent,
desirability optimisation. numpy/scipy only (statsmodels is the independent reference in tests).

Notation: n runs, coded factors x (n, k), model matrix X (n, p) of the chosen terms, response y.

Least squares (eq. R1):   b = argmin ‖y − Xb‖²,   ŷ = Xb,   e = y − ŷ,   H = X(XᵀX)⁻¹Xᵀ.
Sums of squares (R2):     SS_T = Σ(y − ȳ)²,  SS_E = Σe²,  SS_M = SS_T − SS_E  (model with intercept).
Partial ("Type III", adjusted) SS of term j (R3): SS_j = b_j² / [(XᵀX)⁻¹]_jj, df 1,
    F_j = SS_j / MS_E, p_j = P(F(1, n−p) > F_j); this is what Design-Expert's ANOVA lists.
Fit statistics (R4):      R² = 1 − SS_E/SS_T;  R²_adj = 1 − (SS_E/(n−p)) / (SS_T/(n−1));
    PRESS = Σ (e_i / (1 − h_ii))²;  R²_pred = 1 − PRESS/SS_T;
    CV% = 100·√MS_E / ȳ;  adequate precision AP = (max ŷ − min ŷ) / √(mean_i V(ŷ_i)),
    V(ŷ_i) = MS_E·h_ii, so mean V = p·MS_E/n (Design-Expert's signal-to-noise ratio; > 4 is adequate).
Lack of fit (R5): group identical design points; pure error SS_PE = Σ_groups Σ(y − ȳ_g)², df n − m
    (m distinct points); SS_LOF = SS_E − SS_PE, df m − p; F = MS_LOF / MS_PE.
Screening main effects (R6), first-order fit of a two-level design (centre rows included):
    E_j = 2·b_j (= mean(y | x_j = +1) − mean(y | x_j = −1) for an orthogonal design);
    SS_j = partial SS (R3) (= N·E_j²/4 when orthogonal); contribution_j = 100·SS_j / SS_T.
Steepest ascent (R7): first-order fit ŷ = b0 + Σ b_j x_j; path x(t) = t·Δ·b/|b_key| with the key factor
    the largest |b_j| moving Δ coded units per step (Montgomery §11.2).
Desirability (R8, Derringer & Suich 1980): target T in [L, U]: d = ((ŷ−L)/(T−L))^s for L ≤ ŷ ≤ T,
    ((U−ŷ)/(U−T))^t for T ≤ ŷ ≤ U, 0 outside; maximise: d = ((ŷ−L)/(U−L))^s clipped to [0, 1];
    minimise: d = ((U−ŷ)/(U−L))^t clipped; overall D = (Π d_i^{w_i})^{1/Σw_i}.
"""
from __future__ import annotations

import itertools
import math
import string
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from spgfem.errors import UserError

# ---------------------------------------------------------------------------------------------
# Model terms
# ---------------------------------------------------------------------------------------------


def default_labels(k: int) -> list[str]:
    """A, B, C, ... (Design-Expert style factor letters)."""
    if k > 26:
        return [f"X{i + 1}" for i in range(k)]
    return list(string.ascii_uppercase[:k])


def term_name(powers, labels) -> str:
    parts = []
    for lab, pw in zip(labels, powers):
        if pw == 1:
            parts.append(lab)
        elif pw > 1:
            parts.append(f"{lab}^{pw}")
    return "*".join(parts) if parts else "Intercept"


def model_terms(spec, k: int, labels=None) -> list[tuple[int, ...]]:
    """Terms as exponent tuples. ``spec``: ``"linear"``, ``"interaction"`` (linear + two-factor
    interactions), ``"quadratic"`` (interaction + squares), or a list of names such as
    ``["A", "B", "A*B", "B^2"]`` (the intercept is always included)."""
    labels = list(labels or default_labels(k))
    zero = (0,) * k
    lin = [tuple(1 if j == i else 0 for j in range(k)) for i in range(k)]
    inter = [tuple(1 if j in (a, b) else 0 for j in range(k)) for a, b in itertools.combinations(range(k), 2)]
    sq = [tuple(2 if j == i else 0 for j in range(k)) for i in range(k)]
    if isinstance(spec, str):
        if spec == "linear":
            return [zero] + lin
        if spec == "interaction":
            return [zero] + lin + inter
        if spec == "quadratic":
            return [zero] + lin + inter + sq
        raise UserError(f"terms = {spec!r}; allowed: 'linear', 'interaction', 'quadratic' or a list of term names")
    out = [zero]
    for name in spec:
        pw = [0] * k
        for part in str(name).replace(" ", "").split("*"):
            base, _, exp = part.partition("^")
            if base not in labels:
                import difflib

                close = difflib.get_close_matches(base, labels, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise UserError(f"term {name!r}: unknown factor label {base!r}{hint}; labels: {labels}")
            pw[labels.index(base)] += int(exp) if exp else 1
        t = tuple(pw)
        if t not in out:
            out.append(t)
    return out


def model_matrix(x, terms) -> np.ndarray:
    """X[:, j] = Π_i x_i^{terms[j][i]}."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    pw = np.asarray(terms, dtype=float)  # (p, k)
    return np.prod(x[:, None, :] ** pw[None, :, :], axis=2)


# ---------------------------------------------------------------------------------------------
# Least-squares fit and ANOVA
# ---------------------------------------------------------------------------------------------


@dataclass
class AnovaRow:
    source: str
    ss: float
    df: int
    ms: float
    f: float | None
    p: float | None


@dataclass
class Fit:
    """Least-squares response surface in coded units (module docstring, eqs. R1–R5)."""

    response: str
    labels: list[str]
    terms: list[tuple[int, ...]]
    coef: np.ndarray
    se: np.ndarray
    t: np.ndarray
    p: np.ndarray
    x: np.ndarray
    y: np.ndarray
    fitted: np.ndarray
    leverage: np.ndarray
    anova: list[AnovaRow]
    ss_total: float
    ss_error: float
    df_error: int
    ms_error: float
    r2: float
    r2_adj: float
    r2_pred: float
    press: float
    adeq_precision: float
    cv_percent: float
    lack_of_fit: AnovaRow | None = None
    pure_error: AnovaRow | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def term_names(self) -> list[str]:
        return [term_name(t, self.labels) for t in self.terms]

    def predict(self, x) -> np.ndarray:
        return model_matrix(x, self.terms) @ self.coef

    def anova_dict(self) -> dict[str, AnovaRow]:
        return {r.source: r for r in self.anova}

    def equation(self, digits: int = 4) -> str:
        parts = []
        for name, c in zip(self.term_names, self.coef):
            s = f"{c:+.{digits}g}"
            parts.append(s if name == "Intercept" else f"{s}·{name}")
        return f"{self.response} = " + " ".join(parts)


def _groups(x: np.ndarray, decimals: int = 9) -> np.ndarray:
    _, inv = np.unique(np.round(x, decimals), axis=0, return_inverse=True)
    return inv.ravel()


def fit(x, y, terms="quadratic", labels=None, response: str = "y") -> Fit:
    """Ordinary least squares of ``y`` on the model ``terms`` of coded ``x``, with ANOVA (R1–R5).

    Raises :class:`UserError` when the model has more terms than the design has distinct points
    or when terms are aliased (rank-deficient model matrix), naming the aliased terms.
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    y = np.asarray(y, dtype=float).ravel()
    n, k = x.shape
    if y.shape[0] != n:
        raise UserError(f"fit: {n} design rows but {y.shape[0]} responses")
    if not np.all(np.isfinite(y)):
        bad = np.flatnonzero(~np.isfinite(y))
        raise UserError(f"fit: response {response!r} is not finite in rows {bad.tolist()}")
    labels = list(labels or default_labels(k))
    if isinstance(terms, str) or not isinstance(terms[0], tuple):
        terms = model_terms(terms, k, labels)
    X = model_matrix(x, terms)
    p = X.shape[1]
    names = [term_name(t, labels) for t in terms]
    if n <= p:
        raise UserError(f"fit {response!r}: {p} terms need more than {n} runs")
    rank = np.linalg.matrix_rank(X)
    if rank < p:
        # name the first term that is a linear combination of the previous ones
        alias = []
        for j in range(1, p):
            if np.linalg.matrix_rank(X[:, : j + 1]) <= np.linalg.matrix_rank(X[:, :j]):
                alias.append(names[j])
        raise UserError(f"fit {response!r}: terms {alias} are aliased in this design (rank {rank} < {p}); "
                        "drop them or use a design that resolves them")
    XtX_inv = np.linalg.inv(X.T @ X)
    b = XtX_inv @ (X.T @ y)
    fitted = X @ b
    e = y - fitted
    h = np.einsum("ij,jk,ik->i", X, XtX_inv, X)
    sse = float(e @ e)
    sst = float(((y - y.mean()) ** 2).sum())
    dfe = n - p
    mse = sse / dfe
    se = np.sqrt(np.diag(XtX_inv) * mse)
    with np.errstate(divide="ignore", invalid="ignore"):
        tval = b / se
    pval = 2.0 * stats.t.sf(np.abs(tval), dfe)
    # ANOVA (R2, R3)
    rows = []
    ssm = sst - sse
    dfm = p - 1
    rows.append(_row("Model", ssm, dfm, mse, dfe))
    for j in range(1, p):
        ssj = float(b[j] ** 2 / XtX_inv[j, j])
        rows.append(_row(names[j], ssj, 1, mse, dfe))
    rows.append(AnovaRow("Residual", sse, dfe, mse, None, None))
    lof = pe = None
    notes = []
    g = _groups(x)
    m = int(g.max()) + 1
    df_pe = n - m
    if df_pe > 0:
        gm = np.bincount(g, weights=y) / np.bincount(g)
        ss_pe = float(((y - gm[g]) ** 2).sum())
        ss_lof = max(sse - ss_pe, 0.0)
        df_lof = m - p
        ms_pe = ss_pe / df_pe
        if df_lof > 0:
            ms_lof = ss_lof / df_lof
            if ms_pe > 0:
                f_lof = ms_lof / ms_pe
                p_lof = float(stats.f.sf(f_lof, df_lof, df_pe))
            else:
                f_lof, p_lof = (math.inf, 0.0) if ss_lof > 0 else (math.nan, math.nan)
                notes.append("pure error is zero (replicate runs identical, as in a deterministic "
                             "simulation): the lack-of-fit F test is undefined")
            lof = AnovaRow("Lack of fit", ss_lof, df_lof, ms_lof, f_lof, p_lof)
            rows.append(lof)
        pe = AnovaRow("Pure error", ss_pe, df_pe, ms_pe, None, None)
        rows.append(pe)
    rows.append(AnovaRow("Cor total", sst, n - 1, sst / (n - 1), None, None))
    # fit statistics (R4)
    press = float(((e / (1.0 - h)) ** 2).sum()) if np.all(h < 1 - 1e-12) else math.inf
    if np.any(h >= 1 - 1e-12):
        notes.append("a run has leverage 1: PRESS and predicted R² are undefined")
    r2 = 1.0 - sse / sst if sst > 0 else math.nan
    r2a = 1.0 - (sse / dfe) / (sst / (n - 1)) if sst > 0 else math.nan
    r2p = 1.0 - press / sst if sst > 0 else math.nan
    ap = (fitted.max() - fitted.min()) / math.sqrt(p * mse / n) if mse > 0 else math.inf
    cv = 100.0 * math.sqrt(mse) / y.mean() if y.mean() != 0 else math.nan
    return Fit(response=response, labels=labels, terms=list(terms), coef=b, se=se, t=tval, p=pval, x=x, y=y,
               fitted=fitted, leverage=h, anova=rows, ss_total=sst, ss_error=sse, df_error=dfe, ms_error=mse,
               r2=r2, r2_adj=r2a, r2_pred=r2p, press=press, adeq_precision=float(ap), cv_percent=cv,
               lack_of_fit=lof, pure_error=pe, notes=notes)


def _row(source, ss, df, mse, dfe) -> AnovaRow:
    ms = ss / df if df else math.nan
    if mse > 0:
        f = ms / mse
        p = float(stats.f.sf(f, df, dfe))
    else:
        f, p = math.inf, 0.0
    return AnovaRow(source, float(ss), int(df), float(ms), float(f), p)


def backward_eliminate(x, y, terms="quadratic", labels=None, response="y", alpha: float = 0.05,
                       hierarchy: bool = True) -> tuple[Fit, list[str]]:
    """Drop the least significant term (largest p > ``alpha``) and refit, until all remaining
    terms have p ≤ ``alpha``. With ``hierarchy`` a main effect (or square's base) is kept while a
    higher-order term containing it remains. Returns the final fit and the removed term names
    in removal order."""
    if not 0 < alpha < 1:
        raise UserError(f"alpha = {alpha:g} is outside the allowed range (0, 1)")
    x = np.atleast_2d(np.asarray(x, dtype=float))
    k = x.shape[1]
    labels = list(labels or default_labels(k))
    cur = model_terms(terms, k, labels) if isinstance(terms, str) or not isinstance(terms[0], tuple) else list(terms)
    removed = []
    while True:
        f = fit(x, y, cur, labels, response)
        cand = []
        for j in range(1, len(cur)):
            if hierarchy and _contained(cur[j], cur):
                continue
            if f.p[j] > alpha:
                cand.append((f.p[j], j))
        if not cand or len(cur) <= 2:
            return f, removed
        _, j = max(cand)
        removed.append(term_name(cur[j], labels))
        cur = cur[:j] + cur[j + 1:]


def _contained(t, terms) -> bool:
    """True if a higher-order term in ``terms`` contains ``t`` (t's powers ≤ its, elementwise)."""
    for u in terms:
        if u != t and sum(u) > sum(t) and all(a <= b_ for a, b_ in zip(t, u)) and all(
                (a == 0) or (b_ > 0) for a, b_ in zip(t, u)):
            return True
    return False


# ---------------------------------------------------------------------------------------------
# Screening
# ---------------------------------------------------------------------------------------------


@dataclass
class Effect:
    factor: str
    label: str
    effect: float
    ss: float
    contribution: float  # percent of the total corrected SS
    coef: float
    p: float
    rank: int


def main_effects(x, y, names, labels=None) -> list[Effect]:
    """Main effects and contribution percentages of a two-level screening design (eq. R6).

    First-order least-squares fit over all rows (centre rows at x = 0 included):
    E_j = 2·b_j (change of the response from x_j = −1 to +1), SS_j the partial SS of b_j (R3),
    contribution_j = 100·SS_j / SS_T (Design-Expert's "% contribution"). For an orthogonal
    two-level design E_j = mean(y | +1) − mean(y | −1) and SS_j = N·E_j²/4 (N factorial runs);
    for an unbalanced one (a run dropped) they are the adjusted least-squares values.
    Sorted by SS, largest first (``rank`` 1 = largest); p from the F test of that fit."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    y = np.asarray(y, dtype=float)
    k = x.shape[1]
    labels = list(labels or default_labels(k))
    fac = np.all(np.isclose(np.abs(x), 1.0) | np.isclose(x, 0.0), axis=1)
    if not fac.all():
        raise UserError("main_effects: a two-level screening design has levels -1, 0 (centre) and +1 only")
    lf = fit(x, y, "linear", labels, "screen")
    ss = np.array([r.ss for r in lf.anova[1:k + 1]])
    eff = 2.0 * lf.coef[1:k + 1]
    contrib = 100.0 * ss / lf.ss_total if lf.ss_total > 0 else np.zeros(k)
    order = np.argsort(-ss, kind="stable")
    rank = np.empty(k, dtype=int)
    rank[order] = np.arange(1, k + 1)
    out = [Effect(names[j], labels[j], float(eff[j]), float(ss[j]), float(contrib[j]), float(lf.coef[j + 1]),
                  float(lf.p[j + 1]), int(rank[j])) for j in range(k)]
    return sorted(out, key=lambda e: e.rank)


# ---------------------------------------------------------------------------------------------
# Steepest ascent
# ---------------------------------------------------------------------------------------------


def steepest_path(first_order: Fit, n_steps: int, step: float = 1.0, direction: int = 1,
                  key: int | None = None) -> np.ndarray:
    """Coded points x(t) = t·Δ·s·b/|b_key|, t = 0..n_steps (eq. R7); ``direction`` s = +1 ascends,
    −1 descends. Uses the linear coefficients of ``first_order`` (its first k+1 terms must be
    the intercept and the k linear terms)."""
    k = len(first_order.labels)
    lin = [tuple(1 if j == i else 0 for j in range(k)) for i in range(k)]
    idx = [first_order.terms.index(t) if t in first_order.terms else None for t in lin]
    b = np.array([first_order.coef[i] if i is not None else 0.0 for i in idx])
    if not np.any(b != 0):
        raise UserError("steepest ascent: all first-order coefficients are zero; no direction")
    j = int(np.argmax(np.abs(b))) if key is None else int(key)
    if b[j] == 0:
        raise UserError(f"steepest ascent: key factor {first_order.labels[j]} has a zero coefficient")
    if direction not in (1, -1):
        raise UserError(f"steepest ascent: direction = {direction} must be +1 or -1")
    unit = direction * b / abs(b[j]) * step
    t = np.arange(n_steps + 1, dtype=float)
    return t[:, None] * unit[None, :]


def ascent_box(path_actual, error):
    """The box for the next design from a path and each point's error to the target: the best
    point i (smallest error) and its better neighbour j on the path span [low, high] per factor
    (the wheat paper, Table 6 → Table 7: levels 2 and 3). Returns (i, j, low, high)."""
    a = np.atleast_2d(np.asarray(path_actual, dtype=float))
    e = np.asarray(error, dtype=float)
    if a.shape[0] != e.shape[0] or a.shape[0] < 2:
        raise UserError(f"ascent_box: {a.shape[0]} path points and {e.shape[0]} errors (need >= 2 of each)")
    e = np.where(np.isfinite(e), e, np.inf)
    if not np.any(np.isfinite(e)):
        raise UserError("ascent_box: no path point has a finite error")
    i = int(np.argmin(e))
    nb = [q for q in (i - 1, i + 1) if 0 <= q < len(e)]
    j = min(nb, key=lambda q: e[q])
    return i, j, np.minimum(a[i], a[j]), np.maximum(a[i], a[j])


# ---------------------------------------------------------------------------------------------
# Desirability optimisation
# ---------------------------------------------------------------------------------------------


@dataclass
class Goal:
    """Goal of one response (eq. R8). ``kind``: target | maximize | minimize."""

    response: str
    kind: str = "target"
    target: float | None = None
    low: float | None = None
    high: float | None = None
    weight: float = 1.0
    s: float = 1.0
    t: float = 1.0

    def __post_init__(self):
        if self.kind not in ("target", "maximize", "minimize"):
            raise UserError(f"goal {self.response!r}: kind = {self.kind!r}; allowed: target, maximize, minimize")
        if self.kind == "target" and self.target is None:
            raise UserError(f"goal {self.response!r}: a target value is required")
        if self.low is not None and self.high is not None and not self.low < self.high:
            raise UserError(f"goal {self.response!r}: low = {self.low:g} must be < high = {self.high:g}")
        if self.kind == "target" and self.low is not None and self.high is not None and not (
                self.low < self.target < self.high):
            raise UserError(f"goal {self.response!r}: target = {self.target:g} must lie in (low, high) = "
                            f"({self.low:g}, {self.high:g})")
        if not self.weight > 0:
            raise UserError(f"goal {self.response!r}: weight = {self.weight:g} must be > 0")

    def desirability(self, yhat: np.ndarray) -> np.ndarray:
        y = np.asarray(yhat, dtype=float)
        L, U = self.low, self.high
        if self.kind == "target":
            T = self.target
            d = np.where(y <= T, ((y - L) / (T - L)).clip(0, None) ** self.s,
                         ((U - y) / (U - T)).clip(0, None) ** self.t)
            return np.where((y < L) | (y > U), 0.0, d)
        if self.kind == "maximize":
            return ((y - L) / (U - L)).clip(0, 1) ** self.s
        return ((U - y) / (U - L)).clip(0, 1) ** self.t


def default_limits(goal: Goal, observed: np.ndarray) -> Goal:
    """Fill missing low/high: the observed range of the response, widened to include the target
    with half the span as margin (Design-Expert uses the observed range)."""
    y = np.asarray(observed, dtype=float)
    lo, hi = float(y.min()), float(y.max())
    if goal.target is not None:
        lo, hi = min(lo, goal.target), max(hi, goal.target)
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    L = goal.low if goal.low is not None else lo - 0.5 * span
    U = goal.high if goal.high is not None else hi + 0.5 * span
    return Goal(goal.response, goal.kind, goal.target, L, U, goal.weight, goal.s, goal.t)


def overall_desirability(x, fits: dict[str, Fit], goals: list[Goal]) -> np.ndarray:
    x = np.atleast_2d(x)
    logd = np.zeros(x.shape[0])
    wsum = 0.0
    for g in goals:
        d = g.desirability(fits[g.response].predict(x))
        with np.errstate(divide="ignore"):
            logd += g.weight * np.log(d)
        wsum += g.weight
    return np.exp(logd / wsum)


def _polish(obj, z0, lo, hi, minimize, rounds: int = 8):
    """Alternate bounded Powell and Nelder–Mead until neither improves: D has kinks (targets),
    where one method alone can stall on a ridge."""
    z = np.clip(np.asarray(z0, dtype=float), lo, hi)
    best = obj(z)
    bounds = list(zip(lo, hi))
    for _ in range(rounds):
        prev = best
        for method, opts in (("Powell", {"xtol": 1e-8, "ftol": 1e-12, "maxiter": 5000}),
                             ("Nelder-Mead", {"xatol": 1e-8, "fatol": 1e-12, "maxiter": 5000})):
            r = minimize(obj, z, method=method, bounds=bounds, options=opts)
            zn = np.clip(r.x, lo, hi)
            fn = obj(zn)
            if fn < best:
                z, best = zn, fn
        if best >= prev - 1e-12 or best <= -1.0 + 1e-12:
            break
    return z, -best


@dataclass
class Optimum:
    coded: np.ndarray
    desirability: float
    predicted: dict[str, float]


def optimise(fits: dict[str, Fit], goals: list[Goal], k: int, *, restarts: int = 20, seed: int = 0,
             lower=-1.0, upper=1.0, distinct_tol: float = 0.05) -> list[Optimum]:
    """Maximise the overall desirability D within the coded box [lower, upper]^k from ``restarts``
    Latin-hypercube starting points (scipy Powell and Nelder–Mead alternated, bounded; D has kinks
    at the targets).
    Returns all distinct optima (coded distance > ``distinct_tol``) with D > 0, best first."""
    from scipy.optimize import minimize

    from .design import latin_hypercube

    for g in goals:
        if g.response not in fits:
            raise UserError(f"optimise: goal response {g.response!r} has no fitted model")
    if restarts < 1:
        raise UserError(f"optimise: restarts = {restarts} must be >= 1")
    lo = np.broadcast_to(np.asarray(lower, dtype=float), (k,))
    hi = np.broadcast_to(np.asarray(upper, dtype=float), (k,))
    starts = lo + (hi - lo) * (latin_hypercube(k, max(restarts, 2), seed, criterion=None) + 1.0) / 2.0
    starts = np.vstack([0.5 * (lo + hi), starts])[:restarts + 1]

    def obj(z):
        return -float(overall_desirability(z[None, :], fits, goals)[0])

    found: list[Optimum] = []
    for z0 in starts:
        z, d = _polish(obj, z0, lo, hi, minimize)
        if d <= 0:
            continue
        pred = {name: float(f.predict(z[None, :])[0]) for name, f in fits.items()}
        found.append(Optimum(z, d, pred))
    found.sort(key=lambda o: -o.desirability)
    distinct: list[Optimum] = []
    for o in found:
        if all(np.linalg.norm(o.coded - q.coded) > distinct_tol for q in distinct):
            distinct.append(o)
    return distinct
