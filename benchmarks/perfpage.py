"""Replace one benchmark's section of docs/performance.md (not a benchmark itself).

Each benchmark owns the text between ``<!-- begin NAME -->`` and ``<!-- end NAME -->`` of the
page and rewrites it when it has run, so the page holds only what the scripts measured, with
the machine and the date it was measured on. A section not yet on the page is appended.
``recorded`` makes a script's printed output its section.
"""

from collections.abc import Iterator
from contextlib import contextmanager
from datetime import date
import io
import os
from pathlib import Path
import platform
import re
import sys
from typing import TextIO

PAGE = Path(__file__).resolve().parents[1] / 'docs' / 'performance.md'
HEADER = """# Performance

Every figure on this page is written by a script of `benchmarks/` (each owns one section,
between markers) and by nothing else: re-run the script to update its section.
"""


def machine() -> str:
    """Return the CPU model, its core count, the Python version and today's date."""
    model = 'unknown CPU'
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    return (f'{model}, {os.cpu_count()} cores, Python {platform.python_version()}, '
            f'{date.today().isoformat()}')


def update_section(name: str, body: str, page: Path = PAGE) -> None:
    """Write ``body`` (markdown) as the section ``name`` of ``page``, replacing the old one."""
    begin, end = f'<!-- begin {name} -->', f'<!-- end {name} -->'
    block = f'{begin}\n{body.strip()}\n{end}'
    text = page.read_text(encoding='utf-8') if page.exists() else HEADER
    pattern = re.compile(re.escape(begin) + '.*?' + re.escape(end), re.DOTALL)
    if pattern.search(text):
        text = pattern.sub(lambda _: block, text)
    else:
        text = text.rstrip('\n') + '\n\n' + block + '\n'
    page.write_text(text, encoding='utf-8')


class _Tee:
    """A text stream that writes to ``stream`` and keeps a copy."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.copy = io.StringIO()

    def write(self, text: str) -> int:
        self.copy.write(text)
        return self.stream.write(text)

    def flush(self) -> None:
        self.stream.flush()


@contextmanager
def recorded(name: str, title: str) -> Iterator[None]:
    """Write what the block prints to stdout as section ``name`` when it ends with status 0.

    The section is ``title``, the machine, the command line and the printed text as a code
    block; a run that fails (an exception or a non-zero exit status) leaves the page alone.
    """
    tee = _Tee(sys.stdout)
    sys.stdout = tee
    status: object = 0
    try:
        yield
    except SystemExit as done:
        status = done.code
        raise
    finally:
        sys.stdout = tee.stream
        if status in (0, None) and sys.exc_info()[0] in (None, SystemExit):
            command = ' '.join(['python', *(f'benchmarks/{Path(a).name}' if i == 0 else a
                                            for i, a in enumerate(sys.argv))])
            update_section(name, f'## {title}\n\nMachine: {machine()}. `{command}`:\n\n'
                                 f'```text\n{tee.copy.getvalue().rstrip()}\n```\n')
