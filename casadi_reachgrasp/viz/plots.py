"""Plots of solutions (matplotlib, PNG, no screen needed).

- ``plot_cost_history``: each cost term against the iterations; the
  joint-limit integral has its own panel, as in the paper's Fig. 7.
- ``plot_posture``: the final posture in 3-D: robot capsules, table, object.
- ``plot_exact_vs_map``, ``plot_pregrasp_travel``, ``plot_posture_snapshots``: the
  paper's Figs. 7 and 8 (``reachgrasp reproduce``; Fig. 9 is ``plot_posture`` of
  three problems).
- ``plot_stances``: a free stance and its grasp from above, for several placements.
- ``plot_tracking``: a tracked reach's replan latencies and the grasp chosen at each tick.
"""
from __future__ import annotations

import io
import os
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..files import atomic_write
from ..model.ssv import Capsule, Rss, Sphere
from ..scene.arrangements import map_arrangement
from ..scene.objects import Bottle


def _save(fig, path: str | os.PathLike) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    atomic_write(path, buf.getvalue())


def plot_cost_history(runs: Sequence[tuple[str, list[dict[str, float]]]], path: str | os.PathLike,
                      *, title: str = "") -> None:
    """``runs``: (label, solution.history) pairs, drawn in the same axes: ∫H dt on the
    left; on the right every other term (a colour each, a line style per run) on a
    log scale, where a term that is zero is not drawn but named in the legend."""
    fig, (ax_h, ax_t) = plt.subplots(1, 2, figsize=(13, 4.2))
    styles = ["-", "--", ":", "-."]
    names = list(dict.fromkeys(k for _, history in runs for h in history[:1] for k in h
                               if k != "joint_limits"))
    colours = {name: plt.cm.tab10(i % 10) for i, name in enumerate(names)}
    zero: list[str] = []
    for r, (label, history) in enumerate(runs):
        it = np.arange(1, len(history) + 1)
        style = styles[r % len(styles)]
        ax_h.plot(it, [h.get("joint_limits", np.nan) for h in history], lw=2, ls=style, label=label)
        for name in names:
            values = np.array([h.get(name, np.nan) for h in history], dtype=float)
            shown = np.where(values > 0, values, np.nan)  # log axis: zeros are not drawn
            if np.isnan(shown).all():
                zero.append(f"{label}: {name}" if len(runs) > 1 else name)
                continue
            ax_t.semilogy(it, shown, ls=style, color=colours[name], lw=1.6,
                          label=f"{label}: {name}" if len(runs) > 1 else name)
    ax_h.set(xlabel="iteration", ylabel="joint-limit integral ∫H dt", title="joint limits")
    ax_t.set(xlabel="iteration", ylabel="term value (unweighted)", title="other terms and total")
    ax_h.legend(fontsize=8)
    if zero:  # an empty entry that names the terms that stayed zero
        ax_t.plot([], [], " ", label="zero throughout: " + ", ".join(zero))
    ax_t.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0)
    for ax in (ax_h, ax_t):
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    _save(fig, path)


