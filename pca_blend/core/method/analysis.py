"""PCA of two clips' rotation channels and the terms rebuilt from it (METHOD.md steps 2-5).

Works on plain ``(frame_count, K)`` arrays of rotation channels in radians; it knows nothing
about clips or files.
"""

from __future__ import annotations

import operator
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


class Analysis:
    """The PCA of X = [A; B]: mean pose, eigenvalues (descending) and eigenvectors (columns).

    ``eigenvalues`` are >= 0, those below ``1e-12 * eigenvalues[0]`` exactly 0;
    ``eigenvectors[:, i]`` is e_(i+1), orthonormal, its largest-magnitude component positive.

    Built from a full (K, K) ``eigenvectors``, or (`from_leading`) from the eigenvectors of
    the non-zero eigenvalues alone, the others an orthonormal completion kept implicit (as
    Householder reflections): a rig's K of thousands then needs no K x K matrix unless
    ``eigenvectors`` itself is asked for. Read-only.
    """

    mean: np.ndarray  # (K,) mu, the mean pose shared by both clips
    eigenvalues: np.ndarray  # (K,) lambda_1 >= ... >= lambda_K >= 0

    def __init__(self, mean: np.ndarray, eigenvalues: np.ndarray, eigenvectors: np.ndarray) -> None:
        mean = _frozen_array(mean)
        eigenvalues = _frozen_array(eigenvalues)
        eigenvectors = _frozen_array(eigenvectors)
        count = _check_shapes(mean, eigenvalues, eigenvectors.shape)
        if eigenvectors.shape != (count, count):
            raise PcaBlendError(_shapes_message(mean, eigenvalues, eigenvectors.shape))
        self.__dict__.update(mean=mean, eigenvalues=eigenvalues, eigenvectors=eigenvectors,
                             _leading=eigenvectors, _reflectors=None)

    @classmethod
    def from_leading(cls, mean: np.ndarray, eigenvalues: np.ndarray, directions: np.ndarray) -> Analysis:
        """The analysis whose first m eigenvectors are ``directions`` (K, m: independent
        columns, made orthonormal in order here) and whose other K - m eigenvalues are 0,
        their eigenvectors an orthonormal completion."""
        mean = _frozen_array(mean)
        eigenvalues = _frozen_array(eigenvalues)
        directions = np.asarray(directions, dtype=float)
        count = _check_shapes(mean, eigenvalues, directions.shape)
        width = directions.shape[1] if directions.ndim == 2 else -1
        if directions.shape[0] != count or not 0 <= width <= count or eigenvalues[width:].any():
            raise PcaBlendError(
                f"leading eigenvectors must be (K, m) with every eigenvalue after the m-th 0, got "
                f"shape {directions.shape} for K={count}"
            )
        reflectors = _Reflectors.of(directions)
        leading = reflectors.columns(0, width)
        leading *= _signs(leading)
        leading.setflags(write=False)
        analysis = cls.__new__(cls)
        analysis.__dict__.update(mean=mean, eigenvalues=eigenvalues, _leading=leading, _reflectors=reflectors)
        return analysis

    def __setattr__(self, name, value) -> None:
        raise AttributeError(f"an Analysis is read-only (cannot set {name!r})")

    @cached_property
    def eigenvectors(self) -> np.ndarray:
        """(K, K) columns e_1 .. e_K."""
        width = self._leading.shape[1]
        full = self._reflectors.columns(0, self.channel_count)
        full[:, :width] = self._leading
        full[:, width:] *= _signs(full[:, width:])
        full.setflags(write=False)
        return full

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
        identity = np.eye(self.channel_count)
        if n <= self.channel_count - n:
            return self._project(identity, 0, n)
        return identity - self._project(identity, n, self.channel_count)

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
            return self._project(centered, 0, n)
        return centered - self._project(centered, n, self.channel_count)

    def rest_centered(self, motion: np.ndarray, n: int) -> np.ndarray:
        """Eq. (6): M_{(n+1)~K} - mu = (M - mu) P_rest, P_rest = I - P_top."""
        n = self.check_n(n)
        centered = self.centered(motion)
        if n <= self.channel_count - n:
            return centered - self._project(centered, 0, n)
        return self._project(centered, n, self.channel_count)

    def top(self, motion: np.ndarray, n: int) -> np.ndarray:
        """Eq. (3): M_{1~n} = mu + (M - mu) P_top, rebuilt from the top n components."""
        return self.mean + self.top_centered(motion, n)

    def rest(self, motion: np.ndarray, n: int) -> np.ndarray:
        """Eq. (4): M_{(n+1)~K} = mu + (M - mu) P_rest, rebuilt from components n+1..K."""
        return self.mean + self.rest_centered(motion, n)

    def _project(self, rows: np.ndarray, first: int, stop: int) -> np.ndarray:
        """``rows`` (F, K) or (K,) projected onto the span of e_(first+1) .. e_stop, as
        (F, K) @ (K, m) @ (m, K): never the K x K projector, nor the completion's columns."""
        width = self._leading.shape[1]
        shape = rows.shape
        rows = np.atleast_2d(rows)
        result = np.zeros(rows.shape)
        if first < min(stop, width):
            basis = self._leading[:, first:min(stop, width)]
            result += (rows @ basis) @ basis.T
        if max(first, width) < stop:
            result += self._reflectors.project(rows, max(first, width), stop)
        return result.reshape(shape)

    def _motion(self, motion: np.ndarray) -> np.ndarray:
        array = np.asarray(motion, dtype=float)
        if array.ndim not in (1, 2) or array.shape[-1] != self.channel_count:
            raise PcaBlendError(
                f"motion must have shape (frame_count, {self.channel_count}) to match the "
                f"analysis, got shape {array.shape}"
            )
        return array


