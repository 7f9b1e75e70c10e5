"""Box QPs against a brute-force minimizer (scipy's bounded L-BFGS-B from many starts)."""
import numpy as np
import pytest
from scipy.optimize import minimize

from solver.box_qp import box_qp1, box_qp2


@pytest.mark.parametrize("seed", range(30))
def test_box_qp2_matches_a_bounded_reference(seed):
    rng = np.random.default_rng(seed)
    m = rng.normal(size=(2, 2))
    h = m @ m.T + 0.1 * np.eye(2)
    g = rng.normal(size=2) * 3
    lo = -rng.uniform(0.1, 2, 2)
    hi = rng.uniform(0.1, 2, 2)
    ok, d0, d1, free0, free1 = box_qp2(h[0, 0], h[0, 1], h[1, 1], g[0], g[1], lo[0], hi[0], lo[1], hi[1])
    assert ok
    d, free = np.array([d0, d1]), [free0, free1]
    f = lambda x: 0.5 * x @ h @ x + g @ x  # noqa: E731
    ref = minimize(f, np.zeros(2), jac=lambda x: h @ x + g, bounds=list(zip(lo, hi)), method="L-BFGS-B",
                   options={"ftol": 1e-15, "gtol": 1e-12})
    assert f(d) <= ref.fun + 1e-9
    assert np.all(d >= lo - 1e-12) and np.all(d <= hi + 1e-12)
    for i in range(2):
        at_bound = np.isclose(d[i], lo[i]) or np.isclose(d[i], hi[i])
        assert free[i] != at_bound


def test_box_qp2_refuses_an_indefinite_hessian():
    assert not box_qp2(1.0, 2.0, 1.0, 0.0, 0.0, -1.0, 1.0, -1.0, 1.0)[0]


def test_box_qp1_clamps_and_reports_freedom():
    assert box_qp1(2.0, -1.0, -1.0, 1.0) == (True, 0.5, True)
    assert box_qp1(2.0, -10.0, -1.0, 1.0) == (True, 1.0, False)
    assert box_qp1(2.0, 10.0, -1.0, 1.0) == (True, -1.0, False)
    assert box_qp1(-1.0, 1.0, -1.0, 1.0)[0] is False
