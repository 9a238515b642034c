"""Physics of the NESM-gamma simulator (Pan et al. 2022): eqs. 1-3, 5-11, TABLE I, controller.

Reference values: the transfer functions of eq. 3 are checked against the state-space model that
:func:`synth.nesm.plant.solve_eq1` builds numerically from the six equations (1) (an independent
route: no elimination by hand); the static gain N + 1 is the harmonic drive's ratio with the
circular spline as output; gravity compensation against the gradient of the potential energy.
"""

import dataclasses

import numpy as np
import pytest

from synth.nesm.controller import (closed_loop_poles, discrete_response, discretise, parallel_form, parallel_response,
                                   place_2p2z, pole_pattern, saturate_current)
from synth.nesm.kinematics import (carrier_and_ring, frames, frames_path, gravity_compensation,
                                   gravity_compensation_path, load_chain, potential_energy, sea_angles,
                                   transmission_ratio)
from synth.nesm.plant import load_units, state_space
from synth.nesm.simulate import simulate_unit
from synth.nesm.transfer import (g_oq, g_os, g_sm, g_sq, identification_plant, identification_unit, impedance_parting_hz,
                                 parting_frequency_hz, table_i)

UNITS = load_units()
S = 2j * np.pi * np.array([0.1, 1.0, 5.0, 20.0, 80.0])


def _ss_response(u, s):
    ss = state_space(u)
    out = []
    for si in s:
        x = np.linalg.solve(si * np.eye(2) - ss.a, ss.b)
        y = ss.c @ x + ss.d
        w = np.array([1.0, si, si * si])  # theta_o, dtheta_o, ddtheta_o for a unit theta_o
        out.append((x[0, 0], x[0, 1:] @ w, y[1, 0], y[1, 1:] @ w))
    return np.array(out)


@pytest.mark.parametrize("joint", list(UNITS))
def test_eq3_transfer_functions_match_the_state_space_of_eq1(joint):
    u = UNITS[joint]
    r = _ss_response(u, S)
    np.testing.assert_allclose(r[:, 0], g_sm(u)(S), rtol=1e-9)
    np.testing.assert_allclose(r[:, 1], g_sq(u)(S), rtol=1e-9)
    # tau_o = G_os theta_s + G_oq theta_o (eq. 3), with theta_s from tau_m and from theta_o
    np.testing.assert_allclose(r[:, 2], np.polyval(g_os(u), S) * r[:, 0], rtol=1e-9)
    np.testing.assert_allclose(r[:, 3], np.polyval(g_os(u), S) * r[:, 1] + np.polyval(g_oq(u), S), rtol=1e-9)


@pytest.mark.parametrize("joint", list(UNITS))
def test_locked_output_static_gain_is_n_plus_1(joint):
    u = UNITS[joint]
    ss = state_space(u)
    x = np.linalg.solve(-ss.a, ss.b[:, 0])  # steady state for a unit motor torque, output locked
    assert -u.k_s * x[0] == pytest.approx(u.n + 1, rel=1e-9)
    assert abs(identification_plant(u)(0.0)) == pytest.approx(u.n + 1)


def test_tracking_parting_frequency_is_the_analytic_one():
    # |tau_o / tau| = |1 + (N I_M - I_S) w^2 / K_s + j B_s w / K_s| (eq. 3, TABLE I); with B_s = 0 the
    # 10 % split is at w = sqrt(0.1 K_s / (N I_M - I_S))
    u = dataclasses.replace(UNITS["eF/E"], b_s=0.0)
    f = np.geomspace(1, 100, 20000)
    ctrl = place_2p2z(u, pole_pattern(0.6, 10, 1.0, 30))
    t = table_i(u, ctrl, f)
    expect = np.sqrt(0.1 * u.k_s / (u.n * u.i_m - u.i_s_total)) / (2 * np.pi)
    assert parting_frequency_hz(f, t.tracking_spring, t.tracking_output) == pytest.approx(expect, rel=1e-3)


@pytest.mark.parametrize("pattern", [(0.6, 6.0, 1.0, 12.0), (0.1345, 7.75, 0.81, 29.6), (0.3, 5.0, 1.5, 40.0)])
def test_pole_placement_puts_the_closed_loop_poles_where_asked(pattern):
    u = UNITS["eF/E"]
    want = pole_pattern(*pattern)
    ctrl = place_2p2z(u, want)
    got = closed_loop_poles(u, ctrl)
    key = lambda p: (round(p.real, 6), round(p.imag, 6))  # noqa: E731
    np.testing.assert_allclose(sorted(got, key=key), sorted(want, key=key), rtol=1e-6, atol=1e-6)


