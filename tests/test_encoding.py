"""Left-right HMM encoding: structure, EM, recognition, generalisation, degenerate input."""

from __future__ import annotations

import numpy as np
import pytest

from drake_imit.encoding.generalisation import cosine_interpolation, spline_interpolation
from drake_imit.encoding.hmm import encode_variable, recognise
from drake_imit.encoding.keypoints import find_keypoints
from drake_imit.encoding.left_right_hmm import LeftRightHMM, left_right_mask
from drake_imit.util.errors import InputError

NOISE_RAD = np.deg2rad(1.5)
FS_HZ = 100.0

# Four distinct gesture shapes: the keypoint angles (rad) of a joint trajectory.
GESTURES = {
    "reach": [0.0, 1.0],
    "out_and_back": [0.0, 1.0, 0.0],
    "two_peaks": [0.0, 0.8, 0.3, 0.8, 0.0],
    "dip_and_rise": [0.0, -0.6, 0.5],
}


def min_jerk(tau: np.ndarray) -> np.ndarray:
    tau = np.clip(tau, 0.0, 1.0)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


def variant(points, rng: np.random.Generator, *, noise: float = NOISE_RAD, stretch: float = 1.0):
    """One noisy demonstration: minimum-jerk segments through jittered keypoints."""
    pts = np.asarray(points) * (1.0 + 0.05 * rng.standard_normal())
    durations = stretch * 0.8 * (1.0 + 0.1 * rng.standard_normal(len(points) - 1))
    t_k = np.concatenate([[0.0], np.cumsum(durations)])
    t = np.arange(0.0, t_k[-1] + 1e-9, 1.0 / FS_HZ)
    x = np.full(t.shape, pts[0])
    for i, d in enumerate(durations):
        x = x + (pts[i + 1] - pts[i]) * min_jerk((t - t_k[i]) / d)
    return t, (x + noise * rng.standard_normal(t.shape))[:, None]


def sequences_of(demos) -> list[np.ndarray]:
    return [find_keypoints(t, x, noise_std=NOISE_RAD).as_sequence() for t, x in demos]


