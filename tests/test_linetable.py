"""The tabulated warm start of straight lines (``jointtime.scp.linetable``).

A line retimed with the table's warm start (``retime(path, limits)``) against the same line
without it (``segments`` given, which leaves the table out): the same duration within the
SCP's tolerance, limits kept (central differences of sampled velocities), no faster than
TOPP-RA on a fine grid, in fewer QPs; and the stored table against entries built afresh."""

import importlib

import numpy as np
import pytest

import jointtime
from jointtime.scp import linetable

retime_module = importlib.import_module("jointtime.retime")


def _rho(path, lim) -> float:
    v, a = retime_module.line_caps(path, lim.constraints)
    return path.length * a / v**2


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_warm_line_keeps_the_cold_solution(name):
    rb = jointtime.load_robot(name)
    lim = rb.limits.without_jerk()
    rng = np.random.default_rng([17, len(name)])
    fewer = 0
    for _ in range(6):
        path = jointtime.JointPath.from_waypoints(rb.random_waypoints(2, rng))
        assert linetable.lookup(_rho(path, lim), retime_module.default_segments(path, lim.constraints)) is not None
        warm = jointtime.retime(path, lim)
        cold = jointtime.retime(path, lim, segments=retime_module.default_segments(path, lim.constraints))
        assert abs(warm.duration / cold.duration - 1) <= 2e-4
        qp = lambda tr: tr.info.details["timings"]["qp_solves"]  # noqa: E731
        assert qp(warm) <= qp(cold)
        fewer += qp(warm) < qp(cold)
        t = np.linspace(0.0, warm.duration, 20001)
        _, qd, _ = warm.states(t)
        qdd = (qd[2:] - qd[:-2]) / (2 * (t[1] - t[0]))
        assert (np.abs(qd) <= lim.velocity * (1 + 1e-4)).all()
        assert (np.abs(qdd) <= lim.acceleration * (1 + 2e-3)).all()
        ref = jointtime.retime(path, lim, "toppra", grid_points=4000)
        assert warm.duration >= ref.duration * (1 - 1e-3)
    assert fewer >= 4  # the warm start does save QPs on most lines


def test_line_off_the_table_is_solved_cold():
    """A line with rho beyond the table gets no warm start and is solved."""
    rb = jointtime.load_robot("panda")
    lim = jointtime.Limits(rb.limits.velocity, rb.limits.acceleration * 1e4)  # rho far above RHO_MAX
    path = jointtime.JointPath.from_waypoints(rb.random_waypoints(2, np.random.default_rng(2)))
    assert _rho(path, lim) > linetable.RHO_MAX
    tr = jointtime.retime(path, lim)
    ref = jointtime.retime(path, lim, "toppra", grid_points=4000)
    assert tr.duration >= ref.duration * (1 - 1e-3)


def test_moving_end_and_options_leave_the_table_out(monkeypatch):
    rb = jointtime.load_robot("panda")
    lim = rb.limits.without_jerk()
    path = jointtime.JointPath.from_waypoints(rb.random_waypoints(2, np.random.default_rng(2)))

    def no_table(*args):
        raise AssertionError("the line table was looked up")

    monkeypatch.setattr(linetable, "lookup", no_table)
    for kwargs in ({"start_velocity": 0.1}, {"tol": 1e-4}, {"method": "discontinuous"}):
        tr = jointtime.retime(path, lim, **kwargs)
        ref = jointtime.retime(path, lim, "toppra", grid_points=4000, start_velocity=kwargs.get("start_velocity", 0.0))
        assert tr.duration >= ref.duration * (1 - 1e-3)


@pytest.mark.parametrize("entry", [7, 120, 400])
def test_stored_entries_match_a_fresh_build(entry):
    """The stored table is the one the current SCP builds (rebuild it with
    ``linetable.build()`` after a change to the SCP): the same grid and rounds' cells, the
    iterate within single precision and the SCP's tolerance."""
    table = linetable._table()
    rho = float(table["rho"][entry])
    record, segments = linetable._entry(rho)
    assert table["segments"][entry] == segments
    n = int(table["nodes"][entry])
    assert n == len(record["l"])
    assert np.allclose(table["l"][entry, :n], record["l"], atol=1e-3)
    assert np.allclose(table["k"][entry, :n], record["k"], atol=1e-3 * (1 + np.abs(record["k"]).max()))
    stored = linetable._rounds(table, entry)
    assert len(stored) == len(record["rounds"])
    for (c0, _, w0), (c1, _, w1) in zip(stored, record["rounds"]):
        # the same cells, but for those at the edge of a round (an excess within 1e-5 of
        # none, which another machine's rounding can move to either side)
        assert set(c0[w0 > 1 + 1e-5]) <= set(c1) and set(c1[w1 > 1 + 1e-5]) <= set(c0)
        common, i0, i1 = np.intersect1d(c0, c1, return_indices=True)
        assert np.allclose(w0[i0], w1[i1], rtol=0, atol=1e-4)
