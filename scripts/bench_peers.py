#!/usr/bin/env python3
"""ductile against MuJoCo's flex on the same cantilevers, in one run, pinned to one CPU.

The workload: a 1.0 x 0.1 x 0.1 m cantilever clamped at x = 0 (the vertices with x < 1 mm),
under gravity, E = 1 MPa, nu = 0.3, rho = 1000 kg/m^3, no damping, from rest, in hex cells of 6
tets: r1 30x3x3 (1,620 tets), r2 60x6x6 (12,960), r3 90x9x9 (43,740). ductile runs it with
`ductile simulate` (implicit Euler at its default CG tolerance) and writes its frames; MuJoCo
gets the very same vertices and tets from ductile's first frame as a `direct` flexcomp (the
same E, nu, mass, gravity, h and pinned vertices; integrator `discrete`, the one MuJoCo 4
integrates flex elasticity with; no contacts). Both run on the CPU given by --cpu, one thread;
ductile also runs on every CPU with --threads 2 (unpinned).

Speed: per size, at h = 1 ms, the median ms per step with the spread p10-p90 of MuJoCo's steps
and of ductile's repeated runs, and the ratio.

Accuracy: each simulates 1 s, its tip (the mean z of the vertices at x = 1 m) sampled every
5 ms, against a reference: ductile on the same mesh at h = 0.1 ms with CG 1e-10. Printed: the
largest tip error over the second relative to the reference's peak deflection, and the
first-mode period (twice the time of the tip's first lowest point; it starts at rest at the top
of its swing); ductile's static sag (`ductile static`) beside the reference's swing.

Real-time capacity: per simulator and size, the largest of the time steps 1, 2.5 and 5 ms at which
the tip error stays within 1%, and whether a step at it takes no longer than the step itself
(the largest size that does is the simulator's capacity).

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

SIZES = {"r1": (30, 3, 3), "r2": (60, 6, 6), "r3": (90, 9, 9)}
ORIGIN = (0.0, -0.05, 0.5)
SAMPLE = 0.005
DURATION = 1.0
STEPS = (0.001, 0.0025, 0.005)  # each divides SAMPLE


def read_vtu(path):
    """The points and tets of an ASCII .vtu frame written by `ductile simulate`."""
    text = open(path).read()

    def array(name):
        m = re.search(r'Name="%s"[^>]*>(.*?)</DataArray>' % name, text, re.S)
        if not m:
            raise SystemExit(f"{path}: no DataArray {name}")
        return np.array(m.group(1).split(), dtype=float)

    return array("Points").reshape(-1, 3), array("connectivity").astype(int).reshape(-1, 4)


def beam_args(cells):
    return ["-p", "mesh.box_size:=[1.0,0.1,0.1]",
            "-p", "mesh.box_cells:=[%d,%d,%d]" % cells,
            "-p", "mesh.box_origin:=[%r,%r,%r]" % ORIGIN,
            "-p", "mesh.fixed_box_min:=[-0.001,-1.0,-1.0]",
            "-p", "mesh.fixed_box_max:=[0.001,1.0,2.0]",
            "-p", "damping.mass:=0.0", "-p", "damping.stiffness:=0.0",
            "-p", "solver.cg_max_iterations:=10000"]


def run_ductile(node, cells, h, steps, threads, cpu, out, every=None, extra=()):
    """`ductile simulate`: (median ms per step, CG iterations per step)."""
    cmd = [node, "simulate", "--threads", str(threads), "--steps", str(steps),
           "--every", str(every or steps), "--out", out, "-p", "solver.time_step:=%r" % h]
    cmd += beam_args(cells) + list(extra)
    if cpu is not None:
        cmd = ["taskset", "-c", str(cpu)] + cmd
    report = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    median = float(re.search(r"median step time\s+([0-9.e+-]+) ms", report).group(1))
    iterations = float(re.search(r"CG iterations/step\s+([0-9.e+-]+)", report).group(1))
    return median, iterations


def ductile_tip(node, cells, h, tolerance=None):
    """ductile's tip z every SAMPLE over DURATION (and the rest mesh), at h."""
    every = int(round(SAMPLE / h))
    assert abs(every * h - SAMPLE) < 1e-9, f"h = {h} s does not divide {SAMPLE} s"
    steps = int(round(DURATION / h))
    extra = ["-p", "solver.cg_tolerance:=%r" % tolerance] if tolerance else []
    with tempfile.TemporaryDirectory() as out:
        run_ductile(node, cells, h, steps, 1, None, out, every=every, extra=extra)
        frames = sorted(f for f in os.listdir(out) if f.startswith("frame_") and f.endswith(".vtu"))
        points, tets = read_vtu(os.path.join(out, frames[0]))
        tip = np.where(points[:, 0] > 1.0 - 1e-9)[0]
        z = [read_vtu(os.path.join(out, f))[0][tip, 2].mean() for f in frames[1:]]
    return np.array(z), points, tets


