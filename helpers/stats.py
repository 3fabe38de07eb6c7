"""Statistics shared by the experiments: summaries, bootstrap intervals, paired and
map-level tests, survival comparisons and multiplicity correction.

Conventions, stated once:

* **Clusters.** Runs on one map share the map (and, across arms, their seeds), so they are
  not independent. The *cluster* mode of :func:`bootstrap` resamples whole clusters (maps)
  with all their runs; map-level tests work on one number per map.
* **Ties.** A zero paired difference carries no evidence about direction: the sign and
  Wilcoxon tests drop zeros, and in a sign-flip test a zero stays zero. ``inf - inf``
  (e.g. two runs that never won, each with infinite cost per win) is a tie. When *every*
  difference is a tie, every test here returns statistic 0.0 and p = 1.0 (never NaN);
  likewise a log-rank test without any event.
* **Censoring.** Runs that never solve (diverged ones included) are right-censored at the
  episode cap; the restricted mean is the area under the survival curve up to that cap.
* **Intervals** are percentile bootstrap intervals (:func:`scipy.stats.bootstrap`), 95% by
  default, seeded.
* **Competing risks.** A run ends in one of several ways (solved, diverged), or is censored.
  :func:`cumulative_incidence` (Aalen-Johansen, by statsmodels) gives the share of runs ended
  by each cause by each time; without censoring before the last time it is the plain share.
* **Multiplicity.** :func:`adjust` takes the family of tests explicitly, by name.
"""

from collections.abc import Callable, Hashable, Iterable, Mapping
from typing import NamedTuple

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike
from scipy import stats
from statsmodels.duration.survfunc import CumIncidenceRight
from statsmodels.stats.multitest import multipletests

DESCRIBE_ROWS = ["count", "infinite", "mean", "finite mean", "std", "min", "25%", "50%", "75%", "max"]


class Estimate(NamedTuple):
    estimate: float
    low: float
    high: float


class Test(NamedTuple):
    statistic: float
    pvalue: float


NO_EVIDENCE = Test(0.0, 1.0)  # what every test returns when all differences are ties
# sign patterns x differences that scipy's permutation test holds at once: the drawn patterns and the p-value do not
# depend on it, and 99,999 patterns of 100 maps in one batch (scipy's default) take three times as long
SIGN_FLIP_BATCH = 2_000_000


# ----------------------------------------------------------------------------- summaries


def quantile(values: ArrayLike, q: float) -> float:
    """Linear-interpolation quantile (pandas' default) that keeps +inf values meaningful:
    between a finite value and inf it is inf, between two infs it is inf (not NaN)."""
    x = np.sort(np.asarray(values, dtype=float))
    pos = (len(x) - 1) * q
    lo, hi = int(np.floor(pos)), int(np.ceil(pos))
    if x[lo] == x[hi]:
        return float(x[lo])
    return float(x[lo] + (x[hi] - x[lo]) * (pos - lo))


def describe(values: ArrayLike) -> pd.Series:
    """pandas-style describe() that counts infinite values (e.g. cost per win of runs that
    never won). "mean" and "std" are over all values (inf when any value is inf: the spread
    is unbounded); "finite mean" is over the finite values only; the order statistics are exact."""
    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        return pd.Series([0, 0] + [np.nan] * (len(DESCRIBE_ROWS) - 2), index=DESCRIBE_ROWS)
    finite = x[np.isfinite(x)]
    all_finite = len(finite) == len(x)
    mean = x.mean() if all_finite else np.inf
    std = (x.std(ddof=1) if len(x) > 1 else np.nan) if all_finite else np.inf
    rows = [
        len(x),
        len(x) - len(finite),
        mean,
        finite.mean() if len(finite) else np.nan,
        std,
        x.min(),
        quantile(x, 0.25),
        quantile(x, 0.5),
        quantile(x, 0.75),
        x.max(),
    ]
    return pd.Series(rows, index=DESCRIBE_ROWS, dtype=float)


