"""The PCA of two clips (METHOD.md steps 2-5): sigma, the choice of n, and the terms (3)-(8)."""

import numpy as np
import pytest

from pca_blend.core.method.analysis import Analysis, fit_pca
from pca_blend.core.errors import PcaBlendError

CHANNELS = 12
CONSTANT_COLUMNS = (2, 5, 9)


def correlated_clips(frames_a: int, frames_b: int, constant: tuple[int, ...], seed: int):
    """Two (F, 12) 'walks' in radians: a few shared smooth signals mixed into every channel.

    The two clips differ in phase, amplitude and offset; ``constant`` columns hold one fixed
    value in both clips (like the unused channels of a real skeleton).
    """
    rng = np.random.default_rng(seed)
    varying = [c for c in range(CHANNELS) if c not in constant]
    mixing = rng.normal(scale=0.4, size=(4, len(varying)))
    clips = []
    for frames, phase, amplitude in ((frames_a, 0.0, 1.0), (frames_b, 0.7, 1.3)):
        t = np.linspace(0.0, 2 * np.pi, frames, endpoint=False)[:, None]
        latent = amplitude * np.hstack(
            [np.sin(t + phase), np.cos(2 * t), np.sin(3 * t + phase), np.cos(t) ** 2]
        )
        motion = np.empty((frames, CHANNELS))
        motion[:, varying] = latent @ mixing + rng.normal(scale=0.05, size=(frames, len(varying)))
        motion[:, varying] += rng.normal(scale=0.1, size=len(varying))  # a style offset per clip
        motion[:, list(constant)] = np.linspace(-0.3, 0.4, len(constant))
        clips.append(motion)
    return clips[0], clips[1]


@pytest.fixture(params=["full_rank", "constant_channels", "fewer_frames_than_channels"])
def clips(request):
    """(A, B) with F_A = 80, F_B = 70, once without and once with 3 constant channels; and
    with F_A = 5, F_B = 4, fewer frames than channels (the analysis then goes through the
    N x N Gram matrix, as for a big rig)."""
    if request.param == "fewer_frames_than_channels":
        return correlated_clips(5, 4, (), seed=11)
    constant = CONSTANT_COLUMNS if request.param == "constant_channels" else ()
    return correlated_clips(80, 70, constant, seed=11)


@pytest.fixture
def clips_with_constant_channels():
    return correlated_clips(80, 70, CONSTANT_COLUMNS, seed=5)


@pytest.fixture
def analysis(clips):
    return fit_pca(*clips)


# --- the decomposition ------------------------------------------------------------------


def test_mean_is_column_mean_of_both_clips_stacked(clips):
    a, b = clips
    assert np.allclose(fit_pca(a, b).mean, np.vstack([a, b]).mean(axis=0), rtol=0, atol=1e-12)


def test_mean_of_constant_channel_is_its_value_exactly(clips_with_constant_channels):
    a, b = clips_with_constant_channels
    mean = fit_pca(a, b).mean
    assert np.array_equal(mean[list(CONSTANT_COLUMNS)], a[0, list(CONSTANT_COLUMNS)])


def test_eigenpairs_diagonalise_the_covariance(clips, analysis):
    covariance = np.cov(np.vstack(clips), rowvar=False)  # divides by N - 1, like fit_pca
    e, lam = analysis.eigenvectors, analysis.eigenvalues
    assert np.allclose(covariance @ e, e * lam, rtol=0, atol=1e-9)


def test_eigenvectors_are_orthonormal(analysis):
    e = analysis.eigenvectors
    assert np.allclose(e.T @ e, np.eye(CHANNELS), rtol=0, atol=1e-9)


def test_eigenvalues_are_descending_and_not_negative(analysis):
    lam = analysis.eigenvalues
    assert np.all(np.diff(lam) <= 0)
    assert np.all(lam >= 0)


