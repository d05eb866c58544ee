"""Make a rosbag2 MCAP bag readable again after its recorder died (SIGKILL, power cut).

A killed recorder leaves the MCAP file without its summary and footer (rosbags' reader
refuses such a file) and the bag directory without metadata.yaml (which `ros2 bag info`
and the rosbag2 readers start from). `recover(path)` scans the MCAP records from the start,
keeps every complete chunk (a truncated tail is cut off: it holds at most the last
`chunk_period` of data, see `pp_bag.writer`), appends the summary (schemas,
channels, chunk indexes, statistics) and footer, and writes metadata.yaml (topics, types,
offered QoS, type hashes, counts, start and duration) as rosbags' writer would. A bag that
is complete already is left as it is; a metadata.yaml that disagrees with the file is
rewritten. Record layouts follow the MCAP specification (mcap.dev/spec).
"""

import io
import logging
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from ruamel.yaml import YAML

_LOG = logging.getLogger(__name__)

MAGIC = b'\x89MCAP0\r\n'
OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_METADATA = 0x07, 0x08, 0x0B, 0x0C
OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0D, 0x0E, 0x0F
_FOOTER_LEN = 1 + 8 + 20 + len(MAGIC)


@dataclass
class Channel:
    """An MCAP channel: one topic of the bag."""

    id: int
    schema_id: int
    topic: str
    encoding: str
    metadata: Dict[str, str]


@dataclass
class Chunk:
    """A complete chunk record of the file and the messages it holds."""

    start: int                  # offset of the record (its opcode) in the file
    end: int                    # offset after the record
    message_start_time: int
    message_end_time: int
    compression: str
    compressed_size: int
    uncompressed_size: int
    messages: Dict[int, List[Tuple[int, int]]]   # channel -> [(log time, offset in chunk)]
    index_offsets: Dict[int, int] = field(default_factory=dict)  # channel -> MI record
    index_end: int = 0          # offset after the chunk's message index records


@dataclass
class McapScan:
    """What a scan of an MCAP file found up to its last complete chunk."""

    path: Path
    complete: bool              # summary and footer present: nothing to repair
    data_start: int
    schemas: Dict[int, Tuple[str, str, bytes]] = field(default_factory=dict)
    channels: Dict[int, Channel] = field(default_factory=dict)
    chunks: List[Chunk] = field(default_factory=list)
    tail_bytes: int = 0         # bytes after the last complete chunk that were dropped

    def counts(self) -> Dict[int, int]:
        """Messages per channel id."""
        out: Dict[int, int] = {cid: 0 for cid in self.channels}
        for chunk in self.chunks:
            for cid, msgs in chunk.messages.items():
                out[cid] = out.get(cid, 0) + len(msgs)
        return out

    def time_range(self) -> Tuple[int, int]:
        """(first, last) message log time [ns]; (0, 0) without messages."""
        chunks = [c for c in self.chunks if c.messages]
        if not chunks:
            return 0, 0
        return (min(c.message_start_time for c in chunks),
                max(c.message_end_time for c in chunks))


def _u16(b, o): return struct.unpack_from('<H', b, o)[0]      # noqa: E704
def _u32(b, o): return struct.unpack_from('<I', b, o)[0]      # noqa: E704
def _u64(b, o): return struct.unpack_from('<Q', b, o)[0]      # noqa: E704


def _string(b, o) -> Tuple[str, int]:
    n = _u32(b, o)
    return bytes(b[o + 4:o + 4 + n]).decode('utf-8'), o + 4 + n


def _bytes(b, o) -> Tuple[bytes, int]:
    n = _u32(b, o)
    return bytes(b[o + 4:o + 4 + n]), o + 4 + n


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == '':
        return data
    if compression == 'zstd':
        try:
            from compression import zstd
        except ImportError:
            from backports import zstd
        return zstd.decompress(data)
    if compression == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(data)
    raise ValueError(f'unsupported MCAP chunk compression {compression!r}')


def _string_map(b, o) -> Dict[str, str]:
    n = _u32(b, o)
    o += 4
    end, out = o + n, {}
    while o < end:
        key, o = _string(b, o)
        out[key], o = _string(b, o)
    return out


