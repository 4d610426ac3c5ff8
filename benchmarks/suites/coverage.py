"""Coverage studies: is roacert's confidence statement true?

Four studies, each printed as a table:

``synthetic``
    GEV(0, 1, xi) block maxima (xi in {-0.3, -0.7, -1.0, -1.5}, n in {50, 100, 200}
    blocks), built as maxima of blocks of 8 raw values drawn from ``G^(1/8)`` so that
    the maxima are exactly GEV and the raw values feed the peaks-over-threshold
    cross-check. For each bound method and nominal confidence (0.9, 0.99): empirical
    coverage (share of repetitions with bound >= the true endpoint ``-1/xi``) with a
    Clopper-Pearson 95% interval, share of infinite bounds, mean and median relative
    excess ``(bound - z*) / z*`` over the finite bounds, and mean time per fit.
``gof``
    Size and power at the 5% level of the parametric-bootstrap calibrated KS,
    Cramer-von Mises and Anderson-Darling tests at n = 100, under H0 and under
    plausible alternatives.
``e2e``
    End to end with :meth:`ROACertifier.certify_level` on ground truth: dense linear
    systems (exact ``sup Vdot/V`` from the pencil) and rotated separable cubic systems
    (exact value at a coordinate vertex), repeated over seeds; then
    :meth:`ROACertifier.fit` on the separable case against ``rho_star``. The
    coverage and excess columns use the chains' bound (``upper_bound_chains``,
    the statistical part): on a linear system the sup is the limit at the origin,
    which the reported bound never goes below by construction (``core floor``
    counts the levels where it was raised).
``basins``
    What the bound cannot see: chain results from two basins, the upper one (the
    true endpoint, 0) reached by a share ``p`` of the chains, the lower one 0.01
    below, each with a dither-like spread (``1e-6 chi2_10``), 1024 chains, blocks
    of 8, the order-statistic bound with ``a = 11/2`` at 0.99. Coverage follows
    ``1 - (1 - p)^n``, the probability that some chain reaches the upper basin,
    not the nominal level: the bound is about the basins the chains found (the
    evidence's ``escape_mass``, ``ln(1/delta) / n``, says how small an unseen
    share can be). A second table spreads each basin's values over a width up
    to the gap between them: with fewer than ``k`` block maxima from the top
    basin and a spread comparable to the gap, coverage falls below ``1 - (1 -
    p)^n`` (the ``k`` order statistics the bound reads mix the basins).
``timing``
    Time per level of the default bound + goodness of fit at 100 blocks and
    confidence 0.9999 (target <= 1 s).
``core-limit``
    Levels whose supremum of ``Vdot / V`` is the limit at the origin (a stabilising
    cubic, :mod:`benchmarks.suites._core_limit`): how often the chains' bound falls
    below it, and the levels' status with the core floor.

Usage::

    python -m benchmarks coverage --quick          # a few minutes on 2 busy cores
    python -m benchmarks coverage                  # full study (tens of minutes)
    python -m benchmarks coverage --quick --only synthetic gof
    python -m benchmarks coverage --only synthetic --reps 2000 --methods "order_stat(true a)"
    python -m benchmarks coverage --only core-limit --core-seeds 4

Timings are wall-clock on a shared machine: the load average is printed with them.
"""

import math
import time

import numpy as np
from scipy import stats

from benchmarks._env import load_text as load
from benchmarks._metrics import emit
from benchmarks.suites._core_limit import core_limit_study
from roacert.tail import (
    GEVTailEstimator,
    gev_fit,
    gof_pvalues,
    gpd_endpoint_bound,
    order_statistic_bound,
    percentile_bootstrap_bound,
    profile_endpoint_bound,
)
from roacert.tail._bounds import default_k
from roacert.tail._gev import gev_ppf, gev_rvs

BLOCK = 8
CONFIDENCES = (0.9, 0.99)


def clopper_pearson(k, n, level=0.95):
    """Two-sided Clopper-Pearson interval of a binomial proportion."""
    a = (1.0 - level) / 2.0
    lo = 0.0 if k == 0 else stats.beta.ppf(a, k, n - k + 1)
    hi = 1.0 if k == n else stats.beta.ppf(1.0 - a, k + 1, n - k)
    return float(lo), float(hi)


