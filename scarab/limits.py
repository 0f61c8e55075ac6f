"""What a case may ask of this machine, checked before anything is allocated, and rows
kept in bounded memory however long a run is.

A run's memory grows with its balls, the contacts of its starting network (the time-step
estimate's sparse matrices) and the rows of its ledger and traces as results.write_result
turns them into text. Each is estimated from the case before it is built and refused,
with the estimate and the limit, beyond SHARE of the memory this process can still
get. The rows themselves are kept in a `RowTable`: a bounded buffer in memory, the rest in
a temporary file read back through a memory map.
"""

import resource
import shutil
import tempfile

import numpy as np

SHARE = 0.5                  # of the memory this process can still get (and of the temporary
#                              directory's free disk), what one case may plan to use
BALL_BYTES = 4_000           # per ball: its parsed entry and arrays (0.8 kB generated, 1.8 kB listed
#                              with its TOML), the solver's state (1.1 kB) and its share of a settled
#                              packing's contacts (measured on 1e5 balls)
NETWORK_PAIR_BYTES = 3_000   # per touching pair at the start: the time-step estimate's stiffness and
#                              damping matrices (measured 2.8 kB on a 1e6-ball lattice)
TEXT_VALUE_BYTES = 80        # per value of energy.csv and trace.csv: results.write_result holds every
#                              row as a list of str while it writes (measured 63 B)
ROW_BUFFER_BYTES = 32 * 2**20  # rows of a RowTable kept in memory; the rest go to its temporary file
MAX_STEPS = 2**53            # steps of a run: t = n dt with n held exactly as a float64
MAX_CASE_BYTES = 64 * 2**20  # a case file (some 800 000 listed balls; generators have no such bound)
MAX_BALL_FILE_BYTES = 2**30  # a [[balls.file]] data file (some 5e6 balls at 17 digits in 12 columns)
MAX_EXTENDS = 16             # case files a chain of `extends` may pass through beyond the first


def _meminfo_available():
    """MemAvailable of /proc/meminfo (bytes), or the free physical pages where there is none."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    import os

    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def _address_space_room():
    """Bytes left under this process's address-space limit (RLIMIT_AS), None without one."""
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    with open("/proc/self/status") as status:
        size = next(int(line.split()[1]) * 1024 for line in status if line.startswith("VmSize:"))
    return max(soft - size, 0)


def available_memory():
    """Bytes this process can still allocate: the memory the kernel reports available, or
    less where an address-space limit leaves less room."""
    room = _address_space_room()
    available = _meminfo_available()
    return available if room is None else min(available, room)


def _gb(size):
    return f"{size / 1e9:.3g} GB"


def memory_problem(parts):
    """Text refusing the estimate if it does not fit, else None; parts: (what, bytes) pairs."""
    need = sum(size for _, size in parts)
    available = available_memory()
    budget = SHARE * available
    if need <= budget:
        return None
    shares = [f"{what} {_gb(size)}" for what, size in parts if size > 0]
    shown = f" ({', '.join(shares)})" if len(shares) > 1 else ""
    return (f"would need an estimated {_gb(need)} of memory{shown}, more than the {_gb(budget)} a case may "
            f"use here ({SHARE:g} of the {_gb(available)} this process can still get)")


def ball_part(count):
    """The (what, bytes) estimate of `count` balls."""
    return f"{count:.6g} balls", count * BALL_BYTES


def rows_part(what, rows, width):
    """The (what, bytes) estimate of `rows` rows of `width` values written as text."""
    return f"{rows:.6g} {what} rows", rows * width * TEXT_VALUE_BYTES


def network_part(pairs):
    """The (what, bytes) estimate of the time-step estimate's matrices of `pairs` touching pairs."""
    return f"{pairs} touching pairs at the start", pairs * NETWORK_PAIR_BYTES


def disk_problem(tables):
    """Text refusing the rows that RowTables ((rows, width) each) keep beyond their buffers
    if they will not fit in SHARE of the temporary directory's free space, else None."""
    spilled = sum(max(rows - RowTable.buffer_rows(width), 0) * width * 8 for rows, width in tables)
    folder = tempfile.gettempdir()
    free = shutil.disk_usage(folder).free
    if spilled <= SHARE * free:
        return None
    return (f"would need an estimated {_gb(spilled)} of disk in {folder} for the rows beyond the "
            f"{_gb(ROW_BUFFER_BYTES)} kept in memory, more than {SHARE:g} of the {_gb(free)} free there")


class RowTable:
    """Rows of `width` float64 values appended during a run, in bounded memory: up to
    ROW_BUFFER_BYTES in memory (grown as needed), older rows appended to an unnamed
    temporary file. `array()` gives all rows, in memory if they never left it, else as a
    read-only memory map of the file (the same values, bit for bit)."""

    def __init__(self, width, buffer_rows=None):
        self.width = width
        self.limit = buffer_rows or self.buffer_rows(width)
        self.buffer = np.empty((min(64, self.limit), width))
        self.count = 0      # rows in the buffer
        self.spilled = 0    # rows in the file
        self.file = None
        self.first = self.last = None  # copies of the first and the last row appended

    @staticmethod
    def buffer_rows(width):
        """Rows of `width` values the buffer holds at most."""
        return max(ROW_BUFFER_BYTES // (8 * width), 1)

    def __len__(self):
        return self.spilled + self.count

    def append(self, rows):
        """Append rows ((k, width) or one row (width,))."""
        rows = np.atleast_2d(rows)
        if not len(rows):
            return
        if self.first is None:
            self.first = rows[0].copy()
        self.last = rows[-1].copy()
        while len(rows):
            if self.count == self.limit:
                self._spill()
            if self.count == len(self.buffer):
                grown = np.empty((min(2 * len(self.buffer), self.limit), self.width))
                grown[: self.count] = self.buffer[: self.count]
                self.buffer = grown
            take = min(len(rows), len(self.buffer) - self.count)
            self.buffer[self.count: self.count + take] = rows[:take]
            self.count += take
            rows = rows[take:]

    def _spill(self):
        """Move the buffer's rows to the end of the temporary file."""
        if self.file is None:
            self.file = tempfile.TemporaryFile(prefix="scarab-rows-")
        self.buffer[: self.count].tofile(self.file)
        self.spilled += self.count
        self.count = 0

    def array(self):
        """Every row, (len(self), width): a view of the buffer if nothing was spilled, else
        the file (with the buffer written to its end) mapped read-only; no row may be
        appended after."""
        if self.file is None:
            return self.buffer[: self.count]
        self._spill()
        self.file.flush()
        self.buffer = np.empty((0, self.width))
        rows = np.memmap(self.file, dtype=float, mode="r", shape=(self.spilled, self.width))
        self.file.close()  # the map keeps the (unnamed) file until it is dropped
        return rows