def ductile_sag(node, cells, z0, tip):
    """The tip's static sag under gravity (`ductile static`, nonlinear statics)."""
    with tempfile.TemporaryDirectory() as out:
        path = os.path.join(out, "static.vtu")
        subprocess.run([node, "static", "--threads", "1", "--out", path] + beam_args(cells),
                       check=True, capture_output=True)
        points, _ = read_vtu(path)
    return z0 - points[tip, 2].mean()


def mujoco_model(points, tets, h):
    pins = [i for i, p in enumerate(points) if p[0] < 1e-3]
    a, b, c, d = (points[tets[:, k]] for k in range(4))
    volume = np.abs(np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a))).sum() / 6.0
    return f"""<mujoco>
 <option timestep="{h!r}" gravity="0 0 -9.81" integrator="discrete"/>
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


def run_mujoco(points, tets, h, steps, cpu):
    """MuJoCo's step times [ms], its tip z every SAMPLE, and its element count. Runs in a
    temporary directory, where MuJoCo writes its MUJOCO_LOG.TXT."""
    affinity = os.sched_getaffinity(0)
    cwd = os.getcwd()
    os.sched_setaffinity(0, {cpu})
    tip = np.where(points[:, 0] > 1.0 - 1e-9)[0]
    every = int(round(SAMPLE / h))
    with tempfile.TemporaryDirectory() as log:
        os.chdir(log)
        try:
            model = mujoco.MjModel.from_xml_string(mujoco_model(points, tets, h))
            data = mujoco.MjData(model)
            times = np.empty(steps)
            z = []
            for i in range(steps):
                t = time.perf_counter()
                mujoco.mj_step(model, data)
                times[i] = time.perf_counter() - t
                if (i + 1) % every == 0:
                    z.append(data.flexvert_xpos[tip, 2].mean())
        finally:
            os.chdir(cwd)
            os.sched_setaffinity(0, affinity)
    return times * 1e3, np.array(z), model.nflexelem


def period(z):
    """Twice the time of the first lowest point (a parabola through it and its neighbours)."""
    for k in range(1, len(z) - 1):
        if z[k] <= z[k - 1] and z[k] < z[k + 1]:
            a, b, c = z[k - 1], z[k], z[k + 1]
            return 2.0 * (k + 1 + 0.5 * (a - c) / (a - 2 * b + c)) * SAMPLE
    return float("nan")


def tip_error(z, reference, peak):
    n = min(len(z), len(reference))
    if n == 0 or not np.all(np.isfinite(z[:n])):
        return float("inf")
    return float(np.max(np.abs(z[:n] - reference[:n])) / peak)


def spread(values):
    return np.median(values), np.percentile(values, 10), np.percentile(values, 90)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--node", required=True, help="the ductile binary")
    parser.add_argument("--cpu", type=int, default=0, help="the CPU both are pinned to")
    parser.add_argument("--sizes", default="r1,r2,r3")
    parser.add_argument("--repeats", type=int, default=5, help="ductile runs per size")
    parser.add_argument("--speed-steps", type=int, default=300, help="steps of each timed run")
    args = parser.parse_args()
    print(f"{os.uname().machine}, {os.cpu_count()} CPUs, {time.strftime('%Y-%m-%d %H:%M')}; "
          f"mujoco {mujoco.__version__}; pinned to CPU {args.cpu}")
    speed, accuracy, capacity = [], [], []
    for name in args.sizes.split(","):
        cells = SIZES[name]
        reference, points, tets = ductile_tip(args.node, cells, 1e-4, tolerance=1e-10)
        tip = np.where(points[:, 0] > 1.0 - 1e-9)[0]
        z0 = points[tip, 2].mean()
        peak = float(np.max(z0 - reference))
        sag = ductile_sag(args.node, cells, z0, tip)
        steps = args.speed_steps
        with tempfile.TemporaryDirectory() as out:
            one = [run_ductile(args.node, cells, 1e-3, steps, 1, args.cpu, out) for _ in range(args.repeats)]
            two = [run_ductile(args.node, cells, 1e-3, steps, 2, None, out)[0] for _ in range(args.repeats)]
        mj, _, elements = run_mujoco(points, tets, 1e-3, steps, args.cpu)
        assert elements == len(tets)
        d1, d1lo, d1hi = spread([m for m, _ in one])
        d2, d2lo, d2hi = spread(two)
        m, mlo, mhi = spread(mj)
        speed.append(f"| {name} | {len(tets):,} | {d1:.3f} ({d1lo:.3f}–{d1hi:.3f}) | {d2:.3f} ({d2lo:.3f}–{d2hi:.3f}) | "
                     f"{m:.3f} ({mlo:.3f}–{mhi:.3f}) | {m / d1:.1f}× | {np.median([i for _, i in one]):.1f} |")
        print(speed[-1], flush=True)
        # Accuracy and real-time capacity at each time step: ductile (one thread, pinned) and
        # MuJoCo, 1 s each.
        best = {"ductile": None, "MuJoCo": None}
        for h in STEPS:
            z, _, _ = ductile_tip(args.node, cells, h)
            with tempfile.TemporaryDirectory() as out:
                dt, _ = run_ductile(args.node, cells, h, min(steps, int(round(DURATION / h))), 1, args.cpu, out)
            mt, mz, _ = run_mujoco(points, tets, h, int(round(DURATION / h)), args.cpu)
            for who, zz, ms in (("ductile", z, dt), ("MuJoCo", mz, float(np.median(mt)))):
                e = tip_error(zz, reference, peak)
                accuracy.append(f"| {name} | {h * 1e3:g} | {who} | {100 * e:.3f}% | {period(zz):.4f} "
                                f"(reference {period(reference):.4f}) | {ms:.3f} | {ms / (h * 1e3):.2f} |")
                print(accuracy[-1], flush=True)
                if e <= 0.01:
                    best[who] = (h, ms)
        for who, b in best.items():
            if b is None:
                capacity.append(f"| {name} | {len(tets):,} | {who} | none within 1% | | |")
            else:
                h, ms = b
                capacity.append(f"| {name} | {len(tets):,} | {who} | {h * 1e3:g} ms | {ms:.3f} | "
                                f"{'yes' if ms <= h * 1e3 else 'no'} ({h * 1e3 / ms:.2f}× real time) |")
        print(f"  {name}: reference peak deflection {peak * 1e3:.1f} mm, period {period(reference):.4f} s; "
              f"ductile static sag {sag * 1e3:.1f} mm", flush=True)
    print("\n| size | tets | ductile 1 thread (ms) | ductile 2 threads (ms) | MuJoCo (ms) | MuJoCo / ductile | CG it. |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    print("\n".join(speed))
    print("\n| size | h (ms) | simulator | tip error over 1 s | first-mode period (s) | ms/step | step / h |")
    print("|---|---:|---|---:|---:|---:|---:|")
    print("\n".join(accuracy))
    print("\n| size | tets | simulator | largest h within 1% | ms/step there | real time? |")
    print("|---|---:|---|---:|---:|---|")
    print("\n".join(capacity))


main()
