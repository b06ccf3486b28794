"""The left-right continuous HMM over keypoint sequences (Section II.C).

Every variable (one joint angle, or the 3-D hand path) is encoded in its own
left-right HMM. A state is a keypoint; it emits the time lag since the previous
keypoint and the variable's value there, so an observation sequence has shape
``(k, 1 + d)``: ``[lag_s, values...]``. Baum-Welch (hmmlearn's ``GaussianHMM``)
fits the transitions and the Gaussian emissions, the forward algorithm scores a
sequence (recognition, :mod:`drake_imit.encoding.hmm`) and Viterbi gives the state
path from which the generalised keypoints are read
(:mod:`drake_imit.encoding.generalisation`).

Numerical choices (see ``docs`` of :class:`LeftRightHMM`):

- Every output is divided by its *standard-deviation floor* ``min_std`` before
  hmmlearn sees it, so the floor is one unit in every output; variances are
  clipped at that floor after every M-step (the exact constrained maximiser of
  a 1-D Gaussian's variance), so identical demonstrations give the floor, never
  a zero or NaN variance. Log-likelihoods are reported in the original units
  (the change of variables is undone).
- Baum-Welch runs one hmmlearn iteration at a time, so the floor applies inside
  EM and every iteration's log-likelihood is recorded (hmmlearn's own monitor
  only keeps the last two).
- Left-right: start in state 0; from state i only i, i + 1, ..., i + 1 + max_skip.
  hmmlearn never revives a zero transition, so forbidden ones stay zero. A
  Dirichlet pseudo-count ``transition_prior`` on the allowed ones keeps every
  allowed transition positive (the last state's row would otherwise come out
  all zeros, and a sequence that skips a state would score -inf).
"""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import numpy as np
from hmmlearn.hmm import GaussianHMM
from scipy.special import logsumexp

from drake_imit.util.errors import InputError

__all__ = ["LeftRightHMM", "left_right_mask"]

_MEANS_WEIGHT = 1e-6  # tiny prior weight on the initial means: avoids 0/0 for unvisited states


