"""Rehab-Exos users: the minimum-jerk corrections against their term-by-term definition and analytic values."""

import numpy as np
from hypothesis import given, settings, strategies as st

from synth.rehab_exos.human import minimum_jerk_steps


def _term_by_term(t_s, times_s, values, duration_s):
    """The definition: ``values[0] + sum_j s_j(t) (values[j+1] - values[j])``, summed in the order of j
    (Flash & Hogan 1985 minimum-jerk step ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``)."""
    out = np.repeat(values[:1], t_s.size, axis=0).astype(float)
    for j, t0 in enumerate(times_s):
        tau = np.clip((t_s - t0) / duration_s, 0.0, 1.0)
        out += (10 * tau**3 - 15 * tau**4 + 6 * tau**5)[:, None] * (values[j + 1] - values[j])[None, :]
    return out


@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 3000), m=st.integers(0, 40), duration=st.sampled_from([0.001, 0.013, 0.25, 0.3, 7.0]),
       seed=st.integers(0, 2**32 - 1), repeat=st.booleans())
def test_minimum_jerk_steps_is_the_term_by_term_sum_to_the_bit(n, m, duration, seed, repeat):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 1000.0
    times = np.sort(np.r_[rng.uniform(-0.5, t[-1] + 0.5, m), t[rng.integers(0, n, m // 3)]])  # some on samples
    if repeat and times.size > 1:
        times[1] = times[0]  # two transitions at once
    values = rng.normal(size=(times.size + 1, 3))
    np.testing.assert_array_equal(minimum_jerk_steps(t, times, values, duration),
                                  _term_by_term(t, times, values, duration))


def test_minimum_jerk_step_analytic_values():
    t = np.array([0.0, 1.0, 1.125, 1.25, 1.5, 3.0])  # tau = 0, 0, 1/4, 1/2, 1, 1
    out = minimum_jerk_steps(t, np.array([1.0]), np.array([[2.0], [6.0]]), 0.5)[:, 0]
    # s(1/4) = 10/64 - 15/256 + 6/1024 = 0.103515625; s(1/2) = 1/2 (the midpoint is the average)
    np.testing.assert_allclose(out, [2.0, 2.0, 2.0 + 4 * 0.103515625, 4.0, 6.0, 6.0], rtol=0, atol=1e-15)


def test_device_feedforward_is_the_links_dynamics_less_the_compensation():
    """Gravity is excluded (a held pose needs nothing); J1, J2, J4 scale by 1 - alpha, J3 not (eq. 26)."""
    from synth.rehab_exos.dynamics import inverse_dynamics_path
    from synth.rehab_exos.human import device_feedforward
    from synth.rehab_exos.links import link_model
    from synth.rehab_exos.params import section

    links = link_model()
    dt = 1e-3
    t = np.arange(0.0, 2.0, dt)
    q = np.column_stack([0.3 + 0.2 * np.sin(2 * t), 0.5 + 0.1 * np.cos(3 * t), 0.1 * np.sin(t), 1.2 + 0.3 * np.sin(4 * t)])
    qd = np.gradient(q, dt, axis=0)
    held = device_feedforward(np.repeat(q[:1], 50, axis=0), np.zeros((50, 4)), links, dt, alpha=0.0)
    assert np.abs(held).max() < 1e-12
    full = device_feedforward(q, qd, links, dt, alpha=0.0)
    comp = device_feedforward(q, qd, links, dt, alpha=0.3)
    np.testing.assert_allclose(comp[:, [0, 1, 3]], 0.7 * full[:, [0, 1, 3]], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(comp[:, 2], full[:, 2], rtol=1e-12, atol=1e-15)
    frac = section("human", "internal_model")["device_fraction"]
    ref = inverse_dynamics_path(q, qd, np.gradient(qd, dt, axis=0), links.mass, links.com, links.inertia,
                                links.upper_arm_m, links.forearm_m, 0.0)
    np.testing.assert_allclose(full, frac * ref, rtol=1e-12, atol=1e-12)
