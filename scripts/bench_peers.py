#!/usr/bin/env python3
"""ductile against MuJoCo's flex on the same cantilevers, in one run, pinned to one CPU.

The workload: a 1.0 x 0.1 x 0.1 m cantilever clamped at x = 0 (the vertices with x < 1 mm),
under gravity, E = 1 MPa, nu = 0.3, rho = 1000 kg/m^3, no damping, h = 1 ms, from rest, in hex
cells of 6 tets: r1 30x3x3 (1,620 tets), r2 60x6x6 (12,960), r3 90x9x9 (43,740). ductile runs
it with `ductile simulate` (implicit Euler, CG to a relative residual of 1e-6) and writes its
first frame; MuJoCo gets the very same vertices and tets from that frame as a `direct` flexcomp
(the same E, nu, mass, gravity, h and pinned vertices; integrator `discrete`, the one MuJoCo
4 integrates flex elasticity with; no contacts). Both run on the CPU given by --cpu, one
thread; ductile also runs on every CPU with --threads 2 (unpinned). Prints per size the
median ms per step with the spread p10-p90 of MuJoCo's steps and of ductile's repeated runs, the
ratios, and each one's tip deflection at the end (a check that both simulate the same beam).

Run through scripts/bench-peers, which installs mujoco==4.0.1 in .venv.
"""
import argparse
import os
import re
import subprocess
import tempfile
import time

import mujoco
import numpy as np

SIZES = {"r1": ((30, 3, 3), 1000), "r2": ((60, 6, 6), 300), "r3": ((90, 9, 9), 300)}
ORIGIN = (0.0, -0.05, 0.5)


def read_vtu(path):
    """The points and tets of an ASCII .vtu frame written by `ductile simulate`."""
    text = open(path).read()

    def array(name):
        m = re.search(r'Name="%s"[^>]*>(.*?)</DataArray>' % name, text, re.S)
        if not m:
            raise SystemExit(f"{path}: no DataArray {name}")
        return np.array(m.group(1).split(), dtype=float)

    return array("Points").reshape(-1, 3), array("connectivity").astype(int).reshape(-1, 4)


def run_ductile(node, cells, steps, threads, cpu, out):
    cmd = [node, "simulate", "--threads", str(threads), "--steps", str(steps), "--every", str(steps),
           "--out", out,
           "-p", "mesh.box_size:=[1.0,0.1,0.1]",
           "-p", "mesh.box_cells:=[%d,%d,%d]" % cells,
           "-p", "mesh.box_origin:=[%r,%r,%r]" % ORIGIN,
           "-p", "mesh.fixed_box_min:=[-0.001,-1.0,-1.0]",
           "-p", "mesh.fixed_box_max:=[0.001,1.0,2.0]",
           "-p", "damping.mass:=0.0", "-p", "damping.stiffness:=0.0",
           "-p", "solver.time_step:=0.001", "-p", "solver.cg_tolerance:=1e-6",
           "-p", "solver.cg_max_iterations:=1000"]
    if cpu is not None:
        cmd = ["taskset", "-c", str(cpu)] + cmd
    report = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    median = float(re.search(r"median step time\s+([0-9.e+-]+) ms", report).group(1))
    iterations = float(re.search(r"CG iterations/step\s+([0-9.e+-]+)", report).group(1))
    return median, iterations


def run_mujoco(points, tets, steps, cpu):
    """MuJoCo's step times [ms], tip deflection [m] and element count. Runs in a
    temporary directory, where MuJoCo writes its MUJOCO_LOG.TXT."""
    affinity = os.sched_getaffinity(0)
    cwd = os.getcwd()
    os.sched_setaffinity(0, {cpu})
    pins = [i for i, p in enumerate(points) if p[0] < 1e-3]
    a, b, c, d = (points[tets[:, k]] for k in range(4))
    volume = np.abs(np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a))).sum() / 6.0
    xml = f"""<mujoco>
 <option timestep="0.001" gravity="0 0 -9.81" integrator="discrete"/>
 <worldbody>
  <flexcomp name="beam" type="direct" dim="3" radius="0.001" mass="{float(1000.0 * volume)!r}"
     point="{' '.join('%.17g' % v for v in points.ravel())}"
     element="{' '.join(str(v) for v in tets.ravel())}">
   <elasticity young="1e6" poisson="0.3" damping="0"/>
   <contact contype="0" conaffinity="0" selfcollide="none"/>
   <pin id="{' '.join(map(str, pins))}"/>
  </flexcomp>
 </worldbody>
</mujoco>"""
    with tempfile.TemporaryDirectory() as log:
        os.chdir(log)
        try:
            model = mujoco.MjModel.from_xml_string(xml)
            data = mujoco.MjData(model)
            times = np.empty(steps)
            for i in range(steps):
                t = time.perf_counter()
                mujoco.mj_step(model, data)
                times[i] = time.perf_counter() - t
        finally:
            os.chdir(cwd)
            os.sched_setaffinity(0, affinity)
    tip = np.where(points[:, 0] > 1.0 - 1e-9)[0]
    deflection = points[tip, 2].mean() - data.flexvert_xpos[tip, 2].mean()
    return times * 1e3, deflection, model.nflexelem


def spread(values):
    return np.median(values), np.percentile(values, 10), np.percentile(values, 90)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--node", required=True, help="the ductile binary")
    parser.add_argument("--cpu", type=int, default=0, help="the CPU both are pinned to")
    parser.add_argument("--sizes", default="r1,r2,r3")
    parser.add_argument("--repeats", type=int, default=5, help="ductile runs per size")
    args = parser.parse_args()
    print(f"{os.uname().machine}, {os.cpu_count()} CPUs, {time.strftime('%Y-%m-%d')}; "
          f"mujoco {mujoco.__version__}; pinned to CPU {args.cpu}")
    header = "| size | tets | steps | ductile 1 thread (ms) | ductile 2 threads | MuJoCo (ms) | MuJoCo / ductile | CG it. | tip deflection ductile / MuJoCo |"
    print(header)
    print("|---" * 9 + "|")
    for name in args.sizes.split(","):
        cells, steps = SIZES[name]
        with tempfile.TemporaryDirectory() as out:
            one = [run_ductile(args.node, cells, steps, 1, args.cpu, out) for _ in range(args.repeats)]
            two = [run_ductile(args.node, cells, steps, 2, None, out)[0] for _ in range(args.repeats)]
            frames = sorted(f for f in os.listdir(out) if f.endswith(".vtu"))
            points, tets = read_vtu(os.path.join(out, frames[0]))
            moved, _ = read_vtu(os.path.join(out, frames[-1]))
        tip = np.where(points[:, 0] > 1.0 - 1e-9)[0]
        ours = points[tip, 2].mean() - moved[tip, 2].mean()
        mj, theirs, elements = run_mujoco(points, tets, steps, args.cpu)
        assert elements == len(tets)
        d1, d1lo, d1hi = spread([m for m, _ in one])
        d2, d2lo, d2hi = spread(two)
        m, mlo, mhi = spread(mj)
        print(f"| {name} | {len(tets):,} | {steps} | {d1:.3f} ({d1lo:.3f}–{d1hi:.3f}) | "
              f"{d2:.3f} ({d2lo:.3f}–{d2hi:.3f}) | {m:.3f} ({mlo:.3f}–{mhi:.3f}) | {m / d1:.1f}× | "
              f"{np.median([i for _, i in one]):.1f} | {ours * 1e3:.2f} / {theirs * 1e3:.2f} mm |", flush=True)


main()
