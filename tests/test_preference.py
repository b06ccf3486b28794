"""Tests of the goal-preference map and of learning alpha (drake_imit.analysis.preference_*)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog, minimize
from scipy.spatial import Delaunay

from drake_imit.analysis import preference_geometry, preference_learning, preference_plots
from drake_imit.util.errors import InputError

SEEDS = [0, 1, 2, 3]
N_CANDIDATES = [2, 3]


def random_goal_costs(seed: int, n_candidates: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(size=(n_candidates, 4))


def simplex_grid(steps: int) -> np.ndarray:
    """All alphas (i, j, k, l) / steps with i + j + k + l = steps; shape (n_points, 4)."""
    pts = [
        (i, j, k, steps - i - j - k)
        for i in range(steps + 1)
        for j in range(steps + 1 - i)
        for k in range(steps + 1 - i - j)
    ]
    return np.array(pts, dtype=float) / steps


def boundary_distance(g: np.ndarray, alphas: np.ndarray) -> np.ndarray:
    """Per alpha, the smallest |J_c - J_d| over candidate pairs; shape (n_points,)."""
    j = alphas @ g.T
    gaps = [np.abs(j[:, c] - j[:, d]) for c, d in itertools.combinations(range(g.shape[0]), 2)]
    return np.min(gaps, axis=0)


def in_plane_directions(rng: np.random.Generator, n: int) -> np.ndarray:
    """Unit vectors in the simplex plane (sum zero); shape (n, 4)."""
    v = rng.normal(size=(n, 4))
    v -= v.mean(axis=1, keepdims=True)
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# ---------------------------------------------------------------- choice


def test_choose_takes_lowest_index_on_exact_tie() -> None:
    g = np.array([[0.5, 0.5, 0.5, 0.5], [0.5, 0.5, 0.5, 0.5], [0.9, 0.9, 0.9, 0.9]])
    assert preference_geometry.choose(g, preference_geometry.NO_PREFERENCE) == 0
    assert preference_geometry.choose(g[::-1], preference_geometry.NO_PREFERENCE) == 1


def test_choose_rejects_bad_shapes() -> None:
    with pytest.raises(InputError, match="goal_costs"):
        preference_geometry.choose(np.zeros((2, 3)), preference_geometry.NO_PREFERENCE)
    with pytest.raises(InputError, match="alpha"):
        preference_geometry.choose(np.zeros((2, 4)), [0.5, 0.5])


def test_jtot_gap_is_signed() -> None:
    g = np.array([[0.1, 0.1, 0.1, 0.1], [0.3, 0.3, 0.3, 0.3]])
    assert preference_geometry.jtot_gap(g, preference_geometry.NO_PREFERENCE, 0) == pytest.approx(
        0.2
    )
    assert preference_geometry.jtot_gap(g, preference_geometry.NO_PREFERENCE, 1) == pytest.approx(
        -0.2
    )


# ---------------------------------------------------------------- regions


@pytest.mark.parametrize("n_candidates", N_CANDIDATES)
@pytest.mark.parametrize("seed", SEEDS)
def test_regions_match_brute_force_choice_on_grid(seed: int, n_candidates: int) -> None:
    g = random_goal_costs(seed, n_candidates)
    regions = preference_geometry.preference_regions(g)
    alphas = simplex_grid(60)
    away = boundary_distance(g, alphas) > 1e-9
    choices = np.argmin(alphas @ g.T, axis=1)
    slack = [r.A @ alphas.T - r.b[:, None] for r in regions]
    member = np.array([np.all(s <= 1e-12, axis=0) for s in slack])
    # away from ties each grid point lies in exactly one region: the chosen candidate's
    assert np.all(member.sum(axis=0)[away] == 1)
    assert np.all(member[choices, np.arange(len(alphas))][away])
    # candidates chosen somewhere on the grid have solid regions; others none or a sliver
    for r in regions:
        if np.any(choices[away] == r.candidate):
            assert r.dimension == 3


@pytest.mark.parametrize("n_candidates", N_CANDIDATES)
@pytest.mark.parametrize("seed", SEEDS)
def test_region_vertices_span_exactly_the_chosen_points(seed: int, n_candidates: int) -> None:
    g = random_goal_costs(seed, n_candidates)
    alphas = simplex_grid(30)
    alphas = alphas[(alphas.min(axis=1) > 0) & (boundary_distance(g, alphas) > 1e-9)]
    choices = np.argmin(alphas @ g.T, axis=1)
    for r in preference_geometry.preference_regions(g):
        if r.dimension < 3:
            continue
        hull = Delaunay(r.vertices[:, :3])  # alpha_4 = 1 - sum of the others
        inside = hull.find_simplex(alphas[:, :3]) >= 0
        np.testing.assert_array_equal(inside, choices == r.candidate)


@pytest.mark.parametrize("n_candidates", N_CANDIDATES)
@pytest.mark.parametrize("seed", SEEDS)
def test_region_vertices_lie_in_simplex_and_satisfy_inequalities(
    seed: int, n_candidates: int
) -> None:
    g = random_goal_costs(seed, n_candidates)
    for r in preference_geometry.preference_regions(g):
        v = r.vertices
        assert np.all(v >= -1e-12)
        np.testing.assert_allclose(v.sum(axis=1), 1.0, atol=1e-12)
        slack = r.A @ v.T - r.b[:, None]
        assert np.all(slack <= 1e-9)
        # a vertex of a 3-D polytope has at least 3 active inequalities
        assert np.all((np.abs(slack) < 1e-9).sum(axis=0) >= 3)


def test_dominated_candidate_has_empty_region() -> None:
    g = np.array([[0.2, 0.6, 0.3, 0.5], [0.6, 0.2, 0.5, 0.3], [0.3, 0.7, 0.4, 0.6]])
    regions = preference_geometry.preference_regions(g)  # candidate 2 is worse than 0 in every goal
    assert regions[2].empty and regions[2].vertices.shape == (0, 4)
    assert regions[0].dimension == 3 and regions[1].dimension == 3


# ---------------------------------------------------------------- flip margin


def interior_alphas(g: np.ndarray, n: int, seed: int) -> np.ndarray:
    """Random alphas on the simplex, at least 1e-3 from any tie; shape (<= n, 4)."""
    a = np.random.default_rng(seed).dirichlet(np.ones(4), size=n)
    return a[boundary_distance(g, a) > 1e-3]


@pytest.mark.parametrize("n_candidates", N_CANDIDATES)
@pytest.mark.parametrize("seed", SEEDS)
def test_flip_margin_crossing_the_nearest_boundary_flips(seed: int, n_candidates: int) -> None:
    g = random_goal_costs(seed, n_candidates)
    rng = np.random.default_rng(100 + seed)
    checked = 0
    for alpha in interior_alphas(g, 40, seed):
        m = preference_geometry.flip_margin(g, alpha)
        if not np.isfinite(m.distance):
            continue
        assert m.distance > 0 and m.jtot_gap > 0
        assert abs((g[m.chosen] - g[m.rival]) @ m.nearest) < 1e-10
        u = (m.nearest - alpha) / m.distance
        assert preference_geometry.choose(g, alpha + (m.distance * (1 + 1e-6)) * u) != m.chosen
        assert preference_geometry.choose(g, alpha + (m.distance * (1 - 1e-6)) * u) == m.chosen
        # no alpha on the simplex closer than the margin changes the choice
        for v in in_plane_directions(rng, 50):
            moved = alpha + m.distance * (1 - 1e-6) * v
            if moved.min() >= 0:
                assert preference_geometry.choose(g, moved) == m.chosen
        checked += 1
    if sum(r.dimension == 3 for r in preference_geometry.preference_regions(g)) >= 2:
        assert checked >= 10
    else:  # one candidate wins on the whole simplex: nothing flips
        assert checked == 0


@pytest.mark.parametrize("n_candidates", N_CANDIDATES)
def test_flip_margin_matches_independent_projection(n_candidates: int) -> None:
    g = random_goal_costs(11, n_candidates)
    for alpha in interior_alphas(g, 8, 11):
        m = preference_geometry.flip_margin(g, alpha)
        dists = []
        for d in range(n_candidates):
            if d == m.chosen:
                continue
            h = g[m.chosen] - g[d]
            res = minimize(
                lambda a, alpha=alpha: np.sum((a - alpha) ** 2),
                x0=np.full(4, 0.25),
                jac=lambda a, alpha=alpha: 2 * (a - alpha),
                bounds=[(0, 1)] * 4,
                constraints=[
                    {"type": "eq", "fun": lambda a: a.sum() - 1.0},
                    {"type": "eq", "fun": lambda a, h=h: h @ a},
                ],
                method="SLSQP",
                options={"ftol": 1e-14, "maxiter": 500},
            )
            feasible = res.success and abs(h @ res.x) < 1e-8
            dists.append(np.sqrt(res.fun) if feasible else np.inf)
        assert m.distance == pytest.approx(min(dists), abs=1e-6)


def test_flip_margin_is_zero_on_a_boundary() -> None:
    g = random_goal_costs(2, 2)
    for alpha in interior_alphas(g, 10, 2):
        m = preference_geometry.flip_margin(g, alpha)
        if np.isfinite(m.distance):
            assert preference_geometry.flip_margin(g, m.nearest).distance < 1e-9


def test_flip_margin_is_infinite_when_nothing_can_flip() -> None:
    g = np.array([[0.1, 0.1, 0.1, 0.1], [0.2, 0.3, 0.4, 0.5]])
    m = preference_geometry.flip_margin(g, preference_geometry.GOAL_DIRECTED)
    assert m.chosen == 0 and m.distance == np.inf and m.rival is None


def test_flip_margin_rejects_alpha_off_the_simplex() -> None:
    with pytest.raises(InputError, match="alpha"):
        preference_geometry.flip_margin(random_goal_costs(0, 2), [0.5, 0.5, 0.5, 0.0])


# ---------------------------------------------------------------- learning


def linprog_margin(labelled: list[tuple[np.ndarray, int]]) -> float:
    """The same max-margin LP, solved independently by scipy's HiGHS."""
    rows = np.vstack([np.delete(g, k, axis=0) - g[k] for g, k in labelled])
    res = linprog(
        c=[0, 0, 0, 0, -1],
        A_ub=np.hstack([-rows, np.ones((len(rows), 1))]),
        b_ub=np.zeros(len(rows)),
        A_eq=[[1, 1, 1, 1, 0]],
        b_eq=[1],
        bounds=[(0, None)] * 4 + [(None, None)],
        method="highs",
    )
    assert res.status == 0
    return -res.fun


