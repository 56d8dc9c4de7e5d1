#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""tritrace's path tracer against Blender's Cycles (CPU) on the same OBJ scene, at equal sample
counts, and tritrace's time to 1% relative error. One command:

    bench/compare_cycles.py [--build build] [--size 256] [--spp 16,64,256] [--threads 2]

Needs Debian's `blender` (scripts/install-deps.sh --bench installs it). Prints a Markdown
table and writes JSON with --json FILE. Both renderers trace the same triangles with the same
camera, diffuse materials and emitters from the MTL, the same bounce limit and no denoising;
wall time is the render alone (scene loading and BVH building excluded, reported apart).
"""
import argparse
import datetime
import json
import pathlib
import platform
import re
import shutil
import struct
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENES = {
    # name: (OBJ for Cycles, tritrace scene file, eye, target, fov)
    "cornell": (ROOT / "examples/cornell/cornell_box.obj", ROOT / "examples/cornell/cornell.json",
                [2.75, 2.75, 13.2], [2.75, 2.75, 0], 30),
}


def read_pfm(path):
    data = path.read_bytes()
    header, rest = data.split(b"\n", 1)
    dims, rest = rest.split(b"\n", 1)
    scale, pixels = rest.split(b"\n", 1)
    w, h = map(int, dims.split())
    vals = struct.unpack("<%df" % (w * h * 3), pixels[: w * h * 12])
    return w, h, vals


def luminance_values(vals):
    return [0.2126 * vals[i] + 0.7152 * vals[i + 1] + 0.0722 * vals[i + 2] for i in range(0, len(vals), 3)]


def rel_error(img, ref):
    """Mean absolute error over the mean of the reference, the visible light left out."""
    pairs = [(a, b) for a, b in zip(img, ref) if b < 1.5]
    return sum(abs(a - b) for a, b in pairs) / max(1e-9, sum(b for _, b in pairs))


def tritrace(cli, scene, out, size, spp, threads, seed=0):
    r = subprocess.run([str(cli), "render", str(scene), "-o", str(out), "--width", str(size), "--height",
                        str(size), "--spp", str(spp), "--threads", str(threads), "--seed", str(seed), "-q"],
                       check=True, capture_output=True, text=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def cycles(obj, out, size, spp, depth, threads, eye, target, fov):
    r = subprocess.run(["blender", "-b", "--factory-startup", "--python", str(ROOT / "bench/cycles_scene.py"), "--",
                        str(obj), str(out), str(size), str(size), str(spp), str(depth), str(threads), json.dumps(eye),
                        json.dumps(target), str(fov)], check=True, capture_output=True, text=True)
    m = re.search(r"CYCLES_RENDER_SECONDS ([0-9.]+)", r.stdout)
    if not m:
        raise RuntimeError("Cycles did not report a render time:\n" + r.stdout[-2000:])
    v = re.search(r"Blender (\d+\.\d+\.\d+)", r.stdout)
    return float(m.group(1)), v.group(1) if v else "?"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", default=str(ROOT / "build"))
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--spp", default="16,64,256")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--reference-spp", type=int, default=4096)
    ap.add_argument("--json")
    a = ap.parse_args()
    cli = pathlib.Path(a.build) / "tritrace"
    if not shutil.which("blender"):
        sys.exit("compare_cycles: blender is not installed (scripts/install-deps.sh --bench)")
    spps = [int(s) for s in a.spp.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        for name, (obj, scene, eye, target, fov) in SCENES.items():
            ref_path = tmp / f"{name}_ref.pfm"
            tritrace(cli, scene, ref_path, a.size, a.reference_spp, a.threads, seed=99)
            ref = luminance_values(read_pfm(ref_path)[2])
            for spp in spps:
                t = tritrace(cli, scene, tmp / f"{name}_{spp}.pfm", a.size, spp, a.threads)
                err = rel_error(luminance_values(read_pfm(tmp / f"{name}_{spp}.pfm")[2]), ref)
                secs = t["render_ms"] / 1e3
                cyc, version = cycles(obj, tmp / f"{name}_{spp}_cycles.png", a.size, spp, 8, a.threads, eye, target, fov)
                rows.append({"scene": name, "size": a.size, "spp": spp, "tritrace_s": round(secs, 3),
                             "cycles_s": round(cyc, 3), "speedup": round(cyc / secs, 2),
                             "tritrace_msamples_per_s": round(t["msamples_per_s"], 3),
                             "tritrace_mpaths_rays_per_s": round(t["mrays_per_s"], 2),
                             "rel_error": round(err, 4),
                             # error falls as 1/sqrt(samples): time to reach 1%
                             "tritrace_s_to_1pct": round(secs * (err / 0.01) ** 2, 2),
                             "blender": version})
                print(json.dumps(rows[-1]), file=sys.stderr)
    cpu = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    print(f"tritrace vs Cycles {rows[0]['blender'] if rows else ''} (CPU), {datetime.date.today()}, {cpu}, "
          f"{a.threads} threads, {a.size}x{a.size}, max 8 bounces, no denoising")
    print()
    print("| scene | spp | tritrace s | Cycles s | Cycles / tritrace | tritrace Msamples/s | rel. error | tritrace s to 1% |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['scene']} | {r['spp']} | {r['tritrace_s']} | {r['cycles_s']} | {r['speedup']}x | "
              f"{r['tritrace_msamples_per_s']} | {100 * r['rel_error']:.2f}% | {r['tritrace_s_to_1pct']} |")
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps({"date": str(datetime.date.today()), "cpu": cpu,
                                                    "machine": platform.machine(), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
