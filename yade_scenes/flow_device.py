"""Flow calibration device: hopper with trap door -> sliding plane -> wall -> bed.

Run: ``python3 flow_device.py RUN_DIR`` (or ``yade -n -x flow_device.py RUN_DIR``)
with ``RUN_DIR/params.json``.  Axes: x along the stream, y across the depth
(side walls at y = 0 and y = depth), z up; gravity -z.

- Rocks are multisphere clumps from a template fitted to an STL surface
  (clump_templates), one size d per rock (equivalent-volume diameter, uniform
  in d*(1 +- size_spread)), random orientation, mass and inertia from YADE's
  ``updateClumpProperties(discretization=10)`` (docs/yade_notes.md: without it the
  mass of overlapping members is 19 % high).
- Contact law: Hertz-Mindlin with restitution (viscous damping from e) and
  rolling resistance (moment limited by mu_r * R * Fn), particle-particle and
  particle-wall friction and restitution set separately with MatchMakers.
- The hopper is a wedge: walls at ``hopper_wall_angle_rad`` from horizontal
  down to a slot outlet across the whole depth (angle 0: a flat-bottomed
  rectangular hopper, the geometry of Anand et al. 2008).  Rocks are dropped
  into it from a loose grid, the trap door under the outlet is removed at
  ``door_open_time_s``; the stream falls ``drop_height_m`` onto the sliding
  plane, slides off its foot (``plane_foot_height_m`` above the floor), hits
  the wall ``wall_distance_m`` further on and settles into a bed against the
  wall that slopes back under the plane; the repose angle is read over the
  ``bed_length_m`` in front of the wall (``plane_length_m`` 0: no plane and no
  wall, the rocks pile on the floor under the outlet).  Walls close the floor
  beyond the bed so that rocks without rolling resistance stay in the device.
- The run ends when the kinetic energy has fallen below
  0.5 * M * settle_speed^2 after the discharge, or at ``max_time_s``; the
  response ``settled`` says which.
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
import clump_templates  # noqa: E402
import flow_measures  # noqa: E402
import scene_kit  # noqa: E402
from scene_kit import O, SceneFailure  # noqa: E402

import numpy as np  # noqa: E402

SHAPES_DIR = os.path.join(os.path.dirname(os.path.abspath(sys.argv[0])), "shapes")


class Geometry:
    """Key points of the device, derived once from the parameters (m)."""

    def __init__(self, p, d_max):
        self.depth = p["depth_m"]
        self.width = p["hopper_width_m"]
        self.outlet = p["outlet_width_m"]
        self.angle = p["hopper_wall_angle_rad"]
        self.x_c = 0.0
        self.plane_length = p["plane_length_m"]
        self.plane_angle = p["plane_angle_rad"]
        if self.plane_length > 0:
            self.plane_top_x = self.x_c - self.outlet / 2 - 2 * d_max
            drop_to_floor = (p["drop_height_m"] + self.plane_length * math.sin(self.plane_angle)
                             + p["plane_foot_height_m"])
            self.plane_foot_x = self.plane_top_x + self.plane_length * math.cos(self.plane_angle)
            self.wall_x = self.plane_foot_x + p["wall_distance_m"]
        else:
            drop_to_floor = p["drop_height_m"]
            self.plane_top_x = self.plane_foot_x = None
            self.wall_x = None
        self.z_out = drop_to_floor
        self.bed_length = p["bed_length_m"]
        self.plane_top_z = self.z_out - p["drop_height_m"]
        self.plane_foot_z = p["plane_foot_height_m"] if self.plane_length > 0 else 0.0
        rise = (self.width - self.outlet) / 2 * math.tan(self.angle)
        self.z_funnel_top = self.z_out + rise
        self.z_top = self.z_funnel_top + p["top_height_m"]

    def hopper_half_width(self, z):
        """Inner half-width of the hopper at height z."""
        if self.angle <= 0 or z >= self.z_funnel_top:
            return self.width / 2
        return self.outlet / 2 + (z - self.z_out) / math.tan(self.angle)

    def bed_range(self):
        """x range of the bed whose surface gives the repose angle (one flank of a free heap)."""
        if self.wall_x is not None:
            return self.wall_x - self.bed_length, self.wall_x
        return self.x_c, self.x_c + self.bed_length

    def floor_ends(self):
        """x of the walls that close the floor: the end wall and a back wall half a bed beyond the bed.

        Without them a rock with no rolling resistance rolls away for ever.
        """
        lo, hi = self.bed_range()
        back = lo - max(0.5 * self.bed_length, self.width)
        if self.wall_x is not None:
            return [self.wall_x, min(back, self.x_c - self.width / 2)]
        return [min(back, self.x_c - self.width / 2), hi + max(0.5 * self.bed_length, self.width)]

    def fill_volume(self, z):
        """Volume of the hopper between the outlet and height z (m^3)."""
        zs = np.linspace(self.z_out, max(z, self.z_out), 200)
        return float(np.trapz([2 * self.hopper_half_width(h) for h in zs], zs) * self.depth)


def quad(a, b, c, d, mat):
    from yade import utils

    return [utils.facet([a, b, c], material=mat, wire=True), utils.facet([a, c, d], material=mat, wire=True)]


def build_walls(g, wall_mat, side_mat, z_high):
    """Facets of hopper, door, plane and plates; infinite walls for floor, sides and the end wall."""
    from yade import utils

    y0, y1 = 0.0, g.depth
    hw, ho = g.width / 2, g.outlet / 2
    facets = []
    for s in (-1, 1):  # funnel walls, flat bottom when the angle is 0, then the vertical top section
        xo, xw = g.x_c + s * ho, g.x_c + s * hw
        facets += quad((xo, y0, g.z_out), (xw, y0, g.z_funnel_top), (xw, y1, g.z_funnel_top), (xo, y1, g.z_out), wall_mat)
        facets += quad((xw, y0, g.z_funnel_top), (xw, y0, z_high), (xw, y1, z_high), (xw, y1, g.z_funnel_top), wall_mat)
    door = quad((g.x_c - ho, y0, g.z_out), (g.x_c + ho, y0, g.z_out), (g.x_c + ho, y1, g.z_out),
                (g.x_c - ho, y1, g.z_out), wall_mat)
    if g.plane_length > 0:
        facets += quad((g.plane_top_x, y0, g.plane_top_z), (g.plane_foot_x, y0, g.plane_foot_z),
                       (g.plane_foot_x, y1, g.plane_foot_z), (g.plane_top_x, y1, g.plane_top_z), wall_mat)
    O.bodies.append(facets)
    door_ids = O.bodies.append(door)
    O.bodies.append(utils.wall(0.0, axis=2, material=wall_mat))
    O.bodies.append(utils.wall(y0, axis=1, material=side_mat))
    O.bodies.append(utils.wall(y1, axis=1, material=side_mat))
    for x in g.floor_ends():  # the end wall, and walls that keep rocks rolling on the floor in the device
        O.bodies.append(utils.wall(x, axis=0, material=wall_mat))
    return door_ids


def fill_positions(g, n, spacing, rng):
    """Centres on a loose grid filling the hopper from the outlet up (no overlaps by construction)."""
    out = []
    z = g.z_out + spacing / 2
    ys = np.arange(spacing / 2, g.depth - spacing / 2 + 1e-12, spacing)
    if len(ys) == 0:
        raise SceneFailure("bad_params", "depth_m %.4g is smaller than one rock (%.4g m)" % (g.depth, spacing))
    while len(out) < n:
        half = g.hopper_half_width(z) - spacing / 2
        xs = np.arange(g.x_c - half, g.x_c + half + 1e-12, spacing) if half > 0 else []
        for x in xs:
            for y in ys:
                out.append((x, y, z))
        z += spacing
    jitter = rng.uniform(-0.05, 0.05, size=(n, 3)) * spacing
    return np.asarray(out[:n]) + jitter


def rock_layout(ctx, g, template):
    """Sizes (m), centres (m) and the grid spacing of the rocks before they are dropped."""
    p = ctx.params
    rng = np.random.default_rng(ctx.seed)
    n = p["clump_count"]
    d = p["size_m"] * rng.uniform(1 - p["size_spread"], 1 + p["size_spread"], n)
    rel = np.asarray(template["positions"])
    extent = 2 * max(np.linalg.norm(rel, axis=1) + np.asarray(template["radii"]))
    spacing = 1.02 * extent * d.max()
    return d, fill_positions(g, n, spacing, rng), spacing, rng


def pick_markers(g, centres):
    """Six rocks nearest six fixed start points: two columns (centre and quarter width) at three heights."""
    top = centres[:, 2].max()
    starts = [(g.x_c + dx * g.width / 4, g.depth / 2, g.z_out + f * (top - g.z_out))
              for dx in (0.0, 0.5) for f in (0.2, 0.5, 0.8)]
    chosen = []
    for s in starts:
        dist = np.linalg.norm(centres - np.asarray(s), axis=1)
        dist[chosen] = np.inf
        chosen.append(int(np.argmin(dist)))
    return chosen


def fill_density(g, rocks, member_ids, total_mass):
    """Bulk density of the settled fill when the door opens: its mass over the hopper volume below its surface.

    The surface is the median top of the rocks in the upper tenth of the fill,
    so a few loose rocks on top do not count as a layer.
    """
    tops = np.array([max(O.bodies[m].state.pos[2] + O.bodies[m].shape.radius for m in ms) for ms in member_ids])
    surface = float(np.median(np.sort(tops)[-max(1, len(tops) // 10):]))
    return total_mass / g.fill_volume(surface)


def engines(p, rock, wall, side, r_member):
    """Hertz-Mindlin with particle-particle and particle-wall restitution and friction set apart, rolling
    resistance when asked, no numerical damping in a flow (docs/yade_notes.md)."""
    from yade.wrapper import (Bo1_Facet_Aabb, Bo1_Sphere_Aabb, Bo1_Wall_Aabb, ForceResetter, Ig2_Facet_Sphere_ScGeom,
                              Ig2_Sphere_Sphere_ScGeom, Ig2_Wall_Sphere_ScGeom, InsertionSortCollider, InteractionLoop,
                              Ip2_FrictMat_FrictMat_MindlinPhys, Law2_ScGeom_MindlinPhys_Mindlin, MatchMaker,
                              NewtonIntegrator)

    mu = lambda key: math.atan(p[key])  # noqa: E731 - friction coefficient -> angle
    e_pp, e_pw = p["restitution"], p["wall_restitution"]
    pairs = lambda a, b: MatchMaker(matches=[(rock, rock, a), (rock, wall, b), (rock, side, b)])  # noqa: E731
    return [
        ForceResetter(),
        InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb(), Bo1_Wall_Aabb()], verletDist=0.2 * r_member),
        InteractionLoop(
            [Ig2_Sphere_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom(), Ig2_Wall_Sphere_ScGeom()],
            [Ip2_FrictMat_FrictMat_MindlinPhys(
                en=pairs(e_pp, e_pw), es=pairs(e_pp, e_pw),
                frictAngle=MatchMaker(matches=[(rock, rock, mu("friction_coefficient")),
                                               (rock, wall, mu("wall_friction_coefficient")),
                                               (rock, side, mu("side_wall_friction_coefficient"))]),
                eta=p["rolling_friction_coefficient"],
                krot=p["rolling_stiffness_factor"] * p["young_modulus_Pa"] * r_member ** 3)],
            [Law2_ScGeom_MindlinPhys_Mindlin(includeMoment=p["rolling_friction_coefficient"] > 0)],
        ),
        NewtonIntegrator(damping=0.0, gravity=(0, 0, -9.81)),
    ]


class FlowRun:
    """The device running: the door opens, the discharged mass is weighed, the rebound off the end wall and the
    marker rocks followed, until the rocks settle or time runs out."""

    def __init__(self, p, g, rocks, door_ids, member_ids, markers, d_max, box):
        self.p, self.g, self.rocks, self.door_ids, self.member_ids, self.markers = p, g, rocks, door_ids, member_ids, markers
        self.box_lo, self.box_hi = box
        self.masses = np.array([b.state.mass for b in rocks])
        self.total_mass = float(self.masses.sum())
        self.rebound = flow_measures.WallRebound(g.wall_x, 1.5 * d_max, p["rebound_window_s"]) \
            if g.wall_x is not None else None
        self.discharged = np.zeros(len(rocks), dtype=bool)
        self.below = g.z_out - 0.5 * d_max
        self.mass_series, self.marker_rows = [], []  # (time after the door opened, discharged mass); markers
        self.door_open, self.t_open, self.bulk_density = False, None, None
        self.end_reason, self.t_settled = "time_limit", float("nan")
        self.pos = None

    def run(self, sample_steps):
        from yade import utils

        p = self.p
        settle_ke = 0.5 * self.total_mass * p["settle_speed_m_s"] ** 2
        while O.time < p["max_time_s"]:
            scene_kit.advance(sample_steps)
            if not self.door_open and O.time >= p["door_open_time_s"]:
                self.open_door()
            self.pos = pos = np.array([[b.state.pos[0], b.state.pos[1], b.state.pos[2]] for b in self.rocks])
            self.check_inside(pos)
            if self.door_open:
                self.weigh(pos)
            for k, m in enumerate(self.markers):
                self.marker_rows.append((O.time, k, pos[m, 0], pos[m, 1], pos[m, 2]))
            if O.iter % 300 < sample_steps:
                scene_kit.check_health(self.box_lo, self.box_hi, p["max_speed_m_s"])
            if self.door_open and O.time - self.t_open > p["min_flow_time_s"] and utils.kineticEnergy() < settle_ke:
                self.end_reason, self.t_settled = "settled", O.time - self.t_open
                break
        if not self.door_open:
            raise SceneFailure("bad_params", "max_time_s ended the run before the door opened")

    def open_door(self):
        for i in self.door_ids:
            O.bodies.erase(i)
        self.door_open, self.t_open = True, O.time
        self.bulk_density = fill_density(self.g, self.rocks, self.member_ids, self.total_mass)

    def check_inside(self, pos):
        """A non-finite rock or one out of the device's box ends the run as exploded."""
        if not np.all(np.isfinite(pos)):
            raise SceneFailure("exploded", "a rock has a non-finite position at step %d" % O.iter)
        box_lo, box_hi = self.box_lo, self.box_hi
        outside = np.flatnonzero(np.any((pos < box_lo) | (pos > box_hi), axis=1))
        if len(outside):
            k = outside[0]
            raise SceneFailure("exploded", "rock %d left the device box %s-%s at step %d (t = %.3f s): "
                               "position %s, velocity %s" % (k, np.round(box_lo, 3).tolist(),
                                                             np.round(box_hi, 3).tolist(), O.iter, O.time,
                                                             np.round(pos[k], 3).tolist(),
                                                             [round(self.rocks[k].state.vel[j], 3) for j in range(3)]))

    def weigh(self, pos):
        """The rocks below the outlet are discharged: their mass, and the fresh ones' travel to the end wall."""
        self.discharged |= pos[:, 2] < self.below
        self.mass_series.append((O.time - self.t_open, float(self.masses[self.discharged].sum())))
        if self.rebound is not None:
            fresh = np.flatnonzero(self.discharged)
            self.rebound.update(fresh, pos[fresh, 0], O.time - self.t_open)