def capsule_surface(a: np.ndarray, b: np.ndarray, r: float, n: int = 12):
    axis = b - a
    length = np.linalg.norm(axis)
    w = axis / length if length > 1e-9 else np.array([0.0, 0.0, 1.0])
    u = np.cross(w, [1.0, 0.0, 0.0] if abs(w[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    theta = np.linspace(0, 2 * np.pi, n)
    phi = np.linspace(-np.pi / 2, np.pi / 2, n)
    pts = []
    for ph in phi:  # hemispheres joined by the cylinder: one parametric surface
        offset = a if ph < 0 else b
        ring = (offset[:, None] + r * np.cos(ph) * (np.outer(u, np.cos(theta)) + np.outer(v, np.sin(theta)))
                + r * np.sin(ph) * w[:, None])
        pts.append(ring)
    P = np.array(pts)  # n × 3 × n
    return P[:, 0, :], P[:, 1, :], P[:, 2, :]


def draw_ssv(ax, ssv, color: str, alpha: float = 0.35) -> None:
    if isinstance(ssv, Capsule):
        ax.plot_surface(*capsule_surface(np.asarray(ssv.a), np.asarray(ssv.b), ssv.radius),
                        color=color, alpha=alpha, linewidth=0)
    elif isinstance(ssv, Sphere):
        c = np.asarray(ssv.center)
        ax.plot_surface(*capsule_surface(c, c, ssv.radius), color=color, alpha=alpha, linewidth=0)
    elif isinstance(ssv, Rss):
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        corners = np.array(ssv.corners())
        n = np.cross(ssv.u, ssv.v)
        faces = [corners + side * ssv.radius * n for side in (-1, 1)]  # both faces of the slab
        ax.add_collection3d(Poly3DCollection(faces, color=color, alpha=alpha))


def draw_posture(ax, graph, solution, label: str, *, view: tuple[float, float] = (18, -130)) -> None:
    """One solution's final posture (capsules), the scene and the hand path in a 3-D axis;
    with a task map its grasps (grey) and the chosen one (red), else the goal (red)."""
    E = np.array(graph.collision.world_capsules(solution.Q[:, -1]))
    for j, cap in enumerate(graph.collision.capsules.values()):
        draw_ssv(ax, Capsule(E[:, 2 * j], E[:, 2 * j + 1], cap.radius), "tab:blue")
    for name, ssv in graph.problem.scene.ssvs().items():
        draw_ssv(ax, ssv, "tab:orange" if name == graph.problem.grasped_object else "tab:brown")
    # Drawn last and above the surfaces (computed_zorder off), thick, with its ends marked.
    ax.computed_zorder = False
    hand = np.asarray(solution.hand[:3])
    ax.plot(*hand, color="magenta", lw=3, zorder=10, label="hand path")
    ax.scatter(*hand[:, 0], color="magenta", s=30, marker="o", zorder=11, depthshade=False)
    ax.scatter(*hand[:, -1], color="magenta", edgecolor="k", s=60, marker="s", zorder=11,
               depthshade=False)
    if graph.placed_map is not None and solution.grasp:
        pm = graph.placed_map
        ax.scatter(*pm.positions.T, color="0.5", s=3, alpha=0.5, label="map grasps")
        ax.scatter(*pm.positions[solution.grasp["map_index"]], color="red", s=40,
                   label=f"chosen grasp #{solution.grasp['map_index']}")
    else:
        ax.scatter(*graph.goal_task_point()[:3], color="red", s=30, label="goal")
    ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title=label)
    ax.set_box_aspect((1, 1, 1))
    centre = np.array([0.2, -0.1, 0.5])
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - 0.55, c + 0.55)
    ax.view_init(*view)
    ax.legend(loc="upper left", fontsize=7)


def plot_posture(graph, solutions: Sequence[tuple[str, object]], path: str | os.PathLike,
                 *, title: str = "") -> None:
    """Final posture of each solution (capsules), with the scene and the hand path."""
    plot_postures([(label, graph, solution) for label, solution in solutions], path, title=title)


def plot_postures(runs: Sequence[tuple[str, object, object]], path: str | os.PathLike,
                  *, title: str = "", view: tuple[float, float] = (18, -130)) -> None:
    """Final posture of each (label, graph, solution), side by side (paper Fig. 9)."""
    fig = plt.figure(figsize=(5.5 * len(runs), 5.5))
    for k, (label, graph, solution) in enumerate(runs):
        draw_posture(fig.add_subplot(1, len(runs), k + 1, projection="3d"), graph, solution, label,
                     view=view)
    if title:
        fig.suptitle(title)
    _save(fig, path)


def plot_exact_vs_map(runs: Sequence[tuple[str, object, object]],
                      postures: Sequence[tuple[str, object, object]],
                      path: str | os.PathLike, *, title: str = "",
                      standing: float | None = None) -> None:
    """Paper Fig. 7: the joint-limit integral against iteration for every (label,
    graph, solution) in ``runs``, in one axis (``standing``: standing still's, as a
    dotted line), and the final posture of each of ``postures`` beside it."""
    fig = plt.figure(figsize=(6 + 5 * len(postures), 5))
    ax = fig.add_subplot(1, 1 + len(postures), 1)
    for label, _, solution in runs:
        jl = [h["joint_limits"] for h in solution.history]
        ax.plot(np.arange(1, len(jl) + 1), jl, lw=2, ls="--" if "ipopt" in label else "-",
                label=f"{label}: {jl[-1]:.4f} → best {solution.terms['joint_limits']:.4f}")
    if standing is not None:
        ax.axhline(standing, color="grey", ls=":", lw=1.5, label=f"standing still: {standing:.4f}")
    ax.set(xlabel="iteration", ylabel="joint-limit integral ∫H dt", title="joint-limit cost")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    for k, (label, graph, solution) in enumerate(postures):
        draw_posture(fig.add_subplot(1, 1 + len(postures), k + 2, projection="3d"), graph, solution,
                     label, view=(25, -150))
    if title:
        fig.suptitle(title)
    _save(fig, path)


def plot_pregrasp_travel(runs: Sequence[tuple[str, object, object]], path: str | os.PathLike,
                         *, title: str = "") -> None:
    """Paper Fig. 8: per (label, graph, solution) of a map problem, the final hand
    position at every iteration in the object frame (side view of the handle's
    plane), over the map's grasps coloured by the cost of a straight reach to them."""
    fig, axes = plt.subplots(1, len(runs), figsize=(5.2 * len(runs), 4.8), squeeze=False,
                             layout="constrained", sharex=True, sharey=True)  # comparable panels
    colour = None
    for ax, (label, graph, solution) in zip(axes[0], runs):
        pm, grasp = graph.placed_map, solution.grasp
        obj = graph.problem.scene[graph.map_term.scene_object]
        P = pm.task_map.positions
        for other in graph.problem.scene.objects.values():
            if isinstance(other, Bottle):  # an obstacle beside the map: its outline in this view
                x, _, z = obj.R.T @ (other.p - obj.p)
                ax.add_patch(plt.Rectangle((x - other.radius, z), 2 * other.radius, other.height,
                                           color="0.55", alpha=0.35, label=other.name))
        ax.scatter(P[:, 0], P[:, 2], s=5, color="0.8", label="map grasps")
        if len(graph.seed_costs) > 1:  # excess over the cheapest straight reach, in percent
            idx = np.array(list(graph.seed_costs))
            cost = np.array(list(graph.seed_costs.values()))
            excess = 100 * (cost / cost.min() - 1)
            order = np.argsort(-excess)  # the cheapest drawn on top
            colour = ax.scatter(P[idx[order], 0], P[idx[order], 2], c=excess[order], s=12,
                                cmap="viridis_r", vmin=0, vmax=10)
        H = np.array(solution.hand_history)[:, :3]
        H = (H - obj.p) @ obj.R  # world -> object frame
        ax.plot(H[:, 0], H[:, 2], ".-", color="crimson", lw=1.2, ms=4, zorder=3,
                label=f"final hand, {len(H)} iterations")
        ax.scatter(*H[0, [0, 2]], marker="o", s=50, facecolor="none", edgecolor="crimson", zorder=4,
                   label="iteration 1")
        g = grasp["map_grasp_position_in_object"]
        between = "map_parameters" in grasp  # the hand ended on the continuum, between grasps
        ax.scatter([g[0]], [g[2]], marker="*", s=220, color="red", edgecolor="k", zorder=5,
                   label=f"{'nearest learned' if between else 'chosen'} grasp #{grasp['map_index']}")
        ax.set(xlabel="x along the handle (basket frame) [m]", ylabel="z [m]", title=label,
               aspect="equal")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=2)
    if colour is not None:
        fig.colorbar(colour, ax=axes[0].tolist(), shrink=0.8,
                     label="straight reach to the grasp: cost above the cheapest [%]")
    if title:
        fig.suptitle(title)
    _save(fig, path)