def _shapes_message(mean: np.ndarray, eigenvalues: np.ndarray, vectors_shape: tuple) -> str:
    return (f"an analysis needs a mean (K,), eigenvalues (K,) and eigenvectors (K, K) with "
            f"K >= 1, got shapes {mean.shape}, {eigenvalues.shape}, {vectors_shape}")


def _check_shapes(mean: np.ndarray, eigenvalues: np.ndarray, vectors_shape: tuple) -> int:
    """K, if the mean is (K,) and the eigenvalues (K,) with K >= 1."""
    count = mean.shape[0] if mean.ndim == 1 else -1
    if count < 1 or eigenvalues.shape != (count,):
        raise PcaBlendError(_shapes_message(mean, eigenvalues, vectors_shape))
    return count


def _signs(columns: np.ndarray) -> np.ndarray:
    """(m,) +-1 per column, making its largest-magnitude component positive: an
    eigenvector's sign is arbitrary, and the same data must always give the same E."""
    if not columns.size:
        return np.ones(columns.shape[1])
    peak = np.argmax(np.abs(columns), axis=0)
    signs = np.sign(columns[peak, np.arange(columns.shape[1])])
    signs[signs == 0] = 1.0
    return signs


class _Reflectors:
    """An orthogonal K x K matrix Q = (I - Y T Y^T) D: the compact WY form of m Householder
    reflections, D a diagonal of +-1 on the first m columns. From the QR of independent
    columns, Q's first m columns are those columns made orthonormal in order."""

    def __init__(self, householder: np.ndarray, triangle: np.ndarray, flips: np.ndarray) -> None:
        self.householder = householder  # Y (K, m), unit lower trapezoidal
        self.triangle = triangle  # T (m, m), upper triangular
        self.flips = flips  # (m,) D's diagonal

    @classmethod
    def of(cls, leading: np.ndarray) -> _Reflectors:
        """The reflections of the Householder QR of ``leading`` (K, m)."""
        count, width = leading.shape
        if not width:
            return cls(np.zeros((count, 0)), np.zeros((0, 0)), np.ones(0))
        reflectors, scales = np.linalg.qr(leading, mode="raw")  # reflectors: (m, K), transposed
        householder = np.tril(reflectors.T[:, :width], -1)
        householder[np.arange(width), np.arange(width)] = 1.0
        triangle = np.zeros((width, width))
        for i in range(width):  # LAPACK's dlarft: the block reflector's triangular factor
            triangle[i, i] = scales[i]
            if i:
                triangle[:i, i] = -scales[i] * (triangle[:i, :i] @ (householder[:, :i].T @ householder[:, i]))
        # Q R = leading with R's diagonal of either sign: flip the columns whose sign is
        # negative, so that each keeps its own column's sense (no projection changes).
        flips = np.sign(np.diag(reflectors.T[:width, :width]))
        flips[flips == 0] = 1.0
        return cls(householder, triangle, flips)

    def columns(self, first: int, stop: int) -> np.ndarray:
        """(K, stop - first) Q's columns first .. stop - 1."""
        count, width = self.householder.shape
        picked = np.zeros((count, stop - first))
        picked[np.arange(first, stop), np.arange(stop - first)] = 1.0
        picked -= (self.householder @ self.triangle) @ self.householder[first:stop].T
        if first < width:
            picked[:, : min(stop, width) - first] *= self.flips[first:min(stop, width)]
        return picked

    def project(self, rows: np.ndarray, first: int, stop: int) -> np.ndarray:
        """(F, K) ``rows`` projected onto the span of Q's columns first .. stop - 1 (all at
        or past m, where D is 1): Z = rows Q[:, first:stop], then Z Q[:, first:stop]^T, each
        through Y and T at a cost of F K m."""
        householder, triangle = self.householder, self.triangle
        part = householder[first:stop]  # (stop - first, m)
        coefficients = rows[:, first:stop] - ((rows @ householder) @ triangle) @ part.T
        result = np.zeros(rows.shape)
        result[:, first:stop] = coefficients
        result -= ((coefficients @ part) @ triangle.T) @ householder.T
        return result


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

    One pass over the rows, a block at a time (`_Moments`): X is never stacked or centred
    whole, so a million frames need no more memory than the clips themselves.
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
    frame_total = a.shape[0] + b.shape[0]
    channel_count = a.shape[1]
    if frame_total < channel_count:
        # Fewer frames than channels (a big rig): X - mu has rank below N, and the N x N Gram
        # matrix (X - mu)(X - mu)^T shares its non-zero eigenvalues with the covariance, at a
        # cost of N^2 K instead of K^3. X is smaller than a K x K matrix here.
        return _fit_through_gram(a, b)

    moments = _Moments(channel_count)
    for label, array in (("A", a), ("B", b)):  # step 2: X = [A; B], block by block
        for start in range(0, array.shape[0], _BLOCK_ROWS):
            moments.add(array[start:start + _BLOCK_ROWS], label, start)
    if frame_total < 2:
        raise PcaBlendError(f"the analysis needs at least 2 frames in total, got {frame_total}")
    mean, scatter = moments.finish()  # step 3: mu, one mean pose for both clips
    eigenvalues, eigenvectors = np.linalg.eigh(scatter / (frame_total - 1))  # ascending
    eigenvalues = eigenvalues[::-1].copy()
    eigenvectors = eigenvectors[:, ::-1].copy()
    largest = eigenvalues[0]
    # Step 4: tiny (and rounding-negative) eigenvalues count as exactly 0.
    eigenvalues[eigenvalues < ZERO_EIGENVALUE_RATIO * max(largest, 0.0)] = 0.0
    if largest <= 0:
        eigenvalues[:] = 0.0
    eigenvectors *= _signs(eigenvectors)
    return Analysis(mean=mean, eigenvalues=eigenvalues, eigenvectors=eigenvectors)


