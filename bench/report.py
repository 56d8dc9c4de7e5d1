#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Turns the JSON written by bench/compare_embree into the Markdown tables of docs/benchmarks.md.

Usage: bench/report.py RESULTS.json > RESULTS.md
Ratios are tritrace / Embree: above 1 means tritrace is faster (for build time and memory,
below 1 means tritrace is faster / smaller).
"""
import json
import math
import sys


def geomean(xs):
    xs = [x for x in xs if x > 0]
    return math.exp(sum(math.log(x) for x in xs) / len(xs)) if xs else float("nan")


def main(path):
    runs = json.load(open(path))
    sets = ["primary", "diffuse", "shadow"]
    threads = sorted({int(k.split("_")[1]) for r in runs for s in sets for k in r[s] if k.startswith("threads_")})
    out = []
    paths = sorted({r.get("simd_path", "?") for r in runs})
    isas = sorted({r.get("embree_isa", "default") for r in runs})
    out.append(f"tritrace SIMD path: {', '.join(paths)}; Embree ISA: {', '.join(isas)}.\n")
    for th in threads:
        out.append(f"### {th} thread{'s' if th > 1 else ''}: Mrays/s (tritrace single-ray API / batch API vs Embree)\n")
        robust = any(r[s][f"threads_{th}"].get("embree_single_robust", 0) > 0 for r in runs for s in sets)
        head = "| scene | triangles | set | tritrace single | Embree `rtc*1` | ratio |"
        rule = "|---|---:|---|---:|---:|---:|"
        if robust:
            head += " Embree robust `rtc*1` | ratio |"
            rule += "---:|---:|"
        out.append(head + " tritrace batch | Embree best | mode | ratio |")
        out.append(rule + "---:|---:|---|---:|")
        single_ratios, batch_ratios, robust_ratios = [], [], []
        for r in runs:
            for s in sets:
                t = r[s][f"threads_{th}"]
                rs = t["tritrace_single"] / t["embree_single"]
                rb = t["tritrace_batch"] / t["embree_best"]
                single_ratios.append(rs)
                batch_ratios.append(rb)
                row = (f"| {r['scene']} | {r['triangles']:,} | {s} | {t['tritrace_single']:.2f} | "
                       f"{t['embree_single']:.2f} | {rs:.2f} |")
                if robust:
                    rr = t["tritrace_single"] / t["embree_single_robust"]
                    robust_ratios.append(rr)
                    row += f" {t['embree_single_robust']:.2f} | {rr:.2f} |"
                out.append(row + f" {t['tritrace_batch']:.2f} | {t['embree_best']:.2f} | "
                           f"{t['embree_best_mode']} | {rb:.2f} |")
        line = (f"\nGeometric mean of the ratios: single-ray **{geomean(single_ratios):.2f}**, "
                f"batch vs Embree's best mode **{geomean(batch_ratios):.2f}**; "
                f"single-ray sets at or above Embree: {sum(x >= 1 for x in single_ratios)} of {len(single_ratios)}")
        if robust:
            line += (f"; single-ray vs Embree's robust (watertight) mode **{geomean(robust_ratios):.2f}**, "
                     f"{sum(x >= 1 for x in robust_ratios)} of {len(robust_ratios)} at or above")
        out.append(line + ".\n")
    out.append("### Build time (largest thread count) and memory\n")
    out.append("| scene | triangles | tritrace build ms | Embree build ms (MEDIUM) | ratio | tritrace bytes/tri | Embree bytes/tri | ratio |")
    out.append("|---|---:|---:|---:|---:|---:|---:|---:|")
    for r in runs:
        b, m = r["build_ms"], r["bytes_per_triangle"]
        out.append(f"| {r['scene']} | {r['triangles']:,} | {b['tritrace']:.1f} | {b['embree']:.1f} | "
                   f"{b['tritrace'] / b['embree']:.2f} | {m['tritrace']:.1f} | {m['embree']:.1f} | "
                   f"{m['tritrace'] / m['embree']:.2f} |")
    out.append("\nAgreement before timing (fraction of rays where hit/miss or t differ beyond 1e-3 relative):")
    out.append(", ".join(f"{r['scene']} " + "/".join(f"{r[s]['disagreement']:.1e}" for s in sets) for r in runs) + ".")
    print("\n".join(out))


if __name__ == "__main__":
    main(sys.argv[1])
