"""Shell completion through click's environment protocol, as bash drives it."""

import os
import subprocess
import sys

from cli_helpers import SAMPLES


def complete(words: str, library, cwd=None) -> list[str]:
    env = {
        **os.environ,
        "_DMPCTL_COMPLETE": "bash_complete",
        "COMP_WORDS": words,
        "COMP_CWORD": str(len(words.split(" ")) - 1),
        "DMPCTL_LIBRARY": str(library),
    }
    cmd = [sys.executable, "-c", "from dmpctl.cli.main import main; main()"]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=cwd, timeout=30)
    assert r.returncode == 0 and r.stderr == "", r.stderr
    return r.stdout.split()


def test_primitive_names_from_the_library(built_library):
    assert complete("dmpctl rollout s_", built_library)[:2] == ["plain,s_1", "plain,s_2"]
    assert complete("dmpctl generalize arm", built_library) == ["plain,arm_reach"]


def test_library_option_typed_first_wins(built_library, tmp_path):
    got = complete(f"dmpctl rollout --library {built_library} arm", tmp_path / "none.h5")
    assert got == ["plain,arm_reach"]


def test_no_library_completes_nothing_quietly(tmp_path):
    assert complete("dmpctl rollout ar", tmp_path / "missing.h5") == []
    bad = tmp_path / "bad.h5"
    bad.write_text("not a library")
    assert complete("dmpctl rollout ar", bad) == []


def test_file_arguments_keep_file_completion(built_library):
    prefix = str(SAMPLES / "arm_re")
    assert complete(f"dmpctl learn {prefix}", built_library) == [f"file,{prefix}"]
    assert complete("dmpctl rollout s_1 -o ou", built_library) == ["file,ou"]
    assert complete("dmpctl inspect s_1 --demo x", built_library) == ["file,x"]


def test_inspect_offers_names_and_files(built_library):
    assert complete("dmpctl inspect s_1", built_library) == ["plain,s_1", "file,s_1"]