def plot_posture_snapshots(runs: Sequence[tuple[str, object, object]], path: str | os.PathLike,
                           *, snapshots: int = 5, half_width_m: float = 0.3,
                           view: tuple[float, float] = (20, 15), title: str = "") -> None:
    """Paper Fig. 8: per (label, graph, solution) of a map problem, one row of the
    posture at the end of the motion at ``snapshots`` iterations spread over the
    descent (the first and the last among them), close up on the grasped object
    (``half_width_m`` around it: the table and the robot's far links are left out),
    with the final hand's track over the iterations so far."""
    fig = plt.figure(figsize=(3.4 * snapshots, 3.6 * len(runs)))
    for row, (label, graph, solution) in enumerate(runs):
        obj = graph.problem.scene[graph.map_term.scene_object]
        centre = np.asarray(obj.p, float) + [0.0, 0.0, 0.15]
        inside = lambda p: np.abs(np.asarray(p) - centre).max() <= half_width_m  # noqa: E731
        H = np.array(solution.hand_history)[:, :3]
        picks = np.unique(np.linspace(0, len(solution.x_history) - 1, snapshots).round().astype(int))
        for col, k in enumerate(picks):
            ax = fig.add_subplot(len(runs), snapshots, row * snapshots + col + 1, projection="3d",
                                 computed_zorder=False)
            q_T = np.array(graph.motion(solution.x_history[k])[0])[:, -1]
            E = np.array(graph.collision.world_capsules(q_T))
            for j, cap in enumerate(graph.collision.capsules.values()):
                a, b = E[:, 2 * j], E[:, 2 * j + 1]
                if inside(0.5 * (a + b)):
                    draw_ssv(ax, Capsule(a, b, cap.radius), "tab:blue", alpha=0.45)
            for name, other in graph.problem.scene.objects.items():
                for ssv in other.ssvs().values():
                    # Not the table: matplotlib draws 3-D surfaces past the axes' limits.
                    if not (isinstance(ssv, Rss) and max(ssv.half_u, ssv.half_v) > half_width_m):
                        draw_ssv(ax, ssv, "tab:orange" if name == obj.name else "0.45", alpha=0.3)
            ax.plot(*H[:k + 1].T, color="crimson", lw=1.5, zorder=10)
            ax.scatter(*H[k], color="crimson", edgecolor="k", s=40, zorder=11, depthshade=False)
            cost = solution.history[k]["total"]
            ax.set_title(f"{label}\niteration {k + 1}: cost {cost:.3g}" if col == 0
                         else f"iteration {k + 1}: cost {cost:.3g}", fontsize=9)
            for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
                setter(c - half_width_m, c + half_width_m)
            ax.set_box_aspect((1, 1, 1))
            ax.set_xticklabels([]), ax.set_yticklabels([]), ax.set_zticklabels([])
            ax.view_init(*view)
    if title:
        fig.suptitle(title)
    _save(fig, path)


