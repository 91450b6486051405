"""Shared fixtures: small generated pictures with known answers."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageDraw


def draw_picture(path: Path, size: tuple[int, int], paint, mode: str = "L") -> Path:
    """Create a white picture, let ``paint(draw)`` draw on it, save it to ``path``."""
    image = Image.new(mode, size, "white")
    paint(ImageDraw.Draw(image))
    image.save(path)
    return path


@pytest.fixture
def square_outline(tmp_path: Path) -> Path:
    """A 3 px thin black square outline, 120 px side, on a 200 px white picture."""
    return draw_picture(
        tmp_path / "square.png",
        (200, 200),
        lambda d: d.rectangle([40, 40, 160, 160], outline=0, width=3),
    )


@pytest.fixture
def filled_square(tmp_path: Path) -> Path:
    """A filled black square, 120 px side."""
    return draw_picture(
        tmp_path / "filled.png", (200, 200), lambda d: d.rectangle([40, 40, 160, 160], fill=0)
    )


@pytest.fixture
def thick_line(tmp_path: Path) -> Path:
    """One horizontal 7 px thick line from x = 20 to 180 at y = 100."""
    return draw_picture(
        tmp_path / "line.png", (200, 200), lambda d: d.line([20, 100, 180, 100], fill=0, width=7)
    )


@pytest.fixture
def grey_ramp() -> np.ndarray:
    """Grey ramp, white on the left to black on the right, 128 x 256 px."""
    return np.tile(np.linspace(1.0, 0.0, 256), (128, 1))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def png_of_zeros():
    """Writer of a valid 1-bit PNG of any size with all-zero pixels, streamed (small file)."""

    def write(path: Path, width: int, height: int) -> None:
        def chunk(kind: bytes, data: bytes) -> bytes:
            crc = struct.pack(">I", zlib.crc32(kind + data))
            return struct.pack(">I", len(data)) + kind + data + crc

        row = b"\x00" * (1 + (width + 7) // 8)
        comp = zlib.compressobj(9)
        body = b"".join(comp.compress(row) for _ in range(height)) + comp.flush()
        ihdr = struct.pack(">IIBBBBB", width, height, 1, 0, 0, 0, 0)
        path.write_bytes(
            b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", body) + chunk(b"IEND", b"")
        )

    return write
