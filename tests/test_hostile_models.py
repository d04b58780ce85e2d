"""Hostile style models: zip bombs, forged shapes and dtypes, hostile metadata; fitting and
saving never make a model that cannot be loaded; mutated models load or raise ModelError."""

from __future__ import annotations

import io
import json
import random
import struct
import subprocess
import sys
import warnings
import zipfile
import zlib

import numpy as np
import pytest
from conftest import bandai
from fuzzing import mutate_model
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from make_fixtures import chain_skeleton, random_motion
from test_hostile_input import run_cli, user_error

import motionstyle as ms
from motionstyle.model import StyleModel, fit_style_model, load_reference, load_style_model, save_style_model
from motionstyle.stats import Gaussians


@pytest.fixture(scope="module")
def good_model(tmp_path_factory) -> bytes:
    path = tmp_path_factory.mktemp("model") / "good.style"
    save_style_model(fit_style_model([random_motion(chain_skeleton(3), seed=40)]), path)
    return path.read_bytes()


def _members(data: bytes) -> dict[str, bytes]:
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        return {info.filename: zf.read(info) for info in zf.infolist()}


def _archive(path, members: dict[str, bytes], compression=zipfile.ZIP_STORED):
    with zipfile.ZipFile(path, "w", compression=compression) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def _npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


def _with_metadata(good: bytes, **changes) -> dict[str, bytes]:
    members = _members(good)
    meta = json.loads(np.load(io.BytesIO(members["metadata.npy"])).tobytes())
    meta |= changes
    members["metadata.npy"] = _npy(np.frombuffer(json.dumps(meta).encode(), np.uint8))
    return members


def _load_in_subprocess(path, limit=2 << 30) -> subprocess.CompletedProcess:
    code = (f"import resource, sys; resource.setrlimit(resource.RLIMIT_AS, ({limit}, {limit})); "
            "from motionstyle.model import load_style_model\n"
            "try:\n  load_style_model(sys.argv[1])\n"
            "except Exception as exc:\n  print(type(exc).__name__, exc)")
    return subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=60)


# ----------------------------------------------------------------------------- 8. zip bombs
def _deflated_zeros(head: bytes, zeros: int) -> bytes:
    """A raw deflate stream of ``head`` and ``zeros`` zero bytes, built from one compressed MiB
    repeated (each ends with a full flush, so the pieces are independent): about 1/1000 the size."""
    compressor = zlib.compressobj(9, zlib.DEFLATED, -15)
    start = compressor.compress(head) + compressor.flush(zlib.Z_FULL_FLUSH)
    piece = compressor.compress(bytes(1 << 20)) + compressor.flush(zlib.Z_FULL_FLUSH)
    rest = compressor.compress(bytes(zeros & ((1 << 20) - 1)))
    return start + piece * (zeros >> 20) + rest + compressor.flush(zlib.Z_FINISH)


def _zip(path, members: dict[str, bytes], bomb: tuple[str, bytes, int, int]) -> None:
    """A zip of ``members`` (stored) and one deflated member ``(name, data, declared size, CRC)``,
    written by hand since :mod:`zipfile` would inflate it to check it."""
    entries = [(name, data, len(data), 0, zlib.crc32(data)) for name, data in members.items()]
    entries.append((bomb[0], bomb[1], bomb[2], 8, bomb[3]))
    local, central = bytearray(), bytearray()
    for name, data, size, method, crc in entries:
        fields = struct.pack("<HHHHIIIHH", 0, method, 0, 0x21, crc, len(data), size, len(name), 0)
        central += b"PK\x01\x02" + struct.pack("<HH", 20, 20) + fields[:-2] + struct.pack("<HHHHII", 0, 0, 0, 0, 0,
                                                                                          len(local)) + name.encode()
        local += b"PK\x03\x04" + struct.pack("<H", 20) + fields + name.encode() + data
    end = struct.pack("<HHHHIIH", 0, 0, len(entries), len(entries), len(central), len(local), 0)
    path.write_bytes(bytes(local + central) + b"PK\x05\x06" + end)