def test_eigenvalues_of_constant_channels_are_exactly_zero(clips_with_constant_channels):
    analysis = fit_pca(*clips_with_constant_channels)
    rank = CHANNELS - len(CONSTANT_COLUMNS)
    assert np.all(analysis.eigenvalues[:rank] > 0)
    assert np.array_equal(analysis.eigenvalues[rank:], np.zeros(len(CONSTANT_COLUMNS)))


def test_eigenvector_sign_makes_largest_component_positive(analysis):
    e = analysis.eigenvectors
    peak = np.argmax(np.abs(e), axis=0)
    assert np.all(e[peak, np.arange(CHANNELS)] > 0)


def test_eigenvectors_do_not_depend_on_stacking_order(clips):
    a, b = clips
    first, second = fit_pca(a, b), fit_pca(b, a)
    rank = int(np.count_nonzero(first.eigenvalues))
    assert np.allclose(first.eigenvalues, second.eigenvalues, rtol=0, atol=1e-12)
    # Only the non-zero eigenvalues are simple: their eigenvectors, signs included, are unique.
    e_first, e_second = first.eigenvectors[:, :rank], second.eigenvectors[:, :rank]
    assert np.allclose(e_first, e_second, rtol=0, atol=1e-9)


def test_channel_count_is_k(analysis):
    assert analysis.channel_count == CHANNELS


def test_analysis_arrays_are_read_only(analysis):
    with pytest.raises(ValueError):
        analysis.eigenvalues[0] = 1.0


def test_constant_clips_give_all_zero_eigenvalues():
    pose = np.linspace(-1.0, 1.0, 5)
    analysis = fit_pca(np.tile(pose, (4, 1)), np.tile(pose, (3, 1)))
    assert np.array_equal(analysis.eigenvalues, np.zeros(5))
    assert np.array_equal(analysis.mean, pose)


def test_fit_pca_accepts_clips_of_different_frame_counts(clips):
    a, b = clips
    assert a.shape[0] != b.shape[0]
    assert fit_pca(a, b).channel_count == CHANNELS


# --- sigma and the choice of n ------------------------------------------------------------


def test_sigma_of_zero_components_is_zero(analysis):
    assert analysis.sigma[0] == 0.0


def test_sigma_of_all_components_is_one(analysis):
    assert analysis.sigma[CHANNELS] == 1.0


def test_sigma_has_one_value_per_component_count(analysis):
    assert analysis.sigma.shape == (CHANNELS + 1,)


def test_sigma_is_non_decreasing(analysis):
    assert np.all(np.diff(analysis.sigma) >= 0)


def test_sigma_is_cumulative_share_of_eigenvalues(analysis):
    lam = analysis.eigenvalues
    for k in range(CHANNELS + 1):
        assert analysis.sigma_at(k) == pytest.approx(lam[:k].sum() / lam.sum(), abs=1e-12)


def test_sigma_reaches_one_before_k_with_constant_channels(clips_with_constant_channels):
    analysis = fit_pca(*clips_with_constant_channels)
    rank = CHANNELS - len(CONSTANT_COLUMNS)
    assert analysis.sigma[rank - 1] < 1.0
    assert np.array_equal(analysis.sigma[rank:], np.ones(len(CONSTANT_COLUMNS) + 1))


def test_sigma_of_constant_clips_is_one_from_first_component():
    pose = np.array([0.1, 0.2, 0.3])
    analysis = fit_pca(np.tile(pose, (3, 1)), np.tile(pose, (2, 1)))
    assert np.array_equal(analysis.sigma, [0.0, 1.0, 1.0, 1.0])


def test_n_for_sigma_equal_to_sigma_k_picks_k(analysis):
    sigma = analysis.sigma
    for k in range(1, CHANNELS + 1):
        if sigma[k] > sigma[k - 1]:  # where sigma is flat the smallest such k is earlier
            assert analysis.n_for_sigma(sigma[k]) == k


def test_n_for_sigma_is_smallest_k_reaching_target(analysis):
    sigma = analysis.sigma
    for target in np.linspace(0.05, 1.0, 40):
        n = analysis.n_for_sigma(target)
        assert sigma[n] >= target - 1e-12
        assert n == 0 or sigma[n - 1] < target - 1e-12


