"""Reading files that come from elsewhere: a size limit, UTF-8 text, XML without DTDs.

Robot files, logs and URDFs are input from other people.  This module reads them so that a
hostile file can cost at most ``limit`` bytes of memory and a one-line error, never a hang on a
FIFO or device, a billion-laughs expansion or a fetch of an external entity (see docs/trust.md).
"""

from __future__ import annotations

import os
import stat
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Callable, NoReturn
from xml.parsers import expat

__all__ = ["InputError", "ROBOT_FILE_LIMIT", "shown_path", "read_text_limited", "read_bytes_limited", "parse_xml"]

#: Largest robot file read (bytes).  A robot file for the largest chain (n = 30) is about 5 kB;
#: 1 MiB leaves room for any amount of comments while bounding what a file can make the parser do.
ROBOT_FILE_LIMIT = 1 << 20


class InputError(ValueError):
    """A file that cannot be read safely; the message (one line) says which and why."""


def shown_path(path: str | Path) -> str:
    """``path`` for a message: as given if printable, else escaped (no control characters)."""
    s = str(path)
    return s if s.isprintable() else ascii(s)


def read_bytes_limited(path: str | Path, limit: int, what: str) -> bytes:
    """The bytes of the regular file ``path``, refused if larger than ``limit``.

    Parameters
    ----------
    path : str or Path
        The file to read.
    limit : int
        Largest accepted size in bytes.
    what : str
        What the file is ("robot file", "URDF", "log"), for the messages.

    Raises
    ------
    InputError
        ``PATH: ...`` for a missing, unreadable, non-regular (FIFO, device, folder) or too large file.
    """
    p = Path(path)
    ps = shown_path(p)
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; it is refused by fstat below
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise InputError(f"{ps}: no such {what}") from None
    except OSError as exc:
        raise InputError(f"{ps}: cannot read {what}: {exc.strerror or exc}") from None
    except ValueError:  # a NUL byte in the path
        raise InputError(f"{ps}: cannot read {what}: the path contains a NUL byte") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"{ps}: cannot read {what}: not a regular file")
        if st.st_size > limit:
            raise InputError(f"{ps}: {what} is {st.st_size} bytes, more than the limit of {limit} bytes")
        chunks, size = [], 0
        while size <= limit:  # the file may grow after fstat: read at most limit + 1 bytes
            chunk = os.read(fd, min(1 << 16, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > limit:
            raise InputError(f"{ps}: {what} is more than the limit of {limit} bytes")
        return b"".join(chunks)
    except OSError as exc:
        raise InputError(f"{ps}: cannot read {what}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


def read_text_limited(path: str | Path, limit: int, what: str) -> str:
    """The UTF-8 text of ``path`` (see :func:`read_bytes_limited`).

    Raises
    ------
    InputError
        As :func:`read_bytes_limited`, and for bytes that are not UTF-8 (with their offset).
    """
    data = read_bytes_limited(path, limit, what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"{shown_path(path)}: cannot read {what}: not UTF-8 text (byte {data[exc.start]:#04x} at offset "
            f"{exc.start})"
        ) from None


class _Refused(Exception):
    pass


def parse_xml(data: bytes | str, what: str = "XML") -> ET.Element:
    """Parse an XML document into an ElementTree element, refusing any DTD.

    A document type declaration (``<!DOCTYPE ...>``, which is where internal entities such as
    the billion laughs and external entities are declared), entity declarations and external
    entity references are refused before anything is expanded or fetched; references to
    undeclared entities are expat errors.  Only the five predefined entities and character
    references are decoded.  Comments and processing instructions are dropped.

    Parameters
    ----------
    data : bytes or str
        The document (bytes: the encoding its declaration names, else UTF-8).
    what : str
        Prefix of the messages (typically ``PATH``).

    Raises
    ------
    InputError
        ``WHAT:LINE: ...`` for a DTD, an entity declaration or malformed XML.
    """
    tb = ET.TreeBuilder()
    p = expat.ParserCreate()

    def refuse(kind: str) -> Callable[..., NoReturn]:
        def handler(*_args: object) -> NoReturn:
            raise _Refused(f"{kind} not accepted (no DTDs or entities)")

        return handler

    p.StartDoctypeDeclHandler = refuse("document type declaration (<!DOCTYPE>)")
    p.EntityDeclHandler = refuse("entity declaration")
    p.UnparsedEntityDeclHandler = refuse("entity declaration")
    p.NotationDeclHandler = refuse("notation declaration")
    p.ExternalEntityRefHandler = refuse("external entity")
    p.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    p.buffer_text = True
    p.StartElementHandler = tb.start
    p.EndElementHandler = tb.end
    p.CharacterDataHandler = tb.data
    try:
        p.Parse(data, True)
        return tb.close()
    except _Refused as exc:
        raise InputError(f"{what}:{p.CurrentLineNumber}: {exc}") from None
    except expat.ExpatError as exc:
        raise InputError(f"{what}:{exc.lineno}: malformed XML: {expat.ErrorString(exc.code)}") from None
    except (RecursionError, MemoryError):
        raise InputError(f"{what}: XML nested too deeply") from None
