"""Every ctypes mirror has the size, alignment, type name, field names, field order and
field offsets of the Rust type, as the Rust-generated description states them."""

import ctypes

import pytest

import wbc_channels as w

ELEM = {"u8": ctypes.c_uint8, "u32": ctypes.c_uint32, "u64": ctypes.c_uint64, "f64": ctypes.c_double}


def _by_name(rust_layout):
    return {m["name"]: m for m in rust_layout["messages"]}


def test_every_rust_message_has_a_mirror_and_back(rust_layout):
    rust = set(_by_name(rust_layout))
    python = {m.__name__ for m in w.MESSAGES}
    assert rust == python, f"only in Rust: {rust - python}; only in Python: {python - rust}"


def test_constants_match(rust_layout):
    assert rust_layout["max_joints"] == w.MAX_JOINTS
    for name, value in rust_layout["constants"].items():
        assert getattr(w, name) == value, name


def test_phase_names_match(rust_layout):
    assert list(w.PHASE_NAMES) == rust_layout["phases"]
    assert [p.value for p in w.Phase] == list(range(len(rust_layout["phases"])))
    assert [p.name.lower() for p in w.Phase] == rust_layout["phases"]


@pytest.mark.parametrize("cls", w.MESSAGES, ids=lambda c: c.__name__)
def test_layout_matches_rust(cls, rust_layout):
    rust = _by_name(rust_layout)[cls.__name__]
    assert cls.type_name() == rust["type_name"]
    assert ctypes.sizeof(cls) == rust["size"]
    assert ctypes.alignment(cls) == rust["align"]
    names = [f[0] for f in cls._fields_]
    assert names == [f["name"] for f in rust["fields"]]
    for (name, ctype), field in zip(cls._fields_, rust["fields"]):
        where = f"{cls.__name__}.{name}"
        assert getattr(cls, name).offset == field["offset"], where
        assert ctypes.sizeof(ctype) == field["size"], where
        # Element type and shape: unwrap the ctypes arrays, outermost first.
        shape, inner = [], ctype
        while hasattr(inner, "_length_"):
            shape.append(inner._length_)
            inner = inner._type_
        assert shape == field["shape"], where
        if field["elem"] in ELEM:
            assert inner is ELEM[field["elem"]], where
        else:
            assert inner.__name__ == field["elem"], where


def test_names_checksum_is_fnv1a_with_nul_separators():
    # FNV-1a 64 of "a\0", by hand: (basis ^ 0x61) * prime, then ^ 0 and * prime.
    prime, basis = 0x100000001B3, 0xCBF29CE484222325
    h = ((basis ^ 0x61) * prime) % 2**64
    h = (h * prime) % 2**64
    assert w.names_checksum(["a"]) == h
    assert w.names_checksum(["ab", "c"]) != w.names_checksum(["a", "bc"])