def test_n_for_sigma_forgives_target_up_to_1e_12_above_sigma_k(analysis):
    sigma = analysis.sigma
    k = 3
    assert sigma[k + 1] - sigma[k] > 1e-9
    assert analysis.n_for_sigma(sigma[k] + 0.5e-12) == k
    assert analysis.n_for_sigma(sigma[k] + 1e-10) == k + 1


def test_n_for_sigma_of_one_picks_last_non_zero_component(clips_with_constant_channels):
    analysis = fit_pca(*clips_with_constant_channels)
    assert analysis.n_for_sigma(1.0) == CHANNELS - len(CONSTANT_COLUMNS)


def test_n_for_sigma_of_one_is_k_on_full_rank_data():
    a, b = correlated_clips(80, 70, (), seed=11)
    assert fit_pca(a, b).n_for_sigma(1.0) == CHANNELS


def test_n_for_sigma_of_tiny_target_picks_one_component(analysis):
    assert analysis.sigma[1] > 1e-9
    assert analysis.n_for_sigma(1e-9) == 1


def test_n_for_sigma_of_target_within_tolerance_of_zero_picks_none(analysis):
    assert analysis.n_for_sigma(1e-13) == 0


@pytest.mark.parametrize("target", [0.0, -0.1, 1.0000001, 1.5, float("nan")])
def test_n_for_sigma_rejects_target_outside_zero_one(analysis, target):
    with pytest.raises(PcaBlendError, match=r"sigma target must be in \(0, 1\], got"):
        analysis.n_for_sigma(target)


def test_n_for_sigma_error_names_the_target(analysis):
    with pytest.raises(PcaBlendError) as error:
        analysis.n_for_sigma(1.5)
    assert str(error.value) == "sigma target must be in (0, 1], got 1.5"


def test_check_n_accepts_zero_to_k(analysis):
    assert [analysis.check_n(n) for n in range(CHANNELS + 1)] == list(range(CHANNELS + 1))


def test_check_n_accepts_numpy_integers(analysis):
    assert analysis.check_n(np.int64(4)) == 4


@pytest.mark.parametrize("n", [-1, CHANNELS + 1])
def test_check_n_rejects_n_outside_zero_to_k(analysis, n):
    with pytest.raises(PcaBlendError) as error:
        analysis.check_n(n)
    assert str(error.value) == f"n must be between 0 and K={CHANNELS}, got {n}"


@pytest.mark.parametrize("n", [2.5, 3.0, "3", True])
def test_check_n_rejects_what_is_not_a_whole_number(analysis, n):
    with pytest.raises(PcaBlendError, match="n must be a whole number"):
        analysis.check_n(n)


def test_sigma_at_rejects_n_above_k(analysis):
    with pytest.raises(PcaBlendError, match=f"K={CHANNELS}, got {CHANNELS + 1}"):
        analysis.sigma_at(CHANNELS + 1)


# --- the terms (3)-(8) ------------------------------------------------------------------


def test_top_with_all_components_rebuilds_clip(clips, analysis):
    for motion in clips:
        assert np.allclose(analysis.top(motion, CHANNELS), motion, rtol=0, atol=1e-9)


def test_top_with_zero_components_is_mean_on_every_frame(clips, analysis):
    for motion in clips:
        expected = np.tile(analysis.mean, (motion.shape[0], 1))
        assert np.allclose(analysis.top(motion, 0), expected, rtol=0, atol=1e-9)


def test_top_plus_rest_minus_mean_rebuilds_clip_for_every_n(clips, analysis):
    for motion in clips:
        for n in range(CHANNELS + 1):
            rebuilt = analysis.top(motion, n) + analysis.rest(motion, n) - analysis.mean
            assert np.allclose(rebuilt, motion, rtol=0, atol=1e-9), n