# ---------------------------------------------------------------------------
# (a) synthetic GEV data
# ---------------------------------------------------------------------------


def synthetic_sample(xi, n, rng):
    """Raw values (n, BLOCK) whose row maxima are exactly GEV(0, 1, xi)."""
    u = rng.uniform(size=(n, BLOCK))
    # each raw value has the law G^(1/BLOCK), so a maximum of BLOCK of them has G
    # (u^(1/BLOCK) instead would give raw values G^BLOCK and maxima G^(BLOCK^2), a
    # GEV of the same shape and endpoint, scale BLOCK^(2 xi): the same coverage
    # indicators, relative excesses shrunk by that factor)
    raw = gev_ppf(u ** BLOCK, xi, 0.0, 1.0)
    return raw


def combined_bound(b_prof, b_ord, gof_passed, structural):
    """The rule of ``GEVTailEstimator(method="combined")`` (checked against it below)."""
    if structural:
        # a structural exponent carries the bound alone (the profile is only reported)
        return b_ord
    if not gof_passed:
        return math.inf
    return max(b_ord, b_prof)


SYNTHETIC_METHODS = ("profile", "order_stat(true a)", "order_stat(plug-in a)",
                     "combined(true a)", "combined(plug-in a)", "pot(raw, cross-check)",
                     "bootstrap(paper)")


