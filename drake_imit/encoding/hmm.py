"""A variable encoded in its left-right HMM (Section II.C), and recognition.

:func:`encode_variable` takes a variable (one joint angle, or the 3-D hand path) of
every demonstration of a condition, segments each at its keypoints
(:mod:`drake_imit.encoding.keypoints`), fits a
:class:`~drake_imit.encoding.left_right_hmm.LeftRightHMM` to the keypoint sequences and
generalises it (:mod:`drake_imit.encoding.generalisation`): an :class:`EncodedVariable`.
:func:`recognise` tells which of several models explains a sequence best (the forward
algorithm's log-likelihood).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from drake_imit.encoding.generalisation import KINDS, Generalised, Kind, generalise
from drake_imit.encoding.keypoints import SMOOTHING_S, Keypoints, as_variable, find_keypoints
from drake_imit.encoding.left_right_hmm import LeftRightHMM
from drake_imit.util.errors import InputError

__all__ = ["EncodedVariable", "encode_variable", "recognise", "recognition_scores"]


# -- recognition -------------------------------------------------------------------


def recognition_scores(
    models: Mapping[str, Mapping[str, LeftRightHMM]], sequences: Mapping[str, np.ndarray]
) -> dict[str, float]:
    """Summed log-likelihood of a demonstration under each gesture's models.

    Parameters
    ----------
    models : mapping gesture name -> (mapping variable name -> fitted LeftRightHMM)
    sequences : mapping variable name -> keypoint sequence (k, 1 + d)
        One new demonstration, with the same variables as every gesture.

    Returns
    -------
    dict gesture name -> log-likelihood (nats), summed over the variables.
    """
    if not models:
        raise InputError.at(None, "models", {}, "at least one gesture")
    scores = {}
    for gesture, per_variable in models.items():
        if set(per_variable) != set(sequences):
            raise InputError.at(
                None, f"models[{gesture!r}]", sorted(per_variable), f"variables {sorted(sequences)}"
            )
        scores[gesture] = sum(per_variable[v].score(sequences[v]) for v in sequences)
    return scores


def recognise(
    models: Mapping[str, Mapping[str, LeftRightHMM]], sequences: Mapping[str, np.ndarray]
) -> str:
    """The gesture whose models give the highest summed log-likelihood."""
    scores = recognition_scores(models, sequences)
    return max(scores, key=scores.__getitem__)


@dataclass(frozen=True, eq=False)
class EncodedVariable:
    """One variable encoded over its demonstrations.

    Attributes
    ----------
    kind : {"joint", "position"}
    noise_std : float
        Sensor standard deviation used for segmentation and as the value floor.
    model : LeftRightHMM
    demo_keypoints : tuple of Keypoints
        Keypoints of each demonstration (times from its own start).
    generalised : Generalised
    """

    kind: str
    noise_std: float
    model: LeftRightHMM
    demo_keypoints: tuple[Keypoints, ...]
    generalised: Generalised

    @property
    def values(self) -> np.ndarray:
        """Dense generalised trajectory, shape (T, d)."""
        return self.generalised.values

    @property
    def sigma(self) -> np.ndarray:
        """Dense standard deviation along the best state sequence, shape (T, d)."""
        return self.generalised.sigma

    @property
    def time_base_s(self) -> np.ndarray:
        """Dense time base, shape (T,), in s."""
        return self.generalised.time_base_s


def encode_variable(
    demos: Sequence[tuple[np.ndarray, np.ndarray]],
    *,
    kind: Kind,
    noise_std: float,
    time_base_s: np.ndarray | None = None,
    random_state: int | None = None,
    n_states: int | None = None,
    smoothing_s: float = SMOOTHING_S,
) -> EncodedVariable:
    """Segment, encode and generalise one variable over its demonstrations.

    Parameters
    ----------
    demos : list of (time_s (n_i,), values (n_i, d))
        One pair per demonstration (lengths may differ); times in s, values in
        rad (``kind="joint"``) or m (``kind="position"``).
    kind : {"joint", "position"}
    noise_std : float
        Sensor standard deviation (rad or m).
    time_base_s : array, shape (T,), optional
        Dense time base of the generalised trajectory (s from the start).
    random_state : int, optional
    n_states : int, optional
        Default: the largest keypoint count.
    smoothing_s : float
        Smoothing window of the segmentation, in s.

    Returns
    -------
    EncodedVariable

    Notes
    -----
    The emission floors are one sample period for the lag (a keypoint's time is
    known to a sample) and ``noise_std`` for the values (the sensor accuracy,
    which is also sigma_min, so identical demonstrations get weight 1).
    """
    if kind not in KINDS:
        raise InputError.at(None, "kind", kind, '"joint" or "position"')
    if len(demos) < 1:
        raise InputError.at(None, "demos", len(demos), "at least one demonstration")
    keypoints = []
    periods = []
    for i, (t, x) in enumerate(demos):
        t, x = as_variable(t, x, field=f"demos[{i}].values")
        periods.append(float(np.median(np.diff(t))))
        keypoints.append(find_keypoints(t - t[0], x, noise_std=noise_std, smoothing_s=smoothing_s))
    d = keypoints[0].values.shape[1]
    if any(k.values.shape[1] != d for k in keypoints):
        raise InputError.at(None, "demos", [k.values.shape[1] for k in keypoints], "same d")
    min_std = np.concatenate([[float(np.median(periods))], np.full(d, float(noise_std))])
    model = LeftRightHMM(n_states, random_state=random_state, min_std=min_std)
    model.fit([k.as_sequence() for k in keypoints])
    return EncodedVariable(
        kind=kind,
        noise_std=float(noise_std),
        model=model,
        demo_keypoints=tuple(keypoints),
        generalised=generalise(model, time_base_s, kind=kind),
    )
