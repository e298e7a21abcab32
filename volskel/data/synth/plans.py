"""Body plans: each builds a creature (joints + skin primitives + rigid parts) from a random
generator. Frame: +y up, +z front, the character's left at +x, feet on y = 0; sizes are
arbitrary (normalization removes them). Every plan draws its proportions, limb counts and
thickness at random and records them in ``creature.params``."""

from __future__ import annotations

import numpy as np
import trimesh

from ...arrays import unit_vectors
from .creature import Creature, frame_along

SIDES = ((1.0, "l"), (-1.0, "r"))


def U(c: Creature, lo: float, hi: float, key: str | None = None) -> float:
    v = float(c.rng.uniform(lo, hi))
    if key:
        c.params[key] = round(v, 4)
    return v


def I(c: Creature, lo: int, hi: int, key: str | None = None) -> int:
    v = int(c.rng.integers(lo, hi + 1))
    if key:
        c.params[key] = v
    return v


def curve(p0, p1, n: int, bend=(0.0, 0.0, 0.0), include_start: bool = False) -> np.ndarray:
    """(n,3) points from p0 (excluded unless include_start) to p1 along a quadratic arc bulging by ``bend``."""
    p0, p1, bend = (np.asarray(x, float) for x in (p0, p1, bend))
    t = np.linspace(0, 1, n + 1)[0 if include_start else 1:]
    if include_start:
        t = np.linspace(0, 1, n)
    return p0 + np.outer(t, p1 - p0) + np.outer(4 * t * (1 - t), bend)


def rot(axis, deg: float) -> np.ndarray:
    return trimesh.transformations.rotation_matrix(np.radians(deg), axis)[:3, :3]


# ----------------------------------------------------------------------------- parts
def head(c: Creature, parent: int, base, direction, length: float, radius: float, name="head",
         eyes=True, snout: float = 0.0, horns: str | None = None, ears: bool = False) -> int:
    """A head joint at ``base`` and its end joint ``length`` along ``direction``; an ellipsoid skull,
    optional snout, eyes, ears and horns/antlers (horns are rigid skin: no joints)."""
    d = unit_vectors(direction)
    h = c.joint(name, base, parent)
    tip = np.asarray(base, float) + d * length
    c.joint(f"{name}_end", np.asarray(base, float) + d * length * 0.85, h)  # inside the skull
    center = np.asarray(base, float) + d * length * 0.45
    ax = frame_along(d)
    c.ellipsoid(center, [length * 0.55, radius, radius * U(c, 0.8, 1.1)], h, ax)
    if snout > 0:
        c.cone_at(center, tip, radius * 0.8, radius * snout, h)
    up = np.array([0.0, 1.0, 0.0])
    if eyes:
        fwd = d if abs(d[1]) < 0.8 else np.array([0, 0, 1.0])
        side = unit_vectors(np.cross(up, fwd))
        eye_c = center + fwd * radius * 0.55 + up * radius * 0.35
        er = radius * U(c, 0.12, 0.22)
        for s in (-1, 1):
            c.part(trimesh.creation.icosphere(2, radius=er), h, eye_c + s * side * radius * 0.55)
    if ears:
        for s, _ in SIDES:
            e0 = center + np.array([s * radius * 0.6, radius * 0.7, -length * 0.1])
            c.ellipsoid(e0 + [s * radius * 0.2, radius * 0.5, 0], [radius * 0.18, radius * 0.6, radius * 0.3], h,
                        frame_along([s * 0.3, 1, 0]))
    if horns == "horns":
        for s, _ in SIDES:
            h0 = center + np.array([s * radius * 0.6, radius * 0.6, -length * 0.05])
            h1 = h0 + np.array([s * radius * U(c, 0.6, 1.6), radius * U(c, 0.4, 1.5), -radius * U(c, 0, 0.8)])
            c.cone_at(h0, h1, radius * 0.22, radius * 0.05, h)
    elif horns == "antlers":
        for s, _ in SIDES:
            a0 = center + np.array([s * radius * 0.5, radius * 0.7, -length * 0.1])
            a1 = a0 + np.array([s * radius * 1.2, radius * 2.0, -radius * 0.6])
            c.cone_at(a0, a1, radius * 0.12, radius * 0.08, h)
            for k in range(I(c, 2, 4)):
                t = (k + 1) / 4.5
                b0 = a0 + t * (a1 - a0)
                c.cone_at(b0, b0 + np.array([s * radius * 0.4, radius * 0.9, radius * 0.3]), radius * 0.08, radius * 0.04, h)
    return h


