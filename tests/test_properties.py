"""Property-based tests (hypothesis): SSV distances against python-fcl on random shapes
and poses, and every reader of a user's file on random corrupt input, where each input
gets either a result or a named error, never a crash."""

import io
import json

import casadi as ca
import fcl
import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from test_ssv import fcl_capsule, fcl_distance, fcl_triangles

from casadi_reachgrasp.exceptions import TrajectoryFileError
from casadi_reachgrasp.io.export import read_sidecar, read_trajectory
from casadi_reachgrasp.model.ssv import Capsule, Rss, Sphere, capsule_distance
from casadi_reachgrasp.taskmaps.task_map import MapError, TaskMap, load_map

TOL_M = 1e-6

coordinate = st.floats(-0.5, 0.5, allow_nan=False)
point = st.tuples(coordinate, coordinate, coordinate).map(np.array)
radius = st.floats(0.005, 0.08)


@st.composite
def capsules(draw):
    a, b = draw(point), draw(point)
    assume(np.linalg.norm(b - a) > 1e-3)  # fcl's capsule needs a length
    return a, b, draw(radius)


@st.composite
def rotations(draw):
    q = np.array(draw(st.tuples(*[st.floats(-1, 1)] * 4)))
    assume(np.linalg.norm(q) > 0.2)
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@settings(max_examples=60, deadline=None)
@given(capsules(), capsules())
def test_capsule_capsule_distance_equals_fcl(first, second):
    (a1, b1, r1), (a2, b2, r2) = first, second
    d_ref = fcl_distance(fcl_capsule(a1, b1, r1), fcl_capsule(a2, b2, r2))
    assume(d_ref > 1e-3)  # fcl reports penetration as 0 or a depth estimate
    d = float(capsule_distance(ca.DM(a1), ca.DM(b1), r1, Capsule(a2, b2, r2)))
    assert abs(d - d_ref) < TOL_M


@settings(max_examples=60, deadline=None)
@given(capsules(), point, radius)
def test_capsule_sphere_distance_equals_fcl(capsule, centre, r_sphere):
    a, b, r = capsule
    d_ref = fcl_distance(fcl_capsule(a, b, r),
                         fcl.CollisionObject(fcl.Sphere(r_sphere), fcl.Transform(centre)))
    assume(d_ref > 1e-3)
    d = float(capsule_distance(ca.DM(a), ca.DM(b), r, Sphere(centre, r_sphere)))
    assert abs(d - d_ref) < TOL_M


@settings(max_examples=60, deadline=None)
@given(capsules(), point, rotations(), st.floats(0.02, 0.3), st.floats(0.02, 0.3),
       st.floats(0.0, 0.03))
def test_capsule_rectangle_distance_equals_fcl_triangles(capsule, centre, R, half_u, half_v, r_rect):
    """The rectangle core as two triangles and the capsule core as a needle-thin
    triangle: FCL's triangle distance is exact (test_ssv explains why not its box)."""
    a, b, r = capsule
    rect = Rss(centre, R[:, 0], R[:, 1], half_u, half_v, r_rect)
    needle = b + 1e-10 * R[:, 2]
    core_ref = fcl_distance(fcl_triangles(rect.corners(), [[0, 1, 2], [0, 2, 3]]),
                            fcl_triangles([a, b, needle], [[0, 1, 2]]))
    assume(core_ref > 1e-4)
    d = float(capsule_distance(ca.DM(a), ca.DM(b), r, rect))
    assert abs(d - (core_ref - r - r_rect)) < TOL_M


# -- map files ---------------------------------------------------------------------

GOOD_META = {"object": "cylinder", "hand": "g1_with_hands_right", "method": "rrt", "seed": 0,
             "evaluations": 3, "date": "2026-12-14"}


def good_arrays(n=3):
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    return {"positions": np.zeros((n, 3)), "quaternions": q, "quality": np.ones(n),
            "parent": np.array([-1] + [0] * (n - 1)), "params": np.zeros((n, 4)),
            "meta": np.array(json.dumps(GOOD_META))}


def corrupt_array(draw, array: np.ndarray) -> np.ndarray:
    kind = draw(st.sampled_from(["keep", "nan", "inf", "reshape", "strings", "complex", "bool",
                                 "empty", "scalar", "large", "fractional"]))
    a = np.array(array, dtype=float) if array.dtype.kind in "biuf" else array
    if kind == "nan" and a.size and a.dtype.kind == "f":
        a = a.copy()
        a.flat[draw(st.integers(0, a.size - 1))] = np.nan
    elif kind == "inf" and a.size and a.dtype.kind == "f":
        a = a.copy()
        a.flat[draw(st.integers(0, a.size - 1))] = np.inf
    elif kind == "reshape":
        a = np.zeros(draw(st.lists(st.integers(0, 5), min_size=0, max_size=3)))
    elif kind == "strings":
        a = np.full(array.shape, "x")
    elif kind == "complex":
        a = np.asarray(a, dtype=complex)
    elif kind == "bool":
        a = np.ones(array.shape, dtype=bool)
    elif kind == "empty":
        a = np.zeros((0,) + array.shape[1:])
    elif kind == "scalar":
        a = np.array(draw(st.floats(allow_nan=True)))
    elif kind == "large":
        a = np.full(array.shape, 1e300)
    elif kind == "fractional":
        a = np.full(array.shape, 0.5)
    return a


