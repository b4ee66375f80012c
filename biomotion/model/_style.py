"""Sampled running styles: how individual runners deviate from the conditional mean.

The generator's cycle for some inputs is the *conditional mean*: the average
runner with those inputs.  Real runners differ from it by a style of their
own that no input predicts.  :class:`StyleModel` learns the distribution of
those deviations in PC scores (of every PC of step 4's PCA by default, or the
retained ones: the generator's ``style_components``), as two parts
(a one-way random-effects model of the deviations ``d_ij`` of runner ``i``'s
trial ``j``):

``d_ij = u_i + e_ij``,  ``u_i ~ N(0, Sigma_u)`` (the runner's style, the same
at every speed), ``e_ij ~ N(0, Sigma_e)`` (trial to trial).

The deviations are each training runner's strides minus the prediction of
the step 5 fitted *without that runner* (leave-one-runner-out, with the
choices step 5 made on all training runners kept: PLS components and gender
terms, or the mixed model's penalty, degree and symmetry), so that a sampled
individual lies as far from the generator's prediction as a runner it never
saw does, the model's own error included.  ``Sigma_e`` is the pooled
within-runner covariance (``n - R`` degrees of freedom); ``Sigma_u`` is the
covariance of the runner means net of the stride noise they carry,
``cov(d_i.) - mean(1 / n_i) Sigma_e``.  With 8-18 runners a sample covariance
of 6-12 PC scores is poorly conditioned, so both are shrunk by Ledoit and
Wolf's (2004) rule towards their diagonal (the correlations towards 0, the
variances kept; ``sklearn.covariance.ledoit_wolf_shrinkage`` on the
standardised deviations), and ``Sigma_u`` is projected on the positive
semi-definite matrices (negative eigenvalues set to 0).

A :class:`Style` is who a sampled individual is: a seed and an index give
the standard normal draws ``z_u`` and ``z_e``, and the deviation is
``z_u Sigma_u^(1/2) + z_e Sigma_e^(1/2)`` (symmetric square roots, so the
draw does not depend on an eigenvector's sign).  The same Style at another
speed or height is the same person: only the conditional mean changes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from numbers import Integral

import numpy as np

from ..core._limits import MAX_INDIVIDUALS, MAX_SEED

__all__ = ["Style", "StyleModel"]

#: Most PCs a style model spans (``style_components="all"``): past about a hundred the
#: trailing components of a cohort hold rounding, not runners.
MAX_STYLE_COMPONENTS = 100


def _index(name: str, value, high: int) -> int:
    """A whole number in [0, high], or a ValueError naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, Integral) \
            or not 0 <= int(value) <= high:
        raise ValueError(f"{name}={value!r}; expected a whole number 0-{high}")
    return int(value)


