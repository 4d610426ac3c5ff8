"""The time attribute of every system."""

import numpy as np
import pytest

from roacert.systems import (
    DiscreteSystem,
    LinearSystem,
    ODESystem,
    SeparableCubic,
    VanDerPol,
    is_discrete,
)


def test_time_attribute_marks_every_system():
    assert not is_discrete(VanDerPol())
    assert not is_discrete(LinearSystem(-np.eye(2)))
    assert not is_discrete(SeparableCubic([1.0], [1.0]))
    assert not is_discrete(ODESystem(lambda x: -x, dim=1))
    assert not is_discrete(lambda x: -x)  # a plain callable is a vector field
    assert is_discrete(DiscreteSystem(lambda x: 0.5 * x, dim=1))

    class Odd:
        time = "hybrid"

    with pytest.raises(ValueError, match="continuous"):
        is_discrete(Odd())