def test_discretisation_matches_the_continuous_controller_at_low_frequency():
    u = UNITS["eF/E"]
    ctrl = place_2p2z(u, pole_pattern(0.6, 6.0, 1.0, 12.0))
    f = np.array([0.1, 0.5, 1.0, 2.0])
    c = ctrl(2j * np.pi * f)
    np.testing.assert_allclose(discrete_response(discretise(ctrl, fs_hz=1000.0), f), c, rtol=2e-3)
    np.testing.assert_allclose(parallel_response(parallel_form(ctrl, fs_hz=1000.0), f), c, rtol=2e-3)


@pytest.mark.parametrize("pattern", [(0.0702, 7.7311, 0.7302, 30.9225), (0.6, 6.0, 1.0, 12.0)])
def test_anti_windup_form_is_the_tustin_controller_at_every_frequency(pattern):
    """The branch-wise form the LLCL runs against scipy's bilinear transform of the whole C(s)
    (an independent route), also at the notch of the complex zero pair, where a forward-Euler
    integrator and a zero-order-hold branch moved the zeros by 0.6 Hz."""
    u = UNITS["eF/E"]
    ctrl = place_2p2z(u, pole_pattern(*pattern))
    f = np.r_[np.geomspace(0.05, 400.0, 60), abs(ctrl.b1) / (2 * np.pi)]
    np.testing.assert_allclose(parallel_response(parallel_form(ctrl, fs_hz=1000.0), f),
                               discrete_response(discretise(ctrl, fs_hz=1000.0), f), rtol=1e-8)


@pytest.mark.parametrize("pattern", [(0.0702, 7.7311, 0.7302, 30.9225), (0.6, 6.0, 1.0, 12.0)])
def test_digital_loop_is_table_i_with_the_loop_delay(pattern):
    """The 1 kHz loop (ZOH plant of eqs. 1-2, Tustin controller, one period of computation) against the
    continuous TABLE I with 1.5 periods of delay (hold + computation), also at the lightly damped pair."""
    from synth.nesm.controller import loop_delay_s
    from synth.nesm.design import discrete_loop_response
    u = identification_unit(UNITS["eF/E"])
    ctrl = place_2p2z(u, pole_pattern(*pattern))
    f = np.geomspace(0.05, 10.0, 80)
    track, _ = discrete_loop_response(u, ctrl, f, llcl_hz=1000.0)
    cont = table_i(u, ctrl, f, loop_delay_s=loop_delay_s(llcl_hz=1000.0)).tracking_spring
    assert np.max(np.abs(20 * np.log10(np.abs(track / cont)))) < 0.05


@pytest.mark.parametrize("pattern", [(0.0702, 7.7311, 0.7302, 30.9225), (0.6, 6.0, 1.0, 12.0)])
def test_output_over_spring_impedance_is_the_hand_derived_ratio(pattern):
    """Identification model (I_S = I_cs = B_fc = B_s = B_cg = 0). By hand from eq. 3 and TABLE I:
    Z_o / Z_s = (N + 1) [I_M s (1 + C) + B_F + I_M B_F s^2 / K_s] / [N I_M s + (N + 1) B_F], so the
    controller enters the Fig. 8a impedance parting only through 1 + C(s); at low frequency the ratio
    tends to 1 + I_M c0 / B_F (c0 = lim s C), the integrator's mark."""
    u = identification_unit(UNITS["eF/E"])
    assert u.i_s_total == u.i_cs == u.b_s == u.b_fc == u.b_cg == 0.0 and u.i_m == UNITS["eF/E"].i_m
    ctrl = place_2p2z(u, pole_pattern(*pattern))
    f = np.geomspace(0.01, 200.0, 40)
    s = 2j * np.pi * f
    t = table_i(u, ctrl, f)
    n, i_m, b_f, k_s = u.n, u.i_m, u.b_f, u.k_s
    want = (n + 1) * (i_m * s * (1 + ctrl(s)) + b_f + i_m * b_f * s**2 / k_s) / (n * i_m * s + (n + 1) * b_f)
    np.testing.assert_allclose(t.impedance_output / t.impedance_spring, want, rtol=1e-9)
    c0 = ctrl.k * np.real(ctrl.b1 * ctrl.b2) / ctrl.a1
    assert abs(t.impedance_output[0] / t.impedance_spring[0]) == pytest.approx(1 + i_m * c0 / b_f, rel=1e-2)


