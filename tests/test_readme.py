"""The README's Python example runs as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "README has no python example"
    monkeypatch.chdir(tmp_path)
    for code in blocks:
        exec(compile(code, str(README), "exec"), {})
    printed = capsys.readouterr().out.split()
    searched, precision, recall = (float(v) for v in printed[-3:])
    assert 0.5 < searched <= 1.0 and precision > 0.9 and recall > 0.5
    assert (tmp_path / "room.pgm").exists() and (tmp_path / "room.yaml").exists()
