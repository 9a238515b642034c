"""Model-based characterisation of one unit's torque loop and the calibration of the pole pattern.

:func:`model_metrics` evaluates, on the continuous model (eq. 11 plant, TABLE I, the digital loop as
a delay, the HLCL hand-over as hold + delay), the quantities sec. III-B reports: step overshoot and
10-90 % rise time, chirp gain error and lag at 10 Hz, lowest gain below 10 Hz, and the normalised
spring impedance at 2 Hz. :func:`fig8a_impedance_parting_hz` is Fig. 8a's impedance parting of a
controller. :func:`calibrate_pole_pattern` sets the four numbers of
:func:`synth.nesm.controller.pole_pattern` from the paper's eF/E results (role ``calibrated``).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np
import scipy.optimize as spo
import scipy.signal as sps

from rehab_core.errors import ParameterError
from synth.nesm.controller import hlcl_reference_path, loop_delay_s, place_2p2z, pole_pattern
from synth.nesm.plant import Rfsea
from synth.nesm.transfer import identification_plant, identification_unit, impedance_parting_hz, table_i


class ModelMetrics(NamedTuple):
    step_overshoot_pct: float
    step_rise_time_s: float
    chirp_error_10hz_pct: float
    chirp_lag_10hz_deg: float
    chirp_min_gain_db_below_10hz: float
    impedance_2hz_db: float


def _pade(delay_s: float):
    return np.array([delay_s**2 / 12, -delay_s / 2, 1.0]), np.array([delay_s**2 / 12, delay_s / 2, 1.0])


def model_metrics(u: Rfsea, pattern, *, llcl_hz: float, hlcl_hz: float, transport_periods: float) -> ModelMetrics:
    """Sec. III-B quantities of the unit's loop on the model (no noise, no saturation)."""
    ctrl = place_2p2z(u, pole_pattern(*pattern))
    p = identification_plant(u)
    delay = 1.5 / llcl_hz
    dn, dd = _pade(delay)
    ln = np.polymul(np.polymul(ctrl.tf.num, p.num), dn)
    ld = np.polymul(np.polymul(ctrl.tf.den, p.den), dd)
    cl_den = np.polyadd(ld, ln)
    if np.any(np.real(np.roots(cl_den)) >= 0):
        raise ParameterError(f"{u.name}: closed loop unstable with pattern {pattern}")
    t = np.linspace(0.0, 0.5, 5001)
    _, y = sps.step(sps.lti(ln, cl_den), T=t)
    y_ss = y[-1]
    overshoot = (y.max() / y_ss - 1.0) * 100.0
    rise = t[np.argmax(y >= 0.9 * y_ss)] - t[np.argmax(y >= 0.1 * y_ss)]
    f = np.geomspace(0.01, 10.0, 400)
    ti = table_i(u, ctrl, f, loop_delay_s=delay)
    h = ti.tracking_spring * hlcl_reference_path(f, hlcl_hz=hlcl_hz, transport_periods=transport_periods)
    imp = table_i(u, ctrl, [2.0], loop_delay_s=delay).impedance_spring[0]
    return ModelMetrics(float(overshoot), float(rise), float(abs(1 - abs(h[-1])) * 100),
                        float(-np.degrees(np.angle(h[-1]))), float(20 * np.log10(np.abs(h).min())),
                        float(20 * np.log10(abs(imp) / u.k_s)))


def plant_damping_ratio(u: Rfsea) -> float:
    """Damping ratio of eq. 11's mode: ``(N + 1)^2 B_F / (2 sqrt(N^2 I_M K_s))``."""
    j, b, k = identification_plant(u).den
    return float(b / (2.0 * np.sqrt(j * k)))


FIG8A_FREQ_HZ = np.geomspace(0.1, 100.0, 3000)


