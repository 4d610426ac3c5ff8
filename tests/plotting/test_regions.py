"""Figures of level sets, certified regions and projections."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402
from fast_settings import legend_labels
from matplotlib.axes import Axes  # noqa: E402

from roacert import (  # noqa: E402
    BisectionSearch,
    LangevinSampler,
    ROACertifier,
    plotting,  # noqa: E402
)
from roacert.lyapunov import QuadraticLyapunov  # noqa: E402


def _boundary_vertices(ax):
    """Vertices of the one unfilled contour set drawn (the certified set's boundary)."""
    from matplotlib.contour import ContourSet

    sets = [c for c in ax.collections if isinstance(c, ContourSet) and not c.filled]
    assert len(sets) == 1
    return np.concatenate([p.vertices for p in sets[0].get_paths()])






# ----------------------------------------------------------------------------- regions
def test_level_set_2d_artists(vdp):
    V = QuadraticLyapunov.from_linearization(vdp)
    cycle = vdp.limit_cycle(200)
    ax = plotting.plot_level_set_2d(V, 2.0, roa_boundary=cycle, counterexamples=[[1.0, 1.0]],
                                    samples=np.zeros((5, 2)), fill=True, label="V <= 2",
                                    n_grid=60)
    assert isinstance(ax, Axes)
    labels = [ln.get_label() for ln in ax.lines]
    assert {"V <= 2", "true ROA boundary", "counterexample", "sample end-states"} <= set(labels)
    assert len(ax.collections) == 2  # the filled sublevel set and the level curve
    assert ax.get_xlabel() == "$x_1$"


def test_level_set_2d_takes_contour_colours_or_a_colormap(vdp):
    V = QuadraticLyapunov.from_linearization(vdp)
    for kw in ({"colors": ["red"]}, {"cmap": "viridis"}, {"colors": "k"}):
        ax = plotting.plot_level_set_2d(V, 2.0, fill=True, label="V", n_grid=30, **kw)
        assert len(ax.collections) == 2
    with pytest.raises(ValueError, match="needs a 2-D candidate"):
        plotting.plot_level_set_2d(QuadraticLyapunov(np.eye(3)), 1.0)


def test_level_set_2d_uses_given_axes(vdp):
    V = QuadraticLyapunov.from_linearization(vdp)
    fig, ax = plt.subplots()
    assert plotting.plot_level_set_2d(V, 1.0, ax, n_grid=30) is ax


def test_certified_region_2d(vdp_cert, vdp):
    cert, _ = vdp_cert
    ax = plotting.plot_certified_region(cert, true_roa=vdp.in_roa, n_grid=60,
                                        xlim=(-3, 3), ylim=(-3, 3))
    assert isinstance(ax, Axes)
    ax.legend()
    labels = legend_labels(ax)
    assert any(lab.startswith("certified") for lab in labels)
    assert "true ROA boundary" in labels
    # the shaded set is what predict() accepts: the origin is in it, a far point is not
    assert cert.predict([[0.0, 0.0]])[0] and not cert.predict([[2.9, 2.9]])[0]


def test_certified_region_boundary_is_the_level_set_not_a_staircase(vdp_cert):
    cert, V = vdp_cert
    n_grid = 40
    ax = plotting.plot_certified_region(cert, n_grid=n_grid, xlim=(-3, 3), ylim=(-3, 3))
    xy = _boundary_vertices(ax)
    v = V(torch.as_tensor(xy, dtype=torch.float64)).detach().numpy()
    # V is quadratic, so the radial ratio sqrt(V / rho) is linear along each ray and
    # the interpolated contour lies on V = rho to second order in the grid step h =
    # 6 / 39; a contour of the 0/1 membership would sit half a cell (h / 2 = 0.077)
    # off it, i.e. |V / rho - 1| of order 2 h / |x| ~ 0.1 at |x| ~ 1.5
    assert np.max(np.abs(v / cert.certified_rho_ - 1.0)) < 0.01


def test_default_window_holds_a_tilted_certified_set():
    # a strongly tilted ellipse: along each axis the boundary is at 0.41 of the
    # set's projected half-width, so 1.3 times the axis reach cut off 42% of it
    from roacert.systems import ODESystem

    system = ODESystem(lambda x: -x + (x ** 2).sum(1, keepdim=True) * x, dim=2)
    V = QuadraticLyapunov(np.array([[1.0, 0.9], [0.9, 1.0]]))
    cert = ROACertifier(sampler=LangevinSampler(n_chains=128, n_steps=60, n_polish_steps=60),
                        search=BisectionSearch(initial_level=0.05, rtol=0.05),
                        random_state=0).fit(system, V)
    assert cert.certified_rho_ > 0
    ax = plotting.plot_certified_region(cert, n_grid=40)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    g = np.linspace(-2, 2, 201)
    X = np.array([(a, b) for a in g for b in g])
    inside = X[cert.predict(X)]
    assert inside.size
    assert x0 < inside[:, 0].min() and inside[:, 0].max() < x1
    assert y0 < inside[:, 1].min() and inside[:, 1].max() < y1
    # and the window is not much larger than 1.3 times the set
    assert x1 - x0 < 1.4 * np.ptp(inside[:, 0])


def test_default_window_finds_the_set_from_a_point_outside_it(vdp_cert):
    cert, _ = vdp_cert
    ax = plotting.plot_certified_region(cert, origin=(2.5, 0.0))
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    # before: a window 2e-9 wide around (2.5, 0); now the set's box around the origin
    assert x0 < -1.0 < 1.0 < x1 and y0 < -1.0 < 1.0 < y1


def test_level_set_of_a_float32_module():
    class Net(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.lin = torch.nn.Linear(2, 2, bias=False)

        def forward(self, x):
            return (self.lin(x) ** 2).sum(1)

    net = Net()  # float32 parameters: before, it was evaluated on float64 states
    ax = plotting.plot_level_set_2d(net, 1.0, n_grid=30)
    assert isinstance(ax, Axes)


def test_radial_ratio_is_predict(vdp_cert):
    cert, V = vdp_cert
    X = np.random.default_rng(0).uniform(-3, 3, size=(500, 2))
    ratio = cert._radial_ratio(np.vstack([X, [[0.0, 0.0]]]))
    assert ratio[-1] == 0.0
    # V quadratic: |x| / s(x / |x|) = sqrt(V(x) / rho), so predict is V <= rho
    v = V(torch.as_tensor(X, dtype=torch.float64)).detach().numpy()
    np.testing.assert_allclose(ratio[:-1], np.sqrt(v / cert.certified_rho_), rtol=1e-9)


def test_predict_never_accepts_a_state_above_the_level():
    # a thin bump of V above rho on the ray (1, 0) at |x| = 0.51 that the crossing's
    # 48-point grid steps over: before, predict accepted (0.51, 0), where V = 10.3
    from roacert.systems import ODESystem

    def V(x):
        return (x ** 2).sum(1) + 10 * torch.exp(
            -((x - torch.tensor([0.51, 0.0], dtype=x.dtype)) ** 2).sum(1) / 0.005 ** 2)

    cert = ROACertifier(sampler=LangevinSampler(n_chains=96, n_steps=20, n_polish_steps=20),
                        search=BisectionSearch(rho_low=0.5, rho_high=1.0), random_state=0)
    cert.fit(ODESystem(lambda x: -x, dim=2), V)
    cert.certified_rho_ = 1.0  # whatever the fit gave: the level predict applies
    x = np.array([[0.51, 0.0], [0.3, 0.0], [0.0, 0.9]])
    v = V(torch.as_tensor(x)).numpy()
    assert v[0] > 1.0 and np.all(v[1:] <= 1.0)
    np.testing.assert_array_equal(cert.predict(x), [False, True, True])


def test_nothing_certified_predicts_nothing(vdp_cert):
    from sklearn.base import clone

    cert = clone(vdp_cert[0])
    cert.__dict__.update({k: v for k, v in vdp_cert[0].__dict__.items() if k.endswith("_")})
    cert.certified_rho_ = 0.0
    assert np.all(np.isinf(cert._radial_ratio([[0.0, 0.0], [0.1, 0.0]])))
    assert not cert.predict([[0.0, 0.0]]).any()


def test_certified_region_slice_of_higher_dimension(cubic_cert):
    cert, case = cubic_cert

    def in_roa(X):
        Y = np.asarray(X) @ case.system.U
        return np.all(np.abs(Y) < np.sqrt(case.system.a / case.system.b), axis=1)

    ax = plotting.plot_certified_region(cert, dims=(1, 3), true_roa=in_roa, n_grid=50)
    assert ax.get_xlabel() == "$x_{2}$" and ax.get_ylabel() == "$x_{4}$"
    assert "slice" in ax.get_title()
    # default window: 1.3 times the certified radius (V = |x|^2, radius sqrt(rho))
    r = np.sqrt(cert.certified_rho_)
    assert ax.get_xlim()[1] == pytest.approx(1.3 * r, rel=1e-3)


def test_certified_region_slice_through_a_point_is_framed_and_titled_there(cubic_cert):
    cert, _ = cubic_cert
    base = np.zeros(cert.n_features_in_)
    base[0] = 0.1
    ax = plotting.plot_certified_region(cert, dims=(1, 2), origin=base, n_grid=40)
    assert "slice through x = [0.1" in ax.get_title()
    # the window is centred on the point and spans the set's reach from it:
    # V = |x|^2, so along x_2 from base the reach is sqrt(rho - 0.01)
    reach = np.sqrt(cert.certified_rho_ - 0.01)
    assert ax.get_xlim() == pytest.approx((-1.3 * reach, 1.3 * reach), rel=1e-3)


def test_certified_region_errors(cubic_cert):
    cert, _ = cubic_cert
    with pytest.raises(ValueError, match="dims"):
        plotting.plot_certified_region(cert, dims=(0, 0))
    with pytest.raises(ValueError, match="dims"):
        plotting.plot_certified_region(cert, dims=(0, 9))
    with pytest.raises(ValueError, match="origin"):
        plotting.plot_certified_region(cert, origin=np.zeros(3))
    from sklearn.exceptions import NotFittedError

    with pytest.raises(NotFittedError):
        plotting.plot_certified_region(ROACertifier())


def test_projection(cubic_cert):
    rng = np.random.default_rng(0)
    S = rng.standard_normal((30, 4))
    ax = plotting.plot_projection(S, dims=(2, 0), values=S[:, 1], counterexamples=S[:2])
    assert isinstance(ax, Axes)
    assert len(ax.collections) == 1
    assert np.allclose(ax.collections[0].get_offsets(), S[:, [2, 0]])
    assert [ln.get_label() for ln in ax.lines] == ["counterexample"]
    assert len(ax.figure.axes) == 2  # the colour bar
    with pytest.raises(ValueError, match="values"):
        plotting.plot_projection(S, values=np.zeros(3))
