"""Reading what Mirage writes, with the standard library alone: 8- and 16-bit
PNGs (grey, RGB, RGBA; every filter type) and PFM float images. Shared by the
Python tests."""
import struct
import zlib

PNG_SIG = b"\x89PNG\r\n\x1a\n"


class PngError(ValueError):
    pass


def chunks(data):
    """The (type, body) chunks of a PNG, CRCs checked."""
    if data[:8] != PNG_SIG:
        raise PngError("not a PNG (bad signature)")
    pos, out = 8, []
    while pos < len(data):
        if pos + 8 > len(data):
            raise PngError("truncated PNG chunk header")
        length, ctype = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if len(body) != length or pos + 12 + length > len(data):
            raise PngError("truncated PNG chunk %r" % ctype)
        (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
        if zlib.crc32(ctype + body) & 0xFFFFFFFF != crc:
            raise PngError("bad CRC in PNG chunk %r" % ctype)
        out.append((ctype, body))
        pos += 12 + length
        if ctype == b"IEND":
            break
    if not out or out[0][0] != b"IHDR":
        raise PngError("PNG does not start with IHDR")
    if out[-1][0] != b"IEND":
        raise PngError("PNG does not end with IEND")
    return out


def header(path):
    with open(path, "rb") as f:
        data = f.read()
    ch = chunks(data)
    w, h, depth, ctype, comp, filt, interlace = struct.unpack(">IIBBBBB", ch[0][1])
    return dict(width=w, height=h, depth=depth, color_type=ctype, compression=comp,
                filter=filt, interlace=interlace, chunks=ch)


def unfilter(raw, h, stride, bpp):
    """Undo PNG's per-row filters: raw rows (a filter byte, then stride bytes) -> bytes."""
    if len(raw) != h * (stride + 1):
        raise PngError("%d bytes of image data, expected %d" % (len(raw), h * (stride + 1)))
    out = bytearray(h * stride)
    prev = bytearray(stride)
    for y in range(h):
        ftype = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        if ftype == 1:  # Sub
            for i in range(bpp, stride):
                line[i] = (line[i] + line[i - bpp]) & 0xFF
        elif ftype == 2:  # Up
            line = bytearray((a + b) & 0xFF for a, b in zip(line, prev))
        elif ftype == 3:  # Average
            for i in range(stride):
                left = line[i - bpp] if i >= bpp else 0
                line[i] = (line[i] + ((left + prev[i]) >> 1)) & 0xFF
        elif ftype == 4:  # Paeth
            for i in range(stride):
                a = line[i - bpp] if i >= bpp else 0
                b = prev[i]
                c = prev[i - bpp] if i >= bpp else 0
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if (pa <= pb and pa <= pc) else (b if pb <= pc else c))) & 0xFF
        elif ftype != 0:
            raise PngError("row %d has unknown filter type %d" % (y, ftype))
        out[y * stride:(y + 1) * stride] = line
        prev = line
    return bytes(out)


def decode_depth(path, depth):
    """A grey, RGB or RGBA non-interlaced PNG of the given bit depth (8 or 16) as
    (w, h, channels, bytes); 16-bit samples stay big-endian, as PNG stores them."""
    hd = header(path)
    w, h = hd["width"], hd["height"]
    if hd["depth"] != depth:
        raise PngError("%s: bit depth %d, expected %d" % (path, hd["depth"], depth))
    channels = {0: 1, 2: 3, 6: 4}.get(hd["color_type"])
    if channels is None:
        raise PngError("%s: colour type %d, expected grey, RGB or RGBA" % (path, hd["color_type"]))
    if hd["compression"] or hd["filter"] or hd["interlace"]:
        raise PngError("%s: unexpected compression/filter/interlace" % path)
    raw = zlib.decompress(b"".join(body for t, body in hd["chunks"] if t == b"IDAT"))
    bpp = channels * depth // 8
    try:
        return w, h, channels, unfilter(raw, h, w * bpp, bpp)
    except PngError as e:
        raise PngError("%s: %s" % (path, e)) from None


def decode(path):
    """An 8-bit grey, RGB or RGBA non-interlaced PNG as (w, h, channels, bytes)."""
    return decode_depth(path, 8)


def read_pfm(path):
    """A PFM (mirage render --float) as (w, h, list of floats, top row first, 3 per pixel)."""
    with open(path, "rb") as f:
        if f.readline().strip() != b"PF":
            raise ValueError("%s: not an RGB PFM" % path)
        w, h = (int(v) for v in f.readline().split())
        scale = float(f.readline())
        data = f.read()
    fmt = ("<" if scale < 0 else ">") + "%df" % (w * h * 3)
    vals = struct.unpack(fmt, data[:w * h * 12])
    rows = [vals[y * w * 3:(y + 1) * w * 3] for y in range(h)]
    return w, h, [v for row in reversed(rows) for v in row]