def test_rest_with_all_components_is_mean_on_every_frame(clips, analysis):
    a, _ = clips
    assert np.allclose(analysis.rest(a, CHANNELS), np.tile(analysis.mean, (len(a), 1)), atol=1e-9)


def test_rest_with_zero_components_rebuilds_clip(clips, analysis):
    a, _ = clips
    assert np.allclose(analysis.rest(a, 0), a, rtol=0, atol=1e-9)


def test_top_is_mean_plus_centred_clip_times_top_projector(clips, analysis):
    a, _ = clips
    for n in range(CHANNELS + 1):
        expected = analysis.mean + (a - analysis.mean) @ analysis.projector_top(n)  # eq. (3)
        assert np.allclose(analysis.top(a, n), expected, rtol=0, atol=1e-9)


def test_rest_is_mean_plus_centred_clip_times_rest_projector(clips, analysis):
    a, _ = clips
    for n in range(CHANNELS + 1):
        expected = analysis.mean + (a - analysis.mean) @ analysis.projector_rest(n)  # eq. (4)
        assert np.allclose(analysis.rest(a, n), expected, rtol=0, atol=1e-9)


def test_top_centered_is_top_without_mean(clips, analysis):
    _, b = clips
    for n in (0, 4, CHANNELS):
        expected = analysis.top(b, n) - analysis.mean
        assert np.allclose(analysis.top_centered(b, n), expected, atol=1e-9)


def test_rest_centered_is_rest_without_mean(clips, analysis):
    _, b = clips
    for n in (0, 4, CHANNELS):
        expected = analysis.rest(b, n) - analysis.mean
        assert np.allclose(analysis.rest_centered(b, n), expected, atol=1e-9)


def test_centered_is_clip_minus_mean(clips, analysis):
    a, _ = clips
    assert np.allclose(analysis.centered(a), a - analysis.mean, rtol=0, atol=1e-12)


def test_projectors_sum_to_identity_for_every_n(analysis):
    for n in range(CHANNELS + 1):
        total = analysis.projector_top(n) + analysis.projector_rest(n)
        assert np.allclose(total, np.eye(CHANNELS), rtol=0, atol=1e-9)


def test_top_projector_is_idempotent_with_trace_n(analysis):
    for n in range(CHANNELS + 1):
        projector = analysis.projector_top(n)
        assert np.allclose(projector @ projector, projector, rtol=0, atol=1e-9)
        assert np.trace(projector) == pytest.approx(n, abs=1e-9)


def test_rebuilt_constant_channels_keep_their_value(clips_with_constant_channels):
    a, _ = clips_with_constant_channels
    analysis = fit_pca(*clips_with_constant_channels)
    columns = list(CONSTANT_COLUMNS)
    for n in (0, 3, CHANNELS):
        assert np.allclose(analysis.top(a, n)[:, columns], a[:, columns], rtol=0, atol=1e-12)


def test_terms_reject_motion_with_other_channel_count(analysis):
    with pytest.raises(PcaBlendError, match=r"shape \(frame_count, 12\).*\(5, 11\)"):
        analysis.top(np.zeros((5, CHANNELS - 1)), 2)


def test_terms_reject_n_above_k(clips, analysis):
    with pytest.raises(PcaBlendError, match=f"n must be between 0 and K={CHANNELS}"):
        analysis.rest(clips[0], CHANNELS + 1)


# --- bad input ----------------------------------------------------------------------------


def test_fit_pca_rejects_clips_with_different_channel_counts():
    with pytest.raises(PcaBlendError, match="clip A has 12 rotation channels, clip B has 11"):
        fit_pca(np.zeros((5, 12)), np.zeros((5, 11)))


def test_fit_pca_rejects_clips_without_rotation_channels():
    with pytest.raises(PcaBlendError, match="no rotation channels to analyse"):
        fit_pca(np.zeros((5, 0)), np.zeros((4, 0)))


def test_fit_pca_rejects_fewer_than_two_frames_in_total():
    with pytest.raises(PcaBlendError, match="at least 2 frames in total, got 1"):
        fit_pca(np.zeros((1, 3)), np.zeros((0, 3)))