@contextmanager
def _quiet_hmmlearn(messages: list[str]) -> Iterator[None]:
    """Collect hmmlearn's log records and Python warnings into ``messages``.

    hmmlearn reports through ``logging`` ("Model is not converging", "degenerate
    solution") and numpy may warn on ``log(0)`` of the forbidden transitions;
    none of them should escape (the test run treats warnings as errors), but
    they are kept on the model for inspection.
    """
    logger = logging.getLogger("hmmlearn")

    class _ListHandler(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            messages.append(record.getMessage())

    handler = _ListHandler(level=logging.WARNING)
    old_propagate = logger.propagate
    logger.addHandler(handler)
    logger.propagate = False
    try:
        with (
            warnings.catch_warnings(record=True) as caught,
            np.errstate(divide="ignore", under="ignore"),
        ):
            warnings.simplefilter("always")
            yield
        messages.extend(str(w.message) for w in caught)
    finally:
        logger.removeHandler(handler)
        logger.propagate = old_propagate


def left_right_mask(n_states: int, max_skip: int = 1) -> np.ndarray:
    """Allowed transitions of a left-right model, boolean shape (n, n).

    From state i the model may stay, or move to i + 1 ... i + 1 + max_skip.
    """
    i, j = np.indices((n_states, n_states))
    return (j >= i) & (j <= i + 1 + max_skip)


def _initial_transmat(mask: np.ndarray) -> np.ndarray:
    """Left-right start matrix: mostly 'next', a little 'stay' and 'skip'."""
    n = mask.shape[0]
    weights = np.where(mask, 1.0, 0.0)
    idx = np.arange(n - 1)
    weights[idx, idx + 1] = 8.0  # one keypoint per state: moving on is the rule
    return weights / weights.sum(axis=1, keepdims=True)


def _validate_sequences(sequences: Sequence[np.ndarray], n_features: int | None) -> list:
    """Check a list of (k_i, f) observation sequences; return float copies."""
    if isinstance(sequences, np.ndarray) and sequences.ndim == 2:
        sequences = [sequences]
    seqs = [np.asarray(s, dtype=float) for s in sequences]
    if not seqs:
        raise InputError.at(None, "sequences", [], "at least one sequence")
    for i, s in enumerate(seqs):
        if s.ndim != 2 or s.shape[0] < 1 or s.shape[1] < 2:
            raise InputError.at(None, f"sequences[{i}]", s.shape, "shape (k, 1 + d), k >= 1")
        if n_features is not None and s.shape[1] != n_features:
            raise InputError.at(None, f"sequences[{i}]", s.shape, f"{n_features} columns")
        if not np.all(np.isfinite(s)):
            raise InputError.at(None, f"sequences[{i}]", "non-finite entries", "finite values")
        n_features = s.shape[1]
    return seqs


class LeftRightHMM:
    """Left-right continuous HMM of keypoint sequences (scikit-learn contract).

    Parameters
    ----------
    n_states : int, optional
        Number of states; default: the largest keypoint count of the sequences.
    n_iter : int
        Maximum number of Baum-Welch iterations.
    tol : float
        Stop when an iteration gains less log-likelihood than this (nats).
    random_state : int or None
        Passed to hmmlearn (the initialisation here is deterministic).
    covariance_type : {"diag"}
        Only diagonal covariances are supported: full ones need more data than
        5 demonstrations give (with k-means initialisation, about one fit in three
        fails on them; ``docs/prototype_findings.md``).
    max_skip : int
        How many states a transition may jump over (0: only self and next).
    transition_prior : float
        Dirichlet pseudo-count added to every allowed transition (> 0).
    min_std : array, shape (1 + d,), optional
        Standard-deviation floor of each output, in its units (s, then rad or
        m); default 1 % of each output's pooled standard deviation (1e-6 if that
        is zero). Pass the sensor accuracy when it is known.
    end_prior : float
        Pseudo-count of every state in the end-state distribution (> 0).

    Notes
    -----
    Besides hmmlearn's start and transition matrices the model keeps an
    end-state distribution ``end_prob_``: the final-keypoint posteriors of the
    training sequences plus ``end_prior`` per state, normalised (the EM update
    of an explicit exit, computed once after Baum-Welch). :meth:`score` uses it,
    so that a sequence which stops half-way (a *prefix* of the gesture: a reach
    that never comes back) is not mistaken for the whole gesture; without it a
    left-right HMM scores prefixes about as well as complete sequences.
    ``log_likelihoods_`` are hmmlearn's, without the end term.

    Attributes
    ----------
    model_ : hmmlearn.hmm.GaussianHMM
        The fitted model, on outputs divided by ``scale_``.
    n_states_ : int
    scale_ : array, shape (1 + d,)
        The per-output unit used inside hmmlearn (= the floor ``min_std``).
    means_, stds_ : array, shape (n_states, 1 + d)
        Emission means and standard deviations per state and output, original units.
    log_likelihoods_ : array, shape (n_iterations + 1,)
        Log-likelihood of the training data before each EM iteration, and of
        the fitted model last, in nats, original units.
    training_sequences_ : tuple of arrays (k_i, 1 + d)
    fit_messages_ : tuple of str
        hmmlearn's log messages and warnings caught during ``fit``.
    fit_time_s_ : float
        Wall time of ``fit``.
    """

    def __init__(
        self,
        n_states: int | None = None,
        *,
        n_iter: int = 100,
        tol: float = 1e-4,
        random_state: int | None = None,
        covariance_type: str = "diag",
        max_skip: int = 1,
        transition_prior: float = 0.05,
        min_std: np.ndarray | None = None,
        end_prior: float = 1e-3,
    ) -> None:
        self.n_states = n_states
        self.n_iter = n_iter
        self.tol = tol
        self.random_state = random_state
        self.covariance_type = covariance_type
        self.max_skip = max_skip
        self.transition_prior = transition_prior
        self.min_std = min_std
        self.end_prior = end_prior

    # -- fitting ---------------------------------------------------------------
    def _check_settings(self, seqs: list, n_features: int) -> tuple[int, np.ndarray]:
        if self.covariance_type != "diag":
            raise InputError.at(None, "covariance_type", self.covariance_type, '"diag"')
        if self.n_iter < 1:
            raise InputError.at(None, "n_iter", self.n_iter, "at least 1")
        if self.max_skip < 0:
            raise InputError.at(None, "max_skip", self.max_skip, "a non-negative integer")
        if not self.transition_prior > 0.0:
            raise InputError.at(None, "transition_prior", self.transition_prior, "> 0")
        if not self.end_prior > 0.0:
            raise InputError.at(None, "end_prior", self.end_prior, "> 0")
        n = max(s.shape[0] for s in seqs) if self.n_states is None else int(self.n_states)
        if n < 1:
            raise InputError.at(None, "n_states", self.n_states, "at least 1")
        stacked = np.concatenate(seqs)
        if self.min_std is None:
            spread = stacked.std(axis=0)
            floor = np.where(spread > 0.0, 1e-2 * spread, 1e-6)
        else:
            floor = np.broadcast_to(np.asarray(self.min_std, dtype=float), (n_features,)).copy()
            if not np.all(np.isfinite(floor) & (floor > 0.0)):
                raise InputError.at(None, "min_std", self.min_std, "positive floors")
        return n, floor

    def _initial_model(
        self, z: Sequence[np.ndarray], x: np.ndarray, n: int, n_features: int
    ) -> GaussianHMM:
        """The left-right ``GaussianHMM`` before EM, on the scaled keypoints ``z``.

        Means from even segments (state s takes keypoint round(s (k-1)/(n-1))
        of each sequence), variances from all keypoints ``x``, floored at 1.
        """
        means0 = np.empty((n, n_features))
        for state in range(n):
            picks = [zs[round(state * (zs.shape[0] - 1) / (n - 1))] if n > 1 else zs[0] for zs in z]
            means0[state] = np.mean(picks, axis=0)
        covars0 = np.maximum(np.broadcast_to(x.var(axis=0), (n, n_features)), 1.0)
        mask = left_right_mask(n, self.max_skip)
        model = GaussianHMM(
            n_components=n,
            covariance_type="diag",
            min_covar=1.0,
            startprob_prior=1.0,
            transmat_prior=np.where(mask, 1.0 + self.transition_prior, 1.0),
            means_prior=means0,
            means_weight=_MEANS_WEIGHT,
            covars_prior=0.0,
            covars_weight=1.0,
            random_state=self.random_state,
            n_iter=1,
            tol=self.tol,
            params="mct",
            init_params="",
            implementation="log",
        )
        model.n_features = n_features
        model.startprob_ = np.eye(n)[0]
        model.transmat_ = _initial_transmat(mask)
        model.means_ = means0
        model.covars_ = covars0
        return model

    def _baum_welch(
        self, model: GaussianHMM, x: np.ndarray, lengths: list[int], messages: list[str]
    ) -> list[float]:
        """EM one iteration at a time, with the variance floor of 1 after each M-step.

        Stops after ``n_iter`` iterations or when the log-likelihood rises by
        less than ``tol``; returns the log-likelihood after each iteration and
        the final score (scaled units). hmmlearn's messages go to ``messages``.
        """
        history: list[float] = []
        with _quiet_hmmlearn(messages):
            for _ in range(self.n_iter):
                model.fit(x, lengths)
                history.append(float(model.monitor_.history[-1]))
                # The floor is 1 in scaled units: constrained M-step for the variance.
                model.covars_ = np.maximum(model._covars_, 1.0)
                if len(history) > 1 and history[-1] - history[-2] < self.tol:
                    break
            history.append(float(model.score(x, lengths)))
        return history

    def fit(self, sequences: Sequence[np.ndarray]) -> LeftRightHMM:
        """Baum-Welch on keypoint sequences.

        Parameters
        ----------
        sequences : list of arrays, shape (k_i, 1 + d)
            ``[lag_s, values...]`` per keypoint, one array per demonstration.

        Returns
        -------
        self
        """
        start = time.perf_counter()
        seqs = _validate_sequences(sequences, None)
        n_features = seqs[0].shape[1]
        n, scale = self._check_settings(seqs, n_features)
        z = [s / scale for s in seqs]
        x = np.concatenate(z)
        lengths = [s.shape[0] for s in z]

        model = self._initial_model(z, x, n, n_features)
        messages: list[str] = []
        history = self._baum_welch(model, x, lengths, messages)
        with _quiet_hmmlearn(messages):
            ends = sum(model.predict_proba(zs)[-1] for zs in z)
        end_prob = ends + self.end_prior

        log_jac = x.shape[0] * float(np.sum(np.log(scale)))
        self.model_ = model
        self.n_states_ = n
        self.scale_ = scale
        self.means_ = model.means_ * scale
        self.stds_ = np.sqrt(model._covars_) * scale
        self.log_likelihoods_ = np.asarray(history) - log_jac
        self.end_prob_ = end_prob / end_prob.sum()
        self._log_tables: dict[bool, tuple[np.ndarray, ...]] = {}  # (see log_parameters)
        self.training_sequences_ = tuple(seqs)
        self.fit_messages_ = tuple(messages)
        finite = all(
            np.all(np.isfinite(a))
            for a in (self.means_, self.stds_, model.transmat_, self.log_likelihoods_)
        )
        if not finite:
            raise InputError.at(
                None, "sequences", f"{len(seqs)} sequences", "data giving a finite HMM fit"
            )
        self.fit_time_s_ = time.perf_counter() - start
        return self

    # -- inference -------------------------------------------------------------
    @property
    def transmat_(self) -> np.ndarray:
        """Fitted transition matrix, shape (n_states, n_states)."""
        return self.model_.transmat_

    def _checked(self, seq: np.ndarray) -> np.ndarray:
        """One sequence (k, 1 + d) as floats, validated as ``_scaled`` does (the quick test
        first: eq. 1's alignment decodes five sequences per scored reproduction)."""
        s = np.asarray(seq, dtype=float)
        n = getattr(self, "scale_", np.empty(0)).shape[0]
        if not (s.ndim == 2 and len(s) and s.shape[1] == n >= 2 and np.isfinite(s).all()):
            self._scaled(seq)  # raises the error that names what is wrong
        return s

    def _scaled(self, seq: np.ndarray) -> tuple[np.ndarray, float]:
        if not hasattr(self, "model_"):
            raise InputError.at(None, "model", "unfitted", "a fitted LeftRightHMM (call fit)")
        (s,) = _validate_sequences([seq], self.scale_.shape[0])
        return s / self.scale_, s.shape[0] * float(np.sum(np.log(self.scale_)))

    def log_emission(self, seq: np.ndarray) -> np.ndarray:
        """Log-density of each keypoint under each state, shape (k, n_states), nats.

        Diagonal Gaussians in the original units.
        """
        s = self._checked(seq)
        r = (s[:, None, :] - self.means_[None]) / self.stds_[None]
        return np.sum(-0.5 * r**2 - self.log_normalisers()[None], axis=2)

    def log_normalisers(self) -> np.ndarray:
        """``log(std * sqrt(2 pi))`` of each state's Gaussians, shape (n_states, 1 + d)."""
        return np.log(self.stds_ * np.sqrt(2.0 * np.pi))

    def log_parameters(self, use_end: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """log start (n,), log transitions (n, n) and log end (n,; zeros without
        ``use_end``) probabilities, -inf where a probability is 0; computed once per fit
        (eq. 1's alignment decodes thousands of sequences with one model)."""
        tables = self._log_tables  # set by fit (log_emission has checked the model is fitted)
        if use_end not in tables:
            tables[use_end] = self._log_parameters_now(use_end)
        return tables[use_end]

    def _log_parameters_now(self, use_end: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        with np.errstate(divide="ignore"):
            log_start = np.log(self.model_.startprob_)
            log_a = np.log(self.model_.transmat_)
            log_end = np.log(self.end_prob_) if use_end else np.zeros(self.n_states_)
        return log_start, log_a, log_end

    def score(self, seq: np.ndarray, *, use_end: bool = True) -> float:
        """Forward-algorithm log-likelihood of one sequence (k, 1 + d), in nats.

        With ``use_end`` (default) the sequence must also stop: the final
        forward variables are weighted by ``end_prob_`` (see Notes of the class);
        without it this equals hmmlearn's ``score`` in the original units.
        """
        log_b = self.log_emission(seq)
        log_start, log_a, log_end = self.log_parameters(use_end)
        alpha = log_start + log_b[0]
        for row in log_b[1:]:
            alpha = logsumexp(alpha[:, None] + log_a, axis=0) + row
        return float(logsumexp(alpha + log_end))

    def decode(
        self, seq: np.ndarray, *, use_end: bool = False, end_state: int | None = None
    ) -> tuple[float, np.ndarray]:
        """Viterbi: ``(log-probability in nats, states (k,) int)`` of one sequence.

        With ``use_end`` the path must also stop: its last state is weighted by
        ``end_prob_``, as in :meth:`score`. With ``end_state`` the path must end in
        that state: the final-state constraint of a left-right model (Rabiner 1989,
        Sec. IV), by which a whole sequence is aligned with the whole model; where the
        sequence has too few keypoints to get there, the path ends in the latest state
        it can reach (the highest reachable state up to ``end_state``). Without either,
        this is hmmlearn's Viterbi in the original units.
        """
        if use_end and end_state is not None:
            raise InputError.at(None, "end_state", end_state, "either use_end or end_state")
        if end_state is not None and not 0 <= int(end_state) < self.n_states_:
            raise InputError.at(None, "end_state", end_state, f"a state 0..{self.n_states_ - 1}")
        if use_end or end_state is not None:
            return self._viterbi(seq, use_end, end_state)
        z, log_jac = self._scaled(seq)
        messages: list[str] = []
        with _quiet_hmmlearn(messages):
            logprob, states = self.model_.decode(z, algorithm="viterbi")
        return float(logprob) - log_jac, np.asarray(states, dtype=int)

    def _viterbi(
        self, seq: np.ndarray, use_end: bool, end_state: int | None
    ) -> tuple[float, np.ndarray]:
        """Max-product Viterbi with the end-state term or the end-state constraint (see
        :meth:`decode`)."""
        log_b = self.log_emission(seq)
        log_start, log_a, log_end = self.log_parameters(use_end)
        delta = log_start + log_b[0]
        back = np.empty((len(log_b), self.n_states_), dtype=int)
        for t, row in enumerate(log_b[1:], start=1):
            scores = delta[:, None] + log_a
            back[t] = np.argmax(scores, axis=0)
            delta = scores[back[t], np.arange(self.n_states_)] + row
        delta = delta + log_end
        states = np.empty(len(log_b), dtype=int)
        states[-1] = int(np.argmax(delta)) if end_state is None else _last(delta, end_state)
        for t in range(len(log_b) - 1, 0, -1):
            states[t - 1] = back[t, states[t]]
        return float(delta[states[-1]]), states


def _last(delta: np.ndarray, end_state: int) -> int:
    """The path's last state under the final-state constraint: ``end_state`` where some
    path reaches it (finite ``delta``), else the latest state reached before it (else the
    latest reached at all)."""
    reached = np.flatnonzero(np.isfinite(delta))
    before = reached[reached <= end_state]
    return int(before[-1]) if before.size else int(reached[-1])
