"""Read a bag ahead of its replay, so that reading never delays a tick that is due.

``ReadAhead`` yields a bag's messages as ``(topic, timestamp_ns, data)`` tuples, in bag order.
It first reads the bag into memory, in the calling thread, up to a memory budget; a bag that
fits is then replayed from memory (and again from memory on every loop). The rest of a larger
bag is read by a reader *process* (``python -m legged_terrain.read_ahead``), which parses the
storage on its own interpreter and hands over the raw tuples in small pickled batches on a
pipe; the consumer takes one batch whenever it has slack (``refill``) and its buffer is below
the budget, so memory stays bounded and the parsing never competes with the replay for the
interpreter lock. A read error in the reader process is raised in the consumer as ``BagError``.

Frames on the pipe: an 8-byte little-endian length, then a pickle of ``('batch', items)``,
``('end', count)`` or ``('error', message)``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterator, Sequence
import json
import os
from pathlib import Path
import pickle
import select
import struct
import subprocess
import sys

from legged_terrain.bagio import BagError, BagReader

Item = tuple[str, int, bytes]
ITEM_OVERHEAD = 120
"""Bytes of memory an item costs besides its payload (tuple, int, bytes header), roughly."""
BATCH_ITEMS = 64
"""Items per batch from the reader process: small enough to unpickle in tens of microseconds."""
BATCH_BYTES = 32 * 1024
_HEADER = struct.Struct('<Q')


def item_size(item: Item) -> int:
    """Return the memory an item is counted with against the budget, bytes."""
    return len(item[2]) + ITEM_OVERHEAD


class ReadAhead:
    """The messages of ``topics`` of the bag at ``path``, read ahead up to ``budget_bytes``.

    Iterate to get the items; call ``refill()`` at moments with slack (it does at most one
    bounded step and never blocks for long). Iterating again replays the bag from its start
    (from memory when it fit in the budget). ``close()`` ends the reader process.
    """

    def __init__(self, path: str | os.PathLike[str], topics: Sequence[str],
                 budget_bytes: int, stopped: Callable[[], bool] = lambda: False) -> None:
        self.path = str(path)
        self.topics = list(topics)
        self.budget = max(1, int(budget_bytes))
        self.cached: tuple[Item, ...] | None = None
        """The whole bag, when it fit in the budget."""
        self.streamed = False
        """Whether the last pass needed the reader process (the bag exceeds the budget)."""
        self._stream: _Stream | None = None
        self._stopped = stopped

    # ------------------------------------------------------------------ consumer side

    def __iter__(self) -> Iterator[Item]:
        if self.cached is not None:
            yield from self.cached
            return
        head: deque[Item] = deque()
        held = 0
        complete = True
        with BagReader(self.path) as reader:
            for index, message in enumerate(reader.messages(topics=self.topics)):
                if index % 1024 == 0 and self._stopped():
                    return
                item = (message.topic, message.timestamp_ns, message.data)
                head.append(item)
                held += item_size(item)
                if held >= self.budget:
                    complete = False
                    break
        if complete:
            self.streamed = False
            self.cached = tuple(head)
            yield from self.cached
            return
        self.streamed = True
        self.close()
        self._stream = _Stream(self.path, self.topics, skip=len(head))
        # Wait for the reader's first batch: once it has started (an interpreter, the bag
        # opened, the head skipped), it keeps ahead of a replay that plays the head first.
        self._stream.buffer = head
        self._stream.held = held
        self._stream.take_frame()
        yield from self._stream.items(self.budget)

    def refill(self) -> None:
        """Take one batch from the reader process if one is ready and the budget allows."""
        if self._stream is not None:
            self._stream.refill(self.budget)

    def close(self) -> None:
        """End the reader process, if one runs."""
        if self._stream is not None:
            self._stream.close()
            self._stream = None

    def __enter__(self) -> ReadAhead:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def stream(path: str | os.PathLike[str], topics: Sequence[str], skip: int = 0,
           budget_bytes: int = 64 * 1024 * 1024) -> Iterator[Item]:
    """Yield the items of the bag after the first ``skip``, all read by a reader process."""
    reader = _Stream(str(path), list(topics), skip)
    try:
        yield from reader.items(budget_bytes)
    finally:
        reader.close()


class _Stream:
    """The consumer's end of one reader process."""

    def __init__(self, path: str, topics: list[str], skip: int) -> None:
        package_root = str(Path(__file__).resolve().parents[1])
        env = dict(os.environ)
        env['PYTHONPATH'] = os.pathsep.join(
            [package_root] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
        self.process = subprocess.Popen(
            [sys.executable, '-m', 'legged_terrain.read_ahead', path, str(skip),
             json.dumps(topics)],
            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, env=env)
        self.fd = self.process.stdout.fileno()
        self.buffer: deque[Item] = deque()
        self.held = 0
        self.ended = False

    def _read_exact(self, size: int) -> bytes:
        chunks = []
        while size:
            chunk = os.read(self.fd, size)
            if not chunk:
                raise BagError(f'the bag reader process ended unexpectedly (status '
                               f'{self.process.poll()})')
            chunks.append(chunk)
            size -= len(chunk)
        return b''.join(chunks)

    def take_frame(self) -> None:
        (size,) = _HEADER.unpack(self._read_exact(_HEADER.size))
        kind, payload = pickle.loads(self._read_exact(size))
        if kind == 'batch':
            self.buffer.extend(payload)
            self.held += sum(item_size(item) for item in payload)
        elif kind == 'end':
            self.ended = True
        else:
            self.ended = True
            raise BagError(payload)

    def refill(self, budget: int) -> None:
        if self.ended or self.held >= budget:
            return
        ready, _, _ = select.select([self.fd], [], [], 0)
        if ready:
            self.take_frame()

    def items(self, budget: int) -> Iterator[Item]:
        while True:
            while self.buffer:
                item = self.buffer.popleft()
                self.held -= item_size(item)
                yield item
            if self.ended:
                return
            self.take_frame()  # the buffer ran dry: wait for the reader

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait()
        self.process.stdout.close()


# ---------------------------------------------------------------------- reader process


def _send(out, kind: str, payload: object) -> None:
    body = pickle.dumps((kind, payload), protocol=pickle.HIGHEST_PROTOCOL)
    out.write(_HEADER.pack(len(body)) + body)
    out.flush()


def _serve(path: str, skip: int, topics: list[str]) -> int:
    out = sys.stdout.buffer
    count = 0
    try:
        batch: list[Item] = []
        size = 0
        with BagReader(path) as reader:
            for index, message in enumerate(reader.messages(topics=topics)):
                if index < skip:
                    continue
                batch.append((message.topic, message.timestamp_ns, message.data))
                size += len(message.data)
                if len(batch) >= BATCH_ITEMS or size >= BATCH_BYTES:
                    _send(out, 'batch', batch)
                    count += len(batch)
                    batch, size = [], 0
        if batch:
            _send(out, 'batch', batch)
            count += len(batch)
        _send(out, 'end', count)
    except BrokenPipeError:
        return 0  # the consumer stopped
    except Exception as error:  # noqa: BLE001 - every failure is reported to the consumer
        _send(out, 'error', str(error) if isinstance(error, BagError)
              else f'cannot read bag {path}: {error}')
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(_serve(sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3])))
