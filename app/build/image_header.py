"""An image's size and pixel layout from its header, before it is decoded: a huge image is refused,
and counted in the memory estimate, unread (OpenCV has no header-only read; a reduced-size decode
still decodes a PNG in full).

PNG, JPEG, BMP, WebP and TIFF are read here. Each gives the width and height exactly and the bytes a
decoded pixel takes (channels x bytes per channel) as OpenCV's IMREAD_UNCHANGED gives it, or more
where the file leaves OpenCV a choice (a palette PNG may come out with alpha). Other formats (EXR)
are sized once decoded."""
from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Header:
    width: int
    height: int
    pixel_bytes: int  # channels x bytes per channel, decoded

    @property
    def decoded_bytes(self) -> int:
        return self.width * self.height * self.pixel_bytes


_PNG_CHANNELS = {0: 1, 2: 3, 3: 4, 4: 4, 6: 4}  # colour type -> channels decoded (grey + alpha comes as BGRA)
_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def _png(f) -> Header | None:
    head = f.read(33)
    if len(head) < 26 or head[12:16] != b"IHDR":
        return None
    width, height, depth, colour = struct.unpack(">IIBB", head[16:26])
    return Header(width, height, _PNG_CHANNELS.get(colour, 4) * (2 if depth == 16 else 1))


def _jpeg(f) -> Header | None:
    """The first start-of-frame segment, past any EXIF and other segments before it."""
    f.seek(2)
    while True:
        marker = f.read(2)
        if len(marker) < 2 or marker[0] != 0xFF:
            return None
        kind = marker[1]
        if kind == 0xFF:  # fill byte
            f.seek(-1, 1)
            continue
        if kind in (0x01, *range(0xD0, 0xD8)):  # markers without a length
            continue
        size = f.read(2)
        if len(size) < 2:
            return None
        length = struct.unpack(">H", size)[0]
        if kind in _JPEG_SOF:
            body = f.read(6)
            if len(body) < 6:
                return None
            precision, height, width, components = struct.unpack(">BHHB", body)
            return Header(width, height, min(components, 3) * (2 if precision > 8 else 1))
        f.seek(length - 2, 1)


def _bmp(f) -> Header | None:
    head = f.read(30)
    if len(head) < 26:
        return None
    if struct.unpack("<I", head[14:18])[0] == 12:  # OS/2 header: 16-bit sizes
        width, height, _, bits = struct.unpack("<HHHH", head[18:26])
    else:
        if len(head) < 30:
            return None
        width, height, _, bits = struct.unpack("<iiHH", head[18:30])
    return Header(abs(width), abs(height), 4 if bits == 32 else 3)


def _webp(f) -> Header | None:
    head = f.read(30)
    if len(head) < 30 or head[8:12] != b"WEBP":
        return None
    chunk = head[12:16]
    if chunk == b"VP8X":  # canvas size, 24-bit each, minus one
        width = 1 + int.from_bytes(head[24:27], "little")
        height = 1 + int.from_bytes(head[27:30], "little")
    elif chunk == b"VP8L":  # 14-bit sizes minus one, after the signature byte
        bits = int.from_bytes(head[21:25], "little")
        width, height = 1 + (bits & 0x3FFF), 1 + ((bits >> 14) & 0x3FFF)
    elif chunk == b"VP8 ":  # the key frame's 14-bit sizes
        width, height = (struct.unpack("<H", head[i:i + 2])[0] & 0x3FFF for i in (26, 28))
    else:
        return None
    return Header(width, height, 4)


_TIFF_TYPES = {3: ("H", 2), 4: ("I", 4)}  # SHORT, LONG


def _tiff(f) -> Header | None:
    """The first image directory's width, length, bits and samples per pixel."""
    order = {b"II": "<", b"MM": ">"}.get(f.read(2))
    if order is None or struct.unpack(order + "H", f.read(2))[0] != 42:
        return None
    f.seek(struct.unpack(order + "I", f.read(4))[0])
    raw = f.read(2)
    if len(raw) < 2:
        return None
    tags = {}
    for _ in range(struct.unpack(order + "H", raw)[0]):
        entry = f.read(12)
        if len(entry) < 12:
            return None
        tag, kind, count = struct.unpack(order + "HHI", entry[:8])
        if kind in _TIFF_TYPES and count >= 1:
            code, size = _TIFF_TYPES[kind]
            # values that fit sit in the entry, others (bits per sample of each channel) at an
            # offset: the first is the one wanted
            where = f.tell()
            if count * size > 4:
                f.seek(struct.unpack(order + "I", entry[8:12])[0])
                entry = entry[:8] + f.read(size)
                f.seek(where)
            tags[tag] = struct.unpack(order + code, entry[8:8 + size])[0]
    if 256 not in tags or 257 not in tags:
        return None
    bits = tags.get(258, 8)
    channels = min(tags.get(277, 1), 4)
    return Header(tags[256], tags[257], channels * max(1, -(-bits // 8)))


def image_header(path: Path) -> Header | None:
    """The header of an image file by its signature, or None (another format, or not an image)."""
    try:
        with open(path, "rb") as f:
            magic = f.read(12)
            f.seek(0)
            if magic.startswith(b"\x89PNG\r\n\x1a\n"):
                return _png(f)
            if magic.startswith(b"\xff\xd8"):
                return _jpeg(f)
            if magic.startswith(b"BM"):
                return _bmp(f)
            if magic.startswith(b"RIFF") and magic[8:12] == b"WEBP":
                return _webp(f)
            if magic[:4] in (b"II*\x00", b"MM\x00*"):
                return _tiff(f)
    except (OSError, struct.error):
        return None
    return None
