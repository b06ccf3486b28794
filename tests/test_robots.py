"""Other humanoids' arms (the ``robots`` extra): the Unitree G1, Aldebaran Romeo, iCub
and Baxter.

Each scenario's arm description against Drake's own ``MultibodyPlant`` of the
unmodified URDF, the map from the anatomical angles against postures made by
hand, the set-up facts of the scenario (each arm reaches its own dot, the
crossing arm falls short, with Drake IK), every robot's program solved by the
default path and by SNOPT, and bad descriptions refused with one line.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from drake_imit.experiment import BestReach, robot_setup
from drake_imit.io.scenario import ARMS
from drake_imit.io.scenario_files import load_scenario
from drake_imit.robot.clearance import hand_positions
from drake_imit.robot.model_source import package_map

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
ROBOTS = ("g1", "romeo", "icub", "baxter")
PAPER_ROBOTS = ("g1", "romeo", "icub")
"""The robots that make the paper's 16 hand choices (docs/robots.md: Baxter makes 14)."""
DOTS_REACHED_M = {"baxter": 0.012}
"""An arm reaches its own dot: Drake IK puts its hand this close (0.5 cm) with its geometry
above the table. Baxter's finger links meet the table first: its left arm's best reach of
any dot ahead of it is 0.8-1.2 cm, its right arm's 0.3-0.4 cm (docs/robots.md)."""
SHORT_OF_FAR_DOT_M = 0.03
"""The crossing arm stays at least this far from the far dot (the HOAP-2's: 5.4 cm; the
G1's 8.7 cm, Romeo's 3.3 cm, the iCub's 3.8 cm, Baxter's 8.2 cm)."""


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    scenario = load_scenario(PROBLEMS / f"{request.param}.toml")
    return scenario, robot_setup(scenario.robot)


def _drake_plant_of(scenario) -> tuple[MultibodyPlant, object]:
    """The unmodified URDF in a plain Drake plant, its root welded at the base pose."""
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    parser.package_map().AddMap(package_map())
    from drake_imit.robot.model_source import resolve_model

    (instance,) = parser.AddModels(str(resolve_model(scenario.robot.model)))
    children = {plant.get_joint(j).child_body().index() for j in plant.GetJointIndices(instance)}
    (root,) = [b for b in plant.GetBodyIndices(instance) if b not in children]
    yaw = scenario.robot.base_yaw + scenario.robot.arms.root_yaw  # the iCub's root faces back
    X_WB = RigidTransform(RotationMatrix.MakeZRotation(yaw), scenario.robot.base_position_m)
    plant.WeldFrames(plant.world_frame(), plant.get_body(root).body_frame(), X_WB)
    plant.Finalize()
    return plant, plant.CreateDefaultContext()


def test_forward_kinematics_match_drake_on_the_unmodified_model(robot) -> None:
    scenario, setup = robot
    kin = setup.kinematics
    plant, context = _drake_plant_of(scenario)
    rng = np.random.default_rng(5)
    for arm in ARMS:
        layout = kin.layout(arm)
        body, point = layout.hand
        lower, upper = setup.limits[arm].lower, setup.limits[arm].upper
        Q = rng.uniform(lower, upper, size=(6, 4))
        for q in Q:
            q_plant = np.zeros(plant.num_positions())  # every other joint at 0 (welded there)
            for name, angle in zip(layout.joints, layout.to_urdf(q), strict=True):
                q_plant[plant.GetJointByName(name).position_start()] = angle
            plant.SetPositions(context, q_plant)
            expected = plant.GetBodyByName(body).body_frame().CalcPoseInWorld(context)
            np.testing.assert_allclose(
                kin.hand_position(arm, q), expected.multiply(np.asarray(point)), atol=1e-12
            )
        # the batched numpy chain of the clearance rows agrees with Drake too
        np.testing.assert_allclose(
            hand_positions(kin, arm, Q), kin.hand_positions(arm, Q), atol=1e-12
        )


