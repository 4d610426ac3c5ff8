"""CPU / GPU agreement (skipped without CUDA)."""

import numpy as np
import pytest
import torch

from roacert import LangevinSampler, ROACertifier
from roacert._region import Region, preconditioner
from roacert.ground_truth import linear_quadratic_case, separable_cubic_case
from roacert.sampling._starts import uniform_starts

pytestmark = [pytest.mark.cuda,
              pytest.mark.skipif(not torch.cuda.is_available(), reason="CUDA not available")]


@pytest.mark.parametrize("structure", ["auto", "none"])
def test_evaluation_agrees_on_cpu_and_gpu(structure):
    case = linear_quadratic_case(16, random_state=0)
    T = preconditioner(case.V, 16)
    cpu = Region(case.system, case.V, 1.2, transform=T, structure=structure)
    gpu = Region(case.system, case.V, 1.2, transform=T, structure=structure, device="cuda")
    y = uniform_starts(cpu, 64, torch.Generator().manual_seed(0)) * 1.1
    for a, b in zip(cpu.retract_evaluate(y), gpu.retract_evaluate(y.cuda()), strict=True):
        assert b.device.type == "cuda"
        np.testing.assert_allclose(a.numpy(), b.cpu().numpy(), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_sampler_runs_on_gpu_and_agrees_with_cpu(dtype):
    case = linear_quadratic_case(20, random_state=1)
    exact = case.ratio_max
    T = preconditioner(case.V, 20)
    res = {}
    for device in ("cpu", "cuda"):
        reg = Region(case.system, case.V, 1.0, transform=T, device=device,
                     dtype=torch.float32 if dtype == "float32" else torch.float64)
        res[device] = LangevinSampler(n_chains=256, dtype=dtype, device=device,
                                      random_state=0).sample(reg)
    tol = 1e-8 if dtype == "float64" else 1e-5
    for s in res.values():
        assert abs(s.local_maxima.max() - exact) <= tol * abs(exact)
        assert s.max_observed <= exact + 1e-12 * abs(exact)
    # different random streams on the two devices: the laws of the results agree
    assert abs(np.median(res["cpu"].values) - np.median(res["cuda"].values)) <= 1e-3 * abs(exact)


def test_certificate_on_gpu():
    case = separable_cubic_case(8, random_state=0)
    rho = 0.6 * case.rho_star
    exact = case.exact("sublevel", rho)
    for device in ("cpu", "cuda"):
        # the GPU's random stream is not the CPU's: at confidence 0.9999 the bound
        # misses the exact value with probability at most 1e-4, not 1e-2
        cert = ROACertifier(sampler=LangevinSampler(device=device), confidence=0.9999,
                            random_state=0)
        res = cert.certify_level(case.system, case.V, rho)
        assert res.status == "certified", res.reason
        assert exact <= res.upper_bound <= exact + 0.05 * abs(exact)


class _Field(torch.nn.Module):
    """``f(x) = A x - x^3`` with its matrix as a parameter (moved with the module)."""

    dim = 2

    def __init__(self):
        super().__init__()
        self.A = torch.nn.Parameter(torch.tensor([[-1.0, 2.0], [-2.0, -1.0]],
                                                 dtype=torch.float64))

    def forward(self, x):
        return x @ self.A.T - x ** 3


class _Quadratic(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.P = torch.nn.Parameter(torch.tensor([[2.0, 0.3], [0.3, 1.0]],
                                                 dtype=torch.float64))

    def forward(self, x):
        return ((x @ self.P) * x).sum(1)


def test_modules_whose_parameters_live_on_the_gpu():
    from roacert._region import _hessian_at_origin
    from roacert.systems import jacobian_at_origin

    f, V = _Field().cuda(), _Quadratic().cuda()
    # the checks at the origin evaluate the modules where they live (before, on the
    # CPU: the Jacobian failed and the Hessian fell back silently to no whitening)
    np.testing.assert_allclose(jacobian_at_origin(f, device="cuda"),
                               [[-1.0, 2.0], [-2.0, -1.0]], atol=1e-12)
    np.testing.assert_allclose(_hessian_at_origin(V, 2, device="cuda"),
                               [[4.0, 0.6], [0.6, 2.0]], atol=1e-12)
    from roacert.lyapunov import QuadraticLyapunov
    from roacert.systems import check_equilibrium

    np.testing.assert_array_equal(check_equilibrium(f, device="cuda"), [0.0, 0.0])
    Vl = QuadraticLyapunov.from_linearization(f, device="cuda")
    np.testing.assert_allclose(Vl.P, QuadraticLyapunov.from_linearization(_Field()).P)
    res = {}
    for device, (fd, Vd) in (("cpu", (_Field(), _Quadratic())), ("cuda", (f, V))):
        cert = ROACertifier(sampler=LangevinSampler(n_chains=512, device=device),
                            random_state=0)
        res[device] = cert.certify_level(fd, Vd, 0.3)
        assert res[device].status == "certified", res[device].reason
    assert abs(res["cuda"].upper_bound - res["cpu"].upper_bound) <= 0.05 * abs(
        res["cpu"].upper_bound)
