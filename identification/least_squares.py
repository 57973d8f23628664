"""Weighted linear least squares with honest standard errors.

Solves min ||W^(1/2) (y - A theta)|| with a column-scaled lstsq (never inv(A^T A)); the
covariance comes from the SVD of the same scaled matrix. Filtered, oversampled flight data are
not independent samples, so the covariance is heteroscedasticity-and-autocorrelation consistent
(HAC): the sandwich (A^T A)^-1 S (A^T A)^-1 with S the long-run covariance of the scores a_t e_t
by batch means over contiguous blocks (Bartlett-type; block length 4 x the residual correlation
length, at least 20 blocks). It is never smaller than the classic covariance with the effective
sample count n_eff = n / (1 + 2 sum_k rho_k) (residual autocorrelation summed to its first zero).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from identification.estimate import FitQuality
from logtool.errors import LogtoolError


class IdentificationError(LogtoolError):
    """Identification cannot run on this input (missing channel, bad airframe, no usable data)."""


@dataclass(frozen=True, slots=True)
class LsResult:
    """Least-squares solution.

    Attributes:
        theta: Parameters, shape (p,).
        cov: Parameter covariance, shape (p, p), from the residual variance and n_eff.
        names: Parameter labels, shape (p,).
        quality: R^2, residual RMS, condition number, n and n_eff.
        residual: y - A theta, shape (n,).
    """

    theta: np.ndarray
    cov: np.ndarray
    names: tuple[str, ...]
    quality: FitQuality
    residual: np.ndarray

    @property
    def stderr(self) -> np.ndarray:
        """Return one standard error per parameter."""
        return np.sqrt(np.clip(np.diag(self.cov), 0.0, None))

    def __getitem__(self, name: str) -> tuple[float, float]:
        """Return (value, stderr) of parameter `name`."""
        i = self.names.index(name)
        return float(self.theta[i]), float(self.stderr[i])


def correlation_length(residual: np.ndarray, *, max_lag: int = 2000) -> tuple[float, int]:
    """Return (tau = 1 + 2 sum rho_k, first lag where rho <= 0) of the residual autocorrelation."""
    r = np.asarray(residual, dtype=np.float64) - np.mean(residual)
    n = len(r)
    if n < 8 or not np.any(r):
        return 1.0, 1
    # zero padding to n + max_lag keeps the circular wrap out of the lags read
    m = int(2 ** np.ceil(np.log2(n + min(n, max_lag))))
    spec = np.fft.rfft(r, m)
    acf = np.fft.irfft(spec * np.conj(spec), m)[: min(n, max_lag)]
    rho = acf / acf[0]
    below = np.nonzero(rho <= 0.0)[0]
    k_end = int(below[0]) if len(below) else len(rho)
    tau = 1.0 + 2.0 * float(np.sum(rho[1:k_end]))
    return max(tau, 1.0), max(k_end, 1)


def effective_samples(residual: np.ndarray, *, max_lag: int = 2000) -> float:
    """Return n / (1 + 2 sum rho_k), the residual autocorrelation summed up to its first zero."""
    return float(len(residual) / correlation_length(residual, max_lag=max_lag)[0])


def hac_scores_cov(scores: np.ndarray, block: int) -> np.ndarray:
    """Return the long-run covariance sum_t sum_s E[u_t u_s^T] of scores (n, p) by batch means."""
    n, p = scores.shape
    block = int(min(max(block, 1), max(n // 20, 1)))
    nb = n // block
    sums = scores[: nb * block].reshape(nb, block, p).sum(axis=1)
    sums -= sums.mean(axis=0)
    return sums.T @ sums * (n / (nb * block)) * nb / max(nb - p, 1)


def fit(A: np.ndarray, y: np.ndarray, names: Sequence[str], *,
        weights: np.ndarray | None = None, floor: bool = True) -> LsResult:
    """Solve the weighted least-squares problem y ~ A theta.

    Args:
        A: Regressors, shape (n, p).
        y: Regressand, shape (n,).
        names: One label per column of A.
        weights: Optional non-negative sample weights, shape (n,).
        floor: Keep the covariance at least the classic n_eff one. Off for rows that are
            differences over shared end points (window integrals of a velocity): their
            errors cancel in sums of neighbours, which only the HAC sees.

    Raises:
        IdentificationError: Fewer samples than parameters, or non-finite data.
    """
    A = np.asarray(A, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if A.ndim == 1:
        A = A[:, None]
    n, p = A.shape
    if n <= p:
        msg = f'least squares needs more samples than parameters ({n} <= {p})'
        raise IdentificationError(msg)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(y))):
        msg = 'least squares got non-finite regressors or regressand'
        raise IdentificationError(msg)
    sw = np.ones(n) if weights is None else np.sqrt(np.clip(weights, 0.0, None))
    # unweighted: the same numbers without the (n, p) products by 1
    Aw, yw = (A, y) if weights is None else (A * sw[:, None], y * sw)
    scale = np.linalg.norm(Aw, axis=0)
    scale[scale == 0] = 1.0
    As = Aw / scale
    # one SVD gives the solution (as lstsq's, singular values below its default cut-off
    # dropped) and the covariance
    u, sv, vt = np.linalg.svd(As, full_matrices=False)
    keep = sv > np.finfo(np.float64).eps * max(n, p) * sv[0]
    theta_s = vt[keep].T @ ((u[:, keep].T @ yw) / sv[keep])
    condition = float(sv[0] / sv[-1]) if sv[-1] > sv[0] * 1e-15 else float('inf')
    theta = theta_s / scale
    resid_w = yw - Aw @ theta
    resid = resid_w if weights is None else y - A @ theta
    tau, k_end = correlation_length(resid_w)
    n_eff = float(n / tau)
    dof = max(n_eff - p, 1.0)
    sigma2 = float(resid_w @ resid_w) / n * n_eff / dof  # per-sample variance, small-n corrected
    # cov = sigma2 (A^T A)^-1 (n / n_eff), from the SVD of the column-scaled matrix
    if condition == float('inf'):
        cov = np.full((p, p), np.inf)
    else:
        cov_s = (vt.T / sv**2) @ vt * sigma2 * (n / n_eff)
        bread = (vt.T / sv**2) @ vt
        meat = hac_scores_cov(As * resid_w[:, None], 4 * k_end)
        cov_hac = bread @ meat @ bread
        # never below the n_eff covariance: batch means underestimate with few blocks
        d_hac = np.maximum(np.diag(cov_hac), 1e-300)
        up = np.sqrt(np.maximum(np.diag(cov_s) / d_hac, 1.0)) if floor else np.ones(p)
        cov_s = cov_hac * np.outer(up, up)
        cov = cov_s / np.outer(scale, scale)
    ybar = np.average(y, weights=None if weights is None else sw**2)
    ss_tot = float(np.sum((y - ybar) ** 2 if weights is None else sw**2 * (y - ybar) ** 2))
    ss_res = float(resid_w @ resid_w)
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else float('nan')
    rms = float(np.sqrt(np.mean(resid**2)))
    quality = FitQuality(r2=r2, rms=rms, condition=condition, n=n, n_eff=n_eff)
    return LsResult(theta, cov, tuple(names), quality, resid)


def richardson_error(fine: np.ndarray, coarse: np.ndarray) -> np.ndarray:
    """Discretisation error of a second-order estimate (trapezoid means, linear interpolation
    of sampled data) from the same fit on every second sample: that one errs 4x as much, so a
    third of their difference is the fine one's (Richardson)."""
    return np.abs(np.asarray(coarse) - np.asarray(fine)) / 3.0