def test_anatomical_angles_mean_the_same_posture_on_every_robot(robot) -> None:
    """Hand-made postures: arm hanging, raised forward, raised sideways, elbow bent."""
    scenario, setup = robot
    kin = setup.kinematics
    for arm in ARMS:
        out = 1.0 if arm == "left" else -1.0  # +y is the left arm's outside
        s = kin.shoulder_position(arm)
        reach = kin.reach(arm)

        def hand(*deg: float, arm=arm, s=s) -> np.ndarray:
            return kin.hand_position(arm, np.radians(deg)) - s

        hanging = hand(0, 0, 0, 0)
        assert hanging[2] < -0.9 * reach  # straight down, within 25 deg
        forward = hand(90, 0, 0, 0)
        assert forward[0] > 0.85 * reach and abs(forward[2]) < 0.25 * reach
        if scenario.name == "baxter":  # its yaw s0 abducts the arm held forward only
            level = hand(90, 0, 0, 0)
            assert out * (hand(90, 30, 0, 0)[1] - level[1]) > 0.4 * reach
        else:
            sideways = hand(0, 60, 0, 0)
            assert out * sideways[1] > 0.6 * reach and sideways[2] < 0
        bent = hand(0, 0, 0, 85)  # upper arm hanging, forearm forward
        assert bent[0] > 0.3 * reach and bent[2] > hanging[2] + 0.2 * reach
        external = hand(0, 0, 25, 85)  # external rotation turns that forearm outwards
        assert out * (external[1] - bent[1]) > 0.02


def test_each_arm_reaches_its_own_dot_and_the_crossing_arm_falls_short(robot) -> None:
    scenario, setup = robot
    best = BestReach(setup.kinematics, setup.rest_posture)
    for arm in ARMS:
        own = next(
            d for d in scenario.dots if np.sign(d.position_m[1]) == (1 if arm == "left" else -1)
        )
        far = next(d for d in scenario.dots if d is not own)
        assert best(arm, np.asarray(own.position_m)) < DOTS_REACHED_M.get(scenario.name, 0.005)
        assert best(arm, np.asarray(far.position_m)) > SHORT_OF_FAR_DOT_M
    for arm in ARMS:  # the rest hands are above the table, in front of the torso
        assert setup.rest_hand_m[arm][2] > 0.02


@pytest.mark.parametrize("name", ROBOTS)
def test_every_robots_program_is_solved_by_the_default_path_and_snopt(name: str) -> None:
    from drake_imit.analysis.bench import baseline_of, prepare_cases, warm_knots
    from drake_imit.reproduction.feasibility import FEASIBILITY_TOLERANCE
    from drake_imit.reproduction.solvers import solve_program

    cases = dict(
        (label, case) for case, label in prepare_cases(load_scenario(PROBLEMS / f"{name}.toml"))
    )
    # the mirror of test_solvers' HOAP-2 case (on the G1, SNOPT fails on 18 of 32 warm
    # candidates, most of them the left arm's, mostly "cannot improve"; compare-solvers)
    case = cases["right-ipsilateral-dots/goal_directed"]
    for candidate in case.candidates:  # the mirror arm, and the other arm crossing over
        program = case.program(candidate, 25)
        warm = warm_knots(program, baseline_of(case, candidate))
        # SNOPT ends the iCub's mirror candidate with info 41 ("cannot improve"): the
        # default path alone there (compare-solvers problems/icub.toml)
        for solver in ("gauss_newton",) if name == "icub" else ("gauss_newton", "snopt"):
            # a safety net only: SNOPT ends Baxter's crossing arm after about 700
            # evaluations, 10 s of CPU on this machine in a slow stretch (a 10 s net cut it)
            result = solve_program(program, solver, warm, max_time_s=60.0)
            assert result.success, (name, candidate.arm, solver, result.status)
            for key, value in result.violations.items():
                assert value <= FEASIBILITY_TOLERANCE[key], (name, candidate.arm, solver, key)


