"""Raster input: every PIL mode, transparency, bounded memory, broken files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageDraw

import strokes
from strokes import InputError, NothingToDrawError, PictureTooLargeError
from strokes.picture import MAX_SIDE, read_picture


def _square(mode: str, ink, paper) -> Image.Image:
    image = Image.new(mode, (120, 80), paper)
    ImageDraw.Draw(image).rectangle([30, 20, 90, 60], fill=ink)
    return image


@pytest.mark.parametrize(
    ("mode", "ink", "paper", "fmt"),
    [
        ("L", 0, 255, "png"),
        ("1", 0, 1, "png"),
        ("RGB", (0, 0, 0), (255, 255, 255), "jpeg"),
        ("RGB", (10, 20, 200), (255, 255, 255), "bmp"),
        ("RGBA", (0, 0, 0, 255), (0, 0, 0, 0), "png"),  # transparent paper: canvas white
        ("LA", (0, 255), (0, 0), "png"),
        ("P", 1, 0, "png"),
        ("I;16", 0, 65535, "tiff"),
        ("CMYK", (0, 0, 0, 255), (0, 0, 0, 0), "tiff"),
        ("F", 0.0, 1.0, "tiff"),
    ],
)
def test_modes_and_formats(tmp_path: Path, mode: str, ink, paper, fmt: str) -> None:
    image = _square(mode, ink, paper)
    if mode == "P":
        image.putpalette([255, 255, 255, 0, 0, 0] + [0] * 762)
    path = tmp_path / f"pic.{fmt}"
    image.save(path)
    pic = read_picture(path)
    assert pic.shape == (80, 120)
    assert pic.grey[5, 5] > 0.95  # paper (transparent or white) reads as white
    assert pic.grey[40, 60] < 0.8  # ink
    d = strokes.load(path, "outline", max_length=None)
    assert len(d) == 1 and d.strokes[0].closed


def test_transparent_ink_is_paper(tmp_path: Path) -> None:
    image = Image.new("RGBA", (50, 50), (255, 255, 255, 255))
    ImageDraw.Draw(image).rectangle([10, 10, 40, 40], fill=(0, 0, 0, 0))
    image.save(tmp_path / "ghost.png")
    with pytest.raises(NothingToDrawError):
        read_picture(tmp_path / "ghost.png")


def test_large_picture_is_downscaled(tmp_path: Path) -> None:
    image = _square("L", 0, 255).resize((3000, 2000))
    image.save(tmp_path / "big.png")
    pic = read_picture(tmp_path / "big.png")
    assert max(pic.shape) <= MAX_SIDE
    assert pic.source_size == (3000, 2000)
    assert pic.shape[1] / pic.shape[0] == pytest.approx(1.5, rel=0.01)


def test_huge_picture_refused_from_header(tmp_path: Path, png_of_zeros) -> None:
    path = tmp_path / "huge.png"
    png_of_zeros(path, 20000, 20000)
    with pytest.raises(PictureTooLargeError) as info:
        strokes.load(path)
    assert info.value.size == (20000, 20000)
    assert "20000x20000" in str(info.value)


def test_truncated_picture(tmp_path: Path) -> None:
    path = tmp_path / "whole.png"
    noise = np.random.default_rng(0).integers(0, 255, (200, 200), dtype=np.uint8)
    Image.fromarray(noise).save(path)
    cut = tmp_path / "cut.png"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(InputError, match="truncated"):
        strokes.load(cut)


@pytest.mark.parametrize("content", [b"", b"not a picture at all", b"\x89PNG\r\n\x1a\n garbage"])
def test_unreadable_files(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "bad.png"
    path.write_bytes(content)
    with pytest.raises(InputError):
        strokes.load(path)


def test_missing_file_and_directory(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        strokes.load(tmp_path / "missing.png")
    with pytest.raises(InputError):
        read_picture(tmp_path)


@pytest.mark.parametrize("value", [255, 0, 128])
def test_blank_picture(tmp_path: Path, value: int) -> None:
    Image.new("L", (64, 64), value).save(tmp_path / "blank.png")
    with pytest.raises(NothingToDrawError, match="blank"):
        strokes.load(tmp_path / "blank.png", "hatch")


def test_picture_arrays_are_read_only(tmp_path: Path) -> None:
    _square("L", 0, 255).save(tmp_path / "s.png")
    pic = read_picture(tmp_path / "s.png")
    with pytest.raises(ValueError):
        pic.grey[0, 0] = 0.0
