"""One reader of every bag, whole or damaged, and the one account of its damage.

A bag can be
- whole: its writer finished it (summary, footer, closing magic);
- torn: its writer never finished it (a killed recorder, a full disk, a power cut): no
  summary, and its last chunk cut short;
- corrupted: chunks whose CRC, compression or records fail (a bad disk or copy), or a record
  from which nothing further parses;
- mislabelled: a topic of the contract under another message type.

BagReader yields every message it can decode: in log-time order for a finished bag (its chunk
index, chunks merged as the mcap library merges them), in file order (the recorder's) for a
torn one. What it could not read it counts in a Damage, which says it in one line
(Damage.line) for the commands to print before any figure. A mislabelled topic is refused by
name (ValueError): its bytes would decode as something else. Nothing a damaged file holds
ends in a traceback.
"""
from dataclasses import dataclass
import heapq
import io
import itertools
import os

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel
from mcap.records import Chunk
from mcap.records import Message
from mcap.records import Schema
from mcap.stream_reader import breakup_chunk

from exo_rmrctc.io import topics as contract

__all__ = ['MAGIC', 'Damage', 'BagReader', 'scan', 'DamagedBag', 'message_count']

MAGIC = b'\x89MCAP0\r\n'      # the first and the last bytes of every finished MCAP file
_PREFIX = 9                   # a record's opcode (1 byte) and content length (8)
_OPCODES = {int(op) for op in Opcode}
_TYPES = {topic.name: topic.type for topic in contract.TOPICS}
# a chunk that claims to expand beyond this many times its size, plus this many bytes, has a
# garbled size field: no writer's compression of ROS messages comes near it
_MOST_EXPANSION = 1000
_MOST_CHUNK = 64 * 2 ** 20


class DamagedBag(RuntimeError):
    """A bag from which nothing could be read, or that a command cannot use damaged: a file
    that failed, not a wrong input."""


@dataclass
class Damage:
    """What a read of a bag met. finished: its writer finished it; chunks, skipped_chunks:
    the chunks read and those skipped as corrupted; unreadable_from: the byte offset from
    which nothing parsed (None: none); orphans: messages whose channel record was lost with
    a skipped chunk; messages, first_ns, last_ns: the messages read and their log times."""

    path: str
    finished: bool = False
    chunks: int = 0
    skipped_chunks: int = 0
    unreadable_from: int = None
    size: int = 0
    orphans: int = 0
    messages: int = 0
    first_ns: int = None
    last_ns: int = None

    def took(self, log_ns):
        self.messages += 1
        self.first_ns = log_ns if self.first_ns is None else min(self.first_ns, log_ns)
        self.last_ns = log_ns if self.last_ns is None else max(self.last_ns, log_ns)

    @property
    def corrupted(self):
        return bool(self.skipped_chunks or self.orphans or self.unreadable_from is not None)

    @property
    def whole(self):
        return self.finished and not self.corrupted

    @property
    def span_s(self):
        return 0.0 if self.first_ns is None else (self.last_ns - self.first_ns) * 1e-9

    def line(self):
        """One line on what the bag is, '' for a whole one."""
        if self.whole:
            return ''
        name = self.path
        holds = (f'{self.messages} messages over {self.span_s:.2f} s' if self.messages
                 else 'no readable message')
        if not self.corrupted and not self.finished:
            return (f'{name}: torn (its writer never finished it): it holds {holds}, up to '
                    'its last complete chunk; figures cover that (`exo-rmrctc recover` '
                    'rewrites it whole)')
        what = []
        if self.skipped_chunks:
            what.append(f'{self.skipped_chunks} of {self.chunks} chunks skipped (their CRC, '
                        'compression or records fail)')
        if self.unreadable_from is not None:
            what.append(f'unreadable from byte {self.unreadable_from} of {self.size}')
        if self.orphans:
            what.append(f'{self.orphans} messages of channels lost with them')
        if not what:
            what.append('nothing after its start parses')
        torn = '' if self.finished else ', and torn'
        return f'{name}: corrupted{torn}: {"; ".join(what)}; it holds {holds}'


