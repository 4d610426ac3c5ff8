"""Preconditioner and linearization directions: the pencil's eigenvectors, the sphere form."""

import numpy as np
import scipy.linalg
import torch

from roacert._region import Region, linearization_directions, preconditioner
from roacert.ground_truth import linear_quadratic_case
from roacert.lyapunov import QuadraticLyapunov
from roacert.sampling._starts import uniform_starts
from roacert.systems import LinearSystem


def test_sphere_needs_the_whitening_to_make_V_the_squared_norm():
    case = linear_quadratic_case(8, random_state=2)
    T = preconditioner(case.V, 8)
    Py = T.T @ case.V.quadratic_form() @ T
    assert np.max(np.abs(Py - np.eye(8))) < 1e-12
    assert Region(case.system, case.V, 1.3, transform=T).sphere
    # a whitening off by 1e-6 is not a sphere: the path keeps the product with Py
    # and still matches automatic differentiation
    T_off = T * (1 + 1e-6)
    fast = Region(case.system, case.V, 1.3, transform=T_off)
    ref = Region(case.system, case.V, 1.3, transform=T_off, structure="none")
    assert fast.path == "linear-quadratic" and not fast.sphere
    y = uniform_starts(ref, 30, torch.Generator().manual_seed(0))
    for a, b in zip(fast.evaluate(y), ref.evaluate(y), strict=True):
        np.testing.assert_allclose(a.numpy(), b.numpy(), rtol=1e-11, atol=1e-13)
    # an identity candidate without whitening is a sphere too (T = I, P = I)
    assert Region(LinearSystem(case.system.M), QuadraticLyapunov(np.eye(8)), 1.0).sphere




def test_linearization_directions_are_the_pencil_eigenvectors():
    case = linear_quadratic_case(12, random_state=3)
    M, P = case.system.M, case.V.P
    T = preconditioner(case.V, 12)
    D = linearization_directions(M, 2 * P, T)
    np.testing.assert_allclose(np.linalg.norm(D, axis=1), 1.0, atol=1e-12)
    # the decay ratio along the first direction is the exact supremum, and the
    # ratios along all rows are the generalized eigenvalues in decreasing order
    X = D @ T.T
    ratios = np.einsum("ij,jk,ik->i", X, M.T @ P + P @ M, X) / np.einsum(
        "ij,jk,ik->i", X, P, X)
    lam = scipy.linalg.eigh(M.T @ P + P @ M, P, eigvals_only=True)[::-1]
    np.testing.assert_allclose(ratios, lam, rtol=1e-9, atol=1e-12)
    assert np.isclose(ratios[0], case.ratio_max)
