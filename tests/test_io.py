import os

import pytest

from uniexo.io import _host_tag, atomic_path, write_json


def test_atomic_dir_replaces_only_on_success(tmp_path):
    out = tmp_path / "artifacts" / "data"
    with atomic_path(out) as tmp:
        tmp.mkdir()
        (tmp / "a.txt").write_text("first")
    assert (out / "a.txt").read_text() == "first"
    with pytest.raises(RuntimeError):
        with atomic_path(out) as tmp:
            tmp.mkdir()
            (tmp / "a.txt").write_text("half")
            raise RuntimeError("stage failed")
    assert (out / "a.txt").read_text() == "first"  # the old output is untouched
    assert sorted(p.name for p in out.parent.iterdir()) == ["data"]  # no temp leftovers


def test_atomic_write_that_writes_nothing_fails(tmp_path):
    with pytest.raises(FileNotFoundError):
        with atomic_path(tmp_path / "x.json"):
            pass
    assert list(tmp_path.iterdir()) == []


def test_write_json(tmp_path):
    import numpy as np

    write_json(tmp_path / "m.json", {"a": np.float32(1.5), "b": np.arange(2)})
    assert (tmp_path / "m.json").read_text().count("1.5") == 1


def _dead_pid() -> int:
    import subprocess
    import sys

    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_sigkill_during_a_write_leaves_a_temp_that_the_next_write_removes(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "m.json"
    started = tmp_path / "started"
    code = (
        "import sys, time\nfrom pathlib import Path\nfrom uniexo.io import atomic_path\n"
        "with atomic_path(sys.argv[1]) as tmp:\n"
        "    tmp.write_text('half')\n    Path(sys.argv[2]).touch()\n    time.sleep(60)\n"
    )
    child = subprocess.Popen([sys.executable, "-c", code, str(out), str(started)])
    try:
        deadline = time.monotonic() + 30
        while not started.exists():
            assert child.poll() is None and time.monotonic() < deadline, "writer did not start"
            time.sleep(0.05)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()
    assert len(_leftovers(tmp_path)) == 1  # the killed writer could not clean up
    write_json(out, {"a": 1})
    assert _leftovers(tmp_path) == [] and out.exists()


def test_stale_temps_of_dead_writers_are_removed_on_the_next_write(tmp_path):
    stale = tmp_path / f".m.json.pid{_dead_pid()}-{_host_tag()}.abc_123.tmp"
    (stale / "m.json").mkdir(parents=True)
    # a writer of a unique name (a pending journal) never writes that name again
    other = tmp_path / f".run-1a2b.json.pid{_dead_pid()}-{_host_tag()}.abc_123.tmp"
    other.mkdir()
    unrelated = tmp_path / ".other.json.abc_123.tmp"  # no pid, another name, recent: left alone
    unrelated.mkdir()
    write_json(tmp_path / "m.json", {"a": 1})
    assert not stale.exists() and not other.exists() and unrelated.exists()


def test_a_live_writers_temp_is_kept(tmp_path):
    import subprocess
    import sys

    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        live = tmp_path / f".m.json.pid{child.pid}-{_host_tag()}.abc_123.tmp"
        live.mkdir()
        write_json(tmp_path / "m.json", {"a": 1})
        assert live.exists()
    finally:
        child.kill()
        child.wait()


def test_a_concurrent_write_in_this_process_keeps_the_other_temp(tmp_path):
    out = tmp_path / "m.json"
    with atomic_path(out) as tmp:
        tmp.write_text("outer")
        write_json(out, {"inner": 1})
        assert tmp.exists()
    assert out.read_text() == "outer" and _leftovers(tmp_path) == []


@pytest.mark.skipif(not os.path.exists("/proc/self/stat"), reason="process start times come from Linux /proc")
def test_a_reused_pid_does_not_keep_a_stale_temp(tmp_path):

    stale = tmp_path / f".m.json.pid{os.getppid()}-{_host_tag()}.abc_123.tmp"  # a running pid ...
    stale.mkdir()
    os.utime(stale, (0, 0))  # ... that started long after this folder was made
    write_json(tmp_path / "m.json", {"a": 1})
    assert not stale.exists()


def test_pidless_temps_are_removed_only_when_old(tmp_path):
    import time

    from uniexo.io import STALE_AGE_S, remove_stale_temps

    old, recent = tmp_path / ".m.json.abcd1234.tmp", tmp_path / ".m.json.efgh5678.tmp"
    old.mkdir()
    recent.mkdir()
    os.utime(old, (time.time() - STALE_AGE_S - 60,) * 2)
    assert remove_stale_temps(tmp_path / "m.json") == [old]
    assert recent.exists()


def test_another_hosts_temp_is_judged_by_age_not_by_its_pid(tmp_path):
    import time

    from uniexo.io import STALE_AGE_S, remove_stale_temps

    foreign = tmp_path / f".m.json.pid{_dead_pid()}-{'0' * 8 if _host_tag() != '0' * 8 else '1' * 8}.abc_123.tmp"
    foreign.mkdir()  # its pid may well run on that host: keep it while recent
    assert remove_stale_temps(tmp_path / "m.json") == [] and foreign.exists()
    os.utime(foreign, (time.time() - STALE_AGE_S - 60,) * 2)
    assert remove_stale_temps(tmp_path / "m.json") == [foreign]


def test_a_failed_rename_keeps_the_old_file_whole(tmp_path, monkeypatch):
    """The new file is renamed over the old one (no unlink first): a write cut off at the rename leaves the old."""
    import os

    out = tmp_path / "last.pt"
    out.write_text("old state")

    def cut(*_args):
        raise OSError("killed at the rename")

    monkeypatch.setattr(os, "replace", cut)
    with pytest.raises(OSError, match="killed"):
        with atomic_path(out) as tmp:
            tmp.write_text("new state")
    assert out.read_text() == "old state"


def test_a_failed_folder_swap_puts_the_old_folder_back(tmp_path, monkeypatch):
    import os

    out = tmp_path / "aggregate"
    out.mkdir()
    (out / "shard").write_text("old")
    real, calls = os.replace, []

    def second_fails(src, dst):
        calls.append(dst)
        if len(calls) == 2:
            raise OSError("killed at the second rename")
        return real(src, dst)

    monkeypatch.setattr(os, "replace", second_fails)
    with pytest.raises(OSError, match="second rename"):
        with atomic_path(out) as tmp:
            tmp.mkdir()
            (tmp / "shard").write_text("new")
    assert (out / "shard").read_text() == "old"


class _RunsCode:
    def __reduce__(self):
        return (print, ("this ran while loading",))


def test_read_checkpoint_refuses_a_pickle_that_would_run_code(tmp_path, capsys):
    import torch

    from uniexo.errors import InputError
    from uniexo.io import read_checkpoint

    crafted = tmp_path / "model.pt"
    torch.save({"actor_state_dict": {}, "payload": _RunsCode()}, crafted)
    with pytest.raises(InputError, match="refused to load") as err:
        read_checkpoint(crafted)
    assert str(crafted) in str(err.value) and "this ran" not in capsys.readouterr().out


def test_read_checkpoint_names_a_truncated_or_missing_file(tmp_path):
    import torch

    from uniexo.errors import InputError
    from uniexo.io import read_checkpoint

    good = tmp_path / "last.pt"
    torch.save({"w": torch.ones(3), "step": 4, "name": ("a", 1.5)}, good)
    assert read_checkpoint(good)["step"] == 4
    cut = tmp_path / "cut.pt"
    cut.write_bytes(good.read_bytes()[:100])
    with pytest.raises(InputError, match="not a readable") as err:
        read_checkpoint(cut)
    assert str(cut) in str(err.value)
    with pytest.raises(InputError, match="checkpoint not found"):
        read_checkpoint(tmp_path / "absent.pt")


def test_a_full_disk_names_the_file_and_leaves_nothing(tmp_path):
    import errno

    out = tmp_path / "student.pt"
    with pytest.raises(OSError, match=rf"no space left .*{out.name}") as info:
        with atomic_path(out) as tmp:
            tmp.write_text("half")
            raise OSError(errno.ENOSPC, "No space left on device")
    assert info.value.errno == errno.ENOSPC and not out.exists() and list(tmp_path.iterdir()) == []


def test_a_file_that_is_not_parquet_is_named(tmp_path):
    from uniexo.errors import InputError
    from uniexo.motion.schema import read_motion

    bad = tmp_path / "train.parquet"
    bad.write_text("clip_id,frame\nwalk,0\n")  # a CSV under a Parquet name
    with pytest.raises(InputError, match="not a readable Parquet motion table") as info:
        read_motion(bad)
    assert str(bad) in str(info.value)