def simulate(ctx):
    from yade import utils
    from yade.wrapper import FrictMat

    p = ctx.params
    with ctx.timer("templates_s"):
        template = clump_templates.scene_template(p["shape_stl"], p["clump_spheres"], SHAPES_DIR)

    E, nu = p["young_modulus_Pa"], p["poisson_ratio"]
    rock = O.materials.append(FrictMat(young=E, poisson=nu, density=p["density_kg_m3"],
                                       frictionAngle=math.atan(p["friction_coefficient"])))
    wall = O.materials.append(scene_kit.machine_material(E, nu, p["wall_friction_coefficient"]))
    side = O.materials.append(scene_kit.machine_material(E, nu, p["side_wall_friction_coefficient"]))
    d_max = p["size_m"] * (1 + p["size_spread"])
    g = Geometry(p, d_max)
    with ctx.timer("build_s"):
        sizes, centres0, spacing, rng = rock_layout(ctx, g, template)
        z_high = max(g.z_top, centres0[:, 2].max() + spacing)
        door_ids = build_walls(g, O.materials[wall], O.materials[side], z_high)
        rock_ids, member_ids = clump_templates.add_clumps(template, sizes, centres0, rng, O.materials[rock])
    rocks = [O.bodies[i] for i in rock_ids]
    markers = pick_markers(g, centres0)
    O.engines = engines(p, rock, wall, side, float(np.min(template["radii"])) * p["size_m"])
    O.dt = p["timestep_safety"] * utils.PWaveTimeStep()

    margin = 4 * spacing
    ends = g.floor_ends()
    box = ((min(ends) - margin, -margin, -margin), (max(ends) + margin, g.depth + margin, z_high + margin))
    run = FlowRun(p, g, rocks, door_ids, member_ids, markers, d_max, box)
    sample_steps = max(1, int(round(p["sample_interval_s"] / O.dt)))
    with ctx.timer("stepping_s"):
        run.run(sample_steps)
    return respond(ctx, run, template, sizes, d_max, sample_steps)


