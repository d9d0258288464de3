"""The paper's section-4 statistics: factor analysis and Tukey's multiple comparison."""

import functools
import itertools
from dataclasses import dataclass

import numpy as np

from clapview.errors import ClapviewError


@dataclass(frozen=True)
class FactorSolution:
    eigenvalues: np.ndarray  # of the item correlation matrix, descending
    loadings: np.ndarray  # (items, factors), Kaiser-normalised varimax
    communalities: np.ndarray
    items: tuple  # item numbers kept (those with variance)


def factor_analysis(scores, items, n_factors=None):
    """Principal-axis factoring (communalities iterated from squared multiple
    correlations to convergence) with Kaiser-normalised varimax, via statsmodels.

    scores: (sheets, items). The factor count is the number of correlation-matrix
    eigenvalues >= 1 unless given.
    """
    from statsmodels.multivariate.factor import Factor
    from statsmodels.multivariate.factor_rotation import rotate_factors

    correlation = np.corrcoef(scores, rowvar=False)
    eigenvalues = np.sort(np.linalg.eigvalsh(correlation))[::-1]
    count = int(np.sum(eigenvalues >= 1.0)) if n_factors is None else n_factors
    if not 1 <= count < len(items):
        raise ClapviewError(f"{count} factors cannot be fitted to {len(items)} items")
    if len(scores) <= len(items):
        raise ClapviewError(f"factor analysis needs more sheets ({len(scores)}) than items "
                            f"({len(items)})")
    fitted = Factor(corr=correlation, n_factor=count, method="pa", smc=True,
                    nobs=len(scores)).fit(maxiter=1000, tol=1e-10)
    unrotated = np.asarray(fitted.loadings)
    communalities = np.sum(unrotated**2, axis=1)
    if count == 1:
        rotated = unrotated
    else:
        # Kaiser normalisation: rotate rows scaled to unit length, then scale back
        height = np.sqrt(communalities)[:, None]
        normalised, _ = rotate_factors(unrotated / height, "varimax")
        rotated = normalised * height
    # factors by the variance they take after rotation, largest first (the "first
    # factor" of the paper's rule; psych::fa orders them so too), each mostly positive
    rotated = rotated[:, np.argsort(-np.sum(rotated**2, axis=0), kind="stable")]
    rotated = rotated * np.where(rotated.sum(axis=0) < 0, -1.0, 1.0)
    return FactorSolution(eigenvalues, rotated, communalities, tuple(items))


@functools.lru_cache(maxsize=None)
def studentized_range_quantile(probability, means, df):
    """q(probability; means, df), by scipy (a numerical integral, slow: cached)."""
    from scipy.stats import studentized_range

    return float(studentized_range.ppf(probability, means, df))


def tukey_comparisons(matrix, conditions, alpha=0.01, method="wsd"):
    """Tukey's multiple comparison of the conditions (columns) of a participants x
    conditions matrix, with the within-participant error term.

    The error is the residual mean square of participants x conditions (no interaction),
    df = (n - 1)(k - 1). HSD's critical difference is q(1 - alpha; k, df) sqrt(MSE / n);
    WSD (Tukey's b) uses the mean of q for k and for r means, r the number of means the
    pair spans in rank order. Returns one dict per pair.
    """
    n, k = matrix.shape
    if n < 2 or k < 2:
        raise ClapviewError(f"a comparison needs at least two participants and two conditions "
                            f"(got {n} and {k})")
    grand = matrix.mean()
    residual = (matrix - matrix.mean(axis=1, keepdims=True)
                - matrix.mean(axis=0, keepdims=True) + grand)
    df = (n - 1) * (k - 1)
    mse = float(np.sum(residual**2) / df)
    means = matrix.mean(axis=0)
    rank = {c: r for r, c in enumerate(np.argsort(means, kind="stable"))}
    error = np.sqrt(mse / n)
    q_all = studentized_range_quantile(1 - alpha, k, df)
    comparisons = []
    for a, b in itertools.combinations(range(k), 2):
        steps = abs(rank[a] - rank[b]) + 1
        if method == "hsd":
            q = q_all
        elif method == "wsd":
            q = (q_all + studentized_range_quantile(1 - alpha, steps, df)) / 2
        else:
            raise ClapviewError(f"the comparison is wsd or hsd, not {method!r}")
        difference = float(means[a] - means[b])
        critical = float(q * error)
        comparisons.append({"a": conditions[a], "b": conditions[b], "diff": difference,
                            "critical": critical, "significant": abs(difference) > critical,
                            "steps": steps, "mse": mse, "df": df})
    return comparisons
