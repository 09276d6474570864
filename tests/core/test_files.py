"""write_atomic: a reader sees the old file or the new one, whatever happens to the writer."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from skillweave.core.files import file_sha256, write_atomic

ROOT = Path(__file__).resolve().parents[2]


def test_failed_writer_leaves_the_old_file_and_no_temporary(tmp_path):
    p = write_atomic(tmp_path / "a.json", '{"v": 1}')
    assert p.read_text() == '{"v": 1}'

    def half(tmp: Path) -> None:
        tmp.write_bytes(b'{"v": 2, "tor')
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        write_atomic(p, half)
    assert p.read_text() == '{"v": 1}' and sorted(x.name for x in tmp_path.iterdir()) == ["a.json"]
    write_atomic(p, b"\x00\x01", durable=False)
    assert p.read_bytes() == b"\x00\x01"


def test_kill_9_mid_write_leaves_the_old_file_whole(tmp_path):
    target = tmp_path / "blob.bin"
    write_atomic(target, b"old" * 1000)
    old = file_sha256(target)
    script = (
        "import sys, time\n"
        "from pathlib import Path\n"
        "from skillweave.core.files import write_atomic\n"
        "def slow(tmp):\n"
        "    with open(tmp, 'wb') as f:\n"
        "        f.write(b'new' * 1000); f.flush()\n"
        "        print('writing', flush=True); time.sleep(60)\n"
        "write_atomic(Path(sys.argv[1]), slow)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    proc = subprocess.Popen([sys.executable, "-c", script, str(target)], env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "writing"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL and file_sha256(target) == old
    (leftover,) = [x for x in tmp_path.iterdir() if x != target]  # the dead writer's own temporary, not the target
    assert leftover.name.startswith("blob.bin.") and leftover.name.endswith(".tmp")


def test_concurrent_writers_never_mix_their_bytes(tmp_path):
    target = tmp_path / "shared.bin"
    payloads = [bytes([i]) * 200_000 for i in range(8)]
    start = threading.Barrier(len(payloads))

    def writer(data: bytes) -> None:
        start.wait()
        for _ in range(5):
            write_atomic(target, data, durable=False)
            time.sleep(0)

    threads = [threading.Thread(target=writer, args=(d,)) for d in payloads]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert target.read_bytes() in payloads and [x.name for x in tmp_path.iterdir()] == ["shared.bin"]