def fig8a_impedance_parting_hz(u: Rfsea, ctrl, *, llcl_hz: float, reading: str = "normalised",
                               with_delay: bool = True) -> float:
    """Fig. 8a's impedance parting of ``ctrl`` (TABLE I on the identification model of eq. 11, 0.1-100 Hz,
    the LLCL's 1.5 ms delay unless ``with_delay=False``). ``reading``: ``"normalised"`` (the difference of
    the two K_s-normalised amplitudes reaches 0.1), ``"relative"`` (10 % of ``|Z_s|``) or ``"vector"``
    (complex difference, 10 % of ``|Z_s|``); see :func:`synth.nesm.transfer.impedance_parting_hz`."""
    if reading not in ("normalised", "relative", "vector"):
        raise ParameterError(f"Fig. 8a impedance parting: unknown reading {reading!r}")
    delay = loop_delay_s(llcl_hz=llcl_hz) if with_delay else 0.0
    t = table_i(identification_unit(u), ctrl, FIG8A_FREQ_HZ, loop_delay_s=delay)
    k_s = u.k_s if reading == "normalised" else None
    return impedance_parting_hz(FIG8A_FREQ_HZ, t.impedance_spring, t.impedance_output, k_s=k_s,
                                vector=reading == "vector")


CALIBRATION_SCALE = {"step_overshoot_pct": 1.0, "chirp_error_10hz_pct": 1.0, "chirp_lag_10hz_deg": 2.0,
                     "impedance_2hz_db": 1.0, "impedance_10pct_hz": 1.0}


def calibrate_pole_pattern(u: Rfsea, targets: dict, start, *, llcl_hz: float, hlcl_hz: float,
                           transport_periods: float, metrics=None, zeta_min: float | None = None,
                           bands: dict | None = None, parting_reading: str = "normalised") -> tuple[np.ndarray, ModelMetrics]:
    """Nelder-Mead on the pattern ``(zeta1, f1_hz, zeta2, f2_hz)`` to the targets (any of
    ``step_overshoot_pct, chirp_error_10hz_pct, chirp_lag_10hz_deg, impedance_2hz_db`` and
    ``impedance_10pct_hz``, Fig. 8a's parting by :func:`fig8a_impedance_parting_hz`), on
    ``metrics`` (default :func:`simulated_metrics`, the loop as simulated; :func:`model_metrics`
    is the continuous approximation). No pole pair may have a damping ratio below ``zeta_min``,
    by default the damping of the open-loop spring / reflected-inertia mode of eq. 11
    (:func:`plant_damping_ratio`): the controller must not make that mode ring more than the bare
    actuator does. ``bands`` (same keys, optional): a target then costs only what it misses by beyond
    its band (a dead zone), so the search asks how close the others can come while those stay inside.
    ``parting_reading``: the reading of the parting target (the fifth round used ``"relative"``)."""
    if zeta_min is None:
        zeta_min = plant_damping_ratio(u)
    model_metrics = simulated_metrics if metrics is None else metrics
    bands = bands or {}

    def cost(x):
        if np.min(x) <= 0.02 or x[0] < zeta_min or x[2] < zeta_min:
            return 1e9
        try:
            m = model_metrics(u, x, llcl_hz=llcl_hz, hlcl_hz=hlcl_hz, transport_periods=transport_periods)._asdict()
            if "impedance_10pct_hz" in targets:
                m["impedance_10pct_hz"] = fig8a_impedance_parting_hz(u, place_2p2z(u, pole_pattern(*x)), llcl_hz=llcl_hz,
                                                                     reading=parting_reading)
        except ParameterError:
            return 1e9
        miss = {k: max(0.0, abs(m[k] - v) - bands.get(k, 0.0)) / CALIBRATION_SCALE[k] for k, v in targets.items()}
        return sum(d**2 for d in miss.values()) if np.all(np.isfinite(list(miss.values()))) else 1e9

    res = spo.minimize(cost, np.asarray(start, float), method="Nelder-Mead",
                       options={"maxiter": 4000, "xatol": 1e-5, "fatol": 1e-8})
    return res.x, model_metrics(u, res.x, llcl_hz=llcl_hz, hlcl_hz=hlcl_hz, transport_periods=transport_periods)


