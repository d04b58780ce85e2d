"""Mutations of real BVH files and of style models for fuzzing the readers (shared by the
Hypothesis tests and ``tools/fuzz_bvh.py``, the long campaign)."""

from __future__ import annotations

import random

MUTATIONS = ("flip_byte", "truncate", "swap_tokens", "duplicate_line", "delete_line", "insert_junk", "replace_token")
_JUNK = [b"nan", b"inf", b"-", b"{", b"}", b"\x00", b"\xff\xfe", b"1e999", b"JOINT", b"End Site", b"CHANNELS 7",
         b"Frames: 99999999999", b"\r", b"\t", b" ", b"\n", b"MOTION", b"ROOT", b"OFFSET", b"0x10", b"\xc3\xa9"]


def mutate(data: bytes, rng: random.Random, rounds: int = 1) -> bytes:
    """Apply ``rounds`` random mutations to ``data``."""
    for _ in range(rounds):
        kind = rng.choice(MUTATIONS)
        if not data:
            return rng.choice(_JUNK)
        if kind == "flip_byte":
            i = rng.randrange(len(data))
            data = data[:i] + bytes([data[i] ^ (1 << rng.randrange(8))]) + data[i + 1 :]
        elif kind == "truncate":
            data = data[: rng.randrange(len(data))]
        elif kind in ("swap_tokens", "replace_token"):
            tokens = data.split(b" ")
            i, j = rng.randrange(len(tokens)), rng.randrange(len(tokens))
            if kind == "swap_tokens":
                tokens[i], tokens[j] = tokens[j], tokens[i]
            else:
                tokens[i] = rng.choice(_JUNK)
            data = b" ".join(tokens)
        else:
            lines = data.split(b"\n")
            i = rng.randrange(len(lines))
            if kind == "duplicate_line":
                lines.insert(i, lines[i])
            elif kind == "delete_line":
                del lines[i]
            else:
                lines.insert(i, rng.choice(_JUNK))
            data = b"\n".join(lines)
    return data


# ---------------------------------------------------------------------------- style models
MODEL_MUTATIONS = ("flip_byte", "truncate", "metadata_value", "array_header", "array_values", "drop_member",
                   "duplicate_member", "extra_member", "deflate", "splice_bytes")
_JSON_JUNK: list[object] = [None, True, 0, -1, 1.5, 10**40, "", "ZXY", "x" * 300, [], [1], {}, {"a": []},
                            ["ZXY"], [["Z"]], float("nan"), "\x1b[2J", [None] * 3]
_META_KEYS = ("format", "version", "joints", "orders", "n_frames", "sources", "tilt_joint", "tilt_order")
_DESCRS = ("<f8", ">f8", "<f4", "<f16", "<i8", "|u1", "|b1", "<c16", "|O", "<U3", "|V8")


def _npy_bytes(array) -> bytes:
    import io

    import numpy as np

    buffer = io.BytesIO()
    np.save(buffer, np.asarray(array), allow_pickle=False)
    return buffer.getvalue()


def _npy_header(descr: str, shape: tuple[int, ...]) -> bytes:
    import io

    import numpy as np

    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(buffer, {"descr": descr, "fortran_order": False, "shape": shape})
    return buffer.getvalue()  # the magic string and the header


def mutate_model(data: bytes, rng: random.Random, rounds: int = 1) -> bytes:
    """Apply ``rounds`` random mutations to a ``.style`` archive: bytes, or its members
    (metadata values, .npy headers and values, members dropped, doubled, added, compressed)."""
    import io
    import json
    import warnings
    import zipfile

    import numpy as np

    for _ in range(rounds):
        kind = rng.choice(MODEL_MUTATIONS)
        if kind in ("flip_byte", "truncate", "splice_bytes") or not data:
            if not data:
                return b"PK\x03\x04"
            if kind == "flip_byte":
                i = rng.randrange(len(data))
                data = data[:i] + bytes([data[i] ^ (1 << rng.randrange(8))]) + data[i + 1 :]
            elif kind == "truncate":
                data = data[: rng.randrange(len(data))]
            else:
                i, j = sorted(rng.randrange(len(data)) for _ in range(2))
                data = data[:i] + data[j:] + data[i:j]
            continue
        try:
            with zipfile.ZipFile(io.BytesIO(data)) as zf:
                members = [(info.filename, zf.read(info)) for info in zf.infolist()]
        except Exception:  # no longer an archive: mutate the bytes instead
            data = data[: rng.randrange(len(data))] + bytes([rng.randrange(256)])
            continue
        if not members:
            continue
        k = rng.randrange(len(members))
        name, content = members[k]
        compression = zipfile.ZIP_STORED
        if kind == "metadata_value":
            meta_index = next((i for i, (n, _) in enumerate(members) if n == "metadata.npy"), None)
            if meta_index is not None:
                try:
                    meta = json.loads(np.load(io.BytesIO(members[meta_index][1])).tobytes())
                except Exception:
                    meta = {}
                if isinstance(meta, dict):
                    meta[rng.choice(_META_KEYS)] = rng.choice(_JSON_JUNK)
                text = json.dumps(meta).encode()
                members[meta_index] = ("metadata.npy", _npy_bytes(np.frombuffer(text, np.uint8)))
        elif kind == "array_header":
            shape = tuple(rng.choice([0, 1, 2, 3, 4, 9, 10**6, 10**12]) for _ in range(rng.randrange(4)))
            members[k] = (name, _npy_header(rng.choice(_DESCRS), shape) + content[128:])
        elif kind == "array_values":
            try:
                array = np.load(io.BytesIO(content), allow_pickle=False)
                if array.dtype.kind == "f" and array.size:
                    array = array.copy()
                    array.flat[rng.randrange(array.size)] = rng.choice([np.nan, np.inf, -1.0, 0.0, 1e300, 2.0, -1e9])
                    members[k] = (name, _npy_bytes(array))
            except Exception:
                pass
        elif kind == "drop_member":
            del members[k]
        elif kind == "duplicate_member":
            members.append((name, content))
        elif kind == "extra_member":
            members.append((rng.choice(["pad.npy", "euler_mean", "../x.npy", "tilt_up.npy"]), _npy_bytes(np.zeros(3))))
        else:
            compression = zipfile.ZIP_DEFLATED
        out = io.BytesIO()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # duplicate names are the point
            with zipfile.ZipFile(out, "w", compression=compression) as zf:
                for member, payload in members:
                    zf.writestr(member, payload)
        data = out.getvalue()
    return data
