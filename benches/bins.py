"""What benches/success_bins.py and benches/safety_bins.py share: the Wilson 95% score
interval and the target's tumble rate of a runs.parquet row."""
import math

Z95 = 1.959963984540054


def wilson(k, n):
    """The Wilson 95% score interval (lower, upper) of k successes in n."""
    if n == 0:
        return math.nan, math.nan
    p, z = k / n, Z95
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def tumble(row):
    """|w_t| [rad/s] of a runs.parquet row, None where the scenario was not drawn."""
    if row["p_target_rate_rad_s_1"] is None:
        return None
    return math.sqrt(sum(row[f"p_target_rate_rad_s_{i}"] ** 2 for i in (1, 2, 3)))


def in_bin(w, lo, hi, last):
    """Whether w falls in [lo, hi), or [lo, hi] for the last bin."""
    return w is not None and (lo <= w < hi or (hi == last and w == hi))
