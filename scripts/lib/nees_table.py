#!/usr/bin/env python3
"""The NEES table rows of the figure scripts, from `ads-sim score --json`.

NEES of an estimator's own sigma (ADS_AttSigma*, ADS_BiasSigma*) per phase,
as ads-sim score reports it: the mean over the outputs on a fixed 30-s grid
(independent samples, see sim/src/nees.rs) and the chi-square(3n)/n 95 %
bounds, per seed and pooled over the seeds (Wilson-Hilferty quantiles), and
the mean (e/sigma)^2 per body axis against the chi-square(n)/n bounds.
"""
import math

PHASES = [("pre-cal", "pre_calibration"), ("post-cal", "post_calibration")]
CLASSES = [("attitude_astro", "attitude astro"), ("attitude_inertial", "attitude inertial"),
           ("bias_astro", "bias astro"), ("bias_inertial", "bias inertial")]


def bounds(n, dof=3.0):
    k, z = dof * n, 1.959964
    c = 2.0 / (9.0 * k)
    return [k * (1 - c + q * math.sqrt(c)) ** 3 / n for q in (-z, z)]


def header(seeds):
    return ("| NEES (30-s grid; 3 if consistent) | " + " | ".join(f"seed {s}" for s in seeds)
            + " | pooled, 95 % bounds | pooled per axis x, y, z (1 if consistent), 95 % bounds |\n"
            + "|---|" + "---|" * len(seeds) + "---|---|")


def rows(est, src, seeds):
    """The table's rows of estimator `est`, `src` the score JSON per seed."""
    for phase, key in PHASES:
        for cls, label in CLASSES:
            cells, total, n_total, axes = [], 0.0, 0, [0.0, 0.0, 0.0]
            for s in seeds:
                try:
                    f = src[s][key]["nees"][cls]
                except (KeyError, TypeError):
                    f = None
                if not f or f.get("mean") is None:
                    cells.append("n/a")
                    continue
                cells.append(f'{f["mean"]:.2f} (n {f["samples"]})')
                total += f["mean"] * f["samples"]
                n_total += f["samples"]
                for k, a in enumerate(f.get("mean_per_axis") or [float("nan")] * 3):
                    axes[k] += a * f["samples"]
            if n_total == 0:
                continue
            mean = total / n_total
            lo, hi = bounds(n_total)
            verdict = "inside" if lo <= mean <= hi else "OUTSIDE"
            lo1, hi1 = bounds(n_total, 1.0)
            per_axis = ", ".join(f"{a / n_total:.2f}" for a in axes)
            yield (f"| {est} {phase} {label} | " + " | ".join(cells)
                   + f" | {mean:.2f} of {n_total} in [{lo:.2f}, {hi:.2f}]: {verdict} | {per_axis} in [{lo1:.2f}, {hi1:.2f}] |")