def test_gravity_compensation_balances_the_static_torque_in_several_poses():
    chain = load_chain()
    rng = np.random.default_rng(3)
    for q in [np.radians([90, 60, 0, -70]), np.radians([90, 90, 0, -90]), *rng.uniform(-1.2, 1.2, (4, 4))]:
        th = sea_angles(q, chain)

        def energy(t):
            qq = np.array([t[0], t[1], t[2] / transmission_ratio(chain.z), t[3]])
            return potential_energy(qq, chain)
        eps = 1e-6
        grad = [(energy(th + eps * e) - energy(th - eps * e)) / (2 * eps) for e in np.eye(4)]
        # the SEA torques that hold the links still are the gradient of U in the SEA coordinates
        np.testing.assert_allclose(gravity_compensation(q, chain), grad, atol=1e-6)


def test_vectorised_chain_matches_the_pose_by_pose_one():
    chain = load_chain()
    q = np.random.default_rng(0).uniform(-1.5, 1.5, (4, 7))
    np.testing.assert_allclose(gravity_compensation_path(q, chain),
                               np.column_stack([gravity_compensation(q[:, i], chain) for i in range(7)]), atol=1e-12)
    np.testing.assert_allclose(frames_path(q, chain)["4"][3], frames(q[:, 3], chain)["4"], atol=1e-12)


def test_differential_kinematics_round_trip():
    z = load_chain().z
    omega_o = np.array([-1.0, 0.3, 2.0])
    omega_c, omega_e = carrier_and_ring(omega_o, z)
    np.testing.assert_allclose(omega_o / (omega_e - omega_c), z)        # eq. 5, distal ring
    np.testing.assert_allclose(omega_o / (0.0 - omega_c), -z)           # eq. 5, proximal ring fixed
    np.testing.assert_allclose(omega_o / omega_e, transmission_ratio(z))  # eq. 7
    q = np.array([0.2, 0.4, omega_e[1], -0.5])
    assert sea_angles(q, load_chain())[2] == pytest.approx(omega_o[1])


def test_current_saturation_clips_the_motor_torque():
    u = UNITS["eF/E"]
    lim = u.i_max_a * u.k_c
    np.testing.assert_allclose(saturate_current(np.array([-1.0, 0.0, 1e-3, 1.0]), u), [-lim, 0.0, 1e-3, lim])
    ref = np.r_[np.zeros(50), np.full(400, 9.0)]  # a large step saturates the driver
    res = simulate_unit(u, ref, rng=np.random.default_rng(0))
    assert res.saturated.any()
    assert np.max(np.abs(res.current_a)) <= u.i_max_a + 1e-12


def test_sine_current_exceeds_the_smooth_demand_by_the_hlcl_steps():
    """The simulated loop's current for a 1 N m sine against the frequency-domain demand of the smooth
    sine, ``|C (1 - T)| / k_c`` from TABLE I (an independent route: no time stepping): never below it
    (the staircase only adds), and at 10 Hz several times above it, since the 100 Hz hand-over changes
    the command by 2 sin(pi f / 100) = 0.62 N m per HLCL tick and the proportional gain k acts on each."""
    from synth.nesm.design import sine_peak_current_a
    from synth.nesm.simulate import controller_for

    u = UNITS["eF/E"]
    ctrl = controller_for(u)
    f = np.array([0.5, 2.0, 10.0])
    smooth = np.abs(ctrl(2j * np.pi * f) * (1 - table_i(u, ctrl, f, loop_delay_s=1.5e-3).tracking_spring)) / u.k_c
    peak = sine_peak_current_a(u, f)
    assert np.all(peak >= 0.95 * smooth)
    assert peak[-1] > 3 * smooth[-1]
    step = 2 * np.sin(np.pi * 10.0 / 100.0)
    assert peak[-1] < ctrl.k * step / u.k_c + smooth[-1]  # a spike of k times one step, at most, on top


def test_first_crossing_interpolates_linearly():
    from synth.nesm.transfer import first_crossing

    assert first_crossing([1.0, 2.0, 3.0], [0.0, 1.0, 3.0], 2.0) == pytest.approx(2.5)
    assert np.isnan(first_crossing([1.0, 2.0], [0.0, 1.0], 5.0))
    assert first_crossing([1.0, 2.0], [4.0, 5.0], 3.0) == 1.0


