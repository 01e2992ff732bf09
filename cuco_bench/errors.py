"""What a user got wrong, apart from what is a bug.

:class:`UserError` is raised by every validation of what a user gives (settings, names, seeds, scales,
run directories, files): the command line prints it as one line and exits 2, and a job that meets one
ends with status "error" and that line. Any other exception inside a job is a bug (of cuco-bench or of a
plugin): the job ends with status "failed", its traceback kept in the run directory's ``error.txt``.

It derives from ``ValueError`` so that code which caught the ``ValueError`` every validation raised
before keeps working; the runner tells the two apart (a plain ``ValueError``, e.g. numpy's "operands
could not be broadcast" inside a plugin, is a bug and keeps its traceback).
"""


class UserError(ValueError):
    """A user's mistake, said in one line: what was given and what would be valid."""
