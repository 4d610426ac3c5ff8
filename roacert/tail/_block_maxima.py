"""Block maxima of independent per-chain results."""

from numbers import Integral

import numpy as np
from sklearn.base import BaseEstimator, _fit_context
from sklearn.utils._param_validation import Interval

__all__ = ["BlockMaxima"]


class BlockMaxima(BaseEstimator):
    """Maxima of consecutive, non-overlapping blocks of independent values.

    Parameters
    ----------
    block_size : int, default=8
        Number of values per block (``>= 1``). A trailing incomplete block is
        dropped.

    Attributes
    ----------
    n_blocks_ : int
        Number of full blocks in the values seen by :meth:`fit`.

    See Also
    --------
    GEVTailEstimator : Fits the block maxima and bounds their right endpoint.

    Notes
    -----
    Assumed, not checked: the values are independent and identically distributed,
    which holds when **each value comes from a different, independently started
    chain** (one final value per chain). Blocks built from successive states of one
    chain are dependent, and the i.i.d. GEV model of the maxima (and every bound built
    on it) then has no justification. Under independence the block maxima are
    independent, and for large ``block_size`` approximately GEV distributed
    (Fisher-Tippett-Gnedenko); how large is large enough is not proved, and the
    goodness-of-fit test of :class:`GEVTailEstimator` is the check.

    Examples
    --------
    >>> import numpy as np
    >>> from roacert.tail import BlockMaxima
    >>> BlockMaxima(block_size=3).fit_transform(np.arange(7.0))
    array([2., 5.])
    """

    _parameter_constraints = {
        "block_size": [Interval(Integral, 1, None, closed="left")],
    }

    def __init__(self, block_size=8):
        self.block_size = block_size

    def __sklearn_tags__(self):
        # a reduction of one 1-D sample (n values to n // block_size maxima), not a
        # Pipeline transformer: it needs no fit and takes no 2-D feature matrix
        tags = super().__sklearn_tags__()
        tags.requires_fit = False
        tags.input_tags.one_d_array = True
        tags.input_tags.two_d_array = False
        return tags

    def _validate_values(self, values):
        values = np.asarray(values, dtype=float)
        if values.ndim == 2 and values.shape[1] == 1:
            values = values[:, 0]
        if values.ndim != 1:
            raise ValueError(
                f"values must be a 1-D array of per-chain results, got shape {values.shape}."
            )
        if np.isnan(values).any():
            raise ValueError("values contain NaN: every chain must report a result.")
        if values.size < self.block_size:
            raise ValueError(
                f"need at least one full block: got {values.size} values for "
                f"block_size={self.block_size}."
            )
        return values

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, values, y=None):
        """Check the parameters and record the number of blocks.

        Parameters
        ----------
        values : array-like of shape (n_chains,)
            One result per independent chain.
        y : None
            Ignored.

        Returns
        -------
        self : BlockMaxima
        """
        values = self._validate_values(values)
        self.n_blocks_ = values.size // self.block_size
        return self

    def transform(self, values):
        """Return the maxima of the consecutive full blocks of ``values``.

        Parameters
        ----------
        values : array-like of shape (n_chains,)
            One result per independent chain.

        Returns
        -------
        maxima : ndarray of shape (n_chains // block_size,)

        Raises
        ------
        ValueError
            If ``values`` is not 1-D or holds fewer than ``block_size`` values.
        """
        self._validate_params()
        values = self._validate_values(values)
        n_blocks = values.size // self.block_size
        blocks = values[: n_blocks * self.block_size].reshape(n_blocks, self.block_size)
        return blocks.max(axis=1)

    def fit_transform(self, values, y=None):
        """Fit, then return the block maxima of ``values``.

        Parameters
        ----------
        values : array-like of shape (n_chains,)
            One result per independent chain.
        y : None
            Ignored.

        Returns
        -------
        maxima : ndarray of shape (n_chains // block_size,)
        """
        return self.fit(values).transform(values)
