"""Does a reproduction make the gesture it is labelled with? (``candidate.gesture_check``)

A candidate is a robot arm reproducing the demonstrated gesture toward a target
(the dot the demonstrator reached, or the place it pointed at without dots). Its
label ("left arm, contralateral") says what the motion should be; this stage
checks what the motion does:

- ``final_to_target_m``, ``final_to_other_dot_m``: where the hand ends;
- ``best_reach_m``: the closest any posture within the joint limits brings the
  hand to the target (Drake IK, ``robot_model.ArmKinematics.closest_reach``);
- ``made``: the hand ends within ``MADE_TOLERANCE_M`` of that best reach;
- ``closest_reach_J_tot``: where ``made`` is false, the exact J_tot of the best
  reproduction that does end there (the same program with the end constraint
  ``|p_end - target| <= best_reach + MADE_TOLERANCE_M``, solved by the default
  Gauss-Newton path from the candidate's own answer and its other starts).

A ``closest_reach_J_tot`` below the candidate's own J_tot means the solver
missed a better motion; :func:`reproduce_with_gesture_check` then goes on from
that motion (a better start), so what is reported never has that defect. One at
least as high means eq. 4, under that alpha, honestly prefers the compromise.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from drake_imit.io.results import Record, Results
from drake_imit.util.results_input import outcome_record

MADE_TOLERANCE_M = 0.02
"""A gesture is made when the hand ends within this distance (m) of the arm's best reach."""


@dataclass(frozen=True)
class GestureCheck:
    """What a candidate's motion does at its end (see the module docstring).

    Attributes
    ----------
    final_to_target_m : float
    final_to_other_dot_m : float or None
        None when the scenario has no second dot.
    best_reach_m : float
    made : bool
    closest_reach_J_tot : float or None
        Only where ``made`` is false (None when that solve found no feasible motion).
    closest_reach_status : str or None
        The closest-reach solve's status.
    restarted : bool
        The candidate's reproduction went on from the closest-reach motion (it was
        lower on exact J_tot than the candidate's first answer).
    """

    final_to_target_m: float
    final_to_other_dot_m: float | None
    best_reach_m: float
    made: bool
    closest_reach_J_tot: float | None = None
    closest_reach_status: str | None = None
    restarted: bool = False

    def as_dict(self) -> dict:
        """The ``gesture_check`` entry of ``results.json``."""
        return {
            "final_to_target_m": self.final_to_target_m,
            "final_to_other_dot_m": self.final_to_other_dot_m,
            "best_reach_m": self.best_reach_m,
            "made": bool(self.made),
            "closest_reach_J_tot": self.closest_reach_J_tot,
            "closest_reach_status": self.closest_reach_status,
            "restarted": bool(self.restarted),
        }


def other_dot(target_m: np.ndarray, dot_positions_m: np.ndarray) -> np.ndarray | None:
    """The dot (3,) farthest from the target (the other one of two), or None."""
    dots = np.asarray(dot_positions_m, dtype=float).reshape(-1, 3)
    if len(dots) < 2:
        return None
    return dots[int(np.argmax(np.linalg.norm(dots - np.asarray(target_m), axis=1)))]


def check_gesture(
    final_hand_m: np.ndarray,
    target_m: np.ndarray,
    other_dot_m: np.ndarray | None,
    best_reach_m: float,
) -> GestureCheck:
    """The gesture check of a motion whose hand ends at ``final_hand_m`` (3,) m."""
    end = np.asarray(final_hand_m, dtype=float)
    to_target = float(np.linalg.norm(end - np.asarray(target_m, dtype=float)))
    to_other = None if other_dot_m is None else float(np.linalg.norm(end - other_dot_m))
    return GestureCheck(
        final_to_target_m=to_target,
        final_to_other_dot_m=to_other,
        best_reach_m=float(best_reach_m),
        made=bool(to_target <= best_reach_m + MADE_TOLERANCE_M),
    )