# Rows per block of the one-pass analysis: a (block, K) centred copy stays in the cache.
_BLOCK_ROWS = 4096


def _check_finite(block: np.ndarray, label: str, first_frame: int) -> None:
    if np.isfinite(block.sum()):  # one reduction; the slow search only when something is off
        return
    bad = np.argwhere(~np.isfinite(block))
    if bad.size:
        frame, channel = (int(i) for i in bad[0])
        raise PcaBlendError(
            f"clip {label} has a non-finite value ({block[frame, channel]}) at frame "
            f"{first_frame + frame}, rotation channel {channel} (both counted from 0)"
        )


class _Moments:
    """Mean and scatter matrix (X - mu)^T (X - mu) of rows given a block at a time.

    Each block is centred on its own mean before its K x K product (so nothing cancels the
    way sum(x x^T) - N mu mu^T would), and the blocks are joined by the parallel formula
    S = sum S_c + sum n_c (m_c - mu)(m_c - mu)^T (Chan, Golub and LeVeque). A channel
    constant over every row gets its value as mean, exactly, and exactly 0 scatter.
    """

    def __init__(self, channel_count: int) -> None:
        self.scatter = np.zeros((channel_count, channel_count))
        self.means: list[np.ndarray] = []
        self.counts: list[int] = []
        self.first: np.ndarray | None = None
        self.constant = np.ones(channel_count, dtype=bool)

    def add(self, block: np.ndarray, label: str, first_frame: int) -> None:
        if not block.shape[0]:
            return
        _check_finite(block, label, first_frame)
        if self.first is None:
            self.first = block[0].copy()
        self.constant &= np.all(block == self.first, axis=0)
        mean = block.mean(axis=0)
        # A channel constant in the block is centred on its value itself: exactly 0 after.
        held = np.all(block == block[0], axis=0)
        mean[held] = block[0, held]
        centred = block - mean
        self.scatter += centred.T @ centred  # numpy hands a^T a to BLAS' syrk
        self.means.append(mean)
        self.counts.append(block.shape[0])

    def finish(self) -> tuple[np.ndarray, np.ndarray]:
        counts = np.asarray(self.counts, dtype=float)
        means = np.asarray(self.means)
        mean = counts @ means / counts.sum()
        # A constant channel's mean can miss its value by rounding; take the value itself so the
        # channel is exactly 0 after centring and every rebuilt clip keeps it exactly.
        mean[self.constant] = self.first[self.constant]
        offsets = means - mean
        offsets[:, self.constant] = 0.0
        scatter = self.scatter + (offsets * counts[:, None]).T @ offsets
        return mean, 0.5 * (scatter + scatter.T)


