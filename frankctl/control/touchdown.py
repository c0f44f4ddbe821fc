"""Raibert-like touch-down angle law, paper eq. 6."""
from numba import njit


@njit(cache=True, inline="always")  # hot and small: no call overhead
def theta_td_raibert(theta0, K, xdot_r, xdot_hip, theta_min, theta_max):
    """theta_TD = theta0 + K*(xdot_r - xdot_hip) [rad], clipped to the leg's safe range."""
    th = theta0 + K * (xdot_r - xdot_hip)
    return min(max(th, theta_min), theta_max)