def plot_task_map(task_map, path: str | os.PathLike) -> None:
    """An RRT map: its tree of pregrasp positions around the object (paper Fig. 3).
    A grid map: its quality over the first two parameters at a few standoffs (Fig. 2)."""
    meta = task_map.meta
    arr = map_arrangement(meta)
    P = task_map.positions
    if meta["method"] == "rrt":
        fig = plt.figure(figsize=(11, 5))
        for k, (elev, azim) in enumerate(((20, -60), (0, 0))):
            ax = fig.add_subplot(1, 2, k + 1, projection="3d")
            for ssv in arr.obj.ssvs().values():
                draw_ssv(ax, ssv, "tab:orange", alpha=0.25)
            for i, j in enumerate(task_map.parent):
                if j >= 0:
                    ax.plot(*np.stack([P[j], P[i]], axis=1), color="0.4", lw=0.6)
            sc = ax.scatter(*P.T, c=task_map.quality, cmap="viridis", s=8, vmin=0, vmax=1)
            ax.computed_zorder = False
            ax.scatter(*P[task_map.parent < 0].T, marker="*", s=260, color="red", edgecolor="k",
                       depthshade=False, zorder=10,
                       label="root (the known valid grasp)" if np.sum(task_map.parent < 0) == 1
                       else "roots (surface seeds that held)")
            ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
            centre = 0.5 * (P.min(axis=0) + P.max(axis=0))
            half = 0.5 * np.ptp(P, axis=0).max() + 0.03
            for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
                setter(c - half, c + half)
            ax.set_box_aspect((1, 1, 1))
            ax.view_init(elev=elev, azim=azim)
            if azim == 0:  # looking along x: its ticks would pile up on one spot
                ax.set_xticks([])
                ax.set_xlabel("")
                ax.set_title("side view, along x", fontsize=10)
            else:
                ax.set_title("3-D view", fontsize=10)
        fig.colorbar(sc, ax=fig.axes, shrink=0.6, label="grasp quality")
        fig.suptitle(f"RRT task map of the {meta['object']}: {len(task_map)} valid pregrasp "
                     f"positions (grasp centre, object frame) from {meta['evaluations']} evaluations")
        fig.axes[0].legend(loc="upper left")
    else:
        params = task_map.params
        lower, upper = np.array(meta["lower"]), np.array(meta["upper"])
        counts = meta["counts"]
        d_levels = np.linspace(lower[2], upper[2], counts[2])
        show = d_levels[:: max(1, len(d_levels) // 3)][:3]
        fig, axes = plt.subplots(1, len(show), figsize=(4.5 * len(show), 4), squeeze=False)
        u_axis = np.linspace(lower[0], upper[0], counts[0])
        psi_axis = lower[1] + (upper[1] - lower[1]) * np.arange(counts[1]) / counts[1]
        for ax, d in zip(axes[0], show):
            Z = np.zeros((counts[1], counts[0]))
            sel = np.isclose(params[:, 2], d)
            for th, q in zip(params[sel], task_map.quality[sel]):
                i = int(np.argmin(np.abs(psi_axis - th[1])))
                j = int(np.argmin(np.abs(u_axis - th[0])))
                Z[i, j] = max(Z[i, j], q)  # best over the grasp-axis turn β
            im = ax.imshow(Z, origin="lower", aspect="auto", vmin=0, vmax=1, cmap="viridis",
                           extent=[u_axis[0], u_axis[-1], psi_axis[0], psi_axis[-1]])
            ax.set(xlabel="u: along the object [m or rad]", ylabel="ψ: around it [rad]",
                   title=f"standoff d = {100 * d:.1f} cm")
        fig.colorbar(im, ax=axes.ravel().tolist(), label="best quality over β")
        fig.suptitle(f"Grid search over the {meta['object']}'s grasps: "
                     f"{len(task_map)} valid of {meta['evaluations']} evaluated")
    _save(fig, path)


def _draw_from_above(ax, ssv, color: str, alpha: float, lw_per_m: float) -> None:
    """An SSV seen from above: a capsule or sphere as a thick round-ended line, an RSS as
    its rectangle grown by its radius."""
    if isinstance(ssv, (Capsule, Sphere)):
        a, b = ((ssv.a, ssv.b) if isinstance(ssv, Capsule) else (ssv.center, ssv.center))
        ax.plot([a[0], b[0]], [a[1], b[1]], color=color, alpha=alpha, solid_capstyle="round",
                lw=max(1.0, 2 * ssv.radius * lw_per_m))
    elif isinstance(ssv, Rss):
        corners = np.array(ssv.corners())[:, :2]
        ax.fill(corners[:, 0], corners[:, 1], color=color, alpha=alpha, lw=0)


def plot_stances(runs: Sequence[tuple[str, object, object]], path: str | os.PathLike,
                 *, title: str = "") -> None:
    """Each (label, graph, solution) of a free stance from above: the scene, the robot
    at its problem's stance (grey) and at the chosen one at the end of the reach
    (blue), both feet, the map's grasps (grey dots) and the chosen one (red)."""
    fig, axes = plt.subplots(1, len(runs), figsize=(4.6 * len(runs), 4.8), squeeze=False)
    lw_per_m = 140.0  # points of line width per metre at this figure's scale, roughly
    for ax, (label, graph, solution) in zip(axes[0], runs):
        for name, ssv in graph.problem.scene.ssvs().items():
            target = name in graph.problem.scene[graph.problem.grasped_object].ssvs()
            _draw_from_above(ax, ssv, "tab:orange" if target else "tab:brown", 0.5, lw_per_m)
        for q, color, alpha in ((graph.problem.q0, "0.55", 0.25), (solution.Q[:, -1], "tab:blue", 0.35)):
            E = np.array(graph.collision.world_capsules(q))
            for j, cap in enumerate(graph.collision.capsules.values()):
                _draw_from_above(ax, Capsule(E[:, 2 * j], E[:, 2 * j + 1], cap.radius), color,
                                 alpha, lw_per_m)
            held = np.array(graph.controller.held_targets(q)).ravel()
            ax.scatter(held[[0, 12]], held[[1, 13]], color=color, marker="s", s=40, zorder=5)
            yaw = q[5]
            ax.annotate("", xy=(q[0] + 0.15 * np.cos(yaw), q[1] + 0.15 * np.sin(yaw)), xytext=(q[0], q[1]),
                        arrowprops={"arrowstyle": "->", "color": color, "lw": 2})
        hand = np.asarray(solution.hand[:2])
        ax.plot(*hand, color="magenta", lw=2, label="hand path")
        if graph.placed_map is not None and solution.grasp:
            pm = graph.placed_map
            ax.scatter(*pm.positions[:, :2].T, color="0.4", s=2, alpha=0.5, label="map grasps")
            ax.scatter(*pm.positions[solution.grasp["map_index"], :2], color="red", s=40, zorder=6,
                       label=f"chosen grasp #{solution.grasp['map_index']}")
        stance = solution.stance
        moved = ("" if stance is None else f"\nstance moved {100 * stance['moved_m']:.0f} cm, "
                 f"turned {np.degrees(stance['turned_rad']):+.0f}°")
        verdict = "converged" if solution.converged else "NOT converged"
        ax.set(xlabel="x [m]", ylabel="y [m]", title=f"{label}{moved}\n{verdict}, cost {solution.cost:.3f}")
        ax.set_aspect("equal")
        ax.set_xlim(-0.35, 1.15)
        ax.set_ylim(-0.8, 0.6)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=7)
    if title:
        fig.suptitle(title)
    _save(fig, path)


def plot_tracking(stats: dict, path: str | os.PathLike, *, title: str = "",
                  map_positions: np.ndarray | None = None) -> None:
    """A tracked reach (``Solution.solver_stats`` of :meth:`Tracker.finish`): the latency of
    every replan against the tick period, with its median, 95th percentile and maximum;
    and the grasp chosen at each tick, as its position in the object's frame."""
    ticks = stats["ticks"]
    t = np.array([k["t_s"] for k in ticks])
    latency = 1000 * np.array([k["latency_s"] for k in ticks])
    grasps = [k["grasp"] for k in ticks]
    panels = 2 if map_positions is not None and None not in grasps else 1
    fig, axes = plt.subplots(panels, 1, figsize=(8, 3.4 * panels), sharex=True, squeeze=False)
    ax = axes[0, 0]
    replans = latency[1:]
    ax.plot(t[1:], replans, "o-", ms=3, label="replan")
    ax.plot(t[:1], latency[:1], "s", color="tab:red", label=f"first plan ({latency[0]:.0f} ms)")
    for value, style, name in ((np.median(replans), "-", "median"), (np.percentile(replans, 95), "--", "95th pct"),
                               (replans.max(), ":", "max")):
        ax.axhline(value, color="0.3", ls=style, lw=1, label=f"{name} {value:.1f} ms")
    ax.axhline(1000 / stats["rate_hz"], color="tab:green", lw=1.5, label=f"tick period ({stats['rate_hz']:g} Hz)")
    ax.set(ylabel="latency [ms]", ylim=(0, max(1.3 * replans.max(), 1.1 * 1000 / stats["rate_hz"])))
    ax.legend(fontsize=7, ncol=3, loc="upper right")
    ax.grid(alpha=0.3)
    if panels == 2:
        ax = axes[1, 0]
        P = np.asarray(map_positions)[grasps]
        for i, axis in enumerate("xyz"):
            ax.step(t, 100 * P[:, i], where="post", label=f"grasp {axis} in the object's frame")
        for k in ticks:
            if k["switched"] or (k is not ticks[0] and k["grasp"] != ticks[ticks.index(k) - 1]["grasp"]):
                ax.axvline(k["t_s"], color="tab:red", lw=0.8, alpha=0.6)
        ax.set(ylabel="[cm]", title="the chosen grasp (red: it changed)")
        ax.legend(fontsize=7, loc="best")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    _save(fig, path)