def leg(c: Creature, parent: int, top, prefix: str, length: float, radius: float, knee_fwd: float,
        n: int = 3, foot: float = 0.0, hoof: bool = False) -> list[int]:
    """A leg from ``top`` down to the ground in ``n`` bones (zig-zag knee), plus a foot forward."""
    top = np.asarray(top, float)
    ground = np.array([top[0], 0.0, top[2]])
    pts = curve(top, ground + [0, radius * 0.6, 0], n, bend=(0, 0, knee_fwd * length))
    if n >= 3:  # hock/ankle zig-zag for digitigrade legs
        pts[-2, 2] -= knee_fwd * length * 0.8
    pts = np.vstack([top[None], pts])
    radii = np.linspace(radius, radius * 0.55, len(pts))
    names = [f"{prefix}_{k}" for k in ("hip", "knee", "ankle", "foot", "toe")[: len(pts)]]
    if len(pts) > len(names):
        names = [f"{prefix}_{i + 1:02d}" for i in range(len(pts))]
    joints = c.chain(prefix, parent, pts, radii, link=True, names=names)
    if foot > 0:
        toe = pts[-1] + np.array([0, -radius * 0.2, foot])
        j = c.joint(f"{prefix}_toe_end", toe, joints[-1])
        c.cone(joints[-1], j, radii[-1], radii[-1] * 0.6)
        joints.append(j)
    if hoof:
        c.ellipsoid(pts[-1], [radii[-1] * 1.1, radii[-1] * 0.8, radii[-1] * 1.2], joints[-2])
    return joints


def arm(c: Creature, parent: int, shoulder, prefix: str, direction, lengths, radius: float,
        fingers: int = 0, claw: float = 0.0) -> list[int]:
    """Upper arm, forearm, hand (+ fingers) from ``shoulder`` along ``direction`` with a slight elbow bend."""
    d = unit_vectors(direction)
    pts = [np.asarray(shoulder, float)]
    bend = np.array([0, 0, -0.12])
    for k, L in enumerate(lengths):
        step = unit_vectors(d + (bend if k == 1 else 0))
        pts.append(pts[-1] + step * L)
    names = [f"{prefix}_upperarm", f"{prefix}_forearm", f"{prefix}_hand", f"{prefix}_hand_end"][: len(pts)]
    radii = np.linspace(radius, radius * 0.6, len(pts))
    joints = c.chain(prefix, parent, pts, radii, link=True, names=names)
    hand = joints[-2]
    if fingers:
        hand_pos = c.pos(hand)
        span = np.linspace(-1, 1, fingers) if fingers > 1 else np.zeros(1)
        side_ax = unit_vectors(np.cross(d, [0, 1, 0])) if abs(d[1]) < 0.9 else np.array([0, 0, 1.0])
        flen = lengths[-1] * U(c, 0.7, 1.0)
        for f, s in enumerate(span):
            base = hand_pos + d * lengths[-1] * 0.55 + side_ax * s * radius * 0.8
            fdir = unit_vectors(d + side_ax * s * 0.25)
            fp = [base + fdir * flen * t for t in (0.0, 0.45, 0.8, 1.0)]
            c.chain(f"{prefix}_finger{f + 1}", hand, fp, radius * 0.22, link=True)
    if claw > 0:
        tip = c.pos(joints[-1])
        c.ellipsoid(tip, [radius * claw, radius * claw * 0.5, radius * claw], hand)
    return joints


def spine_along(c: Creature, parent: int | None, p0, p1, n: int, radii, prefix="spine", bend=(0, 0, 0),
                first_name: str | None = None) -> list[int]:
    pts = curve(p0, p1, n, bend=bend, include_start=True)
    names = [first_name] + [f"{prefix}_{i:02d}" for i in range(1, n)] if first_name else None
    return c.chain(prefix, parent, pts, radii, link=True, names=names)


def body_blobs(c: Creature, joints: list[int], widths, heights, owner_shift: int = 0) -> None:
    """An ellipsoid around each spine bone (between consecutive joints)."""
    for i in range(len(joints) - 1):
        a, b = c.pos(joints[i]), c.pos(joints[i + 1])
        L = np.linalg.norm(b - a)
        c.ellipsoid((a + b) / 2, [L * 0.75, heights[i], widths[i]], joints[i], frame_along(b - a, up=(0, 1, 0)))