def test_fit_pca_accepts_one_frame_per_clip():
    analysis = fit_pca(np.array([[0.0, 1.0]]), np.array([[1.0, 1.0]]))
    assert analysis.eigenvalues[0] > 0
    assert analysis.eigenvalues[1] == 0.0


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_fit_pca_rejects_non_finite_value_naming_frame_and_channel(bad):
    b = np.zeros((6, 4))
    b[3, 2] = bad
    message = r"clip B has a non-finite value .* at frame 3, rotation channel 2"
    with pytest.raises(PcaBlendError, match=message):
        fit_pca(np.zeros((5, 4)), b)


def test_fit_pca_rejects_array_that_is_not_two_dimensional():
    message = r"clip A: .*\(frame_count, K\) array, got shape \(5,\)"
    with pytest.raises(PcaBlendError, match=message):
        fit_pca(np.zeros(5), np.zeros((5, 5)))


def test_analysis_rejects_mismatched_shapes():
    with pytest.raises(PcaBlendError, match="eigenvectors"):
        Analysis(mean=np.zeros(3), eigenvalues=np.zeros(3), eigenvectors=np.eye(2))


# --- fewer frames than channels: a big rig ------------------------------------------------


def test_fewer_frames_than_channels_give_the_eigenvalues_of_the_covariance():
    a, b = correlated_clips(6, 5, CONSTANT_COLUMNS, seed=2)
    analysis = fit_pca(a, b)
    reference = np.linalg.eigvalsh(np.cov(np.vstack([a, b]), rowvar=False))[::-1]
    reference[reference < 1e-12 * reference[0]] = 0.0
    assert np.allclose(analysis.eigenvalues, reference, rtol=0, atol=1e-12)
    assert np.count_nonzero(analysis.eigenvalues) == 9  # the varying channels (N - 1 = 10 would allow one more)


def test_components_past_the_rank_complete_the_basis_orthonormally():
    a, b = correlated_clips(3, 3, (), seed=7)  # rank 5 of K = 12
    analysis = fit_pca(a, b)
    e = analysis.eigenvectors
    assert np.allclose(e.T @ e, np.eye(CHANNELS), rtol=0, atol=1e-12)
    rows = correlated_clips(9, 9, (), seed=8)[0]  # frames outside the fit: every direction counts
    for n in range(CHANNELS + 1):
        expected = (rows - analysis.mean) @ e[:, :n] @ e[:, :n].T
        assert np.allclose(analysis.top_centered(rows, n), expected, rtol=0, atol=1e-12), n
        assert np.allclose(analysis.projector_top(n), e[:, :n] @ e[:, :n].T, rtol=0, atol=1e-12), n


def test_an_analysis_of_6000_channels_never_forms_a_k_by_k_matrix():
    """K = 6,000 (a rig of 2,000 joints) from 60 frames: a K x K matrix alone is 288 MB."""
    import tracemalloc

    rng = np.random.default_rng(3)
    channels = 6000
    latent = rng.normal(size=(60, 8))
    a, b = np.split(latent @ rng.normal(size=(8, channels)) + 0.01 * rng.normal(size=(60, channels)), 2)
    tracemalloc.start()
    try:
        analysis = fit_pca(a, b)
        terms = [analysis.top(a, 5), analysis.rest(b, 5), analysis.top(b, 59), analysis.rest(a, 5990)]
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 100e6, f"{peak / 1e6:.0f} MB"
    assert "eigenvectors" not in vars(analysis)
    assert np.allclose(terms[0] + analysis.rest(a, 5) - analysis.mean, a, rtol=0, atol=1e-12)
    # Past the rank (59), the components are the completion: n = 5990 keeps all of the fit's variance.
    assert np.allclose(terms[3], np.tile(analysis.mean, (len(a), 1)), rtol=0, atol=1e-9)
    leading = analysis.eigenvectors[:, :5]
    assert np.allclose(terms[1] - analysis.mean, (b - analysis.mean) - (b - analysis.mean) @ leading @ leading.T,
                       rtol=0, atol=1e-12)


