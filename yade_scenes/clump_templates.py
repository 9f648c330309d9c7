"""Multisphere rock templates fitted to closed STL surfaces (numpy, scipy's k-d tree).

A clump template is a list of (relative position, relative radius) of member
spheres, scaled so that the union of the spheres has the volume of a sphere
of diameter 1: multiplying by a size d (m) gives a clump of equivalent-volume
diameter d, whatever the number of spheres.  So the mass of a rock does not
change when a study varies the number of spheres per clump.

Fitting (one deterministic recipe, documented in docs/scenes/flow_device.md):
1. read the STL (ASCII or binary) and scale it to unit equivalent volume;
2. interior points: a regular grid over the bounding box, kept where the
   generalised winding number is 1/2 or more (robust to small mesh defects);
3. ``n`` spheres picked greedily: each is the largest sphere inside the
   surface at an interior point (distance to a dense sample of the surface),
   chosen to cover the most interior points not yet covered;
4. scale the union to unit equivalent volume (grid quadrature).

No YADE import: the scene and the tests share this module.
"""
import hashlib
import json
import math
import os
import struct

import numpy as np
from scipy.spatial import ConvexHull, cKDTree


def read_stl(path):
    """Triangles of an STL file as an (n, 3, 3) float array (m or whatever unit it holds)."""
    with open(path, "rb") as f:
        data = f.read()
    if len(data) >= 84:
        (count,) = struct.unpack_from("<I", data, 80)
        if len(data) == 84 + 50 * count:
            rec = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]),
                                count=count, offset=84)
            return rec["v"].astype(float)
    text = data.decode("ascii", errors="strict")
    vertices = [line.split()[1:4] for line in text.splitlines() if line.strip().startswith("vertex")]
    if not vertices or len(vertices) % 3:
        raise ValueError("%s: not an STL file (no 'vertex' triples, or a truncated binary file)" % path)
    return np.asarray(vertices, dtype=float).reshape(-1, 3, 3)


def write_stl(path, triangles, name="rock"):
    """Write triangles as an ASCII STL (outward normals from the vertex order)."""
    lines = ["solid %s" % name]
    for a, b, c in triangles:
        n = np.cross(b - a, c - a)
        n = n / (np.linalg.norm(n) or 1.0)
        lines.append("  facet normal %.6e %.6e %.6e" % tuple(n))
        lines.append("    outer loop")
        for v in (a, b, c):
            lines.append("      vertex %.6e %.6e %.6e" % tuple(v))
        lines.append("    endloop")
        lines.append("  endfacet")
    lines.append("endsolid %s" % name)
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def _tetra_volumes(triangles):
    """Six times the signed volume of each tetrahedron (origin, triangle) of a mesh."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    return np.einsum("ij,ij->i", a, np.cross(b, c))


def mesh_volume(triangles):
    """Signed volume enclosed by a closed, outward-oriented triangle mesh (divergence theorem)."""
    return float(_tetra_volumes(triangles).sum() / 6.0)


def mesh_centroid(triangles):
    """Volume centroid (m) of a closed triangle mesh: the tetrahedra's centroids weighted by their volumes."""
    v = _tetra_volumes(triangles)
    return (v[:, None] * triangles.sum(axis=1)).sum(axis=0) / (4.0 * v.sum())


def winding_number(points, triangles, chunk=256):
    """Generalised winding number of each point (1 inside a closed surface, 0 outside).

    The solid angle of each triangle (Van Oosterom & Strackee 1983) from the point's dot products with the
    vertices, expanded so that every point-by-triangle term is one matrix product: a, b, c = A - p, ... give
    a.b = A.B - p.(A + B) + p.p and a.(b x c) = A.(B x C) - p.(B x C + C x A + A x B).  Five times as fast
    as forming the vectors a, b, c point by triangle (14,000 points of a 1,280-triangle rock: 0.57 s
    against 2.9 s, winding numbers equal to 5e-12); points go ``chunk`` at a time to bound the memory."""
    points = np.asarray(points, float)
    A, B, C = (np.ascontiguousarray(triangles[:, k, :]) for k in range(3))
    AA, BB, CC = ((X * X).sum(axis=1) for X in (A, B, C))
    AB, BC, CA = ((X * Y).sum(axis=1) for X, Y in ((A, B), (B, C), (C, A)))
    BxC = np.cross(B, C)
    triple = (A * BxC).sum(axis=1)
    normal = BxC + np.cross(C, A) + np.cross(A, B)
    out = np.empty(len(points))
    for s in range(0, len(points), chunk):
        p = points[s:s + chunk]
        pp = (p * p).sum(axis=1)[:, None]
        pA, pB, pC = p @ A.T, p @ B.T, p @ C.T
        la, lb, lc = (np.sqrt(np.maximum(XX - 2.0 * pX + pp, 0.0)) for XX, pX in ((AA, pA), (BB, pB), (CC, pC)))
        det = triple - p @ normal.T
        den = la * lb * lc + (AB - pA - pB + pp) * lc + (BC - pB - pC + pp) * la + (CA - pC - pA + pp) * lb
        out[s:s + chunk] = (2.0 * np.arctan2(det, den)).sum(axis=1) / (4.0 * math.pi)
    return out