def tail(c: Creature, parent: int, base, direction, length: float, n: int, radius: float, prefix="tail",
         droop: float = 0.2, fin: str | None = None) -> list[int]:
    d = unit_vectors(direction)
    end = np.asarray(base, float) + d * length
    pts = curve(base, end, n, bend=(0, -droop * length, 0))
    joints = c.chain(prefix, parent, pts, np.linspace(radius, radius * 0.25, n), link=True)
    owner = joints[-2] if len(joints) > 1 else parent  # the joint that swings the tip
    if fin == "vertical":
        c.ellipsoid(pts[-1], [radius * 0.25, length * 0.28, length * 0.16], owner)
    elif fin == "horizontal":
        c.ellipsoid(pts[-1], [length * 0.3, radius * 0.2, length * 0.14], owner)
    elif fin == "fan":
        c.ellipsoid(pts[-1] + d * length * 0.1, [length * 0.35, radius * 0.15, length * 0.3], owner)
    return joints


def wing(c: Creature, parent: int, root, prefix: str, side: float, span: float, chord: float,
         feathered: bool = True) -> list[int]:
    """A 3-bone wing spreading sideways with a flat membrane/feather blade per bone."""
    root = np.asarray(root, float)
    sweep = U(c, -0.25, 0.1)
    lift = U(c, -0.1, 0.35)
    d = unit_vectors([side, lift, sweep])
    lens = np.array([0.3, 0.35, 0.35]) * span
    pts = [root]
    for L in lens:
        pts.append(pts[-1] + d * L)
        d = unit_vectors(d + np.array([0, -0.1 * lift, sweep * 0.5]))
    names = [f"{prefix}_wing_{i + 1:02d}" for i in range(len(pts))]
    joints = c.chain(f"{prefix}_wing", parent, pts, np.linspace(chord * 0.12, chord * 0.05, len(pts)), names=names)
    for i in range(len(pts) - 1):
        a, b = np.asarray(pts[i]), np.asarray(pts[i + 1])
        L = np.linalg.norm(b - a)
        w = chord * (0.5 if i < 2 else 0.42) * (1.0 if feathered else 0.8)
        center = (a + b) / 2 + np.array([0, 0, -w * 0.6])
        c.ellipsoid(center, [L * 0.62, chord * 0.04, w], joints[i], frame_along(b - a, up=(0, 1, 0)))
    return joints


# ----------------------------------------------------------------------------- plans
def humanoid(c: Creature, fingers: int = 0, arm_pairs: int = 1, tail_joints: int = 0, wings: bool = False,
             heads: int = 1, ape: bool = False, hunch: float = 0.0) -> None:
    t = U(c, 0.7, 1.5, "thickness")
    leg_len = U(c, 0.36, 0.44, "leg") if ape else U(c, 0.42, 0.52, "leg")
    torso = U(c, 0.26, 0.34, "torso")
    hip_w, sh_w = U(c, 0.06, 0.1), U(c, 0.13, 0.2, "shoulders")
    lean = hunch * torso
    hips = c.joint("hips", (0, leg_len, 0))
    c.ellipsoid((0, leg_len, 0), [hip_w * 1.7 * t, 0.07 * t, 0.07 * t], hips)
    n_sp = I(c, 2, 4, "spine_joints")
    spine = spine_along(c, hips, (0, leg_len, 0), (0, leg_len + torso, lean), n_sp + 1, 0.07 * t)[1:]
    chest = spine[-1]
    body_blobs(c, [hips] + spine, np.linspace(0.075, 0.085, n_sp + 1) * t, np.linspace(0.11, 0.14, n_sp + 1) * t)
    c.ellipsoid(c.pos(chest) + [0, -0.04, 0], [sh_w * 0.95, 0.09 * t, 0.075 * t], spine[-2])
    top = c.pos(chest)
    for k in range(heads):
        x = 0.0 if heads == 1 else (k - (heads - 1) / 2) * 0.13
        nk = spine_along(c, chest, top + [x * 0.3, 0.03, 0], top + [x, 0.09, lean * 0.3 + 0.01], I(c, 1, 2) + 1,
                         0.035 * t, prefix="neck" if heads == 1 else f"neck{k + 1}")[1:]
        hr = U(c, 0.065, 0.09)
        head(c, nk[-1], c.pos(nk[-1]), [x * 0.5, 1, 0.05], hr * 2.1, hr, name="head" if heads == 1 else f"head{k + 1}")
    a_down = U(c, 0, 55, "arm_angle_deg")
    upper, fore, hand = U(c, 0.14, 0.19), U(c, 0.13, 0.17), U(c, 0.05, 0.08)
    if ape:
        upper, fore = upper * 1.35, fore * 1.35
    for pair in range(arm_pairs):
        y = -0.02 - pair * 0.09
        for s, p in SIDES:
            pre = p if arm_pairs == 1 else f"{p}{pair + 1}"
            sh = c.joint(f"{pre}_shoulder", top + [s * 0.05, y, 0], chest)
            c.cone(chest, sh, 0.05 * t, 0.045 * t, owner=chest)
            ang = np.radians(a_down + pair * 12)
            arm(c, sh, top + [s * sh_w, y - 0.01, 0], pre, [s * np.cos(ang), -np.sin(ang), 0.05],
                [upper, fore, hand], 0.04 * t, fingers=fingers)
    for s, p in SIDES:
        leg(c, hips, (s * hip_w, leg_len - 0.04, 0), f"{p}_leg", leg_len, 0.06 * t, knee_fwd=0.04, n=2,
            foot=U(c, 0.08, 0.12))
    if tail_joints:
        tail(c, hips, (0, leg_len - 0.02, -0.06), [0, -0.3, -1], U(c, 0.4, 0.9), tail_joints, 0.05 * t)
    if wings:
        for s, p in SIDES:
            wing(c, chest, top + [s * 0.08, -0.05, -0.07], p, s, U(c, 0.5, 0.9), U(c, 0.3, 0.45))


