"""Read raster pictures (PNG, JPEG, BMP, TIFF, any mode) into bounded-size float arrays.

The file header is checked before any decoding, JPEGs are decoded at a reduced scale
(:meth:`PIL.Image.Image.draft`), and the decoded picture is downscaled so that its
longest side is at most ``max_side`` pixels. Transparency is composited onto white,
the colour of a blank canvas.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageOps, UnidentifiedImageError

import safeio

from .errors import InputError, NothingToDrawError, PictureTooLargeError

__all__ = ["Picture", "read_picture", "picture_from_array", "resampled", "MAX_PIXELS", "MAX_SIDE"]

log = logging.getLogger(__name__)

#: largest picture decoded [pixels] (about 200 MB as RGBA). PIL's own guard,
#: ``Image.MAX_IMAGE_PIXELS``, is left as the process set it; tripping it is reported
#: the same way.
MAX_PIXELS = 50_000_000
#: longest side of the working copy [px]
MAX_SIDE = 1024
#: largest picture file read [bytes]: an uncompressed 50 Mpx RGBA picture at 16 bits a
#: channel is 400 MB
MAX_PICTURE_BYTES = 512_000_000

FloatImage = NDArray[np.float32]


@dataclass(frozen=True, eq=False)
class Picture:
    """A decoded picture, y down, values in [0, 1] with 1 = white (blank canvas).

    Attributes:
        rgb: (H, W, 3) colour, read-only.
        grey: (H, W) luminance (ITU-R 601 weights), read-only.
        source_size: (width, height) of the file in pixels before downscaling.
        path: file read, if any.
    """

    rgb: FloatImage
    grey: FloatImage
    source_size: tuple[int, int]
    path: Path | None = None

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of the working copy [px]."""
        return (int(self.grey.shape[0]), int(self.grey.shape[1]))

    @property
    def box(self) -> tuple[float, float, float, float]:
        """Source box in pixel index coordinates (u = column, v = row, pixel centres at
        integers): (-0.5, -0.5, W - 0.5, H - 0.5), the outer edges of the border pixels."""
        h, w = self.shape
        return (-0.5, -0.5, w - 0.5, h - 0.5)

    @property
    def contrast(self) -> float:
        """Peak-to-peak grey value, 0 for a blank picture."""
        return float(np.ptp(self.grey)) if self.grey.size else 0.0


def _readonly(array: NDArray[np.float32]) -> FloatImage:
    array = np.ascontiguousarray(array, dtype=np.float32)
    array.setflags(write=False)
    return array


def picture_from_array(array: NDArray[np.generic], max_side: int = MAX_SIDE) -> Picture:
    """Build a :class:`Picture` from an array: (H, W) grey or (H, W, 3|4) colour, either
    integers (0..255, or 0..65535 for uint16) or floats in [0, 1]."""
    data = np.asarray(array)
    if data.ndim not in (2, 3) or (data.ndim == 3 and data.shape[2] not in (1, 3, 4)):
        raise InputError(f"picture array must be (H, W) or (H, W, 3|4), got {data.shape}")
    if data.dtype == np.uint16:
        values = data.astype(np.float32) / 65535.0
    elif np.issubdtype(data.dtype, np.integer) or data.dtype == np.bool_:
        values = data.astype(np.float32) / (1.0 if data.dtype == np.bool_ else 255.0)
    else:
        values = data.astype(np.float32)
    values = np.clip(np.nan_to_num(values, nan=1.0), 0.0, 1.0)
    if values.ndim == 3 and values.shape[2] == 1:
        values = values[:, :, 0]
    if values.ndim == 3 and values.shape[2] == 4:
        alpha = values[:, :, 3:4]
        values = values[:, :, :3] * alpha + (1.0 - alpha)
    rgb = values if values.ndim == 3 else np.repeat(values[:, :, None], 3, axis=2)
    size = (int(rgb.shape[1]), int(rgb.shape[0]))
    if max(size) > max_side:
        image = Image.fromarray((rgb * 255 + 0.5).astype(np.uint8), "RGB")
        image.thumbnail((max_side, max_side), Image.Resampling.LANCZOS)
        rgb = np.asarray(image, dtype=np.float32) / 255.0
    grey = rgb @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
    return Picture(_readonly(rgb), _readonly(grey), size)


def resampled(picture: Picture, factor: float) -> Picture:
    """``picture`` resized by ``factor`` a side (Lanczos, 8 px a side at least), keeping its
    source size and path: the working copy at another pixel size."""
    h, w = picture.shape
    size = (max(8, int(round(w * factor))), max(8, int(round(h * factor))))
    image = Image.fromarray((np.asarray(picture.rgb) * 255 + 0.5).astype(np.uint8), "RGB")
    small = image.resize(size, Image.Resampling.LANCZOS)
    copy = picture_from_array(np.asarray(small), max_side=max(size))
    return replace(copy, source_size=picture.source_size, path=picture.path)


