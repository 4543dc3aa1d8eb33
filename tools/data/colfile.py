#!/usr/bin/env python3
"""The project's compact column file (`.cols.xz`): a table of numbers stored column by column,
xz-compressed. The BROAD recordings of data/broad/ ship in it; this script makes them from the
CSV interchange files and is also the Python reader (tools/eval/recordings.py imports it). The
C++ reader is test/support/column_file.cpp. Only the Python standard library is needed.

Format, version 1. The file is one xz stream (any filters, integrity check); decompressed, it is,
all integers and floats little-endian:

    8 bytes   magic "MAGHCOLS"
    u32       version (1)
    u32       column count C
    u64       row count N
    f64       sample rate in Hz (0 when not known)
    u32       comment length L, then L bytes of UTF-8: the CSV's comment lines without their
              leading "# ", joined by "\\n"
    C times:  u8 type ('f': float32, 'd': float64), u8 name length, the name (ASCII)
    C times:  the column's N values, one after the other (column-major)

NaN is stored as the quiet NaN (float32 0x7fc00000, float64 0x7ff8000000000000).

Commands:
    colfile.py encode IN.csv OUT.cols.xz [--double COL ...]   a CSV with '#' comments and a header
    colfile.py broad SRC_DIR DST_DIR                          every SRC_DIR/*.csv, t_s as float64
    colfile.py verify IN.csv FILE.cols.xz                     every value equal to the CSV's, rounded to the column's type
    colfile.py digest FILE...                                 rows and CRC-32 of the values (CSV or .cols.xz)
    colfile.py to-csv FILE.cols.xz OUT.csv                    back to the CSV interchange format

The digest is zlib's CRC-32 over every value of every column, column by column, written as its
type's little-endian bytes (NaN as the quiet NaN above). Computed from a CSV, each cell is first
rounded to its column's type, so a CSV and its column file have the same digest.
"""

import argparse
import array
import lzma
import re
import struct
import sys
import zlib
from dataclasses import dataclass, field
from pathlib import Path

MAGIC = b"MAGHCOLS"
VERSION = 1
TYPE_SIZE = {"f": 4, "d": 8}
QUIET_NAN = {"f": struct.pack("<f", float("nan")), "d": struct.pack("<d", float("nan"))}
# Columns kept as float64 in the BROAD files: the time stamps (s, printed to 1 us in the CSVs, where
# float32 has steps of 15 us at 200 s).
BROAD_DOUBLE_COLUMNS = ("t_s",)


@dataclass
class ColumnFile:
    names: list
    types: list                    # 'f' or 'd' per column
    columns: list                  # array.array per column, in native byte order
    sample_rate_hz: float = 0.0
    comment: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def rows(self):
        return len(self.columns[0]) if self.columns else 0

    def column(self, name):
        return self.columns[self.names.index(name)]


def _little_endian(values):
    """The bytes of an array.array, little-endian."""
    if sys.byteorder == "little":
        return values.tobytes()
    swapped = array.array(values.typecode, values)
    swapped.byteswap()
    return swapped.tobytes()


def _canonical_bytes(values):
    """Little-endian bytes with every NaN as the quiet NaN, as stored and as digested."""
    raw = bytearray(_little_endian(values))
    size = values.itemsize
    nan = QUIET_NAN[values.typecode]
    for i, value in enumerate(values):
        if value != value:
            raw[i * size:(i + 1) * size] = nan
    return bytes(raw)


def encode(table):
    """The decompressed bytes of a column file (header and data)."""
    if len(table.names) != len(table.columns) or len(table.types) != len(table.columns):
        raise ValueError("names, types and columns differ in number")
    rows = table.rows
    out = bytearray(MAGIC)
    comment = table.comment.encode("utf-8")
    out += struct.pack("<IIQdI", VERSION, len(table.columns), rows, table.sample_rate_hz, len(comment))
    out += comment
    for name, kind in zip(table.names, table.types):
        encoded = name.encode("ascii")
        out += struct.pack("<cB", kind.encode("ascii"), len(encoded)) + encoded
    for values, kind in zip(table.columns, table.types):
        if len(values) != rows or values.typecode != kind:
            raise ValueError("every column must have the same length and its declared type")
        out += _canonical_bytes(values)
    return bytes(out)


