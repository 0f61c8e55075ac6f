"""Errors a user can act on. The command line prints them without a traceback."""


class ScarabError(Exception):
    """Base class: a problem with the input or a run, explained in the message."""


def printable(text):
    """`text` as it is if it prints on one line, else its repr (newlines, NULs escaped)."""
    return text if text.isprintable() else repr(text)


class CaseError(ScarabError):
    """A case file is invalid: the message, one line, names the file, the key and what is valid."""

    def __init__(self, path, key, problem):
        self.path, self.key, self.problem = str(path), key, problem
        where = f" [{printable(key)}]" if key else ""
        super().__init__(f"{printable(self.path)}{where}: {printable(problem)}")


class TimeStepError(ScarabError):
    """The time step is above the estimated critical step of the leapfrog scheme."""


class RunError(ScarabError):
    """A run (native or external code) failed; the message names the log to read."""


class NotSupportedError(ScarabError):
    """A case uses a feature an external code cannot express."""


class SweepError(ScarabError):
    """A sweep could not run: bad settings (time steps, codes, precisions, scheduler)."""


class UsageError(ScarabError):
    """An option the run cannot honour (exit code 2, like bad input)."""