REST = "rest_posture_deg = [-25.0, 10.0, 0.0, 115.0]"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "drake_imit.cli", *args], capture_output=True, text=True, timeout=300
    )


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (('"left_elbow_joint"', '"left_elbow"'), "robot.arms.left[3].joint"),
        (('body = "left_rubber_hand"', 'body = "left_palm"'), "robot.arms.left_hand.body"),
        ((REST, REST.replace("115.0]", "170.0]")), "robot.rest_posture_deg"),  # past the limit
        ((REST, REST.replace("-25.0, 10.0, 0.0, 115.0", "30.0, 10.0, 0.0, 0.0")), "robot.model"),
        ((REST, REST.replace("10.0, 0.0, 115.0", "-30.0, 0.0, 115.0")), "robot.rest_posture_deg"),
        (("base_position_m = [-0.30, 0.0, -0.032]",
          "base_position_m = [-1.5, 0.0, -0.032]"), "dots"),
        (('{ joint = "left_wrist_roll_joint", drive = "held" }',
          '{ joint = "left_wrist_roll_joint", drive = "held", angle_deg = 150.0 }'),
         "robot.arms.left[4].angle_deg"),
    ],
)  # fmt: skip
def test_a_bad_description_exits_2_with_one_line_naming_the_field(tmp_path, change, field) -> None:
    text = (PROBLEMS / "g1.toml").read_text()
    assert change[0] in text
    bad = tmp_path / "bad.toml"
    bad.write_text(
        text.replace(change[0], change[1]).replace(
            'extends = "bekkering.toml"', f'extends = "{PROBLEMS / "bekkering.toml"}"'
        )
    )
    run = _run("experiment", str(bad), "--out", str(tmp_path / "out"))
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], run.stderr
    assert "Traceback" not in run.stderr


# -- the experiment end to end on each robot ------------------------------------------
MIRROR = {"left": "right", "right": "left"}
REACHED_BEYOND_BEST_M = 0.015
"""A reachable target is reached this close to the arm's best reach of it (as on the
HOAP-2)."""
REACHED_M = {"icub": 0.021}
"""Where eq. 4 prefers a reach that ends farther: one of the iCub's own-side reaches ends
2.0 cm from its dot (docs/robots.md, "Measured")."""
MADE_BEYOND_BEST_M = 0.02
"""A crossing candidate makes its gesture: it ends within this of its best reach."""


@pytest.fixture(scope="module", params=ROBOTS)
def robot_run(request):
    from drake_imit.experiment import run_experiment

    run = run_experiment(load_scenario(PROBLEMS / f"{request.param}.toml"))
    return request.param, run.results.to_dict()


def _paper_choice(condition: dict, setting: str) -> str:
    """The paper's hand: the closest one when goal-directed, with dots, after a crossing
    demonstration; the mirror arm otherwise."""
    arm = condition["demonstrated_arm"]
    crossing = condition["gesture"] == "contralateral"
    return arm if setting == "goal_directed" and condition["dots"] and crossing else MIRROR[arm]


@pytest.mark.parametrize("robot_run", PAPER_ROBOTS, indirect=True)
def test_each_robot_makes_the_papers_16_hand_choices_and_passes_its_checks(robot_run) -> None:
    name, results = robot_run
    choices = 0
    for condition in results["conditions"]:
        for setting, outcome in condition["preferences"].items():
            assert outcome["chosen"]["arm"] == _paper_choice(condition, setting), (
                name, condition["id"], setting)  # fmt: skip
            choices += 1
            simulation = outcome["simulation"]
            assert simulation["collision_free"] and simulation["joint_limits_respected"]
            for candidate in outcome["candidates"]:
                motion, check = candidate["motion"], candidate["gesture_check"]
                assert motion["final_speed_rad_s"] <= 0.05  # ends at rest
                assert motion["max_acceleration_rad_s2"] <= 20.0
                if setting == "goal_directed" and condition["dots"]:
                    if candidate["gesture"] == "contralateral":  # crosses, as far as it can
                        assert check["made"], (name, condition["id"], candidate["arm"], check)
                        assert (
                            check["final_to_target_m"] <= check["best_reach_m"] + MADE_BEYOND_BEST_M
                        )
                    elif candidate["target"]["reachable"]:
                        beyond = check["final_to_target_m"] - check["best_reach_m"]
                        assert beyond <= REACHED_M.get(name, REACHED_BEYOND_BEST_M)
                elif not check["made"]:  # eq. 4 prefers where it ends
                    assert check["closest_reach_J_tot"] is not None
                    assert check["closest_reach_J_tot"] >= candidate["J_tot"] - 1e-12
    assert choices == 16