def synthetic_study(reps, n_gof, n_boot, boot_ns, seed=0, ns=(50, 100, 200),
                    xis=(-0.3, -0.7, -1.0, -1.5), methods=SYNTHETIC_METHODS):
    """Coverage rows of the bound ``methods`` (names of ``SYNTHETIC_METHODS``).

    Work no chosen method needs (the GEV fit, the goodness of fit, the raw-value
    bound) is skipped, so a study of the order-statistic bound alone can afford
    thousands of repetitions. The goodness-of-fit and bootstrap seeds are drawn
    from the samples' generator when those run, so the samples of a study depend
    on its methods (the default set reproduces the stored logs).
    """
    unknown = set(methods) - set(SYNTHETIC_METHODS)
    if unknown:
        raise ValueError(f"unknown methods {sorted(unknown)}; choose from {SYNTHETIC_METHODS}")
    chosen = set(methods)
    need_fit = bool(chosen & {"order_stat(plug-in a)", "combined(true a)",
                            "combined(plug-in a)"})
    need_gof = bool(chosen & {"combined(true a)", "combined(plug-in a)"})
    need_profile = bool(chosen & {"profile", "combined(true a)", "combined(plug-in a)"})
    rng = np.random.default_rng(seed)
    rows = []
    for xi in xis:
        z_true = -1.0 / xi
        a_true = -1.0 / xi
        for n in ns:
            rec = {}  # (method, conf) -> list of bounds
            tim = {}

            def add(method, conf, value, dt, rec=rec, tim=tim):
                rec.setdefault((method, conf), []).append(value)
                tim.setdefault((method, conf), []).append(dt)

            checked = False
            for _ in range(reps):
                raw = synthetic_sample(xi, n, rng)
                x = raw.max(axis=1)
                t_fit = t_gof = t_p = 0.0
                if need_fit:
                    t0 = time.perf_counter()
                    fit = gev_fit(x)
                    t_fit = time.perf_counter() - t0
                    a_plug = math.inf if fit.shape >= 0 else -1.0 / fit.shape
                if need_gof:
                    t0 = time.perf_counter()
                    gof = gof_pvalues(x, fit, ("cvm",), n_boot=n_gof,
                                      random_state=int(rng.integers(2**31 - 1)))["cvm"]
                    t_gof = time.perf_counter() - t0
                    passed = gof.pvalue >= 0.05
                k = default_k(n)
                for conf in CONFIDENCES:
                    if need_profile:
                        t0 = time.perf_counter()
                        bp = profile_endpoint_bound(x, conf).value
                        t_p = time.perf_counter() - t0
                    t0 = time.perf_counter()
                    bo_true = order_statistic_bound(x, conf, k=k, tail_exponent=a_true).value
                    t_o = time.perf_counter() - t0
                    if need_fit:
                        t0 = time.perf_counter()
                        bo_plug = order_statistic_bound(x, conf, k=k,
                                                        tail_exponent=a_plug).value
                        t_o_plug = time.perf_counter() - t0
                    if "profile" in chosen:
                        add("profile", conf, bp, t_fit + t_p)
                    if "order_stat(true a)" in chosen:
                        add("order_stat(true a)", conf, bo_true, t_o)
                    if "order_stat(plug-in a)" in chosen:
                        add("order_stat(plug-in a)", conf, bo_plug, t_fit + t_o_plug)
                    if "combined(true a)" in chosen:
                        add("combined(true a)", conf, combined_bound(bp, bo_true, passed, True),
                            t_fit + t_gof + t_p + t_o)
                    if "combined(plug-in a)" in chosen:
                        add("combined(plug-in a)", conf, combined_bound(bp, bo_plug, passed,
                                                                         False),
                            t_fit + t_gof + t_p + t_o)
                    if "pot(raw, cross-check)" in chosen:
                        t0 = time.perf_counter()
                        bpot = gpd_endpoint_bound(raw.ravel(), conf).value
                        add("pot(raw, cross-check)", conf, bpot, time.perf_counter() - t0)
                    if n in boot_ns and "bootstrap(paper)" in chosen:
                        t0 = time.perf_counter()
                        bb = percentile_bootstrap_bound(
                            x, conf, n_boot, random_state=int(rng.integers(2**31 - 1))).value
                        add(f"bootstrap(paper, B={n_boot})", conf, bb,
                            time.perf_counter() - t0)
                    if not checked and need_gof:
                        # The combined rule above is the estimator's: check it once.
                        for a_s, structural in ((a_true, True), (None, False)):
                            est = GEVTailEstimator(confidence=conf, n_gof_bootstrap=n_gof,
                                                   tail_exponent=a_s, random_state=0).fit(x)
                            want = combined_bound(est.bound_profile_,
                                                  est.bound_order_statistic_,
                                                  est.gof_passed_, structural)
                            if not (want == est.upper_bound_ or not est.converged_):
                                raise AssertionError("combined rule differs from the estimator")
                checked = True
            for (method, conf), vals in rec.items():
                v = np.asarray(vals)
                cov = int(np.sum(v >= z_true))
                lo, hi = clopper_pearson(cov, v.size)
                fin = np.isfinite(v)
                exc = (v[fin] - z_true) / z_true
                rows.append(dict(xi=xi, n=n, method=method, conf=conf, reps=v.size,
                                 cover=cov / v.size, lo=lo, hi=hi,
                                 inf=float(np.mean(~fin)),
                                 exc_mean=float(np.mean(exc)) if exc.size else math.nan,
                                 exc_med=float(np.median(exc)) if exc.size else math.nan,
                                 ms=1e3 * float(np.mean(tim[(method, conf)]))))
    return rows


def print_synthetic(rows):
    print(f"{'xi':>5} {'n':>4} {'method':<24} {'conf':>5} {'cover':>6} "
          f"{'CP95 interval':>15} {'ok':>3} {'inf':>5} {'exc_mean':>9} {'exc_med':>9} "
          f"{'ms/fit':>7}")
    for r in rows:
        key = f"xi={r['xi']} n={r['n']} {r['method']} conf={r['conf']}"
        emit(f"coverage | {key}", r["cover"])
        emit(f"median excess | {key}", r["exc_med"])
        emit(f"time per fit | {key}", r["ms"], "ms")
        ok = "yes" if r["hi"] >= r["conf"] else "NO"
        print(f"{r['xi']:>5} {r['n']:>4} {r['method']:<24} {r['conf']:>5} "
              f"{r['cover']:>6.3f} [{r['lo']:.3f}, {r['hi']:.3f}] {ok:>3} {r['inf']:>5.2f} "
              f"{r['exc_mean']:>9.2e} {r['exc_med']:>9.2e} {r['ms']:>7.1f}")
    print("ok: the nominal level lies at or below the upper end of the 95% interval; "
          "exc = (bound - z*)/z* over finite bounds, z* = -1/xi")