def test_impedance_parting_reads_amplitudes_or_the_complex_difference():
    # Z_s = 1, Z_o = 1 + j x, x = (f / 10 Hz)^2: the amplitudes differ by sqrt(1 + x^2) - 1, reaching 0.1 at
    # x^2 = 1.1^2 - 1 = 0.21; the complex difference is x, reaching 0.1 at x = 0.1
    f = np.geomspace(0.1, 100.0, 20001)
    x = (f / 10.0) ** 2
    z_s, z_o = np.ones_like(f, dtype=complex), 1.0 + 1j * x
    assert impedance_parting_hz(f, z_s, z_o) == pytest.approx(10.0 * 0.21**0.25, rel=1e-4)
    assert impedance_parting_hz(f, z_s, z_o, vector=True) == pytest.approx(10.0 * 0.1**0.5, rel=1e-4)
    # normalised by K_s = 2: | |Z_o| - |Z_s| | / K_s = (sqrt(1 + x^2) - 1) / 2 reaches 0.1 at x^2 = 1.2^2 - 1 = 0.44
    assert impedance_parting_hz(f, z_s, z_o, k_s=2.0) == pytest.approx(10.0 * 0.44**0.25, rel=1e-4)


def test_tracking_parting_in_the_normalised_reading_is_where_t_times_the_rotor_term_reaches_10_pct():
    # identification model: tau_o / tau_d = (1 + N I_M w^2 / K_s) T, T = C P / (1 + C P) with P of eq. 11, so the
    # amplitudes differ by |T| N I_M w^2 / K_s (10 % of tau_d when it reaches 0.1)
    import scipy.optimize as spo

    u = identification_unit(UNITS["eF/E"])
    ctrl = place_2p2z(u, pole_pattern(0.0702, 7.7311, 0.7302, 30.9225))
    p = identification_plant(u)

    def dev(f):
        s = 2j * np.pi * f
        cp = ctrl(s) * p(s)
        return abs(cp / (1 + cp)) * u.n * u.i_m * (2 * np.pi * f) ** 2 / u.k_s - 0.1

    f = np.geomspace(1.0, 100.0, 20000)
    t = table_i(u, ctrl, f)
    got = parting_frequency_hz(f, t.tracking_spring, t.tracking_output, scale=1.0)
    assert got == pytest.approx(spo.brentq(dev, 10.0, 30.0, xtol=1e-9), rel=1e-4)


@pytest.mark.parametrize("pattern", [(0.0702, 7.7311, 0.7302, 30.9225), (0.0702, 7.62, 0.574, 31.1)])
@pytest.mark.parametrize("reading", ["normalised", "relative", "vector"])
def test_fig8a_impedance_parting_is_where_the_hand_derived_ratio_reaches_10_pct(pattern, reading):
    """Fig. 8a's impedance parting from TABLE I equals the crossing of the hand-derived
    Z_o / Z_s = (N + 1) [I_M s (1 + C) + B_F + I_M B_F s^2 / K_s] / [N I_M s + (N + 1) B_F] (C with the loop
    delay), found by root search on that expression alone; the normalised reading also takes the hand-derived
    Z_s = -K_s (N + 1) s [N I_M s + (N + 1) B_F] / [N^2 I_M s^2 + (N + 1)^2 B_F s + K_s + K_s (N + 1) C]."""
    import scipy.optimize as spo

    from synth.nesm.controller import loop_delay_s
    from synth.nesm.design import fig8a_impedance_parting_hz

    u = UNITS["eF/E"]
    ctrl = place_2p2z(u, pole_pattern(*pattern))
    n, i_m, b_f, k_s, delay = u.n, u.i_m, u.b_f, u.k_s, loop_delay_s(llcl_hz=1000.0)

    def dev(f):
        s = 2j * np.pi * f
        c = ctrl(s) * np.exp(-s * delay)
        r = (n + 1) * (i_m * s * (1 + c) + b_f + i_m * b_f * s**2 / k_s) / (n * i_m * s + (n + 1) * b_f)
        if reading == "normalised":
            z_s = -k_s * (n + 1) * s * (n * i_m * s + (n + 1) * b_f) / (
                n**2 * i_m * s**2 + (n + 1) ** 2 * b_f * s + k_s + k_s * (n + 1) * c)
            return abs(z_s) / k_s * abs(abs(r) - 1) - 0.1
        return (abs(r - 1) if reading == "vector" else abs(abs(r) - 1)) - 0.1

    fine = np.geomspace(0.1, 100.0, 200001)
    d = np.array([dev(fi) for fi in fine[::100]])
    lo = 0 if reading == "normalised" else int(np.argmin(d))
    k = lo + int(np.flatnonzero(d[lo:] >= 0)[0])
    want = spo.brentq(dev, fine[::100][k - 1], fine[::100][k], xtol=1e-9)
    assert fig8a_impedance_parting_hz(u, ctrl, llcl_hz=1000.0, reading=reading) == pytest.approx(want, rel=2e-3)
