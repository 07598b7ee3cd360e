"""An MCAP writer for column blocks: one zstd chunk per topic per block, built with numpy.

The structural records (header, schemas, channels, chunks, indexes, statistics, summary, footer)
are the ``mcap`` package's own record classes; only the message records inside a chunk and their
message index are laid out here, vectorised, because ``mcap.writer.Writer.add_message`` costs
about 5 us per message in Python. Every ``write_*_chunk`` leaves a complete chunk and its
message index on the stream (flushed to the OS), so a killed writer loses only what it has not
been given yet. Files are checked by the ``mcap`` reader and by Rerun's MCAP reader in tests.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from typing import BinaryIO

import numpy as np
import numpy.typing as npt
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE_HEADER = 2 + 4 + 8 + 8  # channel id, sequence, log time, publish time
_INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])


def _message_dtype(data_size: int) -> np.dtype:
    return np.dtype(
        [
            ("opcode", "u1"),
            ("length", "<u8"),
            ("channel_id", "<u2"),
            ("sequence", "<u4"),
            ("log_time", "<u8"),
            ("publish_time", "<u8"),
            ("data", f"V{data_size}"),
        ]
    )


class BlockMcapWriter:
    """Writes an MCAP file (zstd chunks, message/chunk/metadata indexes, statistics, summary)."""

    def __init__(self, stream: BinaryIO, *, library: str, profile: str = "") -> None:
        self._stream = stream
        self._compressor = zstandard.ZstdCompressor()
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._sequence: dict[int, int] = defaultdict(int)
        self._message_counts: dict[int, int] = defaultdict(int)
        self._message_count = 0
        self._start_time: int | None = None
        self._end_time = 0
        self._finished = False
        self._stream.write(MAGIC)
        self._write_records(Header(profile=profile, library=library))

    def _write_records(self, *records: McapRecord) -> int:
        """Write records at the current position; returns the offset of the first."""
        builder = RecordBuilder()
        for record in records:
            record.write(builder)
        offset = self._stream.tell()
        self._stream.write(builder.end())
        return offset

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._write_records(schema)
        return schema.id

    def add_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata={},
        )
        self._channels.append(channel)
        self._write_records(channel)
        return channel.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        start = self._stream.tell()
        self._write_records(Metadata(name=name, metadata=data))
        length = self._stream.tell() - start
        self._metadata_indexes.append(MetadataIndex(offset=start, length=length, name=name))

    def flush(self) -> None:
        self._stream.flush()

    @property
    def chunk_count(self) -> int:
        """Chunks written so far (each has an index entry in the summary)."""
        return len(self._chunk_indexes)

    def write_fixed_chunk(
        self, channel_id: int, log_times: npt.NDArray[np.int64], payload: bytes, size: int
    ) -> None:
        """One chunk of ``len(log_times)`` messages whose data are ``size``-byte slices."""
        count = log_times.shape[0]
        records = np.zeros(count, dtype=_message_dtype(size))
        records["opcode"] = Opcode.MESSAGE
        records["length"] = _MESSAGE_HEADER + size
        records["channel_id"] = channel_id
        records["sequence"] = self._next_sequences(channel_id, count)
        records["log_time"] = log_times
        records["publish_time"] = log_times
        records["data"] = np.frombuffer(payload, dtype=f"V{size}")
        offsets = np.arange(count, dtype=np.uint64) * records.dtype.itemsize
        self._write_chunk(channel_id, records.tobytes(), log_times, offsets)

    def write_messages_chunk(
        self, channel_id: int, log_times: npt.NDArray[np.int64], payloads: list[bytes]
    ) -> None:
        """One chunk of messages of any sizes (events)."""
        sequences = self._next_sequences(channel_id, len(payloads)).tolist()
        parts: list[bytes] = []
        offsets = np.zeros(len(payloads), dtype=np.uint64)
        position = 0
        for i, (log_time, data) in enumerate(zip(log_times.tolist(), payloads, strict=True)):
            offsets[i] = position
            head = struct.pack(
                "<BQHIQQ", Opcode.MESSAGE, _MESSAGE_HEADER + len(data), channel_id,
                sequences[i], log_time, log_time,
            )
            parts += (head, data)
            position += len(head) + len(data)
        self._write_chunk(channel_id, b"".join(parts), log_times, offsets)

    def _next_sequences(self, channel_id: int, count: int) -> npt.NDArray[np.uint32]:
        first = self._sequence[channel_id]
        self._sequence[channel_id] = first + count
        return (np.arange(first, first + count, dtype=np.uint64) & 0xFFFFFFFF).astype(np.uint32)

    def _write_chunk(
        self,
        channel_id: int,
        data: bytes,
        log_times: npt.NDArray[np.int64],
        offsets: npt.NDArray[np.uint64],
    ) -> None:
        if not log_times.shape[0]:
            return
        start_time, end_time = int(log_times.min()), int(log_times.max())
        compressed = self._compressor.compress(data)
        chunk = Chunk(
            compression="zstd",
            data=compressed,
            message_start_time=start_time,
            message_end_time=end_time,
            uncompressed_crc=zlib.crc32(data),
            uncompressed_size=len(data),
        )
        chunk_offset = self._write_records(chunk)
        index_offset = self._stream.tell()
        entries = np.empty(log_times.shape[0], dtype=_INDEX_ENTRY)
        entries["log_time"] = log_times
        entries["offset"] = offsets
        body = entries.tobytes()
        head = struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 2 + 4 + len(body), channel_id, len(body))
        self._stream.write(head + body)
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=start_time,
                message_end_time=end_time,
                chunk_start_offset=chunk_offset,
                chunk_length=index_offset - chunk_offset,
                message_index_offsets={channel_id: index_offset},
                message_index_length=len(head) + len(body),
                compression="zstd",
                compressed_size=len(compressed),
                uncompressed_size=len(data),
            )
        )
        count = int(log_times.shape[0])
        self._message_counts[channel_id] += count
        self._message_count += count
        if self._start_time is None or start_time < self._start_time:
            self._start_time = start_time
        self._end_time = max(self._end_time, end_time)
        self._stream.flush()

    def finish(self) -> None:
        """Write the data end, the summary (with offsets) and the footer. Idempotent."""
        if self._finished:
            return
        self._finished = True
        self._write_records(DataEnd(data_section_crc=0))
        summary_start = self._stream.tell()
        builder = RecordBuilder()
        offsets: list[SummaryOffset] = []
        groups: list[tuple[int, list[McapRecord]]] = [
            (Opcode.SCHEMA, list(self._schemas)),
            (Opcode.CHANNEL, list(self._channels)),
            (Opcode.STATISTICS, [self._statistics()]),
            (Opcode.CHUNK_INDEX, list(self._chunk_indexes)),
            (Opcode.METADATA_INDEX, list(self._metadata_indexes)),
        ]
        for opcode, records in groups:
            if not records:
                continue
            group_start = builder.count
            for record in records:
                record.write(builder)
            offsets.append(
                SummaryOffset(
                    group_opcode=opcode,
                    group_start=summary_start + group_start,
                    group_length=builder.count - group_start,
                )
            )
        summary_offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        summary = builder.end()
        footer_head = struct.pack(
            "<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start
        )
        summary_crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._stream.write(summary)
        self._write_records(
            Footer(
                summary_start=summary_start,
                summary_offset_start=summary_offset_start,
                summary_crc=summary_crc,
            )
        )
        self._stream.write(MAGIC)
        self._stream.flush()

    def _statistics(self) -> Statistics:
        return Statistics(
            attachment_count=0,
            channel_count=len(self._channels),
            channel_message_counts=dict(self._message_counts),
            chunk_count=len(self._chunk_indexes),
            message_count=self._message_count,
            message_end_time=self._end_time,
            message_start_time=self._start_time or 0,
            metadata_count=len(self._metadata_indexes),
            schema_count=len(self._schemas),
        )
