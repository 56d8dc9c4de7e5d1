#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Re-renders the golden images under tests/golden with a built `tritrace`.

Goldens change only through this script, and the change is reviewed like code: look at the
old and new images before committing. Usage: tools/update_goldens.py [BUILD_DIR]
"""
import pathlib
import subprocess
import sys

root = pathlib.Path(__file__).resolve().parent.parent
build = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else root / "build")
cli = build / "tritrace"
goldens = [
    # (output, arguments) -- keep in step with tests/cli/cli_test.cpp
    ("bunny_headlight_128.pfm", ["render", str(root / "examples/bunny.obj"), "--width", "128", "--height", "128",
                                 "--integrator", "headlight"]),
    # keep in step with tests/render/render_test.cpp (CornellBox); the seed differs from the test's
    ("cornell_64_4096spp.pfm", ["render", str(root / "examples/cornell/cornell.json"), "--width", "64",
                                "--height", "64", "--spp", "4096", "--seed", "1", "-q"]),
]
for name, args in goldens:
    out = root / "tests/golden" / name
    subprocess.run([str(cli), *args, "-o", str(out)], check=True, stdout=subprocess.DEVNULL)
    print(f"updated {out.relative_to(root)}")
