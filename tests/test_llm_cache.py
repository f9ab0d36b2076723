"""Prefix KV-cache files: keys change with the model file and with the static prompt,
files are written atomically and verified on load."""

import os

import pytest

from edgesched.macro.llm import cache as kv


def test_model_key_depends_on_size_head_and_tail(tmp_path):
    p = tmp_path / "m.gguf"
    data = bytearray(os.urandom(3 * kv.MIB + 17))
    p.write_bytes(data)
    k0 = kv.model_key(p)
    assert kv.model_key(p) == k0
    data[-1] ^= 1                      # last MiB
    p.write_bytes(data)
    k1 = kv.model_key(p)
    data[0] ^= 1                       # first MiB
    p.write_bytes(data)
    k2 = kv.model_key(p)
    p.write_bytes(data + b"x")         # size
    k3 = kv.model_key(p)
    assert len({k0, k1, k2, k3}) == 4
    small = tmp_path / "s.gguf"
    small.write_bytes(b"abc")
    assert kv.model_key(small) != kv.model_key(p)


def test_prompt_key_depends_on_text_tokens_and_params():
    base = kv.prompt_key("sys", [1, 2, 3], {"n_ctx": 4096})
    assert kv.prompt_key("sys", [1, 2, 3], {"n_ctx": 4096}) == base
    assert kv.prompt_key("sys!", [1, 2, 3], {"n_ctx": 4096}) != base
    assert kv.prompt_key("sys", [1, 2, 4], {"n_ctx": 4096}) != base
    assert kv.prompt_key("sys", [1, 2, 3], {"n_ctx": 2048}) != base


def test_roundtrip_and_invalidation(tmp_path):
    path = kv.cache_file(tmp_path, "m1", "p1")
    kv.save(path, "m1", "p1", [5, 6, 7], b"\x00state" * 100)
    got = kv.load(path, "m1", "p1")
    assert got is not None and got.tokens == [5, 6, 7] and got.state == b"\x00state" * 100
    assert kv.load(path, "m2", "p1") is None          # another model
    assert kv.load(path, "m1", "p2") is None          # another prompt
    assert kv.cache_file(tmp_path, "m1", "p2") != path
    assert [f.name for f in tmp_path.iterdir()] == [path.name]   # no temporary file left
    raw = bytearray(path.read_bytes())
    raw[-1] ^= 0xFF                                   # damaged state
    path.write_bytes(bytes(raw))
    assert kv.load(path, "m1", "p1") is None
    path.write_bytes(b"garbage")
    assert kv.load(path, "m1", "p1") is None
    assert kv.load(tmp_path / "missing.kv", "m1", "p1") is None


def test_failed_write_leaves_the_old_file(tmp_path, monkeypatch):
    path = kv.cache_file(tmp_path, "m", "p")
    kv.save(path, "m", "p", [1], b"old")

    def boom(*a, **k):
        raise OSError("disk full")
    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        kv.save(path, "m", "p", [1], b"new")
    monkeypatch.undo()
    assert kv.load(path, "m", "p").state == b"old"
    assert [f.name for f in tmp_path.iterdir()] == [path.name]


def test_default_cache_dir(monkeypatch, tmp_path):
    assert kv.default_cache_dir(str(tmp_path)) == tmp_path
    monkeypatch.setenv("CACHE_DIRECTORY", str(tmp_path / "sd"))
    assert kv.default_cache_dir("") == tmp_path / "sd"
    monkeypatch.delenv("CACHE_DIRECTORY")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert kv.default_cache_dir("") == tmp_path / ".cache" / "edgesched"
