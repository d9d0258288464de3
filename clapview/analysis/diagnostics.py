"""What a reviewer asks beside a factor analysis: whether the correlations suit one (KMO,
Bartlett's sphericity test), how many factors the data hold beyond the eigenvalue >= 1
rule (Horn's parallel analysis), and, beside the paper's pairwise tests, a one-way
repeated-measures ANOVA with a sphericity correction."""

import warnings

import numpy as np

PARALLEL_ITERATIONS = 500
PARALLEL_SEED = 15  # the issue that asked for it: the same random sets every run


def kmo(correlation):
    """Kaiser-Meyer-Olkin sampling adequacy (Kaiser 1970; Kaiser and Rice 1974): how
    small the partial correlations are beside the correlations. Returns (overall, per
    item), as psych::KMO."""
    precision = np.linalg.inv(correlation)
    scale = np.sqrt(np.diag(precision))
    partial = -precision / np.outer(scale, scale)
    off = ~np.eye(len(correlation), dtype=bool)
    r2 = np.where(off, correlation**2, 0.0)
    a2 = np.where(off, partial**2, 0.0)
    per_item = r2.sum(axis=0) / (r2.sum(axis=0) + a2.sum(axis=0))
    return float(r2.sum() / (r2.sum() + a2.sum())), per_item


def bartlett(correlation, n):
    """Bartlett's (1951) test that the correlation matrix is the identity:
    chi2 = -(n - 1 - (2p + 5) / 6) ln|R| on p(p - 1) / 2 degrees of freedom."""
    from scipy.stats import chi2

    p = len(correlation)
    _, log_det = np.linalg.slogdet(correlation)
    statistic = -(n - 1 - (2 * p + 5) / 6) * log_det
    df = p * (p - 1) // 2
    return {"chi2": float(statistic), "df": df, "p": float(chi2.sf(statistic, df))}


def parallel_analysis(n, p, observed, iterations=PARALLEL_ITERATIONS, seed=PARALLEL_SEED):
    """Horn's (1965) parallel analysis: the eigenvalues of correlation matrices of n x p
    normal random data, averaged over `iterations` seeded sets (with their 95th
    percentile), and the factor count it suggests: the leading observed eigenvalues that
    exceed the random mean."""
    rng = np.random.default_rng(seed)
    random = np.empty((iterations, p))
    for k in range(iterations):
        data = rng.standard_normal((n, p))
        random[k] = np.sort(np.linalg.eigvalsh(np.corrcoef(data, rowvar=False)))[::-1]
    mean = random.mean(axis=0)
    above = np.asarray(observed) > mean
    count = int(np.argmin(above)) if not above.all() else p
    return {"random_mean": [float(v) for v in mean],
            "random_95": [float(v) for v in np.percentile(random, 95, axis=0)],
            "n_factors": count, "iterations": iterations, "seed": seed}


def rm_anova(matrix, conditions):
    """One-way repeated-measures ANOVA of a participants x conditions matrix, with
    Mauchly's test and the Greenhouse-Geisser correction, by pingouin (statsmodels'
    AnovaRM has no sphericity correction). None where every score is the same."""
    import pandas as pd
    import pingouin

    if np.ptp(matrix) == 0:
        return None
    frame = pd.DataFrame([(p, c, matrix[p, j]) for p in range(matrix.shape[0])
                          for j, c in enumerate(conditions)],
                         columns=["participant", "condition", "score"])
    with warnings.catch_warnings():  # pingouin 0.7 on pandas 3: a deprecated dropna keyword
        warnings.simplefilter("ignore", FutureWarning)
        warnings.simplefilter("ignore", DeprecationWarning)
        table = pingouin.rm_anova(frame, dv="score", within="condition",
                                  subject="participant", correction=True, detailed=False)
    row = table.iloc[0]

    def number(name):
        value = row.get(name, np.nan)
        return None if value is None or not np.isfinite(value) else float(value)

    # Mauchly's test needs the k - 1 contrasts' covariance to be of full rank, so at least
    # as many participants as conditions: with fewer (experiment 1: 9 participants, 10
    # conditions) W is 0 and its p meaningless, so neither is given
    testable = matrix.shape[0] >= matrix.shape[1]
    return {"F": number("F"), "df1": int(row["ddof1"]), "df2": int(row["ddof2"]),
            "p": number("p_unc"), "epsilon_gg": number("eps"), "p_gg": number("p_GG_corr"),
            "mauchly_w": number("W_spher") if testable else None,
            "mauchly_p": number("p_spher") if testable else None}