def discrete_loop_response(u: Rfsea, ctrl, freq_hz, *, llcl_hz: float):
    """Tracking ``tau / tau_ref`` and spring impedance ``tau / theta_o`` of the simulated 1 kHz loop
    (ZOH plant of eqs. 1-2, parallel-form controller, one period of computation delay), complex."""
    from synth.nesm.controller import parallel_form, parallel_response
    from synth.nesm.simulate import discrete_plant

    ad, bd, _, _ = discrete_plant(u, 1.0 / llcl_hz)
    f = np.atleast_1d(np.asarray(freq_hz, float))
    z = np.exp(2j * np.pi * f / llcl_hz)
    cz = parallel_response(parallel_form(ctrl, fs_hz=llcl_hz), f)
    cy = np.array([-u.k_s, 0.0])
    track, imp = [], []
    for zi, ci, fi in zip(z, cz, f):
        res = np.linalg.solve(zi * np.eye(2) - ad, bd)
        hp = cy @ res[:, 0]
        w = 2j * np.pi * fi
        hth = cy @ res[:, 1:] @ np.array([1.0, w, w * w])
        loop = ci * hp / zi
        track.append(loop / (1 + loop))
        imp.append(hth / (1 + loop))
    return np.array(track), np.array(imp)


def simulated_metrics(u: Rfsea, pattern, *, llcl_hz: float, hlcl_hz: float, transport_periods: float,
                      step_amplitudes_n_m=(2.0, 3.0, 4.0, 5.0)) -> ModelMetrics:
    """:class:`ModelMetrics` of the loop as the simulator runs it: the step through
    :func:`synth.nesm.simulate.simulate_unit` (current clip included, no sensor noise; the mean
    normalised response over the protocol's amplitudes, up and down), the chirp and
    impedance numbers from :func:`discrete_loop_response`."""
    from synth.nesm.simulate import simulate_unit

    ctrl = place_2p2z(u, pole_pattern(*pattern))
    n0, n = 100, 700
    ys = []
    for a in step_amplitudes_n_m:  # each amplitude up and down, averaged as sec. III-B.1 averages
        for sign in (1.0, -1.0):
            ref = np.zeros(n)
            ref[n0:] = sign * a
            res = simulate_unit(u, ref, rng=np.random.default_rng(0), controller=ctrl, noise_scale=0.0)
            ys.append(res.tau_spring_n_m[n0:] / (sign * a))
    y = np.mean(ys, axis=0)
    final = float(np.mean(y[2 * y.size // 3:]))
    if not np.isfinite(final) or final <= 0:
        raise ParameterError(f"{u.name}: step does not settle with pattern {pattern}")
    rise = (np.argmax(y >= 0.9 * final) - np.argmax(y >= 0.1 * final)) / llcl_hz
    f = np.geomspace(0.01, 10.0, 300)
    track, _ = discrete_loop_response(u, ctrl, f, llcl_hz=llcl_hz)
    # against the command as the HLCL logs it (held at its rate): only the transport delay remains
    h = track * np.exp(-2j * np.pi * f * transport_periods / hlcl_hz)
    _, imp = discrete_loop_response(u, ctrl, [2.0], llcl_hz=llcl_hz)
    return ModelMetrics(float((y.max() / final - 1) * 100), float(rise), float(abs(1 - abs(h[-1])) * 100),
                        float(-np.degrees(np.angle(h[-1]))), float(20 * np.log10(np.abs(h).min())),
                        float(20 * np.log10(abs(imp[0]) / u.k_s)))


def sine_peak_current_a(u: Rfsea, freq_hz, *, amplitude_n_m: float = 1.0, cycles: float = 6.0,
                        llcl_hz: float = 1000.0) -> np.ndarray:
    """Peak motor current (A) the simulated loop demands for a torque sine of ``amplitude_n_m`` at each
    frequency, output locked, no sensor noise, the driver's clip lifted (so the demand, not the limit, is
    read). The command goes through the 100 Hz HLCL hand-over as in the recordings: its 10 ms steps
    times the controller's proportional gain dominate the current near 10 Hz, which the continuous
    ``C (tau_d - tau)`` of the smooth sine leaves out. Shape (n_freq,); the first two cycles are settling."""
    from synth.nesm.simulate import simulate_unit

    free = dataclasses.replace(u, i_max_a=np.inf)
    out = []
    for f in np.atleast_1d(np.asarray(freq_hz, float)):
        n = int(np.ceil((cycles + 2.0) / f * llcl_hz))
        t = np.arange(n) / llcl_hz
        res = simulate_unit(free, amplitude_n_m * np.sin(2 * np.pi * f * t), rng=np.random.default_rng(0),
                            llcl_hz=llcl_hz, noise_scale=0.0)
        out.append(float(np.max(np.abs(res.current_a[t >= 2.0 / f]))))
    return np.array(out)

