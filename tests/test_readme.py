"""The README's Python examples run as written, as a user runs them: in a fresh interpreter,
outside the repository, with the installed package."""

import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_examples_run(tmp_path):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) >= 4, "README lost its python examples"
    printed = []
    for k, code in enumerate(blocks):
        script = tmp_path / f"example_{k}.py"
        script.write_text(code)
        run = subprocess.run(
            [sys.executable, "-I", str(script)], cwd=tmp_path, capture_output=True, text=True
        )  # -I: no current folder or user site on the path, as for a user's own script
        assert run.returncode == 0, f"README example {k} failed:\n{code}\n{run.stderr}"
        printed.append(run.stdout)
    searched, precision, recall = (float(v) for v in printed[-1].split()[-3:])
    assert 0.5 < searched <= 1.0 and precision > 0.9 and recall > 0.5
    assert (tmp_path / "room.pgm").exists() and (tmp_path / "room.yaml").exists()