def _bomb(path, good: bytes, name: str, size: int) -> None:
    """``good`` plus a member ``name`` that inflates to ``size`` bytes, an .npy that says so."""
    members = {k: v for k, v in _members(good).items() if k != name}
    descr, count = ("|u1", size - 128) if name == "pad.npy" else ("<f8", (size - 128) // 8)
    head = _npy_header_bytes(descr, (count,))
    assert len(head) == 128  # np.save's header: the array fills the rest of the member
    zeros = size - len(head)
    crc = zlib.crc32(bytes(zeros), zlib.crc32(head)) if size <= 64 << 20 else 0  # 0: never reached
    _zip(path, members, (name, _deflated_zeros(head, zeros), size, crc))


def _npy_header_bytes(descr: str, shape: tuple[int, ...]) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(buffer, {"descr": descr, "fortran_order": False, "shape": shape})
    return buffer.getvalue()  # the magic string and the header


def test_8_the_bomb_builder_builds_what_it_says(tmp_path, good_model):
    _bomb(tmp_path / "small.style", good_model, "pad.npy", 3 << 20)
    with zipfile.ZipFile(tmp_path / "small.style") as zf:
        info = zf.getinfo("pad.npy")
        assert info.file_size == 3 << 20 and info.compress_size < 20_000
        array = np.load(io.BytesIO(zf.open(info).read(info.file_size)))
    assert array.dtype == np.uint8 and array.size == (3 << 20) - 128 and not array.any()


@pytest.mark.parametrize("name", ["pad.npy", "euler_cov.npy"], ids=["extra-member", "inflated-member"])
def test_8_a_zip_bomb_is_refused_before_it_is_inflated(tmp_path, good_model, name):
    path = tmp_path / "bomb.style"
    _bomb(path, good_model, name, 3 << 30)  # 3 GiB inflated, 3 MB on disk
    assert path.stat().st_size < 4 << 20
    proc = _load_in_subprocess(path, limit=2 << 30)
    assert proc.stdout.startswith("ModelError"), proc.stdout + proc.stderr[-2000:]
    assert ("unknown member 'pad.npy'" if name == "pad.npy" else "declares") in proc.stdout
    user_error(run_cli("transfer", bandai("walk_normal_001"), "--style", path, "-o", tmp_path / "o.bvh",
                       limits={"RLIMIT_AS": 2 << 30}), "bomb.style")


def test_8_the_central_directory_is_bounded_before_it_is_read(tmp_path, good_model):
    members = _members(good_model) | {f"junk{k}.npy": b"" for k in range(5000)}
    path = _archive(tmp_path / "many.style", members)
    with pytest.raises(ms.ModelError, match=rf"an archive of {len(members)} entries"):
        load_style_model(path)


# ----------------------------------------------------------------------------- 9. forged content
def _forged(good: bytes, key: str, array: np.ndarray) -> dict[str, bytes]:
    return _members(good) | {f"{key}.npy": _npy(array)}


def _array(good: bytes, key: str) -> np.ndarray:
    return np.load(io.BytesIO(_members(good)[f"{key}.npy"]))


def _header_only(shape) -> bytes:
    """An .npy header declaring ``shape`` float64, with no data after it."""
    return _npy_header_bytes("<f8", shape)


def _metadata_text(good: bytes, old: bytes, new: bytes) -> dict[str, bytes]:
    members = _members(good)
    text = np.load(io.BytesIO(members["metadata.npy"])).tobytes()
    assert old in text
    return members | {"metadata.npy": _npy(np.frombuffer(text.replace(old, new), np.uint8))}


def _duplicated(good: bytes, name: str) -> bytes:
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zipfile warns of the duplicate name: the point here
        with zipfile.ZipFile(buffer, "w") as zf:
            for key, data in _members(good).items():
                zf.writestr(key, data)
            zf.writestr(name, _npy(np.zeros((3, 3))))
    return buffer.getvalue()


CASES = {
    "forged-shape": (lambda g: _members(g) | {"euler_mean.npy": _header_only((10**9, 3))}, "has shape"),
    "shape-mismatch": (lambda g: _forged(g, "euler_mean", np.zeros((4, 3))), "has shape"),
    "float128": (lambda g: _forged(g, "euler_cov", np.tile(np.eye(3, dtype=np.longdouble), (3, 1, 1))), "float"),
    "float32": (lambda g: _forged(g, "euler_cov", np.tile(np.eye(3, dtype=np.float32), (3, 1, 1))), "float"),
    "object": (lambda g: _members(g) | {"euler_mean.npy": _npy(np.zeros((3, 3))).replace(b"<f8", b"|O8")},
               "expected|damaged"),
    "truncated-array": (lambda g: _members(g) | {"euler_mean.npy": _npy(np.zeros((3, 3)))[:-8]}, "truncated"),
    "nested-json": (lambda g: _members(g) | {"metadata.npy": _npy(np.frombuffer(b"[" * 100_000, np.uint8))},
                    "corrupt metadata"),
    "5000-digit-n_frames": (lambda g: _metadata_text(g, b'"n_frames": 200', b'"n_frames": ' + b"9" * 5000),
                            "corrupt metadata"),
    "huge-n_frames": (lambda g: _with_metadata(g, n_frames=10**40), "n_frames must be"),
    "orders-not-strings": (lambda g: _with_metadata(g, orders=[["Z"], ["X"], ["Y"]]), "rotation order"),
    "tilt-order-list": (lambda g: _with_metadata(g, tilt_joint="J0", tilt_order=["ZXY"]), "tilt_joint"),
    "sources-not-strings": (lambda g: _with_metadata(g, sources=[{"a": 1}]), "sources"),
    "control-in-joint": (lambda g: _with_metadata(g, joints=["J0", "J\x1b[2J", "J2"]), "control character"),
    "unknown-member": (lambda g: {**_members(g), "x": b""}, "unknown member 'x'"),
    "duplicate-member": (lambda g: _duplicated(g, "euler_mean.npy"), "appears twice"),
    "huge-mean": (lambda g: _forged(g, "euler_mean", np.full((3, 3), 1e300)), "beyond"),
    "gimbal-fraction": (lambda g: _forged(g, "euler_gimbal", np.full(3, 5.0)), "fractions outside"),
    "tilt-without-arrays": (lambda g: {k: v for k, v in _members(g).items() if not k.startswith("tilt_")},
                            "missing array 'tilt_anchor'"),
    "empty-tilt-joint": (lambda g: _with_metadata(g, tilt_joint=""), "tilt_joint must be"),  # found by fuzzing
    "metadata-not-bytes": (lambda g: _members(g) | {"metadata.npy": _npy(np.zeros(4))}, "metadata"),
    "rest-not-unit": (lambda g: _forged(g, "rest_rotations", np.tile([0.0, 0.0, 0.0, 2.0], (3, 1))),
                      "'rest_rotations' holds non-unit quaternions"),
    "rest-huge": (lambda g: _forged(g, "rest_translations", np.full((3, 3), 1e300)), "beyond"),
    "rest-spread": (lambda g: _forged(g, "rest_spread", np.full(3, 500.0)), "outside 0..180"),
    "rest-in-part": (lambda g: {k: v for k, v in _members(g).items() if k != "rest_posed.npy"},
                     "missing array 'rest_posed'"),
    "rest-without-rig": (lambda g: _with_metadata(g, hierarchy=None), "unexpected array 'rest_"),
    "sway-tilt-in-part": (lambda g: {k: v for k, v in _members(g).items() if k != "sway_tilt_cov.npy"},
                          "missing array 'sway_tilt_cov'"),
    "sway-tilt-not-cov": (lambda g: _forged(g, "sway_tilt_cov", -np.eye(3)[None]), "not a covariance"),
    "rest-not-offsets": (lambda g: _forged(g, "rest_translations", _array(g, "rest_translations") + 1.0),
                         "'rest_translations' does not hold its rig's OFFSETs"),
    "orders-against-rig": (lambda g: _with_metadata(g, orders=["XYZ"] * 3), "has rotation order XYZ, its rig"),
    "parented-without-jerks": (lambda g: {k: v for k, v in _members(g).items() if not k.startswith("parented_jerk")},
                               "'rotvec_jerk_cov' comes without 'parented_jerk_cov'"),
    "parented-in-part": (lambda g: {k: v for k, v in _members(g).items() if k != "parented_anchor.npy"},
                         "missing array 'parented_anchor'"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_9_forged_models_are_model_errors(tmp_path, good_model, case):
    build, message = CASES[case]
    built = build(good_model)
    path = tmp_path / f"{case}.style"
    if isinstance(built, bytes):
        path.write_bytes(built)
    else:
        _archive(path, built)
    with pytest.raises(ms.ModelError, match=message):
        load_style_model(path)


def test_9_forged_models_are_exit_2_on_the_command_line(tmp_path, good_model):
    walk = tmp_path / "walk.bvh"
    ms.write_bvh(random_motion(chain_skeleton(3), seed=41), walk)
    for case in ("forged-shape", "float128", "nested-json", "5000-digit-n_frames"):
        path = _archive(tmp_path / f"{case}.style", CASES[case][0](good_model))
        user_error(run_cli("transfer", walk, "--style", path, "-o", tmp_path / "o.bvh",
                           limits={"RLIMIT_AS": 2 << 30}), f"{case}.style")
    assert not (tmp_path / "o.bvh").exists()


def test_9_a_real_model_still_loads_from_a_file_and_a_pipe(tmp_path, good_model):
    path = tmp_path / "good.style"
    path.write_bytes(good_model)
    model = load_style_model(path)
    proc = subprocess.Popen(["cat", str(path)], stdout=subprocess.PIPE)
    try:
        piped = load_reference(f"/dev/fd/{proc.stdout.fileno()}")
    finally:
        proc.stdout.close()
        proc.wait()
    assert isinstance(piped, StyleModel) and piped.joints == model.joints
    assert np.array_equal(piped.stats("euler").cov, model.stats("euler").cov)


# ----------------------------------------------------------------------------- 6. fitting and saving
def test_6_fit_refuses_absurd_rotations_naming_the_joint_and_frames():
    motion = random_motion(chain_skeleton(3), 100, seed=1)
    values = np.array(motion.channels)
    values[[20, 22, 30], motion.skeleton.rotation_index[1, 0]] = 1e308
    with pytest.raises(ms.ModelError, match=r"proud.bvh: joint 'J1' has rotations .* in frames 21-31 \(3 frames\)"):
        fit_style_model([motion.with_channels(values)], ["proud.bvh"])
    values[20, 3] = np.nan
    with pytest.raises(ms.ModelError, match=r"clip 2: joint 'J0'"):
        fit_style_model([motion, motion.with_channels(values)])


def test_6_save_refuses_a_model_it_could_not_load(tmp_path):
    model = fit_style_model([random_motion(chain_skeleton(3), seed=2)])
    space, gaussians = model.spaces["euler"]
    broken = Gaussians(gaussians.names, gaussians.mean, gaussians.cov * np.inf, gaussians.n_frames)
    bad = StyleModel(model.joints, model.orders, model.spaces | {"euler": (space, broken)}, model.sources)
    with pytest.raises(ms.ModelError, match=r"array 'euler_cov' has NaN or infinite values \(joint 'J0'\)"):
        save_style_model(bad, tmp_path / "bad.style")
    assert not (tmp_path / "bad.style").exists()


def test_6_a_fitted_model_of_large_but_valid_rotations_round_trips(tmp_path):
    motion = random_motion(chain_skeleton(3), 100, seed=3)
    values = np.array(motion.channels)
    values[50, motion.skeleton.rotation_index[2, 1]] = 999_999.0
    model = fit_style_model([motion.with_channels(values)])
    save_style_model(model, tmp_path / "big.style")
    loaded = load_style_model(tmp_path / "big.style")
    assert np.array_equal(loaded.stats("euler").cov, model.stats("euler").cov)


# ----------------------------------------------------------------------------- fuzzing
@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@pytest.mark.slow
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), rounds=st.integers(1, 3))
def test_mutated_models_load_or_raise_model_error(good_model, scratch, seed, rounds):
    path = scratch / "case.style"
    path.write_bytes(mutate_model(good_model, random.Random(seed), rounds))
    try:
        model = load_style_model(path)
    except ms.ModelError as exc:
        assert str(exc).startswith(str(path)) and "\n" not in str(exc)
    else:
        assert isinstance(model, StyleModel)
        assert all(np.isfinite(model.stats(s).cov).all() for s in model.spaces)


def test_forged_acceleration_statistics_are_refused(good_model, tmp_path):
    """A mean jitter no covariance can give (it would blow the jitter budget up to infinity), or a
    jitter covariance without its mean length, is a ModelError, not a LinAlgError later."""
    members = _members(good_model)
    assert "rotvec_jerk_cov.npy" in members and "rotvec_jerk_norm.npy" in members
    tiny = dict(members)
    tiny["rotvec_jerk_cov.npy"] = _npy(np.tile(np.eye(3) * 1e-320, (3, 1, 1)))
    tiny["rotvec_jerk_norm.npy"] = _npy(np.full(3, 1e4))
    with pytest.raises(ms.ModelError, match="rotvec_jerk_norm.*lengths no acceleration statistics can give"):
        load_style_model(_archive(tmp_path / "tiny.style", tiny))
    lone = {k: v for k, v in members.items() if k != "euler_jerk_norm.npy"}
    with pytest.raises(ms.ModelError, match="'euler_jerk_cov' comes without 'euler_jerk_norm'"):
        load_style_model(_archive(tmp_path / "lone.style", lone))


def test_a_model_without_acceleration_statistics_is_used_with_a_warning(good_model, tmp_path):
    old = {k: v for k, v in _members(good_model).items() if "_jerk_" not in k}
    model = load_style_model(_archive(tmp_path / "old.style", old))
    clip = random_motion(chain_skeleton(3), seed=41)
    with pytest.warns(ms.MotionStyleWarning, match="no acceleration statistics"):
        ms.StyleTransfer(timing="keep").fit(clip, model)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ms.MotionStyleWarning)
        ms.StyleTransfer(jitter="off", timing="keep").fit(clip, model)