def _parse_records(data, scan: McapScan, messages: Optional[Dict[int, list]]) -> None:
    """Schemas, channels and (if `messages` is given) messages of a record sequence."""
    pos = 0
    while pos + 9 <= len(data):
        op, length = data[pos], _u64(data, pos + 1)
        body = pos + 9
        if body + length > len(data):
            raise ValueError('record exceeds its chunk')
        if op == OP_SCHEMA:
            sid = _u16(data, body)
            name, o = _string(data, body + 2)
            encoding, o = _string(data, o)
            text, _ = _bytes(data, o)
            scan.schemas[sid] = (name, encoding, text)
        elif op == OP_CHANNEL:
            cid, sid = _u16(data, body), _u16(data, body + 2)
            topic, o = _string(data, body + 4)
            encoding, o = _string(data, o)
            scan.channels[cid] = Channel(cid, sid, topic, encoding, _string_map(data, o))
        elif op == OP_MESSAGE and messages is not None:
            cid, log_time = _u16(data, body), _u64(data, body + 6)
            messages.setdefault(cid, []).append((log_time, pos))
        pos = body + length


def _has_footer(f, size: int) -> bool:
    if size < 8 + _FOOTER_LEN + 8:
        return False
    f.seek(size - _FOOTER_LEN)
    tail = f.read(_FOOTER_LEN)
    return tail.endswith(MAGIC) and tail[0] == OP_FOOTER and _u64(tail, 1) == 20


def scan_mcap(path) -> McapScan:
    """Scan an MCAP file's data section up to its last complete chunk (no writing).

    The file is read record by record (one chunk in memory at a time)."""
    path = Path(path)
    with open(path, 'rb') as f:
        size = os.fstat(f.fileno()).st_size
        if size == 0:                   # killed before the header reached the file
            return McapScan(path, complete=False, data_start=0)
        head = f.read(17)
        if head[:8] != MAGIC or len(head) < 17 or head[8] != 0x01:
            raise ValueError(f'{path}: not an MCAP file (bad magic or header)')
        pos = 17 + _u64(head, 9)
        scan = McapScan(path, complete=_has_footer(f, size), data_start=pos)
        limit = size - (_FOOTER_LEN if scan.complete else 0)
        last_end = pos
        while pos + 9 <= limit:
            f.seek(pos)
            header = f.read(9)
            op, length = header[0], _u64(header, 1)
            end = pos + 9 + length
            if end > limit or op in (OP_DATA_END, OP_FOOTER):
                break
            if op == OP_CHUNK:
                chunk = _read_chunk(f.read(length), scan, pos, end)
                if chunk is None:
                    break
                scan.chunks.append(chunk)
                last_end = end
            elif op == OP_MESSAGE_INDEX and scan.chunks and scan.chunks[-1].index_end == pos:
                scan.chunks[-1].index_offsets[_u16(f.read(2), 0)] = pos
                scan.chunks[-1].index_end = end
                last_end = end
            elif op in (OP_SCHEMA, OP_CHANNEL):
                _parse_records(header + f.read(length), scan, None)
            pos = end
    scan.tail_bytes = 0 if scan.complete else size - last_end
    return scan


def _read_chunk(body: bytes, scan: McapScan, pos: int, end: int) -> Optional[Chunk]:
    """The chunk record at `pos` (its body), with its schemas, channels and messages."""
    try:
        compression, o = _string(body, 28)
        csize = _u64(body, o)
        records = _decompress(body[o + 8:o + 8 + csize], compression, _u64(body, 16))
        messages: Dict[int, list] = {}
        _parse_records(records, scan, messages)
    except (ValueError, struct.error, EOFError, UnicodeDecodeError) as exc:
        _LOG.warning('%s: chunk at byte %d is unreadable (%s); stopping there',
                     scan.path, pos, exc)
        return None
    return Chunk(pos, end, _u64(body, 0), _u64(body, 8), compression, csize, len(records),
                 messages, index_end=end)


class _Out:
    """Little-endian MCAP record serialization."""

    def __init__(self):
        self.buf = io.BytesIO()

    def u8(self, v): self.buf.write(struct.pack('<B', v))        # noqa: E704
    def u16(self, v): self.buf.write(struct.pack('<H', v))       # noqa: E704
    def u32(self, v): self.buf.write(struct.pack('<I', v))       # noqa: E704
    def u64(self, v): self.buf.write(struct.pack('<Q', v))       # noqa: E704

    def string(self, s: str):
        raw = s.encode('utf-8')
        self.u32(len(raw))
        self.buf.write(raw)

    def blob(self, raw: bytes):
        self.u32(len(raw))
        self.buf.write(raw)

    def string_map(self, items: Dict[str, str]):
        inner = _Out()
        for k, v in items.items():
            inner.string(k)
            inner.string(v)
        self.blob(inner.buf.getvalue())

    def value(self) -> bytes:
        return self.buf.getvalue()