meta_texts = st.one_of(
    st.text(max_size=40),
    st.just("[" * 5000),  # deep nesting
    st.builds(json.dumps, st.dictionaries(st.sampled_from(list(GOOD_META) + ["x"]),
                                          st.one_of(st.integers(), st.text(max_size=5), st.none(),
                                                    st.booleans(), st.floats()), max_size=8)),
    st.builds(lambda drop: json.dumps({k: v for k, v in GOOD_META.items() if k != drop}),
              st.sampled_from(list(GOOD_META))),
    st.just(json.dumps(GOOD_META)),
)


@st.composite
def map_files(draw):
    arrays = good_arrays(draw(st.integers(1, 4)))
    for key in list(arrays):
        if key == "meta":
            if draw(st.booleans()):
                arrays["meta"] = np.array(draw(meta_texts))
        elif draw(st.booleans()):
            arrays[key] = corrupt_array(draw, arrays[key])
        if draw(st.integers(0, 9)) == 0:
            del arrays[key]
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    data = buf.getvalue()
    if draw(st.integers(0, 5)) == 0:  # a truncated or overwritten file
        cut = draw(st.integers(0, len(data)))
        data = data[:cut] + draw(st.binary(max_size=20))
    return data


@settings(max_examples=150, deadline=None)
@given(map_files())
def test_the_map_loader_returns_a_valid_map_or_names_the_defect(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("maps") / "random.npz"
    path.write_bytes(data)
    try:
        task_map = load_map(path)
    except MapError as err:
        assert str(err)
        return
    assert isinstance(task_map, TaskMap) and len(task_map) > 0
    assert np.isfinite(task_map.positions).all() and np.isfinite(task_map.quaternions).all()
    assert np.allclose(np.linalg.norm(task_map.quaternions, axis=1), 1.0, atol=1e-6)


# -- trajectory CSV and sidecar ----------------------------------------------------------

COLUMNS = ["t", "base_x", "base_y", "base_z", "joint_a", "hand_x"]


def good_csv(rows=6) -> str:
    lines = [",".join(COLUMNS)]
    for k in range(rows):
        lines.append(",".join([f"{0.02 * k:.6f}"] + [f"{0.1 * k + j:.12g}" for j in range(5)]))
    return "\n".join(lines) + "\n"


@st.composite
def csv_files(draw):
    text = good_csv(draw(st.integers(1, 6)))
    how = draw(st.sampled_from(["truncate", "cell", "insert", "garbage", "lines"]))
    if how == "truncate":
        return text[:draw(st.integers(0, len(text)))].encode()
    if how == "cell":
        rows = [line.split(",") for line in text.splitlines()]
        r, c = draw(st.integers(0, len(rows) - 1)), draw(st.integers(0, len(COLUMNS) - 1))
        rows[r][c] = draw(st.text(max_size=8))
        return ("\n".join(",".join(row) for row in rows) + "\n").encode("utf-8", "surrogatepass")
    if how == "insert":
        at = draw(st.integers(0, len(text)))
        return text[:at].encode() + draw(st.binary(max_size=16)) + text[at:].encode()
    if how == "lines":
        lines = text.splitlines()
        kept = draw(st.lists(st.sampled_from(lines), max_size=8))
        return ("\n".join(kept) + "\n").encode()
    return draw(st.binary(max_size=200))


@settings(max_examples=200, deadline=None)
@given(csv_files())
def test_the_csv_reader_returns_finite_rows_or_names_the_defect(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("csv") / "traj.csv"
    path.write_bytes(data)
    try:
        header, values = read_trajectory(path)
    except TrajectoryFileError as err:
        assert str(err)
        return
    assert header[0] == "t" and values.shape[1] == len(header) and len(values) >= 1
    assert np.isfinite(values).all() and (np.diff(values[:, 0]) > 0).all()


sidecar_texts = st.one_of(
    st.binary(max_size=60),
    st.text(max_size=60).map(str.encode),
    st.builds(lambda d: json.dumps(d).encode(),
              st.dictionaries(st.sampled_from(["robot", "dt_s", "steps", "scene"]),
                              st.one_of(st.integers(), st.floats(), st.text(max_size=6),
                                        st.none(), st.lists(st.integers(), max_size=3)),
                              max_size=4)),
)


@settings(max_examples=150, deadline=None)
@given(sidecar_texts)
def test_the_sidecar_reader_returns_a_valid_sidecar_or_names_the_defect(tmp_path_factory, data):
    folder = tmp_path_factory.mktemp("side")
    (folder / "traj.json").write_bytes(data)
    try:
        meta = read_sidecar(folder / "traj.csv")
    except TrajectoryFileError as err:
        assert str(err)
        return
    assert isinstance(meta["robot"], str) and 0 < meta["dt_s"] < np.inf
