"""Task-map learning: RRT and frontier exploration, the exhaustive-grid baseline (DESIGN §8),
and the robustness of the grasps found.

Grasps are sampled in a box of grasp parameters θ = (u, ψ, d, β) around a
curve on the object (the stick's axis, the basket handle's arc):

- u: where along the curve; c(u) the curve point, t(u) its tangent;
- ψ: around the curve: the hand sits on the side n(ψ) = cos ψ n₀ + sin ψ b;
- d: standoff [m] of the grasp centre from the curve, along n(ψ);
- β: turn of the grasp axis about the approach axis (0: along t, π: along −t).

θ maps to the 6-D pregrasp pose g of the hand frame: the grasp centre at
c(u) + d n(ψ), the approach axis (palm +y) along −n(ψ), the grasp axis (palm +z)
t turned by β. The RRT starts from one valid grasp, samples θ uniformly,
steps ε from the nearest node toward it and keeps the new grasp if C > θ_accept.
Evaluations run in worker processes, each with its own Bullet client; the
RRT extends its tree in fixed-size batches, so a seed gives the same map for
any number of workers.
"""

from __future__ import annotations

import dataclasses
import gc
import json
import os
import signal
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from datetime import datetime, timezone

import numpy as np
# Loaded here, before any worker forks: the workers' poses need it, and importing it
# (0.1–0.3 s) in the window where the pool starts with Ctrl-C held back widens that window.
from scipy.spatial.transform import Rotation

from .exceptions import UnknownNameError, is_integer, is_number, require
from .grasp_eval import EvaluatorConfig, GraspEvaluator, HandModel, Perturbations, load_hand
from .progress import progress_bar
from .scene import Arrangement, Basket, MeshObject, arrangement
from .task_map import MapError, TaskMap

PARAMETER_NAMES = ("u", "psi", "d", "beta")
PERIODIC = np.array([False, True, False, True])


class _Box:
    """The grasp-parameter box's metric, shared by the families: distances and steps
    in the box normalised to unit edges, periodic coordinates the short way round."""

    lower: np.ndarray
    upper: np.ndarray
    periodic: np.ndarray

    @property
    def span(self) -> np.ndarray:
        return self.upper - self.lower

    @property
    def dim(self) -> int:
        return len(self.lower)

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Distance in the box normalised to unit edges, with periodic coordinates wrapped."""
        diff = np.abs(np.asarray(a) - np.asarray(b)) / self.span
        diff = np.where(self.periodic, np.minimum(diff, 1.0 - diff), diff)
        return np.linalg.norm(diff, axis=-1)

    def step_toward(self, start: np.ndarray, target: np.ndarray, eps: float) -> np.ndarray:
        delta = (target - start) / self.span
        delta = np.where(self.periodic, (delta + 0.5) % 1.0 - 0.5, delta)  # the short way round
        norm = np.linalg.norm(delta)
        if norm > eps:
            delta *= eps / norm
        new = start + delta * self.span
        new = np.where(self.periodic, self.lower + (new - self.lower) % self.span, new)
        return np.clip(new, self.lower, self.upper)

    def quaternion(self, theta: np.ndarray, approach_axis=(0.0, 1.0, 0.0),
                   grasp_axis=(0.0, 0.0, 1.0)) -> np.ndarray:
        return Rotation.from_matrix(self.pose(theta, approach_axis, grasp_axis)[1]).as_quat()


@dataclass(frozen=True)
class GraspFamily(_Box):
    """The grasp-parameter box θ = (u, ψ, d, β) of an object with a grasp curve, and θ -> g."""

    object_name: str
    curve: Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]  # u -> c, t, n0
    lower: np.ndarray
    upper: np.ndarray
    root: np.ndarray  # a known valid grasp, the RRT's root
    parameter_names: tuple[str, ...] = PARAMETER_NAMES
    periodic: np.ndarray = dataclasses.field(default_factory=lambda: PERIODIC.copy())

    def pose(self, theta: np.ndarray, approach_axis=(0.0, 1.0, 0.0),
             grasp_axis=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
        """(position, rotation matrix) of the hand frame in the object frame: the hand's
        ``approach_axis`` along −n(ψ), its ``grasp_axis`` along t turned by β (the
        axes in the hand frame: the right Dex3's +y and +z, the left's −y and +z)."""
        u, psi, d, beta = theta
        c, t, n0 = self.curve(u)
        b = np.cross(t, n0)
        n = np.cos(psi) * n0 + np.sin(psi) * b
        return c + d * n, hand_rotation(-n, t, beta, approach_axis, grasp_axis)

    def poses(self, thetas: np.ndarray, approach_axis=(0.0, 1.0, 0.0),
              grasp_axis=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`pose` of each row of ``thetas`` (n × 4), at once: (n × 3, n × 3 × 3)."""
        u, psi, d, beta = np.asarray(thetas, float).T
        c, t, n0 = (np.array(v) for v in zip(*(self.curve(x) for x in u)))
        n = np.cos(psi)[:, None] * n0 + np.sin(psi)[:, None] * _cross(t, n0)
        approach = -n
        z = np.cos(beta)[:, None] * t + np.sin(beta)[:, None] * _cross(approach, t)
        a, g = np.asarray(approach_axis, float), np.asarray(grasp_axis, float)
        frame = np.stack([approach, z, _cross(approach, z)], axis=-1)
        return c + d[:, None] * n, frame @ np.column_stack([a, g, np.cross(a, g)]).T

    def initial_roots(self, rng, count: int, approach_axis) -> list[np.ndarray]:
        """Where exploration starts: the known valid grasp."""
        return [self.root.copy()]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a × b of n × 3 arrays (np.cross's axis handling costs more than the sum)."""
    return np.column_stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]])