class BagReader:
    """Iterate (schema, channel, message) over a bag's readable messages (topics: only
    those; None: all); self.damage fills as it goes, complete at the end. ValueError for a
    file that is not an MCAP or a mislabelled topic."""

    def __init__(self, path, topics=None):
        self.path = str(path)
        self.topics = set(topics) if topics is not None else None
        self.damage = Damage(self.path)
        self.schemas, self.channels = {}, {}

    def __iter__(self):
        with open(self.path, 'rb') as f:
            if f.read(len(MAGIC)) != MAGIC:
                raise ValueError(f'{self.path}: not an MCAP bag (it does not start as one)')
            self.damage.size = os.fstat(f.fileno()).st_size
            summary = _summary(f)
            if summary is not None and summary.chunk_indexes:
                yield from self._indexed(f, summary)
            else:
                yield from self._streamed(f)

    def _channel(self, channel):
        """Register a channel, refusing a topic of the contract under another type."""
        schema = self.schemas.get(channel.schema_id)
        expected = _TYPES.get(channel.topic)
        found = schema.name if schema is not None else ''
        if expected is not None and found != expected:
            raise ValueError(f'{self.path}: {channel.topic} must carry {expected} (its schema: '
                             f'{found!r}): the bag is mislabelled')
        self.channels[channel.id] = channel

    def _take(self, records):
        """The messages of records wanted, registering their schemas and channels."""
        out = []
        for record in records:
            if isinstance(record, Schema):
                self.schemas[record.id] = record
            elif isinstance(record, Channel):
                self._channel(record)
            elif isinstance(record, Message):
                channel = self.channels.get(record.channel_id)
                if channel is None:
                    self.damage.orphans += 1
                elif self.topics is None or channel.topic in self.topics:
                    self.damage.took(record.log_time)
                    out.append((self.schemas.get(channel.schema_id), channel, record))
        return out

    def _chunk(self, content):
        """A chunk's records, or None (counted) where its CRC, compression or records fail."""
        self.damage.chunks += 1
        try:
            chunk = Chunk.read(ReadDataStream(io.BytesIO(content)))
            if chunk.uncompressed_size > _MOST_EXPANSION * len(chunk.data) + _MOST_CHUNK:
                raise ValueError('a garbled uncompressed size')   # not worth the memory
            return breakup_chunk(chunk, validate_crc=True)
        except Exception:       # noqa: BLE001 - a corrupted chunk fails in many ways
            self.damage.skipped_chunks += 1
            return None

    def _indexed(self, f, summary):
        """A finished bag through its chunk index: the chunks that hold a wanted channel, in
        log-time order, each loaded once the messages before its start are out."""
        self.damage.finished = True
        self.schemas.update(summary.schemas)
        for channel in summary.channels.values():
            self._channel(channel)
        wanted = {cid for cid, c in self.channels.items()
                  if self.topics is None or c.topic in self.topics}
        pending = sorted((c for c in summary.chunk_indexes
                          if self.topics is None or wanted & set(c.message_index_offsets)),
                         key=lambda c: (c.message_start_time, c.chunk_start_offset))
        heap, order, i = [], itertools.count(), 0
        while i < len(pending) or heap:
            while i < len(pending) and (not heap or pending[i].message_start_time <= heap[0][0]):
                for item in self._indexed_chunk(f, pending[i]):
                    heapq.heappush(heap, (item[2].log_time, next(order), item))
                i += 1
            if heap:
                yield heapq.heappop(heap)[2]

    def _indexed_chunk(self, f, index):
        end = index.chunk_start_offset + index.chunk_length
        if index.chunk_length < _PREFIX or end > self.damage.size:   # a garbled index entry
            self.damage.chunks += 1
            self.damage.skipped_chunks += 1
            return []
        f.seek(index.chunk_start_offset)
        raw = f.read(index.chunk_length)
        if raw[0] != Opcode.CHUNK:
            self.damage.chunks += 1
            self.damage.skipped_chunks += 1
            return []
        records = self._chunk(raw[_PREFIX:])
        return [] if records is None else self._take(records)

    def _streamed(self, f):
        """A bag without a readable index, record by record in file order up to its footer,
        its torn end, or the first record that does not parse."""
        size = self.damage.size
        f.seek(size - len(MAGIC))
        closed = size >= 2 * len(MAGIC) and f.read(len(MAGIC)) == MAGIC
        offset = len(MAGIC)
        f.seek(offset)
        while offset < size:
            head = f.read(_PREFIX)
            if len(head) < _PREFIX:
                break
            opcode, length = head[0], int.from_bytes(head[1:], 'little')
            if opcode not in _OPCODES or length > size - offset - _PREFIX:
                # the torn end of an unfinished bag; in a finished one, damage
                if closed or opcode not in _OPCODES:
                    self.damage.unreadable_from = offset
                break
            content = f.read(length)
            if opcode == Opcode.FOOTER:
                self.damage.finished = True
                break
            if opcode == Opcode.CHUNK:
                records = self._chunk(content)
                yield from self._take(records or [])
            elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
                try:
                    record = _top_level(opcode, content)
                except Exception:   # noqa: BLE001 - a corrupted record fails in many ways
                    self.damage.unreadable_from = offset
                    break
                yield from self._take([record])
            offset += _PREFIX + length


def _top_level(opcode, content):
    stream = ReadDataStream(io.BytesIO(content))
    if opcode == Opcode.SCHEMA:
        return Schema.read(stream)
    if opcode == Opcode.CHANNEL:
        return Channel.read(stream)
    return Message.read(stream, len(content))


def _summary(f):
    """The summary of a finished bag, or None (none, or one that does not parse)."""
    try:
        f.seek(0)
        return make_reader(f).get_summary()
    except Exception:           # noqa: BLE001 - a torn or corrupted file fails in many ways
        return None


def scan(path):
    """The Damage of a bag, from reading every message of it."""
    reader = BagReader(path)
    for _item in reader:
        pass
    return reader.damage


def message_count(path, topic):
    """How many messages a bag holds on topic: its summary's count for a finished bag (which
    counts those of a corrupted chunk too), else counted by reading them."""
    with open(path, 'rb') as f:
        summary = _summary(f)
    if summary is not None and summary.statistics is not None:
        ids = [c.id for c in summary.channels.values() if c.topic == topic]
        return sum(summary.statistics.channel_message_counts.get(i, 0) for i in ids)
    return sum(1 for _item in BagReader(path, [topic]))
