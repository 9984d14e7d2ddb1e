"""The one TOML reader: every failure one line naming the file, in the caller's error class."""

import pytest

from spinid.errors import AirframeError, LogError
from spinid.tomlfile import read_toml


def test_reads_a_table(tmp_path):
    path = tmp_path / "ok.toml"
    path.write_text("[a]\nx = 1.5\n")
    assert read_toml(path) == {"a": {"x": 1.5}}


@pytest.mark.parametrize("error", [AirframeError, LogError])
def test_failures_raise_the_callers_error(tmp_path, error):
    with pytest.raises(error, match=r"missing\.toml: no such file$"):
        read_toml(tmp_path / "missing.toml", error)
    with pytest.raises(error, match="not a regular file"):
        read_toml(tmp_path, error)
    syntax = tmp_path / "syntax.toml"
    syntax.write_text("[a\n")
    with pytest.raises(error, match=r"syntax\.toml: not valid TOML \("):
        read_toml(syntax, error)
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"x = 1\n\x89PNG")
    with pytest.raises(error, match=r"bin\.toml: not valid TOML \(not UTF-8 text: byte 0x89 at "
                                    r"offset 6; a binary file\?\)"):
        read_toml(binary, error)
