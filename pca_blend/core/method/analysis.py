"""PCA of two clips' rotation channels and the terms rebuilt from it (METHOD.md steps 2-5).

Works on plain ``(frame_count, K)`` arrays of rotation channels in radians; it knows nothing
about clips or files.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import PcaBlendError

# Step 4: eigenvalues below this fraction of the largest count as 0 (constant channels, rounding).
ZERO_EIGENVALUE_RATIO = 1e-12
# Step 4: n is the smallest k with sigma(k) >= target - SIGMA_TOLERANCE.
SIGMA_TOLERANCE = 1e-12


def _frozen_array(values: np.ndarray) -> np.ndarray:
    array = np.array(values, dtype=float)  # a copy: the analysis never shares a caller's buffer
    array.setflags(write=False)
    return array


def sigma_from_eigenvalues(eigenvalues) -> np.ndarray:
    """(K+1,) sigma(k) = (lambda_1 + ... + lambda_k) / (lambda_1 + ... + lambda_K), k = 0..K.

    Eigenvalues sorted descending, as an `Analysis` holds them (the panel keeps only these).
    sigma(0) = 0 and sigma(K) = 1 exactly; sigma(k) is exactly 1 from the last non-zero
    eigenvalue on. If every eigenvalue is 0 (both clips hold one constant pose, so any n
    rebuilds them exactly) sigma(k) = 1 for every k >= 1, keeping sigma(0) = 0.
    """
    eigenvalues = np.asarray(eigenvalues, dtype=float)
    cumulative = np.concatenate([[0.0], np.cumsum(eigenvalues)])
    total = cumulative[-1]  # not eigenvalues.sum(): the same additions, so sigma(K) == 1
    if total > 0:
        sigma = cumulative / total
    else:
        sigma = np.ones(eigenvalues.size + 1)
        sigma[0] = 0.0
    sigma.setflags(write=False)
    return sigma


def n_for_sigma_from_eigenvalues(eigenvalues, target: float) -> int:
    """The smallest k with sigma(k) >= target - 1e-12, for a target in (0, 1].

    Targets within 1e-12 of 0 therefore give 0 components (sigma(0) = 0 is close enough).
    """
    try:
        value = float(target)
    except (TypeError, ValueError):
        raise PcaBlendError(f"sigma target must be a number in (0, 1], got {target!r}") from None
    if not 0.0 < value <= 1.0:  # also false for nan
        raise PcaBlendError(f"sigma target must be in (0, 1], got {value!r}")
    # sigma(K) = 1 >= value - tolerance, so there is always a match.
    sigma = sigma_from_eigenvalues(eigenvalues)
    return int(np.flatnonzero(sigma >= value - SIGMA_TOLERANCE)[0])


@dataclass(frozen=True, eq=False)  # eq=False: comparing numpy arrays with == is not a bool
class Analysis:
    """The PCA of X = [A; B]: mean pose, eigenvalues (descending) and eigenvectors (columns).

    ``eigenvalues`` are >= 0, those below ``1e-12 * eigenvalues[0]`` exactly 0;
    ``eigenvectors[:, i]`` is e_(i+1), orthonormal, its largest-magnitude component positive.
    """

    mean: np.ndarray  # (K,) mu, the mean pose shared by both clips
    eigenvalues: np.ndarray  # (K,) lambda_1 >= ... >= lambda_K >= 0
    eigenvectors: np.ndarray  # (K, K) columns e_1 .. e_K

    def __post_init__(self) -> None:
        mean = _frozen_array(self.mean)
        eigenvalues = _frozen_array(self.eigenvalues)
        eigenvectors = _frozen_array(self.eigenvectors)
        count = mean.shape[0] if mean.ndim == 1 else -1
        if count < 1 or eigenvalues.shape != (count,) or eigenvectors.shape != (count, count):
            raise PcaBlendError(
                f"an analysis needs a mean (K,), eigenvalues (K,) and eigenvectors (K, K) with "
                f"K >= 1, got shapes {mean.shape}, {eigenvalues.shape}, {eigenvectors.shape}"
            )
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "eigenvalues", eigenvalues)
        object.__setattr__(self, "eigenvectors", eigenvectors)

    @property
    def channel_count(self) -> int:
        """K, the number of rotation channels analysed."""
        return int(self.mean.shape[0])

    @cached_property
    def sigma(self) -> np.ndarray:
        """(K+1,) sigma(k) for k = 0..K; see `sigma_from_eigenvalues`."""
        return sigma_from_eigenvalues(self.eigenvalues)

    def sigma_at(self, n: int) -> float:
        """sigma(n), the share of the variance the top n components hold."""
        return float(self.sigma[self.check_n(n)])

    def n_for_sigma(self, target: float) -> int:
        """The smallest k with sigma(k) >= target - 1e-12; see `n_for_sigma_from_eigenvalues`."""
        return n_for_sigma_from_eigenvalues(self.eigenvalues, target)

    def check_n(self, n: int) -> int:
        """n as an int, if it is a whole number of components 0..K; PcaBlendError otherwise."""
        count = self.channel_count
        if isinstance(n, bool):
            raise PcaBlendError(f"n must be a whole number between 0 and K={count}, got {n!r}")
        try:
            whole = operator.index(n)
        except TypeError:
            raise PcaBlendError(
                f"n must be a whole number between 0 and K={count}, got {n!r}"
            ) from None
        if not 0 <= whole <= count:
            raise PcaBlendError(f"n must be between 0 and K={count}, got {whole}")
        return int(whole)

    def projector_top(self, n: int) -> np.ndarray:
        """P_top = E[:, :n] E[:, :n]^T, (K, K): projection onto the top n components."""
        n = self.check_n(n)
        if n <= self.channel_count - n:
            return _projector(self.eigenvectors[:, :n])
        return np.eye(self.channel_count) - _projector(self.eigenvectors[:, n:])

    def projector_rest(self, n: int) -> np.ndarray:
        """P_rest = I - P_top = E[:, n:] E[:, n:]^T, (K, K): projection onto components n+1..K."""
        return np.eye(self.channel_count) - self.projector_top(n)

    def centered(self, motion: np.ndarray) -> np.ndarray:
        """Eq. (8): M - mu, the clip without the mean pose."""
        return self._motion(motion) - self.mean

    def top_centered(self, motion: np.ndarray, n: int) -> np.ndarray:
        """Eq. (5): M_{1~n} - mu = (M - mu) P_top."""
        n = self.check_n(n)
        centered = self.centered(motion)
        # Through the smaller of the two bases (a rig's K runs into the thousands), the other
        # part as the difference, so that top + rest = M - mu holds to rounding for every n.
        if n <= self.channel_count - n:
            return _project(centered, self.eigenvectors[:, :n])
        return centered - _project(centered, self.eigenvectors[:, n:])

    def rest_centered(self, motion: np.ndarray, n: int) -> np.ndarray:
        """Eq. (6): M_{(n+1)~K} - mu = (M - mu) P_rest, P_rest = I - P_top."""
        n = self.check_n(n)
        centered = self.centered(motion)
        if n <= self.channel_count - n:
            return centered - _project(centered, self.eigenvectors[:, :n])
        return _project(centered, self.eigenvectors[:, n:])

    def top(self, motion: np.ndarray, n: int) -> np.ndarray:
        """Eq. (3): M_{1~n} = mu + (M - mu) P_top, rebuilt from the top n components."""
        return self.mean + self.top_centered(motion, n)

    def rest(self, motion: np.ndarray, n: int) -> np.ndarray:
        """Eq. (4): M_{(n+1)~K} = mu + (M - mu) P_rest, rebuilt from components n+1..K."""
        return self.mean + self.rest_centered(motion, n)

    def _motion(self, motion: np.ndarray) -> np.ndarray:
        array = np.asarray(motion, dtype=float)
        if array.ndim not in (1, 2) or array.shape[-1] != self.channel_count:
            raise PcaBlendError(
                f"motion must have shape (frame_count, {self.channel_count}) to match the "
                f"analysis, got shape {array.shape}"
            )
        return array


def _projector(basis: np.ndarray) -> np.ndarray:
    """(K, K) the orthogonal projection onto the span of orthonormal columns."""
    return basis @ basis.T


def _project(centered: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """Rows projected onto the span of orthonormal columns, (F, K) @ (K, m) @ (m, K): cheaper
    than forming the K x K projector for long clips."""
    return (centered @ basis) @ basis.T


def orthonormal_completion(leading: np.ndarray) -> np.ndarray:
    """(K, K) an orthogonal matrix whose first m columns are ``leading`` (K, m), which must
    have orthonormal columns; the other K - m span their orthogonal complement.

    From the Householder QR of ``leading``, in compact WY form (Q = I - Y T Y^T): one
    (K, m) x (m, K) product, where asking numpy for the complete Q costs a pass over the
    K x K matrix per column.
    """
    count, width = leading.shape
    completed = np.eye(count)
    if width:
        reflectors, scales = np.linalg.qr(leading, mode="raw")  # reflectors: (m, K), transposed
        householder = np.tril(reflectors.T[:, :width], -1)
        householder[np.arange(width), np.arange(width)] = 1.0
        triangle = np.zeros((width, width))
        for i in range(width):  # LAPACK's dlarft: the block reflector's triangular factor
            triangle[i, i] = scales[i]
            if i:
                triangle[:i, i] = -scales[i] * (triangle[:i, :i] @ (householder[:, :i].T @ householder[:, i]))
        completed -= (householder @ triangle) @ householder.T
    completed[:, :width] = leading
    return completed


def _as_motion(values: np.ndarray, label: str) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as error:
        raise PcaBlendError(f"clip {label}: rotation channels are not numbers ({error})") from None
    if array.ndim != 2:
        raise PcaBlendError(
            f"clip {label}: rotation channels must be a (frame_count, K) array, "
            f"got shape {array.shape}"
        )
    return array


def fit_pca(a: np.ndarray, b: np.ndarray) -> Analysis:
    """PCA of the stacked rotation channels X = [A; B] (METHOD.md steps 2-3).

    ``a`` is (F_A, K), ``b`` is (F_B, K), radians; F_A and F_B may differ. The covariance of
    X - mu divides by N - 1 (N = F_A + F_B); sigma does not depend on that choice.
    """
    a = _as_motion(a, "A")
    b = _as_motion(b, "B")
    if a.shape[1] != b.shape[1]:
        raise PcaBlendError(
            f"clip A has {a.shape[1]} rotation channels, clip B has {b.shape[1]}: "
            "the analysis needs the same channels in both"
        )
    if a.shape[1] == 0:
        raise PcaBlendError("no rotation channels to analyse")
    for label, array in (("A", a), ("B", b)):
        bad = np.argwhere(~np.isfinite(array))
        if bad.size:
            frame, channel = (int(i) for i in bad[0])
            raise PcaBlendError(
                f"clip {label} has a non-finite value ({array[frame, channel]}) at frame "
                f"{frame}, rotation channel {channel} (both counted from 0)"
            )
    stacked = np.vstack([a, b])  # step 2: X = [A; B]
    frame_total = stacked.shape[0]
    if frame_total < 2:
        raise PcaBlendError(f"the analysis needs at least 2 frames in total, got {frame_total}")

    mean = stacked.mean(axis=0)  # step 3: mu, one mean pose for both clips
    # A constant channel's mean can miss its value by rounding; take the value itself so the
    # channel is exactly 0 after centring and every rebuilt clip keeps it exactly.
    constant = np.all(stacked == stacked[0], axis=0)
    mean[constant] = stacked[0, constant]
    centered = stacked - mean
    channel_count = stacked.shape[1]
    if frame_total < channel_count:
        # Fewer frames than channels (a big rig): X - mu has rank below N, so the thin SVD
        # (the eigenvectors of the N x N Gram matrix) gives every non-zero eigenpair at a
        # cost of N^2 K instead of K^3; the remaining eigenvalues are 0 and their
        # eigenvectors any orthonormal completion.
        _, singular, directions = np.linalg.svd(centered, full_matrices=False)
        eigenvalues = np.zeros(channel_count)
        eigenvalues[:frame_total] = singular**2 / (frame_total - 1)
        eigenvectors = orthonormal_completion(directions.T)
    else:
        covariance = centered.T @ centered / (frame_total - 1)
        eigenvalues, eigenvectors = np.linalg.eigh(covariance)  # ascending
        eigenvalues = eigenvalues[::-1].copy()
        eigenvectors = eigenvectors[:, ::-1].copy()
    largest = eigenvalues[0]
    # Step 4: tiny (and rounding-negative) eigenvalues count as exactly 0.
    eigenvalues[eigenvalues < ZERO_EIGENVALUE_RATIO * max(largest, 0.0)] = 0.0
    if largest <= 0:
        eigenvalues[:] = 0.0

    # An eigenvector's sign is arbitrary: make its largest-magnitude component positive so
    # the same data always gives the same E.
    count = eigenvectors.shape[1]
    peak = np.argmax(np.abs(eigenvectors), axis=0)
    signs = np.sign(eigenvectors[peak, np.arange(count)])
    signs[signs == 0] = 1.0
    eigenvectors *= signs

    return Analysis(mean=mean, eigenvalues=eigenvalues, eigenvectors=eigenvectors)