def _to_rgb_float(image: Image.Image) -> FloatImage:
    """Decode any PIL mode into (H, W, 3) floats in [0, 1] on a white background."""
    mode = image.mode
    if mode in ("I;16", "I;16L", "I;16B", "I;16N", "I"):
        data = np.asarray(image, dtype=np.float64)
        top = 65535.0 if data.max(initial=0) > 255 or mode.startswith("I;16") else 255.0
        grey = np.clip(data / top, 0.0, 1.0).astype(np.float32)
        return np.repeat(grey[:, :, None], 3, axis=2)
    if mode == "F":
        data = np.asarray(image, dtype=np.float64)
        finite = data[np.isfinite(data)]
        peak = float(finite.max(initial=0.0))
        # the scale from the finite pixels: one inf pixel must not turn the picture dark
        top = 1.0 if peak <= 1.0 else 255.0 if peak <= 255.0 else 65535.0
        data = np.nan_to_num(data, nan=top, posinf=top, neginf=0.0)  # nan: the paper
        grey = np.clip(data / top, 0.0, 1.0).astype(np.float32)
        return np.repeat(grey[:, :, None], 3, axis=2)
    has_alpha = mode in ("RGBA", "LA", "PA", "La", "RGBa") or "transparency" in image.info
    if has_alpha:
        rgba = np.asarray(image.convert("RGBA"), dtype=np.float32) / 255.0
        alpha = rgba[:, :, 3:4]
        return rgba[:, :, :3] * alpha + (1.0 - alpha)
    return np.asarray(image.convert("RGB"), dtype=np.float32) / 255.0


def _header_size(fp: BinaryIO, path: Path) -> tuple[int, int]:
    """(width, height) from the file header without PIL's size guard, for diagnostics;
    (0, 0) when no format plugin recognises it."""
    Image.init()
    fp.seek(0)
    prefix = fp.read(16)
    for fmt in Image.ID:
        factory, accept = Image.OPEN[fmt]
        if accept is not None and accept(prefix) is not True:
            continue
        fp.seek(0)
        try:
            return tuple(factory(fp, str(path)).size)  # type: ignore[return-value]
        except Exception:  # noqa: BLE001 - any plugin failure means "not this format"
            continue
    return (0, 0)


def read_picture(path: str | Path, max_side: int = MAX_SIDE) -> Picture:
    """Read a raster picture into a working copy with longest side <= ``max_side`` px.

    Raises:
        InputError: missing, unreadable, truncated or unsupported file.
        PictureTooLargeError: the header announces too many pixels.
        NothingToDrawError: the picture has no contrast (blank).
    """
    path = Path(path)
    if path.is_dir():
        raise InputError("is a directory, not a picture", path)
    try:
        fp = safeio.open_regular(path, MAX_PICTURE_BYTES, "picture")
    except FileNotFoundError as error:
        raise InputError("no such file", path) from error
    except OSError as error:
        raise InputError(safeio.read_error(error), path) from error
    with fp:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", Image.DecompressionBombWarning)
                image = Image.open(fp)
        except UnidentifiedImageError as error:
            raise InputError("not a picture PIL can read (PNG, JPEG, BMP, TIFF)", path) from error
        except (Image.DecompressionBombError, Image.DecompressionBombWarning) as error:
            raise PictureTooLargeError(_header_size(fp, path), MAX_PIXELS, path) from error
        except OSError as error:
            raise InputError(f"cannot read: {error}", path) from error
        with image:
            return _decode(image, path, max_side)


def _decode(opened: Image.Image, path: Path, max_side: int) -> Picture:
    image: Image.Image = opened
    width, height = image.size
    pixels = width * height
    is_jpeg = image.format == "JPEG"
    if width <= 0 or height <= 0:
        raise InputError(f"picture has no pixels ({width}x{height})", path)
    if pixels > MAX_PIXELS:
        raise PictureTooLargeError((width, height), MAX_PIXELS, path)
    try:
        if is_jpeg and max(width, height) > max_side:
            # decode at the smallest 1/2^k scale still at least max_side px
            scale = max_side / max(width, height)
            image.draft("RGB", (max(1, int(width * scale)), max(1, int(height * scale))))
        if getattr(image, "n_frames", 1) > 1:
            image.seek(0)
        image.load()
        image = ImageOps.exif_transpose(image) or image
        if image.mode in ("P", "PA"):
            image = image.convert("RGBA")
        elif image.mode == "1":
            image = image.convert("L")
        elif image.mode in ("CMYK", "YCbCr", "LAB", "HSV"):
            image = image.convert("RGB")
        if max(image.size) > max_side:
            factor = max(image.size) // max_side
            if factor >= 2 and image.mode in ("L", "RGB", "RGBA", "LA", "I", "F"):
                image = image.reduce(factor)
            if max(image.size) > max_side:
                image.thumbnail((max_side, max_side), Image.Resampling.LANCZOS)
        rgb = _to_rgb_float(image)
    except (OSError, ValueError, SyntaxError, EOFError) as error:
        raise InputError(f"cannot decode picture (truncated or corrupt?): {error}", path) from error
    grey = rgb @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
    picture = Picture(_readonly(rgb), _readonly(grey), (width, height), path)
    log.debug("read %s: %dx%d px, working copy %dx%d", path, width, height, *picture.shape[::-1])
    if picture.contrast < 2.0 / 255.0:
        raise NothingToDrawError("picture is blank (no contrast)", path)
    return picture
