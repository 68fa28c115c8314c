"""Tuple planning: the plan mode and a connected random walk over the offline covisibility.

Paper, Section 3.2 and Algorithm 1, lines 1-2: a tuple of K poses with distinct optical centres is
drawn by a random walk on the offline covisibility matrix that adds a pose only if its
covisibility with the current pose is at least 0.40; in the aimed mode the threshold relaxes to
0.20 when no chain of length K exists; a plan that fails is retried in the other mode.

The walk: start at a random pose; from the current pose, step to a random pose not yet in the
tuple (distinct centre) whose covisibility with it is >= tau. When the current pose has no such
neighbour the walk continues from a random earlier pose of the tuple that still has one, so every
added pose is connected to the tuple at >= tau (a connected walk). Several random starts are
tried before the walk reports that no chain of length K exists.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

TAU = 0.40
TAU_AIMED_RELAXED = 0.20
TAU_FALLBACK = 0.25
P_AIMED = 0.55
P_CONVERGE = 0.90
MIN_CENTRE_DISTANCE = 1e-3  #: metres; poses closer than this share an optical centre


@dataclass
class Plan:
    """A planned tuple: pose indices, the mode and, in the aimed mode, the gaze target."""

    poses: list[int]
    mode: str  #: "aimed" or "native"
    tau: float  #: the covisibility threshold the walk used
    converge: bool = False  #: aimed: converge on ``target`` (True) or look along ``direction``
    target: np.ndarray | None = None  #: aimed: the common surface point, world metres
    direction: np.ndarray | None = None  #: aimed, parallel: the shared gaze direction (world)
    tries: list[str] = field(default_factory=list)  #: what was tried, for the sampling log


def connected_walk(cov: np.ndarray, centres: np.ndarray, K: int, tau: float,
                   rng: np.random.Generator, starts: int = 8, groups: np.ndarray | None = None,
                   mix: np.ndarray | None = None) -> list[int] | None:
    """K pose indices forming a connected walk at threshold ``tau``, or None when none was found.

    ``cov`` (P, P) offline covisibility, ``centres`` (P, 3) optical centres (metres). With ``groups``
    (P,) int labels in [0, G) and ``mix`` (G,) target shares, every member's group is drawn from
    ``mix`` first and the member among the reachable nodes of that group (:func:`balanced_walk`), so
    that well-connected groups are not over-represented (the plain walk follows where that finds no
    chain); without them the walk is the plain one.
    """
    cov = np.asarray(cov)
    P = cov.shape[0]
    if cov.shape != (P, P) or centres.shape != (P, 3):
        raise ValueError(f"cov must be (P, P) and centres (P, 3), got {cov.shape} and {centres.shape}")
    if K < 1:
        raise ValueError(f"K must be >= 1, got {K}")
    if K > P:
        return None
    dist = np.linalg.norm(centres[:, None] - centres[None], axis=-1)
    if groups is not None:
        walk = balanced_walk(cov, dist, K, tau, rng, starts, np.asarray(groups), np.asarray(mix, dtype=np.float64))
        if walk is not None:
            return walk
    order = rng.permutation(P)[: min(starts, P)]
    for s in order:
        walk = [int(s)]
        cur = int(s)
        while len(walk) < K:
            far = np.all(dist[:, walk] > MIN_CENTRE_DISTANCE, axis=1)
            cand = np.nonzero((cov[cur] >= tau) & far)[0]
            if cand.size == 0:
                alive = [a for a in walk if np.any((cov[a] >= tau) & far)]
                if not alive:
                    break
                cur = int(alive[rng.integers(len(alive))])
                continue
            nxt = int(cand[rng.integers(cand.size)])
            walk.append(nxt)
            cur = nxt
        if len(walk) == K:
            return walk
    return None


def balanced_walk(cov: np.ndarray, dist: np.ndarray, K: int, tau: float, rng: np.random.Generator, starts: int,
                  groups: np.ndarray, mix: np.ndarray) -> list[int] | None:
    """:func:`connected_walk` with each member's group drawn from ``mix`` (shares over the groups
    0..G-1 of ``groups``; ``dist`` (P, P) centre distances, metres): None when ``starts`` random
    starts end before K members. A group with no node joined to the walk is left out of that draw
    (the others keep their proportions)."""
    P = cov.shape[0]
    if groups.shape != (P,) or mix.ndim != 1 or groups.min() < 0 or groups.max() >= len(mix):
        raise ValueError(f"groups must be (P,) labels of the {len(mix)} shares of mix, got {groups.shape}")
    if not np.all(mix >= 0) or mix.sum() <= 0:
        raise ValueError(f"mix: expected non-negative shares with a positive sum, got {mix.tolist()}")
    onehot = groups[:, None] == np.arange(len(mix))[None]

    def draw(allowed: np.ndarray) -> int | None:
        w = mix * allowed
        return None if w.sum() <= 0 else int(rng.choice(len(mix), p=w / w.sum()))

    for _ in range(min(starts, P)):
        g = draw(onehot.any(axis=0))
        if g is None:
            return None
        members = np.nonzero(groups == g)[0]
        walk = [int(members[rng.integers(members.size)])]
        while len(walk) < K:
            far = np.all(dist[:, walk] > MIN_CENTRE_DISTANCE, axis=1)
            reach = np.any(cov[walk] >= tau, axis=0) & far  # nodes joined to some member
            g = draw((onehot & reach[:, None]).any(axis=0))
            if g is None:
                break
            # from a random member that reaches group g, to a random node of g it reaches
            froms = [a for a in walk if np.any((cov[a] >= tau) & far & (groups == g))]
            cur = froms[int(rng.integers(len(froms)))]
            cand = np.nonzero((cov[cur] >= tau) & far & (groups == g))[0]
            walk.append(int(cand[rng.integers(cand.size)]))
        if len(walk) == K:
            return walk
    return None


def plan_walk(cov: np.ndarray, centres: np.ndarray, K: int, mode: str, rng: np.random.Generator) -> tuple[list[int], float] | None:
    """The walk of one mode: tau 0.40, relaxed to 0.20 in the aimed mode; None when both fail."""
    walk = connected_walk(cov, centres, K, TAU, rng)
    if walk is not None:
        return walk, TAU
    if mode == "aimed":
        walk = connected_walk(cov, centres, K, TAU_AIMED_RELAXED, rng)
        if walk is not None:
            return walk, TAU_AIMED_RELAXED
    return None


def plan_tuple(cov: np.ndarray, centres: np.ndarray, K: int, rng: np.random.Generator,
               p_aimed: float = P_AIMED) -> Plan | None:
    """Draw the mode (aimed with probability ``p_aimed``) and a walk; retry in the other mode.

    Returns the plan without the aimed target (see :func:`aim`), or None when no mode has a walk.
    """
    first = "aimed" if rng.random() < p_aimed else "native"
    tries = []
    for mode in (first, "native" if first == "aimed" else "aimed"):
        tries.append(mode)
        got = plan_walk(cov, centres, K, mode, rng)
        if got is not None:
            return Plan(poses=got[0], mode=mode, tau=got[1], tries=tries)
    return None


def pick_surface_point(depth: np.ndarray, mask: np.ndarray, camera, c2w: np.ndarray,
                       rng: np.random.Generator) -> np.ndarray | None:
    """A random valid pixel of a panorama (depth and mask at any level, ``camera`` of that size)
    as a world point (metres), or None when no pixel is valid."""
    idx = np.flatnonzero(mask.reshape(-1) & (depth.reshape(-1) > 0))
    if idx.size == 0:
        return None
    k = int(idx[rng.integers(idx.size)])
    v, u = divmod(k, depth.shape[1])
    ray, ok = camera.unproject(np.array([float(u), float(v)]))
    if not bool(ok):
        return None
    p_cam = np.asarray(ray, dtype=np.float64) * float(depth.reshape(-1)[k])
    return c2w[:3, :3] @ p_cam + c2w[:3, 3]


def aim(plan: Plan, target: np.ndarray, centres: np.ndarray, rng: np.random.Generator,
        p_converge: float = P_CONVERGE) -> None:
    """Set the aimed plan's gaze: converge on ``target`` (prob. ``p_converge``) or look along the
    first pose's direction toward it (parallel gaze)."""
    plan.target = np.asarray(target, dtype=np.float64)
    plan.converge = bool(rng.random() < p_converge)
    d = plan.target - centres[plan.poses[0]]
    n = np.linalg.norm(d)
    plan.direction = d / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])


def gaze_direction(plan: Plan, centre: np.ndarray) -> np.ndarray:
    """World gaze direction of a pose at ``centre`` in an aimed plan."""
    if plan.converge and plan.target is not None:
        d = plan.target - centre
        n = np.linalg.norm(d)
        if n > 1e-6:
            return d / n
    return plan.direction