def _fit_through_gram(a: np.ndarray, b: np.ndarray) -> Analysis:
    """The analysis of fewer frames than channels, through the N x N Gram matrix."""
    for label, array in (("A", a), ("B", b)):
        _check_finite(array, label, 0)
    stacked = np.vstack([a, b])
    frame_total, channel_count = stacked.shape
    if frame_total < 2:
        raise PcaBlendError(f"the analysis needs at least 2 frames in total, got {frame_total}")
    mean = stacked.mean(axis=0)
    constant = np.all(stacked == stacked[0], axis=0)
    mean[constant] = stacked[0, constant]
    centered = stacked - mean
    # An eigenvector u of the Gram matrix gives (X - mu)^T u / sqrt(value) of the covariance;
    # the remaining eigenvalues are 0 and their eigenvectors any orthonormal completion,
    # which the analysis keeps implicit.
    values, vectors = np.linalg.eigh(centered @ centered.T)  # ascending
    values, vectors = values[::-1], vectors[:, ::-1]
    kept = values > ZERO_EIGENVALUE_RATIO * max(values[0], 0.0)
    eigenvalues = np.zeros(channel_count)
    eigenvalues[: int(kept.sum())] = values[kept] / (frame_total - 1)
    # from_leading makes them orthonormal to rounding again, in order (the directions of
    # small eigenvalues lose digits here).
    directions = centered.T @ (vectors[:, kept] / np.sqrt(values[kept]))
    return Analysis.from_leading(mean, eigenvalues, directions)
