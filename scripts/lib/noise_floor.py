#!/usr/bin/env python3
"""The analytic attitude floor of the paper's sensors, for the figure scripts.

Farrenkopf's steady state of the single-axis attitude + bias Kalman filter
(star tracker sigma_n every dt, gyro angle random walk sigma_v, bias random
walk sigma_u), as the RMS over the interval between updates: the value
ads_gateway::estimator::mekf::NoiseFloor::attitude_sigma_mean computes
(`cargo test -p ads-gateway --lib estimator::mekf -- --nocapture` prints it).

The defaults are paper.toml's: 0.33" at 1 Hz, 0.001" per 1/128-s increment,
1e-4"/s^1.5.
"""
import math


def attitude_floor_arcsec(sn=0.33, dt=1.0, sv=0.001 * math.sqrt(128.0), su=1e-4):
    s_u, s_v = su * dt**1.5 / sn, sv * dt**0.5 / sn
    g = s_u / 4 + 0.5 * math.sqrt(4 + s_v**2 + s_u**2 / 12)
    xi = g + math.sqrt(g * g - 1)
    k_t, k_b = 1 - xi**-2, -s_u / (xi * dt)
    s = sn * sn * xi * xi
    p_tt = sn * sn * (1 - xi**-2)
    p_bb = -su * su * dt / 2 - k_t * k_b * s / dt
    p_tb = k_b * s - k_t * k_b * s
    return math.sqrt(p_tt - dt * p_tb + dt * dt * p_bb / 3 + sv * sv * dt / 2 + su * su * dt**3 / 12)


if __name__ == "__main__":
    print(f"{attitude_floor_arcsec():.4f}")
