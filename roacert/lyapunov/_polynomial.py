"""Polynomial candidates ``V(x) = sum_t c_t prod_j x_j^{e_tj}``."""

from __future__ import annotations

import numpy as np
import torch

from roacert.exceptions import NotPositiveDefiniteError, SystemShapeError
from roacert.systems._base import _TensorCache

__all__ = ["PolynomialLyapunov"]


class PolynomialLyapunov:
    """Polynomial Lyapunov candidate in monomial form.

    ``V(x) = sum_t c_t prod_j x_j ** e[t, j]``.

    Parameters
    ----------
    exponents : array-like of int, shape (n_terms, dim)
        Non-negative exponents, one row per monomial.
    coefficients : array-like of shape (n_terms,)
        Coefficient of each monomial.

    Attributes
    ----------
    exponents : ndarray of shape (n_terms, dim), dtype=int64
    coefficients : ndarray of shape (n_terms,), dtype=float64
    dim : int
    degree : int
        Largest total degree of a term.

    Raises
    ------
    NotPositiveDefiniteError
        If a constant or a linear term has a non-zero coefficient: then
        ``V(0) != 0``, or ``V`` takes negative values arbitrarily close to 0.

    Notes
    -----
    Evaluation is batched: the powers ``x_j ** k`` for ``k <= degree`` are
    built once per call, and each term multiplies only its non-zero factors
    (at most ``degree`` of them), so the cost is ``O(batch * n_terms *
    degree)`` whatever ``dim`` is. Positive definiteness away from the origin
    is not checked (that is what a certificate establishes).

    Examples
    --------
    >>> import torch
    >>> from roacert.lyapunov import PolynomialLyapunov
    >>> V = PolynomialLyapunov.from_terms({"2,0": 1.0, "0,2": 1.0, "4,0": 0.5}, dim=2)
    >>> V(torch.tensor([[1.0, 2.0]], dtype=torch.float64))
    tensor([5.5000], dtype=torch.float64)
    """

    def __init__(self, exponents, coefficients):
        E = np.asarray(exponents)
        c = np.asarray(coefficients, dtype=np.float64).reshape(-1)
        if E.ndim != 2:
            raise SystemShapeError(
                f"exponents must have shape (n_terms, dim), got {E.shape}."
            )
        if E.shape[0] != c.shape[0]:
            raise SystemShapeError(
                f"{E.shape[0]} exponent rows but {c.shape[0]} coefficients; give one "
                "coefficient per row of exponents."
            )
        if E.size and (not np.all(np.equal(np.mod(E, 1), 0)) or np.min(E) < 0):
            raise ValueError("exponents must be non-negative integers.")
        E = E.astype(np.int64)
        if not np.all(np.isfinite(c)):
            raise ValueError("coefficients must be finite.")
        deg = E.sum(axis=1)
        const = c[deg == 0].sum()
        if const != 0:
            raise NotPositiveDefiniteError(
                f"V(0) = {const:.6g} != 0: drop the constant term (a Lyapunov candidate "
                "vanishes at the origin)."
            )
        # rows with the same exponent add up (as when V is evaluated), so linear terms
        # are tested per variable, like the constant term as a whole
        lin_rows = deg == 1
        lin = np.bincount(np.argmax(E[lin_rows], axis=1), weights=c[lin_rows],
                          minlength=E.shape[1]) if lin_rows.any() else np.zeros(0)
        if np.any(lin != 0):
            raise NotPositiveDefiniteError(
                "V has non-zero linear terms, so it is negative on one side of the origin "
                "and cannot be positive definite; drop them."
            )
        E.setflags(write=False)
        c.setflags(write=False)
        self.exponents = E
        self.coefficients = c
        self.dim = int(E.shape[1])
        self.degree = int(deg.max()) if deg.size else 0
        # Sparse factor lists: for term t, factor k is x[:, var[t, k]] ** pw[t, k];
        # padding uses power 0 (a factor of one).
        n_fac = max(1, int((E > 0).sum(axis=1).max())) if E.size else 1
        var = np.zeros((E.shape[0], n_fac), dtype=np.int64)
        pw = np.zeros((E.shape[0], n_fac), dtype=np.int64)
        for t, row in enumerate(E):
            nz = np.flatnonzero(row)
            var[t, : nz.size] = nz
            pw[t, : nz.size] = row[nz]
        if self.dim * (self.degree + 1) * E.shape[0] <= 200_000:
            sel = np.zeros((self.dim, self.degree + 1, E.shape[0]))
            for j in range(self.dim):
                sel[j, E[:, j], np.arange(E.shape[0])] = 1.0
            self._selectors = sel
            self._sel_cache = _TensorCache(sel)
        else:
            self._selectors = None
        self._c = _TensorCache(c)
        self._var_cache = _TensorCache(var, dtype=torch.int64)
        self._pw_cache = _TensorCache(pw, dtype=torch.int64)

    @classmethod
    def from_terms(cls, terms, dim):
        """Build from a ``{"i,j,...": coefficient}`` mapping.

        This is the format of ``vdp_reference.json``: key ``"i,j"`` is the
        monomial ``x1**i * x2**j``.

        Parameters
        ----------
        terms : dict of str to float
        dim : int

        Returns
        -------
        V : PolynomialLyapunov
        """
        exps, coefs = [], []
        for key, value in terms.items():
            try:
                e = [int(s) for s in str(key).split(",")]
            except ValueError:
                raise ValueError(
                    f"term key {key!r} is not of the form 'i,j,...' (one non-negative "
                    f"integer exponent per state, {dim} in all; e.g. '2,0' for x1**2)"
                ) from None
            if len(e) != dim:
                raise SystemShapeError(
                    f"term key {key!r} has {len(e)} exponents, expected dim = {dim}."
                )
            exps.append(e)
            coefs.append(float(value))
        return cls(np.array(exps, dtype=np.int64).reshape(-1, dim), np.array(coefs))

    def _indices(self, device):
        return self._var_cache.get(device), self._pw_cache.get(device)

    def __call__(self, x):
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise SystemShapeError(
                f"V expects states of shape (batch, {self.dim}), got {tuple(x.shape)}."
            )
        # powers[:, j, k] = x_j ** k, built by repeated products (smooth for autograd).
        pows = [torch.ones_like(x)]
        for _ in range(self.degree):
            pows.append(pows[-1] * x)
        pows = torch.stack(pows, dim=-1)  # (batch, dim, degree + 1)
        if self._selectors is not None:
            # Few variables: select x_j ** e_tj by a matrix product per variable
            # (dense and fast under autograd, also for second derivatives).
            sel = self._sel_cache.get(x)
            monomials = None
            for j in range(self.dim):
                f = pows[:, j, :] @ sel[j]
                monomials = f if monomials is None else monomials * f
            return monomials @ self._c.get(x)
        var, pw = self._indices(x.device)
        factors = pows[:, var, pw]  # (batch, n_terms, n_fac)
        return factors.prod(dim=-1) @ self._c.get(x)

    def hessian_at_origin(self):
        """Hessian of ``V`` at the origin, from the degree-2 terms.

        Returns
        -------
        H : ndarray of shape (dim, dim)
        """
        H = np.zeros((self.dim, self.dim))
        for e, c in zip(self.exponents, self.coefficients, strict=True):
            if e.sum() != 2:
                continue
            nz = np.flatnonzero(e)
            if nz.size == 1:
                H[nz[0], nz[0]] += 2.0 * c
            else:
                H[nz[0], nz[1]] += c
                H[nz[1], nz[0]] += c
        return H

    def __repr__(self):
        return (
            f"PolynomialLyapunov(dim={self.dim}, degree={self.degree}, "
            f"n_terms={len(self.coefficients)})"
        )
