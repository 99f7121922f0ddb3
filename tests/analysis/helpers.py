"""Helpers of the analysis tests: run the CLI in-process, read a PNG's size."""

from __future__ import annotations

import struct
import zlib

from xsarm_twist.cli import main


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    """Run ``xsarm-twist ARGV`` in this process; return (exit status, stdout, stderr)."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse exits on usage errors
        code = exc.code
    out, err = capsys.readouterr()
    return int(code or 0), out, err


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_size(data: bytes) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR chunk, checking the signature and the chunk's CRC."""
    assert data[:8] == PNG_SIGNATURE, "not a PNG"
    length, kind = struct.unpack(">I4s", data[8:16])
    assert kind == b"IHDR" and length == 13
    body = data[16:29]
    (crc,) = struct.unpack(">I", data[29:33])
    assert zlib.crc32(kind + body) & 0xFFFFFFFF == crc, "IHDR CRC mismatch"
    width, height = struct.unpack(">II", body[:8])
    return width, height
