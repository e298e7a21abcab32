"""What game characters wear and carry, built on a human body: clothing and armour shells,
hair, hats and helmets, backpacks, belts, held props, a body cut into separate pieces, game
polygon counts.

A dressed mesh keeps a (V, V_body) sparse ``source`` matrix: each of its vertices is a weighted
average of body vertices (a shell vertex is the body vertex under it; a decimated vertex the body
vertices collapsed into it; a prop vertex the body vertex it is held by). A rig's skin weights on
the dressed mesh are ``source @ body_weights``, so gear moves with the part it sits on under every
level's rig, and no gear ever gets a joint of its own: the rig is the body's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import trimesh

from ...rig import Skeleton

#: Body regions by the dominant joint of MakeHuman's game-engine rig (a level every body has).
REGIONS = {
    "pelvis": ("pelvis",), "spine": ("spine_01", "spine_02", "spine_03"), "clavicles": ("clavicle_l", "clavicle_r"),
    "upper_arms": ("upperarm_l", "upperarm_r"), "lower_arms": ("lowerarm_l", "lowerarm_r"),
    "hands": ("hand_", "index_", "middle_", "ring_", "pinky_", "thumb_"), "neck": ("neck_01",), "head": ("head",),
    "thighs": ("thigh_l", "thigh_r"), "calves": ("calf_l", "calf_r"), "feet": ("foot_l", "foot_r", "ball_l", "ball_r"),
}
#: Probability of each kind of gear on a body.
GEAR_ODDS = {"shirt": 0.7, "trousers": 0.7, "jacket": 0.35, "boots": 0.5, "gloves": 0.2, "hair": 0.6,
             "hat": 0.2, "helmet": 0.15, "backpack": 0.2, "belt": 0.3, "weapon": 0.3, "shield": 0.15}
#: Probability that the body is cut into separate pieces, and that the mesh is decimated.
SOUP_ODDS = 0.4
DECIMATE_ODDS = 0.6
#: Decimated bodies keep this many faces (game polygon counts).
DECIMATED_FACES = (3000, 14000)


@dataclass
class Dressed:
    """vertices (V,3), faces (F,3), ``source`` (V, V_body) CSR rows summing to 1, and what was added."""

    vertices: np.ndarray
    faces: np.ndarray
    source: sp.csr_matrix
    gear: dict = field(default_factory=dict)

    def add(self, vertices: np.ndarray, faces: np.ndarray, source: sp.csr_matrix) -> None:
        n = len(self.vertices)
        self.vertices = np.vstack([self.vertices, vertices])
        self.faces = np.vstack([self.faces, np.asarray(faces, dtype=np.int64) + n])
        self.source = sp.vstack([self.source, source]).tocsr()

    def rig(self, body_rig: Skeleton) -> Skeleton:
        """``body_rig`` (weights on the body's vertices) with weights on this mesh's vertices."""
        W = (self.source @ body_rig.weights).tocsr()
        W.data[W.data < 1e-4] = 0.0
        W.eliminate_zeros()
        total = np.asarray(W.sum(axis=1)).ravel()
        W = sp.diags(1.0 / np.where(total > 0, total, 1.0)) @ W
        return Skeleton(list(body_rig.names), body_rig.positions.copy(), body_rig.parents.copy(), W.tocsr())


def region_of(rig: Skeleton) -> np.ndarray:
    """(V,) region name of each body vertex: the region of its dominant joint in ``rig`` (the
    game-engine level), '' where none matches."""
    dominant = np.asarray(rig.weights.argmax(axis=1)).ravel()
    names = np.array([""] * len(rig), dtype=object)
    for region, prefixes in REGIONS.items():
        for j, n in enumerate(rig.names):
            if n.startswith(prefixes):
                names[j] = region
    return names[dominant]


def shell(d: Dressed, body_faces: np.ndarray, mask: np.ndarray, offset: float, normals: np.ndarray,
          open_front: bool = False) -> int:
    """Add an offset copy of the (F,3) ``body_faces`` (indices into the first vertices of ``d``)
    whose vertices all lie in bool ``mask``: cloth or armour ``offset`` away from the surface along
    the (V,3) ``normals``, open where the region ends (and, with ``open_front``, down the front, as
    a jacket). Returns the faces added."""
    f = body_faces[mask[body_faces].all(axis=1)]
    if open_front:
        c = d.vertices[f].mean(axis=1)
        f = f[~((np.abs(c[:, 0]) < 0.02 * np.ptp(d.vertices[:, 1])) & (normals[f].mean(axis=1)[:, 2] > 0.5))]
    if len(f) == 0:
        return 0
    used, inverse = np.unique(f, return_inverse=True)
    d.add(d.vertices[used] + offset * normals[used], inverse.reshape(-1, 3), d.source[used])
    return len(f)


def attach(d: Dressed, mesh: trimesh.Trimesh, anchor: int) -> None:
    """Add a rigid prop that moves with the (current) vertex ``anchor``."""
    d.add(np.asarray(mesh.vertices), np.asarray(mesh.faces), d.source[np.full(len(mesh.vertices), anchor)])


def _nearest(points: np.ndarray, target: np.ndarray, mask: np.ndarray) -> int:
    idx = np.flatnonzero(mask)
    return int(idx[np.argmin(np.linalg.norm(points[idx] - target, axis=1))])


def decimate(d: Dressed, faces: int) -> Dressed:
    """Quadric decimation to about ``faces`` faces (fast-simplification); each new vertex's source
    is the mean of the sources of the vertices collapsed into it."""
    import fast_simplification as fs

    reduction = 1.0 - faces / max(len(d.faces), 1)
    if reduction <= 0.05:
        return d
    v32, f32 = d.vertices.astype(np.float32), d.faces.astype(np.int32)
    _, _, collapses = fs.simplify(v32, f32, target_reduction=float(reduction), return_collapses=True)
    v, f, mapping = fs.replay_simplification(v32, f32, collapses)
    kept = np.flatnonzero(mapping >= 0)  # -1: a vertex no face used
    M = sp.csr_matrix((np.ones(len(kept)), (mapping[kept], kept)), shape=(len(v), len(d.vertices)))
    M = sp.diags(1.0 / np.maximum(np.asarray(M.sum(axis=1)).ravel(), 1.0)) @ M
    f = np.asarray(f, dtype=np.int64)
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    return Dressed(np.asarray(v, dtype=np.float64), f, (M @ d.source).tocsr(), d.gear)


def cut_into_pieces(d: Dressed, region: np.ndarray) -> int:
    """Split the mesh into separate pieces along region borders (each face to the region of its
    first vertex, border vertices duplicated per piece): a polygon soup as games ship it. Returns
    the number of pieces."""
    face_region = region[d.faces[:, 0]]
    groups = {"head": ("head", "neck"), "torso": ("pelvis", "spine", "clavicles"),
              "arms": ("upper_arms", "lower_arms", "hands"), "legs": ("thighs", "calves", "feet")}
    piece = np.full(len(d.faces), len(groups), dtype=np.int64)
    for k, members in enumerate(groups.values()):
        piece[np.isin(face_region, members)] = k
    # a vertex per (piece, vertex) pair: vertices on a border get one copy per piece
    key = piece[:, None] * len(d.vertices) + d.faces
    unique, inverse = np.unique(key.ravel(), return_inverse=True)
    old = unique % len(d.vertices)
    d.vertices, d.faces, d.source = d.vertices[old], inverse.reshape(-1, 3).astype(np.int64), d.source[old]
    return int(len(np.unique(piece)))


def dress(vertices: np.ndarray, faces: np.ndarray, game_rig: Skeleton, rng: np.random.Generator) -> Dressed:
    """The body (V,3), (F,3) as a game character: gear drawn with :data:`GEAR_ODDS`, maybe cut into
    pieces and decimated. ``game_rig``: the body's game-engine level (regions and joints)."""
    n = len(vertices)
    d = Dressed(vertices.copy(), faces.copy(), sp.identity(n, format="csr"))
    height = float(np.ptp(vertices[:, 1]))
    region = region_of(game_rig)
    if rng.random() < DECIMATE_ODDS:
        target = int(rng.integers(*DECIMATED_FACES))
        d = decimate(d, target)
        d.gear["decimated_to"] = len(d.faces)
        region = region_of(d.rig(game_rig))
    if rng.random() < SOUP_ODDS:
        d.gear["pieces"] = cut_into_pieces(d, region)
        region = region_of(d.rig(game_rig))
    body_v, body_f = d.vertices.copy(), d.faces.copy()
    normals = trimesh.Trimesh(body_v, body_f, process=False).vertex_normals
    joint = {name: game_rig.positions[game_rig.index(name)] for name in game_rig.names}
    wants = {k: rng.random() < p for k, p in GEAR_ODDS.items()}
    if wants["helmet"] and wants["hat"]:
        wants["hat"] = False
    in_region = lambda *names: np.isin(region, names)  # noqa: E731
    below_waist = body_v[:, 1] < joint["pelvis"][1]

    def add_shell(kind, mask, lo, hi, **kw):
        offset = float(rng.uniform(lo, hi)) * height
        if shell(d, body_f, mask, offset, normals, **kw):
            d.gear[kind] = round(offset, 4)

    if wants["shirt"]:
        sleeves = [(), ("upper_arms",), ("upper_arms", "lower_arms")][int(rng.integers(3))]
        add_shell("shirt", in_region("spine", "clavicles", *sleeves) | (in_region("pelvis") & ~below_waist), 0.002, 0.008)
    if wants["trousers"]:
        legs = ("thighs", "calves") if rng.random() < 0.7 else ("thighs",)
        add_shell("trousers", in_region(*legs) | (in_region("pelvis") & below_waist), 0.003, 0.01)
    if wants["jacket"]:
        add_shell("jacket", in_region("spine", "clavicles", "pelvis", "upper_arms"), 0.012, 0.03,
                  open_front=bool(rng.random() < 0.5))
    if wants["boots"]:
        ankle = joint["calf_l"][1] * 0.5 + joint["foot_l"][1] * 0.5
        add_shell("boots", in_region("feet") | (in_region("calves") & (body_v[:, 1] < ankle)), 0.004, 0.012)
    if wants["gloves"]:
        add_shell("gloves", in_region("hands"), 0.0015, 0.004)
    head_top = body_v[in_region("head"), 1].max() if in_region("head").any() else joint["head"][1]
    head_y = joint["head"][1]
    if wants["hair"]:
        scalp = in_region("head") & (body_v[:, 1] > head_y + 0.45 * (head_top - head_y)) & (normals[:, 2] < 0.5)
        add_shell("hair", scalp, 0.004, 0.02)
    top = _nearest(body_v, np.array([0.0, head_top, joint["head"][2]]), in_region("head"))
    head_radius = 0.5 * (head_top - head_y) * 1.15
    centre = np.array([joint["head"][0], head_y + 0.55 * (head_top - head_y), joint["head"][2]])
    if wants["helmet"]:
        dome = trimesh.creation.icosphere(2, radius=head_radius * float(rng.uniform(1.05, 1.25)))
        if rng.random() < 0.7:  # an open helmet: the upper half of the sphere (faces above its centre)
            dome = trimesh.Trimesh(dome.vertices, dome.faces[dome.triangles_center[:, 1] > -0.1 * head_radius])
            dome.remove_unreferenced_vertices()
        dome.apply_translation(centre)
        attach(d, dome, top)
        d.gear["helmet"] = True
    if wants["hat"]:
        r = head_radius * float(rng.uniform(0.9, 1.2))
        crown = trimesh.creation.cylinder(radius=r, height=r * float(rng.uniform(0.6, 1.4)), sections=24)
        crown.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
        crown.apply_translation([centre[0], head_top + crown.extents[1] * 0.35, centre[2]])
        brim = trimesh.creation.cylinder(radius=r * float(rng.uniform(1.3, 2.0)), height=0.01 * height, sections=32)
        brim.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
        brim.apply_translation([centre[0], head_top - 0.1 * r, centre[2]])
        attach(d, crown, top)
        attach(d, brim, top)
        d.gear["hat"] = True
    chest = in_region("spine")
    if wants["backpack"] and chest.any():
        back_z = body_v[chest, 2].min()
        y = joint["spine_03"][1]
        size = np.array([rng.uniform(0.18, 0.3), rng.uniform(0.2, 0.35), rng.uniform(0.08, 0.18)]) * height
        pack = trimesh.creation.box(extents=size)
        pack.apply_translation([0.0, y - 0.3 * size[1], back_z - 0.5 * size[2] - 0.005 * height])
        attach(d, pack, _nearest(body_v, np.array([0.0, y, back_z]), chest))
        d.gear["backpack"] = True
    waist = in_region("pelvis", "spine")
    if wants["belt"] and waist.any():
        y = joint["pelvis"][1] + 0.04 * height
        ring = waist & (np.abs(body_v[:, 1] - y) < 0.02 * height)
        if ring.sum() > 8:
            c = body_v[ring].mean(axis=0)
            radius = np.percentile(np.linalg.norm((body_v[ring] - c)[:, [0, 2]], axis=1), 90)
            belt = trimesh.creation.annulus(r_min=radius * 1.01, r_max=radius * 1.08, height=0.025 * height, sections=32)
            belt.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
            belt.apply_translation([c[0], y, c[2]])
            attach(d, belt, _nearest(body_v, np.array([c[0], y, c[2]]), in_region("pelvis")))
            d.gear["belt"] = True
    for side, sign in (("r", -1.0), ("l", 1.0)):
        hand = np.isin(region, ("hands",)) & (np.sign(body_v[:, 0]) == sign)
        if wants["weapon"] and hand.any():
            wants["weapon"] = False  # one weapon, in the right hand
            palm = body_v[hand].mean(axis=0)
            kind = rng.choice(["sword", "staff", "rifle"])
            length = {"sword": rng.uniform(0.45, 0.7), "staff": rng.uniform(0.75, 1.0),
                      "rifle": rng.uniform(0.5, 0.7)}[kind] * height
            width = {"sword": 0.025, "staff": 0.018, "rifle": 0.04}[kind] * height
            blade = trimesh.creation.box(extents=[width, length, width * (0.3 if kind == "sword" else 1.0)])
            tilt = np.radians(rng.uniform(-70, 20))  # from pointing down to forward-up
            blade.apply_transform(trimesh.transformations.rotation_matrix(tilt, [1, 0, 0]))
            axis = np.array([0.0, -np.cos(tilt), -np.sin(tilt)])
            grip = {"sword": 0.4, "staff": 0.1, "rifle": 0.25}[kind]  # from the middle, along the axis
            blade.apply_translation(palm + axis * grip * length)
            attach(d, blade, _nearest(body_v, palm, hand))
            d.gear["weapon"] = str(kind)
        forearm = np.isin(region, ("lower_arms",)) & (np.sign(body_v[:, 0]) == sign)
        if side == "l" and wants["shield"] and forearm.any():
            p = body_v[forearm]
            outer = p[np.argmax(p[:, 0])]
            disc = trimesh.creation.cylinder(radius=float(rng.uniform(0.14, 0.24)) * height, height=0.015 * height,
                                             sections=24)
            disc.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
            disc.apply_translation(outer + np.array([0.03 * height, 0, 0]))
            attach(d, disc, _nearest(body_v, outer, forearm))
            d.gear["shield"] = True
    return d