# ---------------------------------------------------------------------------
# (b) goodness of fit: size and power
# ---------------------------------------------------------------------------


def _reversed_weibull(rng, shape, a):
    """-E^(1/a): P(X > -eps) ~ eps^a, endpoint 0."""
    return -rng.standard_exponential(shape) ** (1.0 / a)


GOF_CASES = {
    "H0 GEV xi=-0.3": lambda rng, n: gev_rvs(-0.3, 0, 1, size=n, random_state=rng),
    "H0 GEV xi=-0.7": lambda rng, n: gev_rvs(-0.7, 0, 1, size=n, random_state=rng),
    "H0 GEV xi=-1.0": lambda rng, n: gev_rvs(-1.0, 0, 1, size=n, random_state=rng),
    "H0 Gumbel (xi=0)": lambda rng, n: gev_rvs(0.0, 0, 1, size=n, random_state=rng),
    # Two populations of block maxima (a second, less frequent basin).
    "mixture 0.85/0.15": lambda rng, n: np.where(
        rng.uniform(size=n) < 0.85, gev_rvs(-0.5, 0, 1, size=n, random_state=rng),
        gev_rvs(-0.5, 1.5, 0.3, size=n, random_state=rng)),
    # A higher basin reached rarely: 2% of raw values, block maxima of 8.
    "two-component tail": lambda rng, n: np.max(np.where(
        rng.uniform(size=(n, BLOCK)) < 0.02,
        0.15 + 0.1 * _reversed_weibull(rng, (n, BLOCK), 1.0),
        _reversed_weibull(rng, (n, BLOCK), 1.0)), axis=1),
    # Dithered chain results at three local maxima (heights 0, -0.1, -0.3).
    "three dithered basins": lambda rng, n: np.max(
        rng.choice([0.0, -0.1, -0.3], p=[0.05, 0.25, 0.7], size=(n, BLOCK))
        - 0.05 * rng.chisquare(2, size=(n, BLOCK)), axis=1),
    # Outside the restricted shape range, forced into xi in [-1, 0].
    "Frechet xi=+0.2": lambda rng, n: gev_rvs(0.2, 0, 1, size=n, random_state=rng),
    "Weibull xi=-1.3": lambda rng, n: gev_rvs(-1.3, 0, 1, size=n, random_state=rng),
}


GOF_COLUMNS = ("ks", "cvm", "ad", "ks_plugin")


def gof_study(reps, n_gof, n=100, seed=1):
    """Rejection rates at 5% of the calibrated tests, and of the paper's plug-in KS.

    ``ks_plugin`` is scipy's KS p-value with the restricted MLE's parameters plugged
    in, as the paper does: the package never computes it, and this column shows why.
    It uses no random numbers, so the other columns are those of a study without it.
    """
    rng = np.random.default_rng(seed)
    rows = []
    for name, draw in GOF_CASES.items():
        rej = {s: 0 for s in GOF_COLUMNS}
        for _ in range(reps):
            x = np.asarray(draw(rng, n), dtype=float)
            res = gof_pvalues(x, None, ("ks", "cvm", "ad"), n_boot=n_gof,
                              random_state=int(rng.integers(2**31 - 1)))
            for s in ("ks", "cvm", "ad"):
                rej[s] += res[s].pvalue < 0.05 + 1e-12
            fit = gev_fit(x)
            plug = stats.kstest(x, stats.genextreme(-fit.shape, fit.loc, fit.scale).cdf)
            rej["ks_plugin"] += plug.pvalue < 0.05
        rows.append(dict(case=name, reps=reps, **{s: rej[s] / reps for s in rej}))
    return rows


def print_gof(rows):
    print(f"{'case':<28} {'reps':>5} {'KS':>6} {'CvM':>6} {'AD':>6} {'KS plug-in':>10}   "
          "(rejection rate at 5%; plug-in: fitted parameters in scipy's KS, the paper's)")
    for r in rows:
        for test in GOF_COLUMNS:
            emit(f"rejection rate | {r['case']} {test}", r[test])
        print(f"{r['case']:<28} {r['reps']:>5} {r['ks']:>6.3f} {r['cvm']:>6.3f} "
              f"{r['ad']:>6.3f} {r['ks_plugin']:>10.3f}")
    alt = [r for r in rows if not r["case"].startswith("H0")]
    if alt:
        print(f"{'mean power over alternatives':<28} {'':>5} "
              + " ".join(f"{np.mean([r[s] for r in alt]):>6.3f}" for s in GOF_COLUMNS[:3])
              + f" {np.mean([r['ks_plugin'] for r in alt]):>10.3f}")


