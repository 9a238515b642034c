"""Nonlinear adaptive compliance controller (Pilastro, Oboe & Shimono 2016, eqs. 1-13).

An N-axis PD assistance whose stiffness at the end-effector position comes from a map per axis,
each a weighted sum of P Gaussian radial basis functions (RBFs) on a grid of the workspace. The
Gaussian heights ``a`` adapt to the absolute tracking error (eq. 11): a forgetting term decays the
stiffness near the hand with time constant ``tau``, an error term raises it where errors are made.

Shapes: positions ``x_m`` are ``(N,)`` (one sample) or ``(n_samples, N)``; the heights are held as
``heights`` of shape ``(N, P)``, i.e. the paper's NP vector ``a`` (eq. 3) reshaped row per axis.
RBF index ``i = iy * grid_n + ix`` (x fastest), centres at the centres of the grid squares.

The numpy functions here are the reference (pure, no mutation); the ``_nb`` kernels are the same
arithmetic compiled with numba for the 1 kHz loop (:mod:`synth.adaptive.simulate`), and the tests
compare the two.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from synth.adaptive.params import load_controller_params, load_plant_params


@dataclass(frozen=True)
class ControllerConfig:
    """Fixed parameters of the adaptive compliance controller.

    Attributes
    ----------
    centers_m : ndarray, shape (P, 2)
        RBF centres mu_i (eq. 5), the centres of the grid squares.
    width_m : float
        Gaussian sigma; Sigma = width_m**2 * I (eq. 5).
    normalising_gain_m2 : float
        c of eq. 5, chosen so that max over the workspace of sum_i g_i is 1 (eq. 6).
    tau_s : float
        Forgetting time constant of eq. 11.
    k_n_per_m2_s : float
        Error sensitivity k of eq. 11.
    alpha0_n_per_m : float
        Initial height alpha0 of eq. 12.
    damping_factor : float
        xi of eq. 2.
    mass_kg : ndarray, shape (N,)
        Axis masses used in eq. 2 (kd = 2 xi sqrt(m kp)).
    dt_s : float
        Control period (eq. 11 is discretised with forward Euler at this step).
    workspace_m : tuple of float
        (x extent, y extent), the workspace is [0, x] x [0, y].
    gg_floor : float
        Guard on (Y Y^T)^-1 of eq. 11.
    a_min_n_per_m : float
        Floor of the heights (A3: a >= a_min > 0), enforced by clipping after each update.
    """

    centers_m: np.ndarray
    width_m: float
    normalising_gain_m2: float
    tau_s: float
    k_n_per_m2_s: float
    alpha0_n_per_m: float
    damping_factor: float
    mass_kg: np.ndarray
    dt_s: float
    workspace_m: tuple[float, float]
    gg_floor: float = 1e-12
    a_min_n_per_m: float = 0.0

    @property
    def n_rbf(self) -> int:
        return int(self.centers_m.shape[0])

    @property
    def peak_activation(self) -> float:
        """Height of one Gaussian at its centre, c / (2 pi sigma^2) (eq. 5 with Sigma = sigma^2 I)."""
        return self.normalising_gain_m2 / (2.0 * math.pi * self.width_m**2)

    def to_dict(self) -> dict:
        return {"centers_m": self.centers_m.tolist(), "width_m": self.width_m,
                "normalising_gain_m2": self.normalising_gain_m2, "tau_s": self.tau_s,
                "k_n_per_m2_s": self.k_n_per_m2_s, "alpha0_n_per_m": self.alpha0_n_per_m,
                "damping_factor": self.damping_factor, "mass_kg": self.mass_kg.tolist(), "dt_s": self.dt_s,
                "workspace_m": list(self.workspace_m), "a_min_n_per_m": self.a_min_n_per_m, "rbf_index": "i = iy * grid_n + ix (x fastest)"}


def rbf_centers(workspace_x_m: float, workspace_y_m: float, grid_n: int) -> np.ndarray:
    """Centres mu_i of the ``grid_n x grid_n`` equal squares of the workspace (paper sec. 3, Fig. 8).

    Returns
    -------
    centers_m : ndarray, shape (grid_n**2, 2)
        Row ``i = iy * grid_n + ix``.
    """
    cx = (np.arange(grid_n) + 0.5) * workspace_x_m / grid_n
    cy = (np.arange(grid_n) + 0.5) * workspace_y_m / grid_n
    xx, yy = np.meshgrid(cx, cy)  # yy rows, xx columns: x fastest when flattened
    return np.column_stack([xx.ravel(), yy.ravel()])


def _gaussian_sum(points_m: np.ndarray, centers_m: np.ndarray, width_m: float) -> np.ndarray:
    d2 = ((points_m[:, None, :] - centers_m[None, :, :]) ** 2).sum(axis=-1)
    return np.exp(-0.5 * d2 / width_m**2).sum(axis=1)


def rbf_normalising_gain(centers_m: np.ndarray, width_m: float, workspace_m: tuple[float, float],
                         *, grid_points: int = 201) -> float:
    """The gain c of eq. 5 that makes max over the workspace of sum_i g_i equal to 1 (eq. 6).

    The maximum of the unnormalised sum is found on a ``grid_points``-square grid, then refined with
    a bounded local search from the best grid points, so that eq. 6 holds everywhere, not only on
    the grid.

    Returns
    -------
    c : float, in m^2 (g_i is dimensionless)
    """
    c = np.ascontiguousarray(centers_m, dtype=float)
    return _normalising_gain_cached(c.tobytes(), c.shape, float(width_m), (float(workspace_m[0]), float(workspace_m[1])),
                                    int(grid_points))


@functools.lru_cache(maxsize=8)
def _normalising_gain_cached(centers_bytes: bytes, shape: tuple, width_m: float, workspace_m: tuple[float, float],
                             grid_points: int) -> float:
    """:func:`rbf_normalising_gain` on hashable arguments (eight local searches: computed once per layout)."""
    from scipy.optimize import minimize

    centers_m = np.frombuffer(centers_bytes, dtype=float).reshape(shape)
    xs = np.linspace(0.0, workspace_m[0], grid_points)
    ys = np.linspace(0.0, workspace_m[1], grid_points)
    xx, yy = np.meshgrid(xs, ys)
    pts = np.column_stack([xx.ravel(), yy.ravel()])
    s = _gaussian_sum(pts, centers_m, width_m)
    best = float(s.max())
    bounds = [(0.0, workspace_m[0]), (0.0, workspace_m[1])]
    for start in pts[np.argsort(s)[-8:]]:
        res = minimize(lambda p: -_gaussian_sum(p[None, :], centers_m, width_m)[0], start, bounds=bounds,
                       method="L-BFGS-B", options={"ftol": 1e-15, "gtol": 1e-12})
        best = max(best, -float(res.fun))
    # sum g_i = c / (2 pi sigma^2) * unnormalised sum; the last factor keeps eq. 6 strict in floating point
    return 2.0 * math.pi * width_m**2 / best * (1.0 - 1e-12)


def make_controller_config(*, params: dict | None = None, plant: dict | None = None) -> ControllerConfig:
    """The controller of the paper with the parameters of ``data/params/adaptive``.

    ``params`` / ``plant`` override :func:`load_controller_params` / :func:`load_plant_params`.
    """
    p = load_controller_params() if params is None else params
    q = load_plant_params() if plant is None else plant
    workspace = (q["workspace_x_m"], q["workspace_y_m"])
    grid_n = int(p["grid_n"])
    centers = rbf_centers(workspace[0], workspace[1], grid_n)
    width = p["rbf_width_cells"] * workspace[0] / grid_n
    return ControllerConfig(
        centers_m=centers, width_m=width, normalising_gain_m2=rbf_normalising_gain(centers, width, workspace),
        tau_s=p["tau_s"], k_n_per_m2_s=p["k_n_per_m2_s"], alpha0_n_per_m=p["alpha0_n_per_m"],
        damping_factor=p["damping_factor"], mass_kg=np.array([q["moving_mass_x_kg"], q["moving_mass_y_kg"]]),
        dt_s=q["control_period_s"], workspace_m=workspace, gg_floor=p["gg_floor"],
        a_min_n_per_m=p["a_min_n_per_m"])


# ------------------------------------------------------------------------------------------- numpy core

def rbf_activations(x_m: np.ndarray, centers_m: np.ndarray, width_m: float, *,
                    normalising_gain_m2: float) -> np.ndarray:
    """Gaussian weights g_i(x) of eq. 5 with Sigma = width_m**2 I.

    g_i = c / (2 pi sqrt(det Sigma)) exp(-1/2 (x - mu_i)^T Sigma^-1 (x - mu_i)).

    Parameters
    ----------
    x_m : ndarray, shape (2,) or (n_samples, 2)
    centers_m : ndarray, shape (P, 2)
    width_m : float
    normalising_gain_m2 : float
        c of eq. 5 (see :func:`rbf_normalising_gain`, eq. 6).

    Returns
    -------
    g : ndarray, shape (P,) or (n_samples, P)
    """
    x = np.asarray(x_m, dtype=float)
    d2 = ((x[..., None, :] - centers_m) ** 2).sum(axis=-1)
    return normalising_gain_m2 / (2.0 * math.pi * width_m**2) * np.exp(-0.5 * d2 / width_m**2)


def gaussian_weight_matrix(g: np.ndarray, n_axes: int) -> np.ndarray:
    """Y(x) of eq. 4: the N x NP block-diagonal matrix with the row g_1..g_P in each block.

    Parameters
    ----------
    g : ndarray, shape (P,)
    n_axes : int

    Returns
    -------
    Y : ndarray, shape (n_axes, n_axes * P)
    """
    return np.kron(np.eye(n_axes), np.asarray(g, dtype=float)[None, :])


def initial_heights(n_axes: int, n_rbf: int, alpha0_n_per_m: float) -> np.ndarray:
    """a(0) = alpha0 [1 ... 1]^T (eq. 12), as an array of shape (n_axes, n_rbf)."""
    return np.full((n_axes, n_rbf), float(alpha0_n_per_m))


def stiffness_map(x_m: np.ndarray, heights_n_per_m: np.ndarray, centers_m: np.ndarray, width_m: float, *,
                  normalising_gain_m2: float) -> np.ndarray:
    """Proportional gains k_p(x) = Y(x) a (eqs. 1, 13), one per axis.

    Parameters
    ----------
    x_m : ndarray, shape (2,) or (n_samples, 2)
    heights_n_per_m : ndarray, shape (N, P)
    centers_m, width_m, normalising_gain_m2 : see :func:`rbf_activations`

    Returns
    -------
    kp_n_per_m : ndarray, shape (N,) or (n_samples, N)
    """
    g = rbf_activations(x_m, centers_m, width_m, normalising_gain_m2=normalising_gain_m2)
    return g @ np.asarray(heights_n_per_m, dtype=float).T


def derivative_gains(kp_n_per_m: np.ndarray, mass_kg: np.ndarray, damping_factor: float) -> np.ndarray:
    """k_d at a constant damping factor (eq. 2): k_d,i = 2 xi sqrt(m_i k_p,i).

    The paper writes eq. 2 per unit mass; the axis mass makes xi the damping ratio of the axis
    under its virtual spring.

    Returns
    -------
    kd_n_s_per_m : ndarray, same shape as ``kp_n_per_m``
    """
    return 2.0 * damping_factor * np.sqrt(np.asarray(mass_kg) * np.maximum(kp_n_per_m, 0.0))


def assistive_force(kp_n_per_m: np.ndarray, kd_n_s_per_m: np.ndarray, error_m: np.ndarray,
                    error_velocity_m_per_s: np.ndarray) -> np.ndarray:
    """f_c = K_p(x) x~ + K_d(x) dx~/dt with diagonal K_p, K_d (eqs. 8-10), x~ = r - x."""
    return kp_n_per_m * error_m + kd_n_s_per_m * error_velocity_m_per_s


def heights_rate(heights_n_per_m: np.ndarray, g: np.ndarray, error_m: np.ndarray, *, tau_s: float,
                 k_n_per_m2_s: float, gg_floor: float = 1e-12) -> np.ndarray:
    """da/dt of the update law (eq. 11), reshaped (N, P).

    da/dt = -1/tau Y^T (Y Y^T)^-1 Y a + k Y^T |x~|. With Y of eq. 4, Y Y^T = (g.g) I, so per axis n:
    da_n/dt = -1/tau g (g . a_n) / (g . g) + k g |x~_n|.
    """
    a = np.asarray(heights_n_per_m, dtype=float)
    gg = max(float(g @ g), gg_floor)
    return -(1.0 / tau_s) * np.outer(a @ g / gg, g) + k_n_per_m2_s * np.outer(np.abs(error_m), g)


def update_heights(heights_n_per_m: np.ndarray, g: np.ndarray, error_m: np.ndarray, *, dt_s: float,
                   tau_s: float, k_n_per_m2_s: float, gg_floor: float = 1e-12,
                   a_min_n_per_m: float = 0.0) -> np.ndarray:
    """One control period of the update law (eq. 11), discretised with forward Euler at ``dt_s``.

    a[k+1] = max(a_min, a[k] + dt (-1/tau Y^T (Y Y^T)^-1 Y a[k] + k Y^T |x~[k]|)) element-wise.

    The clipping keeps assumption A3 (a >= a_min > 0): without it the projection term
    Y^T (Y Y^T)^-1 Y a, which removes from every height in proportion to k_p at the hand (not to
    the height itself), drives low heights next to high ones below zero, and k_p can turn negative
    (a spring pushing away from the target). Clipping, not projection onto a set: each height is
    set to the floor when the Euler step would take it below.

    Parameters
    ----------
    heights_n_per_m : ndarray, shape (N, P)
        a[k] (not modified).
    g : ndarray, shape (P,)
        Gaussian weights at the current end-effector position (eq. 5).
    error_m : ndarray, shape (N,)
        x~ = r - x.

    Returns
    -------
    heights_n_per_m : ndarray, shape (N, P)
        a[k+1].
    """
    new = heights_n_per_m + dt_s * heights_rate(heights_n_per_m, g, error_m, tau_s=tau_s,
                                                k_n_per_m2_s=k_n_per_m2_s, gg_floor=gg_floor)
    return np.maximum(new, a_min_n_per_m)


# ------------------------------------------------------------------------------------------ numba kernels

@njit(cache=True, error_model="numpy")
def rbf_activations_nb(x_m, y_m, centers_m, width_m, normalising_gain_m2, g_out):
    """Compiled eq. 5 at one position, written into ``g_out`` (shape (P,))."""
    peak = normalising_gain_m2 / (2.0 * math.pi * width_m * width_m)
    inv = 0.5 / (width_m * width_m)
    for i in range(centers_m.shape[0]):
        dx = x_m - centers_m[i, 0]
        dy = y_m - centers_m[i, 1]
        g_out[i] = peak * math.exp(-(dx * dx + dy * dy) * inv)


@njit(cache=True, error_model="numpy")
def controller_step_nb(pos_m, vel_m_per_s, ref_m, ref_vel_m_per_s, heights, centers_m, width_m,
                       normalising_gain_m2, tau_s, k_n_per_m2_s, damping_factor, mass_kg, dt_s, gg_floor,
                       a_min, g_work, kp_out, force_out):
    """One 1 kHz controller period: eqs. 5, 13, 2, 8, then eq. 11 (Euler, heights clipped at ``a_min``,
    A3) updating ``heights`` in place.

    Parameters
    ----------
    pos_m, vel_m_per_s : ndarray, shape (N,)
        Measured position and velocity estimate.
    ref_m, ref_vel_m_per_s : ndarray, shape (N,)
        Target r and dr/dt.
    heights : ndarray, shape (N, P)
        a[k] on entry, a[k+1] on return.
    g_work : ndarray, shape (P,)
        Work array (the Gaussian weights on return).
    kp_out, force_out : ndarray, shape (N,)
        k_p(x, t) (eq. 13, with a[k]) and f_c (eq. 8) on return.
    """
    # eq. 5 at the hand, with g . g and k_p of both axes (eq. 13) summed in the same pass: three
    # independent sums, each in index order as one sum after the other would add them (same values)
    n_rbf = heights.shape[1]
    peak = normalising_gain_m2 / (2.0 * math.pi * width_m * width_m)
    inv = 0.5 / (width_m * width_m)
    gg = 0.0
    kp0 = 0.0
    kp1 = 0.0
    for i in range(n_rbf):
        dx = pos_m[0] - centers_m[i, 0]
        dy = pos_m[1] - centers_m[i, 1]
        gi = peak * math.exp(-(dx * dx + dy * dy) * inv)
        g_work[i] = gi
        gg += gi * gi
        kp0 += gi * heights[0, i]
        kp1 += gi * heights[1, i]
    if gg < gg_floor:
        gg = gg_floor
    for n in range(2):
        kp = kp0 if n == 0 else kp1
        kd = 2.0 * damping_factor * math.sqrt(mass_kg[n] * max(kp, 0.0))
        err = ref_m[n] - pos_m[n]
        kp_out[n] = kp
        force_out[n] = kp * err + kd * (ref_vel_m_per_s[n] - vel_m_per_s[n])
        forget = kp / gg / tau_s
        grow = k_n_per_m2_s * abs(err)
        for i in range(n_rbf):
            h = heights[n, i] + dt_s * (grow - forget) * g_work[i]
            heights[n, i] = h if h > a_min else a_min