def quadruped(c: Creature, leg_scale=1.0, neck_scale=1.0, tail_scale=1.0, horns=None, trunk=False,
              heads: int = 1, wings: bool = False, short: bool = False, human_torso: bool = False) -> None:
    t = U(c, 0.75, 1.5, "thickness")
    L = U(c, 0.8, 1.2, "body_length")
    leg_len = U(c, 0.25, 0.4) * leg_scale if short else U(c, 0.45, 0.75, "leg") * leg_scale
    girth = U(c, 0.12, 0.2) * t
    y = leg_len + girth * 0.6
    n_sp = I(c, 2, 4, "spine_joints")
    pelvis = c.joint("pelvis", (0, y, -L / 2))
    spine = spine_along(c, pelvis, (0, y, -L / 2), (0, y + U(c, -0.05, 0.1), L / 2), n_sp + 1, girth * 0.5)[1:]
    chest = spine[-1]
    body_blobs(c, [pelvis] + spine, np.full(n_sp + 1, girth * U(c, 0.9, 1.3)), np.full(n_sp + 1, girth))
    cp = c.pos(chest)
    if human_torso:  # centaur
        up = spine_along(c, chest, cp, cp + [0, 0.45, 0.1], 3, girth * 0.45, prefix="torso")[1:]
        top = c.pos(up[-1])
        body_blobs(c, [chest] + up, [girth * 0.55] * 2, [girth * 0.6] * 2)
        nk = c.chain("neck", up[-1], [top + [0, 0.08, 0]], girth * 0.25)
        hr = U(c, 0.07, 0.09)
        head(c, nk[-1], c.pos(nk[-1]), [0, 1, 0.05], hr * 2.1, hr)
        for s, p in SIDES:
            sh = c.joint(f"{p}_shoulder", top + [s * 0.05, -0.03, 0], up[-1])
            c.cone(up[-1], sh, girth * 0.3, girth * 0.28)
            arm(c, sh, top + [s * 0.17, -0.04, 0], p, [s, -0.6, 0.1], [0.17, 0.15, 0.07], 0.04 * t)
    else:
        n_neck = I(c, 1, 3, "neck_joints") if neck_scale <= 1.2 else I(c, 4, 7, "neck_joints")
        neck_len = U(c, 0.25, 0.45, "neck") * neck_scale
        ang = np.radians(U(c, 15, 70, "neck_angle_deg"))
        for k in range(heads):
            x = 0.0 if heads == 1 else (k - (heads - 1) / 2) * girth * 1.4
            end = cp + np.array([x, np.sin(ang) * neck_len, np.cos(ang) * neck_len])
            nk = c.chain("neck" if heads == 1 else f"neck{k + 1}", chest, curve(cp + [x * 0.3, 0, 0], end, n_neck),
                         np.linspace(girth * 0.55, girth * 0.35, n_neck))
            hr = girth * U(c, 0.5, 0.8)
            hname = "head" if heads == 1 else f"head{k + 1}"
            h = head(c, nk[-1], end, [0, -U(c, 0.2, 0.8), 1], hr * U(c, 2.2, 3.2), hr, name=hname,
                     snout=U(c, 0.4, 0.8), horns=horns, ears=c.rng.random() < 0.6)
            if trunk:
                hp = c.pos(h) + unit_vectors([0, -0.5, 1]) * hr * 2.5
                n_tr = I(c, 5, 8, "trunk_joints")
                tl = U(c, 0.5, 0.9) * leg_len + hr
                c.chain("trunk", h, curve(hp, hp + [0, -tl, tl * 0.25], n_tr, bend=(0, 0, tl * 0.3), include_start=True),
                        np.linspace(hr * 0.45, hr * 0.15, n_tr))
                for s, _ in SIDES:  # tusks: rigid parts of the head
                    t0 = c.pos(h) + [s * hr * 0.5, -hr * 0.5, hr * 1.6]
                    cone = trimesh.creation.cone(radius=hr * 0.15, height=hr * 1.6, sections=10)
                    c.part(cone, h, t0, frame_along([0, -0.3, 1])[[1, 2, 0]])
    for s, p in SIDES:
        fx = s * girth * 0.6
        leg(c, chest, (fx, y - girth * 0.3, L / 2 - 0.03), f"{p}_front_leg", leg_len, girth * 0.38, knee_fwd=-0.05,
            n=3, hoof=not short)
        leg(c, pelvis, (fx, y - girth * 0.3, -L / 2 + 0.03), f"{p}_back_leg", leg_len, girth * 0.42, knee_fwd=0.08,
            n=3, hoof=not short)
    tl = U(c, 0.2, 0.8, "tail") * tail_scale
    if tl > 0.05:
        tail(c, pelvis, c.pos(pelvis) + [0, 0, -girth * 0.6], [0, U(c, -0.8, 0.3), -1], tl, I(c, 2, 8, "tail_joints"),
             girth * 0.25)
    if wings:
        for s, p in SIDES:
            wing(c, chest, cp + [s * girth * 0.5, girth * 0.6, -0.05], p, s, U(c, 0.9, 1.5), U(c, 0.45, 0.7), feathered=False)


