"""Problem files: the built-in problems of ``problems/`` and a user's own.

A problem file is Python that defines ``make_problem(**overrides) ->
ReachProblem`` and, optionally, a ``DEFAULTS`` dict naming the keys that
``--set KEY=VALUE`` accepts. Each value given on the command line is read as
the type of its default (an int default takes only integers, a float default
any finite number, a bool default true or false, a string default any text).
"""
from __future__ import annotations

import dataclasses
import importlib.util
import inspect
import math
import typing
from pathlib import Path
from types import ModuleType

from ..exceptions import ProblemError, ReachGraspError, UnknownNameError
from ..reach.problem import ReachProblem


def problems_dir() -> Path:
    """The folder of the built-in problems: ``problems/`` of the repository.

    An installed package carries it as ``casadi_reachgrasp.problems``; in a
    source checkout it is the package's sibling.
    """
    spec = importlib.util.find_spec("casadi_reachgrasp.problems")
    if spec is None or not spec.submodule_search_locations:  # a source checkout: the repository's
        return Path(__file__).resolve().parents[2] / "problems"
    return Path(next(iter(spec.submodule_search_locations)))


def builtin_problems() -> list[str]:
    return sorted(p.stem for p in problems_dir().glob("*.py") if not p.stem.startswith("_"))


def load_problem_module(spec: str) -> ModuleType:
    """Import a problem file by path, or a built-in problem by name."""
    path = Path(spec)
    if path.suffix != ".py":
        if spec not in builtin_problems():
            raise UnknownNameError("problem", spec, builtin_problems())
        path = problems_dir() / f"{spec}.py"
    if not path.is_file():
        raise ProblemError(f"problem file {path} does not exist; built-in problems are: "
                           f"{builtin_problems()}")
    module_spec = importlib.util.spec_from_file_location(f"reachgrasp_problem_{path.stem}", path)
    module = importlib.util.module_from_spec(module_spec)
    try:
        module_spec.loader.exec_module(module)
    except Exception as err:  # a user's file: report any failure as a malformed problem
        raise ProblemError(f"problem file {path} could not be loaded: {type(err).__name__}: {err}. "
                           "It must be Python defining make_problem(**overrides) -> ReachProblem") from err
    if not callable(getattr(module, "make_problem", None)):
        raise ProblemError(f"problem file {path} defines no make_problem(**overrides) function")
    defaults = getattr(module, "DEFAULTS", None)
    if defaults is not None and not isinstance(defaults, dict):
        raise ProblemError(f"problem file {path}: DEFAULTS must be a dict of parameter defaults; "
                           f"got {type(defaults).__name__}")
    return module


def parameters_class(module: ModuleType) -> type | None:
    """The file's ``Parameters`` dataclass, if it declares one."""
    cls = getattr(module, "Parameters", None)
    return cls if isinstance(cls, type) and dataclasses.is_dataclass(cls) else None


def parameter_defaults(module: ModuleType) -> dict:
    """The keys ``--set`` accepts and their defaults: the fields of the file's ``Parameters``
    dataclass (the problem's own first), else its ``DEFAULTS`` dict, else the keyword
    parameters of ``make_problem`` that have a default."""
    cls = parameters_class(module)
    if cls is not None:
        fields = {f.name: f for f in dataclasses.fields(cls)}
        own = cls.own_fields() if hasattr(cls, "own_fields") else list(fields)
        return {name: fields[name].default for name in [*own, *(n for n in fields if n not in own)]}
    if getattr(module, "DEFAULTS", None):
        return dict(module.DEFAULTS)
    params = inspect.signature(module.make_problem).parameters.values()
    return {p.name: (None if p.default is inspect.Parameter.empty else p.default)
            for p in params if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)}


def parameter_types(module: ModuleType) -> dict[str, object]:
    """Each key's declared type (a ``Parameters`` field's annotation), where there is one."""
    cls = parameters_class(module)
    return typing.get_type_hints(cls) if cls is not None else {}


