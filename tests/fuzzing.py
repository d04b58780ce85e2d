"""Mutations of real BVH files for fuzzing the reader (shared by the Hypothesis test and
``tools/fuzz_bvh.py``, the long campaign)."""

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