def bird(c: Creature, flying: bool = True) -> None:
    t = U(c, 0.8, 1.3, "thickness")
    leg_len = U(c, 0.15, 0.4, "leg")
    body_r = U(c, 0.1, 0.16) * t
    y = leg_len + body_r * 0.8
    root = c.joint("body", (0, y, 0))
    chest = c.joint("chest", (0, y + body_r * 0.3, body_r * 0.9), root)
    c.cone(root, chest, body_r, body_r * 0.9)
    c.ellipsoid((0, y, body_r * 0.2), [body_r * 0.9, body_r * 0.85, body_r * 1.5], root)
    n_neck = I(c, 1, 4, "neck_joints")
    nl = U(c, 0.1, 0.35, "neck")
    cp = c.pos(chest)
    nk = c.chain("neck", chest, curve(cp, cp + [0, nl, nl * 0.4], n_neck, bend=(0, 0, nl * 0.2)),
                 np.linspace(body_r * 0.45, body_r * 0.3, n_neck))
    hr = body_r * U(c, 0.45, 0.6)
    head(c, nk[-1], c.pos(nk[-1]), [0, 0.1, 1], hr * U(c, 2.5, 4.0), hr, snout=0.2)
    for s, p in SIDES:
        if flying or c.rng.random() < 0.5:
            wing(c, chest, cp + [s * body_r * 0.6, body_r * 0.3, 0], p, s, U(c, 0.5, 1.4, "wingspan"),
                 U(c, 0.25, 0.5))
        leg(c, root, (s * body_r * 0.4, y - body_r * 0.5, 0), f"{p}_leg", leg_len, body_r * 0.18, knee_fwd=-0.1,
            n=3, foot=U(c, 0.05, 0.1))
    tail(c, root, (0, y, -body_r * 1.2), [0, U(c, -0.3, 0.4), -1], U(c, 0.15, 0.5), I(c, 1, 3), body_r * 0.25,
         droop=-0.1, fin="fan")