def labels_from(alpha: np.ndarray, seed: int, n: int) -> list[tuple[np.ndarray, int]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        g = rng.uniform(size=(int(rng.integers(2, 4)), 4))
        out.append((g, preference_geometry.choose(g, alpha)))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_learned_alpha_reproduces_goal_directed_choices(seed: int) -> None:
    labelled = labels_from(preference_geometry.GOAL_DIRECTED, seed, 12)
    learned = preference_learning.learn_preference(labelled)
    assert learned.feasible and learned.conflicting == ()
    assert np.all(learned.alpha >= 0) and learned.alpha.sum() == pytest.approx(1.0, abs=1e-12)
    for g, k in labelled:
        assert preference_geometry.choose(g, learned.alpha) == k
    assert learned.margin == pytest.approx(linprog_margin(labelled), abs=1e-6)
    # the LP's margin is at least that of the alpha that generated the labels
    gd_margin = min(
        ((np.delete(g, k, 0) - g[k]) @ preference_geometry.GOAL_DIRECTED).min() for g, k in labelled
    )
    assert learned.margin >= gd_margin - 1e-7


def dominating_label(seed: int) -> tuple[np.ndarray, int]:
    """A label whose choice is better in every goal: consistent with every alpha."""
    g = np.random.default_rng(seed).uniform(0.3, 0.7, size=(2, 4))
    g[1] = g[0] + 0.2
    return g, 0


def test_same_costs_labelled_twice_differently_conflict() -> None:
    g = random_goal_costs(7, 2)
    labelled = [dominating_label(1), (g, 0), dominating_label(2), (g, 1), dominating_label(3)]
    learned = preference_learning.learn_preference(labelled)
    assert not learned.feasible
    assert learned.margin == pytest.approx(linprog_margin(labelled), abs=1e-6)
    assert learned.conflicting == (1, 3)


def test_cyclic_preferences_conflict() -> None:
    # rock-paper-scissors costs: each pair alone is consistent, the cycle is not
    a, b, c = np.array([[0.1, 0.5, 0.9, 0.5], [0.5, 0.9, 0.1, 0.5], [0.9, 0.1, 0.5, 0.5]])
    labelled = [
        (np.array([a, b]), 0),  # a beats b
        dominating_label(5),
        (np.array([b, c]), 0),  # b beats c
        (np.array([c, a]), 0),  # c beats a
    ]
    learned = preference_learning.learn_preference(labelled)
    assert not learned.feasible
    assert learned.conflicting == (0, 2, 3)
    # each proper subset of the conflict is consistent (the subset is minimal)
    for drop in learned.conflicting:
        rest = [labelled[i] for i in learned.conflicting if i != drop]
        assert preference_learning.learn_preference(rest).feasible


def test_learn_preference_rejects_bad_labels() -> None:
    with pytest.raises(InputError, match="candidates"):
        preference_learning.learn_preference([(np.zeros((1, 4)), 0)])
    with pytest.raises(InputError, match=r"labelled\[0\].chosen"):
        preference_learning.learn_preference([(np.zeros((2, 4)), 2)])
    with pytest.raises(InputError, match="at least one label"):
        preference_learning.learn_preference([])


# ---------------------------------------------------------------- feedback files

GOOD_FEEDBACK = """
[[label]]
condition = "right-contralateral-dots"
chosen = "right"
[[label.candidates]]
arm = "left"
gesture = "contralateral"
goal_costs = [0.10, 0.05, 0.60, 0.00]
[[label.candidates]]
arm = "right"
gesture = "ipsilateral"
goal_costs = [0.30, 0.20, 0.05, 1.00]

[[label]]
chosen = 0
[[label.candidates]]
goal_costs = [0.1, 0.1, 0.1, 0]
[[label.candidates]]
goal_costs = [0.2, 0.2, 0.2, 1]
"""


def test_load_feedback_reads_labels_by_arm_and_index(tmp_path: Path) -> None:
    path = tmp_path / "feedback.toml"
    path.write_text(GOOD_FEEDBACK)
    labels = preference_learning.load_feedback(path)
    assert [lab.chosen for lab in labels] == [1, 0]
    assert labels[0].condition == "right-contralateral-dots"
    assert labels[0].arms == ("left", "right")
    np.testing.assert_array_equal(labels[1].goal_costs[1], [0.2, 0.2, 0.2, 1.0])
    learned = preference_learning.learn_preference(labels)
    assert learned.feasible


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ('chosen = "right"', 'chosen = "both"', "label[0].chosen"),
        ('chosen = "right"', "chosen = 5", "label[0].chosen"),
        ("[0.30, 0.20, 0.05, 1.00]", "[0.3, 0.2, 1.0]", "label[0].candidates[1].goal_costs"),
        ("[0.30, 0.20, 0.05, 1.00]", "[0.3, 0.2, 0.05, 1.5]", "label[0].candidates[1].goal_costs"),
        ('arm = "left"', 'arm = "middle"', "label[0].candidates[0].arm"),
        ("chosen = 0", "", "label[1].chosen"),
        ('arm = "left"', 'arm = "right"', "label[0].chosen"),  # ambiguous arm
        ("[[label]]", "[[labels]]", "label"),
        ("chosen = 0", "chosen = = 0", ""),  # not TOML
    ],
)
def test_load_feedback_bad_file_gives_one_line_error(
    tmp_path: Path, old: str, new: str, field: str
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(GOOD_FEEDBACK.replace(old, new))
    with pytest.raises(InputError) as info:
        preference_learning.load_feedback(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message and field in message


def test_load_feedback_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="feedback file not found"):
        preference_learning.load_feedback(tmp_path / "nope.toml")


# ---------------------------------------------------------------- slices and figure


@pytest.mark.parametrize(("fixed_index", "value"), [(3, 0.0), (3, 0.25), (0, 0.1)])
def test_slice_grid_matches_slice_polygons(fixed_index: int, value: float) -> None:
    from matplotlib.path import Path as MplPath

    g = random_goal_costs(3, 3)
    n = 40
    grid = preference_geometry.simplex_slice_grid(g, fixed_index, value, n)
    assert len(grid.alphas) == (n + 1) * (n + 2) // 2
    np.testing.assert_allclose(grid.alphas.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(grid.alphas[:, fixed_index], value)
    np.testing.assert_array_equal(grid.choices, np.argmin(grid.alphas @ g.T, axis=1))
    xy = preference_geometry.ternary_xy(grid.barycentric)
    away = boundary_distance(g, grid.alphas) > 1e-6
    inner = grid.barycentric.min(axis=1) > 1e-9
    for c, poly in enumerate(preference_geometry.slice_polygons(g, fixed_index, value)):
        if poly.shape[0] == 0:
            assert not np.any(grid.choices[away & inner] == c)
            continue
        inside = MplPath(preference_geometry.ternary_xy(poly)).contains_points(xy[away & inner])
        np.testing.assert_array_equal(inside, grid.choices[away & inner] == c)


def test_plot_preference_map_writes_nonblank_png(tmp_path: Path) -> None:
    import matplotlib.image

    g = np.array([[0.10, 0.05, 0.60, 0.00], [0.30, 0.20, 0.05, 1.00]])
    out = tmp_path / "map.png"
    fig = preference_plots.plot_preference_map(
        g, ["left, contralateral", "right, ipsilateral"], out=out
    )
    assert len(fig.axes) == 2  # slices alpha_4 = 0 and 0.25 from the paper's settings
    image = matplotlib.image.imread(out)
    assert image.shape[0] > 100 and image.shape[1] > 100
    assert image[..., :3].std() > 0.05


def test_plot_preference_map_checks_labels() -> None:
    with pytest.raises(InputError, match="candidate_labels"):
        preference_plots.plot_preference_map(np.zeros((2, 4)), ["only one"])


def _two_settings_results() -> dict:
    """A results.json condition whose two settings' reproductions have different G."""
    costs = {
        "no_preference": [[0.10, 0.05, 0.60, 0.00], [0.30, 0.20, 0.05, 1.00]],
        "goal_directed": [[0.12, 0.06, 0.50, 0.00], [0.25, 0.18, 0.04, 1.00]],
    }
    alphas = {"no_preference": [0.25] * 4, "goal_directed": list(preference_geometry.GOAL_DIRECTED)}
    prefs = {}
    for name, g in costs.items():
        arms = (("left", "contralateral"), ("right", "ipsilateral"))
        cands = [{"arm": arm, "gesture": gesture, "goal_costs": c}
                 for (arm, gesture), c in zip(arms, g, strict=True)]  # fmt: skip
        chosen = cands[preference_geometry.choose(np.array(g), alphas[name])]
        prefs[name] = {"alpha": alphas[name], "candidates": cands,
                       "chosen": {"arm": chosen["arm"], "gesture": chosen["gesture"]}}  # fmt: skip
    return {
        "scenario": "s",
        "conditions": [{"id": "right-contralateral-dots", "preferences": prefs}],
    }


def test_every_map_gives_each_setting_the_delta_j_of_its_own_reproductions(tmp_path: Path) -> None:
    """One ΔJ everywhere: the maps' numbers are preference_map.md's (each setting's gap on
    its own reproductions), written only in that setting's row, with α ticks and a title."""
    results = _two_settings_results()
    summary = preference_plots.preference_summary(results)
    settings = summary["conditions"][0]["settings"]
    rows = [(n, np.asarray(s["alpha"]), np.asarray(s["goal_costs"])) for n, s in settings.items()]
    figure = preference_plots.plot_preference_rows(rows, ["left arm", "right arm"], "right hand")
    assert figure.get_suptitle().startswith("right hand: which arm")
    axes = np.array(figure.axes).reshape(len(rows), -1)
    for (name, _, _), row in zip(rows, axes, strict=True):
        texts = [t.get_text() for ax in row for t in ax.texts]
        with_gap = [t for t in texts if "ΔJ" in t]
        assert len(with_gap) == 1 and with_gap[0].startswith(name)
        assert f"ΔJ {settings[name]['J_tot_gap']:.3f}" in with_gap[0]
        assert any(t in ("0.25", "0.5", "0.75", "0.19", "0.38", "0.56") for t in texts)  # ticks
    written = preference_plots.write_preference_report(results, tmp_path)
    assert (tmp_path / "preference_map_right-contralateral-dots.png") in written