def reproduce_with_gesture_check(
    reproduce: Any,
    result: Any,
    target_m: np.ndarray,
    other_dot_m: np.ndarray | None,
    best_reach_m: float,
    reach_start: Any,
) -> tuple[Any, GestureCheck]:
    """The candidate's reproduction and its gesture check, with the closest-reach solve.

    Parameters
    ----------
    reproduce : callable
        ``reproduce(end_reach=None, starts=None, initial=None)`` ->
        ``solvers.ProgramResult``: the candidate's program solved by the default path
        (from ``initial``, by default the baseline, and, unless ``starts`` are given,
        the baseline's other starts), with an optional end reach ``(target, radius)``.
    result : solvers.ProgramResult
        The candidate's reproduction.
    reach_start : callable
        ``reach_start()`` -> a dense motion (T, 4) rad that ends at the arm's best-reach
        posture (``baseline.reach_motion``): a start that already meets the end constraint,
        beside the candidate's own answer.

    Returns
    -------
    result : solvers.ProgramResult
        ``result``, or the run that went on from a better closest-reach motion.
    check : GestureCheck
    """
    check = check_gesture(result.hand_path[-1], target_m, other_dot_m, best_reach_m)
    if check.made:
        return result, check
    radius = best_reach_m + MADE_TOLERANCE_M
    end_reach = (np.asarray(target_m, dtype=float), radius)
    closest = reproduce(end_reach=end_reach, initial=reach_start(), starts=(result.joint_angles,))
    if not closest.success:  # the other order: restore the candidate's own answer first
        closest = reproduce(
            end_reach=end_reach, initial=result.joint_angles, starts=(reach_start(),)
        )
    if not closest.success or closest.used_warm_start:
        return result, replace(check, closest_reach_status=closest.status)
    closest_J = float(closest.J_tot)
    restarted = False
    if closest_J < result.J_tot:  # the solver missed this motion: go on from it alone
        again = reproduce(end_reach=None, initial=closest.joint_angles, starts=())
        if again.success and again.J_tot <= closest_J:
            result, restarted = again, True
        else:
            result, restarted = replace(closest, attempts=result.attempts), True
        check = check_gesture(result.hand_path[-1], target_m, other_dot_m, best_reach_m)
    return result, replace(
        check,
        closest_reach_J_tot=None if check.made else closest_J,
        closest_reach_status=closest.status,
        restarted=restarted,
    )


def gesture_notes(results: Results) -> tuple[Record, ...]:
    """One record (``results_input.outcome_record``, kind ``"gesture_not_made"``) per chosen
    reproduction that does not make its gesture (``results.json``'s ``gesture_check``), for
    ``results.json``'s ``gesture_notes``: an outcome of eq. 4, with the two costs that show
    it (``J_tot`` of the choice, ``closest_reach_J_tot`` of the motion ending at the best
    reach; None when no such motion was found)."""
    notes = []
    for condition in results.conditions:
        for name, pref in condition.preferences.items():
            chosen = pref.chosen_candidate
            check = chosen.gesture_check
            if check["made"]:
                continue
            why = (
                f"eq. 4 prefers it: ending within {100 * MADE_TOLERANCE_M:g} cm of the best reach"
                " costs "
                f"J_tot {check['closest_reach_J_tot']:.3g} against {chosen.J_tot:.3g}"
                if check["closest_reach_J_tot"] is not None
                else f"no motion ending there was found ({check['closest_reach_status']})"
            )
            message = (
                f"{condition.id} ({name}): the chosen {chosen.arm} arm "
                f"({chosen.gesture}) does not make its gesture: it ends "
                f"{100 * check['final_to_target_m']:.1f} cm from its target, which the arm "
                f"can reach to {100 * check['best_reach_m']:.1f} cm; {why}"
            )
            notes.append(
                outcome_record(
                    "gesture_not_made",
                    message,
                    condition=condition.id,
                    setting=name,
                    final_to_target_m=check["final_to_target_m"],
                    best_reach_m=check["best_reach_m"],
                    J_tot=chosen.J_tot,
                    closest_reach_J_tot=check["closest_reach_J_tot"],
                )
            )
    return tuple(Record(**note) for note in notes)
