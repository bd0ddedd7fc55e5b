"""Binding round trips of uvms.icat against NumPy implementations of algorithm.md 2.1-2.3, 3.5, 7."""

import numpy as np
import pytest
from uvms import icat

RNG = np.random.default_rng(42)


def np_dec(x, xa, xb, y0=0.0, y1=1.0):
    x = np.asarray(x, dtype=float)
    mid = y0 + (y1 - y0) * 0.5 * (1 + np.cos(np.pi * (x - xa) / (xb - xa)))
    return np.where(x <= xa, y1, np.where(x >= xb, y0, mid))


def np_pinv_reg(X, lam, eta):
    U, s, Vt = np.linalg.svd(X, full_matrices=False)
    b = np.where(s < eta, lam * (0.5 * np.cos(np.pi * s / eta) + 0.5), 0.0)
    sp = np.divide(s, s**2 + b, out=np.zeros_like(s), where=(s**2 + b) > 0)
    return Vt.T @ np.diag(sp) @ U.T


def np_level(J, a, Q, rho, xref, lam, eta, w):
    N = Q.shape[0]
    A = np.diag(a)
    G = J @ Q
    B = G.T @ A @ G
    E = np.eye(N) - Q
    X1 = np_pinv_reg(B + w * E.T @ E, lam, eta) @ G.T @ A @ A
    X2 = np_pinv_reg(B, lam, eta) @ G.T @ A @ A
    W = G @ X1
    K = Q @ X2 @ W
    T = np.eye(N) - K @ J
    return T @ rho + K @ xref, Q @ (np.eye(N) - X2 @ G), W, K, T


def test_bells_scalars_and_arrays():
    assert icat.inc_bell(0.0, 0.0, 1.0) == 0.0
    assert icat.inc_bell(1.0, 0.0, 1.0) == 1.0
    assert icat.inc_bell(0.5, 0.0, 1.0, 2.0, 4.0) == pytest.approx(3.0)
    x = np.linspace(-1, 2, 101)
    np.testing.assert_allclose(icat.dec_bell(x, 0.0, 1.0), np_dec(x, 0.0, 1.0), atol=1e-15)
    np.testing.assert_allclose(icat.inc_bell(x, 0.0, 1.0) + icat.dec_bell(x, 0.0, 1.0), 1.0, atol=1e-15)
    assert icat.inc_bell(x, 0.0, 1.0).shape == x.shape


@pytest.mark.parametrize("shape", [(6, 13), (13, 6), (4, 4), (1, 3)])
def test_pinv_reg_round_trip(shape):
    X = RNG.standard_normal(shape) * 0.05
    P = icat.pinv_reg(X, 1e-4, 1e-2)
    assert P.shape == shape[::-1]
    np.testing.assert_allclose(P, np_pinv_reg(X, 1e-4, 1e-2), rtol=1e-10, atol=1e-12)
    Xw = RNG.standard_normal(shape) + 3 * np.eye(*shape)
    np.testing.assert_allclose(icat.pinv_reg(Xw, 1e-4, 1e-2), np.linalg.pinv(Xw), rtol=1e-10, atol=1e-12)
    with pytest.raises(ValueError):
        icat.pinv_reg(X, -1.0, 1e-2)


@pytest.mark.parametrize("diag_matrix", [False, True])
def test_level_round_trip(diag_matrix):
    N, m = 13, 5
    J = RNG.standard_normal((m, N))
    a = np.array([1.0, 0.3, 0.0, 0.8, 1.0])
    Q = np_level(
        RNG.standard_normal((3, N)), np.full(3, 0.6), np.eye(N), np.zeros(N), np.zeros(3), 1e-4, 1e-2, 10
    )[1]
    rho = RNG.standard_normal(N)
    xref = RNG.standard_normal(m)
    A = np.diag(a) if diag_matrix else a
    want = np_level(J, a, Q, rho, xref, 1e-4, 1e-2, 10.0)
    for fn in (icat.level, icat.level_reference):
        r = fn(J, A, Q, rho, xref, 1e-4, 1e-2, 10.0)
        for got, ref, name in zip((r.rho, r.Q, r.W, r.K, r.T), want, "rho Q W K T".split()):
            np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-11, err_msg=name)
    assert "J: level Jacobian" in icat.level.__doc__
    with pytest.raises(ValueError, match="shape"):
        icat.level(J, a[:3], Q, rho, xref, 1e-4, 1e-2, 10.0)
    with pytest.raises(ValueError, match="diagonal"):
        icat.level(J, np.ones((m, m)), Q, rho, xref, 1e-4, 1e-2, 10.0)


def make_hierarchy(**kw):
    h = icat.Hierarchy(dof=6, **kw)
    h.add_level("safety", 1)
    h.add_level("transport", 3, lam=1e-4, eta=1e-2)
    h.add_level("positioning", 3)
    h.add_action("TRANSPORT", ["safety", "transport"])
    h.add_action("POSITIONING", ["safety", "positioning"])
    return h


def np_hierarchy(levels, dof, w=10.0):
    rho, Q = np.zeros(dof), np.eye(dof)
    for J, a, x in levels:
        if np.all(a == 0):
            continue
        rho, Q, *_ = np_level(J, a, Q, rho, x, 1e-4, 1e-2, w)
    rho, *_ = np_level(np.eye(dof), np.ones(dof), Q, rho, np.zeros(dof), 1e-4, 1e-2, w)
    return rho


