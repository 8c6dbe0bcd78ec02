"""Hostile archives (FMUs, SSPs): limits on size, ratio and names, checked before extracting.

Independent truths: the sizes come from zipfile's own headers of archives built here, the bomb
member is a real deflate stream of zeros (ratio > 1000), and "nothing extracted" is checked on
the file system.
"""

from __future__ import annotations

import shutil
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import tomli_w

from cosim.cli import main
from cosim.fmi import archive
from cosim.fmi.archive import ArchiveError, Limits
from tests.cosim.conftest import write

ROOT = Path(__file__).resolve().parents[2]
ZEROS = 8 * 1024 * 1024  # 8 MiB of zeros deflate to about 8 KiB


def _zip(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return path


def _declare_size(path: Path, member: str, size: int) -> None:
    """Patch the uncompressed size of ``member`` in its local and central headers."""
    raw = bytearray(path.read_bytes())
    name = member.encode()
    # (signature, offset of the size field, offset of the name length, offset of the name)
    for sig, size_at, len_at, name_at in ((b"PK\x03\x04", 22, 26, 30), (b"PK\x01\x02", 24, 28, 46)):
        pos = raw.find(sig)
        while pos >= 0:
            (n,) = struct.unpack_from("<H", raw, pos + len_at)
            if raw[pos + name_at : pos + name_at + n] == name:
                struct.pack_into("<I", raw, pos + size_at, size)
            pos = raw.find(sig, pos + 4)
    path.write_bytes(bytes(raw))


def test_bomb_member_is_refused_by_ratio_and_nothing_is_extracted(tmp_path):
    z = _zip(tmp_path / "b.zip", {"ok.txt": b"hello", "resources/bomb.bin": bytes(ZEROS)})
    info = zipfile.ZipFile(z).getinfo("resources/bomb.bin")
    assert info.file_size / info.compress_size > 200  # the premise: a real bomb-like ratio
    found = archive.problems(z)
    assert len(found) == 1 and "resources/bomb.bin" in found[0] and "fold" in found[0]
    target = tmp_path / "x"
    with pytest.raises(ArchiveError, match="b.zip: refused: member 'resources/bomb.bin'"):
        archive.extract(z, target)
    assert not target.exists()


def test_declared_huge_member_is_refused_from_the_header_alone(tmp_path):
    z = _zip(tmp_path / "h.zip", {"big.bin": b"x" * 100, "small.txt": b"y"})
    _declare_size(z, "big.bin", 3 * 1024**3)  # 3 GiB declared, 100 bytes on disk
    assert zipfile.ZipFile(z).getinfo("big.bin").file_size == 3 * 1024**3
    found = archive.problems(z)
    assert any("'big.bin' is 3 GiB uncompressed" in f and "per member" in f for f in found), found
    assert any("in total" in f for f in found)


def test_header_understating_the_size_stops_the_extraction(tmp_path):
    z = _zip(tmp_path / "u.zip", {"a.bin": b"abc" * 1000})
    _declare_size(z, "a.bin", 10)  # claims 10 bytes, holds 3000
    assert archive.problems(z) == []
    with pytest.raises(ArchiveError, match="u.zip: .*'a.bin'"):  # zipfile's CRC check or ours
        archive.extract(z, tmp_path / "x")
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("name", ["/etc/evil", "../evil", "a/../../evil", "C:/evil", "\\evil"])
def test_members_leaving_the_folder_are_refused(tmp_path, name):
    z = tmp_path / "p.zip"
    with zipfile.ZipFile(z, "w") as zf:
        zf.writestr(zipfile.ZipInfo(name), b"x")
    found = archive.problems(z)
    assert len(found) == 1 and f"'{name}'" in found[0]
    with pytest.raises(ArchiveError):
        archive.extract(z, tmp_path / "x")
    assert not (tmp_path / "x").exists() and not (tmp_path / "evil").exists()


def test_limits_come_from_the_environment(tmp_path):
    lim = archive.limits_from_env(
        {
            "ROBOCOSIM_ZIP_MAX_MEMBER": "64K",
            "ROBOCOSIM_ZIP_MAX_TOTAL": "3M",
            "ROBOCOSIM_ZIP_MAX_RATIO": "10",
        }
    )
    assert lim == Limits(max_member=65536, max_total=3 * 1024**2, max_ratio=10.0)
    z = _zip(tmp_path / "s.zip", {"m.bin": bytes(100_000)})
    assert archive.problems(z, Limits()) == []
    assert "per member" in archive.problems(z, lim)[0]
    for var, bad in (("ROBOCOSIM_ZIP_MAX_MEMBER", "lots"), ("ROBOCOSIM_ZIP_MAX_RATIO", "0.5")):
        with pytest.raises(ArchiveError, match=var):
            archive.limits_from_env({var: bad})


def test_a_good_archive_extracts_byte_for_byte(tmp_path):
    data = {"modelDescription.xml": b"<x/>", "binaries/linux64/m.so": bytes(range(256)) * 50}
    z = _zip(tmp_path / "g.zip", data)
    out = archive.extract(z, tmp_path / "g")
    for name, content in data.items():
        assert (out / name).read_bytes() == content


def _bombed_fmu(src: Path, dst: Path) -> Path:
    shutil.copy(src, dst)
    with zipfile.ZipFile(dst, "a", zipfile.ZIP_DEFLATED) as z:
        z.writestr("resources/bomb.bin", bytes(ZEROS))
    return dst


def _config(tmp_path: Path, fmu: Path) -> Path:
    doc = {
        "simulation": {"stop": 0.2, "step": 0.1},
        "instances": {"ramp": {"fmu": str(fmu)}},
    }
    return write(tmp_path / "sys.toml", tomli_w.dumps(doc))


def test_validate_and_run_refuse_a_bombed_fmu_with_exit_2(tmp_path, fmus, capsys):
    fmu = _bombed_fmu(fmus["Ramp"], tmp_path / "Ramp.fmu")
    cfg = _config(tmp_path, fmu)
    assert main(["validate", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "instances.ramp.fmu" in err and "Ramp.fmu: refused: member 'resources/bomb.bin'" in err
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == 2
    assert "resources/bomb.bin" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_small_limit_set_in_the_environment_refuses_a_normal_fmu(tmp_path, fmus):
    cfg = _config(tmp_path, fmus["Ramp"])
    env = {"ROBOCOSIM_ZIP_MAX_MEMBER": "1K", "PATH": "/usr/bin:/bin"}
    r = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "validate", str(cfg)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2, r.stderr
    assert "ROBOCOSIM_ZIP_MAX_MEMBER" in r.stderr and "Traceback" not in r.stderr


def test_bombed_ssp_is_refused_before_extracting(tmp_path, fmus, capsys, monkeypatch):
    cfg = _config(tmp_path, fmus["Ramp"])
    ssp = tmp_path / "s.ssp"
    assert main(["export", str(cfg), str(ssp)]) == 0
    with zipfile.ZipFile(ssp, "a", zipfile.ZIP_DEFLATED) as z:
        z.writestr("resources/bomb.bin", bytes(ZEROS))
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    capsys.readouterr()
    assert main(["validate", str(ssp)]) == 2
    err = capsys.readouterr().err
    assert "s.ssp: cannot open the SSP archive: s.ssp: refused: member 'resources/bomb.bin'" in err
    assert list((tmp_path / "tmp").rglob("bomb.bin")) == []