def fish(c: Creature, mammal: bool = False) -> None:
    t = U(c, 0.6, 1.4, "thickness")
    L = U(c, 1.0, 1.6, "length")
    n = I(c, 4, 8, "spine_joints")
    r = U(c, 0.1, 0.2) * t
    y = r * U(c, 1.2, 2.0)
    pts = curve((0, y, L * 0.45), (0, y, -L * 0.45), n, include_start=True)
    prof = (np.sin(np.linspace(0.5, 2.9, n)) * r + r * 0.15) * U(c, 1.0, 1.8, "depth")
    spine = c.chain("spine", None, pts, prof, link=False)
    for i in range(n - 1):
        a, b = pts[i], pts[i + 1]
        c.ellipsoid((a + b) / 2, [np.linalg.norm(b - a) * 0.7, prof[i] * (0.8 if mammal else 1.2),
                                  prof[i] * (1.0 if mammal else 0.6)], spine[i], frame_along(b - a))
    h = head(c, spine[0], pts[0], [0, 0, 1], r * U(c, 1.5, 2.6), r * 0.8, eyes=True, snout=0.4 if mammal else 0.1)
    tail(c, spine[-1], pts[-1], [0, 0, -1], L * U(c, 0.15, 0.3), I(c, 1, 3), prof[-1],
         fin="horizontal" if mammal else "vertical", droop=0.0)
    fin_l = r * U(c, 0.8, 1.8)
    for s, p in SIDES:
        base = pts[1] + [s * prof[1] * 0.6, -prof[1] * 0.3, 0]
        f = c.chain(f"{p}_fin", spine[1], [base, base + np.array([s * fin_l, -fin_l * 0.3, -fin_l * 0.4])],
                    [r * 0.15, r * 0.08], link=False)
        c.ellipsoid(base + np.array([s * fin_l * 0.5, -fin_l * 0.15, -fin_l * 0.2]),
                    [fin_l * 0.55, r * 0.05, fin_l * 0.3], f[0], frame_along([s, -0.3, -0.4]))
    if not mammal or c.rng.random() < 0.5:
        mid = pts[n // 2]
        c.ellipsoid(mid + [0, prof[n // 2] * 1.1, 0], [r * 0.06, r * U(c, 0.5, 1.2), r * 1.2], spine[n // 2])
    del h


def serpent(c: Creature, worm: bool = False) -> None:
    n = I(c, 8, 20, "joints") if not worm else I(c, 6, 14, "joints")
    L = U(c, 1.5, 3.0, "length")
    r = U(c, 0.04, 0.08) * (1.6 if worm else 1.0)
    amp = U(c, 0.0, 0.35) * L / 3
    waves = U(c, 0.5, 2.0)
    s = np.linspace(0, 1, n)
    pts = np.stack([amp * np.sin(2 * np.pi * waves * s), np.full(n, r * 1.05), L * (0.5 - s)], 1)
    if not worm and c.rng.random() < 0.5:  # a raised head
        pts[:3, 1] += np.array([0.25, 0.12, 0.03]) * L / 3
    radii = r * (np.sin(np.linspace(0.4, 2.9, n)) * 0.6 + 0.5)
    spine = c.chain("spine", None, pts, radii, link=False)
    if worm:
        for i in range(n - 1):
            c.ellipsoid((pts[i] + pts[i + 1]) / 2, [radii[i] * 1.25, radii[i] * 1.25, np.linalg.norm(pts[i + 1] - pts[i]) * 0.6],
                        spine[i], frame_along(pts[i + 1] - pts[i])[[1, 2, 0]])
    head(c, spine[0], pts[0], unit_vectors(pts[0] - pts[1]), r * U(c, 2.5, 4.0), r * U(c, 1.0, 1.5), eyes=not worm,
         snout=0.5 if not worm else 0.0)


def arthropod(c: Creature, legs: int = 6, claws: bool = False, antennae: bool = True) -> None:
    t = U(c, 0.7, 1.3, "thickness")
    body = U(c, 0.3, 0.5)
    leg_len = U(c, 0.35, 0.8, "leg")
    y = U(c, 0.12, 0.25)
    thorax = c.joint("thorax", (0, y, 0))
    abdomen = c.joint("abdomen", (0, y + 0.02, -body * 0.6), thorax)
    abd_end = c.joint("abdomen_end", (0, y + 0.05, -body * 1.5), abdomen)
    c.ellipsoid((0, y, 0), [body * 0.35 * t, body * 0.22 * t, body * 0.45], thorax)
    c.ellipsoid((0, y + 0.03, -body * 1.05), [body * 0.45 * t, body * 0.35 * t, body * 0.6], abdomen)
    del abd_end
    hr = body * 0.22
    h = head(c, thorax, (0, y + 0.01, body * 0.45), [0, 0, 1], hr * 2, hr, snout=0.0)
    if antennae:
        for s, p in SIDES:
            a0 = c.pos(h) + [s * hr * 0.4, hr * 0.6, hr * 1.2]
            c.chain(f"{p}_antenna", h, [a0, a0 + [s * hr, hr * 2, hr * 2.5], a0 + [s * hr * 2, hr * 3, hr * 5]],
                    [hr * 0.12, hr * 0.08, hr * 0.05])
    per_side = legs // 2
    for k in range(per_side):
        zf = np.linspace(body * 0.3, -body * 0.3, per_side)[k]
        spread = np.linspace(0.6, -0.6, per_side)[k]
        for s, p in SIDES:
            base = np.array([s * body * 0.3 * t, y, zf])
            knee = base + np.array([s * leg_len * 0.45, leg_len * 0.35, spread * leg_len * 0.3])
            foot = np.array([s * leg_len * 0.9, 0.01, zf + spread * leg_len * 0.6])
            mid = knee + (foot - knee) * 0.55 + [s * leg_len * 0.05, 0, 0]
            c.chain(f"{p}_leg{k + 1}", thorax, [base, knee, mid, foot], np.array([0.03, 0.025, 0.018, 0.012]) * t,
                    link=True)
    if claws:
        for s, p in SIDES:
            base = np.array([s * body * 0.3, y, body * 0.4])
            j = c.chain(f"{p}_claw", thorax, [base, base + [s * 0.2, 0.08, 0.2], base + [s * 0.25, 0.06, 0.45]],
                        [0.035 * t, 0.03 * t, 0.05 * t])
            c.ellipsoid(c.pos(j[-1]) + [0, 0, 0.06], [0.06 * t, 0.04 * t, 0.11], j[-1])


def octopus(c: Creature) -> None:
    n_arms = I(c, 6, 10, "arms")
    y = U(c, 0.3, 0.5)
    hr = U(c, 0.18, 0.3)
    mantle = c.joint("mantle", (0, y, 0))
    top = c.joint("mantle_end", (0, y + hr * 1.8, -hr * 0.4), mantle)
    c.ellipsoid((0, y + hr * 0.9, -hr * 0.2), [hr, hr * 1.3, hr], mantle, frame_along([0, 1, -0.2])[[1, 0, 2]])
    del top
    L = U(c, 0.6, 1.1, "arm_length")
    nj = I(c, 4, 7, "arm_joints")
    for k in range(n_arms):
        a = 2 * np.pi * (k + 0.5) / n_arms
        d = np.array([np.sin(a), 0, np.cos(a)])
        base = np.array([0, y - hr * 0.2, 0]) + d * hr * 0.5
        end = base + d * L + [0, -y + 0.04, 0]
        c.chain(f"arm{k + 1}", mantle, curve(base, end, nj, bend=(0, y * 0.5, 0), include_start=True),
                np.linspace(hr * 0.3, hr * 0.06, nj))
    c.eyes(mantle, (0, y + hr * 0.7, hr * 0.8), hr * 0.4, hr * 0.15)


def robot(c: Creature, kind: str = "humanoid") -> None:
    c.hard = True
    if kind == "humanoid":
        humanoid(c, fingers=I(c, 0, 1) * 3)
    elif kind == "quadruped":
        quadruped(c, short=c.rng.random() < 0.5)
    else:
        arthropod(c, legs=6, antennae=False)
    # armour panels as extra rigid parts
    for _ in range(I(c, 0, 4)):
        j = int(c.rng.integers(len(c.names)))
        c.part(trimesh.creation.box(extents=np.abs(c.rng.normal(0.08, 0.03, 3)) + 0.02), j, c.pos(j) + c.rng.normal(0, 0.02, 3))


def frog(c: Creature) -> None:
    t = U(c, 0.9, 1.4, "thickness")
    r = U(c, 0.18, 0.26) * t
    y = r * 1.1
    pelvis = c.joint("pelvis", (0, y, -r * 0.6))
    chest = c.joint("chest", (0, y + r * 0.3, r * 0.6), pelvis)
    c.cone(pelvis, chest, r, r * 0.9)
    head(c, chest, c.pos(chest), [0, 0.1, 1], r * 1.4, r * 0.8, snout=0.6)
    for s, p in SIDES:
        hip = c.pos(pelvis) + [s * r * 0.6, -r * 0.2, -r * 0.2]
        knee = hip + [s * r * 1.3, r * 0.3, r * 0.9]
        ankle = knee + [s * r * 0.2, -knee[1] + 0.05, -r * 1.5]
        toe = ankle + [s * r * 0.2, -0.03, r * 1.0]
        c.chain(f"{p}_back_leg", pelvis, [hip, knee, ankle, toe], [r * 0.35, r * 0.25, r * 0.15, r * 0.1])
        sh = c.pos(chest) + [s * r * 0.6, -r * 0.3, 0]
        c.chain(f"{p}_front_leg", chest, [sh, sh + [s * r * 0.4, -r * 0.4, r * 0.3], [sh[0] + s * r * 0.5, 0.03, sh[2] + r * 0.5]],
                [r * 0.2, r * 0.15, r * 0.1])


def accessories(c: Creature) -> None:
    """Separate components as artists model them: armour plates on the torso, teeth in the head."""
    names = c.names
    torso = [j for j, n in enumerate(names) if n.startswith(("spine", "chest", "pelvis", "thorax", "hips", "torso"))]
    if torso and c.rng.random() < 0.15:
        c.params["armour_plates"] = n = I(c, 1, 4)
        for _ in range(n):
            j = torso[int(c.rng.integers(len(torso)))]
            near = [p for p in c.prims if p.owner == j] or c.prims
            lo, hi = near[0].bounds()
            size = float((hi - lo).max())
            plate = trimesh.creation.box(extents=[size * U(c, 0.3, 0.7), size * U(c, 0.2, 0.5), size * 0.04])
            side = c.rng.choice([-1.0, 1.0])
            center = (lo + hi) / 2 + np.array([0, 0, side * (hi - lo)[2] * 0.5])
            c.part(plate, j, center)
    heads = [j for j, n in enumerate(names) if n.startswith("head") and not n.endswith("_end")]
    if heads and c.rng.random() < 0.1:
        c.params["teeth"] = True
        for h in heads:
            ends = [j for j in range(len(names)) if c.parents[j] == h and names[j].endswith("_end")]
            if not ends:
                continue
            a, b = c.pos(h), c.pos(ends[0])
            d = b - a
            for k in range(I(c, 2, 6)):
                tip = a + d * U(c, 0.6, 0.95) + np.array([U(c, -1, 1), -1, 0]) * np.linalg.norm(d) * 0.12
                tooth = trimesh.creation.cone(radius=np.linalg.norm(d) * 0.04, height=np.linalg.norm(d) * 0.12, sections=6)
                c.part(tooth, h, tip, frame_along([0, -1, 0.2])[[1, 2, 0]])


PLANS = {
    "humanoid": lambda c: humanoid(c),
    "humanoid_fingers": lambda c: humanoid(c, fingers=I(c, 3, 5, "fingers")),
    "ape": lambda c: humanoid(c, fingers=I(c, 0, 1) * 4, ape=True, hunch=0.4),
    "biped_tail": lambda c: humanoid(c, tail_joints=I(c, 3, 9, "tail_joints"), hunch=U(c, 0.0, 0.8)),
    "multi_armed": lambda c: humanoid(c, arm_pairs=I(c, 2, 3, "arm_pairs")),
    "multi_headed_biped": lambda c: humanoid(c, heads=I(c, 2, 3, "heads")),
    "winged_humanoid": lambda c: humanoid(c, wings=True),
    "quadruped_short": lambda c: quadruped(c, short=True),
    "quadruped_long": lambda c: quadruped(c, leg_scale=1.2),
    "long_neck": lambda c: quadruped(c, neck_scale=U(c, 2.0, 3.5, "neck_scale"), tail_scale=1.5),
    "trunk": lambda c: quadruped(c, trunk=True, tail_scale=0.4),
    "horned": lambda c: quadruped(c, horns="horns"),
    "antlered": lambda c: quadruped(c, horns="antlers", leg_scale=1.1),
    "multi_headed_quadruped": lambda c: quadruped(c, heads=I(c, 2, 3, "heads")),
    "dragon": lambda c: quadruped(c, wings=True, tail_scale=2.0, horns="horns"),
    "centaur": lambda c: quadruped(c, human_torso=True),
    "bird": lambda c: bird(c),
    "ground_bird": lambda c: bird(c, flying=False),
    "fish": lambda c: fish(c),
    "sea_mammal": lambda c: fish(c, mammal=True),
    "snake": lambda c: serpent(c),
    "worm": lambda c: serpent(c, worm=True),
    "insect": lambda c: arthropod(c, legs=6),
    "spider": lambda c: arthropod(c, legs=8, antennae=False),
    "crab": lambda c: arthropod(c, legs=8, claws=True, antennae=False),
    "octopus": octopus,
    "frog": frog,
    "robot_humanoid": lambda c: robot(c, "humanoid"),
    "robot_quadruped": lambda c: robot(c, "quadruped"),
    "robot_spider": lambda c: robot(c, "spider"),
}