def test_hierarchy_solve_matches_numpy_and_actions_ramp():
    h = make_hierarchy()
    levels = {
        "safety": (RNG.standard_normal((1, 6)), np.array([0.4]), RNG.standard_normal(1)),
        "transport": (RNG.standard_normal((3, 6)), np.ones(3), RNG.standard_normal(3)),
        "positioning": (RNG.standard_normal((3, 6)), np.array([1.0, 0.5, 0.0]), RNG.standard_normal(3)),
    }
    for name, (J, a, x) in levels.items():
        h.set_level(name, J, a, x)
    assert h.levels == ["safety", "transport", "positioning"]
    np.testing.assert_array_equal(h.transition(0.0), np.zeros(3))  # empty action before any set_action
    np.testing.assert_array_equal(h.solve(0.0), np.zeros(6))
    h.set_action("TRANSPORT", 0.0)
    np.testing.assert_allclose(h.transition(0.5), [0.5, 0.5, 0.0], atol=1e-15)
    t = 2.0
    aT = h.transition(t)
    np.testing.assert_array_equal(aT, [1.0, 1.0, 0.0])
    want = np_hierarchy([(J, aT[k] * a, x) for k, (J, a, x) in enumerate(levels.values())], 6)
    np.testing.assert_allclose(h.solve(t), want, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(h.solve_reference(t), want, rtol=1e-9, atol=1e-12)
    # Switch, then switch back during the running transition: no jump.
    h.set_action("POSITIONING", 3.0)
    before = h.transition(3.3)
    h.set_action("TRANSPORT", 3.3)
    np.testing.assert_allclose(h.transition(3.3), before, atol=1e-15)
    assert h.current_action == "TRANSPORT"
    h.set_action("POSITIONING", 5.0, transition=False)
    np.testing.assert_array_equal(h.transition(5.0), [1.0, 0.0, 1.0])


def test_hierarchy_shape_errors_name_level_and_shape():
    h = make_hierarchy()
    with pytest.raises(ValueError, match=r"level 'transport'.*\(3, 6\)"):
        h.set_level("transport", np.zeros((2, 6)), np.ones(3), np.zeros(3))
    with pytest.raises(ValueError, match=r"level 'transport'.*\(3,\)"):
        h.set_level("transport", np.zeros((3, 6)), np.ones(2), np.zeros(3))
    with pytest.raises(ValueError, match=r"level 'safety' xref.*\(1,\)"):
        h.set_level("safety", np.zeros((1, 6)), np.ones(1), np.zeros(4))
    with pytest.raises(ValueError, match="unknown level"):
        h.set_level("nope", np.zeros((3, 6)))
    with pytest.raises(ValueError, match="NaN"):
        h.set_level("safety", np.full((1, 6), np.nan))
    with pytest.raises(ValueError, match="unknown action"):
        h.set_action("NOPE", 0.0)
    with pytest.raises(ValueError, match="after"):
        h.add_level("late", 2)
    with pytest.raises(ValueError):
        icat.Hierarchy(dof=6).add_level("bad", 0)
    with pytest.raises(ValueError, match="unknown level"):
        icat.Hierarchy(dof=6).add_action("A", ["missing"])


def test_hierarchy_without_actions_and_saturation():
    h = icat.Hierarchy(dof=4, saturation=(np.full(4, 0.1), np.full(4, -0.1)))
    h.add_level("task", 2)
    h.set_level("task", RNG.standard_normal((2, 4)), None, np.array([5.0, -5.0]))
    y = h.solve(0.0)
    assert np.max(np.abs(y)) <= 0.1 + 1e-12
    np.testing.assert_allclose(y, h.solve_reference(0.0, form="tpik"), rtol=1e-9, atol=1e-12)


def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def test_two_run_round_trip():
    Ja = RNG.standard_normal((6, 7))
    q, _ = np.linalg.qr(RNG.standard_normal((3, 3)))
    R = q * np.sign(np.linalg.det(q))
    r = RNG.standard_normal(3)
    R6 = np.block([[R, np.zeros((3, 3))], [np.zeros((3, 3)), R]])
    Phi = np.block([[np.eye(3), -skew(r)], [np.zeros((3, 3)), np.eye(3)]])
    S = R6 @ Phi
    Jt = np.hstack([Ja, S])
    h = icat.Hierarchy(dof=13)
    h.add_level("ha", 2)
    h.add_level("tool", 6)
    h.add_level("vmm", 6)
    Jha = np.zeros((2, 13))
    Jha[0, 10] = Jha[1, 11] = 1.0
    h.set_level("ha", Jha, np.array([1.0, 0.7]), np.array([0.1, -0.2]))
    h.set_level("tool", Jt, None, RNG.standard_normal(6) * 0.3)
    h.set_level("vmm", np.hstack([np.zeros((6, 7)), np.eye(6)]), None, np.zeros(6))
    tr = icat.TwoRun(h, tool_level="tool")
    tr.change_of_variables(Ja, S)
    M, Nq = tr.M, tr.Nq
    np.testing.assert_allclose(Jt @ Nq, 0, atol=1e-12)
    np.testing.assert_allclose(Jt @ M, np.eye(6), atol=1e-12)
    rho, P = tr.first_run(0.0)
    xd = RNG.standard_normal(6)
    np.testing.assert_allclose(tr.first_run_numeric(0.0, xd), rho + P @ xd, atol=1e-10)
    xstar = tr.second_run(0.0)
    qdot, ydot = tr.compose(xstar)
    np.testing.assert_allclose(Ja @ qdot + S @ ydot[7:], xstar, atol=1e-12)
    np.testing.assert_allclose(tr.solve(0.0), ydot, atol=1e-15)
    assert tr.Qs.shape == (6, 6)
    with pytest.raises(ValueError, match=r"\(6, 7\)"):
        tr.change_of_variables(np.zeros((6, 6)), S)
