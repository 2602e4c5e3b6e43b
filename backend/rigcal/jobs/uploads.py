"""Reading uploads with a size limit, shared by the capture and sweep imports."""

from typing import BinaryIO

CHUNK_BYTES = 1 << 20


def read_limited(*, fileobj: BinaryIO, filename: str, limit_bytes: int, error_cls, what: str) -> bytes:
    """Read an upload in chunks; past limit_bytes raise error_cls (a 413) naming the file."""
    chunks, total = [], 0
    while chunk := fileobj.read(CHUNK_BYTES):
        total += len(chunk)
        if total > limit_bytes:
            raise error_cls(f"{filename} is over the {what} limit of {limit_bytes} bytes", file=filename,
                            field="file")
        chunks.append(chunk)
    return b"".join(chunks)