def hand_rotation(approach: np.ndarray, t: np.ndarray, beta: float, approach_axis,
                  grasp_axis) -> np.ndarray:
    """The hand frame's rotation that points its ``approach_axis`` along ``approach`` and
    its ``grasp_axis`` along ``t`` (⟂ approach) turned by β about the approach."""
    z = np.cos(beta) * t + np.sin(beta) * np.cross(approach, t)
    a, g = np.asarray(approach_axis, float), np.asarray(grasp_axis, float)
    return (np.column_stack([approach, z, np.cross(approach, z)])
            @ np.column_stack([a, g, np.cross(a, g)]).T)


MESH_PARAMETER_NAMES = ("x", "y", "z", "rx", "ry", "rz")


@dataclass(frozen=True)
class MeshGraspFamily(_Box):
    """Hand poses relative to an object without a grasp curve: θ = (x, y, z, r), the grasp
    centre [m] and the hand frame's rotation vector r [rad] in the object frame.

    The box spans the mesh's bounds grown by ``margin_m`` (not below the table, z ≥ 0)
    and r ∈ [−π, π]³. Normalised to unit edges, a radian of rotation weighs as much as
    span/2π of translation (about 3 cm for the mug). Exploration is seeded from the
    surface: the approach along the inward normal of a surface sample, at a standoff
    of up to 4 cm, the roll about it sampled.
    """

    object_name: str
    lower: np.ndarray
    upper: np.ndarray
    vertices: np.ndarray  # the mesh, object frame
    faces: np.ndarray
    parameter_names: tuple[str, ...] = MESH_PARAMETER_NAMES
    periodic: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(6, bool))

    def pose(self, theta: np.ndarray, approach_axis=(0.0, 1.0, 0.0),
             grasp_axis=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
        theta = np.asarray(theta, float)
        return theta[:3].copy(), Rotation.from_rotvec(theta[3:]).as_matrix()

    def poses(self, thetas: np.ndarray, approach_axis=(0.0, 1.0, 0.0),
              grasp_axis=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`pose` of each row of ``thetas`` (n × 6), at once: (n × 3, n × 3 × 3)."""
        thetas = np.asarray(thetas, float)
        return thetas[:, :3].copy(), Rotation.from_rotvec(thetas[:, 3:]).as_matrix()

    def initial_roots(self, rng, count: int, approach_axis) -> list[np.ndarray]:
        """``count`` grasps from surface samples (not from below: the table is there)."""
        import trimesh

        mesh = trimesh.Trimesh(self.vertices, self.faces, process=False)
        roots: list[np.ndarray] = []
        while len(roots) < count:
            points, faces = trimesh.sample.sample_surface(mesh, 4 * count, seed=int(rng.integers(2**31)))
            for point, n in zip(points, mesh.face_normals[faces]):
                if n[2] < -0.5 or len(roots) == count:
                    continue
                approach = -n
                ref = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
                t = np.cross(approach, ref)
                R = hand_rotation(approach, t / np.linalg.norm(t), rng.uniform(-np.pi, np.pi),
                                  approach_axis, (0.0, 0.0, 1.0))
                p = point + rng.uniform(0.0, 0.04) * n
                roots.append(np.clip(np.concatenate([p, Rotation.from_matrix(R).as_rotvec()]),
                                     self.lower, self.upper))
        return roots


def grasp_family(arr: Arrangement) -> GraspFamily | MeshGraspFamily:
    """The parameter box of an object: the reference objects' grasp curves, or the
    6-D hand poses around a mesh object."""
    obj = arr.obj
    if isinstance(obj, MeshObject):
        prepared = obj.prepared
        margin = 0.05
        lo, hi = prepared.vertices.min(axis=0) - margin, prepared.vertices.max(axis=0) + margin
        lo[2] = max(lo[2], 0.0)
        return MeshGraspFamily(arr.name, np.concatenate([lo, [-np.pi] * 3]),
                               np.concatenate([hi, [np.pi] * 3]), prepared.vertices, prepared.faces)
    if arr.name == "cylinder":
        half = 0.5 * obj.length + 0.1  # beyond both ends, as a blind explorer would
        def curve(u):
            return np.array([0.0, u, 0.0]), np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
        return GraspFamily("cylinder", curve, np.array([-half, -np.pi, -0.02, -np.pi]),
                           np.array([half, np.pi, 0.12, np.pi]), np.array([0.0, 0.0, 0.01, 0.0]))
    if arr.name == "basket" and isinstance(obj, Basket):
        def curve(u):
            t = obj.handle_tangent(u)
            return obj.handle_point(u), t, np.array([np.cos(u), 0.0, np.sin(u)])
        return GraspFamily("basket", curve, np.array([0.0, -np.pi, -0.02, -np.pi]),
                           np.array([np.pi, np.pi, 0.12, np.pi]),
                           np.array([0.5 * np.pi, 0.0, 0.01, 0.0]))
    raise UnknownNameError("object", arr.name, ["cylinder", "basket", "a mesh (--mesh)"])


# -- parallel evaluation ------------------------------------------------------
_worker: dict = {}


def _exit_quietly(signum, frame) -> None:
    os._exit(128 + signum)


def _init_worker(object_name: str, config: EvaluatorConfig, side: str = "right") -> None:
    if _worker.get("subprocess"):
        # Ctrl-C reaches the whole process group: a worker just ends, without a
        # traceback of its own, and the parent reports the interrupt. SIGINT arrives
        # blocked (see Evaluations) until this handler is in place.
        signal.signal(signal.SIGINT, _exit_quietly)
        if hasattr(signal, "pthread_sigmask"):
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        _end_with_parent()
    arr = arrangement(object_name)
    _worker["evaluator"] = GraspEvaluator(arr, load_hand(side=side), config)
    _worker["family"] = grasp_family(arr)


def _end_with_parent() -> None:
    """On Linux, have the kernel end this worker when its parent process ends, so that
    no worker outlives an interrupted run (even one forked as the parent stopped)."""
    try:
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):  # not Linux: the parent terminates its workers
        return
    if os.getppid() != _worker.get("parent"):  # it ended before the request took effect
        os._exit(1)


def _init_subprocess(object_name: str, config: EvaluatorConfig, side: str) -> None:
    _worker["subprocess"] = True
    _init_worker(object_name, config, side)


def _ready(_: int) -> bool:
    return True


def _evaluate(theta: np.ndarray) -> float:
    fam, evaluator = _worker["family"], _worker["evaluator"]
    p, _ = fam.pose(theta)
    return evaluator.evaluate(p, fam.quaternion(theta, evaluator.hand.approach_axis))


def _evaluate_pose(pose: tuple[np.ndarray, np.ndarray]) -> float:
    return _worker["evaluator"].evaluate(*pose)


def available_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def worker_count(requested: int, tasks: int) -> int:
    """Workers actually started: at most one per CPU and one per evaluation.

    Each worker holds a Bullet client and a hand (about 80 MB), so asking for
    more than the machine has only costs memory.
    """
    return max(1, min(int(requested), available_cpus(), int(tasks)))


class Evaluations:
    """Evaluates batches of θ in ``workers`` processes (or in this one for 1).

    A context manager: leaving it normally shuts the workers down; leaving it
    by an exception (Ctrl-C included) terminates them, so none is orphaned.
    """

    def __init__(self, object_name: str, workers: int, config: EvaluatorConfig,
                 tasks: int | None = None, side: str = "right") -> None:
        self.workers = worker_count(workers, tasks if tasks is not None else workers)
        self.count = 0
        if self.workers == 1:
            _init_worker(object_name, config, side)
            self.pool = None
        else:
            # Workers are forked, and made to ignore Ctrl-C, with SIGINT blocked: one that
            # arrives meanwhile waits until every worker is up, then stops the parent.
            masked = hasattr(signal, "pthread_sigmask")
            self.pool = None
            _worker["parent"] = os.getpid()  # inherited by the forked workers
            try:
                if masked:
                    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
                # The parent's objects frozen while it forks, so that a worker's garbage
                # collector never finalises what it inherited: after the Ray executor had
                # run in this process, both workers segfaulted in Ray's library that way.
                gc.freeze()
                try:
                    self.pool = ProcessPoolExecutor(self.workers, initializer=_init_subprocess,
                                                    initargs=(object_name, config, side))
                    list(self.pool.map(_ready, range(self.workers)))  # forks every worker
                finally:
                    gc.unfreeze()
                    if masked:  # a Ctrl-C held back is raised here
                        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
            except BaseException:
                self._terminate()
                raise

    def __call__(self, thetas: list[np.ndarray]) -> list[float]:
        self.count += len(thetas)
        if self.pool is None:
            return [_evaluate(t) for t in thetas]
        # One θ per task: evaluations take 5–60 ms, so a dynamic share keeps both busy.
        return list(self.pool.map(_evaluate, thetas, chunksize=1))

    def poses(self, poses: list[tuple[np.ndarray, np.ndarray]]) -> list[float]:
        """C(g) of hand poses g = (position, quaternion) in the object frame."""
        self.count += len(poses)
        if self.pool is None:
            return [_evaluate_pose(g) for g in poses]
        return list(self.pool.map(_evaluate_pose, poses, chunksize=1))

    def __enter__(self) -> "Evaluations":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self._terminate()
        elif self.pool is not None:
            self.pool.shutdown()

    def _terminate(self) -> None:
        if self.pool is None:
            return
        # ProcessPoolExecutor has no public terminate before Python 3.14.
        for process in list(getattr(self.pool, "_processes", {}).values()):
            process.terminate()
        self.pool.shutdown(wait=True, cancel_futures=True)


class _RayWorker:
    """A Ray actor's state: its own Bullet client and hand, as a local worker has."""

    def __init__(self, object_name: str, config: EvaluatorConfig, side: str) -> None:
        _init_worker(object_name, config, side)

    def evaluate(self, thetas: list[np.ndarray]) -> list[float]:
        return [_evaluate(t) for t in thetas]

    def evaluate_poses(self, poses: list[tuple[np.ndarray, np.ndarray]]) -> list[float]:
        return [_evaluate_pose(g) for g in poses]


class RayEvaluations:
    """Evaluates batches of θ on Ray: one actor per worker, each with its own Bullet.

    ``address`` joins a running cluster (``HOST:PORT``, as ``ray start --head``
    prints); without it a local Ray instance with ``workers`` CPUs is started on
    127.0.0.1 and stopped on exit. A batch goes out in small chunks, each to the
    next actor free; an evaluation does not depend on the ones before it, so the
    results, and a map learned from them, are those of the local executor.
    """

    def __init__(self, object_name: str, workers: int, config: EvaluatorConfig,
                 tasks: int | None = None, side: str = "right", address: str | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise MapError("--executor ray needs Ray: pip install 'casadi-reachgrasp[ray]'") from None
        self.ray, self.count, self.started = ray, 0, False
        self.workers = max(1, min(int(workers), int(tasks)) if tasks is not None else int(workers))
        if not ray.is_initialized():
            options = dict(include_dashboard=False, log_to_driver=False, logging_level="ERROR")
            try:
                if address:
                    ray.init(address=address, **options)
                else:
                    ray.init(num_cpus=self.workers, _node_ip_address="127.0.0.1", **options)
            except (ConnectionError, RuntimeError, ValueError) as err:
                raise MapError(f"cannot start or reach Ray{f' at {address}' if address else ''}: "
                               f"{err}") from None
            self.started = True
        actor = ray.remote(num_cpus=1)(_RayWorker)
        self.actors = [actor.remote(object_name, config, side) for _ in range(self.workers)]

    CHUNK = 4  # grasps a task; each actor has two tasks in flight

    def __call__(self, thetas: list[np.ndarray]) -> list[float]:
        return self._run("evaluate", thetas)

    def poses(self, poses: list[tuple[np.ndarray, np.ndarray]]) -> list[float]:
        return self._run("evaluate_poses", poses)

    def _run(self, method: str, items: list) -> list[float]:
        """The items' qualities, in order. An actor gets its next chunk as soon as it
        returns one: an evaluation takes 5–60 ms, so halves split in advance left one
        actor idle while the other finished (1.44× with 2 actors against 1.86× for
        the local pool on the same 200 stick grasps)."""
        self.count += len(items)
        size = max(1, min(self.CHUNK, -(-len(items) // (2 * len(self.actors)))))
        chunks = iter([range(i, min(i + size, len(items))) for i in range(0, len(items), size)])
        results: list[float] = [0.0] * len(items)
        pending: dict = {}

        def submit(actor) -> None:
            chunk = next(chunks, None)
            if chunk is not None:
                pending[getattr(actor, method).remote([items[i] for i in chunk])] = (actor, chunk)

        for actor in self.actors:
            submit(actor)
            submit(actor)
        while pending:
            (done,), _ = self.ray.wait(list(pending), num_returns=1)
            actor, chunk = pending.pop(done)
            for i, quality in zip(chunk, self.ray.get(done)):
                results[i] = quality
            submit(actor)
        return results

    def __enter__(self) -> "RayEvaluations":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        for a in self.actors:
            self.ray.kill(a)
        if self.started:
            self.ray.shutdown()


EXECUTORS = ("local", "ray")


def evaluations(object_name: str, workers: int, config: EvaluatorConfig, *, tasks: int,
                side: str, executor: str = "local", address: str | None = None):
    """The executor of grasp evaluations: local processes (default) or Ray actors."""
    if executor not in EXECUTORS:
        raise UnknownNameError("executor", executor, list(EXECUTORS))
    if executor == "ray":
        return RayEvaluations(object_name, workers, config, tasks=tasks, side=side, address=address)
    if address:
        raise MapError("--address is for --executor ray")
    return Evaluations(object_name, workers, config, tasks=tasks, side=side)


class Progress:
    """Progress of map learning: a bar on a terminal; elsewhere one line every few
    seconds (evaluations done, valid grasps found, rate); the last line always;
    nothing when quiet."""

    def __init__(self, total: int, quiet: bool, every_s: float = 2.0,
                 what: str = "grasp evaluations", unit: str = "evaluations",
                 found: str = "valid grasps") -> None:
        self.total, self.quiet, self.every_s = total, quiet, every_s
        self.unit, self.found = unit, found
        self.start = self.last = time.perf_counter()
        self.bar = progress_bar(total, what, quiet=quiet, unit="eval")

    def __call__(self, done: int, valid: int, final: bool = False) -> None:
        now = time.perf_counter()
        if self.bar is not None:
            self.bar.update(done - self.bar.n)
            self.bar.set_postfix_str(f"{valid} {self.found}")
            if not final:
                return
            self.bar.close()
        if self.quiet or (not final and now - self.last < self.every_s):
            return
        self.last = now
        rate = done / max(now - self.start, 1e-9)
        print(f"  {done:6d}/{self.total} {self.unit}, {valid:5d} {self.found}, {rate:6.1f} eval/s",
              file=sys.stderr, flush=True)


@dataclass
class LearnResult:
    task_map: TaskMap
    evaluations: int
    valid: int
    seconds: float
    thetas: np.ndarray  # every evaluated θ
    qualities: np.ndarray  # and its quality


def _build_map(fam: GraspFamily, hand: HandModel, thetas, quality, parent, meta) -> TaskMap:
    thetas = np.asarray(thetas, float).reshape(-1, fam.dim)
    positions = np.array([fam.pose(t)[0] for t in thetas]).reshape(-1, 3)
    quats = np.array([fam.quaternion(t, hand.approach_axis) for t in thetas]).reshape(-1, 4)
    return TaskMap(positions, quats, np.asarray(quality, float), np.asarray(parent, int), meta, thetas)


def _meta(fam, hand: HandModel, method, seed, evaluations, config, extra) -> dict:
    return {"object": fam.object_name, "hand": hand.name, "hand_frame": f"{hand.side}_grasp_center",
            "evaluator": config.as_dict(), "method": method, "seed": seed,
            "evaluations": evaluations, "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "parameters": list(fam.parameter_names), "lower": fam.lower.tolist(),
            "upper": fam.upper.tolist(), **extra}


def _exploration_start(object_name: str, budget, step, seed, workers,
                       config: EvaluatorConfig | None, quiet: bool, hand: str):
    """The explorers' arguments checked, and what they start from: the evaluator
    settings, the grasp family, the random generator, the progress display, the hand."""
    require(is_integer(budget) and budget >= 1, f"budget must be an integer ≥ 1; got {budget!r}")
    require(is_number(step) and 0 < step <= 1, f"step ε must lie in (0, 1]; got {step!r}")
    require(is_integer(seed) and seed >= 0, f"seed must be an integer ≥ 0; got {seed!r}")
    require(is_integer(workers) and workers >= 1, f"workers must be an integer ≥ 1; got {workers!r}")
    return (config or EvaluatorConfig(), grasp_family(arrangement(object_name)),
            np.random.default_rng(seed), Progress(budget, quiet), load_hand(side=hand))


def _roots(evaluate, fam, accept: float, object_name: str, rng, approach_axis, budget: int):
    """Where exploration starts: (valid roots, their qualities, every θ tried, its quality).

    A curve family's known root grasp, which must be valid. A mesh family's surface
    seeds (:meth:`MeshGraspFamily.initial_roots`), 16 at a time until one holds, at
    most a quarter of the budget (or 64, or the whole budget if smaller); every seed that
    holds is a root."""
    if isinstance(fam, GraspFamily):
        root_q = evaluate([fam.root])[0]
        if root_q <= accept:
            raise MapError(f"the root grasp {fam.root.tolist()} of {object_name} fails "
                           f"(quality {root_q:g} ≤ {accept:g}); give a valid root grasp")
        return [fam.root.copy()], [root_q], [fam.root.copy()], [root_q]
    tried, tried_q = [], []
    limit = min(budget, max(64, budget // 4))
    while len(tried) < limit and not any(q > accept for q in tried_q):
        batch = fam.initial_roots(rng, min(16, limit - len(tried)), approach_axis)
        tried += batch
        tried_q += evaluate(batch)
    roots = [(t, q) for t, q in zip(tried, tried_q) if q > accept]
    if not roots:
        raise MapError(f"none of {len(tried)} hand poses from the surface of {fam.object_name} grasps "
                       "it in Bullet: the object may be too large or too small for the hand "
                       "(try --scale), or too heavy")
    return [t for t, _ in roots], [q for _, q in roots], tried, tried_q


def learn_rrt(object_name: str, *, budget: int = 400, step: float = 0.08, accept: float = 0.0,
              seed: int = 0, workers: int = 1, batch: int = 8, quiet: bool = False,
              config: EvaluatorConfig | None = None, hand: str = "right",
              executor: str = "local", address: str | None = None) -> LearnResult:
    """RRT exploration of the valid-grasp region, from the family's root grasp.

    ``step`` is ε in the box normalised to unit edges; ``accept`` is θ, the
    quality a grasp must exceed; ``budget`` counts evaluations; ``hand`` is the
    G1's hand that grasps (``right`` or ``left``). ``executor`` runs the
    evaluations in local processes (``"local"``) or on Ray (``"ray"``, on the
    cluster at ``address`` if given): the same seed learns the same map.
    """
    config, fam, rng, progress, hand_model = _exploration_start(
        object_name, budget, step, seed, workers, config, quiet, hand)
    t0 = time.perf_counter()
    with evaluations(object_name, workers, config, tasks=budget, side=hand, executor=executor,
                     address=address) as evaluate:
        nodes, quality, tried, tried_q = _roots(evaluate, fam, accept, object_name, rng,
                                                hand_model.approach_axis, budget)
        parent = [-1] * len(nodes)
        while evaluate.count < budget:
            n = min(batch, budget - evaluate.count)
            samples = fam.lower + rng.random((n, fam.dim)) * fam.span
            tree = np.array(nodes)
            nearest = [int(np.argmin(fam.distance(tree, s))) for s in samples]
            candidates = [fam.step_toward(tree[i], s, step) for i, s in zip(nearest, samples)]
            results = evaluate(candidates)
            for i, cand, q in zip(nearest, candidates, results):
                tried.append(cand)
                tried_q.append(q)
                if q > accept:
                    nodes.append(cand)
                    quality.append(q)
                    parent.append(i)
            progress(evaluate.count, len(nodes))
        progress(evaluate.count, len(nodes), final=True)
    meta = _meta(fam, hand_model, "rrt", seed, evaluate.count, config,
                 {"step": step, "accept": accept, "batch": batch})
    task_map = _build_map(fam, hand_model, nodes, quality, parent, meta)
    return LearnResult(task_map, evaluate.count, len(nodes), time.perf_counter() - t0,
                       np.array(tried), np.array(tried_q))


# The frontier explorer's step ε (unit box). At 0.1 one seed of eight covered under 80 % of
# the grid's valid grasps; at 0.11 all eight cover 81–93 % at 5.3× fewer evaluations per
# valid grasp than the grid (``benchmarks/HISTORY.md``, release 37), still finer than the
# grid's own spacing (1/8 of the box along u, ψ and β).
FRONTIER_STEP = 0.11


def likely_to_fail(distances: np.ndarray, ok: np.ndarray, vote: int,
                   within: float = np.inf) -> bool:
    """Whether a candidate grasp would most likely fail: most of the ``vote`` tried grasps
    nearest to it failed. ``distances``: from the candidate to every tried grasp (``ok``
    saying which held), then to the candidates already picked, which count as untried:
    a candidate nearest to one of those is not refused, nor one with no tried grasp
    closer than ``within`` (unexplored space, where far failures say little). A vote,
    not the nearest alone: where the valid region is porous the nearest is often a
    failure beside valid grasps (``benchmarks/HISTORY.md``, release 34)."""
    tried = len(ok)
    if int(np.argmin(distances)) >= tried or distances[:tried].min() >= within:
        return False
    nearest = np.argsort(distances[:tried])[:vote]
    return 2 * int(np.sum(~ok[nearest])) > len(nearest)


def learn_frontier(object_name: str, *, budget: int = 2000, step: float = FRONTIER_STEP,
                   accept: float = 0.0, seed: int = 0, workers: int = 1, batch: int = 8,
                   explore: float = 0.2, directions: int = 6, spacing: float = 0.7,
                   vote: int = 3, quiet: bool = False,
                   config: EvaluatorConfig | None = None, hand: str = "right",
                   executor: str = "local", address: str | None = None) -> LearnResult:
    """RRT-style exploration that spends its evaluations where they add grasps.

    Each candidate is either, with probability ``explore``, the farthest of 8
    uniform samples from every grasp tried so far (a new root when valid: the
    valid region need not be connected; not a sample where most of the ``vote``
    grasps tried nearest to it failed, one of them within 2ε), or a step of ε
    from a valid node. The
    node is drawn with weight 1/n², n the grasps tried within ε of it (the
    frontier first), and of ``directions`` random steps the one farthest from
    everything tried is taken, unless most of the ``vote`` grasps tried nearest to
    it failed. A candidate within ``spacing`` ε of a grasp already tried is not
    evaluated.
    Extensions inside the valid region mostly succeed, so a valid grasp costs
    far fewer evaluations than with the RRT's uniform samples, which step off
    the region's edge (``benchmarks/grasp_eval.py``).
    """
    require(is_integer(vote) and vote >= 1, f"vote must be an integer ≥ 1; got {vote!r}")
    config, fam, rng, progress, hand_model = _exploration_start(
        object_name, budget, step, seed, workers, config, quiet, hand)
    t0 = time.perf_counter()
    with evaluations(object_name, workers, config, tasks=budget, side=hand, executor=executor,
                     address=address) as evaluate:
        nodes, quality, tried, tried_q = _roots(evaluate, fam, accept, object_name, rng,
                                                hand_model.approach_axis, budget)
        parent, crowd = [-1] * len(nodes), [1.0] * len(nodes)
        while evaluate.count < budget:
            known, ok = np.array(tried), np.array(tried_q) > accept
            weights = 1.0 / np.array(crowd) ** 2
            picks: list[tuple[np.ndarray, int]] = []
            for _ in range(50 * batch):  # draws, most of them kept
                if len(picks) == min(batch, budget - evaluate.count):
                    break
                seen = np.vstack([known] + [c[None, :] for c, _ in picks])
                if rng.random() < explore:
                    samples = fam.lower + rng.random((8, fam.dim)) * fam.span
                    dist = [fam.distance(seen, s) for s in samples]
                    far = np.array([d.min() for d in dist])
                    # Not where the grasps tried within 2ε mostly failed: that is explored.
                    far[np.array([likely_to_fail(d, ok, vote, 2 * step) for d in dist], dtype=bool)] = -1.0
                    if far.max() >= 0:
                        picks.append((samples[int(np.argmax(far))], -1))
                    continue
                i = int(rng.choice(len(nodes), p=weights / weights.sum()))
                d = rng.normal(size=(directions, fam.dim))
                d /= np.linalg.norm(d, axis=1, keepdims=True)
                steps = nodes[i] + step * d * fam.span
                steps = np.where(fam.periodic, fam.lower + (steps - fam.lower) % fam.span, steps)
                steps = steps[np.all((steps >= fam.lower) & (steps <= fam.upper), axis=1)]
                if not len(steps):
                    continue
                dist = [fam.distance(seen, s) for s in steps]
                far = np.array([d.min() for d in dist])
                far[np.array([likely_to_fail(d, ok, vote) for d in dist], dtype=bool)] = -1.0
                k = int(np.argmax(far))
                if far[k] >= spacing * step:
                    picks.append((steps[k], i))
            if not picks:
                break  # the region is filled at this ε
            results = evaluate([c for c, _ in picks])
            for (cand, i), q in zip(picks, results):
                near = fam.distance(np.array(nodes), cand) < step
                crowd = (np.array(crowd) + near).tolist()
                if q > accept:
                    nodes.append(cand)
                    quality.append(q)
                    parent.append(i)
                    crowd.append(1.0 + float(np.sum(fam.distance(np.array(tried), cand) < step)))
                tried.append(cand)
                tried_q.append(q)
            progress(evaluate.count, len(nodes))
        progress(evaluate.count, len(nodes), final=True)
    meta = _meta(fam, hand_model, "frontier", seed, evaluate.count, config,
                 {"step": step, "accept": accept, "batch": batch, "explore": explore,
                  "directions": directions, "spacing": spacing, "vote": vote})
    task_map = _build_map(fam, hand_model, nodes, quality, parent, meta)
    return LearnResult(task_map, evaluate.count, len(nodes), time.perf_counter() - t0,
                       np.array(tried), np.array(tried_q))


def score_robustness(task_map: TaskMap, object_name: str, *,
                     perturbations: Perturbations = Perturbations(), workers: int = 1,
                     quiet: bool = False, config: EvaluatorConfig | None = None,
                     hand: str = "right", executor: str = "local",
                     address: str | None = None) -> TaskMap:
    """The map with each grasp's robustness: the share of its ``perturbations``
    (Bullet replays, each moved a little) that succeed. ``meta["robustness"]``
    records the perturbations and the evaluations they took."""
    config = config or EvaluatorConfig()
    poses = [g for i in range(len(task_map))
             for g in perturbations.poses(task_map.positions[i], task_map.quaternions[i])]
    progress = Progress(len(poses), quiet, what="robustness replays", unit="replays", found="held")
    results: list[float] = []
    t0 = time.perf_counter()
    with evaluations(object_name, workers, config, tasks=len(poses), side=hand, executor=executor,
                     address=address) as evaluate:
        for start in range(0, len(poses), 64):
            results += evaluate.poses(poses[start:start + 64])
            progress(len(results), int(np.sum(np.array(results) > 0)))
        progress(len(results), int(np.sum(np.array(results) > 0)), final=True)
    held = (np.array(results) > 0).reshape(len(task_map), perturbations.samples)
    meta = {**task_map.meta, "robustness": {**perturbations.as_dict(), "evaluations": len(poses),
                                            "seconds": round(time.perf_counter() - t0, 1)}}
    return dataclasses.replace(task_map, robustness=held.mean(axis=1), meta=meta)


MESH_GRID = (5, 5, 4, 4, 4, 4)  # the default grid over a mesh family's 6-D box


def grid_points(fam: GraspFamily | MeshGraspFamily, counts: tuple[int, ...]) -> np.ndarray:
    axes = []
    for k, n in enumerate(counts):
        if fam.periodic[k]:
            axes.append(fam.lower[k] + fam.span[k] * np.arange(n) / n)  # no duplicate at ±π
        else:
            axes.append(np.linspace(fam.lower[k], fam.upper[k], n))
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, fam.dim)


def learn_grid(object_name: str, *, counts: tuple[int, ...] | None = None,
               accept: float = 0.0, workers: int = 1, quiet: bool = False,
               config: EvaluatorConfig | None = None, budget: int | None = None,
               hand: str = "right", executor: str = "local",
               address: str | None = None) -> LearnResult:
    """Exhaustive grid over the same box: the baseline. ``budget`` truncates it.
    ``counts``: points per parameter (default (11, 8, 5, 8) over (u, ψ, d, β), and
    :data:`MESH_GRID` over a mesh family's (x, y, z, r))."""
    fam = grasp_family(arrangement(object_name))
    counts = tuple(counts or ((11, 8, 5, 8) if fam.dim == 4 else MESH_GRID))
    require(len(counts) == fam.dim and all(is_integer(n) and n >= 1 for n in counts),
            f"counts must be {fam.dim} integers ≥ 1 ({', '.join(fam.parameter_names)}); got {counts!r}")
    require(budget is None or (is_integer(budget) and budget >= 1),
            f"budget must be an integer ≥ 1 or None; got {budget!r}")
    require(is_integer(workers) and workers >= 1, f"workers must be an integer ≥ 1; got {workers!r}")
    config = config or EvaluatorConfig()
    points = grid_points(fam, counts)
    if budget is not None:
        points = points[:budget]
    progress = Progress(len(points), quiet)
    t0 = time.perf_counter()
    results: list[float] = []
    hand_model = load_hand(side=hand)
    with evaluations(object_name, workers, config, tasks=len(points), side=hand, executor=executor,
                     address=address) as evaluate:
        for start in range(0, len(points), 32):
            results += evaluate(list(points[start:start + 32]))
            progress(len(results), int(np.sum(np.array(results) > accept)))
        progress(len(results), int(np.sum(np.array(results) > accept)), final=True)
    results_arr = np.array(results)
    keep = results_arr > accept
    meta = _meta(fam, hand_model, "grid", 0, len(points), config,
                 {"counts": list(counts), "accept": accept})
    task_map = _build_map(fam, hand_model, points[keep], results_arr[keep],
                          -np.ones(int(keep.sum()), int), meta)
    return LearnResult(task_map, len(points), int(keep.sum()), time.perf_counter() - t0,
                       points, results_arr)


def coverage(fam: GraspFamily, grid_valid: np.ndarray, rrt_nodes: np.ndarray, eps: float) -> float:
    """Share of the grid's valid grasps that lie within ε of some RRT node."""
    if len(grid_valid) == 0:
        return float("nan")
    d = np.array([fam.distance(rrt_nodes, g).min() for g in grid_valid])
    return float(np.mean(d <= eps))


def meta_json(task_map: TaskMap) -> str:
    return json.dumps(task_map.meta, indent=2)
