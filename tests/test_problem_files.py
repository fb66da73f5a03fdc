"""Problem files: the Parameters dataclass form, and the DEFAULTS-dict form of earlier versions."""

import dataclasses

import pytest

from casadi_reachgrasp.apps.problem_files import (load_problem_module, make_problem, parameter_defaults,
                                                  parameter_help, parse_overrides)

# A problem file as earlier versions wrote it: a DEFAULTS dict and the helpers of the flat
# casadi_reachgrasp.problem module (the built-in basket of release 40, its scene trimmed).
OLD_STYLE = '''
from casadi_reachgrasp import ReachProblem
from casadi_reachgrasp.problem import add_map_target, add_motion_costs, add_stance, with_overrides

DEFAULTS = dict(robot="g1_with_hands", hand="right", steps=100, attractors=12, map="",
                w_joint_limits=1.0, w_joint_range=1e4, w_collision=1e4, w_path=1e-3, w_velocity=1e-3,
                w_map=1e3, map_seeds=40, map_seed="centroid", map_surface=0.0, margin_m=0.03,
                stance="fixed", w_stance=0.5)


def make_problem(**overrides):
    o = with_overrides(DEFAULTS, overrides)
    problem = ReachProblem(o["robot"], hand=o["hand"], steps=o["steps"], attractors=o["attractors"])
    basket = problem.add_arrangement("basket", (0.42, -0.45, 0.40), 1.5707963267948966)
    add_motion_costs(problem, o)
    add_stance(problem, o)
    add_map_target(problem, o, "basket", basket.name)
    return problem
'''


def terms(problem):
    return [(type(t).__name__, dataclasses.asdict(t)) for t in problem.costs.terms]


def test_an_old_style_problem_file_makes_the_same_problem_as_the_builtin(tmp_path):
    path = tmp_path / "old_basket.py"
    path.write_text(OLD_STYLE)
    old = load_problem_module(str(path))
    new = load_problem_module("basket")
    assert terms(make_problem(old, {})) == terms(make_problem(new, {}))
    free = make_problem(old, parse_overrides(["stance=free", "w_map=10"], old))
    assert terms(free) == terms(make_problem(new, {"stance": "free", "w_map": 10.0}))


def test_every_key_of_a_builtin_problem_has_a_meaning_and_a_typed_default():
    for name in ("basket", "cylinder_table", "mug_table"):
        module = load_problem_module(name)
        defaults, meanings = parameter_defaults(module), parameter_help(module)
        assert set(defaults) == set(meanings)
        assert all(meanings[k] for k in defaults), name
    basket = load_problem_module("basket")
    assert parse_overrides(["basket_x=0.5", "placement=2"], basket) == {"basket_x": 0.5, "placement": 2}
    assert parse_overrides(["basket_x=none"], basket) == {"basket_x": None}


@pytest.mark.parametrize("overrides, message", [
    ({"placement": 5}, "placement must be one of 0, 1, 2"),
    ({"stance": "walking"}, 'stance must be "fixed" or "free"'),
    ({"bottle": -0.1}, "bottle must be ≥ 0"),
    ({"table_height": float("nan")}, "table_height must be a finite number"),
    ({"w_nothing": 1.0}, "unknown overrides ['w_nothing']"),
])
def test_a_bad_parameter_names_the_key_and_the_valid_values(overrides, message):
    with pytest.raises(ValueError) as err:
        load_problem_module("basket").make_problem(**overrides)
    assert message in str(err.value)