def test_from_leading_refuses_eigenvalues_past_its_vectors():
    with pytest.raises(PcaBlendError, match="every eigenvalue after the m-th 0"):
        Analysis.from_leading(np.zeros(4), np.array([2.0, 1.0, 0.5, 0.0]), np.eye(4)[:, :2])


def test_an_analysis_cannot_be_changed():
    analysis = fit_pca(*correlated_clips(5, 4, (), seed=1))
    with pytest.raises(AttributeError, match="read-only"):
        analysis.mean = np.zeros(CHANNELS)
    with pytest.raises(ValueError):
        analysis.eigenvectors[0, 0] = 1.0


# --- the one-pass analysis at scale ---------------------------------------------------------


def reference_pca(a: np.ndarray, b: np.ndarray):
    """The analysis as 0.1 computed it: X stacked and centred whole, then its covariance."""
    stacked = np.vstack([a, b])
    mean = stacked.mean(axis=0)
    constant = np.all(stacked == stacked[0], axis=0)
    mean[constant] = stacked[0, constant]
    centered = stacked - mean
    values, vectors = np.linalg.eigh(centered.T @ centered / (len(stacked) - 1))
    return mean, values[::-1], vectors[:, ::-1]


@pytest.mark.parametrize("block_rows", [1, 7, 64, 4096])
@pytest.mark.parametrize("constant", [(), CONSTANT_COLUMNS])
def test_the_block_by_block_analysis_equals_the_stacked_one_to_rounding(monkeypatch, block_rows, constant):
    from pca_blend.core.method import analysis as module

    monkeypatch.setattr(module, "_BLOCK_ROWS", block_rows)
    a, b = correlated_clips(300, 257, constant, seed=3)
    a, b = a + 2.0, b + 2.0  # far from 0: a sum of squares less the mean's would lose digits here
    mean, values, vectors = reference_pca(a, b)
    analysis = fit_pca(a, b)
    assert np.allclose(analysis.mean, mean, rtol=0, atol=1e-14)
    assert np.array_equal(analysis.mean[list(constant)], mean[list(constant)])
    assert np.allclose(analysis.eigenvalues, np.where(values < 1e-12 * values[0], 0.0, values), rtol=1e-10, atol=1e-15)
    distinct = np.flatnonzero(values > 1e-9)  # the constant channels' zero eigenvalues share a space
    for column in distinct:
        assert abs(abs(analysis.eigenvectors[:, column] @ vectors[:, column]) - 1.0) < 1e-9
    for n in (0, 1, 4, CHANNELS):
        reference_top = (b - mean) @ vectors[:, :n] @ vectors[:, :n].T
        assert np.allclose(analysis.top_centered(b, n), reference_top, rtol=0, atol=1e-10)
    # A constant channel has no variance, and every n rebuilds it.
    for n in range(CHANNELS + 1):
        assert np.allclose(analysis.top(a, n)[:, list(constant)], a[:, list(constant)], rtol=0, atol=1e-12)


def test_a_non_finite_value_is_named_by_its_frame_past_the_first_block(monkeypatch):
    from pca_blend.core.method import analysis as module

    monkeypatch.setattr(module, "_BLOCK_ROWS", 16)
    a, b = correlated_clips(80, 70, (), seed=2)
    b[37, 4] = np.nan
    with pytest.raises(PcaBlendError, match=r"clip B has a non-finite value \(nan\) at frame 37, rotation channel 4"):
        fit_pca(a, b)


def test_the_analysis_never_copies_the_clips_whole():
    import tracemalloc

    rng = np.random.default_rng(4)
    a, b = rng.normal(size=(100_000, 30)), rng.normal(size=(100_000, 30))  # 48 MB of input
    tracemalloc.start()
    try:
        fit_pca(a, b)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 0.25 * (a.nbytes + b.nbytes), f"{peak / 1e6:.1f} MB"
