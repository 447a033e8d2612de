"""Peak resident memory of a run: each child process's VmHWM from /proc, or what getrusage knows."""
import resource
from pathlib import Path


def sample_peaks(pids, peaks_kb: dict) -> None:
    """Record the peak resident set (VmHWM, kB) of every process in `pids` (nothing without /proc)."""
    for pid in pids:
        try:
            for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                if line.startswith("VmHWM:"):
                    peaks_kb[pid] = max(peaks_kb.get(pid, 0), int(line.split()[1]))
        except (OSError, ValueError):
            continue


def rusage_peak_kb(children: bool = False) -> dict:
    """{"self": kB}: the largest peak resident set of this process (or of its ended children) so far."""
    who = resource.RUSAGE_CHILDREN if children else resource.RUSAGE_SELF
    return {"self": resource.getrusage(who).ru_maxrss}