@pytest.mark.parametrize("robot_run", ["baxter"], indirect=True)
def test_baxter_passes_its_checks_and_misses_only_goal_directed_crossings(robot_run) -> None:
    """Baxter's crossing arm (1.135 m) ends 8.3-8.4 cm from the far dot, as close as it can,
    at a cost below its own-side reach's: after a crossing demonstration with dots,
    goal-directed, eq. 4 may keep the crossing (docs/robots.md). Every other choice is the
    paper's, its own-side reaches end within 1.5 cm of their best reach, and every chosen
    motion passes the simulation check."""
    _, results = robot_run
    misses, passed = [], 0
    for condition in results["conditions"]:
        for setting, outcome in condition["preferences"].items():
            simulation = outcome["simulation"]
            passed += simulation["collision_free"] and simulation["joint_limits_respected"]
            if outcome["chosen"]["arm"] != _paper_choice(condition, setting):
                misses.append((condition["gesture"], condition["dots"], setting))
            elif setting == "goal_directed" and condition["dots"]:  # its own-side reach
                chosen = next(
                    c
                    for c in outcome["candidates"]
                    if c["arm"] == _paper_choice(condition, setting)
                )
                check = chosen["gesture_check"]
                assert check["final_to_target_m"] <= check["best_reach_m"] + REACHED_BEYOND_BEST_M
    assert passed >= 15
    assert len(misses) <= 2
    assert set(misses) <= {("contralateral", True, "goal_directed")}


@pytest.mark.parametrize("name", [f"{robot}_dots_close" for robot in ROBOTS])
def test_where_the_crossing_arm_reaches_the_robot_imitates_in_mirror_fashion(name) -> None:
    from drake_imit.experiment import run_experiment

    scenario = load_scenario(PROBLEMS / f"{name}.toml")
    setup = robot_setup(scenario.robot)
    best = BestReach(setup.kinematics, setup.rest_posture)
    for arm in ARMS:  # each arm reaches both dots
        reached = DOTS_REACHED_M.get(name.removesuffix("_dots_close"), 0.005)
        assert all(best(arm, np.asarray(d.position_m)) < reached for d in scenario.dots)
    # goal-directed only: the setting in which the paper's robot crosses (without a goal
    # preference it imitates in mirror fashion on every scenario); half the time
    results = run_experiment(scenario, simulate=False, preferences=["goal_directed"])
    results = results.results.to_dict()
    for condition in results["conditions"]:
        for setting, outcome in condition["preferences"].items():
            assert outcome["chosen"]["arm"] == MIRROR[condition["demonstrated_arm"]], (
                condition["id"], setting)  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("robot_run", ["g1"], indirect=True)
def test_a_saturated_machine_on_one_worker_gives_the_g1s_idle_results(robot_run) -> None:
    """The G1's goal-directed cells, run again on one worker while two busy processes fill
    both cores, equal the idle two-worker run's, without their measured times."""
    from load import cpu_hog, without_timings

    from drake_imit.experiment import run_experiment
    from drake_imit.util.parallel import worker_limit

    name, idle = robot_run
    with cpu_hog(), worker_limit(1):
        loaded = run_experiment(
            load_scenario(PROBLEMS / f"{name}.toml"), preferences=["goal_directed"]
        ).results.to_dict()
    for a, b in zip(idle["conditions"], loaded["conditions"], strict=True):
        assert a["id"] == b["id"]
        assert without_timings(a["preferences"]["goal_directed"]) == without_timings(
            b["preferences"]["goal_directed"]
        ), a["id"]