def pooled_ratio(numerator: ArrayLike, denominator: ArrayLike) -> float:
    """sum(numerator) / sum(denominator), e.g. all interactions / all wins; inf without any win."""
    den = float(np.sum(denominator))
    return float(np.sum(numerator)) / den if den else np.inf


def per_cluster(statistic: Callable[..., float], clusters: ArrayLike, *columns: ArrayLike) -> pd.Series:
    """``statistic(*columns)`` within each cluster, as a Series indexed by the sorted cluster
    labels, e.g. ``per_cluster(np.mean, runs["map"], runs.solved)``."""
    labels, inverse = np.unique(np.asarray(clusters), return_inverse=True)
    order = np.argsort(inverse, kind="stable")
    groups = np.split(order, np.cumsum(np.bincount(inverse))[:-1])
    cols = [np.asarray(c) for c in columns]
    return pd.Series([statistic(*(c[g] for c in cols)) for g in groups], index=labels, dtype=float)


# ----------------------------------------------------------------------------- bootstrap


def cluster_table(values: ArrayLike, clusters: ArrayLike) -> np.ndarray:
    """(n_clusters, largest cluster) array of the values, one row per cluster, NaN-padded."""
    values = np.asarray(values, dtype=float)
    _, inverse = np.unique(np.asarray(clusters), return_inverse=True)
    sizes = np.bincount(inverse)
    order = np.argsort(inverse, kind="stable")
    position = np.arange(len(values)) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    table = np.full((len(sizes), sizes.max()), np.nan)
    table[inverse[order], position] = values[order]
    return table