def respond(ctx, run, template, sizes, d_max, sample_steps):
    """The mass flow in its window, the repose angle of the bed, the rebound, and the series."""
    p, g, pos, masses = run.p, run.g, run.pos, run.masses
    fraction = float(masses[run.discharged].sum() / run.total_mass)
    if fraction < p["min_discharged_fraction"]:
        raise SceneFailure("clogged", "the outlet clogged: %.1f %% of the mass left the hopper (%s at t = %.3f s); "
                           "widen the outlet (now %.1f largest rocks wide)" % (100 * fraction, run.end_reason, O.time,
                                                                                 g.outlet / d_max),
                           {"discharged_fraction": fraction})
    t_series = np.array([t for t, _ in run.mass_series])
    m_series = np.array([m for _, m in run.mass_series])
    rate, w0, w1 = flow_measures.mass_flow_rate(t_series, m_series, p["flow_window_low"], p["flow_window_high"])
    # the bed: rocks that left the hopper and lie in the bed's x range
    bed_lo, bed_hi = g.bed_range()
    top = np.array([max(O.bodies[m].state.pos[2] + O.bodies[m].shape.radius for m in ms) for ms in run.member_ids])
    in_bed = run.discharged & (pos[:, 0] > bed_lo) & (pos[:, 0] < bed_hi)
    xs, hs = flow_measures.surface_profile(pos[in_bed, 0], top[in_bed], bed_lo, bed_hi, p["surface_bin_m"])
    angle, fit = flow_measures.repose_sigmoid(xs, hs)
    ctx.add_series("discharge", ["time_s", "discharged_mass_kg"], run.mass_series)
    ctx.add_series("markers", ["time_s", "marker", "x_m", "y_m", "z_m"], run.marker_rows)
    ctx.add_series("bed_surface", ["x_m", "surface_height_m"], list(zip(xs.tolist(), hs.tolist())))
    ctx.add_series("final_state", ["x_m", "y_m", "z_m", "size_m"],
                   [(float(a), float(b), float(c), float(di)) for (a, b, c), di in zip(pos, sizes)])
    rebound = run.rebound
    responses = {
        "mass_flow_kg_s": rate,
        "repose_angle_rad": angle,
        "repose_angle_linear_rad": flow_measures.repose_linear(xs, hs),
        "discharged_mass_kg": float(masses[run.discharged].sum()),
        "discharged_fraction": fraction,
        "time_to_settle_s": run.t_settled,
        "settled": 1.0 if run.end_reason == "settled" else 0.0,
        "rebound_distance_m": rebound.median_distance(int(p["rebound_sample"])) if rebound else float("nan"),
        "bulk_density_kg_m3": run.bulk_density,
        "total_mass_kg": run.total_mass,
        "clump_count": float(len(run.rocks)),
        "sphere_count": float(len(run.rocks) * len(template["radii"])),
        "simulated_time_s": float(O.time),
    }
    return {"responses": responses, "diagnostics": {
        "end_reason": run.end_reason, "flow_window_s": [w0, w1], "sigmoid_fit": fit, "door_open_time_s": run.t_open,
        "template": template, "rocks_at_wall": len(rebound.arrived) if rebound else 0, "sample_steps": sample_steps,
        "geometry_m": {"outlet_z": g.z_out, "hopper_top_z": g.z_top, "plane_foot_x": g.plane_foot_x,
                       "plane_foot_z": g.plane_foot_z, "wall_x": g.wall_x, "bed_range": [bed_lo, bed_hi]}}}


if __name__ == "__main__":
    scene_kit.main(simulate)