def _record(f, op: int, body: bytes) -> None:
    f.write(struct.pack('<BQ', op, len(body)))
    f.write(body)


def _message_index(cid: int, msgs) -> bytes:
    out = _Out()
    out.u16(cid)
    out.u32(len(msgs) * 16)
    for log_time, offset in msgs:
        out.u64(log_time)
        out.u64(offset)
    return out.value()


def _repair(scan: McapScan, metadata_yaml: str) -> None:
    """Cut the file after its last complete chunk and append summary and footer."""
    chunks = scan.chunks
    last = chunks[-1] if chunks else None
    if last is not None and set(last.index_offsets) != set(last.messages):
        last.index_offsets, last.index_end = {}, last.end    # its indexes are rewritten
    cut = last.index_end if last is not None else scan.data_start
    with open(scan.path, 'r+b') as f:
        f.truncate(cut)
        f.seek(cut)
        if cut == 0:
            header = _Out()
            header.string('ros2')
            header.string('pp_bag.recover')
            f.write(MAGIC)
            _record(f, 0x01, header.value())
        if last is not None and not last.index_offsets:
            for cid, msgs in last.messages.items():
                last.index_offsets[cid] = f.tell()
                _record(f, OP_MESSAGE_INDEX, _message_index(cid, msgs))
            last.index_end = f.tell()
        meta = _Out()
        meta.string('rosbag2')
        meta.string_map({'serialized_metadata': metadata_yaml})
        meta_start = f.tell()
        _record(f, OP_METADATA, meta.value())
        meta_end = f.tell()
        _record(f, OP_DATA_END, struct.pack('<I', 0))
        groups = []

        def group(op, start):
            if f.tell() != start:
                groups.append((op, start, f.tell() - start))

        start = f.tell()
        for sid, (name, encoding, text) in sorted(scan.schemas.items()):
            out = _Out()
            out.u16(sid)
            out.string(name)
            out.string(encoding)
            out.blob(text)
            _record(f, OP_SCHEMA, out.value())
        group(OP_SCHEMA, start)
        start = f.tell()
        for ch in sorted(scan.channels.values(), key=lambda c: c.id):
            out = _Out()
            out.u16(ch.id)
            out.u16(ch.schema_id)
            out.string(ch.topic)
            out.string(ch.encoding)
            out.string_map(ch.metadata)
            _record(f, OP_CHANNEL, out.value())
        group(OP_CHANNEL, start)
        start = f.tell()
        for c in chunks:
            out = _Out()
            out.u64(c.message_start_time)
            out.u64(c.message_end_time)
            out.u64(c.start)
            out.u64(c.end - c.start)
            out.u32(len(c.index_offsets) * 10)
            for cid, offset in sorted(c.index_offsets.items()):
                out.u16(cid)
                out.u64(offset)
            out.u64(c.index_end - c.end)
            out.string(c.compression)
            out.u64(c.compressed_size)
            out.u64(c.uncompressed_size)
            _record(f, OP_CHUNK_INDEX, out.value())
        group(OP_CHUNK_INDEX, start)
        start = f.tell()
        out = _Out()
        out.u64(meta_start)
        out.u64(meta_end - meta_start)
        out.string('rosbag2')
        _record(f, OP_METADATA_INDEX, out.value())
        group(OP_METADATA_INDEX, start)
        start = f.tell()
        counts = scan.counts()
        first, last_t = scan.time_range()
        out = _Out()
        out.u64(sum(counts.values()))
        out.u16(len(scan.schemas))
        out.u32(len(scan.channels))
        out.u32(0)                      # attachments
        out.u32(1)                      # metadata records
        out.u32(len(chunks))
        out.u64(first)
        out.u64(last_t)
        out.u32(len(counts) * 10)
        for cid, n in sorted(counts.items()):
            out.u16(cid)
            out.u64(n)
        _record(f, OP_STATISTICS, out.value())
        group(OP_STATISTICS, start)
        summary_start = groups[0][1]
        offsets_start = f.tell()
        for op, gstart, glen in groups:
            _record(f, OP_SUMMARY_OFFSET, struct.pack('<BQQ', op, gstart, glen))
        _record(f, OP_FOOTER, struct.pack('<QQI', summary_start, offsets_start, 0))
        f.write(MAGIC)


