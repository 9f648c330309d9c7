"""A scene that misbehaves on request, to inject faults into the orchestration.

It runs in Debian's python3 through the real scene_kit (copied beside it by the
tests) but simulates nothing, so YADE is imported only by mode 4 (a NaN body): ``mode`` picks the fault; ``noise_m2`` adds a
seeded normal scatter to y (a stand-in for the seed scatter of a packing), ``offset_m2`` a second
factor y depends on (y = x^2 + offset).  Not a physics test.
"""
import os
import random
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))  # the yade launcher sets __file__ to itself
import scene_kit  # noqa: E402
from scene_kit import SceneFailure  # noqa: E402


def simulate(ctx):
    mode = int(ctx.params["mode"])
    x = ctx.params["x"]
    if mode == 1:
        raise RuntimeError("injected scene error")
    if mode == 2:
        os.abort()  # SIGABRT, like a failed C++ assertion
    if mode == 3:
        # a grandchild that must die with the run; its pid is left for the test to look up
        os.system("sleep 600 & echo $! > %s" % os.path.join(ctx.run_dir, "grandchild.pid"))
        time.sleep(600)
    if mode == 4:  # the only mode that needs YADE
        from yade import utils

        O = scene_kit.O
        O.bodies.append(utils.sphere((0, 0, 0), 0.01))
        O.bodies[0].state.vel = (float("nan"), 0, 0)
        scene_kit.check_health((-1, -1, -1), (1, 1, 1), 100.0)
    if mode == 5:
        with open(os.path.join(ctx.run_dir, "result.json"), "w") as f:
            f.write('{"status": "ok", "respon')
        os._exit(0)
    if mode == 6:
        raise SceneFailure("no_breakage", "injected: the specimen never failed")
    if mode == 7 and x > 0:
        raise SceneFailure("exploded", "injected: blew up at x > 0")
    time.sleep(ctx.params["sleep_s"])
    noise = ctx.params.get("noise_m2", 0.0) * random.Random("%d:%r" % (ctx.seed, x)).gauss(0.0, 1.0)
    return {"responses": {"y": x * x + ctx.params.get("offset_m2", 0.0) + noise}, "diagnostics": {}}


if __name__ == "__main__":
    scene_kit.main(simulate)
