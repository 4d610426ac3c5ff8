import pytest
import torch

from roacert.ground_truth import load_vdp_reference
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import VanDerPol


@pytest.fixture(scope="session")
def vdp_reference():
    return load_vdp_reference()


@pytest.fixture(scope="session")
def vdp():
    return VanDerPol()


@pytest.fixture
def one_torch_thread():
    """One torch thread for the test: small full-batch problems spin-wait otherwise."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="module")
def vdp_quad(vdp):
    return vdp, QuadraticLyapunov.from_linearization(vdp)