@dataclass(frozen=True)
class Style:
    """Who a sampled individual is: reproducible standard normal draws.

    Parameters
    ----------
    seed : int
        0 to :data:`biomotion.LIMITS` ``["seed"]`` high.
    index : int
        Which individual of that seed (``gen.sample(..., seed=s)`` gives
        individual ``i`` the style ``Style(s, i)``).
    stride : int
        Which draw of the stride-to-stride part (the runner-level part is the
        same for every ``stride``).

    The draws come from ``numpy.random.default_rng`` seeded with
    ``[seed, index, 1]`` (runner) and ``[seed, index, 2, stride + 1]``
    (stride), so they are the same on every machine with the same numpy,
    whatever the model's number of components (a longer draw starts with the
    shorter one).
    """

    seed: int
    index: int = 0
    stride: int = 0

    def __post_init__(self):
        object.__setattr__(self, "seed", _index("seed", self.seed, MAX_SEED))
        object.__setattr__(self, "index", _index("index", self.index, MAX_SEED))
        object.__setattr__(self, "stride", _index("stride", self.stride, MAX_SEED))

    def normals(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``(z_u, z_e)``, each shape (k,): the runner-level and the stride draws."""
        z_u = np.random.default_rng([self.seed, self.index, 1]).standard_normal(k)
        z_e = np.random.default_rng([self.seed, self.index, 2, self.stride + 1]).standard_normal(k)
        return z_u, z_e

    def next_stride(self) -> "Style":
        """The same runner, the next stride-to-stride draw."""
        return replace(self, stride=self.stride + 1)

    def __str__(self) -> str:
        return f"seed {self.seed}, individual {self.index}" + (
            f", stride draw {self.stride}" if self.stride else "")


def styles(n, seed) -> list[Style]:
    """``Style(seed, i)`` for ``i < n``: the individuals of ``gen.sample(..., n, seed)``."""
    n = _index("n", n, MAX_INDIVIDUALS)
    if n < 1:
        raise ValueError(f"n={n!r}; expected 1-{MAX_INDIVIDUALS} individuals")
    return [Style(seed, i) for i in range(n)]


def _sqrt_psd(S: np.ndarray) -> np.ndarray:
    """Symmetric square root of a symmetric matrix, negative eigenvalues taken as 0."""
    w, Q = np.linalg.eigh(0.5 * (S + S.T))
    return (Q * np.sqrt(np.clip(w, 0.0, None))) @ Q.T


def _psd(S: np.ndarray) -> np.ndarray:
    """The nearest (Frobenius) positive semi-definite matrix."""
    w, Q = np.linalg.eigh(0.5 * (S + S.T))
    return (Q * np.clip(w, 0.0, None)) @ Q.T


def _shrunk(X: np.ndarray, dof: int) -> tuple[np.ndarray, float]:
    """Covariance of rows ``X`` (already centred, ``dof`` degrees of freedom) shrunk towards its
    diagonal by the Ledoit-Wolf intensity of the standardised columns; (cov, intensity)."""
    from sklearn.covariance import ledoit_wolf_shrinkage

    S = X.T @ X / dof
    sd = np.sqrt(np.diag(S))
    live = sd > 0
    if live.sum() < 2 or len(X) < 2:
        return S, 0.0
    Z = X[:, live] / sd[live]
    delta = float(ledoit_wolf_shrinkage(Z, assume_centered=True))
    R = Z.T @ Z / dof
    Rs = (1 - delta) * R + delta * np.diag(np.diag(R))
    out = np.zeros_like(S)
    out[np.ix_(live, live)] = Rs * np.outer(sd[live], sd[live])
    return out, delta


class StyleModel:
    """The distribution of runners' deviations from the conditional mean, in PC scores (s PCs).

    Fitted by :meth:`BioMotionGenerator.fit` (``gen.style_``); see the module
    docstring for the model and docs/model.md for its assumptions.

    Attributes
    ----------
    runner_cov_ : ndarray, shape (s, s)
        ``Sigma_u``, the runner-level covariance (scores on the generator's
        ``style_loadings_``).
    stride_cov_ : ndarray, shape (s, s)
        ``Sigma_e``, the stride-to-stride (trial-to-trial) covariance.
    shrinkage_ : tuple of float
        Ledoit-Wolf intensities of (runner means, within-runner deviations).
    n_runners_, n_observations_ : int
        What it was estimated from.
    source_ : str
        ``"leave-one-runner-out"`` or ``"in-sample"`` (too few runners for the
        former: the spread is then underestimated).
    """

    def fit(self, deviations: np.ndarray, groups, source: str) -> "StyleModel":
        """Estimate ``Sigma_u`` and ``Sigma_e`` from deviations (n, k) of runners ``groups``."""
        D = np.asarray(deviations, dtype=float)
        codes, counts = np.unique(np.asarray(groups), return_inverse=True, return_counts=True)[1:]
        n, k = D.shape
        R = len(counts)
        means = np.zeros((R, k))
        np.add.at(means, codes, D)
        means /= counts[:, None]
        within = D - means[codes]
        if n - R >= 1:
            stride, s_e = _shrunk(within, n - R)
        else:  # one stride per runner: its noise cannot be told from its style
            stride, s_e = np.zeros((k, k)), 0.0
        if R >= 2:
            centred = means - means.mean(axis=0)
            between, s_u = _shrunk(centred, R - 1)
            runner = _psd(between - np.mean(1.0 / counts) * stride)
        else:
            runner, s_u = np.zeros((k, k)), 0.0
        self._set(runner, stride, (s_u, s_e), R, n, source)
        return self

    @classmethod
    def empty(cls, source: str) -> "StyleModel":
        """A style model of no PC that cannot sample (``available`` False), saying why."""
        out = cls()
        out._set(np.zeros((0, 0)), np.zeros((0, 0)), (0.0, 0.0), 0, 0, source)
        return out

    def _set(self, runner, stride, shrinkage, n_runners, n_observations, source) -> None:
        """The fitted state (at fit and when a model file is read)."""
        self.runner_cov_ = np.asarray(runner, dtype=float)
        self.stride_cov_ = np.asarray(stride, dtype=float)
        self.shrinkage_ = tuple(float(s) for s in shrinkage)
        self.n_runners_ = int(n_runners)
        self.n_observations_ = int(n_observations)
        self.source_ = str(source)
        self._factors = (_sqrt_psd(self.runner_cov_), _sqrt_psd(self.stride_cov_))

    @property
    def n_components(self) -> int:
        return self.runner_cov_.shape[0]

    @property
    def available(self) -> bool:
        """Whether individuals can be sampled (at least two runners and one component)."""
        return self.n_runners_ >= 2 and self.n_components > 0

    def normals(self, styles) -> tuple[np.ndarray, np.ndarray]:
        """The styles' draws ``(Z_u, Z_e)``, each shape (m, k)."""
        k = self.n_components
        Z = np.empty((2, len(styles), k))
        for i, style in enumerate(styles):
            Z[0, i], Z[1, i] = style.normals(k)
        return Z[0], Z[1]

    def deviations(self, styles) -> np.ndarray:
        """PC-score deviations ``z_u Sigma_u^(1/2) + z_e Sigma_e^(1/2)``, shape (m, k)."""
        Zu, Ze = self.normals(styles)
        return Zu @ self._factors[0] + Ze @ self._factors[1]

    def summary_lines(self, n_retained: int) -> list[str]:
        """Lines of :meth:`BioMotionGenerator.summary` (``n_retained``: the PCA's count)."""
        if not self.available:
            return ["  style model: none (fewer than two runners or no retained PC): "
                    "sample() is not available"]
        u, e = np.trace(self.runner_cov_), np.trace(self.stride_cov_)
        share = u / (u + e) if u + e > 0 else float("nan")
        return [f"  style model: runner-level and stride-to-stride covariance of "
                f"{self.source_} deviations in {self.n_components} PCs ("
                + ("the retained ones" if self.n_components == n_retained else
                   f"the {n_retained} retained and {self.n_components - n_retained} more")
                + f"), from "
                f"{self.n_runners_} runners ({self.n_observations_} strides); runner-level "
                f"share of the variance {100 * share:.0f} %; Ledoit-Wolf shrinkage "
                f"{self.shrinkage_[0]:.2f} (runners), {self.shrinkage_[1]:.2f} (strides)"]


def style_deviations(step5, data, obs, design: np.ndarray, factors, pca
                     ) -> tuple[np.ndarray, np.ndarray, str]:
    """The deviations the style model is fitted on: ``(D (n, k), runners (n,), source)``.

    Step 5's leave-one-runner-out deviations (:meth:`Step5.held_out_deviations`)
    where it can give them, else the in-sample residuals of its fitted map
    (``obs``: the reference cohort's observations; ``design``: ``data``'s).
    """
    from ._pooling import PooledCohorts

    held = step5.held_out_deviations(data, design, factors, pca)
    if held is not None:
        return held[0], held[1], "leave-one-runner-out"
    rows = (data.cohort == 0) if isinstance(data, PooledCohorts) else np.ones(len(obs), bool)
    X = design[rows]
    c, A, Q = step5.affine_
    pred = c + X @ A + (X ** 2) @ Q
    D = ((obs.W.reshape(len(obs), -1) - pred) / pca._scale_flat()) @ pca.components_.T
    return D, obs.meta["subject"].astype(str).to_numpy(), "in-sample"