def parameter_help(module: ModuleType) -> dict[str, str]:
    """One-line meanings of the ``--set`` keys: each ``Parameters`` field's ``metadata["help"]``."""
    cls = parameters_class(module)
    if cls is None:
        return {}
    return {f.name: f.metadata.get("help", "") for f in dataclasses.fields(cls)}


def describe_parameters(module: ModuleType) -> list[str]:
    """One line per ``--set`` key of a problem file: ``--set key=default  meaning``."""
    meanings = parameter_help(module)
    shown = {k: (f"{v:.6g}" if isinstance(v, float) else "" if v is None else str(v))
             for k, v in parameter_defaults(module).items()}
    width = max((len(f"{k}={v}") for k, v in shown.items()), default=0)
    return [f"  --set {f'{key}={value}':<{width}}  {meanings.get(key, '')}".rstrip() for key, value in shown.items()]


def describe_problems() -> str:
    """The built-in problems, each with its first docstring line and its ``--set``
    keys, defaults and meanings (``reachgrasp problems``)."""
    blocks = []
    for name in builtin_problems():
        module = load_problem_module(name)
        summary = (module.__doc__ or "").strip().splitlines()[:1]
        lines = [f"{name}: {summary[0] if summary else ''}".rstrip()]
        blocks.append("\n".join(lines + describe_parameters(module)))
    return "\n\n".join(blocks)


def parse_value(text: str):
    """A value without a typed default: int, float, true/false, else the string itself."""
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    for kind in (int, float):
        try:
            value = kind(text)
        except ValueError:
            continue
        if kind is float and not math.isfinite(value):
            raise ProblemError(f"a --set value must be a finite number or text; got {text!r}")
        return value
    return text


def typed_value(key: str, text: str, default, kind=None):
    """``text`` read as the declared type ``kind`` (else the type of ``default``); ProblemError
    names the expected type. An optional key (``float | None``) also takes "none"."""
    if kind is not None and type(None) in typing.get_args(kind):
        if text.lower() == "none":
            return None
        kind = next(a for a in typing.get_args(kind) if a is not type(None))
    kind = kind if kind in (bool, int, float, str) else type(default)
    if kind is bool:
        if text.lower() not in ("true", "false"):
            raise ProblemError(f"--set {key} expects true or false (default {default}); got {text!r}")
        return text.lower() == "true"
    if kind is int:
        try:
            return int(text)
        except ValueError:
            raise ProblemError(f"--set {key} expects an integer (default {default}); "
                               f"got {text!r}") from None
    if kind is float:
        try:
            value = float(text)
        except ValueError:
            raise ProblemError(f"--set {key} expects a number (default {default}); "
                               f"got {text!r}") from None
        if not math.isfinite(value):
            raise ProblemError(f"--set {key} expects a finite number (default {default}); got {text!r}")
        return value
    if kind is str:
        return text
    return parse_value(text)


def parse_overrides(items: list[str], module: ModuleType) -> dict:
    """``KEY=VALUE`` strings into typed overrides; an unknown key lists the valid ones."""
    defaults, types = parameter_defaults(module), parameter_types(module)
    overrides = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ProblemError(f'--set expects KEY=VALUE; got "{item}"')
        if defaults and key not in defaults:
            raise UnknownNameError("problem parameter", key, defaults)
        overrides[key] = typed_value(key, value, defaults.get(key), types.get(key))
    return overrides


def make_problem(module: ModuleType, overrides: dict):
    """Call the file's ``make_problem(**overrides)``; any failure, or a result that is
    not a ReachProblem, is a ProblemError that says so."""
    where = getattr(module, "__file__", module.__name__)
    call = f"make_problem({', '.join(f'{k}={v!r}' for k, v in overrides.items())})"
    try:
        problem = module.make_problem(**overrides)
    except ReachGraspError as err:
        if not overrides:
            raise
        raise ProblemError(f"{call}: {err}") from err
    except Exception as err:  # a user's code: any failure is a problem that cannot be made
        raise ProblemError(f"{where}: {call} failed: {type(err).__name__}: {err}") from err
    if not isinstance(problem, ReachProblem):
        raise ProblemError(f"{where}: make_problem must return a ReachProblem; "
                           f"it returned {type(problem).__name__}")
    return problem
