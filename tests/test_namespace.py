"""The package as a user's interpreter sees it: the plugins and reports install under the project's own
namespace (cuco_bench.tasks, cuco_bench.algorithms, cuco_bench.reports), nothing named "tasks" or
"reports" lands in site-packages, and the README's gymnasium examples run as written. Each check runs in a
fresh interpreter outside the repository, so the checkout's folders are not on its path."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def fresh(code: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=300)


def test_the_plugins_and_reports_install_under_the_namespace(tmp_path):
    p = fresh("import importlib.util as u\n"
              "import cuco_bench.tasks.walker, cuco_bench.algorithms.ga, cuco_bench.algorithms.cuco, cuco_bench.reports.table1\n"
              "from cuco_bench.registry import resolve_task, resolve_algorithm\n"
              "assert resolve_task('walker') is cuco_bench.tasks.walker.Walker\n"
              "assert resolve_algorithm('ga') is cuco_bench.algorithms.ga.GA\n"
              "assert resolve_task('walker').world_map() is not None\n"
              "print([n for n in ('tasks', 'algorithms', 'reports') if u.find_spec(n) is not None])\n", tmp_path)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "[]"  # no top-level module of those names to collide with a user's


def test_the_readme_gymnasium_examples_run_as_written(tmp_path):
    blocks = [b for b in re.findall(r"```python\n(.*?)```", README.read_text(), re.S) if "gymnasium.make" in b]
    assert blocks, "the README shows gymnasium.make"
    assert any("cuco_bench:cuco_bench/" in b for b in blocks)  # the form that needs no import of ours
    for block in blocks:
        p = fresh(block, tmp_path)
        assert p.returncode == 0, f"{block}\n{p.stderr}"
