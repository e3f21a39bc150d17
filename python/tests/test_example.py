"""The README's Python example is python/examples/demo_grasps.py, and it runs."""

import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "demo_grasps.py"


def test_the_readme_shows_the_tested_example():
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, flags=re.S)
    assert EXAMPLE.read_text() in blocks


def test_the_example_prints_grasps_near_the_mug(tmp_path):
    # From another directory: the installed package needs no file of the repository.
    out = subprocess.run(
        [sys.executable, str(EXAMPLE)], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    lines = [l for l in out.stdout.splitlines() if l.startswith("quality")]
    assert len(lines) == 5, out.stdout
    for line in lines:
        mm = int(re.search(r"(\d+) mm from the mug", line).group(1))
        # The palm frame of the DLR hand sits 10-25 cm from what its long fingers hold.
        assert mm < 250, line
    assert "depth_to_grasps_s" in out.stdout