# ---------------------------------------------------------------------------
# (c) end to end on ground truth
# ---------------------------------------------------------------------------


def e2e_study(quick, seeds):
    from roacert import BisectionSearch, LangevinSampler, ROACertifier
    from roacert.ground_truth import linear_quadratic_case, separable_cubic_case

    if quick:
        sampler = LangevinSampler(n_chains=512, n_steps=150, n_polish_steps=400)
        lin_dims, sep_dims = (10, 100), (2, 10)
    else:
        sampler = LangevinSampler()
        lin_dims, sep_dims = (10, 100, 500), (2, 10, 50)
    print(f"# sampler: {sampler!r}; confidence 0.99 (default); region sublevel")
    print(f"{'case':<22} {'N':>4} {'rho/rho*':>8} {'runs':>4} {'bound>=exact':>12} "
          f"{'certified':>9} {'statuses':<28} {'med rel excess':>14} {'s/level':>8} {'warned':>6} "
          f"{'core floor':>10}")
    rows = []
    cases = [("linear_quadratic", N, None) for N in lin_dims]
    cases += [("separable_cubic", N, f) for N in sep_dims for f in (0.9, 1.1)]
    for kind, N, frac in cases:
        res = []
        n_seeds = seeds if not (N >= 100) else max(1, seeds // 3)
        for s in range(n_seeds):
            if kind == "linear_quadratic":
                case = linear_quadratic_case(N, random_state=s)
                rho = 1.0
                exact = case.exact("sublevel", rho)
            else:
                case = separable_cubic_case(N, random_state=s)
                rho = frac * case.rho_star
                exact = case.exact("sublevel", rho)
            t0 = time.perf_counter()
            lr = ROACertifier(sampler=sampler, random_state=s).certify_level(
                case.system, case.V, rho)
            dt = time.perf_counter() - t0
            res.append((lr, exact, dt))
        # the chains' bound, before the exact floor at the limit at the origin
        chains = [lr.upper_bound_chains for lr, _, _ in res]
        valid = [b >= ex for b, (lr, ex, _) in zip(chains, res, strict=True)
                 if lr.status != "rejected"]
        exc = [(b - ex) / abs(ex) for b, (_, ex, _) in zip(chains, res, strict=True)
               if np.isfinite(b)]
        floored = sum(bool(lr.tail.get("core_floor")) for lr, _, _ in res)
        statuses = {}
        for lr, _, _ in res:
            statuses[lr.status] = statuses.get(lr.status, 0) + 1
        # A certified level above rho* is wrong; below rho* every status is allowed.
        wrong = sum(lr.certified and ex >= 0 for lr, ex, _ in res)
        st = ", ".join(f"{k} {v}" for k, v in sorted(statuses.items()))
        key = f"{kind} N={N}" + (f" rho/rho*={frac}" if frac else "")
        emit(f"bound covers | {key}", np.mean(valid) if valid else None)
        emit(f"median excess | {key}", np.median(exc) if exc else None)
        emit(f"time per level | {key}", np.mean([d for _, _, d in res]), "s")
        vtxt = f"{sum(valid)}/{len(valid)}" if valid else "-"
        print(f"{kind:<22} {N:>4} {('%.2f' % frac) if frac else '-':>8} {len(res):>4} "
              f"{vtxt:>12} {sum(lr.certified for lr, _, _ in res):>9} {st:<28} "
              f"{(np.median(exc) if exc else math.nan):>14.2e} "
              f"{np.mean([d for _, _, d in res]):>8.1f} "
              f"{sum(bool(lr.evidence.get('warning')) for lr, _, _ in res):>6} "
              f"{floored:>10}"
              + (f"  WRONG CERTIFICATES: {wrong}" if wrong else ""))
        rows.append(dict(kind=kind, N=N, frac=frac, res=res))

    print("# ROACertifier.fit on separable_cubic: certified level vs rho* (exact)")
    print(f"{'N':>4} {'seed':>4} {'certified_rho':>13} {'rho*':>8} {'ratio':>6} "
          f"{'valid':>5} {'levels':>6} {'fit_s':>7}")
    fit_dims = (2,) if quick else (2, 5, 10)
    for N in fit_dims:
        for s in range(max(1, seeds // 2) if quick else seeds):
            case = separable_cubic_case(N, random_state=s)
            cert = ROACertifier(sampler=sampler, random_state=s,
                                search=BisectionSearch(rtol=0.02))
            t0 = time.perf_counter()
            cert.fit(case.system, case.V)
            dt = time.perf_counter() - t0
            ratio = cert.certified_rho_ / case.rho_star
            emit(f"fit level / exact | separable_cubic N={N} seed={s}", ratio)
            emit(f"fit time | separable_cubic N={N} seed={s}", dt, "s")
            print(f"{N:>4} {s:>4} {cert.certified_rho_:>13.5g} {case.rho_star:>8.5g} "
                  f"{ratio:>6.3f} {str(ratio <= 1.0):>5} {len(cert.history_):>6} {dt:>7.1f}")
    return rows


# ---------------------------------------------------------------------------
# (d) timing of one level's statistics
# ---------------------------------------------------------------------------


def basins_study(reps, seed=3, n=1024, block=8, conf=0.99, d=10):
    rng = np.random.default_rng(seed)
    print(f"{'p (share of chains in the top basin)':>36} {'coverage':>9} {'CP95 interval':>15} "
          f"{'1-(1-p)^n':>10}")
    for hits_expected in (1, 3, 10):
        p = hits_expected / n
        covered = 0
        for _ in range(reps):
            top = rng.uniform(size=n) < p
            v = np.where(top, 0.0, -0.01) - 1e-6 * rng.chisquare(d, n)
            m = v[: n // block * block].reshape(-1, block).max(axis=1)
            b = order_statistic_bound(m, conf, k=default_k(m.size), tail_exponent=(d + 1) / 2,
                                      allow_atoms=True).value
            covered += b >= 0.0
        lo, hi = clopper_pearson(covered, reps)
        emit(f"coverage | top basin {hits_expected}/{n} chains", covered / reps)
        print(f"{f'{hits_expected}/{n}':>36} {covered / reps:>9.3f} [{lo:.3f}, {hi:.3f}] "
              f"{1 - (1 - p) ** n:>10.3f}")
    print(f"nominal {conf}; escape_mass at delta = 1e-4: ln(1e4)/{n} = {math.log(1e4) / n:.4f} "
          f"= {math.log(1e4):.1f}/{n} chains")
    # the statement above needs the top basin's values to be concentrated (polished
    # chains at their local maximum, a dither-sized spread): with a spread comparable
    # to the gap below it and fewer than k block maxima from the top basin, the k
    # order statistics the bound reads mix the basins and it undercovers even when
    # the basin was seen
    print("\ntop basin's spread against the gap g = 0.01 to the next one (values: basin "
          "height - spread * U, U uniform; bound a = 1.5, d = 2)")
    print(f"{'spread / gap':>12} {'chains in top basin':>20} {'coverage':>9} "
          f"{'CP95 interval':>15} {'1-(1-p)^n':>10}")
    gap = 0.01
    for ratio in (1e-4, 0.1, 1.0):
        for hits_expected in (2, 5, 20):
            p = hits_expected / n
            covered = 0
            for _ in range(reps):
                top = rng.uniform(size=n) < p
                v = np.where(top, 0.0, -gap) - ratio * gap * rng.uniform(size=n)
                m = v[: n // block * block].reshape(-1, block).max(axis=1)
                b = order_statistic_bound(m, conf, k=default_k(m.size), tail_exponent=1.5,
                                          allow_atoms=True).value
                covered += b >= 0.0
            lo, hi = clopper_pearson(covered, reps)
            emit(f"coverage | spread/gap={ratio:g} top basin {hits_expected}/{n} chains",
                 covered / reps)
            print(f"{ratio:>12g} {f'{hits_expected}/{n}':>20} {covered / reps:>9.3f} "
                  f"[{lo:.3f}, {hi:.3f}] {1 - (1 - p) ** n:>10.3f}")


def timing_study(repeats=5):
    print(f"{'xi':>5} {'n':>4} {'conf':>7} {'n_gof':>5} {'s/level (median)':>16} "
          f"{'s (max)':>8}   [{load()}]")
    for xi in (-0.3, -0.7, -1.5):
        x = gev_rvs(xi, 0.0, 1.0, size=100, random_state=3)
        ts = []
        for r in range(repeats):
            t0 = time.perf_counter()
            GEVTailEstimator(confidence=0.9999, random_state=r).fit(x, dimension=2)
            ts.append(time.perf_counter() - t0)
        emit(f"time per level | xi={xi} n=100 conf=0.9999", np.median(ts), "s")
        print(f"{xi:>5} {100:>4} {0.9999:>7} {199:>5} {np.median(ts):>16.3f} {max(ts):>8.3f}")


STUDIES = ["synthetic", "gof", "e2e", "basins", "timing", "core-limit"]


def add_arguments(ap):
    ap.add_argument("--only", nargs="+", choices=STUDIES, default=STUDIES,
                    help="the studies to run (default: all; --quick makes each small)")
    ap.add_argument("--reps", type=int, default=None, help="repetitions of synthetic/gof")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--methods", nargs="+", choices=SYNTHETIC_METHODS,
                    default=list(SYNTHETIC_METHODS),
                    help="bounds of the synthetic study (the work the others need is skipped)")
    ap.add_argument("--core-seeds", type=int, default=4,
                    help="seeds per case and level of the core-limit study")


QUICK = dict(core_seeds=1)


def run(args):
    q = args.quick
    print(f"coverage study | {'quick' if q else 'full'}")
    if "timing" in args.only:
        print("\n## Time per level: GEVTailEstimator().fit(100 maxima, dimension=2), "
              "bound + goodness of fit")
        timing_study()
    if "synthetic" in args.only:
        reps = args.reps or (50 if q else 500)
        n_gof = 49 if q else 199
        n_boot = 200 if q else 1000
        boot_ns = (50,) if q else (50, 100, 200)
        print(f"\n## (a) Synthetic GEV(0, 1, xi): {reps} repetitions per cell, "
              f"GOF refits {n_gof}, bootstrap resamples {n_boot}  [{load()}]")
        t0 = time.perf_counter()
        print_synthetic(synthetic_study(reps, n_gof, n_boot, boot_ns, seed=args.seed,
                                        methods=args.methods))
        print(f"# {time.perf_counter() - t0:.0f} s  [{load()}]")
    if "gof" in args.only:
        reps = args.reps or (40 if q else 400)
        n_gof = 99 if q else 199
        print(f"\n## (b) Goodness of fit at n = 100: {reps} repetitions, {n_gof} refits "
              f"[{load()}]")
        t0 = time.perf_counter()
        print_gof(gof_study(reps, n_gof, seed=args.seed + 1))
        print(f"# {time.perf_counter() - t0:.0f} s  [{load()}]")
    if "e2e" in args.only:
        print(f"\n## (c) End to end on ground truth  [{load()}]")
        t0 = time.perf_counter()
        e2e_study(q, seeds=3 if q else 10)
        print(f"# {time.perf_counter() - t0:.0f} s  [{load()}]")
    if "basins" in args.only:
        reps = args.reps or (500 if q else 2000)
        print(f"\n## (d) A basin the chains rarely reach: {reps} repetitions  [{load()}]")
        t0 = time.perf_counter()
        basins_study(reps)
        print(f"# {time.perf_counter() - t0:.0f} s  [{load()}]")
    if "core-limit" in args.only:
        print(f"\n## (e) Levels whose supremum is the limit at the origin: {args.core_seeds} "
              f"seeds per case and level  [{load()}]")
        t0 = time.perf_counter()
        core_limit_study(args.core_seeds)
        print(f"# {time.perf_counter() - t0:.0f} s  [{load()}]")