def compress(body):
    """xz with LZMA2 at preset 9e, literals aligned to 4 bytes (lc=0, lp=2: the values are 4 or 8
    bytes wide; 4.6 % smaller than lc=3, lp=0 on BROAD 05); the dictionary just covers the data
    (the decoder allocates what the header declares, and more would not compress better)."""
    dictionary = 4096
    while dictionary < len(body):
        dictionary *= 2
    filters = [{"id": lzma.FILTER_LZMA2, "preset": 9 | lzma.PRESET_EXTREME, "dict_size": dictionary,
                "lc": 0, "lp": 2, "pb": 2}]
    return lzma.compress(body, format=lzma.FORMAT_XZ, check=lzma.CHECK_CRC64, filters=filters)


def decode(body, source="column file"):
    """A ColumnFile from the decompressed bytes."""
    def need(n):
        if offset + n > len(body):
            raise ValueError(f"{source}: truncated ({len(body)} bytes)")

    if body[:8] != MAGIC:
        raise ValueError(f"{source}: not a column file (magic {body[:8]!r})")
    offset = 8
    need(28)
    version, count, rows, rate, comment_length = struct.unpack_from("<IIQdI", body, offset)
    offset += 28
    if version != VERSION:
        raise ValueError(f"{source}: version {version}, this reader knows {VERSION}")
    need(comment_length)
    comment = body[offset:offset + comment_length].decode("utf-8")
    offset += comment_length
    names, types = [], []
    for _ in range(count):
        need(2)
        kind, length = struct.unpack_from("<cB", body, offset)
        offset += 2
        kind = kind.decode("ascii")
        if kind not in TYPE_SIZE:
            raise ValueError(f"{source}: unknown column type {kind!r}")
        need(length)
        names.append(body[offset:offset + length].decode("ascii"))
        types.append(kind)
        offset += length
    columns = []
    for kind in types:
        size = TYPE_SIZE[kind] * rows
        need(size)
        values = array.array(kind)
        values.frombytes(body[offset:offset + size])
        if sys.byteorder != "little":
            values.byteswap()
        columns.append(values)
        offset += size
    if offset != len(body):
        raise ValueError(f"{source}: {len(body) - offset} bytes after the last column")
    return ColumnFile(names, types, columns, rate, comment)


def read(path):
    """A .cols.xz file."""
    path = Path(path)
    with lzma.open(path) as f:
        return decode(f.read(), str(path))


def write(table, path):
    Path(path).write_bytes(compress(encode(table)))


_SAMPLE_RATE = re.compile(r"\bfs\s*=\s*([0-9.]+)\s*Hz")


def read_csv(path, double_columns=()):
    """A CSV interchange file as a ColumnFile: '#' comment lines, one header line, numbers ('nan'
    for NaN). Each column is float32 unless named in double_columns. The sample rate is taken from
    a comment's 'fs=... Hz' when there is one."""
    comments, names, cells = [], None, None
    with open(path) as f:
        for line in f:
            line = line.rstrip("\r\n")
            if not line:
                continue
            if line.startswith("#"):
                comments.append(line[1:].removeprefix(" "))
            elif names is None:
                names = [name.strip() for name in line.split(",")]
                cells = [[] for _ in names]
            else:
                row = line.split(",")
                if len(row) != len(names):
                    raise ValueError(f"{path}: {len(row)} cells where the header has {len(names)}: {line[:80]}")
                for column, cell in zip(cells, row):
                    column.append(float(cell))
    if names is None:
        raise ValueError(f"{path}: no header line")
    types = ["d" if name in double_columns else "f" for name in names]
    columns = [array.array(kind, column) for kind, column in zip(types, cells)]
    comment = "\n".join(comments)
    match = _SAMPLE_RATE.search(comment)
    return ColumnFile(names, types, columns, float(match.group(1)) if match else 0.0, comment)