def surface_samples(triangles, n=20000, seed=0):
    """Points spread over the surface by area (plus the vertices), for distance queries."""
    rng = np.random.default_rng(seed)
    area = 0.5 * np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]), axis=1)
    idx = rng.choice(len(triangles), size=n, p=area / area.sum())
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = triangles[idx]
    pts = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    return np.vstack([pts, triangles.reshape(-1, 3)])


def _union_grid(centres, radii, resolution):
    """Midpoint-grid cells inside a union of spheres, and the cell size."""
    lo = (centres - radii[:, None]).min(axis=0)
    hi = (centres + radii[:, None]).max(axis=0)
    h = (hi - lo).max() / resolution
    axes = [lo[i] + h * (np.arange(int(math.ceil((hi[i] - lo[i]) / h))) + 0.5) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = np.zeros(len(grid), dtype=bool)
    for c, r in zip(centres, radii):
        inside |= ((grid - c) ** 2).sum(axis=1) <= r * r
    return grid[inside], h


def union_volume(centres, radii, resolution=64):
    """Volume of a union of spheres by midpoint quadrature on a grid over their bounding box."""
    cells, h = _union_grid(np.asarray(centres, float), np.asarray(radii, float), resolution)
    return float(len(cells) * h ** 3)


def mass_properties(centres, radii, resolution=120):
    """(volume, centroid, inertia tensor about the centroid per unit density) of a union of spheres.

    YADE's own ``updateClumpProperties(discretization=10)`` came out 4.6 % heavy
    for two spheres overlapping by half a radius (measured here); this grid of
    ~10^6 cells is within 0.1 % of the analytic lens volume, so the scene sets
    clump masses and inertias from it.
    """
    cells, h = _union_grid(np.asarray(centres, float), np.asarray(radii, float), resolution)
    dv = h ** 3
    centroid = cells.mean(axis=0)
    rel = cells - centroid
    second = rel.T @ rel * dv
    tensor = np.trace(second) * np.eye(3) - second
    return float(len(cells) * dv), centroid, tensor


def fit_template(triangles, n_spheres, seed=0):
    """Fit ``n_spheres`` spheres inside a closed surface; returns a template dict (unit equivalent diameter)."""
    if n_spheres < 1:
        raise ValueError("a clump needs at least one sphere, got %r" % n_spheres)
    volume = mesh_volume(triangles)
    if not volume > 0:
        raise ValueError("the STL surface encloses no volume (%.3g): is it closed and outward-oriented?" % volume)
    unit = (math.pi / 6.0 / volume) ** (1.0 / 3.0)  # scale to unit equivalent-volume diameter
    tri = (triangles - triangles.reshape(-1, 3).mean(axis=0)) * unit
    lo, hi = tri.reshape(-1, 3).min(axis=0), tri.reshape(-1, 3).max(axis=0)
    h = (hi - lo).max() / 24.0
    axes = [np.arange(lo[i] + h / 2, hi[i], h) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    interior = grid[winding_number(grid, tri) > 0.5]
    if len(interior) < 4 * n_spheres:
        raise ValueError("the STL surface is too thin or open to place %d spheres inside" % n_spheres)
    surface = surface_samples(tri, n=6000, seed=seed)
    depth = cKDTree(surface).query(interior)[0]
    centres, radii = greedy_cover(interior, depth, n_spheres, seed)
    centres, radii = zip(*(deepen(c, surface, h) for c in centres))
    centres, radii = np.asarray(centres), np.asarray(radii)
    scale = (math.pi / 6.0 / union_volume(centres, radii)) ** (1.0 / 3.0)
    centres, radii = centres * scale, radii * scale
    volume, centroid, tensor = mass_properties(centres, radii)
    extent = tri.reshape(-1, 3).max(axis=0) - tri.reshape(-1, 3).min(axis=0)
    return {
        "positions": (centres - centroid).tolist(),  # the template's origin is its centre of mass
        "radii": radii.tolist(),
        "n_spheres": len(radii),  # fewer than asked when the shape needs fewer (a sphere)
        # share of the rock's volume the spheres fill before scaling: a shape-fidelity measure
        "fill_fraction": float(1.0 / scale ** 3),
        # member positions in the rock's own frame (unit equivalent volume, origin at the mean vertex):
        # (positions + rock_origin) / clump_scale
        "rock_origin": centroid.tolist(),
        "clump_scale": float(scale),
        # per unit density at unit size: mass = rho V d^3, inertia = rho J d^5 (about the centre of mass)
        "volume_unit": volume,
        "inertia_unit": tensor.tolist(),
        "rock_extent_unit_d": sorted((extent * scale).tolist(), reverse=True),
    }


def deepen(centre, surface, h, iterations=40):
    """Move a centre by at most one grid cell h away from its nearest surface point while that deepens it.

    The grid misses the true deepest point by up to h*sqrt(3)/2; this recovers
    most of it without letting the spheres drift together.
    """
    start = c = np.asarray(centre, float)
    d2 = ((surface - c) ** 2).sum(axis=1)
    r = math.sqrt(d2.min())
    step = h / 8.0
    for _ in range(iterations):
        away = c - surface[np.argmin(d2)]
        trial = c + step * away / (np.linalg.norm(away) or 1.0)
        if np.linalg.norm(trial - start) > h:
            break
        d2_trial = ((surface - trial) ** 2).sum(axis=1)
        if math.sqrt(d2_trial.min()) <= r:
            step /= 2.0
            if step < h / 200.0:
                break
            continue
        c, d2, r = trial, d2_trial, math.sqrt(d2_trial.min())
    return c, r


def greedy_cover(interior, depth, n_spheres, seed=0, candidates=1500):
    """Pick spheres one by one, each the inscribed sphere that covers most still-uncovered interior points.

    Every candidate sphere is centred on an interior point with the radius of
    its distance to the surface, so members never stick out of the rock.
    """
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(interior), size=min(candidates, len(interior)), replace=False)
    pick = np.union1d(pick, np.argsort(depth)[-50:])  # the deepest points are always candidates
    cand, cand_r = interior[pick], depth[pick]
    # |c - x|^2 as one matrix product (the candidate-by-point-by-axis array took 1.4 s of a 7-sphere fit)
    d2 = (cand ** 2).sum(axis=1)[:, None] + (interior ** 2).sum(axis=1)[None] - 2.0 * cand @ interior.T
    inside = d2 <= cand_r[:, None] ** 2
    uncovered = np.ones(len(interior), dtype=bool)
    centres, radii = [], []
    for _ in range(n_spheres):
        gain = (inside & uncovered[None]).sum(axis=1) + 1e-6 * cand_r  # ties: the larger sphere
        j = int(np.argmax(gain))
        if centres and gain[j] < 1:  # nothing left to cover (a sphere is one sphere)
            break
        centres.append(cand[j])
        radii.append(cand_r[j])
        uncovered &= ~inside[j]
        inside[j] = False
    return np.asarray(centres), np.asarray(radii)


def template_for(stl_path, n_spheres, cache_dir=None, seed=0):
    """``fit_template`` of a file, cached under a hash of the file's bytes and ``n_spheres``."""
    with open(stl_path, "rb") as f:
        digest = hashlib.sha256(f.read() + b"|%d|%d" % (n_spheres, seed)).hexdigest()[:20]
    path = os.path.join(cache_dir, "templates", digest + ".json") if cache_dir else None
    if path and os.path.exists(path):
        with open(path) as f:
            return json.load(f)
    template = fit_template(read_stl(stl_path), n_spheres, seed=seed)
    if path:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        tmp = path + ".tmp.%d" % os.getpid()
        with open(tmp, "w") as f:
            json.dump(template, f)
        os.replace(tmp, path)
    return template


def scene_template(shape, n_spheres, shapes_dir):
    """The template of a scene's ``shape_stl`` (a shipped name or a path), cached in $DEM_CAL_CACHE_DIR;
    an unreadable or unusable surface is the run's ``bad_params`` failure."""
    import scene_kit

    path = shape if os.path.isabs(shape) else os.path.join(shapes_dir, shape)
    try:
        return template_for(path, int(n_spheres), cache_dir=os.environ.get("DEM_CAL_CACHE_DIR"))
    except (OSError, ValueError) as exc:
        raise scene_kit.SceneFailure("bad_params", "rock shape %s: %s" % (shape, exc))


def random_rotation(rng):
    """A uniformly random rotation matrix (from a normalised Gaussian quaternion)."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def rotation_between(a, b):
    """Rotation matrix turning unit vector a onto unit vector b (Rodrigues)."""
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    if np.linalg.norm(v) < 1e-12:
        if c > 0:
            return np.eye(3)
        axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])  # any axis normal to a
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)  # a half turn about it
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def resting_rotation(triangles):
    """Rotation laying a closed mesh on its most stable face, turned down (-z).

    That is the face of the convex hull nearest the centre of mass: the rest
    with the lowest centre, the one a rock laid on a platen settles into (the
    centre projects inside the nearest face of a convex body, so it is stable).
    The smallest rotation that turns the face down keeps the mesh's spin about
    the vertical, so a randomly oriented rock keeps a random spin.
    """
    hull = ConvexHull(triangles.reshape(-1, 3))
    lowest = hull.equations[np.argmax(hull.equations[:, :3] @ mesh_centroid(triangles) + hull.equations[:, 3])]
    return rotation_between(lowest[:3], np.array([0.0, 0.0, -1.0]))


def random_rock(seed, subdivisions=3, roughness=0.18, aspect=(1.0, 0.8, 0.6)):
    """A closed, star-shaped irregular rock surface: a subdivided icosahedron with smooth random relief.

    The radius in direction u is r(u) = 1 + roughness * sum_k a_k cos(w_k . u + phi_k)
    (eight random waves of low frequency), then stretched by ``aspect``: a
    rounded, flattened, knobbly body like a crushed ore particle.
    """
    verts, faces = icosphere(subdivisions)
    rng = np.random.default_rng(seed)
    waves = rng.normal(size=(8, 3)) * 1.6
    phases = rng.uniform(0, 2 * math.pi, 8)
    amps = rng.uniform(0.3, 1.0, 8) / 8 ** 0.5
    r = 1.0 + roughness * (amps[None] * np.cos(verts @ waves.T + phases[None])).sum(axis=1)
    pts = verts * r[:, None] * np.asarray(aspect)[None]
    return pts[faces]


def icosphere(subdivisions):
    """Unit-sphere vertices and outward-oriented faces of a subdivided icosahedron."""
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
         (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
         (8, 6, 7), (9, 8, 1)]
    verts = [np.asarray(p, float) / np.linalg.norm(p) for p in v]
    faces = f
    for _ in range(subdivisions):
        cache = {}

        def mid(i, j):
            key = (min(i, j), max(i, j))
            if key not in cache:
                m = verts[i] + verts[j]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        faces = [tri for a, b, c in faces for tri in
                 ((a, mid(a, b), mid(c, a)), (b, mid(b, c), mid(a, b)), (c, mid(c, a), mid(b, c)),
                  (mid(a, b), mid(b, c), mid(c, a)))]
    return np.asarray(verts), np.asarray(faces)


def add_clumps(template, sizes, centres, rng, mat, velocity=(0.0, 0.0, 0.0)):
    """Append rocks as clumps of ``template`` (plain spheres for one-sphere templates); (body ids, member ids).

    Sizes are equivalent-volume diameters (m), orientations uniformly random.
    Clump mass and inertia come from the template's accurate quadrature
    (mass_properties), rotated into each clump's principal frame; YADE's
    discretization=10 estimate was 4.6 % heavy in mass and 10 % in axial
    inertia for two spheres overlapping by half a radius.  The scene must
    have imported YADE (scene_kit) first.
    """
    from yade import utils
    from yade.minieigenHP import Vector3
    import scene_kit

    O = scene_kit.O
    rel_pos = np.asarray(template["positions"])
    rel_r = np.asarray(template["radii"])
    unit_inertia = np.asarray(template["inertia_unit"])
    ids, members = [], []
    for c, di in zip(centres, sizes):
        rot = random_rotation(rng)
        spheres = [utils.sphere(tuple(c + rot @ (q * di)), r * di, material=mat) for q, r in zip(rel_pos, rel_r)]
        if len(spheres) == 1:
            ids.append(O.bodies.append(spheres[0]))
            members.append([ids[-1]])
        else:
            clump, member_ids = O.bodies.appendClumped(spheres, discretization=10)
            ids.append(clump)
            members.append(list(member_ids))
            state = O.bodies[clump].state
            m = state.ori.toRotationMatrix()
            frame = np.array([[m[a, b] for b in range(3)] for a in range(3)])
            local = frame.T @ (rot @ unit_inertia @ rot.T) @ frame * mat.density * di ** 5
            state.mass = mat.density * template["volume_unit"] * di ** 3
            state.inertia = Vector3(*np.diag(local))
        O.bodies[ids[-1]].state.vel = tuple(velocity)
    return ids, members
