"""The CLI called in this process, and what a user's mistake must look like: one line, no traceback."""

from cuco_bench.cli import main

W3 = [[1, 1, 1], [3, 2, 3], [4, 0, 4]]  # a valid 3x3 body


def in_process(capsys, *args):
    """``cuco-bench ARGS`` in this process: (exit status, stdout, stderr)."""
    rc = main([str(a) for a in args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def one_error_line(err: str) -> str:
    """The one line of a refused command's stderr (no traceback, nothing else)."""
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("cuco-bench: error: "), err
    return lines[0]