def bootstrap(
    values: ArrayLike,
    statistic: Callable[..., np.ndarray] = np.mean,
    clusters: ArrayLike | None = None,
    n_boot: int = 9999,
    level: float = 0.95,
    seed: int = 0,
    method: str = "percentile",
) -> Estimate:
    """Estimate(statistic(values), low, high) with a bootstrap interval.

    iid mode (``clusters=None``) resamples values; cluster mode resamples whole clusters
    with all their values. ``statistic(x, axis=-1)`` must reduce along an axis like
    ``np.mean``; with clusters of unequal size the table is NaN-padded, so pass a NaN-aware
    statistic (``np.nanmean``). Vectorised: scipy resamples cluster indices in batches.

    Args:
        values: one number per row.
        statistic: the reduction, called as ``statistic(x, axis=-1)``.
        clusters: the cluster label of every row, or None to resample rows.
        n_boot: bootstrap resamples.
        level: the interval's confidence level.
        seed: seed of the resampling.
        method: :func:`scipy.stats.bootstrap`'s interval method.

    Returns:
        The statistic of all values and the interval's bounds.
    """
    values = np.asarray(values, dtype=float)
    table = cluster_table(values, np.arange(len(values)) if clusters is None else clusters)
    point = float(statistic(table.reshape(-1), axis=-1))
    if np.isnan(point) and not np.isnan(statistic(values, axis=-1)):
        raise ValueError("clusters differ in size: pass a NaN-aware statistic such as np.nanmean")

    def resampled(i, axis=-1):
        x = table[i]  # (..., n_clusters, cluster size)
        return statistic(x.reshape(*x.shape[:-2], -1), axis=-1)

    batch = max(1, 4_000_000 // table.size)
    with np.errstate(invalid="ignore"):
        res = stats.bootstrap(
            (np.arange(len(table)),),
            resampled,
            n_resamples=n_boot,
            batch=batch,
            confidence_level=level,
            method=method,
            rng=np.random.default_rng(seed),
        )
    return Estimate(point, float(res.confidence_interval.low), float(res.confidence_interval.high))


# ----------------------------------------------------------------------------- paired data


def differences(x: ArrayLike, y: ArrayLike) -> np.ndarray:
    """x - y per pair, with inf - inf counted as a tie (0). Series are aligned on their index
    (which must hold the same labels), arrays by position.

    Args:
        x: the first value of every pair.
        y: the second value of every pair.

    Returns:
        The float differences, in the order of ``x``.
    """
    if isinstance(x, pd.Series) and isinstance(y, pd.Series):
        if set(x.index) != set(y.index) or not x.index.is_unique:
            raise ValueError("paired series must have the same unique index labels")
        y = y.loc[x.index]
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    with np.errstate(invalid="ignore"):
        d = x - y
    return np.where(np.isinf(x) & (x == y), 0.0, d)


def sign_flip_test(
    x: ArrayLike, y: ArrayLike | None = None, n_resamples: int = 99_999, seed: int = 0, alternative: str = "two-sided"
) -> Test:
    """Test(mean difference, p): paired sign-flip permutation test of mean(x - y) = 0
    (:func:`scipy.stats.permutation_test`, exact when 2^n <= n_resamples). Differences
    must be finite.

    Args:
        x: the first value of every pair, or the differences themselves when ``y`` is None.
        y: the second value of every pair.
        n_resamples: sign patterns drawn when there are more than this many.
        seed: seed of the drawn patterns.
        alternative: "two-sided", "greater" or "less".

    Returns:
        The mean difference and its p-value; (0, 1) when every difference is a tie.
    """
    d = np.asarray(x, dtype=float) if y is None else differences(x, y)
    if not np.isfinite(d).all():
        raise ValueError("sign-flip test needs finite differences (use wilcoxon for inf costs)")
    if not np.any(d):
        return NO_EVIDENCE
    res = stats.permutation_test(
        (d,),
        _mean,
        permutation_type="samples",
        vectorized=True,
        n_resamples=n_resamples,
        alternative=alternative,
        rng=np.random.default_rng(seed),
        batch=max(1, SIGN_FLIP_BATCH // d.size),
    )
    return Test(float(res.statistic), float(res.pvalue))


def sign_flip_floor(n: int, n_resamples: int = 99_999) -> float:
    """The smallest two-sided p :func:`sign_flip_test` can return for ``n`` paired differences: 2 / 2^n
    when it enumerates every sign pattern (2^n <= n_resamples), else 2 / (n_resamples + 1). ``n`` counts
    the ties (zero differences) too: the test flips them as well, so it resamples whenever 2^n exceeds
    ``n_resamples``, however few differences are nonzero."""
    n = int(n)  # a numpy integer would overflow in 2 ** n
    return 2 / 2**n if 2**n <= n_resamples else 2 / (n_resamples + 1)


def p_text(p: float, raw: float | None = None, floor: float | None = None, relation: bool = False) -> str:
    """A p-value as a sentence prints it: two significant digits, or "≤ p" when the test's raw p-value
    ``raw`` (default: ``p`` itself) is at its resampling ``floor`` (:func:`sign_flip_floor`): then ``p``
    (e.g. Holm's multiple of the floor) is a bound set by the number of resamples, not an estimate.
    ``relation``: "= p" for a value, so that "Holm p {text}" reads right either way."""
    raw = p if raw is None else raw
    bound = floor is not None and raw <= floor * (1 + 1e-9)
    return ("≤ " if bound else "= " if relation else "") + f"{p:.2g}"


def _mean(x, axis=-1):
    return np.mean(x, axis=axis)


def _untied(x, y=None):
    """The paired differences x - y (or x itself), ties (zeros) dropped."""
    d = np.asarray(x, dtype=float) if y is None else differences(x, y)
    return d[d != 0]


def wilcoxon(x: ArrayLike, y: ArrayLike | None = None) -> Test:
    """Test(W, p): two-sided Wilcoxon signed-rank test on paired differences, zeros dropped
    (:func:`scipy.stats.wilcoxon`); all ties give (0, 1)."""
    d = _untied(x, y)
    if len(d) == 0:
        return NO_EVIDENCE
    res = stats.wilcoxon(d)
    return Test(float(res.statistic), float(res.pvalue))


def sign_test(x: ArrayLike, y: ArrayLike | None = None) -> Test:
    """Test(number of positive differences, p): two-sided exact sign test, zeros dropped
    (:func:`scipy.stats.binomtest`); all ties give (0, 1)."""
    d = _untied(x, y)
    if len(d) == 0:
        return NO_EVIDENCE
    k = int((d > 0).sum())
    return Test(float(k), float(stats.binomtest(k, len(d)).pvalue))


# ----------------------------------------------------------------------------- survival


def restricted_mean(time: ArrayLike, event: ArrayLike, cap: float) -> float:
    """Restricted mean time to event: the area under the Kaplan-Meier survival curve
    (:func:`scipy.stats.ecdf`) from 0 to ``cap``. Without censoring before the cap it is
    mean(min(time, cap)); times past the cap are censored there.

    Args:
        time: per run, the time of its event or of its censoring.
        event: per run, whether ``time`` is an event (True) or a censoring.
        cap: the end of the area.

    Returns:
        The restricted mean, ``cap`` when no run has an event by the cap.
    """
    time, event = np.asarray(time, dtype=float), np.asarray(event, dtype=bool)
    event = event & (time <= cap)
    time = np.minimum(time, cap)
    if not event.any():
        return float(cap)  # the curve stays at 1 (censored runs are followed to the cap)
    sf = stats.ecdf(stats.CensoredData(uncensored=time[event], right=time[~event])).sf
    steps = np.r_[0.0, sf.quantiles]
    surv = np.r_[1.0, sf.probabilities]
    width = np.diff(np.r_[steps, cap])
    return float(np.sum(width * surv[: len(width)]))


def logrank(time: ArrayLike, event: ArrayLike, group: ArrayLike) -> Test:
    """Test(z, p): :func:`scipy.stats.logrank` of the ``group`` True runs against the others;
    z > 0 means the True group has more events (solves sooner) than expected."""
    time, event, group = np.asarray(time, float), np.asarray(event, bool), np.asarray(group, bool)
    if not event.any():
        return NO_EVIDENCE
    res = stats.logrank(_censored(time[group], event[group]), _censored(time[~group], event[~group]))
    return Test(float(res.statistic), float(res.pvalue))


def cumulative_incidence(time: ArrayLike, cause: ArrayLike, causes: Iterable[str], grid: ArrayLike) -> pd.DataFrame:
    """Competing risks: (len(grid) x len(causes)) frame of the cumulative incidence of each cause
    by each time of ``grid``: the share of runs that ended by that cause at or before it,
    Aalen-Johansen (:class:`statsmodels.duration.survfunc.CumIncidenceRight`), so runs censored
    early leave the risk set instead of counting as "not yet". ``cause`` holds, per run, the name
    of the cause that ended it at ``time``, or None for a run censored then (e.g. at the cap).

    Args:
        time: per run, the time it ended or was censored.
        cause: per run, the name of its cause, or None.
        causes: the names of the causes, in the frame's column order.
        grid: the times of the frame's rows.

    Returns:
        The incidences, indexed by ``grid`` (named "time"), one column per cause.
    """
    time, cause = np.asarray(time, dtype=float), np.asarray(cause, dtype=object)
    unknown = set(cause[cause != None]) - set(causes)  # noqa: E711 - elementwise
    if unknown:
        raise ValueError(f"cause(s) {sorted(unknown)} not among {list(causes)}")
    code = np.array([0 if c is None else list(causes).index(c) + 1 for c in cause])
    out = pd.DataFrame(0.0, index=pd.Index(grid, name="time"), columns=list(causes))
    if code.any():
        with np.errstate(divide="ignore", invalid="ignore"):  # its variance formula divides by n - d
            fit = CumIncidenceRight(time, code)
        for k, curve in enumerate(fit.cinc):
            at = np.searchsorted(fit.times, out.index.to_numpy(dtype=float), side="right") - 1
            out.iloc[:, k] = np.where(at >= 0, curve[np.maximum(at, 0)], 0.0)
    return out


def _censored(time, event):
    return stats.CensoredData(uncensored=time[event], right=time[~event])


def stratified_logrank(time: ArrayLike, event: ArrayLike, group: ArrayLike, strata: ArrayLike) -> Test:
    """Test(z, p): log-rank test of the ``group`` True runs against the others, stratified
    (e.g. by map): observed-minus-expected events of the True group and their hypergeometric
    variances are summed over every stratum and event time, z = sum(O - E) / sqrt(sum V).
    With one stratum this is :func:`scipy.stats.logrank` (which has no strata).

    Args:
        time, event: as for :func:`restricted_mean`.
        group: per run, True for the group tested against the others.
        strata: per run, the label of its stratum.

    Returns:
        The z statistic and its two-sided p-value; (0, 1) without any event or variance.
    """
    time, event, group = np.asarray(time, float), np.asarray(event, bool), np.asarray(group, bool)
    _, s = np.unique(np.asarray(strata), return_inverse=True)
    times = np.unique(time[event])
    if len(times) == 0:
        return NO_EVIDENCE
    at_risk_x, events_x = _risk_table(time, event, s, times, group)
    at_risk_y, events_y = _risk_table(time, event, s, times, ~group)
    n, d = at_risk_x + at_risk_y, events_x + events_y
    with np.errstate(divide="ignore", invalid="ignore"):
        expected = np.where(n > 0, at_risk_x * d / n, 0.0)
        var = np.where(n > 1, at_risk_x * at_risk_y * d * (n - d) / (n**2 * (n - 1)), 0.0)
    o_minus_e, v = float(np.sum(events_x - expected)), float(np.sum(var))
    if v == 0:
        return NO_EVIDENCE
    z = o_minus_e / np.sqrt(v)
    return Test(float(z), float(2 * stats.norm.sf(abs(z))))


def _risk_table(time, event, strata, times, mask):
    """(at risk, events), each (n_strata, n_times), of the runs in ``mask`` at each event time."""
    n_strata, n_t = strata.max() + 1, len(times)
    last = np.searchsorted(times, time[mask], side="right")  # at risk at times[:last]
    leave = np.bincount(strata[mask] * (n_t + 1) + last, minlength=n_strata * (n_t + 1))
    at_risk = np.cumsum(leave.reshape(n_strata, n_t + 1)[:, ::-1], axis=1)[:, ::-1][:, 1:]
    hit = event[mask]
    where = np.searchsorted(times, time[mask][hit])
    events = np.bincount(strata[mask][hit] * n_t + where, minlength=n_strata * n_t).reshape(n_strata, n_t)
    return at_risk.astype(float), events.astype(float)


# ----------------------------------------------------------------------------- multiplicity


def adjust(pvalues: Mapping[Hashable, float], family: Iterable[Hashable], method: str = "holm") -> pd.Series:
    """Adjusted p-values over exactly the tests named in ``family`` (each must be a key of
    ``pvalues``), by :func:`statsmodels.stats.multitest.multipletests` (Holm by default).

    Args:
        pvalues: the raw p-value of every test, by name.
        family: the names of the tests adjusted together.
        method: :func:`statsmodels.stats.multitest.multipletests`'s method.

    Returns:
        The adjusted p-values, indexed by ``family`` and named "{method} p".
    """
    family = list(family)
    if len(set(family)) != len(family):
        raise ValueError("family names a test twice")
    missing = [name for name in family if name not in pvalues]
    if missing:
        raise KeyError(f"no p-value for {missing}")
    p = np.array([pvalues[name] for name in family], dtype=float)
    if np.isnan(p).any():
        raise ValueError("a p-value in the family is NaN")
    return pd.Series(multipletests(p, method=method)[1], index=family, name=f"{method} p")
