import pytest

from roacert.ground_truth import load_vdp_reference
from roacert.systems import VanDerPol


@pytest.fixture(scope="session")
def vdp_reference():
    return load_vdp_reference()


@pytest.fixture(scope="session")
def vdp():
    return VanDerPol()
