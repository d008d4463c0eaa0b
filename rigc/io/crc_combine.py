"""CRC-32 of two concatenated byte strings from the CRCs of each (zlib's crc32_combine).

Why: farm workers write their frames straight into the bake's output and return the
CRC-32 of their bytes alone; the coordinator chains them in frame order without reading
the bytes back. zlib-ng (a dependency) has this in C; Python's zlib, the fallback on a platform without
zlib-ng, does not, so
this is the same GF(2) method (Mark Adler's, zlib/crc32.c): appending n zero bytes to a
CRC is a linear map, applied by squaring the one-zero-bit operator log2(8n) times.
"""

from __future__ import annotations

_POLY = 0xEDB88320  # CRC-32's reversed polynomial


def _times(matrix: list[int], vector: int) -> int:
    """The 32x32 GF(2) `matrix` (one int per column) times `vector`."""
    out, i = 0, 0
    while vector:
        if vector & 1:
            out ^= matrix[i]
        vector >>= 1
        i += 1
    return out


def _square(matrix: list[int]) -> list[int]:
    return [_times(matrix, column) for column in matrix]


def crc32_combine(crc1: int, crc2: int, len2: int) -> int:
    """crc32(a + b) from crc1 = crc32(a), crc2 = crc32(b) and len2 = len(b)."""
    if len2 <= 0:
        return crc1
    operator = [_POLY] + [1 << i for i in range(31)]  # appends one zero bit
    for _ in range(3):  # -> one zero byte
        operator = _square(operator)
    while len2:  # apply len2 zero bytes to crc1, one bit of len2 at a time
        if len2 & 1:
            crc1 = _times(operator, crc1)
        len2 >>= 1
        if len2:
            operator = _square(operator)
    return (crc1 ^ crc2) & 0xFFFFFFFF