@pytest.mark.parametrize("gesture", sorted(GESTURES))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_left_right_structure_survives_fit(gesture: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    demos = [variant(GESTURES[gesture], rng) for _ in range(5)]
    model = LeftRightHMM(n_states=len(GESTURES[gesture]) + 1, random_state=seed)
    model.fit(sequences_of(demos))
    mask = left_right_mask(model.n_states_, model.max_skip)
    assert np.all(model.transmat_[~mask] == 0.0)  # zero transitions stay exactly zero
    assert np.all(model.transmat_[mask] > 0.0)  # the prior keeps allowed ones alive
    np.testing.assert_allclose(model.transmat_.sum(axis=1), 1.0)
    fresh = sequences_of([variant(GESTURES[gesture], rng) for _ in range(5)])
    for seq in [*model.training_sequences_, *fresh]:
        _, states = model.decode(seq)
        assert states[0] == 0
        assert np.all(np.diff(states) >= 0), f"seed {seed}: path goes back {states}"


@pytest.mark.parametrize("gesture", sorted(GESTURES))
@pytest.mark.parametrize("seed", [3, 4, 5])
def test_log_likelihood_never_falls_over_baum_welch(gesture: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    demos = [variant(GESTURES[gesture], rng, stretch=rng.uniform(0.8, 1.3)) for _ in range(6)]
    # Start from a deliberately poor segmentation (one state too many) so EM has work to do.
    model = LeftRightHMM(n_states=len(GESTURES[gesture]) + 1, tol=1e-8, n_iter=50)
    model.fit(sequences_of(demos))
    ll = model.log_likelihoods_
    assert ll.size >= 3
    assert np.all(np.diff(ll) >= -1e-6 * np.abs(ll[:-1]).max()), f"seed {seed}: {ll}"
    assert ll[-1] > ll[0]


def test_viterbi_recovers_one_state_per_keypoint() -> None:
    rng = np.random.default_rng(9)
    demos = [variant(GESTURES["two_peaks"], rng) for _ in range(5)]
    model = LeftRightHMM(random_state=0).fit(sequences_of(demos))
    assert model.n_states_ == 5
    for seq in model.training_sequences_:
        np.testing.assert_array_equal(model.decode(seq)[1], np.arange(5))


def test_viterbi_with_the_end_term_matches_brute_force_and_hmmlearn() -> None:
    """``decode(use_end=True)`` maximises start + transitions + emissions + end over all paths
    (enumerated); without the end term it is hmmlearn's Viterbi."""
    import itertools

    rng = np.random.default_rng(4)
    model = LeftRightHMM(n_states=3).fit(
        sequences_of([variant(GESTURES["two_peaks"], rng) for _ in range(4)])
    )
    seq = model.training_sequences_[0][:5]
    log_b = model.log_emission(seq)
    with np.errstate(divide="ignore"):
        log_a, log_start = np.log(model.transmat_), np.log(model.model_.startprob_)
        log_end = np.log(model.end_prob_)

    def path_score(path, end):
        total = log_start[path[0]] + log_b[0, path[0]] + (log_end[path[-1]] if end else 0.0)
        for t in range(1, len(path)):
            total += log_a[path[t - 1], path[t]] + log_b[t, path[t]]
        return total

    for end in (False, True):
        paths = list(itertools.product(range(3), repeat=len(seq)))
        best = max(paths, key=lambda p: path_score(p, end))
        logprob, states = model.decode(seq, use_end=end)
        np.testing.assert_array_equal(states, best)
        assert logprob == pytest.approx(path_score(best, end), rel=1e-9)


def test_viterbi_with_the_final_state_constraint_matches_brute_force() -> None:
    """``decode(end_state=s)`` is the best path among those ending in s (enumerated); a
    sequence too short to get there ends in the latest state it reaches."""
    import itertools

    rng = np.random.default_rng(5)
    model = LeftRightHMM(n_states=4, max_skip=0).fit(
        sequences_of([variant(GESTURES["two_peaks"], rng) for _ in range(4)])
    )
    seq = model.training_sequences_[0][:5]
    log_b = model.log_emission(seq)
    with np.errstate(divide="ignore"):
        log_a, log_start = np.log(model.transmat_), np.log(model.model_.startprob_)

    def path_score(path):
        total = log_start[path[0]] + log_b[0, path[0]]
        for t in range(1, len(path)):
            total += log_a[path[t - 1], path[t]] + log_b[t, path[t]]
        return total

    paths = list(itertools.product(range(4), repeat=len(seq)))
    for end in range(4):
        best = max((p for p in paths if p[-1] == end), key=path_score)
        logprob, states = model.decode(seq, end_state=end)
        np.testing.assert_array_equal(states, best)
        assert logprob == pytest.approx(path_score(best), rel=1e-9)
    # two keypoints, one step at most (max_skip = 0): state 3 is out of reach, 1 is the latest
    _, short = model.decode(seq[:2], end_state=3)
    np.testing.assert_array_equal(short, [0, 1])


def test_score_is_the_gaussian_density_in_original_units() -> None:
    """One state: the forward log-likelihood is a plain sum of Gaussian log-densities."""
    rng = np.random.default_rng(2)
    seqs = [np.column_stack([rng.uniform(0.5, 1.0, 4), rng.normal(0.3, 0.05, 4)]) for _ in range(4)]
    model = LeftRightHMM(n_states=1).fit(seqs)
    mu, sd = model.means_[0], model.stds_[0]
    expected = np.sum(-0.5 * ((seqs[0] - mu) / sd) ** 2 - np.log(sd * np.sqrt(2 * np.pi)))
    assert model.score(seqs[0]) == pytest.approx(expected, rel=1e-9)
    assert model.score(seqs[0], use_end=False) == pytest.approx(expected, rel=1e-9)
    np.testing.assert_allclose(mu, np.concatenate(seqs).mean(axis=0), rtol=1e-5)


def test_forward_score_without_end_matches_hmmlearn() -> None:
    rng = np.random.default_rng(1)
    model = LeftRightHMM().fit(
        sequences_of([variant(GESTURES["two_peaks"], rng) for _ in range(4)])
    )
    seq = model.training_sequences_[0]
    log_jac = seq.shape[0] * np.sum(np.log(model.scale_))
    hmmlearn_value = model.model_.score(seq / model.scale_) - log_jac
    assert model.score(seq, use_end=False) == pytest.approx(hmmlearn_value, rel=1e-9)
    assert model.score(seq) < model.score(seq, use_end=False)


def test_recognition_of_fresh_noisy_variants_is_at_least_95_percent() -> None:
    seed = 2024
    rng = np.random.default_rng(seed)
    models = {}
    for name, pts in GESTURES.items():
        demos = [variant(pts, rng) for _ in range(5)]
        hmm = LeftRightHMM(random_state=seed, min_std=[1.0 / FS_HZ, NOISE_RAD])
        models[name] = {"q": hmm.fit(sequences_of(demos))}
    names = sorted(GESTURES)
    correct = 0
    for i in range(100):
        truth = names[i % 4]
        (seq,) = sequences_of([variant(GESTURES[truth], rng)])
        correct += recognise(models, {"q": seq}) == truth
    assert correct >= 95, f"seed {seed}: {correct}/100"


def test_recognition_rejects_mismatched_variables() -> None:
    rng = np.random.default_rng(0)
    model = LeftRightHMM().fit(sequences_of([variant(GESTURES["reach"], rng) for _ in range(3)]))
    with pytest.raises(InputError):
        recognise({"reach": {"q": model}}, {"other": np.zeros((2, 2))})


def test_cosine_interpolation_keeps_keypoints_as_extrema() -> None:
    key_t = np.array([0.0, 0.7, 1.5, 2.0])
    key_v = np.array([[0.0], [1.0], [0.2], [0.2]])
    t = np.linspace(0.0, 2.0, 2001)
    x = cosine_interpolation(key_t, key_v, t)
    np.testing.assert_allclose(x[np.searchsorted(t, key_t)], key_v, atol=1e-12)
    # Independent check: midpoint of a segment is the mean of its ends.
    mid = cosine_interpolation(key_t, key_v, np.array([0.35]))
    assert mid[0, 0] == pytest.approx(0.5)
    # Each segment stays between its keypoints: the keypoints are the extrema.
    inside = (t > 0.0) & (t < 0.7)
    assert np.all((x[inside, 0] > 0.0) & (x[inside, 0] < 1.0))
    # Velocity vanishes at the keypoints (cycloidal profile).
    v = np.gradient(x[:, 0], t)
    assert abs(v[700]) < 0.01 and v[350] > 1.0


def test_spline_passes_through_keypoints_and_starts_at_rest() -> None:
    key_t = np.array([0.0, 0.8, 2.0])
    key_v = np.array([[0.0, 0.0, 0.0], [0.2, 0.05, 0.15], [0.4, 0.1, 0.0]])
    t = np.linspace(0.0, 2.0, 201)
    x = spline_interpolation(key_t, key_v, t)
    np.testing.assert_allclose(x[[0, 80, 200]], key_v, atol=1e-12)
    v = np.gradient(x, t, axis=0)
    assert np.all(np.abs(v[0]) < 0.01)


def test_encode_joint_generalises_to_the_demonstrated_shape() -> None:
    rng = np.random.default_rng(5)
    demos = [variant(GESTURES["out_and_back"], rng) for _ in range(5)]
    enc = encode_variable(demos, kind="joint", noise_std=NOISE_RAD, random_state=0)
    g = enc.generalised
    np.testing.assert_array_equal(g.states, [0, 1, 2])
    assert g.keypoints.values[1, 0] == pytest.approx(1.0, abs=0.1)
    assert g.keypoints.time_s[-1] == pytest.approx(1.6, abs=0.2)
    assert enc.values.shape == enc.sigma.shape == (g.time_base_s.size, 1)
    assert np.all(enc.sigma >= NOISE_RAD - 1e-12)  # the value floor is the sensor accuracy


def test_encode_hand_path_uses_the_spline_and_three_outputs() -> None:
    rng = np.random.default_rng(6)
    demos = []
    for _ in range(5):
        dur = 2.0 * (1 + 0.1 * rng.standard_normal())
        t = np.arange(0.0, dur, 1.0 / 15.0)
        s = min_jerk(t / dur)
        path = np.column_stack([0.4 * s, 0.1 * s, 0.15 * np.sin(np.pi * s)])
        demos.append((t, path + 0.01 * rng.standard_normal(path.shape)))
    t_base = np.linspace(0.0, 2.0, 101)
    enc = encode_variable(demos, kind="position", noise_std=0.01, time_base_s=t_base)
    assert enc.model.means_.shape[1] == 4
    assert enc.values.shape == (101, 3)
    assert np.all(np.isfinite(enc.values)) and np.all(np.isfinite(enc.sigma))
    np.testing.assert_allclose(enc.values[-1], [0.4, 0.1, 0.0], atol=0.03)


def test_identical_demonstrations_give_the_variance_floor_not_nan() -> None:
    rng = np.random.default_rng(8)
    demo = variant(GESTURES["out_and_back"], rng)
    enc = encode_variable([demo] * 5, kind="joint", noise_std=NOISE_RAD)
    stds = enc.model.stds_
    assert np.all(np.isfinite(stds))
    np.testing.assert_allclose(stds[:, 1], NOISE_RAD)  # values: exactly the floor
    np.testing.assert_allclose(stds[:, 0], 1.0 / FS_HZ)  # lags: one sample period
    assert np.isfinite(enc.model.score(enc.model.training_sequences_[0]))


def test_flat_demonstrations_give_two_keypoints_and_a_flat_generalisation() -> None:
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 1.5, 0.01)
    demos = [(t, 0.2 + NOISE_RAD * rng.standard_normal((t.size, 1))) for _ in range(4)]
    enc = encode_variable(demos, kind="joint", noise_std=NOISE_RAD)
    assert enc.model.n_states_ == 2
    np.testing.assert_allclose(enc.values, 0.2, atol=3 * NOISE_RAD)


def test_one_much_longer_demo_and_more_states_than_keypoints_stay_finite() -> None:
    rng = np.random.default_rng(12)
    demos = [variant(GESTURES["out_and_back"], rng) for _ in range(4)]
    demos.append(variant(GESTURES["out_and_back"], rng, stretch=4.0))
    enc = encode_variable(demos, kind="joint", noise_std=NOISE_RAD, n_states=6)
    m = enc.model
    assert all(np.all(np.isfinite(a)) for a in (m.means_, m.stds_, m.log_likelihoods_))
    assert np.all(np.isfinite(enc.values)) and np.all(np.isfinite(enc.sigma))
    for seq in m.training_sequences_:
        assert np.isfinite(m.score(seq))
    # The long demo is an outlier: the generalised duration stays near the majority's.
    assert enc.generalised.keypoints.time_s[-1] < 3.0


def test_bad_sequences_raise_input_error() -> None:
    with pytest.raises(InputError):
        LeftRightHMM().fit([np.array([[0.0, np.nan]])])
    with pytest.raises(InputError):
        LeftRightHMM().fit([np.zeros((3, 2)), np.zeros((3, 3))])
    with pytest.raises(InputError):
        LeftRightHMM(covariance_type="full").fit([np.zeros((3, 2))])
    with pytest.raises(InputError):
        LeftRightHMM().score(np.zeros((3, 2)))


def test_generalised_keypoints_lie_within_the_generalised_motion():
    """No generalised keypoint lies past the end of the generalised motion (the mean
    duration of the demonstrations): on the default scenario's
    right-contralateral demonstrations the running sum of the states' mean lags put the
    humeral rotation's last keypoint at 2.1 s on a 1.9 s motion."""
    from drake_imit.encoding.condition import encode_condition
    from drake_imit.encoding.demonstrations import synthesise_demonstrations
    from drake_imit.experiment import calibrated_ramps, encoding_inputs
    from drake_imit.io.scenario_files import load_scenario

    scenario = load_scenario()
    ramps = calibrated_ramps(scenario)
    demos = tuple(synthesise_demonstrations(scenario))
    for condition in scenario.conditions[:4]:
        encoded = encode_condition(condition, demos, ramps, **encoding_inputs(scenario))
        end = encoded.time_s[-1]
        for variable in (*encoded.joints, encoded.hand):
            key_t = variable.generalised.keypoints.time_s
            assert np.all(np.diff(key_t) > 0.0), condition.id
            assert key_t[-1] <= end * 1.03, (condition.id, key_t[-1], end)
