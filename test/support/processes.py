"""Stopping the node processes a test started: SIGINT, then SIGKILL when they hang."""

import signal
import subprocess
import time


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


def interrupt_once_started(processes: dict[str, subprocess.Popen], stream: str,
                           timeout_s: float = 15.0) -> dict[str, tuple[bool, int, str]]:
    """SIGINT each node process once it has logged its start ([INFO] on ``stream``).

    ``stream``: 'stdout' or 'stderr', a text pipe. Returns, per name, (running when it had
    logged, exit status, everything it wrote to ``stream``). Kills any that hang.
    """
    results = {}
    try:
        started = {}
        for name, process in processes.items():
            text, end = '', time.monotonic() + timeout_s
            while time.monotonic() < end and '[INFO]' not in text:
                line = getattr(process, stream).readline()  # (a line is awaited whole)
                if not line:
                    break
                text += line
            started[name] = ('[INFO]' in text and process.poll() is None, text)
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        for name, process in processes.items():
            out, err = process.communicate(timeout=timeout_s)
            running, text = started[name]
            results[name] = (running, process.returncode,
                             text + ((out if stream == 'stdout' else err) or ''))
    finally:
        for process in processes.values():
            if process.poll() is None:
                process.kill()
                process.communicate()
    return results
