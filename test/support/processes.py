"""Stopping the node processes a test started: SIGINT, then SIGKILL when they hang."""

import signal
import subprocess


def stop_processes(processes: list[subprocess.Popen],
                   timeout_s: float = 30.0) -> list[tuple[int, object, object]]:
    """SIGINT every process still running, then collect each; kill those that do not exit.

    Returns, per process in order, (return code, stdout, stderr) as ``communicate`` gives them.
    """
    for process in processes:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
    results = []
    for process in processes:
        try:
            out, err = process.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            process.kill()
            out, err = process.communicate()
        results.append((process.returncode, out, err))
    return results
