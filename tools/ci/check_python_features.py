#!/usr/bin/env python3
"""Fails when maturin's build of python/ would resolve other features than `cargo test --workspace`.

maturin builds the package `shapegrasp-python` on its own, so cargo unifies features over its
dependency graph only; `cargo test --workspace` unifies them over every member and their
dev-dependencies. A shared crate whose features differ is compiled twice, and with it every crate
above it (burn among them: about 15 minutes of CI on 2 cores). python/Cargo.toml pins the
features the other members switch on; this check (a few seconds of `cargo tree`) names what to
pin when a dependency change elsewhere makes the two sets differ again.
"""

import re
import subprocess
import sys

TARGET = subprocess.run(
    ["rustc", "-vV"], capture_output=True, text=True, check=True
).stdout.split("host: ")[1].split()[0]


def features(args):
    out = subprocess.run(
        ["cargo", "tree", *args, "--target", TARGET, "--prefix", "none", "--format", "{p} [{f}]"],
        capture_output=True, text=True, check=True,
    ).stdout
    found = {}
    for line in out.splitlines():
        m = re.match(r"(\S+) (v\S+).*\[(.*)\]", line.strip())
        if m:
            found.setdefault((m[1], m[2]), set()).update(f for f in m[3].split(",") if f)
    return found


workspace = features(["--workspace", "-e", "normal,build,dev"])
wheel = features(["-p", "shapegrasp-python", "-e", "normal,build"])
diverging = [
    (name, version, sorted(workspace[(name, version)] - feats), sorted(feats - workspace[(name, version)]))
    for (name, version), feats in sorted(wheel.items())
    if (name, version) in workspace and workspace[(name, version)] != feats
]
for name, version, missing, extra in diverging:
    print(f"{name} {version}: the wheel build lacks {missing or 'nothing'}, adds {extra or 'nothing'}")
if diverging:
    sys.exit("python/Cargo.toml: pin these features (see the note there), or the wheel build "
             "compiles burn and the rest a second time")
print(f"python features: the wheel build shares all {len(wheel)} crates' builds with the workspace")