def digest(table):
    crc = 0
    for values in table.columns:
        crc = zlib.crc32(_canonical_bytes(values), crc)
    return crc


def _format(value, kind):
    if value != value:
        return "nan"
    if kind == "d":
        return repr(value)
    # The shortest of 6 to 9 significant digits that reads back to the same float32 (9 always do).
    for digits in (6, 7, 8):
        text = "%.*g" % (digits, value)
        if struct.unpack("<f", struct.pack("<f", float(text)))[0] == value:
            return text
    return "%.9g" % value


def write_csv(table, path):
    with open(path, "w") as f:
        for line in table.comment.split("\n") if table.comment else []:
            f.write(f"# {line}\n")
        f.write(",".join(table.names) + "\n")
        for i in range(table.rows):
            f.write(",".join(_format(c[i], k) for c, k in zip(table.columns, table.types)) + "\n")


def _same(a, b):
    return a == b or (a != a and b != b)


def verify(csv_path, cols_path):
    """Every value of the column file equal to the CSV's rounded to the column's type; the header
    too. Returns a list of problems (empty when equal)."""
    table = read(cols_path)
    expected = read_csv(csv_path, [n for n, k in zip(table.names, table.types) if k == "d"])
    problems = []
    for what in ("names", "types", "comment", "sample_rate_hz"):
        if getattr(table, what) != getattr(expected, what):
            problems.append(f"{what}: {getattr(table, what)!r} vs {getattr(expected, what)!r}")
    if table.rows != expected.rows:
        problems.append(f"rows: {table.rows} vs {expected.rows}")
    if problems:
        return problems
    for name, got, want in zip(table.names, table.columns, expected.columns):
        bad = [i for i in range(len(want)) if not _same(got[i], want[i])]
        if bad:
            problems.append(f"{name}: {len(bad)} values differ, first at row {bad[0]}: {got[bad[0]]!r} vs {want[bad[0]]!r}")
    return problems


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    p = commands.add_parser("encode")
    p.add_argument("csv", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--double", nargs="*", default=list(BROAD_DOUBLE_COLUMNS), help="columns kept as float64")
    p = commands.add_parser("broad")
    p.add_argument("src", type=Path)
    p.add_argument("dst", type=Path)
    p = commands.add_parser("verify")
    p.add_argument("csv", type=Path)
    p.add_argument("cols", type=Path)
    p = commands.add_parser("digest")
    p.add_argument("files", type=Path, nargs="+")
    p = commands.add_parser("to-csv")
    p.add_argument("cols", type=Path)
    p.add_argument("out", type=Path)
    args = parser.parse_args()

    if args.command == "encode":
        write(read_csv(args.csv, args.double), args.out)
    elif args.command == "broad":
        args.dst.mkdir(parents=True, exist_ok=True)
        sources = sorted(args.src.glob("*.csv"))
        if not sources:
            sys.exit(f"colfile: no CSV in {args.src}")
        for source in sources:
            out = args.dst / (source.stem + ".cols.xz")
            table = read_csv(source, BROAD_DOUBLE_COLUMNS)
            write(table, out)
            print(f"{out}: {table.rows} rows, {source.stat().st_size} -> {out.stat().st_size} bytes, "
                  f"crc32 {digest(table):08x}")
    elif args.command == "verify":
        problems = verify(args.csv, args.cols)
        for problem in problems:
            print(f"{args.cols}: {problem}")
        if problems:
            sys.exit(1)
        print(f"{args.cols}: equal to {args.csv} rounded to each column's type")
    elif args.command == "digest":
        for path in args.files:
            table = read_csv(path, BROAD_DOUBLE_COLUMNS) if path.suffix == ".csv" else read(path)
            print(f"{path.name} {table.rows} {digest(table):08x}")
    elif args.command == "to-csv":
        write_csv(read(args.cols), args.out)


if __name__ == "__main__":
    main()
