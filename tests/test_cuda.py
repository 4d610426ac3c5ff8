"""CPU / GPU agreement (skipped without CUDA)."""

import numpy as np
import pytest
import torch

from roacert import LangevinSampler, ROACertifier
from roacert._region import Region, preconditioner
from roacert.ground_truth import linear_quadratic_case, separable_cubic_case

pytestmark = pytest.mark.skipif(not torch.cuda.is_available(), reason="CUDA not available")


@pytest.mark.parametrize("structure", ["auto", "none"])
def test_evaluation_agrees_on_cpu_and_gpu(structure):
    case = linear_quadratic_case(16, random_state=0)
    T = preconditioner(case.V, 16)
    cpu = Region(case.system, case.V, 1.2, transform=T, structure=structure)
    gpu = Region(case.system, case.V, 1.2, transform=T, structure=structure, device="cuda")
    y = cpu.starts(64, torch.Generator().manual_seed(0)) * 1.1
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
        cert = ROACertifier(sampler=LangevinSampler(device=device), random_state=0)
        res = cert.certify_level(case.system, case.V, rho)
        assert res.status == "certified", res.reason
        assert exact <= res.upper_bound <= exact + 0.05 * abs(exact)
