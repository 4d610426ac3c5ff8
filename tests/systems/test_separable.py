"""SeparableCubic: refusal of non-finite rates."""

import numpy as np
import pytest


@pytest.mark.parametrize("a, b", [([np.nan, 1.0], [1.0, 1.0]), ([1.0, 1.0], [np.inf, 1.0]),
                                  ([np.inf, 1.0], [1.0, 1.0])])
def test_separable_cubic_refuses_non_finite_rates(a, b):
    from roacert.systems import SeparableCubic

    with pytest.raises(ValueError, match="finite"):
        SeparableCubic(a, b)
