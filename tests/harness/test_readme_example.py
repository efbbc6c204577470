"""The README's example test, copied as a user would into an empty folder, passes there."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.lockstep
README = Path(__file__).resolve().parents[2] / "README.md"


def readme_example() -> str:
    text = README.read_text()
    m = re.search(r"<!-- example-test -->\s*```python\n(.*?)```", text, re.S)
    assert m, "README.md has no example test block after <!-- example-test -->"
    return m.group(1)


def test_readme_example_passes_in_an_empty_folder(tmp_path):
    code = readme_example()
    assert "def test_" in code
    (tmp_path / "test_my_vehicle.py").write_text(code)
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    n_tests = 2 * code.count("(sim_vehicle)") + len(re.findall(r"def test_\w+\((?!sim_vehicle)", code))
    assert f"{n_tests} passed" in r.stdout, r.stdout