def _type_hash(name: str, encoding: str, text: bytes) -> str:
    """RIHS01 hash of a type from the definition stored in the bag ('' if not ros2msg)."""
    if encoding != 'ros2msg':
        return ''
    try:
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(text.decode('utf-8'), name))
        return store.hash_rihs01(name)
    except Exception as exc:        # a definition rosbags cannot parse: no hash, no failure
        _LOG.warning('type %s: no type hash (%s)', name, exc)
        return ''


def metadata_of(scan: McapScan) -> dict:
    """The metadata.yaml content (rosbag2 format version 9) for a scanned MCAP file."""
    counts = scan.counts()
    first, last = scan.time_range()
    total = sum(counts.values())
    duration = max(0, last - first)
    topics = []
    for ch in sorted(scan.channels.values(), key=lambda c: c.id):
        name, encoding, text = scan.schemas.get(ch.schema_id, ('', '', b''))
        qos = parse_qos(ch.metadata.get('offered_qos_profiles', ''))
        topics.append({'topic_metadata': {
            'name': ch.topic, 'type': name, 'serialization_format': ch.encoding,
            'offered_qos_profiles': dump_qos_v9(qos),
            'type_description_hash': _type_hash(name, encoding, text)},
            'message_count': counts.get(ch.id, 0)})
    span = {'starting_time': {'nanoseconds_since_epoch': first},
            'duration': {'nanoseconds': duration}}
    return {'rosbag2_bagfile_information': {
        'version': 9, 'storage_identifier': 'mcap',
        'relative_file_paths': [scan.path.name], **span, 'message_count': total,
        'topics_with_message_count': topics, 'compression_format': '',
        'compression_mode': '',
        'files': [{'path': scan.path.name, **span, 'message_count': total}],
        'custom_data': None, 'ros_distro': 'rosbags'}}


def _yaml(data) -> str:
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    out = io.StringIO()
    yaml.dump(data, out)
    return out.getvalue()


def _mcap_file(path: Path) -> Path:
    if path.is_file() and path.suffix == '.mcap':
        return path
    if not path.is_dir():
        raise ValueError(f'bag {path} does not exist')
    files = sorted(path.glob('*.mcap'))
    if len(files) != 1:
        raise ValueError(f'bag {path}: expected one .mcap file, found '
                         f'{len(files) or "none"}')
    return files[0]


def _metadata_agrees(meta_path: Path, scan: McapScan) -> bool:
    try:
        info = YAML(typ='safe').load(meta_path.read_text())['rosbag2_bagfile_information']
        return (info['relative_file_paths'] == [scan.path.name]
                and info['message_count'] == sum(scan.counts().values())
                and {t['topic_metadata']['name']: t['message_count']
                     for t in info['topics_with_message_count']}
                == {scan.channels[c].topic: n for c, n in scan.counts().items()})
    except (OSError, KeyError, TypeError, ValueError) as exc:
        _LOG.info('%s is stale or unreadable (%s)', meta_path, exc)
        return False


def recover(path) -> Dict[str, int]:
    """Make the bag at `path` (directory or its .mcap file) readable; messages per topic.

    An MCAP file without footer is cut after its last complete chunk and given a summary
    and footer; metadata.yaml is written when missing or when it disagrees with the file.
    Raises ValueError for a path that holds no single MCAP bag.
    """
    mcap = _mcap_file(Path(path))
    scan = scan_mcap(mcap)
    metadata = metadata_of(scan)
    if not scan.complete:
        _LOG.warning('%s: no summary/footer (recorder killed?): keeping %d complete chunks, '
                     'dropping %d bytes of tail', mcap, len(scan.chunks), scan.tail_bytes)
        _repair(scan, _yaml(metadata['rosbag2_bagfile_information']).strip())
    meta_path = mcap.parent / 'metadata.yaml'
    if not scan.complete or not _metadata_agrees(meta_path, scan):
        tmp = meta_path.with_suffix('.yaml.tmp')
        tmp.write_text(_yaml(metadata), encoding='utf-8')
        tmp.replace(meta_path)
        _LOG.info('wrote %s', meta_path)
    counts = scan.counts()
    return {scan.channels[cid].topic: n for cid, n in counts.items()}
