"""Extreme value statistics of block maxima: GEV fit, endpoint bounds, goodness of fit."""

from roacert.tail._base import BaseTailEstimator, TailReport
from roacert.tail._block_maxima import BlockMaxima
from roacert.tail._bounds import (
    EndpointBound,
    order_statistic_bound,
    percentile_bootstrap_bound,
    profile_endpoint_bound,
)
from roacert.tail._estimator import GEVTailEstimator
from roacert.tail._gev import GEVFit, gev_cdf, gev_fit, gev_logpdf, gev_ppf, gev_rvs
from roacert.tail._gof import GOFResult, gof_pvalue, gof_pvalues, gof_statistic
from roacert.tail._pot import GPDFit, gpd_endpoint_bound, gpd_fit

__all__ = [
    "BlockMaxima",
    "BaseTailEstimator",
    "TailReport",
    "GEVTailEstimator",
    "EndpointBound",
    "profile_endpoint_bound",
    "order_statistic_bound",
    "percentile_bootstrap_bound",
    "GEVFit",
    "gev_fit",
    "gev_logpdf",
    "gev_cdf",
    "gev_ppf",
    "gev_rvs",
    "GOFResult",
    "gof_pvalue",
    "gof_pvalues",
    "gof_statistic",
    "GPDFit",
    "gpd_fit",
    "gpd_endpoint_bound",
]
