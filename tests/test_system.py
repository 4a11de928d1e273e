"""Missing system libraries: recognised, named with the package that installs them, exit 2."""

import builtins
import subprocess
import sys
from pathlib import Path

import pytest

from husky_sim import system
from husky_sim.errors import InputError

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "system-deps.sh"


def test_a_missing_shared_object_is_named_with_its_debian_package():
    error = ImportError(
        "libusb-1.0.so.0: cannot open shared object file: No such file or directory"
    )
    converted = system.system_library_error(error, "open3d")
    assert isinstance(converted, InputError)
    assert str(converted) == (
        "system library libusb-1.0.so.0 is missing (needed by open3d); "
        "install it with: sudo apt-get install -y libusb-1.0-0"
    )


def test_an_unknown_library_still_gets_one_line_and_other_errors_are_left_alone():
    error = OSError("libfoo.so.3: cannot open shared object file: No such file or directory")
    assert "libfoo.so.3 is missing" in str(system.system_library_error(error))
    assert system.system_library_error(ImportError("No module named 'open3d'")) is None


def test_import_open3d_turns_a_missing_libusb_into_an_input_error(monkeypatch):
    real_import = builtins.__import__

    def failing_import(name, *args, **kwargs):
        if name == "open3d":
            raise ImportError("libusb-1.0.so.0: cannot open shared object file: No such file")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", failing_import)
    with pytest.raises(system.SystemLibraryError, match="apt-get install -y libusb-1.0-0"):
        system.import_open3d()


def test_the_set_up_check_names_the_apt_command_when_not_root(tmp_path):
    # A dpkg-query that knows no package, run as a user other than root: one line, exit 2.
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "dpkg-query").write_text("#!/bin/sh\nexit 1\n")
    (bin_dir / "id").write_text("#!/bin/sh\necho 1000\n")
    for tool in bin_dir.iterdir():
        tool.chmod(0o755)
    result = subprocess.run(
        ["bash", str(SCRIPT)],
        capture_output=True,
        text=True,
        env={"PATH": f"{bin_dir}:/usr/bin:/bin"},
        timeout=30,
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1
    assert "sudo apt-get install -y libusb-1.0-0 libegl1" in lines[0]


def test_the_set_up_check_passes_quietly_when_everything_is_installed(tmp_path):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "dpkg-query").write_text("#!/bin/sh\nprintf 'install ok installed'\n")
    (bin_dir / "dpkg-query").chmod(0o755)
    result = subprocess.run(
        ["bash", str(SCRIPT)],
        capture_output=True,
        text=True,
        env={"PATH": f"{bin_dir}:/usr/bin:/bin"},
        timeout=30,
    )
    assert (result.returncode, result.stdout, result.stderr) == (0, "", "")


def test_the_cli_reports_a_missing_library_in_one_line_with_exit_2(monkeypatch, capsys):
    from husky_sim import cli

    def needs_libusb(args):
        raise ImportError("libusb-1.0.so.0: cannot open shared object file: No such file")

    monkeypatch.setitem(cli._VERBS, "worlds", needs_libusb)
    assert cli.main(["worlds"]) == 2
    error = capsys.readouterr().err.strip()
    assert error.splitlines() == [
        "husky-sim worlds: error: system library libusb-1.0.so.0 is missing; "
        "install it with: sudo apt-get install -y libusb-1.0-0"
    ]


def test_the_cli_lets_other_import_errors_through(monkeypatch):
    from husky_sim import cli

    def broken(args):
        raise ImportError("No module named 'something'")

    monkeypatch.setitem(cli._VERBS, "worlds", broken)
    with pytest.raises(ImportError, match="something"):
        cli.main(["worlds"])


def test_a_reader_that_leaves_early_gets_no_traceback():
    # `true` exits before husky-sim writes: every write meets a closed pipe (EPIPE).
    result = subprocess.run(
        f"'{sys.executable}' -m husky_sim.cli worlds | true; exit ${{PIPESTATUS[0]}}",
        shell=True,
        executable="/bin/bash",
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert (result.returncode, result.stderr) == (0, "")
