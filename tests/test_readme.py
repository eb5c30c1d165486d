"""The README's example runs as written and prints what the README says it prints."""

import contextlib
import io
import pathlib
import re

README = pathlib.Path(__file__).resolve().parent.parent / "README.md"


def test_readme_example_runs_and_matches_its_comments():
    text = README.read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        exec(compile(code, "README.md", "exec"), {})
    lines = printed.getvalue().splitlines()
    # The comments in the README state the printed values; they must stay true.
    claimed = re.findall(r"# ([\d.]+) (deg|m)\n", code)
    assert len(claimed) == 2 and len(lines) == 2
    for (value, unit), line in zip(claimed, lines):
        assert line.endswith(f"{value} {unit}"), (line, value, unit)
